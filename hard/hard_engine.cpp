// The event-driven hard-disk engine; see hard_engine.hpp for the model and the ledger.
//
// Calendar: one slot per grain holds that grain's earliest predicted event (a collision with a
// grain, the base or a wall, a cell crossing, or the end of a base-search horizon) in an
// EventCalendar.  A grain-grain prediction stores the partner's collision counter; when the
// event comes up with a changed counter it is stale and the grain is simply predicted again.
// That lazy invalidation is enough with one event per grain: if grain k's earliest event was
// with i and i collided first, k's other events are all later than the stale one, and i's new
// trajectory was checked against k when i was predicted again (D. C. Rapaport, The Art of
// Molecular Dynamics Simulation, 2nd ed. (2004), ch. 14; B. D. Lubachevsky, J. Comput. Phys.
// 94, 255 (1991)).
//
// Cells (hard/cell_grid.hpp): a grid of cells at least diameter_max wide, periodic in x (and in y
// for a bulk box); the bottom row is open downwards and the top row upwards.  A grain is
// predicted against the grains of its 3 x 3 block of cells up to the time it leaves its cell,
// and against the base only from the rows the base can reach, with the base elements near its
// column (hard/base_candidates.hpp), over a horizon that ends at the earlier of its other events
// and period / 8 (then a horizon event predicts it again), so the transcendental searches stay
// short.  The no-overlap invariant is checked apart from all of this (hard/overlap_check.hpp).
#include "hard/hard_engine.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/base_geometry.hpp"
#include "core/cycle_observer.hpp"
#include "core/drive.hpp"
#include "core/format.hpp"
#include "core/grain_set.hpp"
#include "core/state_check.hpp"
#include "hard/base_candidates.hpp"
#include "hard/cell_grid.hpp"
#include "hard/collision_prediction.hpp"
#include "hard/collision_rules.hpp"
#include "hard/event_calendar.hpp"
#include "hard/overlap_check.hpp"
#include "hard/restitution_law.hpp"
#include "hard/tangential_law.hpp"

namespace sawflow::hard {

namespace {

using core::fmt;

using CollisionCount = std::uint32_t;

enum class EventKind : std::uint8_t { None, Grain, BasePoint, BaseSegment, TopWall, Floor, Cell, Horizon, LiftOff };

// Events processed between two checks of the event rate: 64 per grain, within [2^10, 2^16], so
// that a small system is checked often and a large one does not pay for it.
std::int64_t storm_window(std::size_t n) {
    return std::clamp<std::int64_t>(64 * static_cast<std::int64_t>(n), 1 << 10, 1 << 16);
}

// The motion of what carries a resting grain: the base's drive, or, in a box without a base, the
// floor at y = 0, which does not move (the drive's frequency still sets the cycles).
core::DriveMotion support_motion(const core::Scene& s) {
    core::Drive d = s.drive;
    if (core::base_kind(s.base) == core::BaseKind::none) d.amplitude = 0.0;
    return core::DriveMotion(d);
}

core::Scene validated(const core::Scene& s) {
    s.validate();
    const double dmax = s.grains.diameter_max;
    if (s.box.width < 3.0 * dmax)
        throw std::invalid_argument("box.width = " + fmt(s.box.width) + " is out of range for the hard engine: must be >= " +
                                    fmt(3.0 * dmax) + " (3 grains.diameter_max, so that its cell list has 3 columns)");
    if (s.box.periodic_y && s.box.height < 3.0 * dmax)
        throw std::invalid_argument("box.height = " + fmt(s.box.height) +
                                    " is out of range for the hard engine with box.periodic_y: must be >= " +
                                    fmt(3.0 * dmax) + " (3 grains.diameter_max)");
    return s;
}

}  // namespace

class HardEngineImpl {
public:
    explicit HardEngineImpl(const core::Scene& s);

    void resize(std::size_t n);
    void set_masses();
    void rebuild();                      // cells from positions, then every grain predicted
    void sync(double t);                 // every grain advanced to t, positions wrapped
    void advance(std::size_t i, double t);
    // entered: the face through which the grain has just crossed into its cell (a cell crossing
    // leaves its flight unchanged), or -1 for a full prediction.
    void predict(std::size_t i, int entered = -1);
    // predict(i) then predict(j), of two grains that have just collided (see the definition).
    void predict_pair(std::size_t i, std::size_t j);
    // A flying grain's prediction in three parts: the cell exit and the candidates gathered from
    // its block (begin), the scan of the candidates for the earliest pair event (one grain, or
    // two at once), and the pending pair event, the walls and the base, into the calendar (end).
    struct Prediction {
        std::size_t i;
        double t;
        Flight fi;
        int cx, cy;
        CellExit exit;
        double pair_best;              // earliest pair delay so far, +inf if none
        std::uint32_t pair_partner;
        std::uint32_t* cand;           // candidates not yet scanned (one word of room after them)
        std::size_t n_cand;
    };
    void begin_prediction(Prediction& p, std::size_t i, int entered, std::uint32_t* cand);
    void scan_pairs(Prediction& p);
    void scan_pairs2(Prediction& a, Prediction& b);
#if SAWFLOW_HARD_AVX2
    // The same scans four candidates per pass (disk_disk_time4), on a CPU with AVX2 (avx2, set
    // at construction), for flying candidates only (while grains rest, scan_pairs): the same
    // results bit for bit, every candidate's delay being the scalar one and the earliest kept in
    // candidate order.  (Eight AVX-512 lanes, bit for bit the same, ran the elastic gas at
    // 0.70-0.85 times the events per second of these, with gathers or scalar loads alike: the
    // 512-bit division and square root likely lower the clock for the scalar event loop around.)
    __attribute__((target("avx2"))) void scan_pairs_avx2(Prediction& p);
    __attribute__((target("avx2"))) void scan_pairs2_avx2(Prediction& a, Prediction& b);
    bool avx2 = false;
#endif
    void end_prediction(Prediction& p);
    void predict_resting(std::size_t i);
    void handle(std::size_t i, double te);
    // The nearest periodic image of a separation (x always periodic, y in a bulk box); in the
    // class so that it inlines into predict's candidate loop.
#if defined(__SSE2__)
    // minimum_image of one coordinate, lane by lane (half = period / 2): d - period if
    // d > half, d - (-period) = d + period if d < -half, else d - 0 = d, each the scalar
    // operation's result bit for bit (d - +0 is d, -0 and NaN included), in six operations
    // instead of the two nested selects' ten.
    static __m128d nearest_image2(__m128d d, __m128d half, __m128d period) {
        const __m128d minus = _mm_xor_pd(half, _mm_set1_pd(-0.0));
        return _mm_sub_pd(d, _mm_or_pd(_mm_and_pd(_mm_cmpgt_pd(d, half), period),
                                       _mm_and_pd(_mm_cmplt_pd(d, minus), _mm_xor_pd(period, _mm_set1_pd(-0.0)))));
    }
#endif
    void minimum_image(double& dx, double& dy) const {
        if (dx > 0.5 * width) dx -= width;
        else if (dx < -0.5 * width) dx += width;
        if (periodic_y) {
            if (dy > 0.5 * height) dy -= height;
            else if (dy < -0.5 * height) dy += height;
        }
    }
    // e_n and Walton's parameters of a collision: elastic and smooth (and counted) when a partner
    // collided within tc or the approach is slower than the threshold, else the law's value.
    struct CollisionModel {
        double e;
        WaltonParams rule;
    };
    CollisionModel collision_model(bool within_tc, double normal_speed,
                                   double (RestitutionLaw::*law)(double) const, const WaltonParams& rule);
    double base_offset() const { return has_base ? drive.position(time) : 0.0; }
    void collide_pair(std::size_t i, std::size_t j, double te);
    void collide_base(std::size_t i, double te);
    // Resting grains (hard_engine.hpp, "Grains at rest"): whether grain i, touching its support
    // with unit normal n (from the support to i) at te, comes to rest there; bringing it to
    // rest; a flying grain meeting a resting one; releasing a resting grain and every resting
    // grain it carries (appended to `released`, to be predicted by the caller); the lift-off.
    bool comes_to_rest(std::size_t i, double te, double nx, double ny, bool flat, bool frictionless) const;
    void enter_rest(std::size_t i, double te, double nx, double ny, bool on_base, bool frictionless);
    void collide_floor(std::size_t i, double te);
    void collide_with_resting(std::size_t flying, std::size_t rest, double te);
    void release(std::size_t i, double te, std::vector<std::uint32_t>& released);
    void lift_off(double te);
    void move_cell(std::size_t i, int face);
    void run_until(double t_target);
    void check_rate(double te);
    void begin_cycle();
    core::CycleRecord end_cycle();
    std::vector<core::CycleRecord> advance_to_time(double t);
    core::EnergyLedger ledger_now() const;
    // Grain i into cell c = (cx, cy) of the grid (failing, with the grain named, if the cell is
    // full) and out of its cell; inline, as they run at every cell crossing.
    void cell_insert(std::size_t i, int cx, int cy) {
        const std::size_t c = static_cast<std::size_t>(cy) * static_cast<std::size_t>(cells.nx()) + static_cast<std::size_t>(cx);
        if (!cells.insert(static_cast<std::uint32_t>(i), c)) cell_full(i, c);
        cell[i] = static_cast<std::uint32_t>(c);
        cell_col[i] = cx;
        cell_row[i] = cy;
    }
    void cell_insert(std::size_t i, std::size_t c) {
        const auto nx = static_cast<std::size_t>(cells.nx());
        cell_insert(i, static_cast<int>(c % nx), static_cast<int>(c / nx));
    }
    void cell_remove(std::size_t i) { cells.remove(static_cast<std::uint32_t>(i), cell[i]); }
    [[noreturn]] void cell_full(std::size_t i, std::size_t c) const;
    // Largest overlap over all pairs and the base at each grain's own local time (callers
    // synchronise first, or evaluate at an event where every grain is consistent); `where`
    // names the worst pair (hard/overlap_check.hpp).
    double overlap_now(double t, std::string* where) const;
    [[noreturn]] void fail(const std::string& what) const;

    core::Scene scene;
    core::DriveMotion drive;   // the base's motion (motionless without a base: the floor)
    core::BaseGeometry geometry;
    RestitutionLaw restitution;
    TangentialLaw tangential_law;   // hard.tangential = "soft": its tables; empty for "walton"
    WaltonParams walton;            // Walton's parameters (hard.tangential = "walton")
    // The tangential rule of a grain-grain (base = false) or grain-base collision: Walton's, or
    // the soft rule with the pair kind's table.  Resolved at each collision (never stored), so a
    // copy of the engine (set_state's trial) points into its own tables.
    WaltonParams tangential_rule(bool base) const {
        WaltonParams r = walton;
        if (tangential_law.soft()) r.soft = base ? &tangential_law.grain_base() : &tangential_law.grain_grain();
        return r;
    }
    core::DissipationChannels channels_total;   // dissipation by channel since creation
    bool has_base, periodic_y, top_wall, floor_wall, segments;
    double g, width, height, period, t0, tc, v_threshold, max_rate, horizon_cap;
    double r_max = 0.0;          // largest grain radius
    double r_min = 0.0;          // smallest grain radius (sizes the cells' capacity)
    // Resting grains: the flag, the height in the base frame (y - y_b) while resting, and their
    // number (0 in a scene where nothing rests: every resting branch is skipped).
    std::vector<std::uint8_t> resting;
    std::vector<double> rest_y;
    // Each grain's last collision with what the base carries (the base or a resting grain): its
    // time (for collide_with_resting's trapped grains);
    // forgotten at every cycle boundary (rebuild), so that a restart needs none of it.
    std::vector<double> rigid_time;
    std::vector<std::uint8_t> rigid_grain;   // whether that was a resting grain
    std::size_t n_resting = 0;
    std::vector<std::uint32_t> rest_candidates, released_scratch;

