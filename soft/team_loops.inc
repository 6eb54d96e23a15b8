// The contact loops of the soft engine's thread team (soft/threaded_forces.hpp): thread t's
// share of the serial kernel's sums.  Included, like soft/contact_loops.inc, once into
// sawflow::soft and once into sawflow::soft::avx512 under `#pragma GCC target`
// (soft/force_kernels.cpp), after contact_loops.inc, whose base_contacts it calls (the names in
// parentheses: no argument-dependent lookup, so each copy calls its own).  No include guard, no
// includes.

// The serial kernel's grain_contacts over thread t's entries (ThreadedForces::Part::entries:
// 4 k + 2 own row + partner owned), in blocks of kBlock with its three passes.
template <class Law, bool Damping, bool Tangential, bool Uniform, bool PeriodicY>
void team_pair_pass(const Law& law, const ForceContext& c, ThreadedForces::Part& p) {
    constexpr std::int32_t kBlock = 128;
    // (The vector pass 1 stores whole vectors from the block's count on: kFilterSlack of room.)
    std::int32_t ci[kBlock + kFilterSlack], cj[kBlock + kFilterSlack], cflag[kBlock + kFilterSlack];
    double bdx[kBlock + kFilterSlack], bdy[kBlock + kFilterSlack], bsij[kBlock];
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
    double bsi[kBlock], bsj[kBlock], bdvx[kBlock], bdvy[kBlock], bwi[kBlock], bwj[kBlock];
#endif
    PairForceBlock<kBlock> f;
    const double range_factor = law.range(1.0), min_factor = law.min_distance(1.0);
    const std::uint32_t* entries = p.entries.data();
    const auto total = static_cast<std::int64_t>(p.entries.size());
    // The engine's arrays, at the grains this thread owns alone (ThreadedForces: no other thread
    // writes them, so that each grain's sum is this thread's, in the serial order).
    double *__restrict fx = c.fx, *__restrict fy = c.fy, *__restrict fdx = c.fdx, *__restrict fdy = c.fdy,
                       *__restrict torque = c.torque, *__restrict fgtx = c.fgtx, *__restrict fgty = c.fgty;
    bool overlap = false;

    std::int32_t row = -1;
    bool row_own = false;
    double fxi = 0.0, fyi = 0.0, fdxi = 0.0, fdyi = 0.0, ti = 0.0, txi = 0.0, tyi = 0.0;
    auto flush_row = [&] {
        if (row < 0 || !row_own) return;
        fx[row] += fxi;
        fy[row] += fyi;
        fdx[row] += fdxi;
        fdy[row] += fdyi;
        if constexpr (Tangential) {
            torque[row] += ti;
            fgtx[row] += txi;
            fgty[row] += tyi;
        }
    };
    for (std::int64_t q0 = 0; q0 < total; q0 += kBlock) {
        const std::int64_t q1 = std::min(total, q0 + kBlock);
#ifdef SAWFLOW_CONTACT_LOOPS_AVX512
        // Passes 1 and 2 as the serial kernel's vector ones (grain_contacts), through entries.
        const std::int32_t m = filter_entries_avx512<Uniform, PeriodicY>(
            c, range_factor, static_cast<std::int32_t>(q0), static_cast<std::int32_t>(q1), ci, cj, bdx, bdy, entries, cflag);
        gather_contacts_avx512<Uniform, Tangential>(c, m, ci, cj, bsi, bsj, bdvx, bdvy, bwi, bwj);
        for (std::int32_t q = 0; q < m; ++q) {
            PairForce pf;
            const double si = Uniform ? c.sigma_uniform : bsi[q], sj = Uniform ? c.sigma_uniform : bsj[q];
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);
            bsij[q] = 0.5 * (si + sj);
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, bdvx[q], bdvy[q],
                                                 Tangential ? bwi[q] : 0.0, Tangential ? bwj[q] : 0.0, pf);
            f.store(q, r, pf);
        }
#else
        const std::int32_t *owners = c.owners, *partners = c.partners;
        std::int32_t m = 0;
        for (std::int64_t q = q0; q < q1; ++q) {   // pass 1, as the serial kernel's
            const std::uint32_t e = entries[q];
            const auto k = static_cast<std::int32_t>(e >> 2);
            const std::int32_t i = owners[k], j = partners[k];
            double dx, dy;
            const bool kept = entry_in_range<Uniform, PeriodicY>(c, range_factor, i, j, dx, dy);
            ci[m] = i;
            cj[m] = j;
            cflag[m] = static_cast<std::int32_t>(e & 3u);
            bdx[m] = dx;
            bdy[m] = dy;
            m += kept;
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2, as the serial kernel's
            const std::int32_t i = ci[q], j = cj[q];
            PairForce pf;
            const double si = diameter_of<Uniform>(c, i), sj = diameter_of<Uniform>(c, j);
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);
            bsij[q] = 0.5 * (si + sj);
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, c.vx[i] - c.vx[j],
                                                 c.vy[i] - c.vy[j], Tangential ? c.w[i] : 0.0,
                                                 Tangential ? c.w[j] : 0.0, pf);
            f.store(q, r, pf);
        }
#endif
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3: the serial order, own grains only
            const std::int32_t i = ci[q], j = cj[q];
            if (i != row) {
                flush_row();
                row = i;
                row_own = (cflag[q] & 2) != 0;
                fxi = fyi = fdxi = fdyi = ti = txi = tyi = 0.0;
            }
            overlap = overlap || f.r[q] < min_factor * bsij[q];
            if (row_own) {
                fxi += f.fx[q];
                fyi += f.fy[q];
                fdxi += f.fdx[q];
                fdyi += f.fdy[q];
                if constexpr (Tangential) {
                    ti += f.tau_i[q];
                    txi += f.tx[q];
                    tyi += f.ty[q];
                }
            }
            if (cflag[q] & 1) {
                fx[j] -= f.fx[q];
                fy[j] -= f.fy[q];
                fdx[j] -= f.fdx[q];
                fdy[j] -= f.fdy[q];
                if constexpr (Tangential) {
                    torque[j] += f.tau_j[q];
                    fgtx[j] -= f.tx[q];
                    fgty[j] -= f.ty[q];
                }
            }
        }
    }
    flush_row();
    p.overlap = p.overlap || overlap;
}

template <class Law, bool Damping, bool Tangential, bool Uniform>
void team_contact_forces(const ForceContext& c, ThreadedForces& tf, int t) {
    const Law law = make_law<Law>(c);
    ThreadedForces::Part& p = tf.parts[static_cast<std::size_t>(t)];
    p.overlap = false;
    p.count = 0;
    // The engine's arrays start at +0 (the drift and the ledger zero them, as for the serial kernel).
    if (c.periodic_y) (team_pair_pass<Law, Damping, Tangential, Uniform, true>)(law, c, p);
    else (team_pair_pass<Law, Damping, Tangential, Uniform, false>)(law, c, p);
    if (c.base && !c.base->empty() && !p.own.empty()) {
        ForceContext local = c;
        local.base_dissipation = &p.records;
        local.base_terms = &p.terms;
        local.base_dissipation_count = 0;
        local.overlap_i = -1;
        double u = 0.0, worst = law.min_distance(1.0), fy = 0.0, fdy = 0.0, fty = 0.0;
        (base_contacts<Law, Damping, Tangential, Uniform>)(law, local, u, worst, fy, fdy, fty, 0,
                                                           static_cast<std::int32_t>(p.own.size()), p.own.data());
        p.count = local.base_dissipation_count;
        if (local.overlap_i >= 0) p.overlap = true;
    }
}
