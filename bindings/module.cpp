// sawflow._core: the C++ core and engines, seen from Python.  One export_*.cpp per C++ unit.
#include "bindings/convert.hpp"

PYBIND11_MODULE(_core, m) {
    m.doc() = "sawflow C++ core: scene structs, observers, the soft-disk and the event-driven engines";
    sawflow::bindings::export_scene(m);
    sawflow::bindings::export_observers(m);
    sawflow::bindings::export_soft_engine(m);
    sawflow::bindings::export_hard_engine(m);
    sawflow::bindings::export_soft_collision(m);
}
