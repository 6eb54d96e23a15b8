// Repulsive contact laws of the soft engine: small stateless evaluators (HOOMD's Evaluator
// pattern).  The pair loop (soft/pair_forces.hpp) is written once as a template over these.
// Every quantity is for a pair of effective diameter sigma = (sigma_i + sigma_j) / 2 at centre
// distance r (inv_r = 1/r, which the pair loop has anyway); magnitude() is the repulsive force
// along r_hat (positive pushes apart) and stores the pair's potential energy.
#pragma once

#include <cmath>

namespace sawflow::soft {

// WCA-cut Lennard-Jones (Levanon & Rapaport 2001, eq. for f^r; Weeks, Chandler & Andersen,
// J. Chem. Phys. 54, 5237 (1971)), epsilon = 1:
//   f(r) = (48 / r) [ (sigma/r)^12 - 1/2 (sigma/r)^6 ]           for r < 2^(1/6) sigma
//   U(r) = 4 [ (sigma/r)^12 - (sigma/r)^6 ] + 1                    (U = 0 and f = 0 at the cut)
struct WcaLaw {
    static constexpr double kRangeFactor = 1.122462048309373;   // 2^(1/6)
    // Deeper than r = 0.7 sigma the pair energy exceeds 250: no drive in these scenes supplies
    // that, so it can only be a numerical blow-up.
    static constexpr double kMinDistanceFactor = 0.7;

    double range(double sigma) const { return kRangeFactor * sigma; }
    double min_distance(double sigma) const { return kMinDistanceFactor * sigma; }
    double magnitude(double r, double inv_r, double sigma, double& energy) const {
        (void)r;
        const double sr2 = sigma * sigma * inv_r * inv_r;
        const double sr6 = sr2 * sr2 * sr2;
        const double sr12 = sr6 * sr6;
        energy = 4.0 * (sr12 - sr6) + 1.0;
        return 48.0 * (sr12 - 0.5 * sr6) * inv_r;
    }
    double magnitude(double r, double sigma, double& energy) const { return magnitude(r, 1.0 / r, sigma, energy); }
    // d^2U/dr^2 at the cut, 72 2^(-1/3) / sigma^2 = 57.146 / sigma^2: the stiffness of a gentle
    // contact (shared/DESIGN.md, "References": k ~ 57.15 for unit grains).
    double stiffness(double sigma) const { return 57.146437870855145 / (sigma * sigma); }
};

// Linear overlap (Hookean spring; Schaefer, Dippel & Wolf, J. Phys. I 6, 5 (1996)):
//   f(r) = k (sigma - r)   for r < sigma,    U(r) = k (sigma - r)^2 / 2
struct LinearLaw {
    double k = 1000.0;
    // An overlap of half a diameter means the grains have passed through each other.
    static constexpr double kMinDistanceFactor = 0.5;

    double range(double sigma) const { return sigma; }
    double min_distance(double sigma) const { return kMinDistanceFactor * sigma; }
    double magnitude(double r, double /*inv_r*/, double sigma, double& energy) const {
        const double overlap = sigma - r;
        energy = 0.5 * k * overlap * overlap;
        return k * overlap;
    }
    double magnitude(double r, double sigma, double& energy) const { return magnitude(r, 1.0 / r, sigma, energy); }
    double stiffness(double /*sigma*/) const { return k; }
};

}  // namespace sawflow::soft
