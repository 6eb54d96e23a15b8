// Physics tests of the soft engine (soft/soft_engine.hpp), each against an independent reference:
// the exact binary collision (core/soft_collision.hpp, GSL rk8pd), conservation laws (momentum,
// angular momentum, energy), the sign of dissipation, the energy ledger's closure, bitwise
// reproducibility, and the error paths.  Scenes are built in code; grains are placed with
// SoftEngine::set_state.  Tables are printed for the validation report.
#include <gtest/gtest.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "core/soft_collision.hpp"
#include "soft/pair_forces.hpp"
#include "soft/soft_engine.hpp"
#include "test_support.hpp"

namespace {

using sawflow::core::EnergyLedger;
using sawflow::core::Scene;
using sawflow::core::WcaLaw;
using sawflow::soft::SoftEngine;

using Rng = std::unique_ptr<gsl_rng, void (*)(gsl_rng*)>;
Rng make_rng(unsigned long seed) {
    Rng r(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
    gsl_rng_set(r.get(), seed);
    return r;
}

// A bulk periodic box (no base, no gravity): shared/DESIGN.md "Interfaces".  f = 0.5 makes the
// period T = 2 hold an integer number of the steps used below, so dt is the requested one.
Scene bulk_scene(double width, double height, std::int64_t columns, std::int64_t layers) {
    Scene s = sawflow::test::bulk_box(width, height, columns, layers);
    s.drive.frequency = 0.5;
    return s;
}

struct State {
    std::vector<double> x, y, vx, vy, w, d;
    void apply(SoftEngine& e) const { e.set_state(x, y, vx, vy, w, d); }
};

double sum(const std::vector<double>& v) {
    double s = 0.0;
    for (double a : v) s += a;
    return s;
}

// ------------------------------------------------------------------------------------------
// (a) Binary head-on collision against the exact reference.
// ------------------------------------------------------------------------------------------

// The engine's documented scheme (soft/soft_engine.hpp: kick-drift-kick, velocity-dependent
// forces see v~_{n+1} = v_{n+1/2} + dt/2 a_n) transcribed for the relative coordinate of a
// head-on pair.  Not a reference for the physics (GSL is): it pins down that the engine does
// what its header says, so that any difference from GSL is the scheme's, not a bug's.
double scheme_restitution_1d(double sigma, double m_red, double gamma, double v, double r0,
                             double dt) {
    const WcaLaw law;
    const double rc = law.range(sigma);
    auto acc = [&](double r, double u) {
        if (r * r >= rc * rc) return 0.0;
        double en;
        return (law.magnitude(r, sigma, en) - gamma * u) / m_red;
    };
    double r = r0, u = -v, a = acc(r, u);
    for (int n = 0; n < 10000000; ++n) {
        const double uh = u + 0.5 * dt * a;
        r += dt * uh;
        a = acc(r, uh + 0.5 * dt * a);
        u = uh + 0.5 * dt * a;
        if (r > rc && u > 0.0) break;
    }
    return u / v;
}

struct EngineCollision {
    double e;          // (vx_1 - vx_0) / v after separation
    double momentum;   // total x momentum after (0 before)
};

// Two unit grains head on along x at relative speed v, initial centre distance r0.
EngineCollision engine_collision(double dt, double gamma_n, double v, double r0) {
    Scene s = bulk_scene(12.0, 6.0, 2, 1);
    s.contact.gamma_n = gamma_n;
    s.contact.gamma_s = 0.0;
    s.soft.dt = dt;
    SoftEngine e(s);
    EXPECT_DOUBLE_EQ(e.dt(), dt);
    State st{{6.0 - 0.5 * r0, 6.0 + 0.5 * r0}, {3.0, 3.0}, {0.5 * v, -0.5 * v}, {0.0, 0.0}, {0.0, 0.0}, {1.0, 1.0}};
    st.apply(e);
    // Approach (r0 - range) / v, contact <= 0.35 at v >= 1, then separation.
    e.advance_to(e.time() + (r0 - WcaLaw{}.range(1.0)) / v + 1.0);
    const auto x = e.x(), vx = e.vx();
    EXPECT_GT(x[1] - x[0], WcaLaw{}.range(1.0)) << "grains still in contact";
    return {(vx[1] - vx[0]) / v, vx[0] + vx[1]};
}

// Damped collision (gamma_n = 5, the paper's value).  The damping force -gamma_n (v . n) n acts
// only while r < range (Levanon & Rapaport), so it switches on with a jump gamma_n v_in at
// entry and off with a jump gamma_n v_out at exit.  A fixed-step scheme cannot resolve a jump
// inside a step: the impulse is wrong by up to gamma_n v dt / 2 at each end, depending on where
// in the step the crossing falls (the "phase").  The entry error is damped by the rest of the
// collision (factor ~e), the exit error is not, so the restitution error is first order,
//   |e_engine - e_exact| <~ (1/2 + 1/2) gamma_n e dt / m_red = B1(dt),
// and its sign and size vary with the phase.  Second order holds for the phase average only.
// The test sweeps the phase (8 initial distances one step apart / 8), asserts the O(dt)
// envelope 1.5 B1(dt) (margin for the O(dt^2) interior error) at every dt, and prints the
// table.  (The brief expected 4x per halving; that holds only without the jump, see the
// elastic test below.)
TEST(SoftEnginePhysics, BinaryCollisionRestitutionVsExactReference) {
    const double v = 1.0, gamma = 5.0, m_red = 0.5, rc = WcaLaw{}.range(1.0);
    const auto ref = sawflow::core::reference_collision(WcaLaw{}, 1.0, m_red, gamma, v);
    std::printf("WCA, gamma_n = 5, v = 1: exact e = %.10f, contact time %.6f\n", ref.restitution,
                ref.contact_time);
    std::printf("%9s %14s %12s %12s %12s %12s %10s\n", "dt", "e(phase 0.5)", "|err| phase", "max|err|",
                "mean err", "bound 1.5B1", "ratio max");
    const int phases = 8;
    double prev_max = 0.0;
    for (double dt : {0.01, 0.005, 0.0025, 0.00125}) {
        double max_err = 0.0, mean_err = 0.0, e_mid = 0.0;
        for (int j = 0; j < phases; ++j) {
            const double r0 = rc + v * dt * (3.0 + (j + 0.5) / phases);
            const EngineCollision c = engine_collision(dt, gamma, v, r0);
            const double scheme = scheme_restitution_1d(1.0, m_red, gamma, v, r0, dt);
            EXPECT_NEAR(c.e, scheme, 1e-9) << "engine differs from its documented scheme: dt = " << dt << ", r0 = " << r0;
            EXPECT_NEAR(c.momentum, 0.0, 1e-13);
            const double err = c.e - ref.restitution;
            max_err = std::max(max_err, std::abs(err));
            mean_err += err / phases;
            if (j == phases / 2) e_mid = c.e;
        }
        const double bound = 1.5 * gamma * ref.restitution * dt / m_red;
        std::printf("%9.5f %14.10f %12.3e %12.3e %12.3e %12.3e %10.2f\n", dt, e_mid,
                    std::abs(e_mid - ref.restitution), max_err, mean_err, bound,
                    prev_max > 0 ? prev_max / max_err : 0.0);
        EXPECT_LT(max_err, bound) << "dt = " << dt;
        prev_max = max_err;
    }
}

// Elastic WCA collision (gamma_n = 0): the force is continuous with a kink (slope jump k) at the
// cut, so the scheme is second order.  Leapfrog samples the impulse at the step times; with the
// force ~ k v (t - t_c)_+ near the kink, the sampling error of the step that holds the kink is at
// most k v dt^2 / 8 (midpoint-rule error of a kinked ramp), per crossing, so the relative-speed
// error after entry and exit is at most 2 * k dt^2 / (8 m_red) = k dt^2 / (4 m_red) = B2(dt).
// Asserted at every dt over 8 phases; the ratio of the maxima is printed.
TEST(SoftEnginePhysics, ElasticCollisionSecondOrder) {
    const double v = 1.0, m_red = 0.5, rc = WcaLaw{}.range(1.0), k = WcaLaw{}.stiffness(1.0);
    std::printf("%9s %12s %12s %10s\n", "dt", "max|e-1|", "bound B2", "ratio");
    double prev = 0.0;
    for (double dt : {0.01, 0.005, 0.0025, 0.00125}) {
        double max_err = 0.0;
        for (int j = 0; j < 8; ++j) {
            const double r0 = rc + v * dt * (3.0 + (j + 0.5) / 8);
            const EngineCollision c = engine_collision(dt, 0.0, v, r0);
            EXPECT_NEAR(c.e, scheme_restitution_1d(1.0, m_red, 0.0, v, r0, dt), 1e-9);
            max_err = std::max(max_err, std::abs(c.e - 1.0));
        }
        const double bound = k * dt * dt / (4 * m_red);
        std::printf("%9.5f %12.3e %12.3e %10.2f\n", dt, max_err, bound, prev > 0 ? prev / max_err : 0.0);
        EXPECT_LT(max_err, bound) << "dt = " << dt;
        prev = max_err;
    }
}

// ------------------------------------------------------------------------------------------
// Random dense periodic states.
// ------------------------------------------------------------------------------------------

// n_side^2 grains on a square lattice of spacing a (jittered by +-jitter), diameters uniform in
// [0.9, 1], velocity components Gaussian with rms speed `speed` (zero total momentum unless
// drift is given), spins Gaussian of rms `spin`.
State lattice_state(int n_side, double a, double jitter, double speed, double spin, unsigned long seed,
                    double drift_x = 0.0, double drift_y = 0.0) {
    auto rng = make_rng(seed);
    State s;
    const int n = n_side * n_side;
    for (int i = 0; i < n; ++i) {
        s.x.push_back((i % n_side + 0.5) * a + jitter * (2 * gsl_rng_uniform(rng.get()) - 1));
        s.y.push_back((i / n_side + 0.5) * a + jitter * (2 * gsl_rng_uniform(rng.get()) - 1));
        s.d.push_back(0.9 + 0.1 * gsl_rng_uniform(rng.get()));
        s.vx.push_back(gsl_ran_gaussian(rng.get(), speed / std::sqrt(2.0)));
        s.vy.push_back(gsl_ran_gaussian(rng.get(), speed / std::sqrt(2.0)));
        s.w.push_back(gsl_ran_gaussian(rng.get(), spin));
    }
    double px = 0, py = 0, m = 0;
    for (int i = 0; i < n; ++i) {
        const double mi = s.d[i] * s.d[i];
        px += mi * s.vx[i];
        py += mi * s.vy[i];
        m += mi;
    }
    for (int i = 0; i < n; ++i) {
        s.vx[i] += drift_x - px / m;
        s.vy[i] += drift_y - py / m;
    }
    return s;
}

// (b) Newton's third law: every pair force is applied with opposite signs, so the total linear
// momentum of a periodic box without base or gravity is conserved to rounding, with damping and
// friction on.  Rounding: per step ~1e-16 * dt * sum|f| ~ 1e-15, over 2000 steps well below
// 1e-12 of the momentum scale sum m|v|.
TEST(SoftEnginePhysics, MomentumConservedInDenseBox) {
    const int n_side = 10;
    const double a = 1.0;   // area fraction ~0.71, every grain in contact with its neighbours
    Scene s = bulk_scene(n_side * a, n_side * a, n_side, 1);   // set_state supplies the N grains
    s.contact.gamma_n = 5.0;
    s.contact.gamma_s = 5.0;
    s.contact.mu = 0.5;
    SoftEngine e(s);
    const State st = lattice_state(n_side, a, 0.03, 1.0, 2.0, 11, 0.3, -0.2);
    st.apply(e);
    const auto p0 = sawflow::test::total_momentum(e);
    double worst = 0.0;
    for (int k = 1; k <= 20; ++k) {
        e.advance_to(e.time() + 0.5);
        const auto p = sawflow::test::total_momentum(e);
        worst = std::max(worst, std::hypot(p.px - p0.px, p.py - p0.py) / p0.scale);
    }
    const auto led = e.energy();
    std::printf("momentum: P0 = (%.6f, %.6f), max |P - P0| / sum m|v| = %.2e over %lld steps; "
                "dissipated %.3f of %.3f\n", p0.px, p0.py, worst, static_cast<long long>(e.step()),
                led.dissipated, led.total() + led.dissipated);
    EXPECT_LT(worst, 1e-12);
    EXPECT_GT(led.dissipated, 0.1 * (led.total() + led.dissipated)) << "the box should have cooled";
}

// (c) Energy conservation without damping (gamma_n = gamma_s = 0, g = 0, periodic box): 256
// grains at area fraction ~0.46, rms speed 1.  Velocity Verlet's energy error is O(dt^2) and
// bounded for smooth forces; the kink of the WCA force at the cut adds an O(dt^2) error of
// random sign at every contact entry and exit, so |E(t) - E(0)| random-walks with an O(dt^2)
// step.  Its maximum over a long run is a noisy statistic (measured over t = 20 the ratio per
// halving ranges 2-8), so the order is measured over t <= 2 (~2 collisions per grain; ratios
// 3.1-5.3 over three seeds): max |E - E0| (samples every 0.05) must fall 2.5x-6.5x per halving
// from dt = 0.005 to 0.000625 (dt = 0.01, half the stability limit, is printed only: it is not
// yet asymptotic, ratio ~8).  Over t = 20 at the paper's dt = 0.005 the drift stays below
// 1e-3 E0 (measured 2.5e-4).
struct ConservativeRun {
    double max_rel_err, final_rel_err, e0;
};
ConservativeRun conservative_run(double dt, double t_run, double a = 1.25, int n_side = 16,
                                 double sample = 0.1) {
    Scene s = bulk_scene(n_side * a, n_side * a, n_side, 1);
    s.contact.gamma_n = 0.0;
    s.contact.gamma_s = 0.0;
    s.contact.mu = 0.0;
    s.soft.dt = dt;
    SoftEngine e(s);
    EXPECT_DOUBLE_EQ(e.dt(), dt);
    lattice_state(n_side, a, 0.05, 1.0, 0.0, 7).apply(e);
    const double e0 = e.energy().total();
    double worst = 0.0, last = 0.0;
    const double t0 = e.time();
    for (int k = 1; k <= static_cast<int>(std::lround(t_run / sample)); ++k) {
        e.advance_to(t0 + sample * k + 0.25 * dt);
        const EnergyLedger l = e.energy();
        EXPECT_EQ(l.dissipated, 0.0);
        last = (l.total() - e0) / e0;
        worst = std::max(worst, std::abs(last));
    }
    return {worst, last, e0};
}

TEST(SoftEnginePhysics, EnergyConservedWithoutDampingSecondOrder) {
    std::printf("t <= 2:\n%9s %14s %14s %8s\n", "dt", "max|dE|/E0", "final dE/E0", "ratio");
    double prev = 0.0;
    for (double dt : {0.01, 0.005, 0.0025, 0.00125, 0.000625}) {
        const ConservativeRun r = conservative_run(dt, 2.0, 1.25, 16, 0.05);
        const double ratio = prev > 0 ? prev / r.max_rel_err : 0.0;
        std::printf("%9.6f %14.3e %14.3e %8.2f   (E0 = %.4f)\n", dt, r.max_rel_err, r.final_rel_err, ratio, r.e0);
        if (dt < 0.005) {
            EXPECT_GT(ratio, 2.5) << "dt = " << dt;
            EXPECT_LT(ratio, 6.5) << "dt = " << dt;
        }
        prev = r.max_rel_err;
    }
    const ConservativeRun long_run = conservative_run(0.005, 20.0);
    std::printf("t <= 20, dt = 0.005: max |dE|/E0 = %.3e, final %.3e\n", long_run.max_rel_err, long_run.final_rel_err);
    EXPECT_LT(long_run.max_rel_err, 1e-3);
}

// The Verlet-list skin affects cost only, never the physics (soft/neighbour_list.hpp): a
// missed pair would show as an O(1) difference.  Dense damped frictional box, skins 0.05 (a
// rebuild every few steps), 0.3 (default), 1.0; after t = 1 the positions agree to rounding
// amplified by the collisions (measured identical to 15 digits; asserted 1e-9).
TEST(SoftEnginePhysics, NeighbourSkinDoesNotChangeTrajectory) {
    std::vector<std::vector<double>> xs, ys;
    std::vector<std::int64_t> builds;
    for (double skin : {0.3, 0.05, 1.0}) {
        Scene s = bulk_scene(12.0, 12.0, 12, 1);
        s.soft.skin = skin;
        SoftEngine e(s);
        lattice_state(12, 1.0, 0.03, 2.0, 3.0, 21).apply(e);
        e.advance_to(e.time() + 1.0);
        xs.push_back(e.x_unwrapped());
        ys.push_back(e.y());
        builds.push_back(e.neighbour_rebuilds());
    }
    for (std::size_t k = 1; k < xs.size(); ++k)
        for (std::size_t i = 0; i < xs[0].size(); ++i) {
            EXPECT_NEAR(xs[k][i], xs[0][i], 1e-9) << "grain " << i << ", skin run " << k;
            EXPECT_NEAR(ys[k][i], ys[0][i], 1e-9) << "grain " << i << ", skin run " << k;
        }
    std::printf("skin 0.3 / 0.05 / 1.0: %lld / %lld / %lld neighbour-list builds\n", static_cast<long long>(builds[0]),
                static_cast<long long>(builds[1]), static_cast<long long>(builds[2]));
    EXPECT_GT(builds[1], builds[0]);
}

// ------------------------------------------------------------------------------------------
// (d) Friction and damping only remove energy.
// ------------------------------------------------------------------------------------------

// Law level, on the engine's own pair function (soft/pair_forces.hpp).  Sign conventions
// (derived here, independently of the engine's comments): r_ij = r_i - r_j, n = r_ij / r from j
// to i, s = z x n.  The contact point lies at r_i - a_i n = r_j + a_j n, a_i = r s_i/(s_i+s_j).
// With w counter-clockwise (about +z) the material there moves with
//   u_i = v_i + w_i z x (-a_i n) = v_i - a_i w_i s,   u_j = v_j + a_j w_j s,
// so the physical slip is v_s = (u_i - u_j) . s = v_ij . s - a_i w_i - a_j w_j.  A tangential
// force F s on i at the contact point exerts the torque (-a_i n) x (F s) = -a_i F z on i and
// (a_j n) x (-F s) = -a_j F z on j, i.e. torque and F have opposite signs on both grains; its
// power F (v_ij . s) + tau_i w_i + tau_j w_j = F v_s, which friction (F opposite to v_s) makes
// <= 0.  The pair's total torque about the origin r_ij x F s + tau_i + tau_j = (r - a_i - a_j) F
// vanishes: angular momentum is conserved.  All checked for random geometries below.
TEST(SoftEnginePhysics, PairDampingAndFrictionPowerIsNeverPositive) {
    using sawflow::soft::ForceContext;
    using sawflow::soft::PairForce;
    using sawflow::soft::pair_force;
    auto rng = make_rng(3);
    ForceContext c;
    c.gamma_n = 5.0;
    c.gamma_s = 5.0;
    c.mu = 0.5;
    const WcaLaw law;
    int coulomb = 0, viscous = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        const bool base = trial % 4 == 0;   // partner is an infinitely massive, non-rotating base disk
        const double si = 0.9 + 0.1 * gsl_rng_uniform(rng.get());
        const double sj = base ? 0.33 : 0.9 + 0.1 * gsl_rng_uniform(rng.get());
        const double sij = 0.5 * (si + sj);
        const double r = sij * (0.75 + (law.kRangeFactor - 0.75) * gsl_rng_uniform(rng.get()));
        const double phi = 2 * M_PI * gsl_rng_uniform(rng.get());
        const double dx = r * std::cos(phi), dy = r * std::sin(phi);
        const double dvx = gsl_ran_gaussian(rng.get(), 2.0), dvy = gsl_ran_gaussian(rng.get(), 2.0);
        const double wi = gsl_ran_gaussian(rng.get(), 5.0), wj = base ? 0.0 : gsl_ran_gaussian(rng.get(), 5.0);
        PairForce p;
        pair_force<WcaLaw, true, true>(law, c, dx, dy, r, si, sj, dvx, dvy, wi, wj, p);

        const double nx = dx / r, ny = dy / r, sx = -ny, sy = nx;
        const double ai = r * si / (si + sj), aj = r * sj / (si + sj);
        const double slip = dvx * sx + dvy * sy - ai * wi - aj * wj;   // physical, derived above
        double en;
        const double fr = law.magnitude(r, sij, en);
        const double fn_damp = -c.gamma_n * (dvx * nx + dvy * ny);
        // Decompose the engine's force.
        const double f_normal = p.fx * nx + p.fy * ny, f_tang = p.fx * sx + p.fy * sy;
        const double scale = std::abs(fr) + std::abs(fn_damp) + c.gamma_s * std::abs(slip) + 1.0;
        ASSERT_NEAR(f_normal, fr + fn_damp, 1e-12 * scale);
        ASSERT_NEAR(p.fdx * nx + p.fdy * ny, fn_damp, 1e-12 * scale);
        ASSERT_NEAR(p.fdx * sx + p.fdy * sy, f_tang, 1e-12 * scale) << "tangential force is all dissipative";
        // Friction: opposite to the physical slip, Coulomb-limited on the normal force f_r + f_n.
        ASSERT_LE(f_tang * slip, 1e-12 * scale * (std::abs(slip) + 1)) << "friction along the slip, trial " << trial;
        const double expect = std::min(c.mu * std::abs(fr + fn_damp), c.gamma_s * std::abs(slip));
        ASSERT_NEAR(std::abs(f_tang), expect, 1e-12 * scale);
        (expect < c.gamma_s * std::abs(slip) ? coulomb : viscous)++;
        // Torques from the contact-point lever arms (opposite sign to the force, see above).
        ASSERT_NEAR(p.tau_i, -ai * f_tang, 1e-12 * scale);
        if (!base) ASSERT_NEAR(p.tau_j, -aj * f_tang, 1e-12 * scale);
        // Power of damping + friction in the relative motion never positive.
        const double power = p.fdx * dvx + p.fdy * dvy + p.tau_i * wi + (base ? 0.0 : p.tau_j * wj);
        ASSERT_LE(power, 1e-12 * scale * scale) << "trial " << trial;
        ASSERT_NEAR(power, fn_damp * (dvx * nx + dvy * ny) + f_tang * slip, 1e-11 * scale * scale);
        // Angular momentum: r_ij x F + tau_i + tau_j = 0 (grain pairs).
        if (!base) ASSERT_NEAR(dx * p.fy - dy * p.fx + p.tau_i + p.tau_j, 0.0, 1e-12 * scale);
    }
    std::printf("pair power: 20000 random contacts, %d Coulomb-limited, %d viscous\n", coulomb, viscous);
    EXPECT_GT(coulomb, 1000);
    EXPECT_GT(viscous, 1000);
}

// Whole system, bulk periodic box with damping and friction: the dissipated energy never
// decreases and the total energy at sampled times never rises by more than the conservative
// integration error measured on the same state with gamma_n = gamma_s = 0 (conservative_run,
// max |E - E0|, times 2 for safety).  Also the ledger closes, E(t) - E(0) = -D(t) (no base),
// to O(dt^2): max |E - E0 + D| < 1e-3 D at dt = 0.005 (measured 4.9e-4) and falls 3x-5.5x
// when dt halves (measured 4.1).
struct DissipativeRun {
    double e0, e_end, d_end, worst_rise, worst_dd, worst_closure;
};
DissipativeRun dissipative_run(double dt, double eps) {
    const double a = 1.25;
    const int n_side = 16;
    Scene s = bulk_scene(n_side * a, n_side * a, n_side, 1);
    s.contact.gamma_n = 5.0;
    s.contact.gamma_s = 5.0;
    s.contact.mu = 0.5;
    s.soft.dt = dt;
    SoftEngine e(s);
    lattice_state(n_side, a, 0.05, 1.0, 3.0, 7).apply(e);
    const EnergyLedger l0 = e.energy();
    double e_min = l0.total(), d_prev = l0.dissipated, worst_rise = 0.0, worst_dd = 0.0, worst_closure = 0.0;
    const double t0 = e.time();
    for (int k = 1; k <= 200; ++k) {
        e.advance_to(t0 + 0.1 * k + 0.25 * dt);
        const EnergyLedger l = e.energy();
        worst_dd = std::min(worst_dd, l.dissipated - d_prev);
        worst_rise = std::max(worst_rise, l.total() - e_min);
        worst_closure = std::max(worst_closure, std::abs(l.total() - l0.total() + l.dissipated));
        EXPECT_GE(l.dissipated, d_prev) << "t = " << e.time();
        EXPECT_LE(l.total(), e_min + eps) << "t = " << e.time();
        EXPECT_EQ(l.work_base, 0.0);
        d_prev = l.dissipated;
        e_min = std::min(e_min, l.total());
    }
    const EnergyLedger l = e.energy();
    return {l0.total(), l.total(), l.dissipated, worst_rise, worst_dd, worst_closure};
}

TEST(SoftEnginePhysics, BulkDampingAndFrictionOnlyRemoveEnergy) {
    double prev = 0.0;
    for (double dt : {0.005, 0.0025}) {
        const ConservativeRun cons = conservative_run(dt, 20.0);
        const double eps = 2.0 * cons.max_rel_err * cons.e0;
        const DissipativeRun r = dissipative_run(dt, eps);
        std::printf("bulk dissipation dt = %.4f: E0 = %.4f, E(20) = %.4f, D = %.4f, min dD = %.2e, max rise = %.2e "
                    "(allowed %.2e), max |E - E0 + D| / D = %.2e\n", dt, r.e0, r.e_end, r.d_end, r.worst_dd,
                    r.worst_rise, eps, r.worst_closure / r.d_end);
        EXPECT_LT(r.e_end, 0.5 * r.e0);
        EXPECT_LT(r.worst_closure, 1e-3 * r.d_end);
        if (prev > 0) {
            EXPECT_GT(prev / r.worst_closure, 3.0);
            EXPECT_LT(prev / r.worst_closure, 5.5);
        }
        prev = r.worst_closure;
    }
}

// Gravity on, no drive (flat base, amplitude 0: the base is at rest and does no work): grains
// dropped on the base settle.  Conservative twin (gamma_n = gamma_s = 0) gives the integration
// error bound as above.
TEST(SoftEnginePhysics, SettlingUnderGravityOnlyLosesEnergy) {
    auto make = [](double gamma) {
        Scene s;
        s.gravity = 5.0;
        s.base.kind = "flat";
        s.drive.amplitude = 0.0;
        s.box.width = 20.0;
        s.box.height = 30.0;
        s.grains.columns = 20;
        s.grains.layers = 3;
        s.grains.initial_speed = 1.0;
        s.contact.gamma_n = gamma;
        s.contact.gamma_s = gamma;
        s.contact.mu = 0.5;
        return s;
    };
    double eps = 0.0;
    {
        SoftEngine c(make(0.0));
        const double e0 = c.energy().total();
        for (int k = 1; k <= 100; ++k) {
            c.advance_to(c.time() + 0.1);
            eps = std::max(eps, std::abs(c.energy().total() - e0));
        }
        eps *= 2.0;
    }
    SoftEngine e(make(5.0));
    const EnergyLedger l0 = e.energy();
    double e_min = l0.total(), d_prev = 0.0, worst_rise = 0.0;
    for (int k = 1; k <= 100; ++k) {
        e.advance_to(e.time() + 0.1);
        const EnergyLedger l = e.energy();
        EXPECT_GE(l.dissipated, d_prev) << "t = " << e.time();
        EXPECT_LE(l.total(), e_min + eps) << "t = " << e.time();
        EXPECT_NEAR(l.work_base, 0.0, 1e-12) << "a base at rest does no work";
        worst_rise = std::max(worst_rise, l.total() - e_min);
        d_prev = l.dissipated;
        e_min = std::min(e_min, l.total());
    }
    const EnergyLedger l = e.energy();
    std::printf("settling: E0 = %.3f, E(10) = %.3f, D = %.3f, closure |dE + D| = %.2e, max rise %.2e (allowed %.2e)\n",
                l0.total(), l.total(), l.dissipated, std::abs(l.total() - l0.total() + l.dissipated), worst_rise, eps);
    EXPECT_LT(std::abs(l.total() - l0.total() + l.dissipated), 1e-3 * l.dissipated);
}

// A grain sliding without spin on the flat base (gravity on, no drive): friction decelerates it
// and spins it up until the contact point stops slipping.  With w counter-clockwise, rolling in
// +x means w < 0 and v_x + a w = 0, a = r s_i / (s_i + s_b) the grain's lever arm to the contact
// (r the centre distance to the base disks, ~0.73 at rest under gravity, so a ~ 0.55).  The
// angular momentum about the contact point, I w - m a v_x, is conserved by the contact forces,
// so the rolling speed is v_0 / (1 + I / (m a^2)) = v_0 / (1 + s^2 / (8 a^2)), ~0.70 v_0 (0.67
// for a rigid disk, a = s/2).  This holds when slipping stops (t ~ 0.2 here; asserted to 5%: the
// grain rests on 2-3 base disks 0.165 apart whose contact normals are tilted, so I w - m a v_x
// is conserved only approximately).  Afterwards the grain keeps rolling (slip < 5% of v_x)
// but slows on the bumpy disk base (rolling resistance from the normal damping over the bumps
// and the side contacts, where rolling without slip is impossible); energy only ever drops.
TEST(SoftEnginePhysics, SlidingGrainSpinsUpToRolling) {
    Scene s;
    s.gravity = 5.0;
    s.base.kind = "flat";
    s.drive.amplitude = 0.0;
    s.box.width = 30.0;
    s.box.height = 10.0;
    s.grains.columns = 1;
    s.grains.layers = 1;
    SoftEngine e(s);
    // Settle a unit grain on the base first.
    e.set_state({5.0}, {0.8}, {0.0}, {0.0}, {0.0}, {1.0});
    e.advance_to(e.time() + 4.0);
    ASSERT_LT(std::abs(e.vy()[0]), 1e-3) << "grain did not settle";
    const double r_rest = e.y()[0];   // centre height above the base disk centres (base at y = 0)
    const double a = r_rest * 1.0 / (1.0 + s.base.disk_diameter);
    const double v0 = 1.0;
    e.set_state({}, {}, {v0}, {}, {0.0}, {});
    double e_prev = e.energy().total();
    const double eps = 1e-6;
    const double expected = v0 / (1.0 + 1.0 / (8.0 * a * a));
    double t_roll = -1.0;
    const double t_start = e.time();
    for (int k = 0; k < 200; ++k) {
        e.advance_to(e.time() + 0.01);
        const double et = e.energy().total();
        EXPECT_LE(et, e_prev + eps) << "t = " << e.time();
        e_prev = std::min(e_prev, et);
        const double vx = e.vx()[0], w = e.omega()[0], slip = vx + a * w;
        EXPECT_LE(w, 0.0) << "a grain sliding in +x is spun clockwise (w < 0, counter-clockwise positive)";
        if (t_roll < 0 && std::abs(slip) < 0.02 * vx) {
            t_roll = e.time() - t_start;
            std::printf("rolling: rest height %.4f, lever arm a = %.4f; slip < 2%% at t = %.2f: v_x = %.5f "
                        "(expected %.5f), w = %.5f\n", r_rest, a, t_roll, vx, expected, w);
            EXPECT_NEAR(vx / expected, 1.0, 0.05);
        }
        if (t_roll > 0) EXPECT_LT(std::abs(slip), 0.05 * vx) << "slipping again at t = " << e.time() - t_start;
    }
    std::printf("rolling: at t = 2, v_x = %.5f, w = %.5f, slip %.2e\n", e.vx()[0], e.omega()[0],
                e.vx()[0] + a * e.omega()[0]);
    EXPECT_GT(t_roll, 0.0) << "never stopped slipping";
    EXPECT_LT(t_roll, 0.5);
}

// Whole system, isolated oblique collisions with spin (no base, g = 0): kinetic + rotational
// energy after separation never exceeds that before, and the total angular momentum about the
// origin, sum m (x v_y - y v_x) + I w (w counter-clockwise), is conserved to rounding (the
// boxes are wide enough that the pair never crosses the periodic boundary).  The ledger
// E + D = E0 holds to the quadrature error of the conservative force over the kink at the cut:
// at most k (v dt)^2 / 8 per crossing (trapezoid rule on a kinked integrand, relative step
// v dt), two crossings, k = U''(cut) of the pair, v <= the relative speed; asserted with a
// factor 1.5 for the O(dt^3) remainder.
TEST(SoftEnginePhysics, ObliqueCollisionsWithSpinDissipateAndConserveAngularMomentum) {
    auto rng = make_rng(5);
    int trials = 0, sliding_loss = 0;
    for (int t = 0; t < 40; ++t) {
        Scene s = bulk_scene(40.0, 40.0, 2, 1);
        s.contact.gamma_n = 5.0;
        s.contact.gamma_s = 5.0;
        s.contact.mu = 0.5;
        SoftEngine e(s);
        const double di = 0.9 + 0.1 * gsl_rng_uniform(rng.get()), dj = 0.9 + 0.1 * gsl_rng_uniform(rng.get());
        const double b = 0.9 * 0.5 * (di + dj) * (2 * gsl_rng_uniform(rng.get()) - 1);   // impact parameter
        const double v = 0.5 + 2.0 * gsl_rng_uniform(rng.get());
        const double wi = gsl_ran_gaussian(rng.get(), 4.0), wj = gsl_ran_gaussian(rng.get(), 4.0);
        State st{{18.0, 22.0}, {20.0 - 0.5 * b, 20.0 + 0.5 * b}, {0.5 * v, -0.5 * v}, {0.0, 0.0}, {wi, wj}, {di, dj}};
        st.apply(e);
        const auto m = e.mass();
        auto measure = [&](double& energy, double& lz) {
            const auto x = e.x_unwrapped(), y = e.y(), vx = e.vx(), vy = e.vy(), w = e.omega(), d = e.diameter();
            energy = lz = 0.0;
            for (int i = 0; i < 2; ++i) {
                const double inertia = m[i] * d[i] * d[i] / 8.0;
                energy += 0.5 * m[i] * (vx[i] * vx[i] + vy[i] * vy[i]) + 0.5 * inertia * w[i] * w[i];
                lz += m[i] * (x[i] * vy[i] - y[i] * vx[i]) + inertia * w[i];
            }
        };
        double e0, l0, e1, l1;
        measure(e0, l0);
        e.advance_to(e.time() + 4.0 / v + 1.0);
        measure(e1, l1);
        const auto x = e.x_unwrapped(), y = e.y();
        ASSERT_GT(std::hypot(x[1] - x[0], y[1] - y[0]), WcaLaw{}.range(0.5 * (di + dj)));
        EXPECT_LE(e1, e0 * (1 + 1e-12)) << "trial " << t;
        EXPECT_NEAR(l1, l0, 1e-11 * (std::abs(l0) + 20 * v)) << "trial " << t << ": angular momentum";
        const double k = WcaLaw{}.stiffness(0.5 * (di + dj));
        EXPECT_NEAR(e.energy().total() + e.energy().dissipated, e0, 1.5 * k * std::pow(v * e.dt(), 2) / 4)
            << "ledger, trial " << t;
        ++trials;
        if (e1 < e0) ++sliding_loss;
    }
    EXPECT_EQ(sliding_loss, trials);
}

// ------------------------------------------------------------------------------------------
// (e) The energy ledger closes on the paper's scene.
// ------------------------------------------------------------------------------------------

// Default Scene (h = 4, s = 10, f = 0.5, dt = 0.005, 360 grains), 100 cycles: the closure
// |Delta E - (W_base - D)| / W_base over the whole run from construction and over cycles 5..99
// (after the initial fall onto the base); the per-cycle records sum to the engine's totals and
// the last record's K + U equals energy().
// The ledger closes to O(dt^2) (soft/soft_engine.hpp): the residual is the quadrature error of
// the conservative forces, dominated by the kink of the WCA force at the cut and the stiff
// grain-base contacts ((omega dt)^2 ~ 5e-3 for a 0.9 grain on a base disk).  Measured closure
// over cycles 5..24: 5.3e-3 (dt = 0.005), 1.3e-3 (0.0025), 3.3e-4 (0.00125), ratio 4.0 per
// halving.  So the target 1e-3 of the brief is reached only at dt = 0.00125; at the paper's
// dt the asserted bound is 1e-2 (2x the measured value), plus the O(dt^2) convergence:
// 3x-5.5x per halving and < 1e-3 at dt = 0.00125.
double paper_scene_closure(double dt, std::int64_t skip, std::int64_t cycles) {
    Scene s;
    s.soft.dt = dt;
    SoftEngine e(s);
    e.advance_cycles(skip);
    const EnergyLedger a = e.energy();
    e.advance_cycles(cycles);
    const EnergyLedger b = e.energy();
    const double w = b.work_base - a.work_base, d = b.dissipated - a.dissipated;
    const double walls = b.work_walls - a.work_walls;   // the lid's, if a grain reaches it
    return std::abs(b.total() - a.total() - (w + walls - d)) / w;
}

TEST(SoftEnginePhysics, EnergyLedgerConvergesSecondOrderOnPaperScene) {
    const double c1 = paper_scene_closure(0.005, 5, 20);
    const double c2 = paper_scene_closure(0.0025, 5, 20);
    const double c3 = paper_scene_closure(0.00125, 5, 20);
    std::printf("ledger closure, paper scene, cycles 5-24: dt = 0.005: %.3e, 0.0025: %.3e (ratio %.2f), "
                "0.00125: %.3e (ratio %.2f)\n", c1, c2, c1 / c2, c3, c2 / c3);
    EXPECT_LT(c1, 1e-2);
    EXPECT_GT(c1 / c2, 3.0);
    EXPECT_LT(c1 / c2, 5.5);
    EXPECT_GT(c2 / c3, 3.0);
    EXPECT_LT(c2 / c3, 5.5);
    EXPECT_LT(c3, 1e-3);
}

TEST(SoftEnginePhysics, EnergyLedgerClosesOnPaperScene) {
    const Scene s;
    SoftEngine e(s);
    ASSERT_DOUBLE_EQ(e.dt(), 0.005);
    const EnergyLedger start = e.energy();
    std::vector<sawflow::core::CycleRecord> recs = e.advance_cycles(5);
    const EnergyLedger after5 = e.energy();
    const auto more = e.advance_cycles(95);
    recs.insert(recs.end(), more.begin(), more.end());
    const EnergyLedger end = e.energy();
    ASSERT_EQ(recs.size(), 100u);

    const double w_all = end.work_base - start.work_base, d_all = end.dissipated - start.dissipated;
    const double de_all = end.total() - start.total();
    const double w_95 = end.work_base - after5.work_base, d_95 = end.dissipated - after5.dissipated;
    const double de_95 = end.total() - after5.total();
    const double lid_all = end.work_walls - start.work_walls, lid_95 = end.work_walls - after5.work_walls;
    const double closure_all = std::abs(de_all - (w_all + lid_all - d_all)) / w_all;
    const double closure_95 = std::abs(de_95 - (w_95 + lid_95 - d_95)) / w_95;

    double w_sum = 0.0, d_sum = 0.0, worst_cycle = 0.0;
    double prev_total = start.total();
    for (const auto& r : recs) {
        w_sum += r.energy.work_base;
        d_sum += r.energy.dissipated;
        const double c = std::abs(r.energy.total() - prev_total -
                                  (r.energy.work_base + r.energy.work_walls - r.energy.dissipated));
        worst_cycle = std::max(worst_cycle, c / r.energy.work_base);
        prev_total = r.energy.total();
    }
    std::printf("ledger (paper scene, 100 cycles): W = %.3f, D = %.3f, dE = %.4f, closure %.2e; cycles 5-99: "
                "W = %.3f, D = %.3f, dE = %.4f, closure %.2e; worst single cycle |dE - (W - D)| / W_c = %.2e\n",
                w_all, d_all, de_all, closure_all, w_95, d_95, de_95, closure_95, worst_cycle);
    EXPECT_GT(w_all, 0.0);
    EXPECT_LT(closure_all, 1e-2);
    EXPECT_LT(closure_95, 1e-2);
    EXPECT_LT(worst_cycle, 5e-2);
    EXPECT_NEAR(w_sum, w_all, 1e-10 * w_all);
    EXPECT_NEAR(d_sum, d_all, 1e-10 * d_all);
    EXPECT_EQ(recs.back().energy.total(), end.total());
    EXPECT_EQ(recs.back().energy.kinetic_translational, end.kinetic_translational);
    EXPECT_EQ(recs.back().energy.potential_elastic, end.potential_elastic);
    for (std::size_t c = 0; c < recs.size(); ++c) {
        EXPECT_EQ(recs[c].cycle, static_cast<std::int64_t>(c));
        EXPECT_NEAR(recs[c].time_end, e.period() * (0.75 + c + 1), 1e-9);
    }
}

// ------------------------------------------------------------------------------------------
// (f) Reproducibility and checkpoints.
// ------------------------------------------------------------------------------------------

Scene small_paper_scene() {
    Scene s;
    s.grains.layers = 2;   // 180 grains
    return s;
}

void expect_bitwise_equal(const SoftEngine& a, const SoftEngine& b) {
    auto same = [](const std::vector<double>& u, const std::vector<double>& v, const char* what) {
        ASSERT_EQ(u.size(), v.size()) << what;
        EXPECT_EQ(0, std::memcmp(u.data(), v.data(), u.size() * sizeof(double))) << what << " differ";
    };
    same(a.x(), b.x(), "x");
    same(a.y(), b.y(), "y");
    same(a.vx(), b.vx(), "vx");
    same(a.vy(), b.vy(), "vy");
    same(a.omega(), b.omega(), "omega");
    same(a.x_unwrapped(), b.x_unwrapped(), "x_unwrapped");
    const EnergyLedger la = a.energy(), lb = b.energy();
    EXPECT_EQ(la.total(), lb.total());
    EXPECT_EQ(la.work_base, lb.work_base);
    EXPECT_EQ(la.work_walls, lb.work_walls);
    EXPECT_EQ(la.dissipated, lb.dissipated);
    EXPECT_EQ(a.time(), b.time());
    EXPECT_EQ(a.step(), b.step());
    EXPECT_EQ(a.cycle(), b.cycle());
}

TEST(SoftEnginePhysics, SameSeedSameBitsAndCheckpointContinues) {
    const Scene s = small_paper_scene();
    SoftEngine a(s), b(s);
    const auto ra1 = a.advance_cycles(7);
    const sawflow::soft::SoftCheckpoint ck = a.checkpoint();
    const auto ra2 = a.advance_cycles(13);
    b.advance_cycles(20);
    expect_bitwise_equal(a, b);

    SoftEngine c(s);
    c.restore(ck);
    EXPECT_EQ(c.cycle(), 7);
    const auto rc2 = c.advance_cycles(13);
    expect_bitwise_equal(a, c);
    EXPECT_EQ(c.neighbour_rebuilds(), a.neighbour_rebuilds()) << "the count continues across a restore";
    ASSERT_EQ(rc2.size(), ra2.size());
    for (std::size_t k = 0; k < ra2.size(); ++k) {
        EXPECT_EQ(rc2[k].cycle, ra2[k].cycle);
        EXPECT_EQ(rc2[k].flow, ra2[k].flow);
        EXPECT_EQ(rc2[k].energy.work_base, ra2[k].energy.work_base);
        EXPECT_EQ(rc2[k].energy.work_walls, ra2[k].energy.work_walls);
        EXPECT_EQ(rc2[k].energy.dissipated, ra2[k].energy.dissipated);
        EXPECT_EQ(rc2[k].energy.total(), ra2[k].energy.total());
        EXPECT_EQ(rc2[k].stratum_count, ra2[k].stratum_count);
        EXPECT_EQ(rc2[k].stratum_displacement, ra2[k].stratum_displacement);
    }

    Scene other = s;
    other.grains.seed = 2;
    SoftEngine d(other);
    d.advance_cycles(1);
    SoftEngine a1(s);
    a1.advance_cycles(1);
    EXPECT_NE(d.x(), a1.x()) << "a different seed should give a different run";
}

// ------------------------------------------------------------------------------------------
// (g) Blow-ups and refused steps.
// ------------------------------------------------------------------------------------------

// A grain at speed 1000 (a step of 5 diameters at dt = 0.005) aimed straight at a grain at rest:
// the pair cannot be integrated, and the engine must say so, naming a grain and the cycle,
// rather than let the grains pass through each other.  Ten initial distances spread over one
// step length, so the test does not depend on where the sampled positions fall.
TEST(SoftEnginePhysics, RunawayGrainStopsWithMessage) {
    {
        // Faster than half a diameter per step (1000 at dt = 0.005: 5 diameters) set_state refuses.
        SoftEngine e(bulk_scene(100.0, 10.0, 2, 1));
        try {
            e.set_state({10.0, 12.0}, {5.0, 5.0}, {1000.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}, {1.0, 1.0});
            ADD_FAILURE() << "speed 1000 accepted";
        } catch (const std::invalid_argument& err) {
            EXPECT_NE(std::string(err.what()).find("set_state: grain 0 moves at speed 1000"), std::string::npos)
                << err.what();
        }
    }
    // Just below that bound (0.9 of half a diameter per step) the grain hits its partner far
    // faster than the contact holds: the run stops with a message, never passes through silently.
    int thrown = 0, silent = 0;
    for (int j = 0; j < 10; ++j) {
        Scene s = bulk_scene(100.0, 10.0, 2, 1);
        SoftEngine e(s);
        const double d0 = 2.0 + 5.0 * j / 10.0;
        const double v = 0.9 * 0.5 / e.dt();
        e.set_state({10.0, 10.0 + d0}, {5.0, 5.0}, {v, 0.0}, {0.0, 0.0}, {0.0, 0.0}, {1.0, 1.0});
        try {
            e.advance_to(e.time() + 20 * e.dt());   // 9 diameters: past the partner, no wrap-around
            ++silent;
            const auto vx = e.vx();
            ADD_FAILURE() << "no error for d0 = " << d0 << ": after 12 steps vx = (" << vx[0] << ", " << vx[1]
                          << "), x = (" << e.x_unwrapped()[0] << ", " << e.x_unwrapped()[1]
                          << "): the grain passed through its partner silently";
        } catch (const std::runtime_error& err) {
            ++thrown;
            const std::string msg = err.what();
            EXPECT_TRUE(msg.find("grain 0") != std::string::npos || msg.find("grain 1") != std::string::npos)
                << msg;
            EXPECT_NE(msg.find("cycle"), std::string::npos) << msg;
            if (thrown == 1) std::printf("runaway message (d0 = %.1f): %s\n", d0, msg.c_str());
        }
    }
    std::printf("runaway: %d of 10 placements stopped with an error, %d passed silently\n", thrown, silent);
}

bool contains_number(const std::string& msg, double value) {
    for (const char* f : {"%.6g", "%.5g", "%.4g", "%.3g", "%.2g"}) {
        char buf[64];
        std::snprintf(buf, sizeof buf, f, value);
        if (msg.find(buf) != std::string::npos) return true;
    }
    return false;
}

TEST(SoftEnginePhysics, TooLargeStepRefusedWithLimit) {
    Scene s;
    const double limit = SoftEngine::max_stable_dt(s);
    std::printf("max_stable_dt(paper scene) = %.6g\n", limit);
    EXPECT_GT(limit, 0.005) << "the paper's dt must be accepted";
    EXPECT_LT(limit, 0.05);
    // The smallest contact (0.9 grain on a 0.33 base disk, m_red = m) lasts ~0.23 at low speed
    // (reference_collision); a stable step must resolve it with several steps.
    const double tc = sawflow::core::reference_collision(WcaLaw{}, 0.5 * (0.9 + 0.33), 0.81, 5.0, 0.01).contact_time;
    EXPECT_LT(limit, tc / 5.0);
    s.soft.dt = 0.05;
    try {
        SoftEngine e(s);
        ADD_FAILURE() << "soft.dt = 0.05 accepted";
    } catch (const std::invalid_argument& err) {
        const std::string msg = err.what();
        std::printf("refusal: %s\n", msg.c_str());
        EXPECT_TRUE(contains_number(msg, limit)) << msg;
        EXPECT_NE(msg.find("soft.dt"), std::string::npos) << msg;
    }
    s.soft.dt = limit;
    EXPECT_NO_THROW(SoftEngine{s});
    s.soft.dt = 1.01 * limit;
    EXPECT_THROW(SoftEngine{s}, std::invalid_argument);
}

// ------------------------------------------------------------------------------------------
// (h) Top wall.
// ------------------------------------------------------------------------------------------

// A grain launched upward at 10 from y = 3 in a box of height 5 (it would rise to 13) is
// reflected by the top wall, counted, and never found above it.  The mirror image of the step's drift moves the
// grain down by at most |v_y| dt below where the wall reached it, so the energy changes at the
// hit by at most 2 m g |v_y| dt.
TEST(SoftEnginePhysics, TopWallReflectsAndCounts) {
    Scene s;
    s.base.kind = "flat";
    s.box.width = 10.0;
    s.box.height = 5.0;
    s.grains.columns = 1;
    s.grains.layers = 1;
    s.contact.gamma_n = 0.0;   // only the wall matters here; keep the flight conservative
    s.contact.gamma_s = 0.0;
    SoftEngine e(s);
    e.set_state({5.0}, {3.0}, {0.0}, {10.0}, {0.0}, {1.0});
    const double top = s.box.height - 0.5;
    double e_before = e.energy().total(), vy_before = 10.0, walls_before = 0.0;
    std::int64_t hits = 0;
    std::vector<sawflow::core::CycleRecord> recs;
    while (e.time() < 0.75 * e.period() + 0.3) {
        auto r = e.advance_to(e.time() + e.dt());
        recs.insert(recs.end(), r.begin(), r.end());
        ASSERT_LE(e.y()[0], top + 1e-12);
        if (e.top_wall_hits() > hits) {
            hits = e.top_wall_hits();
            EXPECT_LT(e.vy()[0], 0.0) << "reflected";
            const double de = e.energy().total() - e_before;
            EXPECT_LE(std::abs(de), 2.0 * 5.0 * std::abs(vy_before) * e.dt()) << "energy jump at the wall " << de;
            // The ledger books the jump as the walls' work: for a free grain (constant force) exactly.
            EXPECT_NE(e.energy().work_walls - walls_before, 0.0);
            EXPECT_NEAR(de, e.energy().work_walls - walls_before, 1e-12 * std::abs(e_before));
            std::printf("top wall hit at t = %.4f, v_y %.4f -> %.4f, dE = %.3e\n", e.time(), vy_before, e.vy()[0], de);
        }
        e_before = e.energy().total();
        walls_before = e.energy().work_walls;
        vy_before = e.vy()[0];
    }
    EXPECT_EQ(hits, 1);
    auto r = e.advance_cycles(1);
    recs.insert(recs.end(), r.begin(), r.end());
    std::int64_t rec_hits = 0;
    for (const auto& c : recs) rec_hits += c.top_wall_hits;
    EXPECT_EQ(rec_hits, e.top_wall_hits());
}

// A grain dropped onto the floor of a box without a base bounces on it, undamped.  Each
// reflection keeps |v| but moves the grain by up to 2 |v_y| dt against gravity: here the total
// energy steps by +0.075 at one bounce and back at the next.  The ledger books that as the
// walls' work, exactly for a free grain (its force is constant), so at every step the total
// energy differs from the start by work_walls to rounding.
TEST(SoftEnginePhysics, FloorBouncesAreBookedAsTheWallsWork) {
    Scene s;
    s.base.kind = "none";
    s.box.width = 10.0;
    s.box.height = 10.0;
    s.grains.columns = 1;
    s.grains.layers = 1;
    s.contact.gamma_n = 0.0;
    s.contact.gamma_s = 0.0;
    SoftEngine e(s);
    e.set_state({5.0}, {3.0}, {0.0}, {0.0}, {0.0}, {1.0});
    const double e0 = e.energy().total();
    double largest_walls = 0.0, worst = 0.0, walls_at_cycle_end = 0.0;
    std::vector<sawflow::core::CycleRecord> recs;
    for (int k = 0; k < 2000; ++k) {   // 10 time units: five bounces
        const auto r = e.advance_to(e.time() + e.dt());
        recs.insert(recs.end(), r.begin(), r.end());
        const EnergyLedger l = e.energy();
        if (!r.empty()) walls_at_cycle_end = l.work_walls;   // the step ended a cycle
        largest_walls = std::max(largest_walls, std::abs(l.work_walls));
        worst = std::max(worst, std::abs(l.total() - e0 - l.work_walls));
        ASSERT_GE(e.y()[0], 0.5 - 1e-12) << "below the floor at step " << k;
    }
    double walls = 0.0;
    for (const auto& r : recs) walls += r.energy.work_walls;
    std::printf("a grain bouncing on the floor: largest |work_walls| %.4f (E0 = %.4f), worst |E - E0 - work_walls| "
                "%.2e\n", largest_walls, e0, worst);
    EXPECT_GT(largest_walls, 1e-3 * e0) << "the reflections' energy steps are booked";
    EXPECT_LT(worst, 1e-12 * e0);
    EXPECT_EQ(e.energy().work_base, 0.0);
    EXPECT_EQ(e.energy().dissipated, 0.0);
    ASSERT_GE(recs.size(), 4u);
    EXPECT_NEAR(walls, walls_at_cycle_end, 1e-14 * e0) << "the records' walls' work adds up to the total";
}

// A two-layer bed on the floor of a box without a base: grains pressed by the layer above
// reflect at the floor nearly every few steps.  With the walls' work booked the ledger closes to
// its O(dt^2) quadrature error (it was O(dt), 0.29 of D, before); the walls' work itself, the
// reflections' error of the dynamics, shrinks like dt.
Scene floor_bed_scene() {
    Scene s;
    s.base.kind = "none";
    s.box.width = 20.0;
    s.grains.columns = 20;
    s.grains.layers = 2;
    return s;
}

EnergyLedger floor_bed_ledger_change(double dt, double* closure) {
    Scene s = floor_bed_scene();
    s.soft.dt = dt;
    SoftEngine e(s);
    const EnergyLedger a = e.energy();
    e.advance_cycles(4);
    const EnergyLedger b = e.energy();
    EnergyLedger d;
    d.work_base = b.work_base - a.work_base;
    d.work_walls = b.work_walls - a.work_walls;
    d.dissipated = b.dissipated - a.dissipated;
    *closure = std::abs(b.total() - a.total() - (d.work_base + d.work_walls - d.dissipated)) / d.dissipated;
    return d;
}

TEST(SoftEnginePhysics, FloorBedLedgerClosesSecondOrderWithTheWallsWork) {
    double c1 = 0.0, c2 = 0.0, c3 = 0.0;
    const EnergyLedger d1 = floor_bed_ledger_change(0.005, &c1), d2 = floor_bed_ledger_change(0.0025, &c2),
                       d3 = floor_bed_ledger_change(0.00125, &c3);
    std::printf("floor bed, 4 cycles: closure / D = %.2e, %.2e, %.2e at dt = 0.005, 0.0025, 0.00125 (ratios %.2f, "
                "%.2f); work_walls / D = %.3f, %.3f, %.3f\n", c1, c2, c3, c1 / c2, c2 / c3,
                d1.work_walls / d1.dissipated, d2.work_walls / d2.dissipated, d3.work_walls / d3.dissipated);
    EXPECT_EQ(d1.work_base, 0.0) << "no base";
    EXPECT_LT(c1, 2e-3);
    EXPECT_GT(c1 / c2, 2.5);
    EXPECT_GT(c2 / c3, 2.5);
    EXPECT_LT(std::abs(d2.work_walls), 0.6 * std::abs(d1.work_walls));
    EXPECT_LT(std::abs(d3.work_walls), 0.6 * std::abs(d2.work_walls));
}

// A checkpoint in the middle of the floor bed's reflections continues bit for bit, the walls'
// work included (the checkpoint carries the damping part of fy that the next drift reads).
TEST(SoftEnginePhysics, FloorBedCheckpointContinuesTheWallsWork) {
    const Scene s = floor_bed_scene();
    SoftEngine a(s);
    a.advance_cycles(2);
    const sawflow::soft::SoftCheckpoint ck = a.checkpoint();
    const auto ra = a.advance_cycles(3);
    SoftEngine c(s);
    c.restore(ck);
    const auto rc = c.advance_cycles(3);
    ASSERT_EQ(rc.size(), ra.size());
    for (std::size_t k = 0; k < ra.size(); ++k) {
        EXPECT_NE(ra[k].energy.work_walls, 0.0);
        EXPECT_EQ(rc[k].energy.work_walls, ra[k].energy.work_walls) << "cycle " << k;
        EXPECT_EQ(rc[k].energy.dissipated, ra[k].energy.dissipated) << "cycle " << k;
    }
    expect_bitwise_equal(a, c);
}

}  // namespace
