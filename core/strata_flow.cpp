// Stratified horizontal flow (Levanon & Rapaport 2001: grains are reassigned to strata of
// thickness 1.2 at each lowest point of the base; shared/DESIGN.md "Measurements").
#include "core/strata_flow.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace sawflow::core {

StrataFlow::StrataFlow(double thickness, std::int64_t n_strata)
    : thickness_(thickness), n_strata_(n_strata) {
    if (!(std::isfinite(thickness) && thickness > 0.0))
        throw std::invalid_argument("StrataFlow: the stratum thickness must be a finite number > 0");
    if (n_strata < 1 || n_strata > std::numeric_limits<std::int32_t>::max())
        throw std::invalid_argument("StrataFlow: the number of strata must be in [1, 2^31 - 1], got " +
                                    std::to_string(n_strata));
}

void StrataFlow::begin(const double* z, const double* x_unwrapped, std::size_t n) {
    // With no grains the flow N^-1 sum(dx) would be 0/0; an output never holds NaN.
    if (n == 0) throw std::invalid_argument("StrataFlow::begin: there are no grains to assign");
    stratum_.resize(n);
    x_start_.assign(x_unwrapped, x_unwrapped + n);
    const double top = static_cast<double>(n_strata_ - 1);
    for (std::size_t i = 0; i < n; ++i) {
        if (std::isnan(z[i]))
            throw std::invalid_argument("StrataFlow::begin: grain " + std::to_string(i) +
                                        " has height z = nan (the simulation has blown up)");
        // Clamp in floating point before the cast: z < 0 (a grain pressed into a valley, or below
        // the valley level between teeth) goes to the bottom stratum, anything above the top to
        // the top one; this also keeps +-inf out of the integer conversion.
        double s = std::floor(z[i] / thickness_);
        if (s < 0.0) s = 0.0;
        if (s > top) s = top;
        stratum_[i] = static_cast<std::int32_t>(s);
    }
}

CycleFlow StrataFlow::end(const double* x_unwrapped, std::size_t n, double period) const {
    if (!started()) throw std::logic_error("StrataFlow::end called before begin");
    if (n != stratum_.size())
        throw std::invalid_argument("StrataFlow::end: " + std::to_string(n) +
                                    " grains, but the cycle began with " +
                                    std::to_string(stratum_.size()));
    if (!(std::isfinite(period) && period > 0.0))
        throw std::invalid_argument("StrataFlow::end: the period must be a finite number > 0");
    CycleFlow out;
    out.stratum_displacement.assign(static_cast<std::size_t>(n_strata_), 0.0);
    out.stratum_count.assign(static_cast<std::size_t>(n_strata_), 0);
    double total = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double dx = x_unwrapped[i] - x_start_[i];
        out.stratum_displacement[static_cast<std::size_t>(stratum_[i])] += dx;
        ++out.stratum_count[static_cast<std::size_t>(stratum_[i])];
        total += dx;
    }
    // Overall flow = total displacement / (N T) (shared/DESIGN.md "Measurements").
    out.flow = total / (static_cast<double>(n) * period);
    return out;
}

void StrataFlow::reset() {
    stratum_.clear();
    x_start_.clear();
}

}  // namespace sawflow::core
