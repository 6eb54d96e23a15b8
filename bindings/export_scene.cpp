// core/scene.hpp: the parameter structs, with read-write fields of the TOML names and validate()
// (std::invalid_argument becomes ValueError).  HardParams spells hard.restitution out as
// restitution_law and its parameters (python/sawflow/scene.py maps the TOML forms); its table
// vectors read back as lists and are assigned whole, from any sequence of numbers.
#include "bindings/convert.hpp"
#include "core/scene.hpp"

namespace sawflow::bindings {

void export_scene(py::module_& m) {
    using namespace sawflow::core;

    py::class_<Box>(m, "Box")
        .def(py::init<>())
        .def_readwrite("width", &Box::width)
        .def_readwrite("height", &Box::height)
        .def_readwrite("periodic_y", &Box::periodic_y)
        .def("validate", &Box::validate);

    py::class_<Grains>(m, "Grains")
        .def(py::init<>())
        .def_readwrite("columns", &Grains::columns)
        .def_readwrite("layers", &Grains::layers)
        .def_readwrite("diameter_min", &Grains::diameter_min)
        .def_readwrite("diameter_max", &Grains::diameter_max)
        .def_readwrite("initial_speed", &Grains::initial_speed)
        .def_readwrite("seed", &Grains::seed)
        .def("count", &Grains::count)
        .def("validate", &Grains::validate);

    py::class_<Base>(m, "Base")
        .def(py::init<>())
        .def_readwrite("kind", &Base::kind)
        .def_readwrite("teeth", &Base::teeth)
        .def_readwrite("height", &Base::height)
        .def_readwrite("asymmetry", &Base::asymmetry)
        .def_readwrite("surface", &Base::surface)
        .def_readwrite("disk_diameter", &Base::disk_diameter)
        .def_readwrite("disk_spacing", &Base::disk_spacing)
        .def("validate", &Base::validate);

    py::class_<Drive>(m, "Drive")
        .def(py::init<>())
        .def_readwrite("amplitude", &Drive::amplitude)
        .def_readwrite("frequency", &Drive::frequency)
        .def("period", &Drive::period)
        .def("validate", &Drive::validate);

    py::class_<Contact>(m, "Contact")
        .def(py::init<>())
        .def_readwrite("repulsion", &Contact::repulsion)
        .def_readwrite("gamma_n", &Contact::gamma_n)
        .def_readwrite("gamma_s", &Contact::gamma_s)
        .def_readwrite("mu", &Contact::mu)
        .def_readwrite("k", &Contact::k)
        .def_readwrite("stiffness_scale", &Contact::stiffness_scale)
        .def("validate", &Contact::validate);

    py::class_<SoftParams>(m, "SoftParams")
        .def(py::init<>())
        .def_readwrite("dt", &SoftParams::dt)
        .def_readwrite("skin", &SoftParams::skin)
        .def_readwrite("spatial_order_grains", &SoftParams::spatial_order_grains)
        .def("validate", &SoftParams::validate);

    py::class_<HardParams>(m, "HardParams")
        .def(py::init<>())
        .def_readwrite("restitution_law", &HardParams::restitution_law)
        .def_readwrite("restitution", &HardParams::restitution)
        .def_readwrite("restitution_speed", &HardParams::restitution_speed)
        .def_readwrite("restitution_value", &HardParams::restitution_value)
        .def_readwrite("mu", &HardParams::mu)
        .def_readwrite("beta0", &HardParams::beta0)
        .def_readwrite("tangential", &HardParams::tangential)
        .def_readwrite("tc", &HardParams::tc)
        .def_readwrite("velocity_threshold", &HardParams::velocity_threshold)
        .def_readwrite("max_event_rate", &HardParams::max_event_rate)
        .def("validate", &HardParams::validate);

    py::class_<Measure>(m, "Measure")
        .def(py::init<>())
        .def_readwrite("cycles", &Measure::cycles)
        .def_readwrite("blocks", &Measure::blocks)
        .def_readwrite("stratum", &Measure::stratum)
        .def_readwrite("equilibration", &Measure::equilibration)
        .def("validate", &Measure::validate);

    py::class_<Scene>(m, "Scene")
        .def(py::init<>())
        .def_readwrite("gravity", &Scene::gravity)
        .def_readwrite("box", &Scene::box)
        .def_readwrite("grains", &Scene::grains)
        .def_readwrite("base", &Scene::base)
        .def_readwrite("drive", &Scene::drive)
        .def_readwrite("contact", &Scene::contact)
        .def_readwrite("soft", &Scene::soft)
        .def_readwrite("hard", &Scene::hard)
        .def_readwrite("measure", &Scene::measure)
        .def("validate", &Scene::validate);
}

}  // namespace sawflow::bindings
