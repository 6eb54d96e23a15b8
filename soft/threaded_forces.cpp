#include "soft/threaded_forces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "soft/neighbour_list.hpp"
#include "soft/thread_team.hpp"

namespace sawflow::soft {

void ThreadedForces::configure(int team_size, std::size_t n, double width_, double height_, bool periodic_y_,
                               double list_range, std::int64_t block_, bool strips_at_slices_) {
    threads = team_size;
    width = width_;
    height = height_;
    periodic_y = periodic_y_;
    range = list_range;
    block = block_;
    strips_at_slices = strips_at_slices_;
    parts.resize(static_cast<std::size_t>(team_size));
    for (Part& p : parts) p.own_by.resize(static_cast<std::size_t>(team_size));
    std::vector<std::size_t> bounds(static_cast<std::size_t>(team_size) + 1, 0);
    for (int u = 0; u < team_size; ++u) bounds[static_cast<std::size_t>(u) + 1] = grain_slice(n, u, team_size, block).end;
    set_bounds(bounds);
    for (Part& p : parts) p.busy = 0.0;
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
    const GrainSlice sl = slice(t);

    // NeighbourList's grid (CellGridShape), over the grains' extent in y.
    p.ylo = std::numeric_limits<double>::infinity();
    p.yhi = -std::numeric_limits<double>::infinity();
    if (!periodic_y)
        for (std::size_t i = sl.begin; i < sl.end; ++i) {
            p.ylo = std::min(p.ylo, y[i]);
            p.yhi = std::max(p.yhi, y[i]);
        }
    team.barrier();
    double ylo = std::numeric_limits<double>::infinity(), yhi = -ylo;
    for (const Part& q : parts) {
        ylo = std::min(ylo, q.ylo);
        yhi = std::max(yhi, q.yhi);
    }
    if (n == 0) ylo = yhi = 0.0;
    const CellGridShape grid(width, height, range, periodic_y, ylo, yhi);
    const int ncx = grid.ncx, ncy = grid.ncy, ncell = ncx * ncy;

    // Cells of the slice's grains and this thread's count per cell.
    p.cell_count.assign(static_cast<std::size_t>(ncell), 0);
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        grain_cell_[i] = grid.cell_of(x[i], y[i]);
        ++p.cell_count[static_cast<std::size_t>(grain_cell_[i])];
    }
    team.barrier();
    if (t == 0) {   // cell starts, the strips, the stencil
        ncx_ = ncx;
        ncy_ = ncy;
        cell_start_.resize(static_cast<std::size_t>(ncell) + 1);
        cell_fill_.resize(static_cast<std::size_t>(ncell));
        std::int32_t run = 0;
        for (int c = 0; c < ncell; ++c) {
            cell_start_[static_cast<std::size_t>(c)] = run;
            cell_fill_[static_cast<std::size_t>(c)] = run;
            for (const Part& q : parts) run += q.cell_count[static_cast<std::size_t>(c)];
        }
        cell_start_[static_cast<std::size_t>(ncell)] = run;
        assign_columns(n);
        stencil_.fit(ncx, ncy, periodic_y);
    }
    team.barrier();
    // The slice's owners (the strips are known once the cells are).
    for (auto& v : p.own_by) v.clear();
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const std::int32_t o = column_owner_[static_cast<std::size_t>(grain_cell_[i] % ncx_)];
        owner[i] = o;
        p.own_by[static_cast<std::size_t>(o)].push_back(static_cast<std::int32_t>(i));
    }
    team.barrier();
    // Each thread fills the cells of its own strip, with its own grains in ascending order (as
    // NeighbourList: a cell's grains in index order), so that no cache line of the cell arrays
    // is written by two threads but at the strips' edges.
    p.own.clear();
    for (const Part& q : parts) {
        const auto& v = q.own_by[static_cast<std::size_t>(t)];
        p.own.insert(p.own.end(), v.begin(), v.end());
    }
    for (const std::int32_t i : p.own) {
        const std::int32_t slot = cell_fill_[static_cast<std::size_t>(grain_cell_[i])]++;
        cell_grains_[static_cast<std::size_t>(slot)] = i;
        cell_x_[static_cast<std::size_t>(slot)] = x[i];
        cell_y_[static_cast<std::size_t>(slot)] = y[i];
    }
    team.barrier();

    // The pairs, found by NeighbourList's search from the cells of this thread's strip
    // (search_cells), then put into the list's canonical order -- rows by the lower index, each
    // by the higher -- by NeighbourList::canonical_order's two counting sorts: each thread takes
    // the pairs whose lower index is in its grain slice (so that it writes one contiguous part
    // of the list) from every thread, sorts them by the higher index and then, stably, by the
    // lower one.  The order the pairs were found in does not matter: the result is the unique
    // sorted list.
    const PairSearchGrid g(cell_start_, cell_grains_, cell_x_, cell_y_, stencil_, width, height, range, periodic_y);
    int cx0 = ncx, cx1 = 0;   // the strip's columns [cx0, cx1) (column_owner_ ascends)
    for (int cx = 0; cx < ncx; ++cx)
        if (column_owner_[static_cast<std::size_t>(cx)] == t) {
            cx0 = std::min(cx0, cx);
            cx1 = cx + 1;
        }
    std::size_t bound = 8;   // (the vector search's room)
    for (int r = 0; r < ncy && cx0 < cx1; ++r) bound += search_cells_bound(g, r * ncx + cx0, r * ncx + cx1);
    if (p.found_lo.size() < bound) {   // rarely: the sizes are kept
        p.found_lo.resize(std::max(bound, 2 * p.found_lo.size()));
        p.found_hi.resize(p.found_lo.size());
    }
    std::int32_t found = 0;
    for (int r = 0; r < ncy && cx0 < cx1; ++r)
        found = search_cells(g, r * ncx + cx0, r * ncx + cx1, path, p.found_lo.data(), p.found_hi.data(), found);
    // By destination (the thread whose slice holds the lower index).  The order within a
    // destination does not matter (the sort below makes the unique order), so the pairs are
    // taken four interleaved streams at a time, each with its own counts and cursors: one
    // count or cursor would make every pair's increment wait for the previous one's.
    constexpr int kStreams = 4;
    p.stream_count.assign(static_cast<std::size_t>(kStreams * T), 0);
    std::int32_t* count = p.stream_count.data();   // [stream * T + destination]
    const std::int32_t* flo = p.found_lo.data();
    for (std::int32_t k = 0; k < found; ++k) ++count[(k % kStreams) * T + key_thread(flo[k])];
    p.dest_start.assign(static_cast<std::size_t>(T) + 1, 0);
    {
        std::int32_t run = 0;
        for (int u = 0; u < T; ++u) {
            p.dest_start[static_cast<std::size_t>(u)] = run;
            for (int r = 0; r < kStreams; ++r) {
                const std::int32_t c = count[r * T + u];
                count[r * T + u] = run;   // now the stream's cursor
                run += c;
            }
        }
        p.dest_start[static_cast<std::size_t>(T)] = run;
    }
    if (p.by_dest_lo.size() < static_cast<std::size_t>(found)) {
        p.by_dest_lo.resize(std::max(static_cast<std::size_t>(found), 2 * p.by_dest_lo.size()));
        p.by_dest_hi.resize(p.by_dest_lo.size());
    }
    for (std::int32_t k = 0; k < found; ++k) {
        const std::int32_t slot = count[(k % kStreams) * T + key_thread(flo[k])]++;
        p.by_dest_lo[static_cast<std::size_t>(slot)] = flo[k];
        p.by_dest_hi[static_cast<std::size_t>(slot)] = p.found_hi[static_cast<std::size_t>(k)];
    }
    p.row_count = static_cast<std::size_t>(found);
    team.barrier();

    std::int64_t total = 0, before = 0, mine = 0;
    for (const Part& q : parts) {
        total += static_cast<std::int64_t>(q.row_count);
        before += q.dest_start[static_cast<std::size_t>(t)];
        mine += q.dest_start[static_cast<std::size_t>(t) + 1] - q.dest_start[static_cast<std::size_t>(t)];
    }
    // The list's arrays grow (one thread, the others waiting) only when it outgrows them, which
    // every thread sees alike.
    if (partners.size() < static_cast<std::size_t>(total)) {
        team.barrier();   // every thread has read the sizes
        if (t == 0) {
            partners.resize(static_cast<std::size_t>(total));
            owners.resize(static_cast<std::size_t>(total));
        }
        team.barrier();
    }
    // Sort pass 1, by the higher index (above the slice's first grain): the pairs from every
    // thread, in thread order.
    const std::size_t kb = sl.begin, ke = sl.end, nkeys_hi = n - kb;
    p.key_count.assign(std::max(nkeys_hi, ke - kb) + 1, 0);
    for (const Part& q : parts)
        for (std::int32_t k = q.dest_start[t]; k < q.dest_start[t + 1]; ++k)
            ++p.key_count[static_cast<std::size_t>(q.by_dest_hi[static_cast<std::size_t>(k)]) - kb];
    {
        std::int32_t run = 0;
        for (std::size_t v = 0; v < nkeys_hi; ++v) {
            const std::int32_t c = p.key_count[v];
            p.key_count[v] = run;
            run += c;
        }
    }
    if (p.sorted_lo.size() < static_cast<std::size_t>(mine)) {
        p.sorted_lo.resize(std::max(static_cast<std::size_t>(mine), 2 * p.sorted_lo.size()));
        p.sorted_hi.resize(p.sorted_lo.size());
    }
    for (const Part& q : parts)
        for (std::int32_t k = q.dest_start[t]; k < q.dest_start[t + 1]; ++k) {
            const std::int32_t hi = q.by_dest_hi[static_cast<std::size_t>(k)];
            const std::int32_t slot = p.key_count[static_cast<std::size_t>(hi) - kb]++;
            p.sorted_lo[static_cast<std::size_t>(slot)] = q.by_dest_lo[static_cast<std::size_t>(k)];
            p.sorted_hi[static_cast<std::size_t>(slot)] = hi;
        }
    // Pass 2, stably by the lower index, into the slice's part of the list.
    std::fill(p.key_count.begin(), p.key_count.begin() + static_cast<std::ptrdiff_t>(ke - kb), 0);
    for (std::int64_t k = 0; k < mine; ++k) ++p.key_count[static_cast<std::size_t>(p.sorted_lo[static_cast<std::size_t>(k)]) - kb];
    {
        auto run = static_cast<std::int32_t>(before);
        for (std::size_t v = kb; v < ke; ++v) {
            start[v] = run;
            const std::int32_t c = p.key_count[v - kb];
            p.key_count[v - kb] = run;
            run += c;
        }
        if (t == T - 1) start[n] = static_cast<std::int32_t>(total);
    }
    for (std::int64_t k = 0; k < mine; ++k) {
        const std::int32_t lo = p.sorted_lo[static_cast<std::size_t>(k)];
        const std::int32_t slot = p.key_count[static_cast<std::size_t>(lo) - kb]++;
        partners[static_cast<std::size_t>(slot)] = p.sorted_hi[static_cast<std::size_t>(k)];
        owners[static_cast<std::size_t>(slot)] = lo;
    }
    sort_entries(t, static_cast<std::size_t>(before), static_cast<std::size_t>(before + mine));
    team.barrier();
    gather_entries(t);
}

