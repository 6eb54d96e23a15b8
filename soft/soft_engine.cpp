#include "soft/soft_engine.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>

#include <sched.h>

#include "core/base_geometry.hpp"
#include "core/contact_laws.hpp"
#include "core/cycle_observer.hpp"
#include "core/drive.hpp"
#include "core/format.hpp"
#include "core/grain_set.hpp"
#include "core/soft_step_limit.hpp"
#include "core/state_check.hpp"
#include "soft/base_bins.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/pair_forces.hpp"
#include "soft/thread_team.hpp"
#include "soft/threaded_forces.hpp"

namespace sawflow::soft {

namespace {

std::string fmt(double v) {
    std::ostringstream s;
    s.precision(6);
    s << v;
    return s.str();
}

// The law's range and blow-up limit in units of sigma (range(1) and min_distance(1) are the
// factors exactly).
double law_range_factor(const core::ScaledContact& c) {
    return core::visit_contact_law(c, [](const auto& law) { return law.range(1.0); });
}

// The neighbour list's range at a skin: the largest grain pair's contact range plus the skin.
double list_range_at(const core::ScaledContact& c, const core::Scene& scene, double skin) {
    return law_range_factor(c) * scene.grains.diameter_max + skin;
}

double law_min_factor(const core::ScaledContact& c) {
    return core::visit_contact_law(c, [](const auto& law) { return law.min_distance(1.0); });
}

// The step the engine uses before the adjustment to whole steps per period: soft.dt scaled
// with the contact (contact.stiffness_scale: dt / sqrt(lambda), core/contact_laws.hpp).
double scaled_step(const core::Scene& s) { return s.soft.dt * core::scaled_contact(s.contact).time_factor; }

}  // namespace

namespace {

// The first half kick and drift of every grain (step_once), a template over the loop's
// invariants so that its body has no branch: wraps, wall reflections and the checks are
// selects and flags, and the loop vectorises.  The arithmetic is that of the plain loop, value
// for value.
struct DriftArrays {
    double *__restrict x, *__restrict y, *__restrict vx, *__restrict vy, *__restrict xu, *__restrict vpx,
        *__restrict vpy, *__restrict fx, *__restrict fy, *__restrict fdx, *__restrict fdy, *__restrict w, *__restrict wp, *__restrict torque,
        *__restrict wall_work, *__restrict wall_move;
    const double *__restrict mass, *__restrict inv_mass, *__restrict inv_inertia, *__restrict sigma,
        *__restrict x_built, *__restrict y_built;
};

struct DriftFlags {
    bool too_fast = false;     // some |v_{n+1/2}| above the runaway limit, or not finite
    bool past_skin = false;    // some displacement since the build beyond skin / 2
    std::int64_t top_hits = 0;
    std::int64_t bottom_hits = 0;   // reflections at the floor (a box without a base)
    // The drifted grains' highest top and lowest bottom (y +- sigma / 2; walled boxes only): how
    // close the next drift can come to the walls (SoftEngineImpl::walls_within_reach).
    double highest = -std::numeric_limits<double>::infinity();
    double lowest = std::numeric_limits<double>::infinity();
    // The flags of this drift and another's (of other grains) as one drift's.
    void merge(const DriftFlags& f) {
        too_fast = too_fast || f.too_fast;
        past_skin = past_skin || f.past_skin;
        top_hits += f.top_hits;
        bottom_hits += f.bottom_hits;
        highest = std::max(highest, f.highest);
        lowest = std::min(lowest, f.lowest);
    }
};

// BookWalls: the drift leaves each reflected grain's walls' work for the ledger (wall_work,
// wall_move).  The engine asks for it only when a wall is within one step's reach of some grain,
// so a layer far below its lid does not pay for the stores.
template <bool PeriodicY, bool BottomWall, bool Tangential, bool BookWalls>
[[gnu::always_inline]] inline DriftFlags drift_body(const DriftArrays& arrays, std::size_t n, double dt, double g,
                                                    double width, double height, double limit2, double skin2) {
    // Local restrict pointers: what the compiler needs to see that the arrays do not overlap.
    double *__restrict x = arrays.x, *__restrict y = arrays.y, *__restrict vx = arrays.vx, *__restrict vy = arrays.vy,
                       *__restrict xu = arrays.xu, *__restrict vpx = arrays.vpx, *__restrict vpy = arrays.vpy,
                       *__restrict fx = arrays.fx, *__restrict fy = arrays.fy, *__restrict fdx = arrays.fdx,
                       *__restrict fdy = arrays.fdy, *__restrict w = arrays.w,
                       *__restrict wp = arrays.wp, *__restrict torque = arrays.torque,
                       *__restrict wall_work = arrays.wall_work, *__restrict wall_move = arrays.wall_move;
    const double *__restrict mass = arrays.mass, *__restrict inv_mass = arrays.inv_mass, *__restrict inv_inertia = arrays.inv_inertia,
                 *__restrict sigma = arrays.sigma, *__restrict x_built = arrays.x_built,
                 *__restrict y_built = arrays.y_built;
    const double half = 0.5 * dt;
    // Counts of grains too fast, past the skin and reflected, kept as doubles (exact below 2^53),
    // the element type of the loop, so that it vectorises.
    double too_fast = 0.0, past_skin = 0.0, hits = 0.0, lows = 0.0;
    double highest = -std::numeric_limits<double>::infinity(), lowest = std::numeric_limits<double>::infinity();
#pragma omp simd reduction(+ : too_fast, past_skin, hits, lows) reduction(max : highest) reduction(min : lowest)
    for (std::size_t i = 0; i < n; ++i) {
        const double ax = fx[i] * inv_mass[i], ay = fy[i] * inv_mass[i] - g;
        const double vxi = vx[i] + half * ax;
        double vyi = vy[i] + half * ay;
        const double v2 = vxi * vxi + vyi * vyi;
        too_fast += v2 <= limit2 ? 0.0 : 1.0;   // also counts NaN
        double xi = x[i] + dt * vxi;
        const double xui = xu[i] + dt * vxi;
        xi = xi >= width ? xi - width : (xi < 0.0 ? xi + width : xi);
        double yi = y[i] + dt * vyi;
        if constexpr (PeriodicY) {
            yi = yi >= height ? yi - height : (yi < 0.0 ? yi + height : yi);
        } else {
            const double vy_free = vyi;
            const double top = height - 0.5 * sigma[i];
            const bool hit = yi > top;   // specular reflection at the top wall, counted
            yi = hit ? 2.0 * top - yi : yi;
            vyi = hit ? -vyi : vyi;
            hits += hit ? 1.0 : 0.0;
            bool reflected = hit;
            if constexpr (BottomWall) {
                const double bottom = 0.5 * sigma[i];
                const bool low = yi < bottom;
                yi = low ? 2.0 * bottom - yi : yi;
                vyi = low ? -vyi : vyi;
                lows += low ? 1.0 : 0.0;
                reflected = reflected || low;
            }
            if constexpr (BookWalls) {
                // The walls' work that keeps the ledger closed (soft_engine.hpp): its F_n part
                // now, and the factor of F_{n+1}, added by the ledger after the forces.  Exactly
                // 0 for a grain not reflected.
                const double moved = yi - y[i], free_move = dt * vy_free;
                const double conservative_y = fy[i] - fdy[i] - mass[i] * g;
                wall_work[i] = reflected ? 0.5 * conservative_y * (free_move - moved) : 0.0;
                wall_move[i] = reflected ? -0.5 * (moved + free_move) : 0.0;
            } else {
                (void)vy_free;
                (void)reflected;
            }
            highest = std::max(highest, yi + 0.5 * sigma[i]);
            lowest = std::min(lowest, yi - 0.5 * sigma[i]);
        }
        // Displacement since the neighbour list was built (a periodic wrap in y looks like a
        // jump and only causes an early rebuild).
        const double ddx = xui - x_built[i], ddy = yi - y_built[i];
        past_skin += 4.0 * (ddx * ddx + ddy * ddy) > skin2 ? 1.0 : 0.0;
        xu[i] = xui;
        x[i] = xi;
        y[i] = yi;
        vx[i] = vxi;
        vy[i] = vyi;
        vpx[i] = vxi + half * ax;
        vpy[i] = vyi + half * ay;
        fx[i] = 0.0;   // the force kernel accumulates into zeroed arrays
        fy[i] = 0.0;
        fdx[i] = 0.0;
        fdy[i] = 0.0;
        if constexpr (Tangential) {
            const double wi = w[i] + half * torque[i] * inv_inertia[i];
            w[i] = wi;
            wp[i] = wi + half * torque[i] * inv_inertia[i];
            torque[i] = 0.0;
        }
    }
    return {too_fast > 0.0, past_skin > 0.0, static_cast<std::int64_t>(hits), static_cast<std::int64_t>(lows), highest,
            lowest};
}

// The arrays from grain i0 on (a thread's slice).
DriftArrays offset(const DriftArrays& a, std::size_t i0) {
    return {a.x + i0,        a.y + i0,        a.vx + i0,       a.vy + i0,       a.xu + i0,         a.vpx + i0,
            a.vpy + i0,      a.fx + i0,       a.fy + i0,       a.fdx + i0,      a.fdy + i0,        a.w + i0,        a.wp + i0,         a.torque + i0,
            a.wall_work + i0, a.wall_move + i0, a.mass + i0,    a.inv_mass + i0, a.inv_inertia + i0, a.sigma + i0,   a.x_built + i0,
            a.y_built + i0};
}

// The drift from the portable copy or the AVX-512 one (soft/simd_path.hpp: the same bits).
template <bool PeriodicY, bool BottomWall, bool Tangential, bool BookWalls>
DriftFlags drift(const DriftArrays& arrays, std::size_t n, double dt, double g, double width, double height,
                 double limit2, double skin2) {
    return drift_body<PeriodicY, BottomWall, Tangential, BookWalls>(arrays, n, dt, g, width, height, limit2, skin2);
}

#if SAWFLOW_SIMD_AVX512
SAWFLOW_BEGIN_AVX512
template <bool PeriodicY, bool BottomWall, bool Tangential, bool BookWalls>
DriftFlags drift_avx512(const DriftArrays& arrays, std::size_t n, double dt, double g, double width, double height,
                        double limit2, double skin2) {
    return drift_body<PeriodicY, BottomWall, Tangential, BookWalls>(arrays, n, dt, g, width, height, limit2, skin2);
}
SAWFLOW_END_AVX512
#endif

using DriftFunction = DriftFlags (*)(const DriftArrays&, std::size_t, double, double, double, double, double, double);

template <bool BookWalls>
DriftFunction select_drift_booking(bool periodic_y, bool bottom_wall, bool tangential, SimdPath path) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512) {
        if (periodic_y)
            return tangential ? drift_avx512<true, false, true, false> : drift_avx512<true, false, false, false>;
        if (bottom_wall)
            return tangential ? drift_avx512<false, true, true, BookWalls> : drift_avx512<false, true, false, BookWalls>;
        return tangential ? drift_avx512<false, false, true, BookWalls> : drift_avx512<false, false, false, BookWalls>;
    }
#endif
    (void)path;
    if (periodic_y) return tangential ? drift<true, false, true, false> : drift<true, false, false, false>;
    if (bottom_wall) return tangential ? drift<false, true, true, BookWalls> : drift<false, true, false, BookWalls>;
    return tangential ? drift<false, false, true, BookWalls> : drift<false, false, false, BookWalls>;
}

