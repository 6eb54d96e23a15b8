// The soft engine's contact forces on a team of threads (soft/thread_team.hpp), over spatial
// domains, with every grain's force summed in exactly the order of the serial kernel
// (pair_forces.hpp), so the forces -- and the trajectory -- are the same bit for bit whatever
// the number of threads (tests/cpp/test_soft_threads.cpp).
//
// The serial kernel's sum for grain g, in order: the j-side shares -f(i, g) of the rows i < g
// that list g (ascending i), then g's own row sum (accumulated from 0 over its row, added once),
// then its base contacts.  Here
//   domains  at every list build the box is cut into one strip of whole cell columns per thread,
//            with equal numbers of grains (in the engine's spatial order: ending where the
//            threads' grain slices end, which rebalance moves on measured times); a thread owns
//            the grains in its strip.  Its entries
//            are the list entries whose row or partner it owns, in list order: its own rows and
//            its halo -- the rows of other strips that list one of its own -- in ascending index
//            order;
//   forces   each thread walks its entries in that order with the serial kernel's three
//            passes (filter, vectorised pair_force, sums): for its own rows it accumulates the
//            row sum and subtracts the j-side share from partners it owns; for a halo row only
//            the j-side shares of partners it owns.  A grain's j-side shares therefore arrive in
//            ascending i, before its own row, as in the serial loop.  A pair across a strip
//            boundary is evaluated twice, with the same call on the same operands (the same
//            bits); a strip boundary crosses a few grains per layer, so that is a fraction of a
//            per cent of the pairs in a wide layer.  Then each owned grain's base contacts
//            (base_contacts over the owned list).  Results go straight into the engine's
//            arrays, at the thread's own grains alone.  A layer in the engine's spatial order
//            (soft_engine.cpp, `order`: every layer the team splits, by default) has each strip
//            as one contiguous range of grains, so that only the lines at a strip's two ends
//            are written by two threads;
//   list     the neighbour list itself, built in parallel on NeighbourList's grid and with its
//            search (search_cells: each thread fills and searches the cells of its own strip, so
//            that no cache line of the cell arrays is written by two threads but at the strips'
//            edges), then put into the canonical order by NeighbourList::canonical_order's two
//            counting sorts, each thread sorting the pairs whose lower index is in its index
//            slice and writing that contiguous part of the list: the set of pairs and the order
//            of NeighbourList, so the same list entry for entry (test_soft_threads.cpp checks
//            it).  Each thread then sends its part's entries to the threads that evaluate them
//            (sort_entries) and takes its own from every thread's (gather_entries), so that no
//            thread scans the whole list.
// The elastic energy and the deepest-overlap report are not made here: the engine reruns the
// serial kernel when the ledger asks for the energy (once a cycle) or an overlap was seen.
#pragma once

#include <cstdint>
#include <vector>

#include "soft/pair_forces.hpp"

namespace sawflow::soft {

class ThreadTeam;

// Grains are divided into slices of whole blocks of `block` grains: the engine's ledger sums
// are accumulated per block and the blocks' sums added in block order, so that they do not
// depend on how many threads there are (one block for up to `block` grains: the plain serial
// sum).  kLedgerBlock in the user's order; kSpatialLedgerBlock for a layer in the engine's
// spatial order, whose threads' slices then end within kSpatialLedgerBlock / 2 grains of their
// strips' ends (a block's sum is one thread's: the slices are whole blocks).
constexpr std::int64_t kLedgerBlock = 1024;
constexpr std::int64_t kSpatialLedgerBlock = 256;

struct GrainSlice {
    std::size_t begin, end;
};

// Thread t's slice of [0, n) among `threads`: blocks [nb t / threads, nb (t + 1) / threads).
inline GrainSlice grain_slice(std::size_t n, int t, int threads, std::int64_t block) {
    const auto nb = static_cast<std::int64_t>((static_cast<std::int64_t>(n) + block - 1) / block);
    const std::int64_t b0 = nb * t / threads, b1 = nb * (t + 1) / threads;
    return {static_cast<std::size_t>(std::min<std::int64_t>(static_cast<std::int64_t>(n), b0 * block)),
            static_cast<std::size_t>(std::min<std::int64_t>(static_cast<std::int64_t>(n), b1 * block))};
}

struct ThreadedForces {
    // Each thread's output: the forces of its own grains, written into the engine's arrays at
    // those grains alone; its base contacts' records and terms (in grain order); an overlap flag.
    struct Part {
        std::vector<BaseContactDissipation> records;
        std::vector<BaseContactTerms> terms;
        std::size_t count = 0;
        bool overlap = false;
        // Domains: own grains (ascending; own_by[u]: those of thread u's slice); entries: the
        // list entries k this thread evaluates, in list order (rows ascending), as 4 k + 2 (an
        // own row) + 1 (the partner is its own): own rows whole, the others' rows only their
        // entries with an own partner (halo rows).
        std::vector<std::int32_t> own;
        std::vector<std::uint32_t> entries;
        std::vector<std::vector<std::int32_t>> own_by;
        // List build (the vectors' sizes are capacities): this thread's cell counts; the pairs
        // its strip's grains found (found_lo, found_hi: row_count of them), by the thread whose
        // slice holds the lower index (by_dest_*: thread u's in [dest_start[u], dest_start[u +
        // 1]); stream_count: the counts and cursors of that distribution); the pairs of its own
        // slice sorted by the higher index (sorted_*); a counting sort's counts per key (then
        // slots).
        std::vector<std::int32_t> cell_count, found_lo, found_hi, by_dest_lo, by_dest_hi, dest_start, stream_count;
        std::vector<std::int32_t> sorted_lo, sorted_hi, key_count;
        // The entries of this thread's part of the list by the thread they go to
        // (sort_entries; the sizes are capacities, the counts in entries_to_count).
        std::vector<std::vector<std::uint32_t>> entries_to;
        std::vector<std::size_t> entries_to_count;
        std::size_t row_count = 0;
        double ylo = 0.0, yhi = 0.0;
        // Seconds this thread spent on its own share (drift, forces, kick) since the latest
        // rebalance (the engine measures it; rebalance reads it).
        double busy = 0.0;
    };

