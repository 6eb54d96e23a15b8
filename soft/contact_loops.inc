// The contact loops of the soft engine (grain-grain over the neighbour list, grain-base over
// base_bins, and the kernel that runs both), included by soft/pair_forces.hpp into
// sawflow::soft and a second time by soft/force_kernels.cpp into sawflow::soft::avx512 under
// `#pragma GCC target`, so that one source gives the portable loops and the AVX-512 ones
// (soft/simd_path.hpp).  No include guard, no includes: it is a part of those namespaces.
// Everything it calls per pair (entry_in_range, pair_force) lives in pair_forces.hpp, once.

// Room the vector pass 1 needs past a block's end (it stores a whole vector at the count).
constexpr std::int32_t kFilterSlack = 8;

#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
// The owners' values of eight list entries or contacts, v[i] lane by lane.  The owners ascend
// (the list's rows are by owner), so eight consecutive entries usually belong to a few
// consecutive grains: when their indices span fewer than eight and the eight values from the
// first owner on lie inside the array, one contiguous load and a permute give each lane its
// owner's value (the same value a gather reads, at a fraction of a gather's cost); otherwise
// the gather.  `first` and `last` are the first and the last active lane's owner.
struct OwnerWindow {
    bool contiguous;
    std::int32_t first;
    __m512i lane_index;   // owner - first, per 64-bit lane (contiguous only)

    [[gnu::always_inline]] OwnerWindow(__m256i owners, std::int32_t first_owner, std::int32_t last_owner,
                                       std::size_t n)
        : contiguous(last_owner - first_owner < 8 && static_cast<std::size_t>(first_owner) + 8 <= n),
          first(first_owner),
          lane_index(_mm512_maskz_cvtepi32_epi64(0xff, _mm256_sub_epi32(owners, _mm256_set1_epi32(first_owner)))) {}

    [[gnu::always_inline]] __m512d values(const double* v, __mmask8 lanes, __m256i owners) const {
        // (The zero-masking forms with every lane set: GCC 12 warns of the plain forms' undefined
        // pass-through operand.)
        if (contiguous) return _mm512_maskz_permutexvar_pd(0xff, lane_index, _mm512_loadu_pd(v + first));
        return _mm512_mask_i32gather_pd(_mm512_setzero_pd(), lanes, owners, v, 8);
    }
};