// The drift for the walls' distance: book_walls when a wall is within one step's reach.
DriftFunction select_drift(bool periodic_y, bool bottom_wall, bool tangential, bool book_walls, SimdPath path) {
    return book_walls ? select_drift_booking<true>(periodic_y, bottom_wall, tangential, path)
                      : select_drift_booking<false>(periodic_y, bottom_wall, tangential, path);
}

}  // namespace

class SoftEngineImpl {
public:
    SoftEngineImpl(const core::Scene& s, int threads);

    // drift_next: also the next step's drift, with this step's kick (run_to_step asks for it
    // when the next step follows at once: not at a cycle's end or the advance's last step); the
    // next step_once then starts from its flags.
    void step_once(bool drift_next = false);
    bool drifted_ahead = false, ahead_booked = false;
    DriftFlags ahead_flags;
    // The arrays the drift reads and writes (step_once and the team's steps).
    DriftArrays drift_arrays() {
        return {x.data(),      y.data(),      vx.data(),       vy.data(),          xu.data(),    vpx.data(),
                vpy.data(),    fx.data(),     fy.data(),       fdx.data(),         fdy.data(),   w.data(),           wp.data(),    torque.data(),
                wall_work.data(), wall_move.data(), mass.data(), inv_mass.data(), inv_inertia.data(), sigma.data(), x_built.data(),
                y_built.data()};
    }
    std::vector<core::CycleRecord> run_to_step(std::int64_t target);
    std::vector<core::CycleRecord> run_team(std::int64_t target);   // run_to_step on a team
    void compute_forces();   // accumulates into zeroed force arrays (see pair_forces.hpp)
    void forces_of_given_state();
    // reflected: some grain was reflected at a wall in the drift before (its walls' work).
    void second_kick_and_ledger(bool kick, bool accumulate, bool reflected = false);
    // Its two halves: the kick and the ledger's per-block sums of grains [sl.begin, sl.end)
    // (whole blocks, grain_slice), then the step's totals from the blocks' sums in block order.
    // next: the next step's drift, run block by block right after each block's kick and sums
    // (the same arithmetic as a drift of its own: its flags merged into next->flags).
    struct NextDrift {
        DriftFunction drift;
        DriftArrays arrays;
        double width, height, limit2, skin2;
        DriftFlags flags;
    };
    void kick_and_ledger_blocks(bool kick, GrainSlice sl, bool reflected, NextDrift* next = nullptr);
    // The parts of a ledger block's sums over grains [s0, s1) of it, accumulated in grain
    // order into the block's running sums (kick_and_ledger_blocks takes a block in pieces).
    struct BaseLedgerPart {
        double base_normal = 0.0, base_tangential = 0.0, base_fy = 0.0, base_fdy = 0.0, base_fty = 0.0;
        double* torque_powers = nullptr;   // each record's torque power, for p_gt (room for all)
        std::size_t n_torque_powers = 0;
    };
    void grain_ledger_sums(std::size_t s0, std::size_t s1, double& dissipative, double& grain_tangential);
    double wall_ledger_part(std::size_t s0, std::size_t s1, double walls) const;
    void base_ledger_part(std::size_t s1, std::size_t* cursors, BaseLedgerPart& part) const;
    void finish_ledger(bool accumulate);
    // The context of a force evaluation at step s, on the serial list or the team's.
    ForceContext context_at(std::int64_t s, bool team_list) const;
    [[noreturn]] void fail_overlap() const;
    [[noreturn]] void fail_too_fast() const;
    // Team parts, called by every thread t: the list and domains, their base records.
    void ensure_team(int size);
    void team_build(int t);
    GrainSlice kick_slice(int t, int threads) const;
    void publish_records(int t);
    bool team_within_skin(int t, GrainSlice sl);
    // The serial kernel on the latest evaluation's inputs (team mode): its forces into the
    // engine's arrays, for the overlap report.
    void serial_rerun();
    void begin_cycle();
    bool within_skin_of_mean() const;
    core::CycleRecord end_cycle();
    double time_at(std::int64_t n) const { return t0 + static_cast<double>(n) * dt; }
    double z_offset() const { return has_base ? drive.position(time_at(step)) : 0.0; }
    core::EnergyLedger ledger_now() const;
    void resize(std::size_t n);
    // Every per-grain array, in the internal order (resize, permute_grains).
    std::array<std::vector<double>*, 25> grain_arrays() {
        return {&x,      &y,     &vx,     &vy,     &w,       &sigma, &mass, &inv_mass, &inertia,
                &inv_inertia, &fx, &fy,   &fdx,    &fdy,     &torque, &xu,  &vpx,  &vpy,     &wp,
                &fgtx,   &fgty,  &x_built, &y_built, &wall_work, &wall_move};
    }
    // The spatial order of a wide layer (see `order`), or the user's order below
    // spatial_order_grains; the per-grain arrays are permuted in place (their storage stays).
    void renumber();
    void to_user_order();   // back to the identity order (set_state)
    void permute_grains(const std::vector<std::int32_t>& from);   // a[k] = a_before[from[k]]
    std::size_t user_grain(std::size_t k) const { return order.empty() ? k : static_cast<std::size_t>(order[k]); }
    // a (a per-grain array) in the user's order.
    std::vector<double> user_view(const std::vector<double>& a) const;
    void set_masses();
    // The serial and the team's force kernels for the diameters (uniform_diameter) and a path;
    // a path this build or CPU lacks is refused before either changes.
    void select_kernels(SimdPath path);
    void reset_runaway_limit();
    [[noreturn]] void fail(const std::string& what) const;
    // A driven base and nothing that dissipates (no normal damping, and no friction force:
    // gamma_s = 0 or mu = 0): every collision is elastic (e_n = 1), the base's work accumulates
    // and the energy has no bound, so fail() says so instead of blaming the step.  Friction alone
    // bounds it (gamma_n = 0 with gamma_s = 5, mu = 0.5: K stationary over 400 cycles,
    // docs/validation/extremes.md).
    bool undamped_drive() const { return !damping && !tangential && has_base && scene.drive.amplitude > 0.0; }

    core::Scene scene;
    core::ContactLawKind contact_law;   // contact.repulsion, parsed once
    core::ScaledContact contact;        // the [contact] table with contact.stiffness_scale applied
    core::DriveMotion drive;
    core::BaseGeometry geometry;
    BaseBins bins;
    bool has_base, damping, tangential, periodic_y, bottom_wall;
    double g, dt, period, t0, skin;
    std::int64_t steps_per_cycle;
    std::int64_t step = 0, cycle = 0;

    // Wide layers are kept in a spatial order of their own: at every cycle boundary (and
    // set_state) a layer of at least spatial_order_grains grains is renumbered by the cells of
    // the list grid's columns, column by column and each column bottom up, the user's index
    // breaking ties inside a cell, so that a grain's neighbours lie near it in memory and each
    // thread's strip (whole cell columns, soft/threaded_forces.hpp) is one contiguous range of
    // grains for the drift, the forces and the kick alike.  The order is a function of the
    // state at the boundary alone (not of the previous order or the thread count), so a run
    // restored from a checkpoint, which holds the user's order, continues bit for bit.  Every
    // array below is in this internal order; the public interface, the observers and the
    // checkpoints see the user's.  The sums over grains (forces, ledger) follow the internal
    // order, so a renumbered layer's trajectory differs from the unrenumbered one in rounding
    // only; layers below the threshold keep the user's order and their bits.
    std::vector<std::int32_t> order;   // order[k]: the user's grain at internal slot k; empty: the identity
    std::int64_t spatial_order_grains;   // soft.spatial_order_grains until set_spatial_order_grains
    // Set by renumber: whether the layer is in the spatial order (at least spatial_order_grains
    // grains), and its ledger block (kSpatialLedgerBlock then, kLedgerBlock otherwise:
    // soft/threaded_forces.hpp).
    bool spatial = false;
    std::int64_t ledger_block = kLedgerBlock;
    void size_blocks();   // ledger_blocks and skin_blocks for the size and ledger_block
    std::vector<double> x, y, vx, vy, w, sigma, mass, inv_mass, inertia, inv_inertia;
    // Per grain, the walls' work of the latest drift: its F_n part and the factor of F_{n+1}
    // (0 unless reflected; drift_body, kick_and_ledger_blocks).
    std::vector<double> wall_work, wall_move;
    std::vector<double> fx, fy, fdx, fdy, torque, xu, vpx, vpy, wp;
    // The dissipative forces split by channel (soft/pair_forces.hpp, ForceContext): grain-grain
    // tangential force per grain, and each grain-base contact's parts.
    std::vector<double> fgtx, fgty;
    std::vector<BaseContactDissipation> base_dissipation;
    NeighbourList nlist;
    bool rebuild_pending = true;
    std::vector<double> x_built, y_built;   // unwrapped x and y at the last neighbour-list build
    // The copy of the hot loops that runs (soft/simd_path.hpp; the same trajectory either way).
    SimdPath simd_path = native_simd_path();
    ForceKernel kernel = nullptr;   // chosen by set_masses: it depends on the diameters too
    double uniform_diameter = 0.0;  // every grain's diameter if they are all equal, else 0
    ForceContext ctx;
    double v_limit = 0.0;
    // A wall within one step's reach of some grain (walls_within_reach), so that the next drift
    // books the walls' work; true until a drift has measured it (construction, set_state, restore).
    bool walls_near = true;
    bool walls_within_reach(double highest, double lowest) const {
        // No grain slower than the runaway limit (a faster one stops the run) moves more than
        // dt v_limit in a step; the margin covers the rounding of y + dt v.
        const double reach = dt * v_limit * (1.0 + 1e-9) + 1e-12 * scene.box.height;
        return highest + reach > scene.box.height || (bottom_wall && lowest - reach < 0.0);
    }
    // Threads of a step (1: the serial path).
    int threads = 1;
    // A thread gets at least this many grains: below that the barriers of a step cost more
    // than the thread saves (bench_soft --threads), so a small layer runs serially.
    std::int64_t grains_per_thread = SoftEngine::default_grains_per_thread;
    int team() const {
        return static_cast<int>(std::clamp<std::int64_t>(static_cast<std::int64_t>(x.size()) / grains_per_thread, 1, threads));
    }
    // The team (started when a step first uses more than one thread), its kernel and scratch.
    std::unique_ptr<ThreadTeam> team_;
    TeamForceKernel team_kernel = nullptr;
    mutable ThreadedForces threaded;
    int list_team = 0;                 // the team size whose build made the current list (0: none)
    std::int64_t list_builds = 0;      // neighbour-list builds, either builder
    struct TeamFlags {
        DriftFlags drift;
        bool within_skin = true;
    };
    std::vector<TeamFlags> team_flags;
    std::vector<std::array<double, 2>> skin_blocks;   // per block: summed displacement since the build
    // The ledger's sums per block of ledger_block grains (kick_and_ledger_blocks), and the base
    // contacts' records they read: one list (serial kernel) or one per thread, each in grain order.
    struct LedgerSums {
        double dissipative, grain_tangential, base_normal, base_tangential, base_fy, base_fdy, base_fty;
        double walls;   // the walls' work of the step (wall_ledger_part)
    };
    std::vector<LedgerSums> ledger_blocks;
    struct RecordList {
        const BaseContactDissipation* records;
        const BaseContactTerms* terms;
        std::size_t count;
        // How many of the records (in grain order) belong to grains below `grain`.
        std::size_t before(std::size_t grain) const {
            return static_cast<std::size_t>(
                std::lower_bound(records, records + count, static_cast<std::int32_t>(grain),
                                 [](const BaseContactDissipation& r, std::int32_t g) { return r.grain < g; }) -
                records);
        }
    };
    std::vector<RecordList> record_lists;
    std::vector<BaseContactTerms> base_terms;
    double base_force_y = 0.0, base_dissipative_y = 0.0, base_tangential_y = 0.0;   // of the latest step