    // Grains: state at their local time tl.
    std::vector<double> x, y, vx, vy, w, xu, tl, radius, mass, inertia, last_collision;
    // Collisions of each grain (what a stored prediction is checked against).  32 bits: a false
    // match needs 2^32 collisions of the partner between a prediction and its event, which are
    // at most a cycle apart (every cycle end rebuilds the calendar) and the event-rate check stops
    // a run long before that; the narrower counters keep the engine's arrays in cache.
    std::vector<CollisionCount> counter;
    std::vector<std::uint32_t> cell;
    // Its column and row (cell = row nx + column), kept so that a prediction or a crossing needs
    // no integer division (its latency was on the path of every prediction).
    std::vector<std::int32_t> cell_col, cell_row;
    // Each grain's next event.
    std::vector<EventKind> ev_kind;
    std::vector<std::uint32_t> ev_partner;
    std::vector<CollisionCount> ev_counter;
    std::vector<double> ev_shift;
    std::vector<std::int8_t> ev_face;
    // Each grain's earliest grain-grain prediction from its last full prediction and the cell
    // crossings since (absolute time, +inf if none), kept even when a cell exit came first: a
    // crossing then scans only the 3 cells that enter the block (see predict).
    std::vector<double> pend_time;
    std::vector<std::uint32_t> pend_partner;
    std::vector<CollisionCount> pend_counter;
    EventCalendar calendar;

    // The cell grid (which grain is in which cell: `cell` above) and predict's scratch list of
    // the candidates gathered from a block of cells.
    CellGrid cells;
    std::vector<std::uint32_t> candidates, candidates_b;   // candidates_b: predict_pair's second grain
    // The base elements near each column of cells.
    BaseCandidates base;

    double time = 0.0;
    std::int64_t cycle = 0;
    HardStatistics stats;
    double work_total = 0.0, diss_total = 0.0;
    std::int64_t top_hits_total = 0;
    std::int64_t window_events = 0;
    double window_start = 0.0;
    bool check_overlaps = false;
    core::CycleObserver observer;
    // Energy booked at an event or a carried grain's advance, into the run's totals and the
    // cycle's observer alike.
    void book_work(double work) {
        work_total += work;
        observer.work_base += work;
    }
    void book_dissipation(double dissipated, const core::DissipationChannels& ch) {
        diss_total += dissipated;
        observer.dissipated += dissipated;
        channels_total += ch;
        observer.channels += ch;
    }
    std::vector<unsigned char> rng_state;
};

HardEngineImpl::HardEngineImpl(const core::Scene& s)
    : scene(validated(s)),
      drive(support_motion(scene)),
      geometry(core::build_base_geometry(scene.base, scene.box.width)),
      restitution(scene),
      tangential_law(scene, restitution),
      walton{scene.hard.mu, scene.hard.beta0},
      has_base(core::base_kind(scene.base) != core::BaseKind::none),
      periodic_y(scene.box.periodic_y),
      top_wall(!scene.box.periodic_y),
      floor_wall(!has_base && !scene.box.periodic_y),
      segments(core::base_surface(scene.base) == core::BaseSurface::segments),
      g(scene.gravity),
      width(scene.box.width),
      height(scene.box.height),
      period(drive.period),
      t0(drive.lowest_time(0)),
      tc(scene.hard.tc),
      v_threshold(scene.hard.velocity_threshold),
      max_rate(scene.hard.max_event_rate),
      horizon_cap(drive.period / 8.0),
      observer(scene) {
    if (walton.mu == 0.0) walton.beta0 = -1.0;   // smooth: no tangential impulse at all
#if SAWFLOW_HARD_AVX2
    __builtin_cpu_init();   // needed if an engine is ever built before main (a static one)
    avx2 = __builtin_cpu_supports("avx2");
#endif
    const core::GrainSet grains = core::generate_grains(scene);
    resize(grains.size());
    x = grains.x;
    y = grains.y;
    vx = grains.vx;
    vy = grains.vy;
    w = grains.omega;
    xu = x;
    for (std::size_t i = 0; i < x.size(); ++i) radius[i] = 0.5 * grains.diameter[i];
    rng_state = grains.rng_state;
    set_masses();
    time = t0;
    std::fill(tl.begin(), tl.end(), time);
    window_start = time;
    // Below the lowest reach of the base (or the floor at y = 0), unless periodic in y.
    cells = CellGrid(width, height, periodic_y, has_base ? -scene.drive.amplitude - 1.0 : 0.0,
                     scene.grains.diameter_max);
    base = BaseCandidates(geometry, segments, cells, width, scene.grains.diameter_max, scene.drive.amplitude);
    std::string where;
    if (overlap_now(time, &where) > 1e-9 * scene.grains.diameter_max)
        throw std::invalid_argument("the initial grains overlap: " + where);
    // Touching grains at the start (a monodisperse layer whose diameter equals the lattice
    // spacing): a periodic row of touching inelastic disks passes each collision's impulse on
    // round the row in zero time, an event storm at the first collision. Refused by name: grown by
    // 1e-9 d, the grains overlap exactly where they touch (or nearly touch) now.
    {
        std::vector<double> grown(radius);
        for (double& r : grown) r += 0.5e-9 * scene.grains.diameter_max;
        const GrainFlights flights{x, y, vx, vy, tl, grown, g};
        const OverlapBounds pairs_only{width, height, periodic_y, false, false, nullptr, segments, 0.0};
        if (max_overlap(flights, time, pairs_only, cells, &where) > 0.0)
            throw std::invalid_argument(
                "the initial grains touch: " + where + " (gap below 1e-9 d); the hard engine needs a gap between "
                "grains at the start, as a row of touching inelastic disks collides endlessly in zero time: make "
                "grains.diameter_max (now " + fmt(scene.grains.diameter_max) + ") smaller than the lattice spacing "
                "box.width / grains.columns (now " + fmt(width / scene.grains.columns) +
                "), e.g. grains.diameter_min = grains.diameter_max = 0.99");
    }
    rebuild();
    begin_cycle();
}

void HardEngineImpl::resize(std::size_t n) {
    for (auto* v : {&x, &y, &vx, &vy, &w, &xu, &tl, &radius, &mass, &inertia})
        v->assign(n, 0.0);
    last_collision.assign(n, -std::numeric_limits<double>::infinity());
    counter.assign(n, 0);
    cell.assign(n, 0);
    cell_col.assign(n, 0);
    cell_row.assign(n, 0);
    ev_kind.assign(n, EventKind::None);
    ev_partner.assign(n, 0);
    ev_counter.assign(n, 0);
    ev_shift.assign(n, 0.0);
    ev_face.assign(n, -1);
    pend_time.assign(n, std::numeric_limits<double>::infinity());
    pend_partner.assign(n, 0);
    pend_counter.assign(n, 0);
    resting.assign(n, 0);
    rest_y.assign(n, 0.0);
    rigid_time.assign(n, -std::numeric_limits<double>::infinity());
    rigid_grain.assign(n, 0);
    n_resting = 0;
    calendar.resize(n);
}

void HardEngineImpl::set_masses() {
    r_max = 0.0;
    r_min = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < radius.size(); ++i) {
        const double d = 2.0 * radius[i];
        mass[i] = d * d;                 // 2D: mass scales with area, unit diameter = unit mass
        inertia[i] = mass[i] * d * d / 8.0;   // uniform disk, I = m R^2 / 2
        r_max = std::max(r_max, radius[i]);
        r_min = std::min(r_min, radius[i]);
    }
}

void HardEngineImpl::fail(const std::string& what) const {
    throw std::runtime_error("hard engine stopped in cycle " + std::to_string(cycle) + " (t = " + fmt(time) +
                             "): " + what);
}

// ---- cells ------------------------------------------------------------------------------------

void HardEngineImpl::cell_full(std::size_t i, std::size_t c) const {
    const auto nx = static_cast<std::size_t>(cells.nx());
    fail("cell (" + std::to_string(c % nx) + ", " + std::to_string(c / nx) + ") would hold more than " +
         std::to_string(cells.capacity()) + " grains, the most that fit in it without overlapping, when grain " +
         std::to_string(i) + " enters at (" + fmt(x[i]) + ", " + fmt(y[i]) +
         "): a grain has left the box (through the base?)");
}

// ---- motion ------------------------------------------------------------------------------------

void HardEngineImpl::advance(std::size_t i, double t) {
    const double s = t - tl[i];
    if (s == 0.0) return;
    if (n_resting > 0 && resting[i]) {
        // Carried by the base: at rest in its frame.  The base's contact force does the work
        // that changes the grain's K + U (exactly: it is the only force besides gravity), booked
        // as base work in the factored form of a kinetic-energy change.
        const double y_new = rest_y[i] + drive.position(t), vy_new = drive.velocity(t);
        const double work = 0.5 * mass[i] * (vy_new - vy[i]) * (vy_new + vy[i]) + mass[i] * g * (y_new - y[i]);
        book_work(work);
        y[i] = y_new;
        vy[i] = vy_new;
        tl[i] = t;
        return;
    }
    x[i] += vx[i] * s;
    xu[i] += vx[i] * s;
    y[i] += (vy[i] - 0.5 * g * s) * s;
    vy[i] -= g * s;
    tl[i] = t;
}

void HardEngineImpl::sync(double t) {
    for (std::size_t i = 0; i < x.size(); ++i) {
        advance(i, t);
        if (x[i] >= width) x[i] -= width;
        else if (x[i] < 0.0) x[i] += width;
        if (periodic_y) {
            if (y[i] >= height) y[i] -= height;
            else if (y[i] < 0.0) y[i] += height;
        }
    }
    time = t;
}

// The calendar is rebuilt from the state alone: cells from positions, every grain predicted in
// index order.  Called at every cycle boundary, so a restart from a checkpoint there follows the
// same events bit for bit.
void HardEngineImpl::rebuild() {
    cells.size_for(x.size(), 2.0 * r_min);
    candidates.assign(cells.candidate_words(), 0);
    candidates_b.assign(cells.candidate_words(), 0);
    for (std::size_t i = x.size(); i-- > 0;) cell_insert(i, cells.index(x[i], y[i]));
    // A resting grain's height in the base frame, from its position alone (as a restart has it).
    std::fill(rigid_time.begin(), rigid_time.end(), -std::numeric_limits<double>::infinity());
    std::fill(rigid_grain.begin(), rigid_grain.end(), 0);
    n_resting = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
        if (resting[i]) {
            rest_y[i] = y[i] - drive.position(tl[i]);
            ++n_resting;
        }
    for (std::size_t i = 0; i < x.size(); ++i) predict(i);
}

