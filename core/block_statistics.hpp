// Block averages (Levanon & Rapaport 2001: 1000 cycles in 10 non-overlapping blocks).
// The series (numerator[c], weight[c]), c = 0..C-1, is cut into B contiguous blocks, block b
// holding cycles [b C / B, (b+1) C / B).  A block's mean is sum(numerator) / sum(weight) over
// its cycles (so a stratum's block velocity pools its members over the block); blocks whose
// weight is zero are skipped.  The result is the mean of the block means and its standard
// error s / sqrt(n) (s the sample standard deviation, n the number of blocks used).
// Throws std::invalid_argument unless 1 <= blocks <= C, the two series have the same length,
// and every value is finite with weight >= 0.  If every block has zero weight the summary is
// mean = error = 0 with blocks_used = 0 (never NaN).
#pragma once

#include <cstdint>
#include <vector>

namespace sawflow::core {

struct BlockSummary {
    double mean = 0.0;
    double error = 0.0;       // standard error; 0 when fewer than two blocks were used
    std::int64_t blocks_used = 0;
};

BlockSummary block_statistics(const std::vector<double>& numerator,
                              const std::vector<double>& weight, std::int64_t blocks);

}  // namespace sawflow::core
