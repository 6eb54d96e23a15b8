#include "core/contact_laws.hpp"

namespace sawflow::core {

ContactLawKind contact_law_kind(const std::string& repulsion) {
    if (repulsion == "wca") return ContactLawKind::wca;
    if (repulsion == "linear") return ContactLawKind::linear;
    throw std::invalid_argument("contact.repulsion = \"" + repulsion + "\" is not one of \"wca\", \"linear\"");
}

const char* contact_law_name(ContactLawKind kind) {
    switch (kind) {
    case ContactLawKind::wca: return "wca";
    case ContactLawKind::linear: return "linear";
    }
    throw std::logic_error("contact_law_name: unknown ContactLawKind " + std::to_string(static_cast<int>(kind)));
}

ScaledContact scaled_contact(const Contact& contact) {
    const double lambda = contact.stiffness_scale;
    const double root = std::sqrt(lambda);
    ScaledContact c;
    c.law = contact_law_kind(contact.repulsion);
    c.k = lambda * contact.k;
    c.epsilon = lambda;
    c.gamma_n = root * contact.gamma_n;
    c.gamma_s = root * contact.gamma_s;
    c.mu = contact.mu;
    c.time_factor = 1.0 / root;
    return c;
}

}  // namespace sawflow::core
