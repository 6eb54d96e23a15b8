#include "soft/threaded_forces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "soft/pair_search.hpp"
#include "soft/thread_team.hpp"

#if SAWFLOW_SIMD_AVX512
#include <immintrin.h>
#endif

namespace sawflow::soft {

namespace {
// One row's search (build, below): search_candidates over the cell runs [runs[2 r],
// runs[2 r + 1]) in order, keeping partners above the row's own index.  out needs 4 entries of
// room past the candidates (the AVX-512 copy stores whole vectors).
template <bool PeriodicY>
std::size_t scan_row(const std::int32_t* runs, int nruns, const std::int32_t* cs, const std::int32_t* cg,
                     const double* cx, const double* cy, double xi, double yi, std::int32_t self, double width,
                     double height, double rr_max, std::int32_t* out, std::size_t m) {
    auto count = static_cast<std::int32_t>(m);
    for (int r = 0; r < nruns; r += 2)
        count = search_candidates<PeriodicY, true>(cs[runs[r]], cs[runs[r + 1]], cx, cy, cg, xi, yi, self, width, height,
                                                   rr_max, out, count);
    return static_cast<std::size_t>(count);
}

#if SAWFLOW_SIMD_AVX512
SAWFLOW_BEGIN_AVX512
#include "soft/pair_search_avx512.inc"

// scan_row on the AVX-512 path: search_candidates4 (NeighbourList's vector search) over each run,
// above the row's own index.  The same row in the same order.
template <bool PeriodicY>
std::size_t scan_row_avx512(const std::int32_t* runs, int nruns, const std::int32_t* cs, const std::int32_t* cg,
                            const double* cx, const double* cy, double xi, double yi, std::int32_t self,
                            double width, double height, double rr_max, std::int32_t* out, std::size_t m) {
    const SearchLanes lanes(width, height, rr_max);
    const __m256d vxi = _mm256_set1_pd(xi), vyi = _mm256_set1_pd(yi);
    const __m128i vself = _mm_set1_epi32(self);
    auto count = static_cast<std::int32_t>(m);
    for (int r = 0; r < nruns; r += 2)
        count = search_candidates4<PeriodicY, true>(lanes, cs[runs[r]], cs[runs[r + 1]], cx, cy, cg, vxi, vyi, vself,
                                                    out, count);
    return static_cast<std::size_t>(count);
}
SAWFLOW_END_AVX512
#endif

using ScanRow = std::size_t (*)(const std::int32_t*, int, const std::int32_t*, const std::int32_t*, const double*,
                                const double*, double, double, std::int32_t, double, double, double, std::int32_t*,
                                std::size_t);

ScanRow select_scan_row(bool periodic_y, SimdPath path) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512) return periodic_y ? scan_row_avx512<true> : scan_row_avx512<false>;
#endif
    (void)path;
    return periodic_y ? scan_row<true> : scan_row<false>;
}
}  // namespace

void ThreadedForces::configure(int team_size, std::size_t n, double width_, double height_, bool periodic_y_,
                               double list_range) {
    threads = team_size;
    width = width_;
    height = height_;
    periodic_y = periodic_y_;
    range = list_range;
    parts.resize(static_cast<std::size_t>(team_size));
    for (Part& p : parts) {
        for (auto* v : {&p.fx, &p.fy, &p.fdx, &p.fdy, &p.torque, &p.fgtx, &p.fgty}) v->assign(n, 0.0);
        p.own_by.resize(static_cast<std::size_t>(team_size));
        p.halo_for.resize(static_cast<std::size_t>(team_size));
    }
    owner.assign(n, 0);
    grain_cell_.resize(n);
    cell_grains_.resize(n);
    cell_x_.resize(n);
    cell_y_.resize(n);
    start.assign(n + 1, 0);
}

