// The neighbour lists' candidate scan in AVX-512 lanes, shared by NeighbourList's search
// (neighbour_list.cpp: search_pairs, and search_cells for the thread team's build).  Included inside
// each file's SAWFLOW_BEGIN_AVX512 region and anonymous namespace, after <immintrin.h>; no
// include guard, no includes.

// The box and the list range as vectors, built once per search.
struct SearchLanes {
    __m256d width, height, half_w, neg_half_w, half_h, neg_half_h, rr_max;
    SearchLanes(double w, double h, double rr)
        : width(_mm256_set1_pd(w)), height(_mm256_set1_pd(h)), half_w(_mm256_set1_pd(0.5 * w)),
          neg_half_w(_mm256_set1_pd(-(0.5 * w))), half_h(_mm256_set1_pd(0.5 * h)),
          neg_half_h(_mm256_set1_pd(-(0.5 * h))), rr_max(_mm256_set1_pd(rr)) {}
};

// Candidates k0 .. k1 - 1 (cell order: positions cx, cy, grains cg) against the grain at (xi, yi)
// four at a time (the runs are short, 5-10 candidates: eight lanes were slower on thin layers):
// the scalar search's arithmetic lane by lane (the wrap a select of the same sum, the same square
// and comparison), the kept partners -- within the range, and above self where AboveOnly --
// packed to the front (vcompress) and stored at the count m, which is returned advanced.  out
// needs 4 entries of room past the kept ones.  With `lo` (the team's search_cells), the kept
// pairs are stored ordered: the lower index of (self, partner) at lo, the higher at out.
template <bool PeriodicY, bool AboveOnly>
[[gnu::always_inline]] inline std::int32_t search_candidates4(const SearchLanes& v, std::int32_t k0, std::int32_t k1,
                                                              const double* cx, const double* cy,
                                                              const std::int32_t* cg, __m256d xi, __m256d yi,
                                                              __m128i self, std::int32_t* out, std::int32_t m,
                                                              std::int32_t* lo = nullptr) {
    for (std::int32_t k = k0; k < k1; k += 4) {
        const __mmask8 lanes = k1 - k >= 4 ? __mmask8(0xf) : __mmask8((1u << (k1 - k)) - 1u);
        __m256d dx = _mm256_sub_pd(xi, _mm256_maskz_loadu_pd(lanes, cx + k));
        {
            const __mmask8 above = _mm256_cmp_pd_mask(dx, v.half_w, _CMP_GT_OQ);
            const __mmask8 below = _mm256_cmp_pd_mask(dx, v.neg_half_w, _CMP_LT_OQ);
            dx = _mm256_mask_sub_pd(dx, above, dx, v.width);
            dx = _mm256_mask_add_pd(dx, below, dx, v.width);
        }
        __m256d dy = _mm256_sub_pd(yi, _mm256_maskz_loadu_pd(lanes, cy + k));
        if constexpr (PeriodicY) {
            const __mmask8 above = _mm256_cmp_pd_mask(dy, v.half_h, _CMP_GT_OQ);
            const __mmask8 below = _mm256_cmp_pd_mask(dy, v.neg_half_h, _CMP_LT_OQ);
            dy = _mm256_mask_sub_pd(dy, above, dy, v.height);
            dy = _mm256_mask_add_pd(dy, below, dy, v.height);
        }
        const __m128i j = _mm_maskz_loadu_epi32(lanes, cg + k);
        const __m256d rr = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        __mmask8 keep = _mm256_mask_cmp_pd_mask(lanes, rr, v.rr_max, _CMP_LT_OQ);
        if constexpr (AboveOnly) keep &= _mm_cmpgt_epi32_mask(j, self);
        if (lo) {   // (read back as scalars, the compressed stores would wait for the stores to retire)
            _mm_storeu_si128(reinterpret_cast<__m128i*>(lo + m), _mm_maskz_compress_epi32(keep, _mm_min_epi32(j, self)));
            _mm_storeu_si128(reinterpret_cast<__m128i*>(out + m), _mm_maskz_compress_epi32(keep, _mm_max_epi32(j, self)));
        } else {
            _mm_storeu_si128(reinterpret_cast<__m128i*>(out + m), _mm_maskz_compress_epi32(keep, j));
        }
        m += __builtin_popcount(keep);
    }
    return m;
}
