// core/energy_ledger.hpp, core/cycle_record.hpp, core/block_statistics.hpp,
// core/base_geometry.hpp: read-only results, vectors as numpy copies.
#include "bindings/convert.hpp"
#include "core/base_geometry.hpp"
#include "core/block_statistics.hpp"
#include "core/cycle_record.hpp"
#include "core/energy_ledger.hpp"

namespace sawflow::bindings {

void export_observers(py::module_& m) {
    using namespace sawflow::core;

    py::class_<EnergyLedger>(m, "EnergyLedger")
        .def_readonly("kinetic_translational", &EnergyLedger::kinetic_translational)
        .def_readonly("kinetic_rotational", &EnergyLedger::kinetic_rotational)
        .def_readonly("potential_gravity", &EnergyLedger::potential_gravity)
        .def_readonly("potential_elastic", &EnergyLedger::potential_elastic)
        .def_readonly("work_base", &EnergyLedger::work_base)
        .def_readonly("work_walls", &EnergyLedger::work_walls)
        .def_readonly("dissipated", &EnergyLedger::dissipated)
        .def_readonly("kinetic_fluctuation", &EnergyLedger::kinetic_fluctuation)
        .def_property_readonly("dissipated_normal_grain", [](const EnergyLedger& e) { return e.channels.normal_grain; })
        .def_property_readonly("dissipated_tangential_grain",
                               [](const EnergyLedger& e) { return e.channels.tangential_grain; })
        .def_property_readonly("dissipated_normal_base", [](const EnergyLedger& e) { return e.channels.normal_base; })
        .def_property_readonly("dissipated_tangential_base",
                               [](const EnergyLedger& e) { return e.channels.tangential_base; })
        .def("kinetic", &EnergyLedger::kinetic)
        .def("potential", &EnergyLedger::potential)
        .def("total", &EnergyLedger::total);

    py::class_<CycleRecord>(m, "CycleRecord")
        .def_readonly("cycle", &CycleRecord::cycle)
        .def_readonly("time_end", &CycleRecord::time_end)
        .def_readonly("flow", &CycleRecord::flow)
        .def_property_readonly("stratum_displacement",
                               [](const CycleRecord& r) { return to_array(r.stratum_displacement); })
        .def_property_readonly("stratum_count",
                               [](const CycleRecord& r) { return to_array(r.stratum_count); })
        .def_readonly("energy", &CycleRecord::energy)
        .def_readonly("top_wall_hits", &CycleRecord::top_wall_hits);

    m.def(
        "block_statistics",
        [](const input_array<double>& numerator, const input_array<double>& weight,
           std::int64_t blocks) {
            const BlockSummary s = block_statistics(to_vector(numerator, "numerator"),
                                                    to_vector(weight, "weight"), blocks);
            return py::make_tuple(s.mean, s.error, s.blocks_used);
        },
        py::arg("numerator"), py::arg("weight"), py::arg("blocks"),
        "Mean of block means of sum(numerator)/sum(weight) and its standard error: "
        "(mean, error, blocks_used).");

    py::class_<BaseGeometry>(m, "BaseGeometry")
        .def_property_readonly("vertex_x", [](const BaseGeometry& g) { return to_array(g.vertex_x); })
        .def_property_readonly("vertex_y", [](const BaseGeometry& g) { return to_array(g.vertex_y); })
        .def_property_readonly("disk_x", [](const BaseGeometry& g) { return to_array(g.disk_x); })
        .def_property_readonly("disk_y", [](const BaseGeometry& g) { return to_array(g.disk_y); })
        .def_readonly("disk_diameter", &BaseGeometry::disk_diameter)
        .def_readonly("max_height", &BaseGeometry::max_height)
        .def("empty", &BaseGeometry::empty);

    m.def("build_base_geometry", &build_base_geometry, py::arg("base"), py::arg("width"),
          "The base profile and its covering disks in the base frame (valleys at y = 0).");
    m.def("profile_height", &profile_height, py::arg("geometry"), py::arg("width"), py::arg("x"),
          "Height of the base polyline at x (base frame).");
}

}  // namespace sawflow::bindings
