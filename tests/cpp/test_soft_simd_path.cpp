// The soft engine's two copies of its hot loops (soft/simd_path.hpp), the portable one and the
// AVX-512 one, give the same bits: every force kernel on one state, and whole trajectories
// (drift, kick, forces, ledger) on scenes that take every drift variant.  On a CPU or build
// without AVX-512 the comparisons are skipped (the portable path is then the only one).
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "core/base_geometry.hpp"
#include "core/contact_laws.hpp"
#include "core/drive.hpp"
#include "core/scene.hpp"
#include "soft/base_bins.hpp"
#include "soft/frozen_evaluation.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/pair_forces.hpp"
#include "soft/soft_engine.hpp"

namespace {

using sawflow::core::Scene;
using namespace sawflow::soft;

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

TEST(SimdPath, PortableIsAlwaysAvailableAndTheNativePathToo) {
    EXPECT_TRUE(simd_path_available(SimdPath::portable));
    EXPECT_TRUE(simd_path_available(native_simd_path()));
    EXPECT_STREQ(simd_path_name(SimdPath::portable), "portable");
    EXPECT_STREQ(simd_path_name(SimdPath::avx512), "avx512");
    Scene s;
    s.grains.layers = 1;
    s.base.teeth = 10;
    SoftEngine e(s);
    EXPECT_EQ(e.simd_path(), native_simd_path());
    e.set_simd_path(SimdPath::portable);
    EXPECT_EQ(e.simd_path(), SimdPath::portable);
    if (!simd_path_available(SimdPath::avx512)) {
        EXPECT_THROW(e.set_simd_path(SimdPath::avx512), std::invalid_argument);
        EXPECT_THROW(select_force_kernel(sawflow::core::ContactLawKind::wca, true, true, false, SimdPath::avx512),
                     std::invalid_argument);
    }
}

struct Outputs {
    std::vector<double> fx, fy, fdx, fdy, torque, fgtx, fgty, base;
    double potential = 0.0, base_fy = 0.0, base_fdy = 0.0, base_fty = 0.0, overlap_ratio = 0.0;
    std::int64_t overlap_i = -1, overlap_j = 0;
};

// One evaluation of a paper-scene state (h = 4, s = 10, mid-cycle: grain and base contacts) by
// the kernel with these flags from the given path.
Outputs evaluate(const std::string& repulsion, double diameter_min, bool damping, bool tangential, bool uniform,
                 SimdPath path, bool deep_overlaps = false) {
    Scene s;
    s.grains.layers = 4;
    s.base.teeth = 10;
    s.drive.frequency = 0.5;
    s.grains.diameter_min = diameter_min;
    s.contact.repulsion = repulsion;
    SoftEngine e(s);
    e.set_simd_path(SimdPath::portable);
    e.advance_cycles(2);
    e.advance_to(e.time() + 0.3 * e.period());
    std::vector<double> x = e.x(), y = e.y();
    const std::vector<double> vx = e.vx(), vy = e.vy(), w = e.omega(), sigma = e.diameter();
    if (deep_overlaps)   // grains 41 and 77 moved onto 40 and 76, deeper than the laws hold
        for (const std::size_t k : {41u, 77u}) {
            x[k] = x[k - 1] + 0.3;
            y[k] = y[k - 1] + 0.1 * static_cast<double>(k % 3);
        }
    const sawflow::core::DriveMotion drive(s.drive);
    FrozenEvaluation f(s, {x, y, vx, vy, w, sigma}, drive.position(e.time()), drive.velocity(e.time()));
    const ForceContext& c = f.context;
    select_force_kernel(f.contact().law, damping, tangential, uniform, path)(f.context);
    Outputs out;
    out.fx = f.fx;
    out.fy = f.fy;
    out.fdx = f.fdx;
    out.fdy = f.fdy;
    out.torque = f.torque;
    out.fgtx = f.fgtx;
    out.fgty = f.fgty;
    const std::vector<BaseContactDissipation>& records = f.records;
    for (std::size_t k = 0; k < c.base_dissipation_count; ++k) {
        const BaseContactDissipation& b = records[k];
        out.base.insert(out.base.end(), {static_cast<double>(b.grain), b.nx, b.ny, b.tx, b.ty, b.torque});
    }
    out.potential = c.potential_elastic;
    out.base_fy = c.base_force_y;
    out.base_fdy = c.base_dissipative_y;
    out.base_fty = c.base_tangential_y;
    out.overlap_ratio = c.overlap_ratio;
    out.overlap_i = c.overlap_i;
    out.overlap_j = c.overlap_j;
    return out;
}

class SimdKernels : public ::testing::TestWithParam<std::string> {};

TEST_P(SimdKernels, EveryKernelGivesThePortableBits) {
    if (!simd_path_available(SimdPath::avx512)) GTEST_SKIP() << "no AVX-512 path in this build or on this CPU";
    for (const bool uniform : {false, true})
        for (const bool damping : {false, true})
            for (const bool tangential : {false, true}) {
                const double dmin = uniform ? 1.0 : 0.9;
                const Outputs a = evaluate(GetParam(), dmin, damping, tangential, uniform, SimdPath::portable);
                const Outputs b = evaluate(GetParam(), dmin, damping, tangential, uniform, SimdPath::avx512);
                SCOPED_TRACE("uniform " + std::to_string(uniform) + " damping " + std::to_string(damping) +
                             " tangential " + std::to_string(tangential));
                ASSERT_GT(a.base.size(), 20u);   // the state has base contacts
                ASSERT_GT(a.potential, 0.0);     // and grain contacts
                EXPECT_TRUE(same_bits(a.fx, b.fx));
                EXPECT_TRUE(same_bits(a.fy, b.fy));
                EXPECT_TRUE(same_bits(a.fdx, b.fdx));
                EXPECT_TRUE(same_bits(a.fdy, b.fdy));
                EXPECT_TRUE(same_bits(a.torque, b.torque));
                EXPECT_TRUE(same_bits(a.fgtx, b.fgtx));
                EXPECT_TRUE(same_bits(a.fgty, b.fgty));
                EXPECT_TRUE(same_bits(a.base, b.base));
                EXPECT_TRUE(same_bits(a.potential, b.potential));
                EXPECT_TRUE(same_bits(a.base_fy, b.base_fy));
                EXPECT_TRUE(same_bits(a.base_fdy, b.base_fdy));
                EXPECT_TRUE(same_bits(a.base_fty, b.base_fty));
                EXPECT_TRUE(same_bits(a.overlap_ratio, b.overlap_ratio));
            }
}

// The deepest overlap beyond the law's limit (what the engine's blow-up report names) is the
// same contact with the same ratio on both paths.
TEST_P(SimdKernels, TheDeepestOverlapIsTheSame) {
    if (!simd_path_available(SimdPath::avx512)) GTEST_SKIP() << "no AVX-512 path in this build or on this CPU";
    for (const bool uniform : {false, true}) {
        const double dmin = uniform ? 1.0 : 0.9;
        const Outputs a = evaluate(GetParam(), dmin, true, true, uniform, SimdPath::portable, true);
        const Outputs b = evaluate(GetParam(), dmin, true, true, uniform, SimdPath::avx512, true);
        EXPECT_GE(a.overlap_i, 0);   // found
        EXPECT_EQ(a.overlap_i, b.overlap_i);
        EXPECT_EQ(a.overlap_j, b.overlap_j);
        EXPECT_TRUE(same_bits(a.overlap_ratio, b.overlap_ratio));
        EXPECT_TRUE(same_bits(a.fx, b.fx));
        const Outputs none = evaluate(GetParam(), dmin, true, true, uniform, SimdPath::avx512, false);
        EXPECT_EQ(none.overlap_i, -1);
    }
}

INSTANTIATE_TEST_SUITE_P(Laws, SimdKernels, ::testing::Values("wca", "linear"));

// The neighbour list's pair search on both paths: the same rows, partners and owners, on grids
// that take the half stencil and the full one (a periodic box two cells high), periodic in y
// and not.
TEST(SimdPath, NeighbourListsAreTheSame) {
    if (!simd_path_available(SimdPath::avx512)) GTEST_SKIP() << "no AVX-512 path in this build or on this CPU";
    struct Box {
        double width, height;
        bool periodic_y;
        int grains;
    };
    std::mt19937_64 rng(7);
    for (const Box& box : {Box{30.0, 12.0, false, 300}, Box{30.0, 12.0, true, 300}, Box{12.0, 4.5, true, 40},
                           Box{5.0, 20.0, false, 60}}) {
        std::uniform_real_distribution<double> ux(0.0, box.width), uy(0.0, box.height);
        std::vector<double> x(box.grains), y(box.grains);
        for (int i = 0; i < box.grains; ++i) {
            x[i] = ux(rng);
            y[i] = uy(rng);
        }
        NeighbourList a(box.width, box.height, box.periodic_y, 1.72), b(box.width, box.height, box.periodic_y, 1.72);
        a.set_simd_path(SimdPath::portable);
        b.set_simd_path(SimdPath::avx512);
        a.build(x, y);
        b.build(x, y);
        ASSERT_GT(a.partners().size(), static_cast<std::size_t>(box.grains));   // not vacuous
        EXPECT_EQ(a.start(), b.start());
        EXPECT_EQ(a.partners(), b.partners());
        EXPECT_EQ(a.owners(), b.owners());
    }
}

// A sawtooth layer, the same on a floor without base (bottom and top walls), and with the linear law.
std::vector<Scene> walled_scenes() {
    Scene saw;
    saw.grains.layers = 4;
    saw.base.teeth = 10;
    saw.drive.frequency = 0.5;
    Scene floor = saw;
    floor.base.kind = "none";
    Scene linear = saw;
    linear.contact.repulsion = "linear";
    return {saw, floor, linear};
}

// Whole trajectories: walled_scenes, a periodic box and a frictionless layer, each run on both
// paths from the same start.
TEST(SimdPath, TrajectoriesAreTheSameBitForBit) {
    if (!simd_path_available(SimdPath::avx512)) GTEST_SKIP() << "no AVX-512 path in this build or on this CPU";
    std::vector<Scene> scenes = walled_scenes();
    Scene bulk = sawflow::test::bulk_box(12.0, 12.0, 10, 8);
    bulk.grains.initial_speed = 1.0;
    Scene frictionless = scenes[0];
    frictionless.contact.mu = 0.0;
    scenes.push_back(bulk);
    scenes.push_back(frictionless);
    for (const Scene* s = scenes.data(); s != scenes.data() + scenes.size(); ++s) {
        SoftEngine a(*s), b(*s);
        a.set_simd_path(SimdPath::portable);
        b.set_simd_path(SimdPath::avx512);
        const auto ra = a.advance_cycles(2), rb = b.advance_cycles(2);
        ASSERT_EQ(ra.size(), rb.size());
        EXPECT_TRUE(same_bits(a.x(), b.x()));
        EXPECT_TRUE(same_bits(a.y(), b.y()));
        EXPECT_TRUE(same_bits(a.vx(), b.vx()));
        EXPECT_TRUE(same_bits(a.vy(), b.vy()));
        EXPECT_TRUE(same_bits(a.omega(), b.omega()));
        EXPECT_TRUE(same_bits(a.x_unwrapped(), b.x_unwrapped()));
        for (std::size_t k = 0; k < ra.size(); ++k) {
            EXPECT_TRUE(same_bits(ra[k].flow, rb[k].flow));
            EXPECT_TRUE(same_bits(ra[k].energy.work_base, rb[k].energy.work_base));
            EXPECT_TRUE(same_bits(ra[k].energy.work_walls, rb[k].energy.work_walls));
            EXPECT_TRUE(same_bits(ra[k].energy.dissipated, rb[k].energy.dissipated));
            EXPECT_TRUE(same_bits(ra[k].energy.potential_elastic, rb[k].energy.potential_elastic));
        }
        EXPECT_EQ(a.top_wall_hits(), b.top_wall_hits());
        EXPECT_EQ(a.neighbour_rebuilds(), b.neighbour_rebuilds());
    }
}

// The thread team's loops (soft/team_loops.inc) on both paths: two threads on each, against one
// thread on the AVX-512 path, from the same start (threads on these small scenes too).
TEST(SimdPath, TeamTrajectoriesAreTheSameBitForBit) {
    if (!simd_path_available(SimdPath::avx512)) GTEST_SKIP() << "no AVX-512 path in this build or on this CPU";
    const std::vector<Scene> scenes = walled_scenes();
    for (const Scene* s = scenes.data(); s != scenes.data() + scenes.size(); ++s) {
        SoftEngine portable(*s, 2), vector(*s, 2), serial(*s, 1);
        portable.set_simd_path(SimdPath::portable);
        vector.set_simd_path(SimdPath::avx512);
        serial.set_simd_path(SimdPath::avx512);
        for (SoftEngine* e : {&portable, &vector}) e->set_grains_per_thread(1);
        const auto ra = portable.advance_cycles(2), rb = vector.advance_cycles(2), rc = serial.advance_cycles(2);
        ASSERT_EQ(ra.size(), rb.size());
        ASSERT_EQ(ra.size(), rc.size());
        for (const SoftEngine* e : {&vector, &serial}) {
            EXPECT_TRUE(same_bits(portable.x(), e->x()));
            EXPECT_TRUE(same_bits(portable.y(), e->y()));
            EXPECT_TRUE(same_bits(portable.vx(), e->vx()));
            EXPECT_TRUE(same_bits(portable.vy(), e->vy()));
            EXPECT_TRUE(same_bits(portable.omega(), e->omega()));
        }
        for (std::size_t k = 0; k < ra.size(); ++k)
            for (const auto* r : {&rb, &rc}) {
                EXPECT_TRUE(same_bits(ra[k].energy.work_base, (*r)[k].energy.work_base));
                EXPECT_TRUE(same_bits(ra[k].energy.work_walls, (*r)[k].energy.work_walls));
                EXPECT_TRUE(same_bits(ra[k].energy.dissipated, (*r)[k].energy.dissipated));
            }
    }
}

}  // namespace
