// The soft engine's contact forces on a team of threads (soft/thread_team.hpp), over spatial
// domains, with every grain's force summed in exactly the order of the serial kernel
// (pair_forces.hpp), so the forces -- and the trajectory -- are the same bit for bit whatever
// the number of threads (tests/cpp/test_soft_threads.cpp).
//
// The serial kernel's sum for grain g, in order: the j-side shares -f(i, g) of the rows i < g
// that list g (ascending i), then g's own row sum (accumulated from 0 over its row, added once),
// then its base contacts.  Here
//   domains  at every list build the box is cut into one strip of whole cell columns per thread,
//            with equal numbers of grains; a thread owns the grains in its strip.  Its visit list
//            is its own grains and its halo -- the grains of other strips whose rows list one of
//            its own -- in ascending index order;
//   forces   each thread walks its visit list in that order with the serial kernel's three
//            passes (filter, vectorised pair_force, sums): for its own rows it accumulates the
//            row sum and subtracts the j-side share from partners it owns; for a halo row only
//            the j-side shares of partners it owns.  A grain's j-side shares therefore arrive in
//            ascending i, before its own row, as in the serial loop.  A pair across a strip
//            boundary is evaluated twice, with the same call on the same operands (the same
//            bits); a strip boundary crosses a few grains per layer, so that is a fraction of a
//            per cent of the pairs in a wide layer.  Then each owned grain's base contacts
//            (base_contacts over the owned list).  Results go to the thread's own arrays (no
//            cache line written by two threads); the engine gathers them by grain;
//   list     the neighbour list itself, built in parallel: grains binned into the cells of
//            NeighbourList (the same grid), then every row i -- its partners j > i within the
//            list range in the 3 x 3 cells around it, sorted -- by the thread of i's index slice,
//            and the rows concatenated: the set of pairs and the canonical order of
//            NeighbourList, so the same list entry for entry (test_soft_threads.cpp checks it).
// The elastic energy and the deepest-overlap report are not made here: the engine reruns the
// serial kernel when the ledger asks for the energy (once a cycle) or an overlap was seen.
#pragma once

#include <cstdint>
#include <vector>

#include "soft/pair_forces.hpp"

namespace sawflow::soft {

class ThreadTeam;

// Grains are divided into slices of whole blocks of kLedgerBlock grains: the engine's ledger
// sums are accumulated per block and the blocks' sums added in block order, so that they do not
// depend on how many threads there are (one block for up to kLedgerBlock grains: the plain
// serial sum).
constexpr std::int64_t kLedgerBlock = 1024;

struct GrainSlice {
    std::size_t begin, end;
};

// Thread t's slice of [0, n) among `threads`: blocks [nb t / threads, nb (t + 1) / threads).
inline GrainSlice grain_slice(std::size_t n, int t, int threads) {
    const auto nb = static_cast<std::int64_t>((n + kLedgerBlock - 1) / kLedgerBlock);
    const std::int64_t b0 = nb * t / threads, b1 = nb * (t + 1) / threads;
    return {static_cast<std::size_t>(std::min<std::int64_t>(static_cast<std::int64_t>(n), b0 * kLedgerBlock)),
            static_cast<std::size_t>(std::min<std::int64_t>(static_cast<std::int64_t>(n), b1 * kLedgerBlock))};
}

struct ThreadedForces {
    // Each thread's output: forces of its own grains (arrays over all grains, written only at
    // its own), its base contacts' records and terms (in grain order), an overlap flag.
    struct Part {
        std::vector<double> fx, fy, fdx, fdy, torque, fgtx, fgty;
        std::vector<BaseContactDissipation> records;
        std::vector<BaseContactTerms> terms;
        std::size_t count = 0;
        bool overlap = false;
        // (The force arrays are all +0 between evaluations: the engine zeroes what it reads.)
        // Domains: own grains (ascending), the visit list (2 g + 1 own row, 2 g halo row),
        // and per other thread u the own grains whose rows list one of u's (halo_for[u]).
        // entries: the list entries k this thread evaluates, in the order of its visit list,
        // as 4 k + 2 (an own row) + 1 (the partner is its own): own rows whole, halo rows only
        // their entries with an own partner.
        std::vector<std::int32_t> own, visit;
        std::vector<std::uint32_t> entries;
        std::vector<std::vector<std::int32_t>> own_by, halo_for;
        // List build: this thread's cell counts (then fill offsets), its slice's rows.
        std::vector<std::int32_t> cell_count, rows, row_len;
        double ylo = 0.0, yhi = 0.0;
    };

