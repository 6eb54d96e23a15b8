// The hard engine's cell grid: cells at least diameter_max wide laid over the box, periodic in x
// (and in y for a bulk box); in a box open in y the bottom row is open downwards and the top row
// upwards.  Every contact of a grain lies within the 3 x 3 block of cells around it, so a grain
// is predicted against the grains of that block only, up to the time it leaves its cell
// (D. C. Rapaport, The Art of Molecular Dynamics Simulation, 2nd ed. (2004), ch. 14; the cell
// crossings are events of the engine, as in DynamO's cell neighbour list).
//
// Storage: each cell is a block of capacity() + 1 words: its grains, newest first (the scan
// order, which decides exact ties between partners), then its grain count.  A prediction
// gathers the blocks' slots into one candidate list and scans that: 9 cells of about 0.5 grains
// each as linked lists meant a chain of dependent loads and a coin-toss end-of-list branch per
// cell; copying the slots in chunks of kChunk words and advancing by the count takes neither.  A
// chunk may read past the slots into the next blocks (or the padding after the last), never
// used.  The grid knows nothing of grains beyond their indices; the engine keeps which cell each
// grain is in.  Everything called per event is inline here (prediction, crossings).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace sawflow::hard {

class CellGrid {
public:
    static constexpr std::size_t kChunk = 4;

    CellGrid() = default;
    // A grid over [0, width) x [y0, height): y0 = 0 in a periodic box (periodic_y), else the
    // lowest level a grain's centre can reach (the bottom row is open downwards anyway).  Cells
    // are no narrower than d_max, the largest contact distance; at least 3 columns (and 3 rows
    // in a periodic box) so the 3 x 3 block holds distinct cells.
    CellGrid(double width, double height, bool periodic_y, double y0, double d_max);

    int nx() const { return nx_; }
    int ny() const { return ny_; }
    double cell_width() const { return cw_; }
    double cell_height() const { return ch_; }
    double y0() const { return y0_; }
    std::size_t total() const { return total_; }   // nx * ny

    // The cell of a point, clamped into the grid (a point a rounding outside it, or in the open
    // bottom or top row's extension, belongs to the nearest cell).
    std::size_t index(double xi, double yi) const {
        const int cx = std::clamp(static_cast<int>(std::floor(xi / cw_)), 0, nx_ - 1);
        const int cy = std::clamp(static_cast<int>(std::floor((yi - y0_) / ch_)), 0, ny_ - 1);
        return static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(cx);
    }
    // The number of rows, counted from the bottom (at least 1), whose bottom lies below y (with a
    // margin of 1e-9 for rounding): the rows a grain reaching up to y can be in.
    int rows_below(double y) const;

    // Sizes every block for n grains of diameter >= d_min and empties the cells: capacity is the
    // most such disks a cell can hold without overlapping (and no more than n).
    void size_for(std::size_t n, double d_min);
    std::uint32_t capacity() const { return capacity_; }
    std::size_t chunks() const { return chunks_; }   // ceil(capacity / kChunk)
    // Words a candidate list gathered from 9 cells needs (8 full cells, the own one without the
    // grain, plus the chunk overrun), and three more: the engine's pair scans pad the list with
    // copies of its last candidate to a whole number of passes (of 2 or 4).
    std::size_t candidate_words() const { return 8 * static_cast<std::size_t>(capacity_) + chunks_ * kChunk + 3; }

    const std::uint32_t* block(std::size_t c) const { return blocks_.data() + c * stride_; }
    std::uint32_t count(std::size_t c) const { return block(c)[capacity_]; }
    // Copies a block's slots (whole chunks, see above) to `to`.  The first chunk unconditionally
    // (every block has one) and the count read once: a copy may alias anything, so the loop
    // reloaded chunks_ around every chunk, and a single chunk (cells of capacity <= 4, the
    // monodisperse gas's) took a dozen instructions instead of two.
    void copy_slots(std::uint32_t* to, const std::uint32_t* from) const {
        const std::size_t chunks = chunks_;
        std::memcpy(to, from, kChunk * sizeof *from);
        for (std::size_t q = 1; q < chunks; ++q) std::memcpy(to + q * kChunk, from + q * kChunk, kChunk * sizeof *from);
    }

    // Puts grain i first in cell c; false (and nothing changed) if the cell is full, which only a
    // grain outside the box can cause.  The slots past the count are never read, so a block of
    // one chunk (capacity 4, the cells of a monodisperse layer) is shifted whole, in one SSE2
    // register, instead of by a loop of the count's length (an unpredictable exit).
    bool insert(std::uint32_t i, std::size_t c) {
        std::uint32_t* b = blocks_.data() + c * stride_;
        const std::uint32_t n = b[capacity_];
        if (n == capacity_) return false;
#if defined(__SSE2__)
        if (capacity_ == kChunk) {
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b));
            _mm_storeu_si128(reinterpret_cast<__m128i*>(b), _mm_or_si128(_mm_slli_si128(v, 4), _mm_cvtsi32_si128(static_cast<int>(i))));
            b[capacity_] = n + 1;
            return true;
        }
#endif
        std::copy_backward(b, b + n, b + n + 1);
        b[0] = i;
        b[capacity_] = n + 1;
        return true;
    }
    // The slot of grain i in block b (where it must be).
    std::uint32_t slot_of(const std::uint32_t* b, std::uint32_t i) const {
        const std::uint32_t count = b[capacity_];
#if defined(__SSE2__)
        if (capacity_ == kChunk) {   // one chunk: by a comparison of the whole block, no loop
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b));
            const __m128i valid = _mm_cmplt_epi32(_mm_setr_epi32(0, 1, 2, 3), _mm_set1_epi32(static_cast<int>(count)));
            const __m128i hit = _mm_and_si128(_mm_cmpeq_epi32(v, _mm_set1_epi32(static_cast<int>(i))), valid);
            return static_cast<std::uint32_t>(__builtin_ctz(static_cast<unsigned>(_mm_movemask_ps(_mm_castsi128_ps(hit)))));
        }
#endif
        std::uint32_t at = 0;
        for (std::uint32_t k = 0; k < capacity_; ++k) at += static_cast<std::uint32_t>((k < count) & (b[k] == i)) * k;
        return at;
    }
    // Takes grain i out of cell c (where it must be), keeping the others' order.
    void remove(std::uint32_t i, std::size_t c) {
        std::uint32_t* b = blocks_.data() + c * stride_;
#if defined(__SSE2__)
        if (capacity_ == kChunk) {   // the slots after i's moved down one, by a select
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b));
            const int at = static_cast<int>(slot_of(b, i));
            const __m128i keep = _mm_cmplt_epi32(_mm_setr_epi32(0, 1, 2, 3), _mm_set1_epi32(at));
            _mm_storeu_si128(reinterpret_cast<__m128i*>(b),
                             _mm_or_si128(_mm_and_si128(keep, v), _mm_andnot_si128(keep, _mm_srli_si128(v, 4))));
            --b[capacity_];
            return;
        }
#endif
        std::uint32_t* last = b + b[capacity_]--;
        std::uint32_t* at = std::find(b, last, i);
        std::copy(at + 1, last, at);
    }

private:
    int nx_ = 0, ny_ = 0;
    double cw_ = 0.0, ch_ = 0.0, y0_ = 0.0;
    std::size_t total_ = 0;
    std::uint32_t capacity_ = 0;
    std::size_t chunks_ = 0;
    std::size_t stride_ = 0;   // capacity + 1
    std::vector<std::uint32_t> blocks_;
};

}  // namespace sawflow::hard
