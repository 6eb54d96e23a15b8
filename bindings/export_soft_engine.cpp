// soft/soft_engine.hpp: the soft-disk engine.  The advance calls release the GIL; state comes
// back as numpy copies; a checkpoint is a dict with one key per SoftCheckpoint field.
#include "bindings/convert.hpp"
#include "soft/soft_engine.hpp"

namespace sawflow::bindings {

namespace {

using sawflow::soft::SoftCheckpoint;
using sawflow::soft::SoftEngine;

py::array_t<double> pairs(const std::vector<double>& a, const std::vector<double>& b) {
    py::array_t<double> out({static_cast<py::ssize_t>(a.size()), py::ssize_t{2}});
    auto o = out.mutable_unchecked<2>();
    for (std::size_t i = 0; i < a.size(); ++i) {
        o(i, 0) = a[i];
        o(i, 1) = b[i];
    }
    return out;
}

// Splits an (N, 2) array into its columns; None gives two empty vectors ("keep").
void columns(const py::object& obj, const char* name, std::vector<double>& a, std::vector<double>& b) {
    if (obj.is_none()) return;
    const auto arr = py::cast<input_array<double>>(obj);
    if (arr.ndim() != 2 || arr.shape(1) != 2)
        throw py::value_error(std::string(name) + " must be an (N, 2) array");
    const auto v = arr.unchecked<2>();
    a.resize(static_cast<std::size_t>(arr.shape(0)));
    b.resize(a.size());
    for (py::ssize_t i = 0; i < arr.shape(0); ++i) {
        a[i] = v(i, 0);
        b[i] = v(i, 1);
    }
}

std::vector<double> column(const py::object& obj, const char* name) {
    if (obj.is_none()) return {};
    return to_vector(py::cast<input_array<double>>(obj), name);
}

template <class T>
T item(const py::dict& d, const char* key) {
    if (!d.contains(key)) throw py::value_error(std::string("checkpoint has no '") + key + "'");
    return py::cast<T>(d[key]);
}

template <class T>
std::vector<T> vec(const py::dict& d, const char* key) {
    return to_vector(item<input_array<T>>(d, key), key);
}

py::dict to_dict(const SoftCheckpoint& c) {
    py::dict d;
    d["step"] = c.step;
    d["cycle"] = c.cycle;
    d["x"] = to_array(c.x);
    d["y"] = to_array(c.y);
    d["vx"] = to_array(c.vx);
    d["vy"] = to_array(c.vy);
    d["omega"] = to_array(c.omega);
    d["fx"] = to_array(c.fx);
    d["fy"] = to_array(c.fy);
    d["torque"] = to_array(c.torque);
    d["x_unwrapped"] = to_array(c.x_unwrapped);
    d["diameter"] = to_array(c.diameter);
    d["boundary_power"] = to_array(c.boundary_power);
    d["work_base_total"] = c.work_base_total;
    d["dissipated_total"] = c.dissipated_total;
    d["top_wall_hits_total"] = c.top_wall_hits_total;
    d["rng_state"] = to_array(c.rng_state);
    return d;
}

SoftCheckpoint from_dict(const py::dict& d) {
    SoftCheckpoint c;
    c.step = item<std::int64_t>(d, "step");
    c.cycle = item<std::int64_t>(d, "cycle");
    c.x = vec<double>(d, "x");
    c.y = vec<double>(d, "y");
    c.vx = vec<double>(d, "vx");
    c.vy = vec<double>(d, "vy");
    c.omega = vec<double>(d, "omega");
    c.fx = vec<double>(d, "fx");
    c.fy = vec<double>(d, "fy");
    c.torque = vec<double>(d, "torque");
    c.x_unwrapped = vec<double>(d, "x_unwrapped");
    c.diameter = vec<double>(d, "diameter");
    c.boundary_power = vec<double>(d, "boundary_power");
    c.work_base_total = item<double>(d, "work_base_total");
    c.dissipated_total = item<double>(d, "dissipated_total");
    c.top_wall_hits_total = item<std::int64_t>(d, "top_wall_hits_total");
    c.rng_state = vec<unsigned char>(d, "rng_state");
    return c;
}

}  // namespace

void export_soft_engine(py::module_& m) {
    py::class_<SoftEngine>(m, "SoftEngine")
        .def(py::init<const core::Scene&>(), py::arg("scene"))
        .def("advance_cycles", &SoftEngine::advance_cycles, py::arg("n"),
             py::call_guard<py::gil_scoped_release>(),
             "Advance by n whole cycles; returns their CycleRecords.")
        .def("advance_to", &SoftEngine::advance_to, py::arg("t"),
             py::call_guard<py::gil_scoped_release>(),
             "Advance to the last step at or before t; returns the cycles completed on the way.")
        .def_property_readonly("time", &SoftEngine::time)
        .def_property_readonly("dt", &SoftEngine::dt)
        .def_property_readonly("period", &SoftEngine::period)
        .def_property_readonly("step", &SoftEngine::step)
        .def_property_readonly("cycle", &SoftEngine::cycle)
        .def_property_readonly("size", &SoftEngine::size)
        .def_property_readonly("base_offset", &SoftEngine::base_offset)
        .def_property_readonly("top_wall_hits", &SoftEngine::top_wall_hits)
        .def_property_readonly("neighbour_rebuilds", &SoftEngine::neighbour_rebuilds)
        .def_property_readonly("positions", [](const SoftEngine& e) { return pairs(e.x(), e.y()); })
        .def_property_readonly("velocities", [](const SoftEngine& e) { return pairs(e.vx(), e.vy()); })
        .def_property_readonly("omegas", [](const SoftEngine& e) { return to_array(e.omega()); })
        .def_property_readonly("diameters", [](const SoftEngine& e) { return to_array(e.diameter()); })
        .def_property_readonly("masses", [](const SoftEngine& e) { return to_array(e.mass()); })
        .def_property_readonly("x_unwrapped", [](const SoftEngine& e) { return to_array(e.x_unwrapped()); })
        .def(
            "set_state",
            [](SoftEngine& e, const py::object& positions, const py::object& velocities,
               const py::object& omegas, const py::object& diameters) {
                std::vector<double> x, y, vx, vy;
                columns(positions, "positions", x, y);
                columns(velocities, "velocities", vx, vy);
                e.set_state(x, y, vx, vy, column(omegas, "omegas"), column(diameters, "diameters"));
            },
            py::arg("positions") = py::none(), py::arg("velocities") = py::none(),
            py::arg("omegas") = py::none(), py::arg("diameters") = py::none(),
            "Replace any subset of the state (None = keep).")
        .def("energy", &SoftEngine::energy)
        .def("checkpoint", [](const SoftEngine& e) { return to_dict(e.checkpoint()); })
        .def("restore", [](SoftEngine& e, const py::dict& d) { e.restore(from_dict(d)); },
             py::arg("checkpoint"))
        .def_static("max_stable_dt", &SoftEngine::max_stable_dt, py::arg("scene"));
}

}  // namespace sawflow::bindings