    int threads = 1;
    std::vector<Part> parts;
    std::vector<std::int32_t> owner;   // per grain, the thread owning it since the latest build

    // The neighbour list (NeighbourList's, entry for entry).
    std::vector<std::int32_t> start, partners, owners;   // owners: the row of each entry

    // Box and list range, the ledger block, and whether the strips end where the slices do (set
    // by configure).
    double width = 0.0, height = 0.0, range = 0.0;
    bool periodic_y = false;
    std::int64_t block = kLedgerBlock;
    bool strips_at_slices = false;

    // strips_at_slices: a layer in the engine's spatial order (grains numbered column by column),
    // where cutting the strips at the grain slices' ends makes each thread's strip, list rows,
    // drift and kick the same range of grains; otherwise each strip holds an equal share.
    void configure(int team_size, std::size_t n, double width, double height, bool periodic_y, double list_range,
                   std::int64_t block, bool strips_at_slices);
    // Thread t's grain slice: whole blocks, grain_slice's until a rebalance moves them.
    GrainSlice slice(int t) const { return {bounds_[static_cast<std::size_t>(t)], bounds_[static_cast<std::size_t>(t) + 1]}; }
    // With strips_at_slices (where the slices are also the strips): the slices resized so that
    // each thread's share follows the speed its parts' busy times show (a thread slowed by
    // anything -- another process on its core, a slower core -- gets fewer grains), halfway
    // towards the even finish, in whole blocks, every thread at least one block; the busy times
    // start again.  Before a build, by one thread, between barriers.  The bits do not depend on
    // the slices.
    void rebalance(std::size_t n);
    // The slices' ends, T + 1 multiples of block (the last n), for tests and benches.
    void set_bounds(const std::vector<std::size_t>& bounds);
    // The list for positions x, y (every thread of the team calls it; barriers inside), then the
    // domains and entries; the pairs searched by that copy of the loop (the same list).
    void build(int t, ThreadTeam& team, const double* x, const double* y, std::size_t n, SimdPath path);
    bool any_overlap() const {
        for (const Part& p : parts)
            if (p.overlap) return true;
        return false;
    }

private:
    int key_thread(std::int32_t v) const;
    void assign_columns(std::size_t n);
    void sort_entries(int t, std::size_t k0, std::size_t k1);
    void gather_entries(int t);
    int ncx_ = 1, ncy_ = 1;
    std::vector<std::int32_t> grain_cell_, cell_start_, cell_fill_, cell_grains_, column_owner_;
    StencilRuns stencil_;
    std::vector<int> block_thread_;                   // per ledger block, the thread of its slice
    std::vector<std::size_t> bounds_;                 // the slices' ends (slice)
    std::vector<double> cell_x_, cell_y_;
};

// Thread t's share of the contact forces (called by every thread of the team between two of
// its barriers): c is the engine's context (inputs), tf's list and domains current.  From the
// copy of the loops that path names (the same forces bit for bit, as select_force_kernel's).
using TeamForceKernel = void (*)(const ForceContext& c, ThreadedForces& tf, int t);
TeamForceKernel select_team_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform,
                                         SimdPath path = native_simd_path());

// ---------------------------------------------------------------------------------------------

// The team's loops (team_pair_pass, team_contact_forces) are in soft/team_loops.inc, compiled
// once per copy of the hot loops (soft/force_kernels.cpp, soft/simd_path.hpp).

}  // namespace sawflow::soft
