// One force evaluation of a given state outside the engine, for the kernel tests and the bench:
// the neighbour list, the base bins and the output arrays that the engine would own, and a
// ForceContext wired to them the way the engine wires its own (soft_engine.cpp, context_at).
#pragma once

#include <algorithm>
#include <utility>
#include <vector>

#include "core/base_geometry.hpp"
#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "soft/base_bins.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/pair_forces.hpp"

namespace sawflow::soft {

struct GrainState {
    std::vector<double> x, y, vx, vy, w, sigma;
};

class FrozenEvaluation {
public:
    // The state's neighbour list and the scene's base bins (none when with_base is false), the
    // base at height base_y moving at base_v; outputs zeroed.
    FrozenEvaluation(const core::Scene& scene, GrainState state, double base_y, double base_v, bool with_base = true)
        : contact_(core::scaled_contact(scene.contact)),
          state_(std::move(state)),
          nlist_(scene.box.width, scene.box.height, false, range_factor() * scene.grains.diameter_max + scene.soft.skin),
          bins_(core::build_base_geometry(scene.base, scene.box.width), scene.box.width,
                range_factor() * 0.5 * (scene.grains.diameter_max + scene.base.disk_diameter)) {
        nlist_.build(state_.x, state_.y);
        const std::size_t n = state_.x.size();
        for (auto* v : outputs()) v->assign(n, 0.0);
        ForceContext& c = context;
        c.n = n;
        c.x = state_.x.data();
        c.y = state_.y.data();
        c.vx = state_.vx.data();
        c.vy = state_.vy.data();
        c.w = state_.w.data();
        c.sigma = state_.sigma.data();
        c.sigma_uniform = state_.sigma.empty() ? 0.0 : state_.sigma[0];
        c.set_neighbours(nlist_);
        c.width = scene.box.width;
        c.height = scene.box.height;
        c.base = with_base ? &bins_ : nullptr;
        c.base_y = base_y;
        c.base_v = base_v;
        c.base_sigma = scene.base.disk_diameter;
        c.set_contact(contact_);
        c.set_outputs(fx.data(), fy.data(), fdx.data(), fdy.data(), torque.data(), fgtx.data(), fgty.data());
        c.base_dissipation = &records;
    }
    // The context points into this object.
    FrozenEvaluation(const FrozenEvaluation&) = delete;
    FrozenEvaluation& operator=(const FrozenEvaluation&) = delete;

    // Outputs zeroed and the base records emptied, as the engine's loops leave them for the next
    // evaluation.
    void reset() {
        for (auto* v : outputs()) std::fill(v->begin(), v->end(), 0.0);
        context.base_dissipation_count = 0;
    }

    const core::ScaledContact& contact() const { return contact_; }
    const NeighbourList& neighbours() const { return nlist_; }

    std::vector<double> fx, fy, fdx, fdy, torque, fgtx, fgty;
    std::vector<BaseContactDissipation> records;   // the first context.base_dissipation_count
    ForceContext context;

private:
    double range_factor() const {
        return core::visit_contact_law(contact_, [](const auto& law) { return law.range(1.0); });
    }
    std::vector<std::vector<double>*> outputs() { return {&fx, &fy, &fdx, &fdy, &torque, &fgtx, &fgty}; }

    core::ScaledContact contact_;
    GrainState state_;
    NeighbourList nlist_;
    BaseBins bins_;
};

}  // namespace sawflow::soft