// ---- prediction --------------------------------------------------------------------------------

void HardEngineImpl::predict(std::size_t i, int entered) {
    if (n_resting > 0 && resting[i]) {
        predict_resting(i);
        return;
    }
    Prediction p;
    begin_prediction(p, i, entered, candidates.data());
#if SAWFLOW_HARD_AVX2
    if (avx2 && n_resting == 0) scan_pairs_avx2(p);
    else scan_pairs(p);
#else
    scan_pairs(p);
#endif
    end_prediction(p);
}

// After a collision of two flying grains, both are predicted in full.  Their two scans have no
// data in common (a scan writes nothing), so they run as one loop, a candidate of each per pass,
// one per lane (disk_disk_time2): the two chains of dependent loads and arithmetic overlap
// instead of following each other.  Each grain's earliest is kept in its own candidate order, so
// the events, and the calendar (a function of its times alone), are those of predict(i) then
// predict(j), bit for bit.
void HardEngineImpl::predict_pair(std::size_t i, std::size_t j) {
    if (n_resting > 0) {   // the scans set resting candidates aside: one grain at a time
        predict(i);
        predict(j);
        return;
    }
    Prediction a, b;
    begin_prediction(a, i, -1, candidates.data());
    begin_prediction(b, j, -1, candidates_b.data());
#if SAWFLOW_HARD_AVX2
    if (avx2) scan_pairs2_avx2(a, b);
    else scan_pairs2(a, b);
#else
    scan_pairs2(a, b);
#endif
    end_prediction(a);
    end_prediction(b);
}

// A prediction's first part: the cell exit, the pending pair event (after a crossing) and the
// candidates gathered from the block.
void HardEngineImpl::begin_prediction(Prediction& p, std::size_t i, int entered, std::uint32_t* cand) {
    const double t = tl[i];
    const Flight fi{x[i], y[i], vx[i], vy[i]};
    const int nx = cells.nx(), ny = cells.ny();
    const double cw = cells.cell_width(), ch = cells.cell_height(), grid_y0 = cells.y0();
    const int cx = cell_col[i], cy = cell_row[i];
    constexpr double inf = std::numeric_limits<double>::infinity();
    const double xlo = cx * cw, xhi = (cx + 1 == nx) ? width : (cx + 1) * cw;
    // The last column and row end exactly at the box (no rounding gap before the wrap); in a
    // box open in y the bottom row is open downwards and the top row upwards.
    double ylo = grid_y0 + cy * ch, yhi = grid_y0 + (cy + 1) * ch;
    if (periodic_y) {
        if (cy + 1 == ny) yhi = height;
    } else {
        if (cy == 0) ylo = -inf;
        if (cy + 1 == ny) yhi = inf;
    }
    p.i = i;
    p.t = t;
    p.fi = fi;
    p.cy = cy;
    p.cx = cx;
    p.exit = cell_exit_time(fi, g, xlo, xhi, ylo, yhi);

    // Grain-grain events.  A full prediction scans the grains of the 3 x 3 block at time t.  After
    // a cell crossing the flight is unchanged, so the earliest pair event found before (pend_*)
    // still stands if its partner has not collided since, and only the 3 cells that have just
    // entered the block need scanning: every other grain of the block was scanned by an earlier
    // prediction of this flight, and one that has changed its flight since scanned this grain
    // then (lazy invalidation, as for the calendar).  Cell crossings are 44 % of the events of a
    // dense gas.  If the partner has collided, the block is scanned in full.
    double pair_best = inf;
    std::uint32_t pair_partner = 0;
    bool incremental = false;
    // While grains rest, every prediction scans the whole block: the searches against resting
    // grains end at a horizon, so an earlier scan does not cover the rest of the flight.
    if (entered >= 0 && n_resting == 0) {
        const double pt = pend_time[i];
        if (pt == inf || counter[pend_partner[i]] == pend_counter[i]) {
            incremental = true;
            if (pt < inf) {
                pair_best = pt - t;
                pair_partner = pend_partner[i];
            }
        }
    }
    // The block's columns, and its rows as the index of their first cell (-1 for a row outside a
    // box open in y), wrapped by comparison once per prediction (an integer division per cell
    // was 9 % of a prediction, and wrapping the row for each of the 9 cells 7 %).
    const int cols[3] = {cx == 0 ? nx - 1 : cx - 1, cx, cx + 1 == nx ? 0 : cx + 1};
    auto row_start = [&](int ry) {
        if (periodic_y) ry = ry < 0 ? ny - 1 : (ry == ny ? 0 : ry);
        else if (ry < 0 || ry >= ny) return -1;
        return ry * nx;
    };
    const int rows[3] = {row_start(cy - 1), cy * nx, row_start(cy + 1)};
    std::size_t n_cand = 0;
    const std::uint32_t capacity = cells.capacity();
    auto gather = [&](int row, int col) {
        if (row < 0) return;
        const std::uint32_t* block = cells.block(static_cast<std::size_t>(row + col));
        cells.copy_slots(cand + n_cand, block);
        n_cand += block[capacity];
    };
    if (!incremental) {
        // Grain i's own cell without i (a self pair was a fifth of the pairs of a full scan): the
        // slots before i's, then those after it copied over i's place.
        auto gather_others = [&]() {
            const std::uint32_t* block = cells.block(cell[i]);
            const std::uint32_t count = block[capacity];
            const std::uint32_t at = cells.slot_of(block, static_cast<std::uint32_t>(i));
            cells.copy_slots(cand + n_cand, block);
            cells.copy_slots(cand + n_cand + at, block + at + 1);
            n_cand += count - 1;
        };
        for (const int col : cols) gather(rows[0], col);
        gather(rows[1], cols[0]);
        gather_others();
        gather(rows[1], cols[2]);
        for (const int col : cols) gather(rows[2], col);
    } else {
        // The face crossed is the direction of motion: the new column (faces 0, 1: the block's
        // first or last, every row) or row (faces 2, 3) is on the far side.  The cells are picked
        // by selects in the order a switch on the face took (rows, or columns, ascending): the
        // face is a coin toss, and the switch's jump was mispredicted at a third of the crossings.
        const bool column = entered < 2;
        const int new_col = cols[entered == 0 ? 0 : 2], new_row = rows[entered == 2 ? 0 : 2];
        for (int k = 0; k < 3; ++k) gather(column ? rows[k] : new_row, column ? new_col : cols[k]);
    }
    p.pair_best = pair_best;
    p.pair_partner = pair_partner;
    p.cand = cand;
    p.n_cand = n_cand;
}

    // The earliest is kept by selects: whether a candidate beats the best so far is a coin toss.
    // Resting candidates move with the base, not on parabolas: they are set aside for the
    // base-point search below (a second loop, so that a scene where nothing rests pays nothing).
void HardEngineImpl::scan_pairs(Prediction& p) {
    const std::size_t i = p.i;
    const double t = p.t;
    const Flight& fi = p.fi;
    const std::uint32_t* cand = p.cand;
    const std::size_t n_cand = p.n_cand;
    double pair_best = p.pair_best;
    std::uint32_t pair_partner = p.pair_partner;
    rest_candidates.clear();
    if (n_resting == 0) {
        std::size_t k = 0;
#if defined(__SSE2__)
        // Two candidates per pass (disk_disk_time2: each lane is the scalar code's arithmetic,
        // bit for bit), the earliest then kept in candidate order as in the scalar loop below,
        // so that ties go the same way.
        {
            const __m128d tv = _mm_set1_pd(t), half_g = _mm_set1_pd(0.5 * g), gv = _mm_set1_pd(g);
            const __m128d xi = _mm_set1_pd(fi.x), yi = _mm_set1_pd(fi.y), vxi = _mm_set1_pd(fi.vx),
                          vyi = _mm_set1_pd(fi.vy), ri = _mm_set1_pd(radius[i]);
            const __m128d w = _mm_set1_pd(width), hw = _mm_set1_pd(0.5 * width);
            const __m128d h = _mm_set1_pd(height), hh = _mm_set1_pd(0.5 * height);
            const auto pair2 = [&](const double* v, std::uint32_t j0, std::uint32_t j1) {
                return _mm_set_pd(v[j1], v[j0]);   // lane 0: j0
            };
            // An odd last candidate runs in both lanes (copied after the list: the buffer has room,
            // and a list of 0 copies its first word onto itself): the copy's delay equals the
            // original's, so it never beats it and the result is the scalar loop's, bit for bit,
            // without that loop's exit, a coin toss at every prediction.
            p.cand[n_cand] = cand[n_cand - (n_cand > 0)];
            const std::size_t n_pairs = n_cand + (n_cand & 1);
            for (; k < n_pairs; k += 2) {
                const std::uint32_t j0 = cand[k], j1 = cand[k + 1];
                const __m128d sj = _mm_sub_pd(tv, pair2(tl.data(), j0, j1));
                const __m128d vxj = pair2(vx.data(), j0, j1), vyj = pair2(vy.data(), j0, j1);
                const __m128d xj = _mm_add_pd(pair2(x.data(), j0, j1), _mm_mul_pd(vxj, sj));
                const __m128d yj =
                    _mm_add_pd(pair2(y.data(), j0, j1), _mm_mul_pd(_mm_sub_pd(vyj, _mm_mul_pd(half_g, sj)), sj));
                __m128d dx = _mm_sub_pd(xi, xj), dy = _mm_sub_pd(yi, yj);
                // minimum_image, lane by lane.
                dx = nearest_image2(dx, hw, w);
                if (periodic_y) dy = nearest_image2(dy, hh, h);
                const __m128d st = disk_disk_time2(dx, dy, _mm_sub_pd(vxi, vxj),
                                                   _mm_sub_pd(vyi, _mm_sub_pd(vyj, _mm_mul_pd(gv, sj))),
                                                   _mm_add_pd(ri, pair2(radius.data(), j0, j1)));
                const double s0 = _mm_cvtsd_f64(st), s1 = _mm_cvtsd_f64(_mm_unpackhi_pd(st, st));
                pair_partner = s0 < pair_best ? j0 : pair_partner;
                pair_best = std::min(pair_best, s0);
                pair_partner = s1 < pair_best ? j1 : pair_partner;
                pair_best = std::min(pair_best, s1);
            }
        }
#endif
        for (; k < n_cand; ++k) {
            const std::uint32_t j = cand[k];
            const double sj = t - tl[j];
            const double xj = x[j] + vx[j] * sj;
            const double yj = y[j] + (vy[j] - 0.5 * g * sj) * sj;
            double dx = fi.x - xj, dy = fi.y - yj;
            minimum_image(dx, dy);
            const double s = disk_disk_time(dx, dy, fi.vx - vx[j], fi.vy - (vy[j] - g * sj), radius[i] + radius[j]);
            pair_partner = s < pair_best ? j : pair_partner;
            pair_best = std::min(pair_best, s);   // s < pair_best ? s : pair_best, one minsd
        }
    } else {
        for (std::size_t k = 0; k < n_cand; ++k) {
            const std::uint32_t j = cand[k];
            if (resting[j]) {
                rest_candidates.push_back(j);
                continue;
            }
            const double sj = t - tl[j];
            const double xj = x[j] + vx[j] * sj;
            const double yj = y[j] + (vy[j] - 0.5 * g * sj) * sj;
            double dx = fi.x - xj, dy = fi.y - yj;
            minimum_image(dx, dy);
            const double s = disk_disk_time(dx, dy, fi.vx - vx[j], fi.vy - (vy[j] - g * sj), radius[i] + radius[j]);
            pair_partner = s < pair_best ? j : pair_partner;
            pair_best = std::min(pair_best, s);
        }
    }
    p.pair_best = pair_best;
    p.pair_partner = pair_partner;
}

