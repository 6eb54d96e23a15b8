// Every combination of contact law and model flags, instantiated in one place
// (shared/DESIGN.md, convention 3).
#include <stdexcept>
#include <string>

#include "soft/pair_forces.hpp"

namespace sawflow::soft {

namespace {
template <class Law>
ForceKernel kernel_for(bool damping, bool tangential) {
    if (damping) return tangential ? compute_contact_forces<Law, true, true> : compute_contact_forces<Law, true, false>;
    return tangential ? compute_contact_forces<Law, false, true> : compute_contact_forces<Law, false, false>;
}
}  // namespace

ForceKernel select_force_kernel(const std::string& repulsion, bool damping, bool tangential) {
    if (repulsion == "wca") return kernel_for<WcaLaw>(damping, tangential);
    if (repulsion == "linear") return kernel_for<LinearLaw>(damping, tangential);
    throw std::invalid_argument("contact.repulsion = '" + repulsion + "' is not a known law: use 'wca' or 'linear'");
}

}  // namespace sawflow::soft
