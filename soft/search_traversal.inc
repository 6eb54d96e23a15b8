// The traversal of the neighbour lists' pair search, shared by its portable copy and its AVX-512
// copy (neighbour_list.cpp includes this file in both regions, after SearchGrains, so that each
// copy's candidate scan is inlined into its own traversal: one template outside the AVX-512
// region kept that copy's scan out of line, a call per run).  No include guard, no includes.
//
// The grains a search visits (SearchGrains: by index, each grain's partners stored from
// start[i - first] on; or by cells, the team's) and, for each grain i, its runs of candidates:
// the later grains of its own cell (Half only; with the first stencil run when that starts at the
// next cell, the (+1, 0) neighbour away from the seam), then the stencil's runs in order.  Each
// run [k0, k1) is scanned as m = scan(i, slot, lo, k0, k1, m) (slot: i's place in cell order; lo:
// the team's lower-index array, or nullptr); returns the advanced count.
template <bool Half, bool ByCells, class Scan>
[[gnu::always_inline]] inline std::int32_t traverse_search_grains(const PairSearchGrid& g, const SearchGrains& grains,
                                                                  std::int32_t m, const Scan& scan) {
    const std::int32_t *cs = g.cell_start, *cg = g.cell_grains, *ss = g.stencil_start, *st = g.stencil;
    auto grain = [&](std::int32_t i, int c, std::int32_t slot, std::int32_t* lo) {
        int s = ss[c];
        if constexpr (Half) {
            std::int32_t end = cs[c + 1];
            if (s < ss[c + 1] && st[2 * s] == c + 1) end = cs[st[2 * s++ + 1]];
            m = scan(i, slot, lo, slot + 1, end, m);
        }
        for (; s < ss[c + 1]; ++s) m = scan(i, slot, lo, cs[st[2 * s]], cs[st[2 * s + 1]], m);
    };
    if constexpr (ByCells) {
        for (auto c = static_cast<int>(grains.first); c < static_cast<int>(grains.last); ++c)
            for (std::int32_t slot = cs[c]; slot < cs[c + 1]; ++slot) grain(cg[slot], c, slot, grains.lo);
    } else {
        for (std::size_t i = grains.first; i < grains.last; ++i) {
            grains.start[i - grains.first] = m;
            grain(static_cast<std::int32_t>(i), g.grain_cell[i], g.grain_slot[i], nullptr);
        }
        grains.start[grains.last - grains.first] = m;
    }
    return m;
}