void HardEngineImpl::scan_pairs2(Prediction& a, Prediction& b) {
    std::size_t k = 0;
#if defined(__SSE2__)
    {
        // Lane 0: grain a.i against its k-th candidate; lane 1: b.i against its own.
        const __m128d tv = _mm_set_pd(b.t, a.t), half_g = _mm_set1_pd(0.5 * g), gv = _mm_set1_pd(g);
        const __m128d xi = _mm_set_pd(b.fi.x, a.fi.x), yi = _mm_set_pd(b.fi.y, a.fi.y),
                      vxi = _mm_set_pd(b.fi.vx, a.fi.vx), vyi = _mm_set_pd(b.fi.vy, a.fi.vy),
                      ri = _mm_set_pd(radius[b.i], radius[a.i]);
        const __m128d w = _mm_set1_pd(width), hw = _mm_set1_pd(0.5 * width);
        const __m128d h = _mm_set1_pd(height), hh = _mm_set1_pd(0.5 * height);
        const std::size_t both = std::min(a.n_cand, b.n_cand);
        double best0 = a.pair_best, best1 = b.pair_best;
        std::uint32_t partner0 = a.pair_partner, partner1 = b.pair_partner;
        for (; k < both; ++k) {
            const std::uint32_t j0 = a.cand[k], j1 = b.cand[k];
            const __m128d sj = _mm_sub_pd(tv, _mm_set_pd(tl[j1], tl[j0]));
            const __m128d vxj = _mm_set_pd(vx[j1], vx[j0]), vyj = _mm_set_pd(vy[j1], vy[j0]);
            const __m128d xj = _mm_add_pd(_mm_set_pd(x[j1], x[j0]), _mm_mul_pd(vxj, sj));
            const __m128d yj =
                _mm_add_pd(_mm_set_pd(y[j1], y[j0]), _mm_mul_pd(_mm_sub_pd(vyj, _mm_mul_pd(half_g, sj)), sj));
            __m128d dx = _mm_sub_pd(xi, xj), dy = _mm_sub_pd(yi, yj);
            dx = nearest_image2(dx, hw, w);
            if (periodic_y) dy = nearest_image2(dy, hh, h);
            const __m128d st = disk_disk_time2(dx, dy, _mm_sub_pd(vxi, vxj),
                                               _mm_sub_pd(vyi, _mm_sub_pd(vyj, _mm_mul_pd(gv, sj))),
                                               _mm_add_pd(ri, _mm_set_pd(radius[j1], radius[j0])));
            const double s0 = _mm_cvtsd_f64(st), s1 = _mm_cvtsd_f64(_mm_unpackhi_pd(st, st));
            partner0 = s0 < best0 ? j0 : partner0;
            best0 = std::min(best0, s0);
            partner1 = s1 < best1 ? j1 : partner1;
            best1 = std::min(best1, s1);
        }
        a.pair_best = best0;
        a.pair_partner = partner0;
        b.pair_best = best1;
        b.pair_partner = partner1;
    }
#endif
    // The rest of the longer list (all of both without SSE2) by the one-grain scan.
    a.cand += k;
    a.n_cand -= k;
    b.cand += k;
    b.n_cand -= k;
    scan_pairs(a);
    scan_pairs(b);
}

#if SAWFLOW_HARD_AVX2
namespace {
// nearest_image2 in four lanes.
__attribute__((target("avx2"))) inline __m256d nearest_image4(__m256d d, __m256d half, __m256d period) {
    const __m256d sign = _mm256_set1_pd(-0.0);
    return _mm256_sub_pd(d, _mm256_or_pd(_mm256_and_pd(_mm256_cmp_pd(d, half, _CMP_GT_OQ), period),
                                         _mm256_and_pd(_mm256_cmp_pd(d, _mm256_xor_pd(half, sign), _CMP_LT_OQ),
                                                       _mm256_xor_pd(period, sign))));
}

// What a 4-lane pair scan reads of the engine, and the delays to contact of four candidate
// partners j0..j3 of the four lanes' grains (t: the lanes' prediction times; x, y, vx, vy, r:
// their grains at t).  The partners are advanced to t from their local times, the separation
// taken to the nearest image, and disk_disk_time4 solves each lane: the scalar scan's
// arithmetic, lane for lane.
struct PairLanes4 {
    explicit __attribute__((target("avx2"))) PairLanes4(const HardEngineImpl& e)
        : px(e.x.data()), py(e.y.data()), pvx(e.vx.data()), pvy(e.vy.data()), ptl(e.tl.data()), pr(e.radius.data()),
          half_g(_mm256_set1_pd(0.5 * e.g)), gv(_mm256_set1_pd(e.g)), w(_mm256_set1_pd(e.width)),
          hw(_mm256_set1_pd(0.5 * e.width)), h(_mm256_set1_pd(e.height)), hh(_mm256_set1_pd(0.5 * e.height)),
          periodic_y(e.periodic_y) {}
    __attribute__((target("avx2"))) inline __m256d delays(__m256d tv, __m256d xi, __m256d yi, __m256d vxi,
                                                          __m256d vyi, __m256d ri, std::uint32_t j0, std::uint32_t j1,
                                                          std::uint32_t j2, std::uint32_t j3) const {
#define SAWFLOW_GATHER4(v) _mm256_set_pd((v)[j3], (v)[j2], (v)[j1], (v)[j0])
        const __m256d sj = _mm256_sub_pd(tv, SAWFLOW_GATHER4(ptl));
        const __m256d vxj = SAWFLOW_GATHER4(pvx), vyj = SAWFLOW_GATHER4(pvy);
        const __m256d xj = _mm256_add_pd(SAWFLOW_GATHER4(px), _mm256_mul_pd(vxj, sj));
        const __m256d yj =
            _mm256_add_pd(SAWFLOW_GATHER4(py), _mm256_mul_pd(_mm256_sub_pd(vyj, _mm256_mul_pd(half_g, sj)), sj));
        __m256d dx = _mm256_sub_pd(xi, xj), dy = _mm256_sub_pd(yi, yj);
        dx = nearest_image4(dx, hw, w);
        if (periodic_y) dy = nearest_image4(dy, hh, h);
        return disk_disk_time4(dx, dy, _mm256_sub_pd(vxi, vxj),
                               _mm256_sub_pd(vyi, _mm256_sub_pd(vyj, _mm256_mul_pd(gv, sj))),
                               _mm256_add_pd(ri, SAWFLOW_GATHER4(pr)));
#undef SAWFLOW_GATHER4
    }
    const double *px, *py, *pvx, *pvy, *ptl, *pr;
    __m256d half_g, gv, w, hw, h, hh;
    bool periodic_y;
};
}  // namespace

// Lanes 0-3: grain p.i against candidates k .. k + 3.  The list is padded to a multiple of 4 with
// copies of its last candidate (the buffer has room; a list of 0 copies its first word and runs
// no pass): a copy's delay equals the original's, so it never beats it.
void HardEngineImpl::scan_pairs_avx2(Prediction& p) {
    rest_candidates.clear();   // none while nothing rests (end_prediction reads them)
    const std::size_t n_cand = p.n_cand;
    std::uint32_t* cand = p.cand;
    const std::uint32_t last = cand[n_cand - (n_cand > 0)];
    cand[n_cand] = cand[n_cand + 1] = cand[n_cand + 2] = last;
    const std::size_t n_pass = (n_cand + 3) & ~std::size_t{3};
    const __m256d tv = _mm256_set1_pd(p.t);
    const __m256d xi = _mm256_set1_pd(p.fi.x), yi = _mm256_set1_pd(p.fi.y), vxi = _mm256_set1_pd(p.fi.vx),
                  vyi = _mm256_set1_pd(p.fi.vy), ri = _mm256_set1_pd(radius[p.i]);
    const PairLanes4 lanes(*this);
    double best = p.pair_best;
    std::uint32_t partner = p.pair_partner;
    for (std::size_t k = 0; k < n_pass; k += 4) {
        const std::uint32_t j0 = cand[k], j1 = cand[k + 1], j2 = cand[k + 2], j3 = cand[k + 3];
        const __m256d st = lanes.delays(tv, xi, yi, vxi, vyi, ri, j0, j1, j2, j3);
        alignas(32) double s[4];
        _mm256_store_pd(s, st);
        const std::uint32_t js[4] = {j0, j1, j2, j3};
        for (int q = 0; q < 4; ++q) {
            partner = s[q] < best ? js[q] : partner;
            best = std::min(best, s[q]);
        }
    }
    p.pair_best = best;
    p.pair_partner = partner;
    p.cand += n_cand;
    p.n_cand = 0;
}

// Lanes 0, 1: grain a.i against its candidates k, k + 1; lanes 2, 3: b.i against its own.  Both
// lists are padded to even lengths (as in scan_pairs_avx2); the passes run while both have
// candidates, and the rest of the longer list goes to scan_pairs_avx2.
void HardEngineImpl::scan_pairs2_avx2(Prediction& a, Prediction& b) {
    for (Prediction* p : {&a, &b}) p->cand[p->n_cand] = p->cand[p->n_cand - (p->n_cand > 0)];
    const std::size_t passes = std::min((a.n_cand + 1) / 2, (b.n_cand + 1) / 2);
    const __m256d tv = _mm256_set_pd(b.t, b.t, a.t, a.t);
    const __m256d xi = _mm256_set_pd(b.fi.x, b.fi.x, a.fi.x, a.fi.x), yi = _mm256_set_pd(b.fi.y, b.fi.y, a.fi.y, a.fi.y),
                  vxi = _mm256_set_pd(b.fi.vx, b.fi.vx, a.fi.vx, a.fi.vx),
                  vyi = _mm256_set_pd(b.fi.vy, b.fi.vy, a.fi.vy, a.fi.vy),
                  ri = _mm256_set_pd(radius[b.i], radius[b.i], radius[a.i], radius[a.i]);
    const PairLanes4 lanes(*this);
    double best_a = a.pair_best, best_b = b.pair_best;
    std::uint32_t partner_a = a.pair_partner, partner_b = b.pair_partner;
    const std::uint32_t *ca = a.cand, *cb = b.cand;
    for (std::size_t q = 0; q < 2 * passes; q += 2) {
        const std::uint32_t j0 = ca[q], j1 = ca[q + 1], j2 = cb[q], j3 = cb[q + 1];
        const __m256d st = lanes.delays(tv, xi, yi, vxi, vyi, ri, j0, j1, j2, j3);
        alignas(32) double s[4];
        _mm256_store_pd(s, st);
        partner_a = s[0] < best_a ? j0 : partner_a;
        best_a = std::min(best_a, s[0]);
        partner_a = s[1] < best_a ? j1 : partner_a;
        best_a = std::min(best_a, s[1]);
        partner_b = s[2] < best_b ? j2 : partner_b;
        best_b = std::min(best_b, s[2]);
        partner_b = s[3] < best_b ? j3 : partner_b;
        best_b = std::min(best_b, s[3]);
    }
    a.pair_best = best_a;
    a.pair_partner = partner_a;
    b.pair_best = best_b;
    b.pair_partner = partner_b;
    for (Prediction* p : {&a, &b}) {
        const std::size_t done = std::min(2 * passes, p->n_cand);
        p->cand += done;
        p->n_cand -= done;
        scan_pairs_avx2(*p);
    }
}
#endif