void ThreadedForces::set_bounds(const std::vector<std::size_t>& bounds) {
    bounds_ = bounds;
    block_thread_.clear();
    for (int u = 0; u < threads; ++u)
        for (std::size_t b0 = bounds_[static_cast<std::size_t>(u)]; b0 < bounds_[static_cast<std::size_t>(u) + 1];
             b0 += static_cast<std::size_t>(block))
            block_thread_.push_back(u);
}

void ThreadedForces::rebalance(std::size_t n) {
    const int T = threads;
    const auto blk = static_cast<std::size_t>(block);
    const std::size_t nb = (n + blk - 1) / blk;
    if (!strips_at_slices || T < 2 || nb < static_cast<std::size_t>(T)) return;
    // Measured over at least a millisecond per thread, so that one step's jitter does not steer.
    double rate_sum = 0.0;
    std::vector<double> rate(static_cast<std::size_t>(T));
    for (int u = 0; u < T; ++u) {
        const Part& p = parts[static_cast<std::size_t>(u)];
        const GrainSlice sl = slice(u);
        if (!(p.busy > 1e-3)) return;
        rate[static_cast<std::size_t>(u)] = static_cast<double>(sl.end - sl.begin) / p.busy;
        rate_sum += rate[static_cast<std::size_t>(u)];
    }
    std::vector<std::size_t> bounds(static_cast<std::size_t>(T) + 1, 0);
    double share_end = 0.0;   // the new slices' ends, in grains, before rounding
    for (int u = 0; u + 1 < T; ++u) {
        const GrainSlice sl = slice(u);
        const double now = static_cast<double>(sl.end - sl.begin);
        const double even = static_cast<double>(n) * rate[static_cast<std::size_t>(u)] / rate_sum;
        share_end += now + 0.5 * (even - now);
        // The nearest block boundary, leaving every thread one block at least.
        const auto b = static_cast<std::size_t>(std::llround(share_end / static_cast<double>(blk)));
        const std::size_t lo = bounds[static_cast<std::size_t>(u)] / blk + 1, hi = nb - static_cast<std::size_t>(T - 1 - u);
        bounds[static_cast<std::size_t>(u) + 1] = std::min(n, std::clamp(b, lo, hi) * blk);
    }
    bounds[static_cast<std::size_t>(T)] = n;
    set_bounds(bounds);
    for (Part& p : parts) p.busy = 0.0;
}