// Pass 1 of grain_contacts (below) eight list entries at a time: entry_in_range's arithmetic
// lane by lane (the same IEEE operations: a wrap is a select of the same sum, the square and
// the comparison the same), the diameters and positions gathered, and the kept entries packed
// to the front of the vectors (vcompress) and stored at the block's count, which advances by
// their number: the kept contacts of the scalar loop, in its order, with its separations.
//
// With `entries` (the thread team's, soft/threaded_forces.hpp: 4 k + flags), positions k0 .. k1
// index entries rather than the list: each lane's list entry is entries[q] >> 2, and its flags
// (entries[q] & 3) are packed into cflag beside the kept contacts.
template <bool Uniform, bool PeriodicY>
[[gnu::always_inline]] inline std::int32_t filter_entries_avx512(const ForceContext& c, double range_factor,
                                                                 std::int32_t k0, std::int32_t k1,
                                                                 std::int32_t* ci, std::int32_t* cj, double* bdx,
                                                                 double* bdy, const std::uint32_t* entries = nullptr,
                                                                 std::int32_t* cflag = nullptr) {
    const double half_w = 0.5 * c.width, half_h = 0.5 * c.height;
    const __m512d width = _mm512_set1_pd(c.width), height = _mm512_set1_pd(c.height);
    const __m512d hw = _mm512_set1_pd(half_w), neg_hw = _mm512_set1_pd(-half_w);
    const __m512d hh = _mm512_set1_pd(half_h), neg_hh = _mm512_set1_pd(-half_h);
    const __m512d factor = _mm512_set1_pd(range_factor), half = _mm512_set1_pd(0.5);
    const __m512d uniform_sum = _mm512_set1_pd(c.sigma_uniform + c.sigma_uniform);
    std::int32_t m = 0;
    for (std::int32_t k = k0; k < k1; k += 8) {
        const __mmask8 lanes = k1 - k >= 8 ? __mmask8(0xff) : __mmask8((1u << (k1 - k)) - 1u);
        __m256i i, j, flags = _mm256_setzero_si256();
        std::int32_t first, last;
        if (entries) {
            const __m256i e = _mm256_maskz_loadu_epi32(lanes, entries + k);
            const __m256i entry = _mm256_srli_epi32(e, 2);
            flags = _mm256_and_si256(e, _mm256_set1_epi32(3));
            i = _mm256_mmask_i32gather_epi32(_mm256_setzero_si256(), lanes, entry, c.owners, 4);
            j = _mm256_mmask_i32gather_epi32(_mm256_setzero_si256(), lanes, entry, c.partners, 4);
            first = c.owners[entries[k] >> 2];
            last = c.owners[entries[std::min(k1, k + 8) - 1] >> 2];
        } else {
            i = _mm256_maskz_loadu_epi32(lanes, c.owners + k);
            j = _mm256_maskz_loadu_epi32(lanes, c.partners + k);
            first = c.owners[k];
            last = c.owners[std::min(k1, k + 8) - 1];
        }
        const __m512d zero = _mm512_setzero_pd();
        const OwnerWindow own(i, first, last, c.n);
        __m512d dx = _mm512_sub_pd(own.values(c.x, lanes, i), _mm512_mask_i32gather_pd(zero, lanes, j, c.x, 8));
        {
            const __mmask8 above = _mm512_cmp_pd_mask(dx, hw, _CMP_GT_OQ);
            const __mmask8 below = _mm512_cmp_pd_mask(dx, neg_hw, _CMP_LT_OQ);
            dx = _mm512_mask_sub_pd(dx, above, dx, width);
            dx = _mm512_mask_add_pd(dx, below, dx, width);
        }
        __m512d dy = _mm512_sub_pd(own.values(c.y, lanes, i), _mm512_mask_i32gather_pd(zero, lanes, j, c.y, 8));
        if constexpr (PeriodicY) {
            const __mmask8 above = _mm512_cmp_pd_mask(dy, hh, _CMP_GT_OQ);
            const __mmask8 below = _mm512_cmp_pd_mask(dy, neg_hh, _CMP_LT_OQ);
            dy = _mm512_mask_sub_pd(dy, above, dy, height);
            dy = _mm512_mask_add_pd(dy, below, dy, height);
        }
        __m512d sum;
        if constexpr (Uniform) sum = uniform_sum;
        else
            sum = _mm512_add_pd(own.values(c.sigma, lanes, i), _mm512_mask_i32gather_pd(zero, lanes, j, c.sigma, 8));
        const __m512d rc = _mm512_mul_pd(factor, _mm512_mul_pd(half, sum));
        const __m512d rr = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
        const __mmask8 kept = _mm512_mask_cmp_pd_mask(lanes, rr, _mm512_mul_pd(rc, rc), _CMP_LT_OQ);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(ci + m), _mm256_maskz_compress_epi32(kept, i));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(cj + m), _mm256_maskz_compress_epi32(kept, j));
        if (cflag) _mm256_storeu_si256(reinterpret_cast<__m256i*>(cflag + m), _mm256_maskz_compress_epi32(kept, flags));
        _mm512_storeu_pd(bdx + m, _mm512_maskz_compress_pd(kept, dx));
        _mm512_storeu_pd(bdy + m, _mm512_maskz_compress_pd(kept, dy));
        m += __builtin_popcount(kept);
    }
    return m;
}

// The operands of pass 2 of grain_contacts for its m kept contacts (ci, cj): the diameters
// (unless Uniform), v_i - v_j and the spins (Tangential), gathered eight contacts at a time.
template <bool Uniform, bool Tangential>
[[gnu::always_inline]] inline void gather_contacts_avx512(const ForceContext& c, std::int32_t m, const std::int32_t* ci,
                                                          const std::int32_t* cj, double* si, double* sj, double* dvx,
                                                          double* dvy, double* wi, double* wj) {
    const __m512d zero = _mm512_setzero_pd();
    for (std::int32_t q = 0; q < m; q += 8) {
        const __mmask8 lanes = m - q >= 8 ? __mmask8(0xff) : __mmask8((1u << (m - q)) - 1u);
        const __m256i i = _mm256_maskz_loadu_epi32(lanes, ci + q);
        const __m256i j = _mm256_maskz_loadu_epi32(lanes, cj + q);
        const OwnerWindow own(i, ci[q], ci[std::min(m, q + 8) - 1], c.n);
        if constexpr (!Uniform) {
            _mm512_mask_storeu_pd(si + q, lanes, own.values(c.sigma, lanes, i));
            _mm512_mask_storeu_pd(sj + q, lanes, _mm512_mask_i32gather_pd(zero, lanes, j, c.sigma, 8));
        }
        _mm512_mask_storeu_pd(dvx + q, lanes,
                              _mm512_sub_pd(own.values(c.vx, lanes, i), _mm512_mask_i32gather_pd(zero, lanes, j, c.vx, 8)));
        _mm512_mask_storeu_pd(dvy + q, lanes,
                              _mm512_sub_pd(own.values(c.vy, lanes, i), _mm512_mask_i32gather_pd(zero, lanes, j, c.vy, 8)));
        if constexpr (Tangential) {
            _mm512_mask_storeu_pd(wi + q, lanes, own.values(c.w, lanes, i));
            _mm512_mask_storeu_pd(wj + q, lanes, _mm512_mask_i32gather_pd(zero, lanes, j, c.w, 8));
        }
    }
}
#endif

