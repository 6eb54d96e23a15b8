// SoftEngine::set_state guards.
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "core/scene.hpp"
#include "soft/soft_engine.hpp"

namespace {

// The contact search is sized for grains.diameter_max: a larger grain given through set_state
// would miss contacts, so it is refused with a message naming the limit.
TEST(SoftEngineSetState, RefusesGrainsLargerThanTheSceneAllows) {
    sawflow::core::Scene s;
    s.grains.layers = 1;
    sawflow::soft::SoftEngine e(s);
    try {
        e.set_state({10.0, 12.0}, {6.0, 6.0}, {0.0, 0.0}, {0.0, 0.0}, {}, {1.0, 1.5});
        FAIL() << "a diameter of 1.5 with grains.diameter_max = 1 was accepted";
    } catch (const std::invalid_argument& err) {
        EXPECT_NE(std::string(err.what()).find("grains.diameter_max"), std::string::npos) << err.what();
    }
    EXPECT_EQ(e.size(), 90u);   // nothing changed
}

}  // namespace
