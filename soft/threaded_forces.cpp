#include "soft/threaded_forces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "soft/neighbour_list.hpp"
#include "soft/thread_team.hpp"


namespace sawflow::soft {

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
    for (Part& p : parts) p.range_count.assign(static_cast<std::size_t>(team_size), 0);
    block_thread_.clear();
    for (int u = 0; u < team_size; ++u) {
        const GrainSlice sl = grain_slice(n, u, team_size);
        for (std::size_t b0 = sl.begin; b0 < sl.end; b0 += static_cast<std::size_t>(kLedgerBlock)) block_thread_.push_back(u);
    }
    owner.assign(n, 0);
    grain_cell_.resize(n);
    grain_slot_.resize(n);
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
        if (ncx != stencil_ncx_ || ncy != stencil_ncy_) {
            build_stencil_runs(ncx, ncy, periodic_y, half_stencil_fits(ncx, ncy, periodic_y), stencil_start_, stencil_);
            stencil_ncx_ = ncx;
            stencil_ncy_ = ncy;
        }
    }
    team.barrier();
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const std::int32_t slot = p.cell_count[static_cast<std::size_t>(grain_cell_[i])]++;
        cell_grains_[static_cast<std::size_t>(slot)] = static_cast<std::int32_t>(i);
        grain_slot_[i] = slot;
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

    // The pairs, as NeighbourList::build finds them (search_pairs over the grid above, the
    // slice's grains), then put into the list's canonical order -- rows by the lower index, each
    // by the higher -- with NeighbourList::canonical_order's two counting sorts (by the higher
    // index, then by the lower), here in parallel: each thread counts its part of a pass's input
    // per key, every thread turns its key range's counts into slots (the threads' counts in
    // thread order: a stable sort), and each thread moves its part.  The order the pairs were
    // found in does not matter: the result is the unique sorted list.
    PairSearchGrid g;
    g.cell_start = cell_start_.data();
    g.cell_grains = cell_grains_.data();
    g.stencil_start = stencil_start_.data();
    g.stencil = stencil_.data();
    g.grain_cell = grain_cell_.data();
    g.grain_slot = grain_slot_.data();
    g.cell_x = cell_x_.data();
    g.cell_y = cell_y_.data();
    g.width = width;
    g.height = height;
    g.rr_max = range * range;
    g.periodic_y = periodic_y;
    g.half = half_stencil_fits(ncx, ncy, periodic_y);
    const std::size_t bound = search_bound(g, sl.begin, sl.end) + 8;   // (the vector search's room)
    if (p.rows.size() < bound) p.rows.resize(std::max(bound, 2 * p.rows.size()));   // rarely: the size is kept
    p.row_start.resize(sl.end - sl.begin + 1);
    p.row_count = static_cast<std::size_t>(search_pairs(g, sl.begin, sl.end, path, p.rows.data(), p.row_start.data()));

    // Pass 1: by the higher index, over the pairs as found.
    const std::int32_t* found = p.rows.data();
    const std::int32_t* row_start = p.row_start.data();
    p.key_count.assign(n, 0);
    std::fill(p.range_count.begin(), p.range_count.end(), 0);
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const auto self = static_cast<std::int32_t>(i);
        for (std::int32_t k = row_start[i - sl.begin]; k < row_start[i - sl.begin + 1]; ++k) {
            const std::int32_t hi = std::max(self, found[k]);
            ++p.key_count[static_cast<std::size_t>(hi)];
            ++p.range_count[static_cast<std::size_t>(key_thread(hi))];   // (a pair's key range)
        }
    }
    team.barrier();
    std::int64_t total = 0;
    for (const Part& q : parts) total += static_cast<std::int64_t>(q.row_count);
    // The arrays grow (one thread, the others waiting) only when the list outgrows them, which
    // every thread sees alike.
    if (partners.size() < static_cast<std::size_t>(total) || by_hi_lo_.size() < static_cast<std::size_t>(total)) {
        team.barrier();   // every thread has read the sizes
        if (t == 0)
            for (auto* v : {&partners, &owners, &by_hi_lo_, &by_hi_hi_}) v->resize(static_cast<std::size_t>(total));
        team.barrier();
    }
    const KeyChunk chunk = key_slots(t, sl, nullptr);
    team.barrier();
    for (std::size_t i = sl.begin; i < sl.end; ++i) {
        const auto self = static_cast<std::int32_t>(i);
        for (std::int32_t k = row_start[i - sl.begin]; k < row_start[i - sl.begin + 1]; ++k) {
            const std::int32_t j = found[k];
            const bool up = j > self;
            const std::int32_t hi = up ? j : self;
            const std::int32_t slot = p.key_count[static_cast<std::size_t>(hi)]++;
            by_hi_lo_[static_cast<std::size_t>(slot)] = up ? self : j;
            by_hi_hi_[static_cast<std::size_t>(slot)] = hi;
        }
    }
    team.barrier();
    // Pass 2: by the lower index, over this thread's key range of pass 1's output (its pairs of
    // higher index in the slice, which pass 1 put at chunk_begin on).
    const std::int32_t chunk_begin = chunk.begin, chunk_end = chunk.begin + chunk.size;
    p.key_count.assign(n, 0);
    std::fill(p.range_count.begin(), p.range_count.end(), 0);
    for (std::int32_t q = chunk_begin; q < chunk_end; ++q) {
        const std::int32_t lo = by_hi_lo_[static_cast<std::size_t>(q)];
        ++p.key_count[static_cast<std::size_t>(lo)];
        ++p.range_count[static_cast<std::size_t>(key_thread(lo))];
    }
    team.barrier();
    key_slots(t, sl, start.data());
    if (t == T - 1) start[n] = static_cast<std::int32_t>(total);
    team.barrier();
    for (std::int32_t q = chunk_begin; q < chunk_end; ++q) {
        const std::int32_t lo = by_hi_lo_[static_cast<std::size_t>(q)];
        const std::int32_t slot = p.key_count[static_cast<std::size_t>(lo)]++;
        partners[static_cast<std::size_t>(slot)] = by_hi_hi_[static_cast<std::size_t>(q)];
        owners[static_cast<std::size_t>(slot)] = lo;
    }
    team.barrier();
    assign_domains(t, team);
}

// The thread whose grain slice holds grain (key) v: the slices are whole ledger blocks.
int ThreadedForces::key_thread(std::int32_t v) const {
    return block_thread_[static_cast<std::size_t>(v) / static_cast<std::size_t>(kLedgerBlock)];
}

// A counting sort's slots for the keys of thread t's slice (every thread calls it between two
// barriers, after all have counted): the pairs of key v go after those of smaller keys and, for
// each key, thread u's after those of the threads before it.  Each thread's key_count[v] becomes
// its first slot for key v, start[v] (when given) the first slot of key v.  Returns the
// positions the slice's keys take.
ThreadedForces::KeyChunk ThreadedForces::key_slots(int t, GrainSlice sl, std::int32_t* start_out) {
    std::int32_t slot = 0, size = 0;
    for (const Part& q : parts) {
        for (int u = 0; u < t; ++u) slot += q.range_count[static_cast<std::size_t>(u)];
        size += q.range_count[static_cast<std::size_t>(t)];
    }
    const KeyChunk chunk{slot, size};
    for (std::size_t v = sl.begin; v < sl.end; ++v) {
        if (start_out) start_out[v] = slot;
        for (Part& q : parts) {
            const std::int32_t c = q.key_count[v];
            q.key_count[v] = slot;
            slot += c;
        }
    }
    return chunk;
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
