#include "soft/neighbour_list.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sawflow::soft {

NeighbourList::NeighbourList(double width, double height, bool periodic_y, double list_range)
    : width_(width), height_(height), range_(list_range), periodic_y_(periodic_y) {
    // The minimum-image convention below needs every pair within range to have one image only.
    if (width_ < 2.0 * range_)
        throw std::invalid_argument("box.width = " + std::to_string(width_) +
                                    " is too narrow: it must be at least twice the neighbour range " +
                                    std::to_string(range_) + " (contact range + soft.skin)");
    if (periodic_y_ && height_ < 2.0 * range_)
        throw std::invalid_argument("box.height = " + std::to_string(height_) +
                                    " is too low for a periodic box: it must be at least twice the "
                                    "neighbour range " + std::to_string(range_));
}

void NeighbourList::build(const std::vector<double>& x, const std::vector<double>& y) {
    const std::size_t n = x.size();
    ++builds_;
    const int ncx = std::max(1, static_cast<int>(std::floor(width_ / range_)));
    const double cwx = width_ / ncx;
    double ymin = 0.0;
    int ncy;
    double cwy;
    if (periodic_y_) {
        ncy = std::max(1, static_cast<int>(std::floor(height_ / range_)));
        cwy = height_ / ncy;
    } else {
        double ylo = n ? y[0] : 0.0, yhi = ylo;
        for (std::size_t i = 1; i < n; ++i) {
            ylo = std::min(ylo, y[i]);
            yhi = std::max(yhi, y[i]);
        }
        ymin = ylo;
        ncy = std::max(1, static_cast<int>(std::ceil((yhi - ylo) / range_ + 1e-9)));
        cwy = range_;
    }
    const int ncell = ncx * ncy;

    // Counting sort of grains into cells.
    grain_cell_.resize(n);
    cell_start_.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
        int cx = static_cast<int>(x[i] / cwx);
        cx = std::clamp(cx, 0, ncx - 1);
        int cy = static_cast<int>((y[i] - ymin) / cwy);
        cy = std::clamp(cy, 0, ncy - 1);
        grain_cell_[i] = cx + ncx * cy;
        ++cell_start_[grain_cell_[i] + 1];
    }
    for (int c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    cell_grains_.resize(n);
    {
        std::vector<std::int32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
        for (std::size_t i = 0; i < n; ++i) cell_grains_[fill[grain_cell_[i]]++] = static_cast<std::int32_t>(i);
    }

    const double rr_max = range_ * range_;
    const double half_w = 0.5 * width_, half_h = 0.5 * height_;
    // Half stencil: a grain meets the later grains of its own cell and every grain of the four
    // "forward" cells (+1,0), (-1,+1), (0,+1), (+1,+1), so each pair of cells is visited once.
    // That needs at least 3 cells along every periodic direction; smaller grids fold stencil
    // entries onto each other and use the full 3x3 stencil of distinct cells, keeping j > i.
    const bool half = ncx >= 3 && (!periodic_y_ || ncy >= 3);
    static const int kForward[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
    stencil_start_.assign(ncell + 1, 0);
    stencil_.clear();
    for (int c = 0; c < ncell; ++c) {
        const int cx = c % ncx, cy = c / ncx;
        const std::size_t first = stencil_.size();
        auto add = [&](int ox, int oy) {
            int ny = cy + oy;
            if (periodic_y_) ny = (ny + ncy) % ncy;
            else if (ny < 0 || ny >= ncy) return;
            const int cell = (cx + ox + ncx) % ncx + ncx * ny;
            if (std::find(stencil_.begin() + first, stencil_.end(), cell) == stencil_.end()) stencil_.push_back(cell);
        };
        if (half) {
            for (const auto& o : kForward) add(o[0], o[1]);
        } else {
            for (int oy = -1; oy <= 1; ++oy)
                for (int ox = -1; ox <= 1; ++ox) add(ox, oy);
        }
        stencil_start_[c + 1] = static_cast<std::int32_t>(stencil_.size());
    }

    start_.resize(n + 1);
    partners_.clear();
    for (std::size_t i = 0; i < n; ++i) {
        start_[i] = static_cast<std::int32_t>(partners_.size());
        const int c = grain_cell_[i];
        const double xi = x[i], yi = y[i];
        auto visit = [&](int cell, bool later_only) {
            for (int k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
                const std::int32_t j = cell_grains_[k];
                if (later_only && j <= static_cast<std::int32_t>(i)) continue;
                double dx = xi - x[j];
                if (dx > half_w) dx -= width_;
                else if (dx < -half_w) dx += width_;
                double dy = yi - y[j];
                if (periodic_y_) {
                    if (dy > half_h) dy -= height_;
                    else if (dy < -half_h) dy += height_;
                }
                if (dx * dx + dy * dy < rr_max) partners_.push_back(j);
            }
        };
        if (half) visit(c, true);
        for (int s = stencil_start_[c]; s < stencil_start_[c + 1]; ++s) visit(stencil_[s], !half);
    }
    start_[n] = static_cast<std::int32_t>(partners_.size());
}

}  // namespace sawflow::soft