    int threads = 1;
    std::vector<Part> parts;
    std::vector<std::int32_t> owner;   // per grain, the thread owning it since the latest build

    // The neighbour list (NeighbourList's, entry for entry).
    std::vector<std::int32_t> start, partners, owners;   // owners: the row of each entry

    // Box and list range (set by configure).
    double width = 0.0, height = 0.0, range = 0.0;
    bool periodic_y = false;

    void configure(int team_size, std::size_t n, double width, double height, bool periodic_y, double list_range);
    // The list for positions x, y (every thread of the team calls it; barriers inside), then the
    // domains and visit lists.
    void build(int t, ThreadTeam& team, const double* x, const double* y, std::size_t n);
    bool any_overlap() const {
        for (const Part& p : parts)
            if (p.overlap) return true;
        return false;
    }

private:
    void assign_domains(int t, ThreadTeam& team, std::size_t n);
    int ncx_ = 1, ncy_ = 1;
    double cwx_ = 1.0, cwy_ = 1.0, ymin_ = 0.0;
    std::vector<std::int32_t> grain_cell_, cell_start_, cell_grains_, column_owner_;
    std::vector<double> cell_x_, cell_y_;
    std::int64_t total_ = 0;
};

// Thread t's share of the contact forces (called by every thread of the team between two of
// its barriers): c is the engine's context (inputs), tf's list and domains current.
using TeamForceKernel = void (*)(const ForceContext& c, ThreadedForces& tf, int t);
TeamForceKernel select_team_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform);

// ---------------------------------------------------------------------------------------------