    // The elastic energy of the latest force evaluation; the team kernel leaves it to
    // elastic_energy(), which reruns the serial kernel (its sum, its order) when the ledger asks
    // (once a cycle).
    mutable double potential_elastic = 0.0;
    mutable bool energy_pending = false;
    mutable std::vector<double> scratch_force;
    mutable std::vector<BaseContactDissipation> scratch_records;
    double elastic_energy() const;
    double step_work = 0.0, step_diss = 0.0;   // W_n, D_n of the latest force evaluation
    core::DissipationChannels step_channels;   // D_n by channel
    double work_total = 0.0, diss_total = 0.0, walls_total = 0.0;
    core::DissipationChannels channels_total;
    std::int64_t top_hits_total = 0;
    core::CycleObserver observer;
    std::vector<unsigned char> rng_state;
};

static core::Scene validated(const core::Scene& s) {
    s.validate();
    if (core::base_kind(s.base) != core::BaseKind::none && core::base_surface(s.base) != core::BaseSurface::disks)
        throw std::invalid_argument("base.surface = '" + s.base.surface +
                                    "' is not supported by the soft engine yet: use base.surface = 'disks'");
    // A step so small that one cycle takes hours (soft.dt = 1e-9 is 2e9 steps per cycle) is a
    // typo, not a plan: refused, with the bound (core/soft_step_limit.hpp, kMaxStepsPerCycle).
    {
        const double factor = core::scaled_contact(s.contact).time_factor;
        const double period = s.drive.period();
        const double steps = period / scaled_step(s);
        if (steps > static_cast<double>(core::kMaxStepsPerCycle))
            throw std::invalid_argument(
                "soft.dt = " + fmt(s.soft.dt) + " is out of range: must be >= " +
                core::fmt(period / static_cast<double>(core::kMaxStepsPerCycle) / factor) + " (at most " +
                std::to_string(core::kMaxStepsPerCycle) + " steps per drive period 1 / drive.frequency = " +
                fmt(period) + "; this step would take " + fmt(steps) + " steps per cycle)");
    }
    // The leapfrog's stable step for this scene (core/soft_step_limit.hpp: derivation, margins
    // and calibration), in units of soft.dt.
    const core::SoftStepLimit lim = core::soft_step_limit(s);
    const double factor = core::scaled_contact(s.contact).time_factor;
    const double step = scaled_step(s);
    if (step > lim.dt)
        throw std::invalid_argument(
            "soft.dt = " + fmt(s.soft.dt) + " is out of range: " +
            "must be in (0, " + core::fmt(lim.dt / factor) + "]" +
            (s.contact.stiffness_scale != 1.0 ? " (soft.dt is divided by sqrt(contact.stiffness_scale) = " +
                                                    fmt(1.0 / factor) + ")"
                                              : std::string()) +
            " for this scene: " + lim.reason);
    return s;
}

static int checked_threads(int threads) {
    if (threads < 1 || threads > SoftEngine::max_threads)
        throw std::invalid_argument("threads = " + std::to_string(threads) + " is out of range: it must be 1 to " +
                                    std::to_string(SoftEngine::max_threads));
    return threads;
}

SoftEngineImpl::SoftEngineImpl(const core::Scene& s, int threads_)
    : scene(validated(s)),
      contact_law(core::contact_law_kind(scene.contact.repulsion)),
      contact(core::scaled_contact(scene.contact)),
      drive(scene.drive),
      geometry(core::build_base_geometry(scene.base, scene.box.width)),
      has_base(core::base_kind(scene.base) != core::BaseKind::none),
      damping(contact.gamma_n > 0.0),
      tangential(contact.gamma_s > 0.0 && contact.mu > 0.0),
      periodic_y(scene.box.periodic_y),
      bottom_wall(!has_base && !scene.box.periodic_y),
      g(scene.gravity),
      skin(scene.soft.skin),
      nlist(scene.box.width, scene.box.height, scene.box.periodic_y,
            list_range_at(contact, scene, scene.soft.skin)),
      observer(scene) {
    threads = checked_threads(threads_);
    spatial_order_grains = scene.soft.spatial_order_grains;
    period = drive.period;
    steps_per_cycle = static_cast<std::int64_t>(std::ceil(period / scaled_step(scene) - 1e-9));
    dt = period / static_cast<double>(steps_per_cycle);
    t0 = drive.lowest_time(0);
    if (has_base)
        bins = BaseBins(geometry, scene.box.width,
                        law_range_factor(contact) * 0.5 * (scene.grains.diameter_max + scene.base.disk_diameter));

    const core::GrainSet grains = core::generate_grains(scene);
    resize(grains.size());
    x = grains.x;
    y = grains.y;
    vx = grains.vx;
    vy = grains.vy;
    w = grains.omega;
    sigma = grains.diameter;
    rng_state = grains.rng_state;
    xu = x;
    set_masses();
    reset_runaway_limit();
    forces_of_given_state();
    second_kick_and_ledger(false, false);   // W_0, D_0 only
    begin_cycle();
}

void SoftEngineImpl::resize(std::size_t n) {
    for (auto* v : grain_arrays()) v->assign(n, 0.0);
    order.clear();
    energy_pending = false;   // its list and arrays are gone (the next evaluation sets it again)
    size_blocks();
    list_team = 0;   // the list, the team's domains and scratch are for the old count
    threaded.threads = 0;
}

void SoftEngineImpl::size_blocks() {
    const auto n = static_cast<std::int64_t>(x.size());
    ledger_blocks.assign(static_cast<std::size_t>((n + ledger_block - 1) / ledger_block), LedgerSums{});
    skin_blocks.assign(ledger_blocks.size(), {0.0, 0.0});
}

void SoftEngineImpl::permute_grains(const std::vector<std::int32_t>& from) {
    std::vector<double> before;
    for (std::vector<double>* v : grain_arrays()) {
        before.assign(v->begin(), v->end());
        double* a = v->data();
        for (std::size_t k = 0; k < from.size(); ++k) a[k] = before[static_cast<std::size_t>(from[k])];
    }
}