// Grain-grain contacts, in blocks of list entries and three passes per block, so that the
// arithmetic runs without data-dependent branches and the compiler can vectorise it:
//   1. every list entry (i, j) is written to the block, and the block's end index advances only
//      if the pair is within range (about 60 % are: as a branch in a fused loop it is often
//      mispredicted); only i, j and the separation are stored (the stores bound this pass: the
//      diameters are gathered again in pass 2, for the kept entries only);
//   2. the pair forces of the kept contacts, one independent evaluation each (vectorised; this
//      needs -fno-math-errno, see CMakeLists.txt);
//   3. the sums, in exactly the order of a loop over i and its partners: i's share accumulates
//      in registers and is added to grain i after its last contact, j's share is subtracted at
//      once; the overlap check and the energy sum go the same way.  The forces are therefore the
//      same, bit for bit, as those of the plain double loop.  (Two vector forms of this pass with
//      the same bits were measured slower on the paper's scenes: per-grain 64-byte records of all
//      seven sums, 1.05 at h = 4, the transposes in and out loading the shuffle port; and (x, y)
//      pairs side by side, 1.05-1.06: the scalar pass is not bound by its count of stores.)
template <class Law, bool Damping, bool Tangential, bool Uniform, bool PeriodicY>
void grain_contacts(const Law& law, ForceContext& c, double& u_sum, double& worst_ratio) {
    // The energy sum and the overlap ratio in locals, stored once at the end: through the
    // references the compiler kept them in memory (the force stores might alias them), which
    // made each contact's u += wait for the previous one's store.
    double u = u_sum, worst = worst_ratio;
    constexpr std::int32_t kBlock = 128;
    // Contacts of one block, structure of arrays (about 13 KB: stays in L1).  The vector pass 1
    // stores whole vectors from the block's count on: kFilterSlack entries of room past the end.
    std::int32_t ci[kBlock + kFilterSlack], cj[kBlock + kFilterSlack];
    double bdx[kBlock + kFilterSlack], bdy[kBlock + kFilterSlack], bsi[kBlock], bsj[kBlock];
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
    double bdvx[kBlock], bdvy[kBlock], bwi[kBlock], bwj[kBlock];   // pass 2's gathered operands
#endif
    PairForceBlock<kBlock> pf_block;

    const double range_factor = law.range(1.0);
    const std::int32_t total = c.start[c.n];
    std::int32_t row = -1;   // grain whose share is being accumulated
    double fxi = 0.0, fyi = 0.0, fdxi = 0.0, fdyi = 0.0, ti = 0.0, txi = 0.0, tyi = 0.0;
    auto flush_row = [&] {
        if (row < 0) return;
        c.fx[row] += fxi;
        c.fy[row] += fyi;
        c.fdx[row] += fdxi;
        c.fdy[row] += fdyi;
        if constexpr (Tangential) {
            c.torque[row] += ti;
            c.fgtx[row] += txi;
            c.fgty[row] += tyi;
        }
    };

    for (std::int32_t k0 = 0; k0 < total; k0 += kBlock) {
        const std::int32_t k1 = std::min(total, k0 + kBlock);
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        const std::int32_t m = filter_entries_avx512<Uniform, PeriodicY>(c, range_factor, k0, k1, ci, cj, bdx, bdy);
#else
        std::int32_t m = 0;
        for (std::int32_t k = k0; k < k1; ++k) {   // pass 1
            const std::int32_t i = c.owners[k], j = c.partners[k];
            double dx, dy;
            const bool kept = entry_in_range<Uniform, PeriodicY>(c, range_factor, i, j, dx, dy);
            ci[m] = i;
            cj[m] = j;
            bdx[m] = dx;
            bdy[m] = dy;
            m += kept;
        }
#endif
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        // Pass 2 in two steps: the kept contacts' diameters, relative velocities and spins
        // gathered into the block eight at a time, then the forces from the block alone (the
        // compiler vectorises that loop with contiguous loads; the operands are the scalar
        // loop's: the same differences of the same values).
        gather_contacts_avx512<Uniform, Tangential>(c, m, ci, cj, bsi, bsj, bdvx, bdvy, bwi, bwj);
        for (std::int32_t q = 0; q < m; ++q) {
            PairForce pf;
            const double si = Uniform ? c.sigma_uniform : bsi[q], sj = Uniform ? c.sigma_uniform : bsj[q];
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);   // the same rr as pass 1's
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, bdvx[q], bdvy[q],
                                                 Tangential ? bwi[q] : 0.0, Tangential ? bwj[q] : 0.0, pf);
            pf_block.store(q, r, pf);
        }
