// Numbers in error messages: the shortest text that reads back as the same double ("0.005", not
// "0.0050000000000000001"), and "nan" / "inf" for values rejected as not finite.
#pragma once

#include <charconv>
#include <string>

namespace sawflow::core {

inline std::string fmt(double v) {
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, res.ptr);
}

}  // namespace sawflow::core