std::vector<double> SoftEngineImpl::user_view(const std::vector<double>& a) const {
    if (order.empty()) return a;
    std::vector<double> out(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out[static_cast<std::size_t>(order[k])] = a[k];
    return out;
}

// The skin whose list cells the spatial order is numbered by (renumber): soft.skin's default, fixed
// here because it fixes the bits of every layer in the spatial order.
constexpr double kOrderSkin = 0.6;

// The grains by cell of the list grid at skin kOrderSkin (its columns, rows over the layer's
// extent), column-major, and by the user's index within a cell: a counting sort over the user's
// grains in their order.
void SoftEngineImpl::renumber() {
    const std::size_t n = x.size();
    std::vector<std::int32_t> next;   // next[k]: the user's grain at the new slot k; empty: the identity
    const bool was_spatial = spatial;
    spatial = n > 0 && static_cast<std::int64_t>(n) >= spatial_order_grains;
    ledger_block = spatial ? kSpatialLedgerBlock : kLedgerBlock;
    if (spatial != was_spatial) size_blocks();
    if (spatial) {
        const auto [lo, hi] = std::minmax_element(y.begin(), y.end());
        // The cells of the list at skin kOrderSkin, whatever soft.skin is: the order, and with it
        // every sum, must not depend on the skin (soft/neighbour_list.hpp: the skin changes the
        // cost only).  At the default skin they are the list's own cells, whose columns the
        // team's strips follow.
        const CellGridShape grid(scene.box.width, scene.box.height, list_range_at(contact, scene, kOrderSkin),
                                 periodic_y, *lo, *hi);
        std::vector<std::int32_t> key(n), first(static_cast<std::size_t>(grid.ncx) * grid.ncy + 1, 0);
        for (std::size_t k = 0; k < n; ++k) {
            const std::int32_t c = grid.column_of(x[k]) * grid.ncy + grid.row_of(y[k]);   // column-major
            key[user_grain(k)] = c;
            ++first[static_cast<std::size_t>(c) + 1];
        }
        for (std::size_t c = 1; c < first.size(); ++c) first[c] += first[c - 1];
        next.resize(n);
        for (std::size_t u = 0; u < n; ++u) next[static_cast<std::size_t>(first[static_cast<std::size_t>(key[u])]++)] =
            static_cast<std::int32_t>(u);
        bool identity = true;
        for (std::size_t k = 0; k < n && identity; ++k) identity = next[k] == static_cast<std::int32_t>(k);
        if (identity) next.clear();
    }
    if (next == order) return;
    // A pending elastic energy is of the list and arrays in the old order: take it now.
    elastic_energy();
    std::vector<std::int32_t> slot(n), from(n);   // slot[u]: grain u's slot now
    for (std::size_t k = 0; k < n; ++k) slot[user_grain(k)] = static_cast<std::int32_t>(k);
    for (std::size_t k = 0; k < n; ++k) from[k] = slot[next.empty() ? k : static_cast<std::size_t>(next[k])];
    permute_grains(from);
    order = std::move(next);
    rebuild_pending = true;   // the list and the team's domains hold the old slots
}

void SoftEngineImpl::to_user_order() {
    if (order.empty()) return;
    elastic_energy();   // as in renumber
    std::vector<std::int32_t> from(order.size());
    for (std::size_t k = 0; k < order.size(); ++k)
        from[static_cast<std::size_t>(order[k])] = static_cast<std::int32_t>(k);
    permute_grains(from);
    order.clear();
    rebuild_pending = true;
}

// Forces of a state given from outside (construction, set_state, restore): the velocity-dependent
// forces see the given velocities, and the neighbour list is built afresh.
void SoftEngineImpl::forces_of_given_state() {
    walls_near = true;   // measured again by the next drift
    vpx = vx;
    vpy = vy;
    wp = w;
    rebuild_pending = true;
    for (auto* v : {&fx, &fy, &fdx, &fdy, &torque, &fgtx, &fgty}) std::fill(v->begin(), v->end(), 0.0);
    compute_forces();
}

// Masses and inertias from the diameters, and the force kernel for them: a monodisperse layer
// gets the kernel with one diameter (pair_forces.hpp, Uniform), whatever set_state or restore
// gave before.
void SoftEngineImpl::set_masses() {
    const bool uniform = !sigma.empty() && std::all_of(sigma.begin(), sigma.end(), [&](double d) { return d == sigma[0]; });
    uniform_diameter = uniform ? sigma[0] : 0.0;
    select_kernels(simd_path);
    for (std::size_t i = 0; i < sigma.size(); ++i) {
        mass[i] = sigma[i] * sigma[i];          // 2D: mass scales with area, unit diameter = unit mass
        inertia[i] = mass[i] * sigma[i] * sigma[i] / 8.0;   // uniform disk, I = m R^2 / 2
        inv_mass[i] = 1.0 / mass[i];
        inv_inertia[i] = 1.0 / inertia[i];
    }
}

void SoftEngineImpl::select_kernels(SimdPath path) {
    const bool uniform = uniform_diameter != 0.0;
    const ForceKernel serial = select_force_kernel(contact_law, damping, tangential, uniform, path);
    team_kernel = select_team_force_kernel(contact_law, damping, tangential, uniform, path);
    kernel = serial;
}

void SoftEngineImpl::reset_runaway_limit() {
    // Faster than any speed the drive, a fall through the box or the given state can produce.
    double vmax = scene.drive.amplitude * drive.omega + std::sqrt(2.0 * g * scene.box.height) + scene.grains.initial_speed;
    for (std::size_t i = 0; i < vx.size(); ++i) vmax = std::max(vmax, std::hypot(vx[i], vy[i]));
    // Past half the smallest diameter per step a grain can pass through a partner between two
    // force evaluations, whatever the drive: that bounds the limit too.
    const double dmin = *std::min_element(sigma.begin(), sigma.end());
    v_limit = std::min(20.0 * std::max(1.0, vmax), 0.5 * dmin / dt);
}

void SoftEngineImpl::fail(const std::string& what) const {
    // Without normal damping a driven layer has no bound on its energy: say so, with the ledger,
    // since a smaller step only postpones the blow-up.
    std::string why;
    if (undamped_drive())
        why = " Nothing in the scene dissipates energy (contact.gamma_n = 0, and no friction force: contact.gamma_s = " +
              fmt(scene.contact.gamma_s) + ", contact.mu = " + fmt(scene.contact.mu) +
              "): every collision is elastic (e_n = 1), so the driven base's work (" + fmt(work_total) +
              " since the start, " + fmt(diss_total) + " of it dissipated) heats the layer without bound until a "
              "contact gives way, whatever soft.dt; a driven scene needs contact.gamma_n > 0, or contact.gamma_s > 0 "
              "with contact.mu > 0.";
    throw std::runtime_error("soft engine stopped in cycle " + std::to_string(cycle) + " (t = " + fmt(time_at(step)) +
                             ", step " + std::to_string(step) + "): " + what + why);
}

ForceContext SoftEngineImpl::context_at(std::int64_t s, bool team_list) const {
    const double t = time_at(s);
    ForceContext c;
    c.n = x.size();
    c.x = x.data();
    c.y = y.data();
    c.vx = vpx.data();
    c.vy = vpy.data();
    c.w = wp.data();
    c.sigma = sigma.data();
    c.sigma_uniform = uniform_diameter;
    if (team_list) {
        c.start = threaded.start.data();
        c.partners = threaded.partners.data();
        c.owners = threaded.owners.data();
    } else {
        c.set_neighbours(nlist);
    }
    c.width = scene.box.width;
    c.height = scene.box.height;
    c.periodic_y = periodic_y;
    c.base = has_base ? &bins : nullptr;
    c.base_y = has_base ? drive.position(t) : 0.0;
    c.base_v = has_base ? drive.velocity(t) : 0.0;
    c.base_sigma = scene.base.disk_diameter;
    c.set_contact(contact);
    // Outputs (the team kernel writes each grain's from the thread that owns it).
    auto* self = const_cast<SoftEngineImpl*>(this);
    c.set_outputs(self->fx.data(), self->fy.data(), self->fdx.data(), self->fdy.data(), self->torque.data(),
                  self->fgtx.data(), self->fgty.data());
    c.base_dissipation = &self->base_dissipation;
    c.base_terms = &self->base_terms;
    c.base_dissipation_count = 0;
    c.overlap_i = -1;
    return c;
}

void SoftEngineImpl::compute_forces() {
    const int team_size = team();
    if (team_size == 1) {
        if (rebuild_pending || list_team != 1) {
            nlist.build(x, y);
            ++list_builds;
            x_built = xu;
            y_built = y;
            rebuild_pending = false;
            list_team = 1;
        }
        ctx = context_at(step, false);
        kernel(ctx);
        potential_elastic = ctx.potential_elastic;
        energy_pending = false;
        record_lists.assign(1, {base_dissipation.data(), base_terms.data(), ctx.base_dissipation_count});
        if (ctx.overlap_i >= 0) fail_overlap();
        return;
    }
    ensure_team(team_size);
    const bool rebuild = rebuild_pending || list_team != team_size;
    team_->run([&](int t) {
        if (rebuild) team_build(t);
        const ForceContext c = context_at(step, true);
        if (t == 0) ctx = c;
        team_kernel(c, threaded, t);
        publish_records(t);
    });
    energy_pending = true;
    if (threaded.any_overlap()) {
        serial_rerun();
        fail_overlap();
    }
}

void SoftEngineImpl::ensure_team(int size) {
    if (!team_ || team_->size() != size) team_ = std::make_unique<ThreadTeam>(size);
    if (threaded.threads != size || threaded.owner.size() != x.size() || threaded.block != ledger_block ||
        threaded.strips_at_slices != spatial) {
        threaded.configure(size, x.size(), scene.box.width, scene.box.height, periodic_y, nlist.list_range(),
                           ledger_block, spatial);
        list_team = 0;
    }
    team_flags.resize(static_cast<std::size_t>(size));
    record_lists.assign(static_cast<std::size_t>(size), {nullptr, nullptr, 0});
}

// Every thread t of the team: the slices rebalanced (in the spatial order), the list for the
// current positions, the domains; the positions of the build kept for the skin test.
void SoftEngineImpl::team_build(int t) {
    if (threaded.strips_at_slices) {
        if (t == 0) threaded.rebalance(x.size());
        team_->barrier();
    }
    const GrainSlice sl = threaded.slice(t);
    std::copy(xu.begin() + static_cast<std::ptrdiff_t>(sl.begin), xu.begin() + static_cast<std::ptrdiff_t>(sl.end),
              x_built.begin() + static_cast<std::ptrdiff_t>(sl.begin));
    std::copy(y.begin() + static_cast<std::ptrdiff_t>(sl.begin), y.begin() + static_cast<std::ptrdiff_t>(sl.end),
              y_built.begin() + static_cast<std::ptrdiff_t>(sl.begin));
    threaded.build(t, *team_, x.data(), y.data(), x.size(), simd_path);
    if (t == 0) {   // read by the threads only at their next step's decision, after a barrier
        ++list_builds;
        rebuild_pending = false;
        list_team = threaded.threads;
    }
}

// Thread t's share of the kick and the ledger (and of the next drift): whole ledger blocks.  In
// the user's order, split so that the threads' costs -- 8 per grain (the kick, the ledger and the
// next drift, with the gather of forces from the threads' parts that the team has since dropped)
// and 5 per base record (base_ledger_part): fitted to per-thread times at N = 10800 on 2 threads,
// 12.9 ns per grain and 7.6 ns per record -- are as equal as whole blocks allow (each boundary at
// the block nearest its share of the total).  The records belong to the grains near the base, which a split by index alone
// may give one thread all of (a layer numbered row by row from the bottom: at N = 10800 thread 0
// held 92 % of them).  Every thread computes the same split from the published record lists;
// which thread sums a block does not change its sums.
GrainSlice SoftEngineImpl::kick_slice(int t, int threads) const {
    const std::size_t n = x.size(), nb = ledger_blocks.size();
    // In the spatial order the strips end where the grain slices do (ThreadedForces'
    // strips_at_slices, which also balances them on measured times), and the base records are
    // spread over every column: the slice itself.
    if (spatial) return threaded.slice(t);
    auto cost_below = [&](std::size_t b) {   // grains and records of blocks [0, b)
        const std::size_t g = std::min(n, b * static_cast<std::size_t>(ledger_block));
        std::size_t c = 8 * g;
        for (const RecordList& l : record_lists) c += 5 * l.before(g);
        return c;
    };
    const std::size_t total = cost_below(nb);
    auto boundary = [&](int u) {   // the block boundary nearest u / threads of the total cost
        if (u <= 0) return std::size_t{0};
        if (u >= threads) return nb;
        const std::size_t goal = total * static_cast<std::size_t>(u) / static_cast<std::size_t>(threads);
        std::size_t lo = 0, hi = nb;   // the first boundary whose cost below reaches the goal
        while (lo < hi) {
            const std::size_t mid = (lo + hi) / 2;
            if (cost_below(mid) < goal) lo = mid + 1;
            else hi = mid;
        }
        if (lo > 0 && goal - cost_below(lo - 1) < cost_below(lo) - goal) --lo;
        return lo;
    };
    const auto block = static_cast<std::size_t>(ledger_block);
    return {std::min(n, boundary(t) * block), std::min(n, boundary(t + 1) * block)};
}

// Thread t's base records, for the ledger's blocks (every thread reads them after the next meeting).
void SoftEngineImpl::publish_records(int t) {
    const ThreadedForces::Part& p = threaded.parts[static_cast<std::size_t>(t)];
    record_lists[static_cast<std::size_t>(t)] = {p.records.data(), p.terms.data(), p.count};
}

void SoftEngineImpl::serial_rerun() {
    for (auto* v : {&fx, &fy, &fdx, &fdy, &torque, &fgtx, &fgty}) std::fill(v->begin(), v->end(), 0.0);
    ctx.base_dissipation_count = 0;
    ctx.overlap_i = -1;
    kernel(ctx);
}

double SoftEngineImpl::elastic_energy() const {
    if (energy_pending) {
        // The serial kernel's sum on the same inputs, into scratch outputs.
        const std::size_t n = x.size();
        ForceContext c = ctx;
        scratch_force.assign(7 * n, 0.0);
        double* f = scratch_force.data();
        c.set_outputs(f, f + n, f + 2 * n, f + 3 * n, f + 4 * n, f + 5 * n, f + 6 * n);
        c.base_dissipation = &scratch_records;
        c.base_terms = nullptr;
        c.base_dissipation_count = 0;
        c.overlap_i = -1;
        kernel(c);
        potential_elastic = c.potential_elastic;
        energy_pending = false;
    }
    return potential_elastic;
}

void SoftEngineImpl::fail_overlap() const {
    // The user's grains, the lower index first (as the list's pairs are in the user's order).
    std::size_t first = user_grain(static_cast<std::size_t>(ctx.overlap_i));
    std::string partner = "base disk " + std::to_string(-1 - ctx.overlap_j);
    if (ctx.overlap_j >= 0) {
        const std::size_t other = user_grain(static_cast<std::size_t>(ctx.overlap_j));
        partner = "grain " + std::to_string(std::max(first, other));
        first = std::min(first, other);
    }
    fail("grain " + std::to_string(first) + " and " + partner + " overlap to r = " + fmt(ctx.overlap_ratio) +
         " sigma, deeper than the '" + core::contact_law_name(contact_law) + "' law can hold (limit " +
         fmt(law_min_factor(contact)) + " sigma)." +
         (undamped_drive()
              ? std::string()
              : " Likely cause: soft.dt = " + fmt(scene.soft.dt) + " is too large for these impact speeds" +
                    (contact_law == core::ContactLawKind::linear
                         ? std::string(", or contact.k = ") + fmt(scene.contact.k) + " is too soft"
                         : std::string()) +
                    "; reduce soft.dt."));
}

namespace {

// The second half kick of grains [i0, i1), elementwise (it vectorises), from the portable copy
// or the AVX-512 one (soft/simd_path.hpp: the same operations, so the same bits).
struct KickArrays {
    double *__restrict vx, *__restrict vy, *__restrict w;
    const double *__restrict fx, *__restrict fy, *__restrict torque, *__restrict inv_mass, *__restrict inv_inertia;
};

[[gnu::always_inline]] inline void kick_body(const KickArrays& a, std::size_t i0, std::size_t i1, double half, double g,
                                             bool tangential) {
    double *__restrict vx = a.vx, *__restrict vy = a.vy, *__restrict w = a.w;
    const double *__restrict fx = a.fx, *__restrict fy = a.fy, *__restrict im = a.inv_mass;
    for (std::size_t i = i0; i < i1; ++i) {
        vx[i] += half * fx[i] * im[i];
        vy[i] += half * (fy[i] * im[i] - g);
    }
    if (tangential) {
        const double *__restrict t = a.torque, *__restrict ii = a.inv_inertia;
        for (std::size_t i = i0; i < i1; ++i) w[i] += half * t[i] * ii[i];
    }
}

void kick(const KickArrays& a, std::size_t i0, std::size_t i1, double half, double g, bool tangential) {
    kick_body(a, i0, i1, half, g, tangential);
}

#if SAWFLOW_SIMD_AVX512
SAWFLOW_BEGIN_AVX512
void kick_avx512(const KickArrays& a, std::size_t i0, std::size_t i1, double half, double g, bool tangential) {
    kick_body(a, i0, i1, half, g, tangential);
}
SAWFLOW_END_AVX512
#endif

using KickFunction = void (*)(const KickArrays&, std::size_t, std::size_t, double, double, bool);

KickFunction select_kick(SimdPath path) {
#if SAWFLOW_SIMD_AVX512
    if (path == SimdPath::avx512) return kick_avx512;
#endif
    (void)path;
    return kick;
}

}  // namespace



// Second half kick v_n = v_{n-1/2} + dt/2 a_n (skipped at construction and after set_state,
// where v_n is given), then the ledger's W_n and D_n with the synchronised velocity v_n (see the
// header); accumulate adds the step's trapezoid share to the totals.
void SoftEngineImpl::second_kick_and_ledger(bool kick, bool accumulate, bool reflected) {
    kick_and_ledger_blocks(kick, {0, x.size()}, reflected);
    finish_ledger(accumulate);
}

void SoftEngineImpl::kick_and_ledger_blocks(bool kick, GrainSlice sl, bool reflected, NextDrift* next) {
    const auto blk = static_cast<std::size_t>(ledger_block);
    const double half = 0.5 * dt;
    const KickArrays arrays{vx.data(), vy.data(), w.data(), fx.data(), fy.data(), torque.data(), inv_mass.data(),
                            inv_inertia.data()};
    const KickFunction kick_fn = select_kick(simd_path);
    std::size_t cursor[64];   // base_ledger_part's place in each record list
    std::vector<std::size_t> more;
    std::size_t* cur = cursor;
    if (record_lists.size() > 64) {
        more.resize(record_lists.size());
        cur = more.data();
    }
    for (std::size_t u = 0; u < record_lists.size(); ++u) cur[u] = record_lists[u].before(sl.begin);
    // The records' torque powers of a block, subtracted from p_gt after its grains' terms.
    thread_local std::vector<double> torque_powers;
    std::size_t records = 0;
    for (const RecordList& l : record_lists) records += l.count;
    if (torque_powers.size() < records) torque_powers.resize(2 * records);
    // Block by block, and each block in pieces of kFusedGrains, so that a piece's arrays are
    // still in L1 for its sums and for the next drift (a block of 1024 grains' arrays are not:
    // 3.7 % of a step at h = 12, s = 20); each sum keeps its order, carried across the pieces.
    constexpr std::size_t kFusedGrains = 128;
    for (std::size_t b0 = sl.begin; b0 < sl.end; b0 += blk) {
        const std::size_t b1 = std::min(sl.end, b0 + blk);
        // The power of the dissipative forces, D_n / dt, in the velocities v_n, by channel
        // (grain-grain normal and tangential, grain-base normal and tangential): the grain-grain
        // tangential force per grain (fgt) and the torque give p_gt + (the base contacts' torque
        // power), the listed base contacts give p_bn and p_bt, and the grain-grain normal channel
        // is the rest, so the four add up to the total to rounding.  Summed per block of grains
        // (the grains' terms in index order, then their base contacts in the serial kernel's
        // order), and the blocks added in order by finish_ledger: the same sums for any number of
        // threads.
        double power_dissipative = 0.0, p_gt = 0.0, walls = 0.0;
        BaseLedgerPart base{};
        base.torque_powers = torque_powers.data();
        for (std::size_t s0 = b0; s0 < b1; s0 += kFusedGrains) {
            const std::size_t s1 = std::min(b1, s0 + kFusedGrains);
            if (kick) kick_fn(arrays, s0, s1, half, g, tangential);   // its own loop, which vectorises
            grain_ledger_sums(s0, s1, power_dissipative, p_gt);
            base_ledger_part(s1, cur, base);
            if (reflected) walls = wall_ledger_part(s0, s1, walls);
            if (next) {   // the next step's drift of the piece, which reads what the sums above read
                next->flags.merge(next->drift(offset(next->arrays, s0), s1 - s0, dt, g, next->width, next->height,
                                              next->limit2, next->skin2));
            }
        }
        for (std::size_t k = 0; k < base.n_torque_powers; ++k)
            p_gt -= torque_powers[k];   // the torque power above was the grain's total
        ledger_blocks[b0 / blk] = {power_dissipative, p_gt,        base.base_normal, base.base_tangential,
                                   base.base_fy,      base.base_fdy, base.base_fty,  walls};
    }
}

// The grains' part of a block's ledger sums over grains [s0, s1) of it, added in grain order to
// the block's running sums (the power of the dissipative forces and p_gt, see
// kick_and_ledger_blocks); zeroes fgt, which the sums were its last reader of.  A function of its
// own, the sums in locals: in the caller's loop GCC kept them in memory, a store and a reload per
// grain on their chains (kick_and_ledger_blocks took twice the time).
void SoftEngineImpl::grain_ledger_sums(std::size_t s0, std::size_t s1, double& dissipative, double& grain_tangential) {
    double pd = dissipative, pg = grain_tangential;
    const double *__restrict vx_ = vx.data(), *__restrict vy_ = vy.data(), *__restrict w_ = w.data(),
                             *__restrict fdx_ = fdx.data(), *__restrict fdy_ = fdy.data(), *__restrict torque_ = torque.data();
    double *__restrict fgtx_ = fgtx.data(), *__restrict fgty_ = fgty.data();
    if (tangential) {
        for (std::size_t i = s0; i < s1; ++i) {
            // (fdx, fdy: zeroed by the next drift, which reads fdy for the walls' work)
            pd += fdx_[i] * vx_[i] + fdy_[i] * vy_[i];
            const double pw = torque_[i] * w_[i];
            pd += pw;
            pg += fgtx_[i] * vx_[i] + fgty_[i] * vy_[i] + pw;
            fgtx_[i] = fgty_[i] = 0.0;
        }
    } else {
        for (std::size_t i = s0; i < s1; ++i) pd += fdx_[i] * vx_[i] + fdy_[i] * vy_[i];
    }
    dissipative = pd;
    grain_tangential = pg;
}

// The walls' work of the step's reflections in grains [s0, s1) of a block, added in grain order
// to the block's running sum `walls` (the same sums for any number of threads and either SIMD
// path): the F_n part the drift left in wall_work plus wall_move times the conservative y-force
// F_{n+1} (gravity and fy - fdy: the damping and friction forces' power is booked as
// dissipation, and they flip with the velocity at a reflection).  Booked whole in this step.
double SoftEngineImpl::wall_ledger_part(std::size_t s0, std::size_t s1, double walls) const {
    for (std::size_t i = s0; i < s1; ++i) walls += wall_work[i] + wall_move[i] * (fy[i] - fdy[i] - mass[i] * g);
    return walls;
}

// The base contacts' part of a block's ledger sums, for the records of grains below s1 from each
// record list's cursor on (in grain order across the lists), added to the block's running sums;
// each record's torque power is listed for p_gt, which takes them after the block's grains.
void SoftEngineImpl::base_ledger_part(std::size_t s1, std::size_t* cur, BaseLedgerPart& part) const {
    double p_bn = part.base_normal, p_bt = part.base_tangential, base_fy_ = part.base_fy, base_fdy_ = part.base_fdy,
           base_fty_ = part.base_fty;
    double* __restrict torque_powers = part.torque_powers;
    std::size_t n_powers = part.n_torque_powers;
    // (The engine's arrays and flag in locals: through the members, GCC reloaded them for every
    // record, the stores above being able to reach them as far as it could tell.)
    const double *__restrict vx_ = vx.data(), *__restrict vy_ = vy.data(), *__restrict w_ = w.data();
    const bool tangential_ = tangential;
    const auto add = [&](const BaseContactDissipation& r, const BaseContactTerms& term) {
        const std::size_t i = static_cast<std::size_t>(r.grain);
        p_bn += r.nx * vx_[i] + r.ny * vy_[i];
        const double pw = r.torque * w_[i];
        p_bt += r.tx * vx_[i] + r.ty * vy_[i] + pw;
        torque_powers[n_powers++] = pw;
        base_fy_ += term.fy;
        base_fdy_ += term.fdy;
        if (tangential_) base_fty_ += term.fty;
    };
    const auto bound = static_cast<std::int32_t>(s1);
    if (record_lists.size() == 1) {   // the serial kernel's one list: its records in order
        const RecordList& l = record_lists[0];
        std::size_t k = cur[0];
        for (; k < l.count && l.records[k].grain < bound; ++k) add(l.records[k], l.terms[k]);
        cur[0] = k;
    } else {
        for (;;) {   // the records of grains below s1, in grain order across the lists
            std::size_t best = record_lists.size();
            std::int32_t best_grain = bound;
            for (std::size_t u = 0; u < record_lists.size(); ++u)
                if (cur[u] < record_lists[u].count && record_lists[u].records[cur[u]].grain < best_grain) {
                    best = u;
                    best_grain = record_lists[u].records[cur[u]].grain;
                }
            if (best == record_lists.size()) break;
            const RecordList& l = record_lists[best];
            std::size_t& k = cur[best];
            for (; k < l.count && l.records[k].grain == best_grain; ++k) add(l.records[k], l.terms[k]);
        }
    }
    part.base_normal = p_bn;
    part.base_tangential = p_bt;
    part.base_fy = base_fy_;
    part.base_fdy = base_fdy_;
    part.base_fty = base_fty_;
    part.n_torque_powers = n_powers;
}

void SoftEngineImpl::finish_ledger(bool accumulate) {
    LedgerSums sum{};
    if (!ledger_blocks.empty()) sum = ledger_blocks[0];
    for (std::size_t b = 1; b < ledger_blocks.size(); ++b) {
        const LedgerSums& l = ledger_blocks[b];
        sum.dissipative += l.dissipative;
        sum.grain_tangential += l.grain_tangential;
        sum.base_normal += l.base_normal;
        sum.base_tangential += l.base_tangential;
        sum.base_fy += l.base_fy;
        sum.base_fdy += l.base_fdy;
        sum.base_fty += l.base_fty;
        sum.walls += l.walls;
    }
    const double power_dissipative = sum.dissipative, p_gt = sum.grain_tangential, p_bn = sum.base_normal,
                 p_bt = sum.base_tangential;
    base_force_y = sum.base_fy;
    base_dissipative_y = sum.base_fdy;
    base_tangential_y = sum.base_fty;
    const double p_gn = power_dissipative - p_gt - p_bn - p_bt;
    const double v_base = ctx.base_v;
    const double w_prev = step_work, d_prev = step_diss;
    const core::DissipationChannels c_prev = step_channels;
    step_work = dt * v_base * base_force_y;
    step_diss = -dt * (power_dissipative - v_base * base_dissipative_y);
    // The base's share of -v_b F^base_dissipative_y goes to the base channels.
    const double base_normal_y = base_dissipative_y - base_tangential_y;
    step_channels = {-dt * p_gn, -dt * p_gt, -dt * (p_bn - v_base * base_normal_y),
                     -dt * (p_bt - v_base * base_tangential_y)};
    if (accumulate) {
        const double dw = 0.5 * (w_prev + step_work), dd = 0.5 * (d_prev + step_diss);
        work_total += dw;
        diss_total += dd;
        walls_total += sum.walls;
        observer.work_walls += sum.walls;
        observer.work_base += dw;
        observer.dissipated += dd;
        const core::DissipationChannels dc{0.5 * (c_prev.normal_grain + step_channels.normal_grain),
                                           0.5 * (c_prev.tangential_grain + step_channels.tangential_grain),
                                           0.5 * (c_prev.normal_base + step_channels.normal_base),
                                           0.5 * (c_prev.tangential_base + step_channels.tangential_base)};
        channels_total += dc;
        observer.channels += dc;
    }
}

void SoftEngineImpl::step_once(bool drift_next) {
    const std::size_t n = x.size();
    // First half kick and drift: v_{n+1/2}, x_{n+1}; then the predicted v~_{n+1} that the
    // velocity-dependent forces at n+1 see (made already, with the previous step's kick, when
    // that step drifted ahead).
    const DriftArrays arrays = drift_arrays();
    const double width = scene.box.width, height = scene.box.height, limit2 = v_limit * v_limit, skin2 = skin * skin;
    bool booked = walls_near && !periodic_y;
    DriftFlags flags;
    if (drifted_ahead) {
        flags = ahead_flags;
        booked = ahead_booked;
        drifted_ahead = false;
    } else {
        flags = select_drift(periodic_y, bottom_wall, tangential, booked, simd_path)(arrays, n, dt, g, width, height,
                                                                                     limit2, skin2);
    }
    walls_near = walls_within_reach(flags.highest, flags.lowest);
    observer.top_wall_hits += flags.top_hits;
    top_hits_total += flags.top_hits;
    ++step;   // the positions are now those of the new step, where any failure is reported
    if (flags.too_fast) fail_too_fast();
    // The list stays valid while every pair has closed in by less than the skin.  For any common
    // vector c, |d_i - d_j| <= |d_i - c| + |d_j - c| (d the displacements since the build), so
    // it is enough that max |d_i - c| <= skin / 2.  c = 0 is the usual test; c = the mean
    // displacement also discounts the layer's coherent flight, which is most of the motion here.
    if (flags.past_skin && !within_skin_of_mean()) rebuild_pending = true;
    compute_forces();
    // (A reflection in an unbooked drift would need a grain past the runaway limit: the run has
    // stopped above.)
    const bool reflected = booked && flags.top_hits + flags.bottom_hits > 0;
    if (!drift_next) {
        second_kick_and_ledger(true, true, reflected);
        return;
    }
    // The kick, the ledger's sums and the next step's drift block by block (each block's arrays
    // read once from memory for all three: the same arithmetic, the same bits).
    ahead_booked = walls_near && !periodic_y;
    NextDrift next{select_drift(periodic_y, bottom_wall, tangential, ahead_booked, simd_path), arrays, width, height,
                   limit2, skin2, DriftFlags{}};
    kick_and_ledger_blocks(true, {0, n}, reflected, &next);
    finish_ledger(true);
    ahead_flags = next.flags;
    drifted_ahead = true;
}

void SoftEngineImpl::fail_too_fast() const {
    // The user's first grain past the limit (a reflection keeps |v|), or the last grain if none
    // is (the drift's flag then came from a non-finite speed the test below cannot see).
    const double limit2 = v_limit * v_limit;
    const std::size_t n = x.size();
    std::size_t bad_user = n;
    for (std::size_t k = 0; k < n; ++k)
        if (!(vx[k] * vx[k] + vy[k] * vy[k] <= limit2)) bad_user = std::min(bad_user, user_grain(k));
    if (bad_user == n) bad_user = n - 1;
    std::size_t bad = 0;
    while (user_grain(bad) != bad_user) ++bad;
    const double v = std::hypot(vx[bad], vy[bad]);
    fail("grain " + std::to_string(bad_user) +
         (std::isfinite(v) ? " reached speed " + fmt(v) : std::string(" has a non-finite velocity")) +
         " (runaway limit " + fmt(v_limit) + ", the smaller of 20 times the largest speed the drive, a fall "
         "through the box or the given state can produce, and half the smallest diameter per step): the "
         "integration is unstable or grains can pass through each other; reduce soft.dt (now " +
         fmt(scene.soft.dt) + ")");
}

// The mean displacement since the build is summed per block of grains and the blocks in order
// (as the ledger), so the rebuild decisions do not depend on the number of threads.
bool SoftEngineImpl::within_skin_of_mean() const {
    const auto blk = static_cast<std::size_t>(ledger_block);
    const std::size_t n = x.size();
    double cx = 0.0, cy = 0.0;
    for (std::size_t b0 = 0; b0 < n; b0 += blk) {
        double sx = 0.0, sy = 0.0;
        for (std::size_t i = b0; i < std::min(n, b0 + blk); ++i) {
            sx += xu[i] - x_built[i];
            sy += y[i] - y_built[i];
        }
        cx = b0 == 0 ? sx : cx + sx;
        cy = b0 == 0 ? sy : cy + sy;
    }
    cx /= static_cast<double>(n);
    cy /= static_cast<double>(n);
    const double limit2 = 0.25 * skin * skin;
    for (std::size_t i = 0; i < n; ++i) {
        const double ex = xu[i] - x_built[i] - cx, ey = y[i] - y_built[i] - cy;
        if (ex * ex + ey * ey > limit2) return false;
    }
    return true;
}

// within_skin_of_mean on the team (every thread calls it; two barriers).
bool SoftEngineImpl::team_within_skin(int t, GrainSlice sl) {
    const auto blk = static_cast<std::size_t>(ledger_block);
    const std::size_t n = x.size();
    for (std::size_t b0 = sl.begin; b0 < sl.end; b0 += blk) {
        double sx = 0.0, sy = 0.0;
        for (std::size_t i = b0; i < std::min(sl.end, b0 + blk); ++i) {
            sx += xu[i] - x_built[i];
            sy += y[i] - y_built[i];
        }
        skin_blocks[b0 / blk] = {sx, sy};
    }
    team_->barrier();
    double cx = skin_blocks[0][0], cy = skin_blocks[0][1];
    for (std::size_t b = 1; b < skin_blocks.size(); ++b) {
        cx += skin_blocks[b][0];
        cy += skin_blocks[b][1];
    }
    cx /= static_cast<double>(n);
    cy /= static_cast<double>(n);
    const double limit2 = 0.25 * skin * skin;
    bool ok = true;
    for (std::size_t i = sl.begin; i < sl.end && ok; ++i) {
        const double ex = xu[i] - x_built[i] - cx, ey = y[i] - y_built[i] - cy;
        ok = !(ex * ex + ey * ey > limit2);
    }
    team_flags[static_cast<std::size_t>(t)].within_skin = ok;
    team_->barrier();
    for (const TeamFlags& f : team_flags)
        if (!f.within_skin) return false;
    return true;
}

void SoftEngineImpl::begin_cycle() {
    renumber();
    observer.begin(user_view(y), z_offset(), user_view(xu));
    // The neighbour list is rebuilt at the first step of every cycle, so that the state at a
    // cycle boundary determines the rest of the run (a restart continues bit for bit).
    rebuild_pending = true;
}

core::CycleRecord SoftEngineImpl::end_cycle() {
    return observer.end(cycle, time_at(step), period, user_view(xu), ledger_now());
}

std::vector<core::CycleRecord> SoftEngineImpl::run_to_step(std::int64_t target) {
    if (team() > 1 && step < target) return run_team(target);
    std::vector<core::CycleRecord> out;
    while (step < target) {
        step_once(step + 1 < target && (step + 1) % steps_per_cycle != 0);
        if (step % steps_per_cycle == 0) {
            out.push_back(end_cycle());
            ++cycle;
            begin_cycle();
        }
    }
    return out;
}

// step_once and the cycle ends of run_to_step on the team: the threads stay in one job for the
// whole advance and meet twice a step -- after the drift (the flags: a failure, a rebuild) and
// after the forces (before each kicks and sums the ledger of its slice, and drifts it for the
// next step when no cycle ends) -- plus the
// rebuilds' meetings and one pair at every cycle end, where thread 0 runs the observers.  The
// ledger's totals of a step are added by thread 0 after the next meeting.  A failure stops every
// thread at the same meeting and is reported afterwards, as step_once reports it.
std::vector<core::CycleRecord> SoftEngineImpl::run_team(std::int64_t target) {
    std::vector<core::CycleRecord> out;
    const int T = team();
    ensure_team(T);
    const DriftArrays arrays = drift_arrays();
    const DriftFunction drift_lean = select_drift(periodic_y, bottom_wall, tangential, false, simd_path),
                        drift_booking = select_drift(periodic_y, bottom_wall, tangential, !periodic_y, simd_path);
    const double width = scene.box.width, height = scene.box.height, limit2 = v_limit * v_limit, skin2 = skin * skin;
    const std::int64_t first = step;
    bool too_fast = false, overlap = false, last_ledger_open = false;
    team_->run([&](int t) {
        GrainSlice sl = threaded.slice(t);   // moved by the rebalances at the builds
        double& busy = threaded.parts[static_cast<std::size_t>(t)].busy;
        using Clock = std::chrono::steady_clock;
        // The grains this thread kicks and then drifts: a step's kick slice (kick_slice, balanced
        // with the base records) is also the next step's drift slice, since the drift reads what
        // the kick wrote with no meeting between them.
        GrainSlice moved = sl;
        TeamFlags& mine = team_flags[static_cast<std::size_t>(t)];
        bool ledger_open = false;   // thread 0: a step's ledger blocks not yet added up
        bool near = walls_near;     // every thread decides alike, from the same flags
        bool drifted = false;   // this step's drift made with the previous step's kick
        for (std::int64_t s = first; s < target;) {
            const bool booked = near && !periodic_y;
            Clock::time_point start = Clock::now();
            if (!drifted)
                mine.drift = (booked ? drift_booking : drift_lean)(offset(arrays, moved.begin), moved.end - moved.begin,
                                                                    dt, g, width, height, limit2, skin2);
            drifted = false;
            busy += std::chrono::duration<double>(Clock::now() - start).count();
            team_->barrier();
            DriftFlags all;
            for (const TeamFlags& f : team_flags) all.merge(f.drift);
            const bool fast = all.too_fast, past = all.past_skin;
            const std::int64_t hits = all.top_hits, lows = all.bottom_hits;
            near = walls_within_reach(all.highest, all.lowest);
            ++s;
            if (t == 0) {
                if (ledger_open) finish_ledger(true);
                ledger_open = false;
                observer.top_wall_hits += hits;
                top_hits_total += hits;
                step = s;
                too_fast = fast;
            }
            if (fast) break;
            bool rebuild = rebuild_pending || list_team != T;
            if (!rebuild && past) rebuild = !team_within_skin(t, sl);
            if (rebuild) {
                team_build(t);
                sl = threaded.slice(t);
            }
            start = Clock::now();
            const ForceContext c = context_at(s, true);
            if (t == 0) ctx = c;
            team_kernel(c, threaded, t);
            publish_records(t);
            busy += std::chrono::duration<double>(Clock::now() - start).count();
            team_->barrier();
            if (threaded.any_overlap()) {
                if (t == 0) overlap = true;
                break;
            }
            start = Clock::now();
            moved = kick_slice(t, T);
            // With the next step's drift of the same slice (read by the others only after the
            // next meeting, once they have read this step's flags) unless a cycle ends here.
            if (s < target && s % steps_per_cycle != 0) {
                NextDrift next{near && !periodic_y ? drift_booking : drift_lean, arrays, width, height, limit2, skin2,
                               DriftFlags{}};
                kick_and_ledger_blocks(true, moved, booked && hits + lows > 0, &next);
                mine.drift = next.flags;
                drifted = true;
            } else {
                kick_and_ledger_blocks(true, moved, booked && hits + lows > 0);
            }
            busy += std::chrono::duration<double>(Clock::now() - start).count();
            ledger_open = true;
            if (s % steps_per_cycle == 0) {
                team_->barrier();
                if (t == 0) {
                    finish_ledger(true);
                    energy_pending = true;
                    out.push_back(end_cycle());
                    ++cycle;
                    begin_cycle();
                }
                ledger_open = false;
                team_->barrier();
            }
        }
        if (t == 0) {   // added up once every thread has finished
            last_ledger_open = ledger_open;
            walls_near = near;
        }
    });
    if (last_ledger_open) finish_ledger(true);
    // The last evaluation's elastic energy is not taken yet, unless it ended a cycle: end_cycle
    // took it, before begin_cycle's renumber left the team's list in the old slots.
    if (too_fast || overlap || step % steps_per_cycle != 0) energy_pending = true;
    if (too_fast) fail_too_fast();
    if (overlap) {
        serial_rerun();
        fail_overlap();
    }
    return out;
}

core::EnergyLedger SoftEngineImpl::ledger_now() const {
    core::EnergyLedger e;
    const std::size_t n = x.size();
    for (std::size_t i = 0; i < n; ++i) {
        e.kinetic_translational += 0.5 * mass[i] * (vx[i] * vx[i] + vy[i] * vy[i]);
        e.kinetic_rotational += 0.5 * inertia[i] * w[i] * w[i];
        e.potential_gravity += mass[i] * g * y[i];
    }
    e.potential_elastic = elastic_energy();
    e.work_base = work_total;
    e.work_walls = walls_total;
    e.dissipated = diss_total;
    e.channels = channels_total;
    e.kinetic_fluctuation = core::fluctuation_kinetic_energy(mass, vx, vy);
    return e;
}

// ---------------------------------------------------------------------------------------------

SoftEngine::SoftEngine(const core::Scene& scene, int threads)
    : impl_(std::make_unique<SoftEngineImpl>(scene, threads)) {}
SoftEngine::~SoftEngine() = default;
SoftEngine::SoftEngine(SoftEngine&&) noexcept = default;
SoftEngine& SoftEngine::operator=(SoftEngine&&) noexcept = default;

std::vector<core::CycleRecord> SoftEngine::advance_cycles(std::int64_t n) {
    if (n < 0) throw std::invalid_argument("advance_cycles: n = " + std::to_string(n) + " must be >= 0");
    return impl_->run_to_step((impl_->cycle + n) * impl_->steps_per_cycle);
}

std::vector<core::CycleRecord> SoftEngine::advance_to(double t) {
    if (!std::isfinite(t)) throw std::invalid_argument("advance_to: t = " + fmt(t) + " is not finite");
    const auto target = static_cast<std::int64_t>(std::floor((t - impl_->t0) / impl_->dt + 1e-9));
    if (target < impl_->step)
        throw std::invalid_argument("advance_to: t = " + fmt(t) + " is before the current time " + fmt(time()));
    return impl_->run_to_step(target);
}

double SoftEngine::time() const { return impl_->time_at(impl_->step); }
double SoftEngine::dt() const { return impl_->dt; }
double SoftEngine::period() const { return impl_->period; }
std::int64_t SoftEngine::step() const { return impl_->step; }
std::int64_t SoftEngine::cycle() const { return impl_->cycle; }
std::size_t SoftEngine::size() const { return impl_->x.size(); }
std::vector<double> SoftEngine::x() const { return impl_->user_view(impl_->x); }
std::vector<double> SoftEngine::y() const { return impl_->user_view(impl_->y); }
std::vector<double> SoftEngine::vx() const { return impl_->user_view(impl_->vx); }
std::vector<double> SoftEngine::vy() const { return impl_->user_view(impl_->vy); }
std::vector<double> SoftEngine::omega() const { return impl_->user_view(impl_->w); }
std::vector<double> SoftEngine::diameter() const { return impl_->user_view(impl_->sigma); }
std::vector<double> SoftEngine::mass() const { return impl_->user_view(impl_->mass); }
std::vector<double> SoftEngine::x_unwrapped() const { return impl_->user_view(impl_->xu); }
double SoftEngine::base_offset() const { return impl_->has_base ? impl_->drive.position(time()) : 0.0; }
core::EnergyLedger SoftEngine::energy() const { return impl_->ledger_now(); }
std::int64_t SoftEngine::top_wall_hits() const { return impl_->top_hits_total; }
std::int64_t SoftEngine::neighbour_rebuilds() const { return impl_->list_builds; }
SimdPath SoftEngine::simd_path() const { return impl_->simd_path; }
void SoftEngine::set_simd_path(SimdPath path) {
    impl_->select_kernels(path);   // refuses a path this build or CPU lacks, before anything changes
    impl_->nlist.set_simd_path(path);
    impl_->simd_path = path;
}
int SoftEngine::threads() const { return impl_->threads; }
int SoftEngine::threads_used() const { return impl_->team(); }
void SoftEngine::set_threads(int threads) { impl_->threads = checked_threads(threads); }
std::int64_t SoftEngine::spatial_order_grains() const { return impl_->spatial_order_grains; }
void SoftEngine::set_spatial_order_grains(std::int64_t n) {
    if (n < 1)
        throw std::invalid_argument("spatial_order_grains = " + std::to_string(n) + " must be at least 1");
    impl_->spatial_order_grains = n;
    impl_->renumber();   // at once, so that a team never meets a change of the ledger's block mid-run
}
std::int64_t SoftEngine::grains_per_thread() const { return impl_->grains_per_thread; }
void SoftEngine::set_grains_per_thread(std::int64_t n) {
    if (n < 1) throw std::invalid_argument("grains_per_thread = " + std::to_string(n) + " must be at least 1");
    impl_->grains_per_thread = n;
}

int SoftEngine::default_threads() {
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, std::min(CPU_COUNT(&set), max_threads));
    return std::max(1, std::min(static_cast<int>(std::thread::hardware_concurrency()), max_threads));
}