#else
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2 (velocities and diameters gathered here: contacts only)
            const std::int32_t i = ci[q], j = cj[q];
            PairForce pf;
            const double si = diameter_of<Uniform>(c, i), sj = diameter_of<Uniform>(c, j);
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);   // the same rr as pass 1's
            if constexpr (!Uniform) {
                bsi[q] = si;
                bsj[q] = sj;
            }
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, c.vx[i] - c.vx[j],
                                                 c.vy[i] - c.vy[j], Tangential ? c.w[i] : 0.0,
                                                 Tangential ? c.w[j] : 0.0, pf);
            pf_block.store(q, r, pf);
        }
#endif
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        // The overlap test of pass 3 for the whole block first: worst only falls where a
        // contact passes it, so if none does with the block's starting value, none does in the
        // loop either, which then skips it.
        bool deep = false;
        {
            const __m512d vworst = _mm512_set1_pd(worst), half = _mm512_set1_pd(0.5);
            const __m512d uniform_sum = _mm512_set1_pd(c.sigma_uniform + c.sigma_uniform);
            __mmask8 any = 0;
            for (std::int32_t q = 0; q < m; q += 8) {
                const __mmask8 lanes = m - q >= 8 ? __mmask8(0xff) : __mmask8((1u << (m - q)) - 1u);
                const __m512d sum = Uniform ? uniform_sum
                                            : _mm512_add_pd(_mm512_maskz_loadu_pd(lanes, bsi + q),
                                                            _mm512_maskz_loadu_pd(lanes, bsj + q));
                const __m512d sij = _mm512_mul_pd(half, sum);
                any |= _mm512_mask_cmp_pd_mask(lanes, _mm512_maskz_loadu_pd(lanes, pf_block.r + q),
                                               _mm512_mul_pd(vworst, sij), _CMP_LT_OQ);
            }
            deep = any != 0;
        }
#else
        constexpr bool deep = true;
#endif
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3
            const std::int32_t i = ci[q], j = cj[q];
            if (i != row) {
                flush_row();
                row = i;
                fxi = fyi = fdxi = fdyi = ti = txi = tyi = 0.0;
            }
            const PairForceBlock<kBlock>& f = pf_block;
            const double sij = Uniform ? 0.5 * (c.sigma_uniform + c.sigma_uniform) : 0.5 * (bsi[q] + bsj[q]);
            if (deep && f.r[q] < worst * sij) {
                worst = f.r[q] / sij;
                c.overlap_i = i;
                c.overlap_j = j;
            }
            u += f.energy[q];
            fxi += f.fx[q];
            fyi += f.fy[q];
            c.fx[j] -= f.fx[q];
            c.fy[j] -= f.fy[q];
            fdxi += f.fdx[q];
            fdyi += f.fdy[q];
            c.fdx[j] -= f.fdx[q];
            c.fdy[j] -= f.fdy[q];
            if constexpr (Tangential) {
                ti += f.tau_i[q];
                c.torque[j] += f.tau_j[q];
                txi += f.tx[q];
                tyi += f.ty[q];
                c.fgtx[j] -= f.tx[q];
                c.fgty[j] -= f.ty[q];
            }
        }
    }
    flush_row();
    u_sum = u;
    worst_ratio = worst;
}

