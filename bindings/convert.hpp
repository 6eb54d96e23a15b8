// Conversions between std::vector and numpy arrays (single vectors, (N, 2) pairs, checkpoint
// dict entries), shared by the export_*.cpp files, and the export_* entry points that module.cpp
// calls.  bindings/ holds no logic: only names, arguments and copies.
#pragma once

#include <pybind11/numpy.h>

#include "core/energy_ledger.hpp"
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

// An (N, 2) numpy copy whose columns are a and b (positions from x and y, say).
inline py::array_t<double> pairs(const std::vector<double>& a, const std::vector<double>& b) {
    py::array_t<double> out({static_cast<py::ssize_t>(a.size()), py::ssize_t{2}});
    auto o = out.mutable_unchecked<2>();
    for (std::size_t i = 0; i < a.size(); ++i) {
        o(i, 0) = a[i];
        o(i, 1) = b[i];
    }
    return out;
}

// Splits an (N, 2) array into its columns; None gives two empty vectors ("keep" in set_state).
inline void columns(const py::object& obj, const char* name, std::vector<double>& a,
                    std::vector<double>& b) {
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

// A 1-D array as a vector; None gives an empty vector ("keep" in set_state).
inline std::vector<double> column(const py::object& obj, const char* name) {
    if (obj.is_none()) return {};
    return to_vector(py::cast<input_array<double>>(obj), name);
}

// Checkpoint dict entries: a required key converted to T, or to a vector of T.
template <class T>
T item(const py::dict& d, const char* key) {
    if (!d.contains(key)) throw py::value_error(std::string("checkpoint has no '") + key + "'");
    return py::cast<T>(d[key]);
}

template <class T>
std::vector<T> vec(const py::dict& d, const char* key) {
    return to_vector(item<input_array<T>>(d, key), key);
}

// The dissipation channels (core::DissipationChannels) as a 4-array in a checkpoint dict, in the
// order normal_grain, tangential_grain, normal_base, tangential_base.  A checkpoint written
// before the channels were carried has none: they then start from zero (the per-cycle channels of
// a resumed run are complete from its first cycle on; only the totals since creation miss the
// part before the checkpoint).
inline py::array_t<double> channels_to_array(const core::DissipationChannels& c) {
    return to_array(std::vector<double>{c.normal_grain, c.tangential_grain, c.normal_base, c.tangential_base});
}
inline core::DissipationChannels channels_from_dict(const py::dict& d, const char* key) {
    core::DissipationChannels c;
    if (!d.contains(key)) return c;
    const std::vector<double> v = vec<double>(d, key);
    if (v.size() != 4) throw py::value_error(std::string("checkpoint '") + key + "' must hold 4 values");
    c.normal_grain = v[0];
    c.tangential_grain = v[1];
    c.normal_base = v[2];
    c.tangential_base = v[3];
    return c;
}

void export_scene(py::module_& m);
void export_observers(py::module_& m);
void export_soft_engine(py::module_& m);
void export_hard_engine(py::module_& m);
void export_soft_collision(py::module_& m);

}  // namespace sawflow::bindings