void SoftEngine::set_state(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& vx,
                           const std::vector<double>& vy, const std::vector<double>& omega,
                           const std::vector<double>& diameter) {
    SoftEngineImpl& e = *impl_;
    const std::size_t n = core::checked_state_size(e.x.size(), x, y, vx, vy, omega, diameter,
                                                   e.scene.grains.diameter_max);
    // Inside the box (core/state_check.hpp), checked before anything changes.
    core::BoxBounds box{e.scene.box.width, e.scene.box.height, e.periodic_y, e.has_base ? &e.geometry : nullptr,
                        e.z_offset()};
    // (The engine's arrays in the user's order: the given ones are.)
    const std::vector<double> x_now = e.user_view(e.x), y_now = e.user_view(e.y), d_now = e.user_view(e.sigma),
                              vx_now = e.user_view(e.vx), vy_now = e.user_view(e.vy);
    core::check_in_box(box, x.empty() ? x_now : x, y.empty() ? y_now : y, diameter.empty() ? d_now : diameter);
    {
        // Faster than half the smallest diameter per step a grain can pass through a partner
        // between two force evaluations (the runaway limit's bound, reset_runaway_limit).
        const std::vector<double>& d = diameter.empty() ? d_now : diameter;
        const std::vector<double>& ux = vx.empty() ? vx_now : vx;
        const std::vector<double>& uy = vy.empty() ? vy_now : vy;
        const double vmax = 0.5 * *std::min_element(d.begin(), d.end()) / e.dt;
        for (std::size_t i = 0; i < n; ++i) {
            const double v = std::hypot(ux[i], uy[i]);
            if (!(v < vmax))
                throw std::invalid_argument("set_state: grain " + std::to_string(i) + " moves at speed " + core::fmt(v) +
                                            ": out of range for soft.dt = " + core::fmt(e.scene.soft.dt) +
                                            ": must be < " + fmt(vmax) +
                                            " (half the smallest diameter per step: faster, a grain can pass "
                                            "through a partner between two force evaluations)");
        }
    }
    // The latest evaluation's elastic energy, not taken yet, is of the state being replaced (and of
    // arrays a resize frees): the forces of the new state set it again.
    e.energy_pending = false;
    e.to_user_order();
    if (!diameter.empty()) {
        e.resize(n);
        e.sigma = diameter;
        e.set_masses();
    }
    if (!x.empty()) {
        // Keep the unwrapped coordinate continuous across the jump to the new position.
        for (std::size_t i = 0; i < n; ++i) {
            double xi = std::fmod(x[i], e.scene.box.width);
            if (xi < 0.0) xi += e.scene.box.width;
            e.xu[i] += xi - e.x[i];
            e.x[i] = xi;
        }
    }
    if (!y.empty()) e.y = y;
    if (!vx.empty()) e.vx = vx;
    if (!vy.empty()) e.vy = vy;
    if (!omega.empty()) e.w = omega;
    e.renumber();
    e.reset_runaway_limit();
    e.forces_of_given_state();
    e.second_kick_and_ledger(false, false);
    e.observer.reassign(e.user_view(e.y), e.z_offset(), e.user_view(e.xu));
    e.rebuild_pending = true;
}

