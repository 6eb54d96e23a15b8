// Conversions between std::vector and numpy arrays, and the export_* entry points that
// module.cpp calls.  bindings/ holds no logic: only names, arguments and copies.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

namespace sawflow::bindings {

namespace py = pybind11;

template <class T>
using input_array = py::array_t<T, py::array::c_style | py::array::forcecast>;

// A 1-D numpy copy of v.
template <class T>
py::array_t<T> to_array(const std::vector<T>& v) {
    py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
    std::copy(v.begin(), v.end(), a.mutable_data());
    return a;
}

// A copy of a 1-D array (anything numpy can convert to one); `name` is for the message.
template <class T>
std::vector<T> to_vector(const input_array<T>& a, const char* name) {
    if (a.ndim() != 1)
        throw py::value_error(std::string(name) + " must be a 1-D array, got " +
                              std::to_string(a.ndim()) + " dimensions");
    return std::vector<T>(a.data(), a.data() + a.size());
}

void export_scene(py::module_& m);
void export_observers(py::module_& m);
void export_soft_engine(py::module_& m);

}  // namespace sawflow::bindings
