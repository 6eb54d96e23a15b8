// The neighbour lists' candidate scan, shared by NeighbourList's search (neighbour_list.cpp) and
// the thread team's (search_cells, for threaded_forces.cpp); its AVX-512 copy is
// soft/pair_search_avx512.inc.
#pragma once

#include <cstdint>

namespace sawflow::soft {

// Candidates k0 .. k1 - 1 (cell order: positions cx, cy, grains cg) against the grain self at
// (xi, yi): every candidate is written at the count m, which advances for those within the range
// (r^2 < rr_max, to the nearest periodic image) -- and above self where AboveOnly -- without an
// unpredictable branch; returns the advanced count.  With `lo` (the team's search_cells), the
// pairs are stored ordered: the lower index of (self, partner) at lo, the higher at out.
template <bool PeriodicY, bool AboveOnly>
inline std::int32_t search_candidates(std::int32_t k0, std::int32_t k1, const double* cx, const double* cy,
                                      const std::int32_t* cg, double xi, double yi, std::int32_t self, double width,
                                      double height, double rr_max, std::int32_t* out, std::int32_t m,
                                      std::int32_t* lo = nullptr) {
    const double half_w = 0.5 * width, half_h = 0.5 * height;
    for (std::int32_t k = k0; k < k1; ++k) {
        double dx = xi - cx[k];
        if (dx > half_w) dx -= width;
        else if (dx < -half_w) dx += width;
        double dy = yi - cy[k];
        if constexpr (PeriodicY) {
            if (dy > half_h) dy -= height;
            else if (dy < -half_h) dy += height;
        }
        const std::int32_t j = cg[k];
        if (lo) {
            lo[m] = j < self ? j : self;
            out[m] = j < self ? self : j;
        } else {
            out[m] = j;
        }
        bool keep = dx * dx + dy * dy < rr_max;
        if constexpr (AboveOnly) keep = keep & (j > self);
        m += keep;
    }
    return m;
}

}  // namespace sawflow::soft
