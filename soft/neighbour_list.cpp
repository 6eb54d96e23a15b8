#include "soft/neighbour_list.hpp"

#include "soft/pair_search.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#if SAWFLOW_SIMD_AVX512
#include <immintrin.h>
#endif

namespace sawflow::soft {

namespace {
// The grains a search visits: NeighbourList's, [first, last) in index order, each grain's
// partners stored from start[i - first] on (start[last - first] the total); or, ByCells, the
// team's, the grains of cells [first, last) in cell order, each pair stored ordered (lo, out).
struct SearchGrains {
    std::size_t first, last;
    std::int32_t* start;   // by index
    std::int32_t* lo;      // by cells
};
}  // namespace

#if SAWFLOW_SIMD_AVX512
namespace {
SAWFLOW_BEGIN_AVX512
#include "soft/pair_search_avx512.inc"
namespace avx512 {   // this region's copy (the portable one is below)
#include "soft/search_traversal.inc"
}  // namespace avx512

// The search in AVX-512 lanes (search_candidates4 over each run): the pairs of search_grains
// (below) in the same order.
template <bool PeriodicY, bool Half, bool ByCells>
std::int32_t search_grains_avx512(const PairSearchGrid& g, const SearchGrains& grains, std::int32_t* out,
                                  std::int32_t m) {
    const std::int32_t* cg = g.cell_grains;
    const double *cx = g.cell_x, *cy = g.cell_y;
    const SearchLanes lanes(g.width, g.height, g.rr_max);
    const auto scan = [&](std::int32_t i, std::int32_t slot, std::int32_t* lo, std::int32_t k0, std::int32_t k1,
                          std::int32_t count) {
        return search_candidates4<PeriodicY, !Half>(lanes, k0, k1, cx, cy, cg, _mm256_set1_pd(cx[slot]),
                                                    _mm256_set1_pd(cy[slot]), _mm_set1_epi32(i), out, count, lo);
    };
    return avx512::traverse_search_grains<Half, ByCells>(g, grains, m, scan);
}
SAWFLOW_END_AVX512
}  // namespace
#endif

namespace {
#include "soft/search_traversal.inc"

// The pair search proper.  Partners of grain i come in the order: later grains of its own cell
// (Half only), then the stencil cells in order, each in index order (traverse_search_grains).
// Every candidate is written and the end pointer advances only for those within range (no
// unpredictable branch).
template <bool PeriodicY, bool Half, bool ByCells>
std::int32_t search_grains(const PairSearchGrid& g, const SearchGrains& grains, std::int32_t* out, std::int32_t m) {
    const std::int32_t* cg = g.cell_grains;
    const double *cx = g.cell_x, *cy = g.cell_y;
    const auto scan = [&](std::int32_t i, std::int32_t slot, std::int32_t* lo, std::int32_t k0, std::int32_t k1,
                          std::int32_t count) {
        return search_candidates<PeriodicY, !Half>(k0, k1, cx, cy, cg, cx[slot], cy[slot], i, g.width, g.height,
                                                   g.rr_max, out, count, lo);
    };
    return traverse_search_grains<Half, ByCells>(g, grains, m, scan);
}

template <bool ByCells>
std::int32_t search(const PairSearchGrid& g, const SearchGrains& grains, SimdPath path, std::int32_t* out,
                    std::int32_t m) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512) {
        if (g.periodic_y) return g.half ? search_grains_avx512<true, true, ByCells>(g, grains, out, m)
                                        : search_grains_avx512<true, false, ByCells>(g, grains, out, m);
        return g.half ? search_grains_avx512<false, true, ByCells>(g, grains, out, m)
                      : search_grains_avx512<false, false, ByCells>(g, grains, out, m);
    }
#endif
    (void)path;
    if (g.periodic_y) return g.half ? search_grains<true, true, ByCells>(g, grains, out, m)
                                    : search_grains<true, false, ByCells>(g, grains, out, m);
    return g.half ? search_grains<false, true, ByCells>(g, grains, out, m)
                  : search_grains<false, false, ByCells>(g, grains, out, m);
}

// A cell's candidates: its stencil's grains, and its own with the half stencil.
std::size_t cell_candidates(const PairSearchGrid& g, int c) {
    const std::int32_t *cs = g.cell_start, *ss = g.stencil_start, *st = g.stencil;
    std::size_t cand = g.half ? static_cast<std::size_t>(cs[c + 1] - cs[c]) : 0;
    for (int s = ss[c]; s < ss[c + 1]; ++s) cand += static_cast<std::size_t>(cs[st[2 * s + 1]] - cs[st[2 * s]]);
    return cand;
}
}  // namespace

