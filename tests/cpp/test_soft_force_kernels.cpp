// The specialised force kernels (soft/pair_forces.hpp) against the general one.  A scene pays
// only for the physics it uses: without friction (mu = 0 or gamma_s = 0) the kernel has no
// tangential force, torque or spin; without normal damping (gamma_n = 0) no damping term; with
// one diameter (a monodisperse layer) no per-pair diameters.  Each specialisation removes only
// arithmetic whose result is an exact zero, or gathers of equal values, so on the same state
// its forces, dissipative parts, energy and base records equal the general kernel's exactly
// (compared with ==, which takes +0 and -0 as equal: an exact zero added to a sum or not leaves
// the sum's value unchanged).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "core/drive.hpp"
#include "core/scene.hpp"
#include "soft/frozen_evaluation.hpp"
#include "soft/pair_forces.hpp"
#include "soft/soft_engine.hpp"

namespace {

using sawflow::core::ContactLawKind;
using sawflow::core::Scene;
using namespace sawflow::soft;

// A paper scene (h = 4, s = 10, f = 0.5) run for two cycles, so that its grains touch each other
// and the base: the state every kernel is evaluated on.
struct FrozenState {
    Scene scene;
    std::vector<double> x, y, vx, vy, w, sigma;
    double base_y = 0.0, base_v = 0.0;
};

FrozenState frozen_state(const std::string& repulsion, double diameter_min) {
    FrozenState f;
    f.scene.grains.layers = 4;
    f.scene.base.teeth = 10;
    f.scene.drive.frequency = 0.5;
    f.scene.grains.diameter_min = diameter_min;
    f.scene.contact.repulsion = repulsion;
    SoftEngine e(f.scene);
    e.advance_cycles(2);
    e.advance_to(e.time() + 0.3 * e.period());   // mid-cycle: the base is moving
    f.x = e.x();
    f.y = e.y();
    f.vx = e.vx();
    f.vy = e.vy();
    f.w = e.omega();
    f.sigma = e.diameter();
    const sawflow::core::DriveMotion drive(f.scene.drive);
    f.base_y = drive.position(e.time());
    f.base_v = drive.velocity(e.time());
    return f;
}

struct KernelOutput {
    std::vector<double> fx, fy, fdx, fdy, torque, fgtx, fgty;
    std::vector<BaseContactDissipation> base;
    double potential = 0.0, base_fy = 0.0, base_fdy = 0.0, base_fty = 0.0;
    std::size_t contacts_listed = 0;   // grain-grain pairs in the neighbour list
};

// One force evaluation of the frozen state by the kernel with the given flags; gamma_n, gamma_s
// and mu as given (the scene's otherwise).
KernelOutput evaluate(const FrozenState& f, bool damping, bool tangential, bool uniform, double gamma_n,
                      double gamma_s, double mu) {
    FrozenEvaluation e(f.scene, {f.x, f.y, f.vx, f.vy, f.w, f.sigma}, f.base_y, f.base_v);
    ForceContext& c = e.context;
    c.gamma_n = gamma_n;   // the flags' variants: these three as given
    c.gamma_s = gamma_s;
    c.mu = mu;
    select_force_kernel(e.contact().law, damping, tangential, uniform)(c);
    KernelOutput out;
    out.fx = e.fx;
    out.fy = e.fy;
    out.fdx = e.fdx;
    out.fdy = e.fdy;
    out.torque = e.torque;
    out.fgtx = e.fgtx;
    out.fgty = e.fgty;
    const std::vector<BaseContactDissipation>& records = e.records;
    out.base.assign(records.begin(), records.begin() + static_cast<std::ptrdiff_t>(c.base_dissipation_count));
    out.potential = c.potential_elastic;
    out.base_fy = c.base_force_y;
    out.base_fdy = c.base_dissipative_y;
    out.base_fty = c.base_tangential_y;
    out.contacts_listed = e.neighbours().partners().size();
    return out;
}

// Exact equality of everything but the torques and the grain-grain tangential forces (which a
// kernel without friction does not write: checked to be zero by the callers).
void expect_same_forces(const KernelOutput& a, const KernelOutput& b) {
    ASSERT_EQ(a.fx.size(), b.fx.size());
    for (std::size_t i = 0; i < a.fx.size(); ++i) {
        EXPECT_EQ(a.fx[i], b.fx[i]) << "fx of grain " << i;
        EXPECT_EQ(a.fy[i], b.fy[i]) << "fy of grain " << i;
        EXPECT_EQ(a.fdx[i], b.fdx[i]) << "fdx of grain " << i;
        EXPECT_EQ(a.fdy[i], b.fdy[i]) << "fdy of grain " << i;
    }
    EXPECT_EQ(a.potential, b.potential);
    EXPECT_EQ(a.base_fy, b.base_fy);
    EXPECT_EQ(a.base_fdy, b.base_fdy);
    EXPECT_EQ(a.base_fty, b.base_fty);
    ASSERT_EQ(a.base.size(), b.base.size());
    for (std::size_t k = 0; k < a.base.size(); ++k) {
        EXPECT_EQ(a.base[k].grain, b.base[k].grain);
        EXPECT_EQ(a.base[k].nx, b.base[k].nx);
        EXPECT_EQ(a.base[k].ny, b.base[k].ny);
        EXPECT_EQ(a.base[k].tx, b.base[k].tx);
        EXPECT_EQ(a.base[k].ty, b.base[k].ty);
        EXPECT_EQ(a.base[k].torque, b.base[k].torque);
    }
}

void expect_all_zero(const std::vector<double>& v, const char* what) {
    for (std::size_t i = 0; i < v.size(); ++i) EXPECT_EQ(v[i], 0.0) << what << " of grain " << i;
}

class ForceKernels : public ::testing::TestWithParam<std::string> {};

TEST_P(ForceKernels, StateHasGrainAndBaseContacts) {
    // The comparisons below are not vacuous: the state has forces of both kinds.
    const FrozenState f = frozen_state(GetParam(), 0.9);
    const KernelOutput out = evaluate(f, true, true, false, 5.0, 5.0, 0.5);
    EXPECT_GT(out.base.size(), 20u);
    EXPECT_GT(out.potential, 0.0);
    const auto nonzero = std::count_if(out.torque.begin(), out.torque.end(), [](double t) { return t != 0.0; });
    EXPECT_GT(nonzero, static_cast<long>(f.x.size() / 10));
}

TEST_P(ForceKernels, WithoutFrictionTheKernelWithoutTorqueGivesTheSameForces) {
    const FrozenState f = frozen_state(GetParam(), 0.9);
    // mu = 0 and gamma_s = 0 each switch the tangential force off (SoftEngine: tangential =
    // gamma_s > 0 && mu > 0).
    for (const auto& [gamma_s, mu] : {std::pair{5.0, 0.0}, std::pair{0.0, 0.5}}) {
        const KernelOutput general = evaluate(f, true, true, false, 5.0, gamma_s, mu);
        const KernelOutput reduced = evaluate(f, true, false, false, 5.0, gamma_s, mu);
        expect_same_forces(general, reduced);
        expect_all_zero(general.torque, "torque");
        expect_all_zero(general.fgtx, "fgtx");
        expect_all_zero(general.fgty, "fgty");
        expect_all_zero(reduced.torque, "torque");
    }
}

TEST_P(ForceKernels, WithoutNormalDampingTheKernelWithoutItGivesTheSameForces) {
    const FrozenState f = frozen_state(GetParam(), 0.9);
    for (const bool tangential : {false, true}) {
        const KernelOutput general = evaluate(f, true, tangential, false, 0.0, 5.0, 0.5);
        const KernelOutput reduced = evaluate(f, false, tangential, false, 0.0, 5.0, 0.5);
        expect_same_forces(general, reduced);
        for (std::size_t i = 0; i < f.x.size(); ++i) ASSERT_EQ(general.torque[i], reduced.torque[i]);
    }
}

TEST_P(ForceKernels, AMonodisperseLayerGetsTheGeneralKernelsForcesFromTheUniformOne) {
    const FrozenState f = frozen_state(GetParam(), 1.0);
    ASSERT_TRUE(std::all_of(f.sigma.begin(), f.sigma.end(), [&](double d) { return d == f.sigma[0]; }));
    for (const bool damping : {false, true})
        for (const bool tangential : {false, true}) {
            const KernelOutput general = evaluate(f, damping, tangential, false, 5.0, 5.0, 0.5);
            const KernelOutput uniform = evaluate(f, damping, tangential, true, 5.0, 5.0, 0.5);
            expect_same_forces(general, uniform);
            for (std::size_t i = 0; i < f.x.size(); ++i) {
                ASSERT_EQ(std::memcmp(&general.torque[i], &uniform.torque[i], sizeof(double)), 0) << i;
                ASSERT_EQ(std::memcmp(&general.fx[i], &uniform.fx[i], sizeof(double)), 0) << i;   // bit for bit
            }
        }
}

INSTANTIATE_TEST_SUITE_P(Laws, ForceKernels, ::testing::Values("wca", "linear"));

// The engine picks the uniform kernel for a monodisperse layer and the general one once
// set_state gives it two diameters: an engine built monodisperse and one built polydisperse,
// given the same two-diameter state, run on bit for bit alike (with the uniform kernel kept, the
// first would treat every grain as of the first grain's diameter).
TEST(ForceKernels, EngineSwitchesKernelWhenSetStateChangesTheDiameters) {
    Scene s = sawflow::test::bulk_box(12.0, 12.0, 10, 8);
    s.grains.diameter_min = 1.0;
    s.grains.initial_speed = 1.0;
    SoftEngine mono(s);
    mono.advance_cycles(1);
    std::vector<double> d = mono.diameter();
    for (std::size_t i = 0; i < d.size(); i += 2) d[i] = 0.95;
    Scene p = s;
    p.grains.diameter_min = 0.9;
    SoftEngine poly(p);
    for (SoftEngine* e : {&mono, &poly}) e->set_state(mono.x(), mono.y(), mono.vx(), mono.vy(), mono.omega(), d);
    ASSERT_EQ(mono.dt(), poly.dt());
    mono.advance_cycles(1);
    poly.advance_cycles(1);
    ASSERT_EQ(mono.x(), poly.x());
    ASSERT_EQ(mono.y(), poly.y());
    ASSERT_EQ(mono.vx(), poly.vx());
    ASSERT_EQ(mono.omega(), poly.omega());
    // And the diameters matter: the same state with every diameter 1 goes elsewhere.
    SoftEngine ones(p);
    ones.set_state(poly.x(), poly.y(), poly.vx(), poly.vy(), poly.omega(), std::vector<double>(d.size(), 1.0));
    poly.advance_cycles(1);
    ones.advance_cycles(1);
    EXPECT_NE(poly.x(), ones.x());
}

}  // namespace
