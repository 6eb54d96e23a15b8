// Stratified horizontal flow (Levanon & Rapaport 2001; shared/DESIGN.md "Measurements").
// At the start of a cycle (a lowest point of the base) every grain is assigned to the stratum
// floor(z / thickness), z = y - y_b (height above the valleys), clamped into [0, n_strata).
// At the end its unwrapped horizontal displacement is credited to that stratum.
// stratum velocity = displacement / (count * period); flow = total displacement / (N * period).
// Errors: std::invalid_argument for a thickness <= 0, n_strata < 1, begin() with no grains or a
// NaN height, end() with a different grain count or a period <= 0; std::logic_error for end()
// before begin().  end() leaves the assignment in place (reset() clears it).
#pragma once

#include <cstdint>
#include <vector>

namespace sawflow::core {

struct CycleFlow {
    double flow = 0.0;
    std::vector<double> stratum_displacement;    // summed over the stratum's members
    std::vector<std::int64_t> stratum_count;
};

class StrataFlow {
public:
    StrataFlow(double thickness, std::int64_t n_strata);
    void begin(const double* z, const double* x_unwrapped, std::size_t n);
    CycleFlow end(const double* x_unwrapped, std::size_t n, double period) const;
    void reset();
    bool started() const { return !stratum_.empty(); }
    std::int64_t n_strata() const { return n_strata_; }
    double thickness() const { return thickness_; }

private:
    double thickness_;
    std::int64_t n_strata_;
    std::vector<std::int32_t> stratum_;
    std::vector<double> x_start_;
};

}  // namespace sawflow::core