// The thread whose grain slice holds grain (key) v: the slices are whole ledger blocks.
int ThreadedForces::key_thread(std::int32_t v) const {
    return block_thread_[static_cast<std::size_t>(v) / static_cast<std::size_t>(block)];
}

// The strips: each column of cells to the thread whose share of the grains (in x order) holds
// the column's middle grain, so that the strips hold equal counts to a column; with
// strips_at_slices the share is the thread's grain slice, which in the engine's spatial order
// (grains numbered column by column) makes the strip and the slice the same grains to a column.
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
        if (n == 0) column_owner_[static_cast<std::size_t>(cx)] = 0;
        else if (strips_at_slices)
            column_owner_[static_cast<std::size_t>(cx)] =
                key_thread(static_cast<std::int32_t>(std::min<std::int64_t>(middle, static_cast<std::int64_t>(n) - 1)));
        else
            column_owner_[static_cast<std::size_t>(cx)] =
                static_cast<std::int32_t>(std::min<std::int64_t>(T - 1, middle * T / static_cast<std::int64_t>(n)));
        before += count;
    }
}

// The entries of this thread's part of the list, [k0, k1) (its slice's rows, written by it; the
// owners set): each entry k to its row's owner as 4 k + 2 (+ 1 when the partner is the same
// thread's) and, when the partner's owner differs, to it as 4 k + 1 (ThreadedForces::Part::
// entries), in list order per destination.  Without a branch: an entry is written to both
// destinations and the partner's count advances only when it differs (a write to the same
// destination lands one past the row's and is overwritten next).
void ThreadedForces::sort_entries(int t, std::size_t k0, std::size_t k1) {
    Part& p = parts[static_cast<std::size_t>(t)];
    const auto T = static_cast<std::size_t>(threads);
    p.entries_to.resize(T);
    p.entries_to_count.assign(T, 0);
    for (auto& v : p.entries_to)
        if (v.size() < k1 - k0 + 1) v.resize(std::max(k1 - k0 + 1, 2 * v.size()));
    std::vector<std::uint32_t*> dest(T);   // (once per build: no stack buffer needed)
    for (std::size_t u = 0; u < T; ++u) dest[u] = p.entries_to[u].data();
    std::size_t* count = p.entries_to_count.data();
    const std::int32_t *own = owner.data(), *rows = owners.data(), *cols = partners.data();
    for (std::size_t k = k0; k < k1; ++k) {
        const auto r = static_cast<std::size_t>(own[rows[k]]), c = static_cast<std::size_t>(own[cols[k]]);
        const auto e = 4u * static_cast<std::uint32_t>(k);
        dest[r][count[r]++] = e + 2u + static_cast<std::uint32_t>(c == r);
        dest[c][count[c]] = e + 1u;
        count[c] += c != r;
    }
}

// Thread t's entries: what every thread's sort_entries sent it, in thread order, which is list
// order (the threads' parts of the list follow one another).
void ThreadedForces::gather_entries(int t) {
    Part& p = parts[static_cast<std::size_t>(t)];
    std::size_t total = 0;
    for (const Part& q : parts) total += q.entries_to_count[static_cast<std::size_t>(t)];
    p.entries.resize(total);
    std::uint32_t* e = p.entries.data();
    for (const Part& q : parts) {
        const std::size_t c = q.entries_to_count[static_cast<std::size_t>(t)];
        std::copy(q.entries_to[static_cast<std::size_t>(t)].begin(),
                  q.entries_to[static_cast<std::size_t>(t)].begin() + static_cast<std::ptrdiff_t>(c), e);
        e += c;
    }
}

}  // namespace sawflow::soft