std::int32_t search_cells(const PairSearchGrid& g, int c0, int c1, SimdPath path, std::int32_t* lo, std::int32_t* hi,
                          std::int32_t m) {
    return search<true>(g, {static_cast<std::size_t>(c0), static_cast<std::size_t>(c1), nullptr, lo}, path, hi, m);
}

std::size_t search_cells_bound(const PairSearchGrid& g, int c0, int c1) {
    std::size_t bound = 0;
    for (int c = c0; c < c1; ++c)
        bound += cell_candidates(g, c) * static_cast<std::size_t>(g.cell_start[c + 1] - g.cell_start[c]);
    return bound;
}

CellGridShape::CellGridShape(double width, double height, double range, bool periodic_y, double ylo, double yhi) {
    ncx = std::max(1, static_cast<int>(std::floor(width / range)));
    cwx = width / ncx;
    if (periodic_y) {
        ncy = std::max(1, static_cast<int>(std::floor(height / range)));
        cwy = height / ncy;
        ymin = 0.0;
    } else {
        ncy = std::max(1, static_cast<int>(std::ceil((yhi - ylo) / range + 1e-9)));
        cwy = range;
        ymin = ylo;
    }
}

// The runs: the grains of consecutive cells are consecutive in cell order, so a run is scanned
// as one range (the three cells of the row above, say, away from the periodic seam).  That keeps
// the visiting order and makes the inner loops a few times longer, which saves most of their
// mispredicted exits.
void StencilRuns::fit(int ncx_, int ncy_, bool periodic_y) {
    if (ncx_ == ncx && ncy_ == ncy) return;
    ncx = ncx_;
    ncy = ncy_;
    half = ncx >= 3 && (!periodic_y || ncy >= 3);
    static const int kForward[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
    const int ncell = ncx * ncy;
    start.assign(static_cast<std::size_t>(ncell) + 1, 0);
    runs.clear();
    std::vector<int> cells;
    for (int c = 0; c < ncell; ++c) {
        const int cx = c % ncx, cy = c / ncx;
        cells.clear();
        auto add = [&](int ox, int oy) {
            int ny = cy + oy;
            if (periodic_y) ny = (ny + ncy) % ncy;
            else if (ny < 0 || ny >= ncy) return;
            const int cell = (cx + ox + ncx) % ncx + ncx * ny;
            if (std::find(cells.begin(), cells.end(), cell) == cells.end()) cells.push_back(cell);
        };
        if (half) {
            for (const auto& o : kForward) add(o[0], o[1]);
        } else {
            for (int oy = -1; oy <= 1; ++oy)
                for (int ox = -1; ox <= 1; ++ox) add(ox, oy);
        }
        for (int cell : cells) {
            if (runs.size() > static_cast<std::size_t>(2 * start[static_cast<std::size_t>(c)]) && runs.back() == cell)
                ++runs.back();   // continues the run
            else {
                runs.push_back(cell);
                runs.push_back(cell + 1);
            }
        }
        start[static_cast<std::size_t>(c) + 1] = static_cast<std::int32_t>(runs.size() / 2);
    }
}

std::int32_t search_pairs(const PairSearchGrid& g, std::size_t i0, std::size_t i1, SimdPath path, std::int32_t* out,
                          std::int32_t* start) {
    return search<false>(g, {i0, i1, start, nullptr}, path, out, 0);
}

NeighbourList::NeighbourList(double width, double height, bool periodic_y, double list_range)
    : width_(width), height_(height), range_(list_range), periodic_y_(periodic_y) {
    // The minimum-image convention below needs every pair within range to have one image only.
    if (width_ < 2.0 * range_)
        throw std::invalid_argument("box.width = " + std::to_string(width_) +
                                    " is too narrow: it must be at least twice the neighbour range " +
                                    std::to_string(range_) + " (contact range + soft.skin)");
    if (periodic_y_ && height_ < 2.0 * range_)
        throw std::invalid_argument("box.height = " + std::to_string(height_) +
                                    " is too low for a periodic box: it must be at least twice the "
                                    "neighbour range " + std::to_string(range_));
}

void NeighbourList::set_simd_path(SimdPath path) {
    if (!simd_path_available(path))
        throw std::invalid_argument(std::string("simd path '") + simd_path_name(path) +
                                    "' is not available: this build or CPU lacks it");
    simd_path_ = path;
}

void NeighbourList::build(const std::vector<double>& x, const std::vector<double>& y) {
    const std::size_t n = x.size();
    ++builds_;
    double ylo = n ? y[0] : 0.0, yhi = ylo;
    if (!periodic_y_)
        for (std::size_t i = 1; i < n; ++i) {
            ylo = std::min(ylo, y[i]);
            yhi = std::max(yhi, y[i]);
        }
    const CellGridShape grid(width_, height_, range_, periodic_y_, ylo, yhi);
    const int ncx = grid.ncx, ncy = grid.ncy, ncell = ncx * ncy;

    // Counting sort of grains into cells; within a cell the grains stay in index order.
    grain_cell_.resize(n);
    grain_slot_.resize(n);
    cell_start_.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
        grain_cell_[i] = grid.cell_of(x[i], y[i]);
        ++cell_start_[grain_cell_[i] + 1];
    }
    for (int c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    cell_grains_.resize(n);
    cell_x_.resize(n);
    cell_y_.resize(n);
    {
        std::vector<std::int32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
        for (std::size_t i = 0; i < n; ++i) {
            const std::int32_t slot = fill[grain_cell_[i]]++;
            cell_grains_[slot] = static_cast<std::int32_t>(i);
            grain_slot_[i] = slot;
            cell_x_[slot] = x[i];
            cell_y_[slot] = y[i];
        }
    }

    stencil_.fit(ncx, ncy, periodic_y_);   // (StencilRuns: the half stencil where it fits)
    PairSearchGrid g(cell_start_, cell_grains_, cell_x_, cell_y_, stencil_, width_, height_, range_, periodic_y_);
    g.grain_cell = grain_cell_.data();
    g.grain_slot = grain_slot_.data();
    partners_.resize(search_cells_bound(g, 0, ncell) + 8);   // the AVX-512 search stores whole vectors at the count
    start_.resize(n + 1);
    const std::int32_t found = search_pairs(g, 0, n, simd_path_, partners_.data(), start_.data());
    canonical_order(n, static_cast<std::size_t>(found));
}

// The pairs found above are rows of the grain whose cell came first in the search, in the
// stencil's cell order, which depends on where the grains were at the build.  Rewritten here
// as (lower index, higher index), rows by the lower index and each row by the higher one: the
// order in which the force loop sums a grain's contacts (soft/pair_forces.hpp) is then that of
// the indices alone, so the forces depend on the set of contacts only, never on the skin, on when
// the list was built, or on how its work is divided.
void NeighbourList::canonical_order(std::size_t n, std::size_t m) {
    // Two stable counting sorts (least significant key first), without a data-dependent branch:
    // by the higher index, then by the lower one.
    lo_.resize(m);
    hi_.resize(m);
    by_hi_lo_.resize(m);
    by_hi_hi_.resize(m);
    count_lo_.assign(n + 1, 0);
    count_hi_.assign(n + 1, 0);
    owners_.resize(m);
    // The arrays through local restrict pointers: through the members, GCC reloaded them in the
    // loops (an int store might have changed a vector's pointer, as far as it could tell).
    std::int32_t* __restrict start = start_.data();
    std::int32_t* __restrict partners = partners_.data();   // the search's rows on entry
    std::int32_t* __restrict owners = owners_.data();
    std::int32_t *__restrict lo = lo_.data(), *__restrict hi = hi_.data();
    std::int32_t *__restrict by_hi_lo = by_hi_lo_.data(), *__restrict by_hi_hi = by_hi_hi_.data();
    std::int32_t *__restrict count_lo = count_lo_.data(), *__restrict count_hi = count_hi_.data();
    // A row's own index is one end of each of its pairs: its two counts are summed in registers
    // and added once, so that only the partners' counts are incremented in memory (incrementing
    // the row's own count entry by entry made each increment wait for the previous one's store).
    for (std::size_t i = 0; i < n; ++i) {
        const auto self = static_cast<std::int32_t>(i);
        std::int32_t self_lo = 0, self_hi = 0;
        for (std::int32_t k = start[i]; k < start[i + 1]; ++k) {
            const std::int32_t j = partners[k];
            const bool up = j > self;
            lo[k] = up ? self : j;
            hi[k] = up ? j : self;
            count_hi[j + 1] += up;
            count_lo[j + 1] += !up;
            self_lo += up;
            self_hi += !up;
        }
        count_lo[i + 1] += self_lo;
        count_hi[i + 1] += self_hi;
    }
    for (std::size_t i = 0; i < n; ++i) {
        count_lo[i + 1] += count_lo[i];
        count_hi[i + 1] += count_hi[i];
    }
    for (std::size_t k = 0; k < m; ++k) {
        const std::int32_t slot = count_hi[hi[k]]++;
        by_hi_lo[slot] = lo[k];
        by_hi_hi[slot] = hi[k];
    }
    for (std::size_t i = 0; i <= n; ++i) start[i] = count_lo[i];
    for (std::size_t k = 0; k < m; ++k) {
        const std::int32_t slot = count_lo[by_hi_lo[k]]++;
        partners[slot] = by_hi_hi[k];
        owners[slot] = by_hi_lo[k];
    }
    partners_.resize(m);
}

}  // namespace sawflow::soft