SoftCheckpoint SoftEngine::checkpoint() const {
    const SoftEngineImpl& e = *impl_;
    if (e.step % e.steps_per_cycle != 0)
        throw std::runtime_error("checkpoint: the engine is at step " + std::to_string(e.step) +
                                 ", inside a cycle; checkpoints are taken only at cycle boundaries");
    SoftCheckpoint c;
    c.step = e.step;
    c.cycle = e.cycle;
    // In the user's order: restore derives the internal order from the state (renumber).
    c.x = e.user_view(e.x);
    c.y = e.user_view(e.y);
    c.vx = e.user_view(e.vx);
    c.vy = e.user_view(e.vy);
    c.omega = e.user_view(e.w);
    c.fx = e.user_view(e.fx);
    c.fy = e.user_view(e.fy);
    c.torque = e.user_view(e.torque);
    c.x_unwrapped = e.user_view(e.xu);
    c.diameter = e.user_view(e.sigma);
    c.boundary_power = {e.step_work, e.step_diss, e.step_channels.normal_grain, e.step_channels.tangential_grain,
                        e.step_channels.normal_base, e.step_channels.tangential_base};
    c.fy_dissipative = e.user_view(e.fdy);
    c.work_base_total = e.work_total;
    c.work_walls_total = e.walls_total;
    c.dissipated_total = e.diss_total;
    c.dissipated_channels_total = e.channels_total;
    c.top_wall_hits_total = e.top_hits_total;
    c.neighbour_rebuilds = e.list_builds;
    c.rng_state = e.rng_state;
    return c;
}

