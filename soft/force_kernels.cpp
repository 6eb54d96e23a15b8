// Every combination of contact law and model flags, instantiated in one place
// (shared/DESIGN.md, convention 3).
#include <type_traits>

#include "soft/pair_forces.hpp"

namespace sawflow::soft {

namespace {
template <class Law>
ForceKernel kernel_for(bool damping, bool tangential) {
    if (damping) return tangential ? compute_contact_forces<Law, true, true> : compute_contact_forces<Law, true, false>;
    return tangential ? compute_contact_forces<Law, false, true> : compute_contact_forces<Law, false, false>;
}
}  // namespace

ForceKernel select_force_kernel(core::ContactLawKind law, bool damping, bool tangential) {
    // The kernel builds its own evaluator from ForceContext::k (make_law), so k is not needed here.
    return core::visit_contact_law(law, 0.0, [&](const auto& evaluator) {
        return kernel_for<std::decay_t<decltype(evaluator)>>(damping, tangential);
    });
}

}  // namespace sawflow::soft