void HardEngineImpl::end_prediction(Prediction& p) {
    const std::size_t i = p.i;
    const double t = p.t;
    const Flight& fi = p.fi;
    const int cx = p.cx, cy = p.cy;
    const CellExit& exit = p.exit;
    const double pair_best = p.pair_best;
    const std::uint32_t pair_partner = p.pair_partner;
    constexpr double inf = std::numeric_limits<double>::infinity();
    // The partner's counter now: nothing has changed since the scan, and a pending event is
    // kept only while its partner's counter is unchanged (meaningless, and unused, if none).
    const CollisionCount pair_counter = counter[pair_partner];
    pend_time[i] = t + pair_best;   // +inf if none (t is finite)
    pend_partner[i] = pair_partner;
    pend_counter[i] = pair_counter;
    // The pair event or the cell exit, whichever is earlier (the exit on ties), chosen by masks:
    // which comes first is a coin toss in a gas, and the branch the compiler made of it was half
    // a misprediction per prediction on bench_hard --gas.
    const bool pair_first = pair_best < exit.time;
    const std::uint32_t pair_mask = 0u - static_cast<std::uint32_t>(pair_first);
    double best = detail::select(pair_first, pair_best, exit.time);
    const auto exit_kind = static_cast<std::uint32_t>(std::isfinite(exit.time) ? EventKind::Cell : EventKind::None);
    EventKind kind = static_cast<EventKind>((static_cast<std::uint32_t>(EventKind::Grain) & pair_mask) | (exit_kind & ~pair_mask));
    std::uint32_t partner = pair_partner & pair_mask;
    CollisionCount partner_counter = pair_counter & pair_mask;
    double shift = 0.0;
    if (top_wall) {
        const double s = top_wall_time(fi, g, radius[i], height);
        if (s < best) {
            best = s;
            kind = EventKind::TopWall;
        }
    }
    if (floor_wall) {
        const double s = floor_time(fi, g, radius[i], 0.0);
        if (s < best) {
            best = s;
            kind = EventKind::Floor;
        }
    }
    const bool base_rows = has_base && cy < base.rows();
    if (base_rows || !rest_candidates.empty()) {
        const double horizon = std::min(best, horizon_cap);
        double found = horizon;
        // A flight that starts inside the base means successive base collisions have come
        // closer than the rounding of time: an inelastic collapse the regularisation let through.
        // The base's phase at t once for every element (bit for bit what each search would take).
        const BaseClock clock = base_clock(drive, t);
        try {
            // Resting grains are points fixed in the base frame, at their rest heights.
            for (const std::uint32_t j : rest_candidates) {
                double dx = fi.x - x[j], dy = 0.0;
                minimum_image(dx, dy);
                const double s =
                    disk_base_point_time(fi, clock, g, fi.x - dx, rest_y[j], radius[i] + radius[j], found);
                if (s < found) {
                    found = s;
                    best = s;
                    kind = EventKind::Grain;
                    partner = j;
                    partner_counter = counter[j];
                }
            }
            if (base_rows) {
                // Pre-filter: a point farther than sigma + V found from the grain now (V: the search's
                // own bound on the relative speed over [0, found], with the base's actual position)
                // is one the search rejects at its first sample, before any step; the margin of 1e-9
                // keeps the filter on the safe side of rounding, so the results are the same bit for
                // bit, without the call for most of the column's points.
                const std::vector<BaseItem>& items = base.column_points(static_cast<std::size_t>(cx));
                const double* cpx = base.column_px(static_cast<std::size_t>(cx));
                const double* cpy = base.column_py(static_cast<std::size_t>(cx));
                const double sigma_b = radius[i] + base.point_radius();
                const double yrel = y[i] - clock.amplitude * clock.sin0;
                const double base_speed = std::abs(clock.amplitude) * std::abs(clock.omega);
                auto reach2 = [&](double h) {
                    const double vyb = std::max(std::abs(vy[i]), std::abs(vy[i] - g * h)) + base_speed;
                    const double r = (sigma_b + std::sqrt(vx[i] * vx[i] + vyb * vyb) * h) * (1.0 + 1e-9) + 1e-12;
                    return r * r;
                };
                double limit2 = reach2(found);
                for (std::size_t k = 0; k < items.size(); ++k) {
                    const double ddx = x[i] - cpx[k], ddy = yrel - cpy[k];
                    if (ddx * ddx + ddy * ddy > limit2) continue;
                    const BaseItem& it = items[k];
                    const double s = disk_base_point_time(fi, clock, g, cpx[k], cpy[k], sigma_b, found);
                    if (s < found) {
                        found = s;
                        best = s;
                        kind = EventKind::BasePoint;
                        partner = it.index;
                        shift = it.shift;
                        limit2 = reach2(found);
                    }
                }
                for (const BaseItem& it : base.column_segments(static_cast<std::size_t>(cx))) {
                    const BaseSegment& sg = base.segment(it.index);
                    const double s = disk_base_segment_time(fi, clock, g, sg.ax + it.shift, sg.ay, sg.bx + it.shift, sg.by,
                                                            radius[i], found);
                    if (s < found) {
                        found = s;
                        best = s;
                        kind = EventKind::BaseSegment;
                        partner = it.index;
                        shift = it.shift;
                    }
                }
            }
        } catch (const std::invalid_argument&) {
            throw;   // a bad state or horizon: an engine defect, not a collapse
        } catch (const std::logic_error& err) {
            fail("grain " + std::to_string(i) + " would start a flight inside the base (" + err.what() +
                 "): its collisions have come closer together than the rounding of time, an inelastic collapse. "
                 "Raise hard.tc (now " + fmt(tc) + ") or hard.velocity_threshold (now " + fmt(v_threshold) + ")");
        }
        if (horizon < best) {   // nothing before the horizon: look again from there
            best = horizon;
            kind = EventKind::Horizon;
        }
    }
    ev_kind[i] = kind;
    ev_partner[i] = partner;
    ev_counter[i] = partner_counter;
    // The shift is read by base events alone: written for them only, so that a scene without
    // base events (the gas) never touches the array.
    if (kind == EventKind::BasePoint || kind == EventKind::BaseSegment) ev_shift[i] = shift;
    ev_face[i] = static_cast<std::int8_t>(exit.face);
    calendar.set(i, kind == EventKind::None ? inf : t + best);
}

// A resting grain moves with the base: its events are the lift-off, its cell crossings as the
// base carries it up and down (in closed form), and the flying grains of its 3 x 3 block meeting
// it (searched as flights against a point fixed in the base frame, up to a horizon).  Resting
// neighbours never meet it (the base carries them rigidly together), and a flying grain that
// arrives in the block later finds it in its own prediction, so a block without flying grains
// needs no search and no horizon.
void HardEngineImpl::predict_resting(std::size_t i) {
    const double t = tl[i];
    const int nx = cells.nx(), ny = cells.ny();
    const int cx = static_cast<int>(cell[i] % static_cast<std::uint32_t>(nx));
    const int cy = static_cast<int>(cell[i] / static_cast<std::uint32_t>(nx));
    constexpr double inf = std::numeric_limits<double>::infinity();
    double best = inf;
    EventKind kind = EventKind::None;
    int face = -1;
    // Vertical cell faces (a box with a base is open in y: the bottom and top rows are open).
    const double ylo = cy == 0 ? -inf : cells.y0() + cy * cells.cell_height();
    const double yhi = cy + 1 == ny ? inf : cells.y0() + (cy + 1) * cells.cell_height();
    if (std::isfinite(yhi)) {
        const double s = base_level_time(drive, t, yhi - rest_y[i], true) - t;
        if (s < best) {
            best = s;
            kind = EventKind::Cell;
            face = 3;
        }
    }
    if (std::isfinite(ylo)) {
        const double s = base_level_time(drive, t, ylo - rest_y[i], false) - t;
        if (s < best) {
            best = s;
            kind = EventKind::Cell;
            face = 2;
        }
    }
    const double lift = lift_off_time(drive, g, t) - t;
    if (lift < best) {
        best = lift;
        kind = EventKind::LiftOff;
    }
    std::uint32_t partner = 0;
    std::uint64_t partner_counter = 0;
    const int cols[3] = {cx == 0 ? nx - 1 : cx - 1, cx, cx + 1 == nx ? 0 : cx + 1};
    const double horizon = std::min(best, horizon_cap);
    double found = horizon;
    bool searched = false;
    const BaseClock clock = base_clock(drive, t);
    const double py = rest_y[i];
    const std::uint32_t capacity = cells.capacity();
    try {
        for (int ry = cy - 1; ry <= cy + 1; ++ry) {
            if (ry < 0 || ry >= ny) continue;
            for (const int col : cols) {
                const std::uint32_t* block = cells.block(static_cast<std::size_t>(ry * nx + col));
                for (std::uint32_t k = 0; k < block[capacity]; ++k) {
                    const std::uint32_t j = block[k];
                    if (resting[j]) continue;
                    searched = true;
                    // Grain j's flight at t, against grain i as a point of the base frame.
                    const double sj = t - tl[j];
                    const Flight fj{x[j] + vx[j] * sj, y[j] + (vy[j] - 0.5 * g * sj) * sj, vx[j], vy[j] - g * sj};
                    double dx = fj.x - x[i], dy = 0.0;
                    minimum_image(dx, dy);
                    const double s =
                        disk_base_point_time(fj, clock, g, fj.x - dx, py, radius[i] + radius[j], found);
                    if (s < found) {
                        found = s;
                        best = s;
                        kind = EventKind::Grain;
                        partner = j;
                        partner_counter = counter[j];
                    }
                }
            }
        }
    } catch (const std::invalid_argument&) {
        throw;
    } catch (const std::logic_error& err) {
        fail("a flying grain would start a flight inside resting grain " + std::to_string(i) + " (" + err.what() +
             "): an inelastic collapse. Raise hard.tc (now " + fmt(tc) + ") or hard.velocity_threshold (now " +
             fmt(v_threshold) + ")");
    }
    if (searched && horizon < best) {
        best = horizon;
        kind = EventKind::Horizon;
    }
    ev_kind[i] = kind;
    ev_partner[i] = partner;
    ev_counter[i] = partner_counter;
    ev_shift[i] = 0.0;
    ev_face[i] = static_cast<std::int8_t>(face);
    calendar.set(i, kind == EventKind::None ? inf : t + best);
}

// ---- events ------------------------------------------------------------------------------------

