// The API both engines share (shared/DESIGN.md, convention 5: the same small API, so that Python
// and the conformance tests treat them alike), defined once for either engine class: construction
// from a scene, advancing by cycles with the GIL released, the state as numpy copies, set_state
// and the ledger.  Each export_*_engine.cpp adds what is its own (advance_to, whose stopping rule
// differs, checkpoints, counters).
#pragma once

#include "bindings/convert.hpp"
#include "core/scene.hpp"

namespace sawflow::bindings {

template <class Engine>
void def_engine_api(py::class_<Engine>& cls) {
    cls.def(py::init<const core::Scene&>(), py::arg("scene"))
        .def("advance_cycles", &Engine::advance_cycles, py::arg("n"),
             py::call_guard<py::gil_scoped_release>(),
             "Advance by n whole cycles; returns their CycleRecords.")
        .def_property_readonly("time", &Engine::time)
        .def_property_readonly("period", &Engine::period)
        .def_property_readonly("cycle", &Engine::cycle)
        .def_property_readonly("size", &Engine::size)
        .def_property_readonly("base_offset", &Engine::base_offset)
        .def_property_readonly("top_wall_hits", &Engine::top_wall_hits)
        .def_property_readonly("positions", [](const Engine& e) { return pairs(e.x(), e.y()); })
        .def_property_readonly("velocities", [](const Engine& e) { return pairs(e.vx(), e.vy()); })
        .def_property_readonly("omegas", [](const Engine& e) { return to_array(e.omega()); })
        .def_property_readonly("diameters", [](const Engine& e) { return to_array(e.diameter()); })
        .def_property_readonly("masses", [](const Engine& e) { return to_array(e.mass()); })
        .def_property_readonly("x_unwrapped", [](const Engine& e) { return to_array(e.x_unwrapped()); })
        .def(
            "set_state",
            [](Engine& e, const py::object& positions, const py::object& velocities,
               const py::object& omegas, const py::object& diameters) {
                std::vector<double> x, y, vx, vy;
                columns(positions, "positions", x, y);
                columns(velocities, "velocities", vx, vy);
                e.set_state(x, y, vx, vy, column(omegas, "omegas"), column(diameters, "diameters"));
            },
            py::arg("positions") = py::none(), py::arg("velocities") = py::none(),
            py::arg("omegas") = py::none(), py::arg("diameters") = py::none(),
            "Replace any subset of the state (None = keep).")
        .def("energy", &Engine::energy);
}

}  // namespace sawflow::bindings
