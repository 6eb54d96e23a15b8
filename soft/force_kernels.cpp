// Every combination of contact law and model flags, instantiated in one place
// (shared/DESIGN.md, convention 3), from each copy of the contact loops (soft/simd_path.hpp).
#include <stdexcept>
#include <string>
#include <type_traits>

#include "soft/pair_forces.hpp"
#include "soft/threaded_forces.hpp"

#if SAWFLOW_SIMD_AVX512
#include <immintrin.h>
#endif

#if SAWFLOW_SIMD_AVX512
// The contact loops again, compiled for AVX-512.  Only the loops' own templates are defined
// under the pragma; what they call (pair_force, the laws, std::) is defined above with the
// default target and inlined into them, so no out-of-line function that the portable code could
// end up calling is compiled for AVX-512.
SAWFLOW_BEGIN_AVX512
namespace sawflow::soft::avx512 {
#define SAWFLOW_CONTACT_LOOPS_AVX512 1   // the loops' vector pass 1 (contact_loops.inc)
#include "soft/contact_loops.inc"
#include "soft/team_loops.inc"
#undef SAWFLOW_CONTACT_LOOPS_AVX512
}  // namespace sawflow::soft::avx512
SAWFLOW_END_AVX512
#endif

namespace sawflow::soft {

// The team's loops, portable copy (the serial loops' portable copy is in pair_forces.hpp).
#include "soft/team_loops.inc"

namespace {
// The serial kernel on either path (the team's below: the same bits, the AVX-512 copies doing
// the same operations).
template <class Law, bool Damping, bool Tangential, bool Uniform>
void contact_forces(ForceContext& c) {
    compute_contact_forces<Law, Damping, Tangential, Uniform>(c);
}

#if SAWFLOW_SIMD_AVX512
template <class Law, bool Damping, bool Tangential, bool Uniform>
void contact_forces_avx512(ForceContext& c) {
    avx512::compute_contact_forces<Law, Damping, Tangential, Uniform>(c);
}
#endif

template <class Law, bool Damping, bool Tangential>
ForceKernel kernel_for(bool uniform, SimdPath path) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512)
        return uniform ? contact_forces_avx512<Law, Damping, Tangential, true>
                       : contact_forces_avx512<Law, Damping, Tangential, false>;
#endif
    (void)path;
    return uniform ? contact_forces<Law, Damping, Tangential, true> : contact_forces<Law, Damping, Tangential, false>;
}

template <class Law>
ForceKernel kernel_for(bool damping, bool tangential, bool uniform, SimdPath path) {
    if (damping)
        return tangential ? kernel_for<Law, true, true>(uniform, path) : kernel_for<Law, true, false>(uniform, path);
    return tangential ? kernel_for<Law, false, true>(uniform, path) : kernel_for<Law, false, false>(uniform, path);
}

template <class Law, bool Damping, bool Tangential>
TeamForceKernel team_kernel_for(bool uniform, SimdPath path) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512)
        return uniform ? avx512::team_contact_forces<Law, Damping, Tangential, true>
                       : avx512::team_contact_forces<Law, Damping, Tangential, false>;
#endif
    (void)path;
    return uniform ? team_contact_forces<Law, Damping, Tangential, true> : team_contact_forces<Law, Damping, Tangential, false>;
}

template <class Law>
TeamForceKernel team_kernel_for(bool damping, bool tangential, bool uniform, SimdPath path) {
    if (damping)
        return tangential ? team_kernel_for<Law, true, true>(uniform, path)
                          : team_kernel_for<Law, true, false>(uniform, path);
    return tangential ? team_kernel_for<Law, false, true>(uniform, path)
                      : team_kernel_for<Law, false, false>(uniform, path);
}

bool cpu_has_avx512() {
#if SAWFLOW_SIMD_AVX512
    // x86-64-v4's AVX-512 subsets (and the AVX2, FMA, BMI of v3 that every such CPU has).
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
           __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
           __builtin_cpu_supports("bmi2");
#else
    return false;
#endif
}
}  // namespace

bool simd_path_available(SimdPath path) {
    static const bool avx512 = cpu_has_avx512();
    return path == SimdPath::portable || (path == SimdPath::avx512 && avx512);
}

SimdPath native_simd_path() {
    return simd_path_available(SimdPath::avx512) ? SimdPath::avx512 : SimdPath::portable;
}

const char* simd_path_name(SimdPath path) { return path == SimdPath::avx512 ? "avx512" : "portable"; }

namespace {
void require_simd_path(SimdPath path) {
    if (!simd_path_available(path))
        throw std::invalid_argument(std::string("simd path '") + simd_path_name(path) +
                                    "' is not available: this build or CPU lacks it (available: portable" +
                                    (simd_path_available(SimdPath::avx512) ? ", avx512)" : ")"));
}
}  // namespace

ForceKernel select_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform, SimdPath path) {
    require_simd_path(path);
    // The kernel builds its own evaluator from ForceContext::k (make_law), so k is not needed here.
    return core::visit_contact_law(law, 0.0, [&](const auto& evaluator) {
        return kernel_for<std::decay_t<decltype(evaluator)>>(damping, tangential, uniform, path);
    });
}

TeamForceKernel select_team_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform,
                                         SimdPath path) {
    require_simd_path(path);
    return core::visit_contact_law(law, 0.0, [&](const auto& evaluator) {
        return team_kernel_for<std::decay_t<decltype(evaluator)>>(damping, tangential, uniform, path);
    });
}

}  // namespace sawflow::soft