void HardEngineImpl::handle(std::size_t i, double te) {
    switch (ev_kind[i]) {
    case EventKind::Grain: {
        const std::size_t j = ev_partner[i];
        if (counter[j] != ev_counter[i]) {   // the partner has collided since: predict again
            ++stats.stale_events;
            advance(i, te);
            predict(i);
            return;
        }
        if (n_resting > 0 && (resting[i] || resting[j])) {
            if (resting[i]) collide_with_resting(j, i, te);
            else collide_with_resting(i, j, te);
            return;
        }
        advance(i, te);
        advance(j, te);
        collide_pair(i, j, te);
        predict_pair(i, j);
        return;
    }
    case EventKind::BasePoint:
    case EventKind::BaseSegment:
        advance(i, te);
        collide_base(i, te);
        predict(i);
        return;
    case EventKind::TopWall:
        // Specular and elastic: a reflecting wall, counted (a grain at the top wall means the box
        // is too low for the drive, as in the soft engine).
        advance(i, te);
        vy[i] = -vy[i];
        ++counter[i];
        ++stats.wall_reflections;
        ++top_hits_total;
        ++observer.top_wall_hits;
        predict(i);
        return;
    case EventKind::Floor:
        advance(i, te);
        collide_floor(i, te);
        predict(i);
        return;
    case EventKind::Cell:
        advance(i, te);
        move_cell(i, ev_face[i]);
        ++stats.cell_crossings;
        predict(i, ev_face[i]);
        return;
    case EventKind::Horizon:
        advance(i, te);
        ++stats.horizon_events;
        predict(i);
        return;
    case EventKind::LiftOff:
        lift_off(te);
        return;
    case EventKind::None:
        break;
    }
    fail("internal error: grain " + std::to_string(i) + " came up with no event");
}

void HardEngineImpl::move_cell(std::size_t i, int face) {
    if (face < 0 || face > 3)
        fail("internal error: cell crossing of grain " + std::to_string(i) + " through face " + std::to_string(face));
    const int nx = cells.nx(), ny = cells.ny();
    // One step through the face (0: -x, 1: +x, 2: -y, 3: +y), wrapped at the box's periodic
    // faces (only periodic boxes have a face below the bottom row or above the top one), by
    // selects: the face is a coin toss, and a switch on it was mispredicted at half the crossings.
    int cx = cell_col[i] + (face == 1) - (face == 0);
    int cy = cell_row[i] + (face == 3) - (face == 2);
    const bool x_low = cx < 0, x_high = cx == nx, y_low = cy < 0, y_high = cy == ny;
    cx = x_low ? nx - 1 : (x_high ? 0 : cx);
    cy = y_low ? ny - 1 : (y_high ? 0 : cy);
    x[i] = detail::select(x_low, x[i] + width, detail::select(x_high, x[i] - width, x[i]));
    y[i] = detail::select(y_low, y[i] + height, detail::select(y_high, y[i] - height, y[i]));
    cell_remove(i);
    cell_insert(i, cx, cy);
}

HardEngineImpl::CollisionModel HardEngineImpl::collision_model(bool within_tc, double normal_speed,
                                                               double (RestitutionLaw::*law)(double) const,
                                                               const WaltonParams& rule) {
    if (within_tc) {
        ++stats.tc_elastic;
        return {1.0, {0.0, -1.0}};
    }
    if (normal_speed < v_threshold) {
        ++stats.threshold_elastic;
        return {1.0, {0.0, -1.0}};
    }
    return {(restitution.*law)(normal_speed), rule};
}

void HardEngineImpl::collide_pair(std::size_t i, std::size_t j, double te) {
    double dx = x[i] - x[j], dy = y[i] - y[j];
    minimum_image(dx, dy);
    const double r = std::hypot(dx, dy);
    const double nxv = dx / r, nyv = dy / r;
    GrainKinematics a{vx[i], vy[i], w[i], mass[i], inertia[i], radius[i]};
    GrainKinematics b{vx[j], vy[j], w[j], mass[j], inertia[j], radius[j]};
    const CollisionModel model = collision_model(te - last_collision[i] < tc || te - last_collision[j] < tc,
                                                 approach_speed(a, b, nxv, nyv), &RestitutionLaw::grain_grain, tangential_rule(false));
    const CollisionOutcome out = collide_grains(a, b, nxv, nyv, model.e, model.rule);
    stats.collision_virial += mass[i] * (dx * (a.vx - vx[i]) + dy * (a.vy - vy[i]));
    vx[i] = a.vx;
    vy[i] = a.vy;
    w[i] = a.omega;
    vx[j] = b.vx;
    vy[j] = b.vy;
    w[j] = b.omega;
    book_dissipation(out.dissipated, {out.dissipated_normal, out.dissipated_tangential, 0.0, 0.0});
    ++counter[i];
    ++counter[j];
    last_collision[i] = last_collision[j] = te;
    ++stats.grain_collisions;
}

void HardEngineImpl::collide_base(std::size_t i, double te) {
    const double yb = drive.position(te), ub = drive.velocity(te);
    const auto rest_on_base = [&](double nxv, double nyv) {
        if (!comes_to_rest(i, te, nxv, nyv, ev_kind[i] == EventKind::BaseSegment, smooth(tangential_rule(true))))
            return false;
        enter_rest(i, te, nxv, nyv, true, smooth(tangential_rule(true)));
        ++stats.base_collisions;
        return true;
    };
    double nxv, nyv;
    if (ev_kind[i] == EventKind::BasePoint) {
        const std::size_t k = ev_partner[i];
        const double dx = x[i] - (base.point_x(k) + ev_shift[i]), dy = y[i] - (base.point_y(k) + yb);
        const double r = std::hypot(dx, dy);
        nxv = dx / r;
        nyv = dy / r;
    } else {
        nxv = base.segment(ev_partner[i]).nx;
        nyv = base.segment(ev_partner[i]).ny;
    }
    // Caught between the base and a resting grain it met within tc: trapped (collide_with_resting).
    const bool trapped = rigid_grain[i] && te - rigid_time[i] < tc && nyv > 0.0 && base_holds(drive, g, te);
    rigid_time[i] = te;
    rigid_grain[i] = 0;
    if (trapped) {
        enter_rest(i, te, nxv, nyv, true, smooth(tangential_rule(true)));
        ++stats.base_collisions;
        return;
    }
    if (v_threshold > 0.0 && rest_on_base(nxv, nyv)) return;
    GrainKinematics a{vx[i], vy[i], w[i], mass[i], inertia[i], radius[i]};
    const CollisionModel model = collision_model(te - last_collision[i] < tc, approach_speed_base(a, nxv, nyv, ub),
                                                 &RestitutionLaw::grain_base, tangential_rule(true));
    const CollisionOutcome out = collide_with_base(a, nxv, nyv, ub, model.e, model.rule);
    vx[i] = a.vx;
    vy[i] = a.vy;
    w[i] = a.omega;
    book_work(out.work_base);
    book_dissipation(out.dissipated, {0.0, 0.0, out.dissipated_normal, out.dissipated_tangential});
    ++counter[i];
    last_collision[i] = te;
    ++stats.base_collisions;
}

// A grain comes to rest on its support (the base, or a resting grain) when it meets it from above
// (n_y > 0) more slowly than hard.velocity_threshold (the normal approach speed, as for the
// threshold's elastic collisions), while the base holds it (base_holds: the base's downward
// acceleration is below g), unless it rolls on a flat face (a base segment): moving along it
// faster than the threshold with its contact point not slipping (slip below the threshold), it
// keeps rolling, as it would without dissipation.  Elsewhere a grain in such a grazing contact
// is stopped at once: sliding, friction would stop it within |slip| / (mu g); rolling over a
// convex support (a base disk, a grain), its grazing collisions would otherwise become an
// endless sequence.  Without friction (a smooth rule: nothing acts along the tangent) only a
// grain whose tangential motion is already slower than the threshold comes to rest.  A
// frictionless grain sliding along a tooth face, pressed on by the bed, therefore keeps its
// contact as a chatter of sub-threshold (elastic) bounces: at h = 4, f = 0.5, "soft"
// restitution, mu = 0, 98 of the 128 base collisions per grain per cycle (disks; 109 of 133 on
// segments) arrive slower than the threshold while sliding faster than it (median 0.27), and
// most of the grain-grain collisions are grains trapped against those within tc: 246 events per
// grain per cycle against 46 with mu = 0.5.  Resting it would need sliding as a constrained
// motion (along a segment under g + y_b'', in closed form; over the disks, arcs with no closed
// form), with its own predictions against flying grains: not done.
bool HardEngineImpl::comes_to_rest(std::size_t i, double te, double nx, double ny, bool flat, bool frictionless) const {
    if (!(ny > 0.0)) return false;
    const double ub = drive.velocity(te);
    const double rvx = vx[i], rvy = vy[i] - ub;
    const double approach = -(rvx * nx + rvy * ny);
    if (!(approach < v_threshold)) return false;
    const double along = rvx * -ny + rvy * nx;   // along t = z x n (collision_rules.hpp)
    if (frictionless) return std::abs(along) < v_threshold && base_holds(drive, g, te);
    const double slip = along - radius[i] * w[i];
    const bool rolling = flat && rvx * rvx + rvy * rvy >= v_threshold * v_threshold && std::abs(slip) < v_threshold;
    return !rolling && base_holds(drive, g, te);
}

// The grain takes the base's velocity (0, u_b) and no spin: the support's impulse J =
// m (u_b - v) does the work u_b J_y (as in a base collision, collision_rules.hpp), and the rest of
// the kinetic energy relative to the base, (1/2) m |v - u_b|^2 + (1/2) I w^2, is dissipated: its
// normal part (1/2) m g_n^2 in the normal channel, the rest tangential (grain-base, or grain-
// grain for a resting support).  Without friction the spin is kept (nothing acts on it: the
// grain rests spinning) and the whole loss, the normal part and the residual tangential motion
// below the threshold, is booked as normal, so that a frictionless scene's tangential channels
// stay exactly zero.
void HardEngineImpl::enter_rest(std::size_t i, double te, double nxv, double nyv, bool on_base, bool frictionless) {
    const double ub = drive.velocity(te);
    const double vx0 = vx[i], vy0 = vy[i], w0 = w[i];
    const double w1 = frictionless ? w0 : 0.0;
    const double dk = 0.5 * mass[i] * ((0.0 - vx0) * (0.0 + vx0) + (ub - vy0) * (ub + vy0)) +
                      0.5 * inertia[i] * (w1 - w0) * (w1 + w0);
    const double work = ub * mass[i] * (ub - vy0);
    const double dissipated = work - dk;
    const double g_n = vx0 * nxv + (vy0 - ub) * nyv;
    const double normal = frictionless ? dissipated : 0.5 * mass[i] * g_n * g_n;
    book_work(work);
    book_dissipation(dissipated, on_base ? core::DissipationChannels{0.0, 0.0, normal, dissipated - normal}
                                         : core::DissipationChannels{normal, dissipated - normal, 0.0, 0.0});
    vx[i] = 0.0;
    vy[i] = ub;
    w[i] = w1;
    resting[i] = 1;
    rest_y[i] = y[i] - drive.position(te);
    ++n_resting;
    ++counter[i];
    last_collision[i] = te;
    ++stats.rest_entries;
}