// The serial kernel's grain_contacts over thread t's entries (ThreadedForces::Part::entries:
// 4 k + 2 own row + partner owned), in blocks of kBlock with its three passes.
template <class Law, bool Damping, bool Tangential, bool Uniform, bool PeriodicY>
void team_pair_pass(const Law& law, const ForceContext& c, ThreadedForces::Part& p) {
    constexpr std::int32_t kBlock = 128;
    std::int32_t ci[kBlock], cj[kBlock], cflag[kBlock];
    double bdx[kBlock], bdy[kBlock], bsij[kBlock];
    PairForceBlock<kBlock> f;
    const double range_factor = law.range(1.0), min_factor = law.min_distance(1.0);
    const std::int32_t *owners = c.owners, *partners = c.partners;
    const std::uint32_t* entries = p.entries.data();
    const auto total = static_cast<std::int64_t>(p.entries.size());
    double *__restrict fx = p.fx.data(), *__restrict fy = p.fy.data(), *__restrict fdx = p.fdx.data(),
                       *__restrict fdy = p.fdy.data(), *__restrict torque = p.torque.data(),
                       *__restrict fgtx = p.fgtx.data(), *__restrict fgty = p.fgty.data();
    bool overlap = false;

    std::int32_t row = -1;
    bool row_own = false;
    double fxi = 0.0, fyi = 0.0, fdxi = 0.0, fdyi = 0.0, ti = 0.0, txi = 0.0, tyi = 0.0;
    auto flush_row = [&] {
        if (row < 0 || !row_own) return;
        fx[row] += fxi;
        fy[row] += fyi;
        fdx[row] += fdxi;
        fdy[row] += fdyi;
        if constexpr (Tangential) {
            torque[row] += ti;
            fgtx[row] += txi;
            fgty[row] += tyi;
        }
    };
    for (std::int64_t q0 = 0; q0 < total; q0 += kBlock) {
        const std::int64_t q1 = std::min(total, q0 + kBlock);
        std::int32_t m = 0;
        for (std::int64_t q = q0; q < q1; ++q) {   // pass 1, as the serial kernel's
            const std::uint32_t e = entries[q];
            const auto k = static_cast<std::int32_t>(e >> 2);
            const std::int32_t i = owners[k], j = partners[k];
            double dx, dy;
            const bool kept = entry_in_range<Uniform, PeriodicY>(c, range_factor, i, j, dx, dy);
            ci[m] = i;
            cj[m] = j;
            cflag[m] = static_cast<std::int32_t>(e & 3u);
            bdx[m] = dx;
            bdy[m] = dy;
            m += kept;
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2, as the serial kernel's
            const std::int32_t i = ci[q], j = cj[q];
            PairForce pf;
            const double si = diameter_of<Uniform>(c, i), sj = diameter_of<Uniform>(c, j);
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);
            bsij[q] = 0.5 * (si + sj);
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, c.vx[i] - c.vx[j],
                                                 c.vy[i] - c.vy[j], Tangential ? c.w[i] : 0.0,
                                                 Tangential ? c.w[j] : 0.0, pf);
            f.store(q, r, pf);
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3: the serial order, own grains only
            const std::int32_t i = ci[q], j = cj[q];
            if (i != row) {
                flush_row();
                row = i;
                row_own = (cflag[q] & 2) != 0;
                fxi = fyi = fdxi = fdyi = ti = txi = tyi = 0.0;
            }
            overlap = overlap || f.r[q] < min_factor * bsij[q];
            if (row_own) {
                fxi += f.fx[q];
                fyi += f.fy[q];
                fdxi += f.fdx[q];
                fdyi += f.fdy[q];
                if constexpr (Tangential) {
                    ti += f.tau_i[q];
                    txi += f.tx[q];
                    tyi += f.ty[q];
                }
            }
            if (cflag[q] & 1) {
                fx[j] -= f.fx[q];
                fy[j] -= f.fy[q];
                fdx[j] -= f.fdx[q];
                fdy[j] -= f.fdy[q];
                if constexpr (Tangential) {
                    torque[j] += f.tau_j[q];
                    fgtx[j] -= f.tx[q];
                    fgty[j] -= f.ty[q];
                }
            }
        }
    }
    flush_row();
    p.overlap = p.overlap || overlap;
}

template <class Law, bool Damping, bool Tangential, bool Uniform>
void team_contact_forces(const ForceContext& c, ThreadedForces& tf, int t) {
    const Law law = make_law<Law>(c);
    ThreadedForces::Part& p = tf.parts[static_cast<std::size_t>(t)];
    p.overlap = false;
    p.count = 0;
    // The accumulators start at +0: the engine zeroes each as it reads it (and configure).
    if (c.periodic_y) team_pair_pass<Law, Damping, Tangential, Uniform, true>(law, c, p);
    else team_pair_pass<Law, Damping, Tangential, Uniform, false>(law, c, p);
    if (c.base && !c.base->empty() && !p.own.empty()) {
        ForceContext local = c;
        local.fx = p.fx.data();
        local.fy = p.fy.data();
        local.fdx = p.fdx.data();
        local.fdy = p.fdy.data();
        local.torque = p.torque.data();
        local.base_dissipation = &p.records;
        local.base_terms = &p.terms;
        local.base_dissipation_count = 0;
        local.overlap_i = -1;
        double u = 0.0, worst = law.min_distance(1.0), fy = 0.0, fdy = 0.0, fty = 0.0;
        base_contacts<Law, Damping, Tangential, Uniform>(law, local, u, worst, fy, fdy, fty, 0,
                                                         static_cast<std::int32_t>(p.own.size()), p.own.data());
        p.count = local.base_dissipation_count;
        if (local.overlap_i >= 0) p.overlap = true;
    }
}

}  // namespace sawflow::soft
