// soft/soft_engine.hpp: the soft-disk engine.  The shared API (bindings/engine_api.hpp) plus the
// step, neighbour-list counter and stability limit; the advance calls release the GIL; state
// comes back as numpy copies; a checkpoint is a dict with one key per SoftCheckpoint field.
#include "bindings/engine_api.hpp"
#include "soft/soft_engine.hpp"

namespace sawflow::bindings {

namespace {

using sawflow::soft::SoftCheckpoint;
using sawflow::soft::SoftEngine;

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
    d["fy_dissipative"] = to_array(c.fy_dissipative);
    d["x_unwrapped"] = to_array(c.x_unwrapped);
    d["diameter"] = to_array(c.diameter);
    d["boundary_power"] = to_array(c.boundary_power);
    d["work_base_total"] = c.work_base_total;
    d["work_walls_total"] = c.work_walls_total;
    d["dissipated_total"] = c.dissipated_total;
    d["dissipated_channels_total"] = channels_to_array(c.dissipated_channels_total);
    d["top_wall_hits_total"] = c.top_wall_hits_total;
    d["neighbour_rebuilds"] = c.neighbour_rebuilds;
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
    if (d.contains("fy_dissipative")) c.fy_dissipative = vec<double>(d, "fy_dissipative");
    c.x_unwrapped = vec<double>(d, "x_unwrapped");
    c.diameter = vec<double>(d, "diameter");
    c.boundary_power = vec<double>(d, "boundary_power");
    c.work_base_total = item<double>(d, "work_base_total");
    // Checkpoints written before the walls' work was booked have none: its total starts at 0
    // (the per-cycle values after the restart are complete; the trajectory does not depend on it).
    c.work_walls_total = d.contains("work_walls_total") ? item<double>(d, "work_walls_total") : 0.0;
    c.dissipated_total = item<double>(d, "dissipated_total");
    c.dissipated_channels_total = channels_from_dict(d, "dissipated_channels_total");
    c.top_wall_hits_total = item<std::int64_t>(d, "top_wall_hits_total");
    // Checkpoints written before the count was carried have none: it then starts afresh (a
    // statistic; the trajectory does not depend on it).
    c.neighbour_rebuilds = d.contains("neighbour_rebuilds") ? item<std::int64_t>(d, "neighbour_rebuilds") : 0;
    c.rng_state = vec<unsigned char>(d, "rng_state");
    return c;
}

}  // namespace

void export_soft_engine(py::module_& m) {
    py::class_<SoftEngine> cls(m, "SoftEngine");
    def_engine_api(cls);
    cls.def(py::init<const sawflow::core::Scene&, int>(), py::arg("scene"), py::arg("threads"),
            "threads: how many threads a step uses (any count gives the same trajectory bit for bit)")
        .def_property("threads", &SoftEngine::threads, &SoftEngine::set_threads,
                      "Threads a step uses, 1 to max_threads (the trajectory does not depend on it).")
        .def_property_readonly("threads_used", &SoftEngine::threads_used,
                               "The threads a step of this layer uses: threads, at most one per "
                               "grains_per_thread grains.")
        .def_property("grains_per_thread", &SoftEngine::grains_per_thread, &SoftEngine::set_grains_per_thread,
                      "A step uses at most one thread per this many grains (default 2048; small layers "
                      "run serially).")
        .def_property("spatial_order_grains", &SoftEngine::spatial_order_grains,
                      &SoftEngine::set_spatial_order_grains,
                      "Layers of at least this many grains (default 1: every layer) are kept internally in a "
                      "spatial order, renumbered at every cycle boundary and set_state: faster, the same "
                      "trajectory for any thread count, different from the user's order's in rounding only "
                      "(4096: the bits of the versions up to 5367ab1, 2026-12-17). The interface is always in the "
                      "user's order. A change renumbers the layer at once.")
        .def_readonly_static("default_spatial_order_grains", &SoftEngine::default_spatial_order_grains)
        .def_readonly_static("default_grains_per_thread", &SoftEngine::default_grains_per_thread)
        .def_static("default_threads", &SoftEngine::default_threads,
                    "Every core this process may run on (its CPU affinity).")
        .def_readonly_static("max_threads", &SoftEngine::max_threads)
        .def("advance_to", &SoftEngine::advance_to, py::arg("t"),
            py::call_guard<py::gil_scoped_release>(),
            "Advance to the last step at or before t; returns the cycles completed on the way.")
        .def_property_readonly("dt", &SoftEngine::dt)
        .def_property_readonly("step", &SoftEngine::step)
        .def_property_readonly("neighbour_rebuilds", &SoftEngine::neighbour_rebuilds)
        .def("checkpoint", [](const SoftEngine& e) { return to_dict(e.checkpoint()); })
        .def("restore", [](SoftEngine& e, const py::dict& d) { e.restore(from_dict(d)); },
             py::arg("checkpoint"))
        .def_static("max_stable_dt", &SoftEngine::max_stable_dt, py::arg("scene"));
}

}  // namespace sawflow::bindings