// Grain-base contacts, blocked like the grain pairs: pass 1 (base_contacts) writes every
// candidate disk of the grain's base cell (its range of the scan array, soft/base_bins.hpp) to the block and keeps those
// within range without a branch; only the grain, the candidate and the separation are stored (a
// grain's diameter, velocity and spin are gathered into the block at its flush, for the kept
// contacts only: the stores bound pass 1); pass 2 evaluates the kept contacts independently
// (vectorised: it reads only the block's arrays); pass 3 adds them up in exactly the order of a loop over the
// grains and their disks, so the sums are those of the plain loop.
template <class Law, bool Damping, bool Tangential, bool Uniform>
struct BaseBlock {
    static constexpr std::int32_t kSize = 128;
    std::int32_t m = 0;
    // The AVX-512 pass 1 stores whole vectors at the count: kFilterSlack entries of room.
    std::int32_t grain[kSize + kFilterSlack], cand[kSize + kFilterSlack];
    double dx[kSize + kFilterSlack], dy[kSize + kFilterSlack], rr[kSize + kFilterSlack], si[kSize], vx[kSize],
        vy[kSize], w[kSize];

    // Out of line: inlined, it would crowd pass 1's loop out of registers.
    [[gnu::noinline]] void flush(const Law& law, ForceContext& c, double& u_sum, double& worst_ratio,
                                 double& base_fy_sum, double& base_fdy_sum, double& base_fty_sum) {
        // The sums in locals, stored once at the end (as in grain_contacts: through the
        // references they stayed in memory, a store-to-load chain from contact to contact).
        double u = u_sum, worst = worst_ratio, base_fy = base_fy_sum, base_fdy = base_fdy_sum,
               base_fty = base_fty_sum;
        PairForceBlock<kSize> f;
        const double sb = c.base_sigma, base_v = c.base_v;
        for (std::int32_t q = 0; q < m; ++q) {   // the kept contacts' grain data, gathered
            const std::int32_t i = grain[q];
            si[q] = diameter_of<Uniform>(c, i);
            vx[q] = c.vx[i];
            vy[q] = c.vy[i] - base_v;
            w[q] = Tangential ? c.w[i] : 0.0;
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2 (reads only the block: it vectorises)
            PairForce pf;
            const double r = std::sqrt(rr[q]);
            pair_force<Law, Damping, Tangential>(law, c, dx[q], dy[q], r, si[q], sb, vx[q], vy[q], w[q], 0.0, pf);
            f.store(q, r, pf);
        }
        // Room for this block's records, checked once per block rather than per contact.
        std::vector<BaseContactDissipation>& records = *c.base_dissipation;
        if (c.base_dissipation_count + static_cast<std::size_t>(m) > records.size())
            records.resize(std::max(2 * records.size(), c.base_dissipation_count + kSize));
        BaseContactDissipation* rec = records.data() + c.base_dissipation_count;
        if (c.base_terms) {   // the per-contact terms of the base's force, for the ledger
            std::vector<BaseContactTerms>& terms = *c.base_terms;
            if (terms.size() < records.size()) terms.resize(records.size());
            BaseContactTerms* term = terms.data() + c.base_dissipation_count;
            for (std::int32_t q = 0; q < m; ++q) term[q] = {f.fy[q], f.fdy[q], f.ty[q], f.energy[q]};
        }
        c.base_dissipation_count += static_cast<std::size_t>(m);
        // A grain's contacts are consecutive (pass 1 takes the grains one at a time): its force
        // sums are carried in registers from its first contact to its last and stored then (the
        // same additions in the same order: a store and reload per contact made each addition
        // wait for the previous one's store).
        double *__restrict fx = c.fx, *__restrict fy = c.fy, *__restrict fdx = c.fdx, *__restrict fdy = c.fdy,
                           *__restrict torque = c.torque;
        std::int32_t held = -1;   // the grain whose sums are in registers
        double hx = 0.0, hy = 0.0, hdx = 0.0, hdy = 0.0, ht = 0.0;
        const auto store_held = [&] {
            if (held < 0) return;
            fx[held] = hx;
            fy[held] = hy;
            fdx[held] = hdx;
            fdy[held] = hdy;
            if constexpr (Tangential) torque[held] = ht;
        };
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3
            const std::int32_t i = grain[q];
            if (i != held) {
                store_held();
                held = i;
                hx = fx[i];
                hy = fy[i];
                hdx = fdx[i];
                hdy = fdy[i];
                if constexpr (Tangential) ht = torque[i];
            }
            const double sij = 0.5 * (si[q] + sb);
            if (f.r[q] < worst * sij) {
                worst = f.r[q] / sij;
                c.overlap_i = i;
                c.overlap_j = -1 - static_cast<std::int64_t>(c.base->scan_disk[cand[q]]);
            }
            u += f.energy[q];
            hx += f.fx[q];
            hy += f.fy[q];
            hdx += f.fdx[q];
            hdy += f.fdy[q];
            if constexpr (Tangential) ht += f.tau_i[q];
            base_fy += f.fy[q];
            base_fdy += f.fdy[q];
            // Channels: fd = normal damping + t (pair_force adds t last, so fd - t is the normal
            // part to rounding; recovered here to keep PairForce small).
            rec[q] = {i, f.fdx[q] - f.tx[q], f.fdy[q] - f.ty[q], f.tx[q], f.ty[q], Tangential ? f.tau_i[q] : 0.0};
            if constexpr (Tangential) base_fty += f.ty[q];
        }
        store_held();
        m = 0;
        u_sum = u;
        worst_ratio = worst;
        base_fy_sum = base_fy;
        base_fdy_sum = base_fdy;
        base_fty_sum = base_fty;
    }
};