void ThreadedForces::build(int t, ThreadTeam& team, const double* x, const double* y, std::size_t n, SimdPath path) {
    const int T = threads;
    Part& p = parts[static_cast<std::size_t>(t)];
    const GrainSlice sl = grain_slice(n, t, T);

    // The grid of NeighbourList::build: columns at least the list range wide, rows the range
    // high over the grains' extent (or the periodic height).
    p.ylo = std::numeric_limits<double>::infinity();
    p.yhi = -std::numeric_limits<double>::infinity();
    if (!periodic_y)
        for (std::size_t i = sl.begin; i < sl.end; ++i) {
            p.ylo = std::min(p.ylo, y[i]);
            p.yhi = std::max(p.yhi, y[i]);
        }
    team.barrier();
    const int ncx = std::max(1, static_cast<int>(std::floor(width / range)));
    const double cwx = width / ncx;
    double ymin = 0.0, cwy;
    int ncy;
    if (periodic_y) {
        ncy = std::max(1, static_cast<int>(std::floor(height / range)));
        cwy = height / ncy;
    } else {
        double ylo = std::numeric_limits<double>::infinity(), yhi = -ylo;
        for (const Part& q : parts) {
            ylo = std::min(ylo, q.ylo);
            yhi = std::max(yhi, q.yhi);
        }
        if (n == 0) ylo = yhi = 0.0;
        ymin = ylo;
        ncy = std::max(1, static_cast<int>(std::ceil((yhi - ylo) / range + 1e-9)));
        cwy = range;
    }
    const int ncell = ncx * ncy;

    // Cells of the slice's grains and this thread's count per cell.
    p.cell_count.assign(static_cast<std::size_t>(ncell), 0);
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const int cx = std::clamp(static_cast<int>(x[i] / cwx), 0, ncx - 1);
        const int cy = std::clamp(static_cast<int>((y[i] - ymin) / cwy), 0, ncy - 1);
        grain_cell_[i] = cx + ncx * cy;
        ++p.cell_count[static_cast<std::size_t>(grain_cell_[i])];
    }
    team.barrier();
    if (t == 0) {   // cell starts, and each thread's first slot in every cell
        ncx_ = ncx;
        ncy_ = ncy;
        cell_start_.resize(static_cast<std::size_t>(ncell) + 1);
        std::int32_t run = 0;
        for (int c = 0; c < ncell; ++c) {
            cell_start_[static_cast<std::size_t>(c)] = run;
            for (Part& q : parts) {
                const std::int32_t k = q.cell_count[static_cast<std::size_t>(c)];
                q.cell_count[static_cast<std::size_t>(c)] = run;
                run += k;
            }
        }
        cell_start_[static_cast<std::size_t>(ncell)] = run;
        assign_columns(n);
    }
    team.barrier();
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const std::int32_t slot = p.cell_count[static_cast<std::size_t>(grain_cell_[i])]++;
        cell_grains_[static_cast<std::size_t>(slot)] = static_cast<std::int32_t>(i);
        cell_x_[static_cast<std::size_t>(slot)] = x[i];
        cell_y_[static_cast<std::size_t>(slot)] = y[i];
    }
    // The slice's owners (the strips are known once the cells are).
    for (auto& v : p.own_by) v.clear();
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const std::int32_t o = column_owner_[static_cast<std::size_t>(grain_cell_[i] % ncx_)];
        owner[i] = o;
        p.own_by[static_cast<std::size_t>(o)].push_back(static_cast<std::int32_t>(i));
    }
    team.barrier();

    // Rows of the slice: partners j > i within the range in the 3 x 3 cells around i's cell
    // (each cell once: narrow grids fold the stencil onto itself), sorted.  The distances as in
    // NeighbourList::collect_pairs (its minimum image; r^2 is the same for (i, j) and (j, i)).
    const std::int32_t *cs = cell_start_.data(), *cg = cell_grains_.data();
    const double *cx_ = cell_x_.data(), *cy_ = cell_y_.data();
    const double rr_max = range * range;
    const ScanRow scan = select_scan_row(periodic_y, path);
    std::size_t used = 0;   // entries of p.rows filled (its size is a capacity)
    p.row_len.resize(sl.end - sl.begin);
    std::int32_t runs[12];
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const int c = grain_cell_[i], cx = c % ncx, cy = c / ncx;
        int nruns = 0;
        int rows_seen[3];
        int nrows = 0;
        for (int oy = -1; oy <= 1; ++oy) {
            int r = cy + oy;
            if (periodic_y) r = (r + ncy) % ncy;
            else if (r < 0 || r >= ncy) continue;
            if (std::find(rows_seen, rows_seen + nrows, r) != rows_seen + nrows) continue;
            rows_seen[nrows++] = r;
            const int row0 = r * ncx;
            if (ncx < 3) {
                runs[nruns++] = row0;
                runs[nruns++] = row0 + ncx;
            } else if (cx == 0) {
                runs[nruns++] = row0;
                runs[nruns++] = row0 + 2;
                runs[nruns++] = row0 + ncx - 1;
                runs[nruns++] = row0 + ncx;
            } else if (cx == ncx - 1) {
                runs[nruns++] = row0 + ncx - 2;
                runs[nruns++] = row0 + ncx;
                runs[nruns++] = row0;
                runs[nruns++] = row0 + 1;
            } else {
                runs[nruns++] = row0 + cx - 1;
                runs[nruns++] = row0 + cx + 2;
            }
        }
        const std::size_t row_begin = used;
        std::size_t bound = row_begin + 4;   // (the vector search's room)
        for (int r = 0; r < nruns; r += 2) bound += static_cast<std::size_t>(cs[runs[r + 1]] - cs[runs[r]]);
        if (p.rows.size() < bound) p.rows.resize(std::max(bound, 2 * p.rows.size()));   // rarely: the size is kept
        std::int32_t* out = p.rows.data();
        const std::size_t m = scan(runs, nruns, cs, cg, cx_, cy_, x[i], y[i], static_cast<std::int32_t>(i), width,
                                   height, rr_max, out, row_begin);
        // Insertion sort: a row holds a few partners.
        for (std::size_t a = row_begin + 1; a < m; ++a) {
            const std::int32_t v = out[a];
            std::size_t b = a;
            for (; b > row_begin && out[b - 1] > v; --b) out[b] = out[b - 1];
            out[b] = v;
        }
        used = m;
        p.row_len[i - sl.begin] = static_cast<std::int32_t>(m - row_begin);
    }
    p.row_count = used;
    team.barrier();
    // The list's size; the arrays grow (one thread, the others waiting) only when it outgrows
    // them, which every thread sees alike.
    std::int64_t total = 0;
    for (const Part& q : parts) total += static_cast<std::int64_t>(q.row_count);
    if (partners.size() < static_cast<std::size_t>(total) || owners.size() < static_cast<std::size_t>(total)) {
        team.barrier();   // every thread has read the sizes
        if (t == 0) {
            partners.resize(static_cast<std::size_t>(total));
            owners.resize(static_cast<std::size_t>(total));
        }
        team.barrier();
    }
    {
        std::int32_t k = 0;
        for (int u = 0; u < t; ++u) k += static_cast<std::int32_t>(parts[static_cast<std::size_t>(u)].row_count);
        std::copy(p.rows.begin(), p.rows.begin() + static_cast<std::ptrdiff_t>(p.row_count), partners.begin() + k);
        for (std::size_t i = sl.begin; i < sl.end; ++i) {
            start[i] = k;
            const std::int32_t end = k + p.row_len[i - sl.begin];
            std::fill(owners.begin() + k, owners.begin() + end, static_cast<std::int32_t>(i));
            k = end;
        }
        if (t == T - 1) start[n] = static_cast<std::int32_t>(total);
    }
    team.barrier();
    assign_domains(t, team);
}

