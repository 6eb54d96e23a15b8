cmake_minimum_required(VERSION 3.20)
project(sawflow VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SAWFLOW_BUILD_PYTHON "Build the pybind11 module sawflow._core" ON)
option(SAWFLOW_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SAWFLOW_BUILD_BENCH "Build the C++ benchmarks" ON)
# -march=native is about 4 % faster on the soft engine's h = 12 bench here (45.3 -> 43.7 ns per
# grain-step), but the binary then runs only on CPUs like the build machine and its trajectories
# differ in the last bits (FMA).
option(SAWFLOW_NATIVE "Optimise for the build machine's CPU (-march=native)" OFF)
# The soft engine's hot loops also compiled for AVX-512, chosen at run time on CPUs that have it
# (soft/simd_path.hpp); the same trajectories bit for bit, and the build still runs anywhere.
option(SAWFLOW_SIMD_DISPATCH "Compile the soft engine's AVX-512 loops beside the portable ones" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(GSL REQUIRED)
# The soft engine's threads (soft/thread_team.hpp): std::thread.
find_package(Threads REQUIRED)

set(SAWFLOW_WARNINGS -Wall -Wextra -Wpedantic)
if(SAWFLOW_NATIVE)
  add_compile_options(-march=native)
endif()

# sawflow::core — shared by both engines: scene, geometry, grains, the contact model (laws and the
# exact binary soft collision), observers.
file(GLOB SAWFLOW_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp)
add_library(sawflow_core STATIC ${SAWFLOW_CORE_SOURCES})
add_library(sawflow::core ALIAS sawflow_core)
target_include_directories(sawflow_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sawflow_core PUBLIC Eigen3::Eigen GSL::gsl)
target_compile_options(sawflow_core PRIVATE ${SAWFLOW_WARNINGS})

# sawflow::soft — the soft-disk engine.
file(GLOB SAWFLOW_SOFT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/soft/*.cpp)
add_library(sawflow_soft STATIC ${SAWFLOW_SOFT_SOURCES})
add_library(sawflow::soft ALIAS sawflow_soft)
target_link_libraries(sawflow_soft PUBLIC sawflow::core Threads::Threads)
# -fno-math-errno: sqrt need not set errno, so it compiles to one instruction and the pair loop
# can be vectorised; results stay IEEE (a negative argument still gives NaN).  -fopenmp-simd:
# `#pragma omp simd` on loops whose iterations are independent (the drift; no OpenMP runtime);
# the sums it may reorder there are counts of 0s and 1s, exact in any order.
# -fno-trapping-math: no program here reads floating-point exception flags, so a select may
# evaluate both of its sides (the drift's wraps and reflections), which its vectorisation needs;
# every value is still the IEEE one (unlike -ffast-math, nothing is reassociated or assumed finite).
# -ffp-contract=off: no multiply-add is fused, so the AVX-512 copy of the loops (soft/simd_path.hpp),
# which has FMA, does the portable copy's operations exactly (the baseline has no FMA to fuse).
target_compile_options(sawflow_soft PRIVATE ${SAWFLOW_WARNINGS} -fno-math-errno -fno-trapping-math -ffp-contract=off -fopenmp-simd)
if(NOT SAWFLOW_SIMD_DISPATCH)
  target_compile_definitions(sawflow_soft PUBLIC SAWFLOW_NO_SIMD_DISPATCH)
endif()

# sawflow::hard — the event-driven engine (its "soft" restitution tables come from core's contact
# model; it includes nothing of soft/).
file(GLOB SAWFLOW_HARD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hard/*.cpp)
add_library(sawflow_hard STATIC ${SAWFLOW_HARD_SOURCES})
add_library(sawflow::hard ALIAS sawflow_hard)
target_link_libraries(sawflow_hard PUBLIC sawflow::core)
# -ffp-contract=off, as the soft engine: no multiply-add is fused, so a -DSAWFLOW_NATIVE=ON build (or
# any FMA target) gives the default build's events bit for bit (the default x86-64 target has no
# FMA, so this changes nothing there).
target_compile_options(sawflow_hard PRIVATE ${SAWFLOW_WARNINGS} -fno-math-errno -ffp-contract=off)

if(SAWFLOW_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB SAWFLOW_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
  pybind11_add_module(_core ${SAWFLOW_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE sawflow::hard sawflow::soft sawflow::core)
  install(TARGETS _core LIBRARY DESTINATION sawflow)
endif()

if(SAWFLOW_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  file(GLOB SAWFLOW_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/*.cpp)
  add_executable(sawflow_tests ${SAWFLOW_TEST_SOURCES})
  target_link_libraries(sawflow_tests PRIVATE sawflow::hard sawflow::soft sawflow::core GTest::gtest_main)
  include(GoogleTest)
  # Waiting threads sleep (python/sawflow/__init__.py says why): the thread tests run more
  # threads than this machine may have free cores.
  gtest_discover_tests(sawflow_tests DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
endif()

if(SAWFLOW_BUILD_BENCH)
  file(GLOB SAWFLOW_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  foreach(src ${SAWFLOW_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE sawflow::hard sawflow::soft sawflow::core)
  endforeach()
endif()