// Grains grain_begin .. grain_end - 1, or, given a list of ascending grain indices, the listed
// grains grains[grain_begin] .. grains[grain_end - 1] (the threaded kernel's own grains).
template <class Law, bool Damping, bool Tangential, bool Uniform>
void base_contacts(const Law& law, ForceContext& c, double& u, double& worst, double& base_fy, double& base_fdy,
                   double& base_fty, std::int32_t grain_begin, std::int32_t grain_end,
                   const std::int32_t* grains = nullptr) {
    BaseBlock<Law, Damping, Tangential, Uniform> blk;
    const BaseBins& b = *c.base;
    const double sb = c.base_sigma, width = c.width, half_w = 0.5 * c.width;
    const double range_factor = law.range(1.0);
    const BaseBins::Range* cell_range = b.cell_range.data();
    const bool wide = b.cell_range.size() > (std::size_t{1} << 17);
    const double *scan_x = b.scan_x.data(), *scan_y = b.scan_y.data();
    // Only about one grain in eight is within the band of the base's reach, in no order the
    // branch predictor could learn: those are picked out first without a branch, a chunk at a
    // time, and only they take the cell lookup and the candidate scan.
    constexpr std::int32_t kChunk = 256;
    std::int32_t near[kChunk + 8];   // (+8: the vector selection stores whole vectors at the count)
    const double lo = b.grid_bottom + c.base_y, hi = b.grid_top + c.base_y;
    for (std::int32_t i0 = grain_begin; i0 < grain_end; i0 += kChunk) {
        const std::int32_t i1 = std::min(grain_end, i0 + kChunk);
        std::int32_t nn = 0;
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        // The same selection eight grains at a time (the same comparisons, lane by lane; the
        // selected indices packed in order).
        {
            const __m512d vlo = _mm512_set1_pd(lo), vhi = _mm512_set1_pd(hi);
            const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            for (std::int32_t q = i0; q < i1; q += 8) {
                const __mmask8 lanes = i1 - q >= 8 ? __mmask8(0xff) : __mmask8((1u << (i1 - q)) - 1u);
                __m256i idx;
                __m512d yv;
                if (grains) {
                    idx = _mm256_maskz_loadu_epi32(lanes, grains + q);
                    yv = _mm512_mask_i32gather_pd(_mm512_setzero_pd(), lanes, idx, c.y, 8);
                } else {
                    idx = _mm256_add_epi32(_mm256_set1_epi32(q), iota);
                    yv = _mm512_maskz_loadu_pd(lanes, c.y + q);
                }
                const __mmask8 in = _mm512_mask_cmp_pd_mask(lanes, yv, vlo, _CMP_GE_OQ) &
                                    _mm512_mask_cmp_pd_mask(lanes, yv, vhi, _CMP_LT_OQ);
                _mm256_storeu_si256(reinterpret_cast<__m256i*>(near + nn), _mm256_maskz_compress_epi32(in, idx));
                nn += __builtin_popcount(in);
            }
        }
#else
        if (grains)
            for (std::int32_t q = i0; q < i1; ++q) {
                const std::int32_t i = grains[q];
                near[nn] = i;
                nn += (c.y[i] >= lo) & (c.y[i] < hi);
            }
        else
            for (std::int32_t i = i0; i < i1; ++i) {
                near[nn] = i;
                nn += (c.y[i] >= lo) & (c.y[i] < hi);
            }
#endif
        // The near grains' cells, each computed once: the prefetches below read them ahead.
        int cells[kChunk];
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        {   // BaseBins::cell_of eight grains at a time: the same products, truncations and clamps
            // (the zero-masking conversions with every lane set: GCC 12 warns of the plain forms')
            const __m512d inv_w = _mm512_set1_pd(b.inv_cell_width), inv_h = _mm512_set1_pd(b.inv_cell_height);
            const __m512d bottom = _mm512_set1_pd(b.grid_bottom), top = _mm512_set1_pd(b.grid_top),
                          base_y = _mm512_set1_pd(c.base_y);
            const __m256i last_col = _mm256_set1_epi32(b.n_columns - 1), last_row = _mm256_set1_epi32(b.n_rows - 1),
                          columns = _mm256_set1_epi32(b.n_columns), outside = _mm256_set1_epi32(-1);
            for (std::int32_t q = 0; q < nn; q += 8) {
                const __mmask8 lanes = nn - q >= 8 ? __mmask8(0xff) : __mmask8((1u << (nn - q)) - 1u);
                const __m256i idx = _mm256_maskz_loadu_epi32(lanes, near + q);
                const __m512d xv = _mm512_mask_i32gather_pd(_mm512_setzero_pd(), lanes, idx, c.x, 8);
                const __m512d yrel =
                    _mm512_sub_pd(_mm512_mask_i32gather_pd(_mm512_setzero_pd(), lanes, idx, c.y, 8), base_y);
                const __mmask8 in = _mm512_cmp_pd_mask(yrel, bottom, _CMP_GE_OQ) & _mm512_cmp_pd_mask(yrel, top, _CMP_LT_OQ);
                __m256i col = _mm512_maskz_cvttpd_epi32(0xff, _mm512_mul_pd(xv, inv_w));
                col = _mm256_min_epi32(_mm256_max_epi32(col, _mm256_setzero_si256()), last_col);
                const __m256i row =
                    _mm256_min_epi32(_mm512_maskz_cvttpd_epi32(0xff, _mm512_mul_pd(_mm512_sub_pd(yrel, bottom), inv_h)), last_row);
                const __m256i cell = _mm256_add_epi32(col, _mm256_mullo_epi32(columns, row));
                _mm256_mask_storeu_epi32(cells + q, lanes, _mm256_mask_blend_epi32(in, outside, cell));
            }
        }
#else
        for (std::int32_t q = 0; q < nn; ++q) cells[q] = b.cell_of(c.x[near[q]], c.y[near[q]] - c.base_y);
#endif
        for (std::int32_t q = 0; q < nn; ++q) {   // pass 1
            // Wide bases (10^5 cells and more, 30 paper widths) are out of the caches: each near
            // grain's cell range and the disks it names are fetched a few grains ahead (two
            // stages, the second reading the range the first brought in); about 10 % at 300
            // paper widths, 2 % slower at one, so only there.  Prefetches change no value.
            if (wide && q + 16 < nn && cells[q + 16] >= 0) __builtin_prefetch(cell_range + cells[q + 16]);
            if (wide && q + 8 < nn && cells[q + 8] >= 0) {
                __builtin_prefetch(scan_x + cell_range[cells[q + 8]].begin);
                __builtin_prefetch(scan_y + cell_range[cells[q + 8]].begin);
            }
            const std::int32_t i = near[q];
            const double xi = c.x[i], yrel = c.y[i] - c.base_y;
            const int cell = cells[q];
            if (cell < 0) continue;   // a grain at the band's edge that rounding put just outside
            const double rc = range_factor * 0.5 * (diameter_of<Uniform>(c, i) + sb);
            const double rc2 = rc * rc;
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
            // The cell's candidates eight at a time (the last vector masked; a fixed count of
            // vectors, for a trip count the branch predictor knows, was slower), the scalar loop's arithmetic
            // lane by lane, the kept ones packed (vcompress) at the count.  A block is flushed
            // when a vector might not fit; where the blocks end does not change the sums, which
            // pass 3 makes in order across blocks.
            {
                const BaseBins::Range range = cell_range[cell];
                const std::int32_t k_begin = range.begin, count = range.end - k_begin;
                const __m512d vxi = _mm512_set1_pd(xi), vyrel = _mm512_set1_pd(yrel), vrc2 = _mm512_set1_pd(rc2);
                const __m512d vwidth = _mm512_set1_pd(width), hw = _mm512_set1_pd(half_w),
                              neg_hw = _mm512_set1_pd(-half_w);
                const __m256i grain_i = _mm256_set1_epi32(i);
                const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                for (std::int32_t off = 0; off < count; off += 8) {
                    const std::int32_t left = count - off;
                    const __mmask8 lanes =
                        left >= 8 ? __mmask8(0xff) : (left <= 0 ? __mmask8(0) : __mmask8((1u << left) - 1u));
                    const std::int32_t k = k_begin + off;
                    __m512d dx = _mm512_sub_pd(vxi, _mm512_maskz_loadu_pd(lanes, scan_x + k));
                    const __mmask8 above = _mm512_cmp_pd_mask(dx, hw, _CMP_GT_OQ);
                    const __mmask8 below = _mm512_cmp_pd_mask(dx, neg_hw, _CMP_LT_OQ);
                    dx = _mm512_mask_sub_pd(dx, above, dx, vwidth);
                    dx = _mm512_mask_add_pd(dx, below, dx, vwidth);
                    const __m512d dy = _mm512_sub_pd(vyrel, _mm512_maskz_loadu_pd(lanes, scan_y + k));
                    const __m512d rr = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
                    const __mmask8 kept = _mm512_mask_cmp_pd_mask(lanes, rr, vrc2, _CMP_LT_OQ);
                    if (blk.m > blk.kSize - 8) blk.flush(law, c, u, worst, base_fy, base_fdy, base_fty);
                    const std::int32_t m = blk.m;
                    _mm256_storeu_si256(reinterpret_cast<__m256i*>(blk.grain + m), grain_i);
                    _mm256_storeu_si256(reinterpret_cast<__m256i*>(blk.cand + m),
                                        _mm256_maskz_compress_epi32(kept, _mm256_add_epi32(_mm256_set1_epi32(k), iota)));
                    _mm512_storeu_pd(blk.dx + m, _mm512_maskz_compress_pd(kept, dx));
                    _mm512_storeu_pd(blk.dy + m, _mm512_maskz_compress_pd(kept, dy));
                    _mm512_storeu_pd(blk.rr + m, _mm512_maskz_compress_pd(kept, rr));
                    blk.m = m + __builtin_popcount(kept);
                }
            }
#else
            // The block's count in a register, written back only for a flush: kept in blk.m, its
            // store and reload made a dependency through memory from each candidate to the next.
            std::int32_t m = blk.m;
            for (std::int32_t k = cell_range[cell].begin, k_end = cell_range[cell].end; k < k_end; ++k) {
                double dx = xi - scan_x[k];
                if (dx > half_w) dx -= width;
                else if (dx < -half_w) dx += width;
                const double dy = yrel - scan_y[k];
                const double rr = dx * dx + dy * dy;
                blk.grain[m] = i;
                blk.cand[m] = k;
                blk.dx[m] = dx;
                blk.dy[m] = dy;
                blk.rr[m] = rr;
                m += (rr < rc2);
                if (m == blk.kSize) {
                    blk.m = m;
                    blk.flush(law, c, u, worst, base_fy, base_fdy, base_fty);
                    m = 0;
                }
            }
            blk.m = m;
#endif
        }
    }
    blk.flush(law, c, u, worst, base_fy, base_fdy, base_fty);
}

template <class Law, bool Damping, bool Tangential, bool Uniform>
void compute_contact_forces(ForceContext& c) {
    const Law law = make_law<Law>(c);
    double u = 0.0;
    double worst = law.min_distance(1.0);   // smallest r/sigma below the limit seen so far

    // The names in parentheses: no argument-dependent lookup, so the copy in sawflow::soft::avx512
    // calls its own loops, not those of sawflow::soft (where ForceContext lives).
    if (c.periodic_y) (grain_contacts<Law, Damping, Tangential, Uniform, true>)(law, c, u, worst);
    else (grain_contacts<Law, Damping, Tangential, Uniform, false>)(law, c, u, worst);

    double base_fy = 0.0, base_fdy = 0.0, base_fty = 0.0;
    if (c.base && !c.base->empty())
        (base_contacts<Law, Damping, Tangential, Uniform>)(law, c, u, worst, base_fy, base_fdy, base_fty, 0,
                                                         static_cast<std::int32_t>(c.n));
    c.potential_elastic = u;
    c.base_force_y = base_fy;
    c.base_dissipative_y = base_fdy;
    c.base_tangential_y = base_fty;
    c.overlap_ratio = worst;
}
