// Block averages with a standard error from the spread of the block means (Levanon & Rapaport
// 2001: 1000 cycles in 10 non-overlapping blocks; the error is the standard error of the mean of
// the block means, s / sqrt(n) with the sample standard deviation s, ddof = 1).
#include "core/block_statistics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace sawflow::core {

BlockSummary block_statistics(const std::vector<double>& numerator,
                              const std::vector<double>& weight, std::int64_t blocks) {
    if (numerator.size() != weight.size())
        throw std::invalid_argument("block_statistics: " + std::to_string(numerator.size()) +
                                    " numerators but " + std::to_string(weight.size()) + " weights");
    const auto c = static_cast<std::int64_t>(numerator.size());
    if (blocks < 1 || blocks > c)
        throw std::invalid_argument("block_statistics: " + std::to_string(blocks) + " blocks for a series of " +
                                    std::to_string(c) + " cycles; need 1 <= blocks <= cycles");
    for (std::int64_t i = 0; i < c; ++i) {
        const auto k = static_cast<std::size_t>(i);
        if (!std::isfinite(numerator[k]) || !std::isfinite(weight[k]) || weight[k] < 0.0)
            throw std::invalid_argument("block_statistics: cycle " + std::to_string(i) +
                                        " has a non-finite value or a negative weight");
    }

    std::vector<double> means;
    means.reserve(static_cast<std::size_t>(blocks));
    for (std::int64_t b = 0; b < blocks; ++b) {
        // Block b holds cycles [b C / B, (b+1) C / B): sizes differ by at most one.
        const std::int64_t lo = b * c / blocks, hi = (b + 1) * c / blocks;
        double num = 0.0, w = 0.0;
        for (std::int64_t i = lo; i < hi; ++i) {
            num += numerator[static_cast<std::size_t>(i)];
            w += weight[static_cast<std::size_t>(i)];
        }
        if (w > 0.0) means.push_back(num / w);   // a block with no weight has no mean: skipped
    }

    BlockSummary out;
    out.blocks_used = static_cast<std::int64_t>(means.size());
    if (means.empty()) return out;   // nothing measured: mean = error = 0, blocks_used = 0
    double sum = 0.0;
    for (double m : means) sum += m;
    out.mean = sum / static_cast<double>(means.size());
    if (means.size() >= 2) {
        // Two-pass variance (no cancellation), ddof = 1.
        double ss = 0.0;
        for (double m : means) ss += (m - out.mean) * (m - out.mean);
        const double n = static_cast<double>(means.size());
        out.error = std::sqrt(ss / (n - 1.0)) / std::sqrt(n);
    }
    return out;
}

}  // namespace sawflow::core
