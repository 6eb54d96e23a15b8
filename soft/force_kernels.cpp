// Every combination of contact law and model flags, instantiated in one place
// (shared/DESIGN.md, convention 3).
#include <type_traits>

#include "soft/pair_forces.hpp"

namespace sawflow::soft {

namespace {
template <class Law, bool Damping, bool Tangential, bool Uniform>
void contact_forces(ForceContext& c) {
    compute_contact_forces<Law, Damping, Tangential, Uniform>(c);
}

template <class Law, bool Damping, bool Tangential>
ForceKernel kernel_for(bool uniform) {
    return uniform ? contact_forces<Law, Damping, Tangential, true> : contact_forces<Law, Damping, Tangential, false>;
}

template <class Law>
ForceKernel kernel_for(bool damping, bool tangential, bool uniform) {
    if (damping) return tangential ? kernel_for<Law, true, true>(uniform) : kernel_for<Law, true, false>(uniform);
    return tangential ? kernel_for<Law, false, true>(uniform) : kernel_for<Law, false, false>(uniform);
}
}  // namespace

ForceKernel select_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform) {
    // The kernel builds its own evaluator from ForceContext::k (make_law), so k is not needed here.
    return core::visit_contact_law(law, 0.0, [&](const auto& evaluator) {
        return kernel_for<std::decay_t<decltype(evaluator)>>(damping, tangential, uniform);
    });
}

}  // namespace sawflow::soft