// The floor of a box without a base (y = 0, fixed) reflects a grain specularly and elastically,
// as in the soft engine.  Under gravity the bounces of a bed's lowest grains on it die out all the
// same (through their collisions with the grains above, which take their energy) in a finite time
// with infinitely many events, as on a fixed base.  So a grain that meets the floor slower than
// the threshold comes to rest on it (comes_to_rest with the floor's normal (0, 1), frictionless:
// the floor exerts no tangential force, so only a grain whose motion along it is already slower
// than the threshold rests; enter_rest books the energy of that motion as dissipated), and so does
// one caught between the floor and a resting grain it met within tc (collide_with_resting).  The
// floor does no work: it does not move (drive is motionless without a base).
void HardEngineImpl::collide_floor(std::size_t i, double te) {
    const bool trapped = rigid_grain[i] && te - rigid_time[i] < tc && base_holds(drive, g, te);
    rigid_time[i] = te;
    rigid_grain[i] = 0;
    ++stats.wall_reflections;
    if (trapped || (v_threshold > 0.0 && comes_to_rest(i, te, 0.0, 1.0, true, true))) {
        enter_rest(i, te, 0.0, 1.0, true, true);
        return;
    }
    vy[i] = -vy[i];
    ++counter[i];
}

// A flying grain meets a resting one: it comes to rest on it (comes_to_rest, or trapped, below);
// or, from above (or slower than the threshold, or cornered: within tc of its last collision
// with what the base carries), bounces off it as off the base; or, hit from below, the resting
// grain is released, with every resting grain it carries, and the two collide as usual.
void HardEngineImpl::collide_with_resting(std::size_t f, std::size_t r, double te) {
    advance(f, te);
    advance(r, te);
    double dx = x[f] - x[r], dy = y[f] - y[r];
    minimum_image(dx, dy);
    const double dist = std::hypot(dx, dy);
    const double nxv = dx / dist, nyv = dy / dist;
    // A grain that meets a resting one within tc of its previous collision with what the base
    // carries is caught between two of its parts (a valley wall and a resting grain, two resting
    // grains): with both rigid, its binary collisions would repeat at one instant for ever (the
    // TC model's elastic collisions too).  It joins them, whatever its speed, at the first such
    // contact from below (one that carries it), while the base holds them.  Met from below or
    // from the side (cornered, not trapped), the resting grain is not released either: at zero
    // gap the impulse goes through it into what carries it, so it stays part of the base and the
    // flying grain bounces off it (below).  Releasing it would have it meet its own support again
    // at once, trapped, and rest again with its new velocity dissipated: a corner of the carried
    // body that absorbs energy at every round is an inelastic collapse at one instant (h = 1,
    // s = 5, f = 0.6, "soft" laws: a grain between a tooth's steep face and a grain resting on
    // another with a near-horizontal contact, 5760 events at one time; tests/cpp/
    // test_hard_resting.cpp, CorneredGrainDoesNotReleaseTheRestingGrain).  Against the rigid
    // corner the TC model's elastic collisions end: a disk in a wedge of opening alpha hits its
    // walls at most about pi / alpha times.
    const bool cornered = te - rigid_time[f] < tc;
    const bool trapped = cornered && nyv > 0.0 && base_holds(drive, g, te);
    rigid_time[f] = te;
    rigid_grain[f] = 1;
    if (trapped || (v_threshold > 0.0 && comes_to_rest(f, te, nxv, nyv, false, smooth(tangential_rule(false))))) {
        enter_rest(f, te, nxv, nyv, false, smooth(tangential_rule(false)));
        ++stats.grain_collisions;
        predict(f);
        predict(r);
        return;
    }
    const double ub = drive.velocity(te);
    GrainKinematics a{vx[f], vy[f], w[f], mass[f], inertia[f], radius[f]};
    const double approach = approach_speed_base(a, nxv, nyv, ub);
    if (nyv > 0.0 || approach < v_threshold || cornered) {
        // Hit from above (or cornered, above), the resting grain is pressed onto what carries
        // it, down to the base: it takes the impulse as part of the base (infinite mass, no
        // spin, the base's velocity), and the flying grain bounces off it with the grain-grain
        // law (TC model and threshold included).  A touch slower than the threshold from below
        // does not dislodge it either (elastic and smooth, the threshold's rule).
        const CollisionModel model = collision_model(te - last_collision[f] < tc, approach, &RestitutionLaw::grain_grain,
                                                     tangential_rule(false));
        const CollisionOutcome out = collide_with_base(a, nxv, nyv, ub, model.e, model.rule);
        vx[f] = a.vx;
        vy[f] = a.vy;
        w[f] = a.omega;
        book_work(out.work_base);
        book_dissipation(out.dissipated, {out.dissipated_normal, out.dissipated_tangential, 0.0, 0.0});
        ++counter[f];
        last_collision[f] = te;
        ++stats.grain_collisions;
        predict(f);
        predict(r);
        return;
    }
    std::vector<std::uint32_t>& released = released_scratch;
    released.clear();
    release(r, te, released);
    collide_pair(f, r, te);
    predict(f);
    for (const std::uint32_t k : released) predict(k);
}

// Releases grain i (flying on from here with the base's velocity) and, through the cells, every
// resting grain touching it from above (within 1e-9 of contact), and so on up: what it carried.
void HardEngineImpl::release(std::size_t i, double te, std::vector<std::uint32_t>& released) {
    const std::size_t first = released.size();
    auto let_go = [&](std::size_t k) {
        advance(k, te);
        resting[k] = 0;
        --n_resting;
        ++counter[k];
        ++stats.rest_releases;
        released.push_back(static_cast<std::uint32_t>(k));
    };
    let_go(i);
    const int nx = cells.nx(), ny = cells.ny();
    const std::uint32_t capacity = cells.capacity();
    for (std::size_t q = first; q < released.size() && n_resting > 0; ++q) {
        const std::uint32_t k = released[q];
        const int cx = static_cast<int>(cell[k] % static_cast<std::uint32_t>(nx));
        const int cy = static_cast<int>(cell[k] / static_cast<std::uint32_t>(nx));
        const int cols[3] = {cx == 0 ? nx - 1 : cx - 1, cx, cx + 1 == nx ? 0 : cx + 1};
        for (int ry = cy; ry <= cy + 1 && ry < ny; ++ry)
            for (const int col : cols) {
                const std::uint32_t* block = cells.block(static_cast<std::size_t>(ry * nx + col));
                for (std::uint32_t m = 0; m < block[capacity]; ++m) {
                    const std::uint32_t j = block[m];
                    if (!resting[j]) continue;
                    advance(j, te);
                    double dx = x[j] - x[k], dy = y[j] - y[k];
                    minimum_image(dx, dy);
                    const double contact = (radius[j] + radius[k]) * (1.0 + 1e-9);
                    if (dy > 0.0 && dx * dx + dy * dy <= contact * contact) let_go(j);
                }
            }
    }
}

// The base pulls away faster than gravity: every resting grain flies off at once with the base's
// velocity (all have the same lift-off time, so the first of their events releases them all).
void HardEngineImpl::lift_off(double te) {
    std::vector<std::uint32_t>& released = released_scratch;
    released.clear();
    for (std::size_t k = 0; k < x.size(); ++k)
        if (resting[k]) {
            advance(k, te);
            resting[k] = 0;
            ++counter[k];
            released.push_back(static_cast<std::uint32_t>(k));
        }
    n_resting = 0;
    ++stats.lift_offs;
    for (const std::uint32_t k : released) predict(k);
}

// Processes every event before t_target.  The event rate is checked every storm_window events:
// an inelastic collapse that the TC model and the threshold do not absorb shows as a rate that
// grows without bound, and must stop the run rather than hang it.
void HardEngineImpl::run_until(double t_target) {
    while (true) {
        const std::size_t i = calendar.earliest();
        const double te = calendar.earliest_time();
        if (!(te < t_target)) break;
        handle(i, te);
        time = te;
        if (check_overlaps) {
            std::string where;
            const double ov = overlap_now(te, &where);
            if (ov > 1e-9 * scene.grains.diameter_max)
                throw std::logic_error("hard engine: overlap " + fmt(ov) + " after an event of grain " +
                                       std::to_string(i) + " at t = " + fmt(te) + ": " + where);
        }
        if (++window_events >= storm_window(x.size())) check_rate(te);
    }
}

void HardEngineImpl::check_rate(double te) {
    const double span = te - window_start;
    const double rate = static_cast<double>(window_events) / (static_cast<double>(x.size()) * span);
    if (!(span > 0.0) || !(rate <= max_rate))
        fail("event storm: " + std::to_string(window_events) + " events in a time " + fmt(span) + " (" +
             (span > 0.0 ? fmt(rate) : std::string("infinitely many")) +
             " events per grain per unit time), above hard.max_event_rate = " + fmt(max_rate) +
             ". The layer is collapsing (inelastic collapse): raise hard.tc (now " + fmt(tc) +
             ") or hard.velocity_threshold (now " + fmt(v_threshold) +
             "), or raise hard.max_event_rate if such a rate is expected");
    window_events = 0;
    window_start = te;
}

// ---- cycles ------------------------------------------------------------------------------------

void HardEngineImpl::begin_cycle() { observer.begin(y, base_offset(), xu); }

core::CycleRecord HardEngineImpl::end_cycle() { return observer.end(cycle, time, period, xu, ledger_now()); }

// Runs to t, ending every cycle whose lowest point is passed on the way: at each boundary the
// grains are synchronised, the cycle recorded and the calendar rebuilt.  Unless t is itself a
// boundary, the grains are synchronised at t at the end (the calendar stays valid).
std::vector<core::CycleRecord> HardEngineImpl::advance_to_time(double t) {
    std::vector<core::CycleRecord> out;
    while (true) {
        const double boundary = drive.lowest_time(cycle + 1);
        if (boundary > t) break;
        run_until(boundary);
        sync(boundary);
        out.push_back(end_cycle());
        ++cycle;
        rebuild();
        begin_cycle();
    }
    if (t > time) {
        run_until(t);
        sync(t);
        rebuild();
    }
    return out;
}

core::EnergyLedger HardEngineImpl::ledger_now() const {
    core::EnergyLedger e;
    for (std::size_t i = 0; i < x.size(); ++i) {
        e.kinetic_translational += 0.5 * mass[i] * (vx[i] * vx[i] + vy[i] * vy[i]);
        e.kinetic_rotational += 0.5 * inertia[i] * w[i] * w[i];
        e.potential_gravity += mass[i] * g * y[i];
    }
    e.work_base = work_total;
    e.dissipated = diss_total;
    e.channels = channels_total;
    e.kinetic_fluctuation = core::fluctuation_kinetic_energy(mass, vx, vy);
    return e;
}

// ---- the no-overlap invariant --------------------------------------------------------------------

