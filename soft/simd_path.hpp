// Which compiled copy of the soft engine's hot loops runs: the portable one (x86-64 baseline,
// SSE2: what every build and every CPU has) or the AVX-512 one, the same source compiled a
// second time under `#pragma GCC target` (soft/force_kernels.cpp for the contact loops,
// soft/soft_engine.cpp for the drift).  Both do the same IEEE operations in the same order: the
// library is built with -ffp-contract=off (CMakeLists.txt), so the AVX-512 copy fuses no
// multiply-add, and vector division and square root are correctly rounded like the scalar ones;
// the paths give the same trajectories bit for bit (tests/cpp/test_soft_simd_path.cpp).  The
// path is chosen once, from the CPU (native_simd_path), and a caller may ask for the portable
// one.  The AVX-512 copy exists only in x86-64 builds by GCC (SAWFLOW_SIMD_AVX512) and unless
// CMake's SAWFLOW_SIMD_DISPATCH is OFF.
#pragma once

#include <cstdint>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(SAWFLOW_NO_SIMD_DISPATCH)
#define SAWFLOW_SIMD_AVX512 1
// Opens and closes the region compiled for AVX-512: the instruction sets of x86-64-v4 (Skylake-SP
// and later, Zen 4) and its preferred vector width (GCC's default there is 256 bits).
#define SAWFLOW_BEGIN_AVX512 \
    _Pragma("GCC push_options") _Pragma("GCC target(\"arch=x86-64-v4,prefer-vector-width=512\")")
#define SAWFLOW_END_AVX512 _Pragma("GCC pop_options")
#else
#define SAWFLOW_SIMD_AVX512 0
#endif

namespace sawflow::soft {

enum class SimdPath : std::uint8_t { portable, avx512 };

// The widest path this build has and this CPU runs (decided at the first call).
SimdPath native_simd_path();
// Whether this build and CPU can run the path.
bool simd_path_available(SimdPath path);
const char* simd_path_name(SimdPath path);   // "portable" | "avx512"

}  // namespace sawflow::soft