void SoftEngine::restore(const SoftCheckpoint& c) {
    SoftEngineImpl& e = *impl_;
    const std::size_t n = c.diameter.size();
    for (const auto* v : {&c.x, &c.y, &c.vx, &c.vy, &c.omega, &c.fx, &c.fy, &c.torque, &c.x_unwrapped})
        if (v->size() != n)
            throw std::invalid_argument("restore: checkpoint arrays disagree in length (" + std::to_string(v->size()) +
                                        " vs " + std::to_string(n) + " diameters)");
    if (c.boundary_power.size() != 2 && c.boundary_power.size() != 6)
        throw std::invalid_argument("restore: boundary_power must hold 2 values (work, dissipation) or 6 (and the "
                                    "dissipation's 4 channels)");
    // The checks set_state makes (finite state, diameters in (0, diameter_max]), then the rest of
    // the checkpoint finite too: a damaged checkpoint is refused, never run on.
    core::checked_state_size(e.x.size(), c.x, c.y, c.vx, c.vy, c.omega, c.diameter, e.scene.grains.diameter_max,
                             "restore");
    auto finite = [](const std::vector<double>& v, const char* name) {
        for (std::size_t i = 0; i < v.size(); ++i)
            if (!std::isfinite(v[i]))
                throw std::invalid_argument(std::string("restore: ") + name + "[" + std::to_string(i) + "] = " +
                                            core::fmt(v[i]) + " is not finite");
    };
    finite(c.fx, "fx");
    finite(c.fy, "fy");
    finite(c.torque, "torque");
    finite(c.fy_dissipative, "fy_dissipative");
    if (!c.fy_dissipative.empty() && c.fy_dissipative.size() != n)
        throw std::invalid_argument("restore: fy_dissipative holds " + std::to_string(c.fy_dissipative.size()) +
                                    " values for " + std::to_string(n) + " grains");
    finite(c.x_unwrapped, "x_unwrapped");
    finite(c.boundary_power, "boundary_power");
    finite({c.work_base_total, c.work_walls_total, c.dissipated_total},
           "work_base_total, work_walls_total, dissipated_total");
    if (c.step % e.steps_per_cycle != 0 || c.step != c.cycle * e.steps_per_cycle)
        throw std::invalid_argument("restore: step " + std::to_string(c.step) + " and cycle " + std::to_string(c.cycle) +
                                    " are not a cycle boundary of this scene (" + std::to_string(e.steps_per_cycle) +
                                    " steps per cycle)");
    e.resize(n);
    e.sigma = c.diameter;
    e.set_masses();
    e.x = c.x;
    e.y = c.y;
    e.vx = c.vx;
    e.vy = c.vy;
    e.w = c.omega;
    e.fx = c.fx;
    e.fy = c.fy;
    e.torque = c.torque;
    e.xu = c.x_unwrapped;
    e.step = c.step;
    e.cycle = c.cycle;
    e.step_work = c.boundary_power[0];
    e.step_diss = c.boundary_power[1];
    // A checkpoint from before the channels were carried: the boundary step's channels as zero.
    e.step_channels = c.boundary_power.size() == 6
                          ? core::DissipationChannels{c.boundary_power[2], c.boundary_power[3], c.boundary_power[4],
                                                      c.boundary_power[5]}
                          : core::DissipationChannels{};
    e.work_total = c.work_base_total;
    e.walls_total = c.work_walls_total;
    e.diss_total = c.dissipated_total;
    e.channels_total = c.dissipated_channels_total;
    e.top_hits_total = c.top_wall_hits_total;
    e.rng_state = c.rng_state;
    e.reset_runaway_limit();
    // The elastic energy at the boundary is needed for the ledger: evaluate it without touching
    // the restored forces (the forces of the original run saw predicted velocities).
    {
        std::vector<double> fx_keep = e.fx, fy_keep = e.fy, t_keep = e.torque;
        e.forces_of_given_state();
        e.fx.swap(fx_keep);
        e.fy.swap(fy_keep);
        e.torque.swap(t_keep);
        // As after the boundary step of the original run: the dissipative parts were read there,
        // and fdy is kept for the next drift's walls' work.
        for (auto* v : {&e.fdx, &e.fgtx, &e.fgty}) std::fill(v->begin(), v->end(), 0.0);
        if (c.fy_dissipative.size() == n) e.fdy = c.fy_dissipative;
        e.ctx.base_dissipation_count = 0;
    }
    e.begin_cycle();
    // After the build above, which the original run did not make at this boundary (it rebuilds
    // at the first step of the cycle, as the restored engine will too).
    e.list_builds = c.neighbour_rebuilds;
}

double SoftEngine::max_stable_dt(const core::Scene& scene) {
    scene.validate();
    // In units of soft.dt, which the engine scales by 1 / sqrt(contact.stiffness_scale).
    return core::soft_step_limit(scene).dt / core::scaled_contact(scene.contact).time_factor;
}

}  // namespace sawflow::soft
