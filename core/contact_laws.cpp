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

}  // namespace sawflow::core
