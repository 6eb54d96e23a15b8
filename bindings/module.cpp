// sawflow._core: the C++ core and engines, seen from Python.  One export_*.cpp per C++ unit.
#include "bindings/convert.hpp"

PYBIND11_MODULE(_core, m) {
    m.doc() = "sawflow C++ core: scene structs, observers and the soft-disk engine";
    sawflow::bindings::export_scene(m);
    sawflow::bindings::export_observers(m);
    sawflow::bindings::export_soft_engine(m);
}