double HardEngineImpl::overlap_now(double t, std::string* where) const {
    if (n_resting > 0) {
        // Resting grains at t, where the base has carried them (the check flies grains on
        // parabolas from their local times).
        std::vector<double> ry = y, rvy = vy, rtl = tl;
        for (std::size_t i = 0; i < x.size(); ++i)
            if (resting[i]) {
                ry[i] = rest_y[i] + drive.position(t);
                rvy[i] = drive.velocity(t);
                rtl[i] = t;
            }
        const GrainFlights grains{x, ry, vx, rvy, rtl, radius, g};
        const OverlapBounds bounds{width, height, periodic_y, top_wall, floor_wall, has_base ? &base : nullptr,
                                   segments, has_base ? drive.position(t) : 0.0};
        return max_overlap(grains, t, bounds, cells, where);
    }
    const GrainFlights grains{x, y, vx, vy, tl, radius, g};
    const OverlapBounds bounds{width, height, periodic_y, top_wall, floor_wall, has_base ? &base : nullptr,
                               segments, has_base ? drive.position(t) : 0.0};
    return max_overlap(grains, t, bounds, cells, where);
}

// ---------------------------------------------------------------------------------------------

HardEngine::HardEngine(const core::Scene& scene) : impl_(std::make_unique<HardEngineImpl>(scene)) {}
HardEngine::~HardEngine() = default;
HardEngine::HardEngine(HardEngine&&) noexcept = default;
HardEngine& HardEngine::operator=(HardEngine&&) noexcept = default;

std::vector<core::CycleRecord> HardEngine::advance_cycles(std::int64_t n) {
    if (n < 0) throw std::invalid_argument("advance_cycles: n = " + std::to_string(n) + " must be >= 0");
    return impl_->advance_to_time(impl_->drive.lowest_time(impl_->cycle + n));
}

std::vector<core::CycleRecord> HardEngine::advance_to(double t) {
    if (!std::isfinite(t)) throw std::invalid_argument("advance_to: t = " + fmt(t) + " is not finite");
    if (t < impl_->time)
        throw std::invalid_argument("advance_to: t = " + fmt(t) + " is before the current time " + fmt(impl_->time));
    return impl_->advance_to_time(t);
}

double HardEngine::time() const { return impl_->time; }
double HardEngine::period() const { return impl_->period; }
std::int64_t HardEngine::cycle() const { return impl_->cycle; }
std::size_t HardEngine::size() const { return impl_->x.size(); }
std::vector<double> HardEngine::x() const { return impl_->x; }
std::vector<double> HardEngine::y() const { return impl_->y; }
std::vector<double> HardEngine::vx() const { return impl_->vx; }
std::vector<double> HardEngine::vy() const { return impl_->vy; }
std::vector<double> HardEngine::omega() const { return impl_->w; }
std::vector<double> HardEngine::diameter() const {
    std::vector<double> d(impl_->radius.size());
    for (std::size_t i = 0; i < d.size(); ++i) d[i] = 2.0 * impl_->radius[i];
    return d;
}
std::vector<double> HardEngine::mass() const { return impl_->mass; }
std::vector<double> HardEngine::x_unwrapped() const { return impl_->xu; }
double HardEngine::base_offset() const { return impl_->base_offset(); }
core::EnergyLedger HardEngine::energy() const { return impl_->ledger_now(); }
std::int64_t HardEngine::top_wall_hits() const { return impl_->top_hits_total; }
const HardStatistics& HardEngine::statistics() const { return impl_->stats; }
double HardEngine::max_overlap() const { return impl_->overlap_now(impl_->time, nullptr); }
void HardEngine::set_check_overlaps(bool on) { impl_->check_overlaps = on; }

void HardEngine::set_state(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& vx,
                           const std::vector<double>& vy, const std::vector<double>& omega,
                           const std::vector<double>& diameter) {
    HardEngineImpl& e = *impl_;
    const std::size_t n = core::checked_state_size(e.x.size(), x, y, vx, vy, omega, diameter,
                                                   e.scene.grains.diameter_max);
    // Work on a copy, so that a refused state leaves the engine as it was.
    HardEngineImpl trial = e;
    if (!diameter.empty()) {
        // A new grain count starts afresh (unwrapped x from the new positions, no spin, no
        // collision history); the same count keeps each grain's history.
        if (n != trial.x.size()) trial.resize(n);
        for (std::size_t i = 0; i < n; ++i) trial.radius[i] = 0.5 * diameter[i];
        trial.set_masses();
    }
    if (!x.empty()) {
        // Keep the unwrapped coordinate continuous across the jump to the new position.
        for (std::size_t i = 0; i < n; ++i) {
            double xi = std::fmod(x[i], trial.width);
            if (xi < 0.0) xi += trial.width;
            if (xi >= trial.width) xi = 0.0;
            trial.xu[i] += xi - trial.x[i];
            trial.x[i] = xi;
        }
    }
    if (!y.empty()) trial.y = y;
    if (!vx.empty()) trial.vx = vx;
    if (!vy.empty()) trial.vy = vy;
    if (!omega.empty()) trial.w = omega;
    if (trial.periodic_y)
        for (double& yi : trial.y) yi -= trial.height * std::floor(yi / trial.height);
    std::fill(trial.tl.begin(), trial.tl.end(), trial.time);
    {
        // Inside the box (core/state_check.hpp): a grain under the base would fall for ever.
        std::vector<double> d(n);
        for (std::size_t i = 0; i < n; ++i) d[i] = 2.0 * trial.radius[i];
        core::check_in_box({trial.width, trial.height, trial.periodic_y, trial.has_base ? &trial.geometry : nullptr,
                            trial.base_offset()},
                           trial.x, trial.y, d);
    }
    // A state set from outside flies (a grain at rest comes to rest again at its next contact).
    std::fill(trial.resting.begin(), trial.resting.end(), 0);
    trial.n_resting = 0;
    std::string where;
    const double ov = trial.overlap_now(trial.time, &where);
    if (ov > 1e-9 * trial.scene.grains.diameter_max)
        throw std::invalid_argument("set_state: the new state has an overlap of " + fmt(ov) + " between " + where +
                                    "; hard disks must not overlap");
    if (!trial.periodic_y)
        for (std::size_t i = 0; i < n; ++i)
            if (!(trial.y[i] < trial.height))
                throw std::invalid_argument("set_state: y[" + std::to_string(i) + "] = " + fmt(trial.y[i]) +
                                            " is above the top wall box.height = " + fmt(trial.height));
    trial.rebuild();
    trial.observer.reassign(trial.y, trial.base_offset(), trial.xu);
    e = std::move(trial);
}

HardCheckpoint HardEngine::checkpoint() const {
    const HardEngineImpl& e = *impl_;
    if (e.time != e.drive.lowest_time(e.cycle))
        throw std::runtime_error("checkpoint: the engine is at t = " + fmt(e.time) +
                                 ", inside a cycle; checkpoints are taken only at cycle boundaries");
    HardCheckpoint c;
    c.cycle = e.cycle;
    c.time = e.time;
    c.x = e.x;
    c.y = e.y;
    c.vx = e.vx;
    c.vy = e.vy;
    c.omega = e.w;
    c.x_unwrapped = e.xu;
    c.diameter = diameter();
    c.last_collision = e.last_collision;
    c.resting = e.resting;
    c.work_base_total = e.work_total;
    c.dissipated_total = e.diss_total;
    c.dissipated_channels_total = e.channels_total;
    c.top_wall_hits_total = e.top_hits_total;
    c.statistics = e.stats;
    c.rng_state = e.rng_state;
    return c;
}

void HardEngine::restore(const HardCheckpoint& c) {
    HardEngineImpl& e = *impl_;
    const std::size_t n = c.diameter.size();
    if (n == 0) throw std::invalid_argument("restore: the checkpoint has no grains");
    for (const auto* v : {&c.x, &c.y, &c.vx, &c.vy, &c.omega, &c.x_unwrapped, &c.last_collision})
        if (v->size() != n)
            throw std::invalid_argument("restore: checkpoint arrays disagree in length (" + std::to_string(v->size()) +
                                        " vs " + std::to_string(n) + " diameters)");
    if (c.time != e.drive.lowest_time(c.cycle))
        throw std::invalid_argument("restore: t = " + fmt(c.time) + " is not the start of cycle " +
                                    std::to_string(c.cycle) + " of this scene (" + fmt(e.drive.lowest_time(c.cycle)) + ")");
    // The checks set_state makes (finite state, diameters in (0, diameter_max], no overlap, below
    // the top wall), on a copy so that a refused checkpoint leaves the engine as it was.
    core::checked_state_size(e.x.size(), c.x, c.y, c.vx, c.vy, c.omega, c.diameter, e.scene.grains.diameter_max,
                             "restore");
    for (std::size_t i = 0; i < n; ++i)
        if (!std::isfinite(c.x_unwrapped[i]) || !std::isfinite(c.last_collision[i]))
            throw std::invalid_argument("restore: x_unwrapped[" + std::to_string(i) + "] or last_collision[" +
                                        std::to_string(i) + "] is not finite");
    if (!c.resting.empty() && c.resting.size() != n)
        throw std::invalid_argument("restore: checkpoint arrays disagree in length (" + std::to_string(c.resting.size()) +
                                    " resting flags vs " + std::to_string(n) + " diameters)");
    if (!std::isfinite(c.work_base_total) || !std::isfinite(c.dissipated_total))
        throw std::invalid_argument("restore: work_base_total or dissipated_total is not finite");
    HardEngineImpl trial = e;
    trial.resize(n);
    for (std::size_t i = 0; i < n; ++i) trial.radius[i] = 0.5 * c.diameter[i];
    trial.set_masses();
    trial.x = c.x;
    trial.y = c.y;
    trial.vx = c.vx;
    trial.vy = c.vy;
    trial.w = c.omega;
    trial.xu = c.x_unwrapped;
    trial.last_collision = c.last_collision;
    // A checkpoint from before grains could rest has none resting.
    for (std::size_t i = 0; i < n && !c.resting.empty(); ++i) trial.resting[i] = c.resting[i] != 0;
    trial.time = c.time;
    trial.cycle = c.cycle;
    std::fill(trial.tl.begin(), trial.tl.end(), trial.time);
    for (std::size_t i = 0; i < n; ++i)
        if (!(trial.x[i] >= 0.0 && trial.x[i] < trial.width))
            throw std::invalid_argument("restore: x[" + std::to_string(i) + "] = " + fmt(trial.x[i]) +
                                        " is outside the periodic width [0, " + fmt(trial.width) + ")");
    std::string where;
    const double ov = trial.overlap_now(trial.time, &where);
    if (ov > 1e-9 * trial.scene.grains.diameter_max)
        throw std::invalid_argument("restore: the checkpoint's state has an overlap of " + fmt(ov) + " between " +
                                    where + "; hard disks must not overlap");
    if (!trial.periodic_y)
        for (std::size_t i = 0; i < n; ++i)
            if (!(trial.y[i] < trial.height))
                throw std::invalid_argument("restore: y[" + std::to_string(i) + "] = " + fmt(trial.y[i]) +
                                            " is above the top wall box.height = " + fmt(trial.height));
    trial.work_total = c.work_base_total;
    trial.diss_total = c.dissipated_total;
    trial.channels_total = c.dissipated_channels_total;
    trial.top_hits_total = c.top_wall_hits_total;
    trial.stats = c.statistics;
    trial.rng_state = c.rng_state;
    trial.window_events = 0;
    trial.window_start = trial.time;
    trial.rebuild();
    trial.begin_cycle();
    e = std::move(trial);
}

}  // namespace sawflow::hard