// The strips: each column of cells to the thread whose share of the grains (in x order) holds
// the column's middle grain, so that the strips hold equal counts to a column.
void ThreadedForces::assign_columns(std::size_t n) {
    const int T = threads;
    column_owner_.assign(static_cast<std::size_t>(ncx_), 0);
    std::int64_t before = 0;
    for (int cx = 0; cx < ncx_; ++cx) {
        std::int64_t count = 0;
        for (int cy = 0; cy < ncy_; ++cy) {
            const int c = cx + ncx_ * cy;
            count += cell_start_[static_cast<std::size_t>(c) + 1] - cell_start_[static_cast<std::size_t>(c)];
        }
        const std::int64_t middle = before + count / 2;
        column_owner_[static_cast<std::size_t>(cx)] =
            n ? static_cast<std::int32_t>(std::min<std::int64_t>(T - 1, middle * T / static_cast<std::int64_t>(n))) : 0;
        before += count;
    }
}

// Thread t's own grains (ascending), the rows of its own that list other threads' grains
// (halo_for), then its visit list and entries (owner and own_by are set, the list complete).
void ThreadedForces::assign_domains(int t, ThreadTeam& team) {
    Part& p = parts[static_cast<std::size_t>(t)];
    p.own.clear();
    for (const Part& q : parts) {
        const auto& v = q.own_by[static_cast<std::size_t>(t)];
        p.own.insert(p.own.end(), v.begin(), v.end());
    }
    for (auto& v : p.halo_for) v.clear();
    for (const std::int32_t i : p.own)
        for (std::int32_t k = start[i]; k < start[i + 1]; ++k) {
            const std::int32_t u = owner[partners[k]];
            std::vector<std::int32_t>& h = p.halo_for[static_cast<std::size_t>(u)];
            if (u != t && (h.empty() || h.back() != i)) h.push_back(i);
        }
    team.barrier();
    std::vector<std::int32_t>& visit = p.visit;
    visit.clear();
    for (const Part& q : parts)
        for (const std::int32_t i : q.halo_for[static_cast<std::size_t>(t)]) visit.push_back(2 * i);
    std::sort(visit.begin(), visit.end());
    const std::size_t halo = visit.size();
    for (const std::int32_t i : p.own) visit.push_back(2 * i + 1);
    std::inplace_merge(visit.begin(), visit.begin() + static_cast<std::ptrdiff_t>(halo), visit.end());
    p.entries.clear();
    for (const std::int32_t v : visit) {
        const std::int32_t i = v >> 1;
        const bool own_row = (v & 1) != 0;
        for (std::int32_t k = start[i]; k < start[i + 1]; ++k) {
            const bool own_partner = owner[partners[k]] == t;
            if (own_row || own_partner)
                p.entries.push_back(4u * static_cast<std::uint32_t>(k) + (own_row ? 2u : 0u) + (own_partner ? 1u : 0u));
        }
    }
}

}  // namespace sawflow::soft
