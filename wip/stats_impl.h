/* ------------------------------------------------------------------------------------------
   Metrics, continued: pattern statistics
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF impinn_result impinn_radial_spectrum(const double *f, int n, double *A, int *count,
                                                impinn_error *err)
{
    /* Real input: only kx = 0..n/2 is computed; F(-kx, -ky) = conj F(kx, ky), so a mode with
       0 < kx < n/2 also stands for its mirror (-kx, -ky), which lies on the same ring. */
    const int h = n / 2, nkx = n / 2 + 1;
    size_t np, p;
    double *cs, *sn, *gr, *gi, *sum, mean = 0.0;
    int i, j, kx, q, *cnt;
    if (!f || !A)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_radial_spectrum: NULL argument");
    if (n < 2 || n > 2048)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_radial_spectrum: n = %d (need 2..2048)", n);
    np = (size_t)n * (size_t)n;
    for (p = 0; p < np; ++p) mean += f[p];
    if (!impinn__finite(mean))
        return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_radial_spectrum: field holds NaN/Inf");
    mean /= (double)np;
    cs = IMPINN__CAST(double *, impinn__calloc((size_t)n * 2, sizeof(double)));
    gr = IMPINN__CAST(double *, impinn__calloc((size_t)n * nkx * 2, sizeof(double)));
    sum = IMPINN__CAST(double *, impinn__calloc((size_t)h + 1, sizeof(double)));
    cnt = IMPINN__CAST(int *, impinn__calloc((size_t)h + 1, sizeof(int)));
    if (!cs || !gr || !sum || !cnt) {
        IMPINN_FREE(cs), IMPINN_FREE(gr), IMPINN_FREE(sum), IMPINN_FREE(cnt);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_radial_spectrum: out of memory");
    }
    sn = cs + n;
    gi = gr + (size_t)n * nkx;
    for (i = 0; i < n; ++i) {
        cs[i] = cos(2.0 * IMPINN__PI * i / n);
        sn[i] = sin(2.0 * IMPINN__PI * i / n);
    }
    /* Rows: G_j(kx) = sum_i f_ij e^{-2 pi i kx i / n}, stored [j][kx]. */
    for (j = 0; j < n; ++j) {
        const double *row = f + (size_t)j * n;
        for (kx = 0; kx < nkx; ++kx) {
            double re = 0.0, im = 0.0;
            int m = 0; /* kx * i mod n */
            for (i = 0; i < n; ++i) {
                double x = row[i] - mean;
                re += x * cs[m];
                im -= x * sn[m];
                m += kx;
                if (m >= n) m -= n;
            }
            gr[(size_t)j * nkx + kx] = re;
            gi[(size_t)j * nkx + kx] = im;
        }
    }
    /* Columns: F(kx, ky) = sum_j G_j(kx) e^{-2 pi i ky j / n}; P = |F|^2 / n^4 into its ring. */
    for (q = 0; q <= h; ++q) sum[q] = 0.0, cnt[q] = 0;
    for (q = 0; q < n; ++q) {
        const int ky = q <= h ? q : q - n;
        for (kx = 0; kx < nkx; ++kx) {
            double re = 0.0, im = 0.0;
            int m = 0, ring, mult = (kx == 0 || 2 * kx == n) ? 1 : 2;
            ring = (int)floor(sqrt((double)kx * kx + (double)ky * ky) + 0.5);
            if (ring < 1 || ring > h) continue;
            for (j = 0; j < n; ++j) { /* (a + i b)(cos - i sin) */
                double a = gr[(size_t)j * nkx + kx], b = gi[(size_t)j * nkx + kx];
                re += a * cs[m] + b * sn[m];
                im += b * cs[m] - a * sn[m];
                m += q;
                if (m >= n) m -= n;
            }
            sum[ring] += mult * (re * re + im * im) / ((double)np * (double)np);
            cnt[ring] += mult;
        }
    }
    A[0] = 0.0;
    if (count) count[0] = 0;
    for (q = 1; q <= h; ++q) {
        A[q] = cnt[q] > 0 ? sum[q] / cnt[q] : 0.0;
        if (count) count[q] = cnt[q];
    }
    IMPINN_FREE(cs), IMPINN_FREE(gr), IMPINN_FREE(sum), IMPINN_FREE(cnt);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF double impinn_spectrum_peak(const double *A, int kmax)
{
    int k, best = 0;
    double d = 0.0;
    if (!A || kmax < 1) return 0.0;
    for (k = 1; k <= kmax; ++k)
        if (A[k] > 0.0 && (best == 0 || A[k] > A[best])) best = k;
    if (best == 0) return 0.0;
    if (best > 1 && best < kmax) { /* vertex of the parabola through the three rings */
        double am = A[best - 1], a0 = A[best], ap = A[best + 1], c = am - 2.0 * a0 + ap;
        if (c < 0.0) d = 0.5 * (am - ap) / c;
        if (d > 0.5) d = 0.5;
        if (d < -0.5) d = -0.5;
    }
    return best + d;
}

IMPINN_DEF impinn_result impinn_pattern_statistics(const double *V, const impinn_metric_grid *g,
                                                   double threshold, impinn_pattern_stats *out,
                                                   impinn_error *err)
{
    impinn_pattern_stats st;
    double sw = 0.0, swv = 0.0, swd = 0.0, above = 0.0, *A, total = 0.0, peak = 0.0, big;
    size_t p, np;
    int h, k, kc, *cnt;
    impinn_result r;
    if (!V || !g || !g->w || !out)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pattern_statistics: NULL argument");
    if (g->n > 2048)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pattern_statistics: grid n = %d (the spectrum needs <= 2048)",
                            g->n);
    np = (size_t)g->n * (size_t)g->n;
    memset(&st, 0, sizeof st);
    st.min = st.max = V[0];
    for (p = 0; p < np; ++p) {
        sw += g->w[p];
        swv += g->w[p] * V[p];
        if (V[p] > threshold) above += g->w[p];
        if (V[p] < st.min) st.min = V[p];
        if (V[p] > st.max) st.max = V[p];
    }
    if (!impinn__finite(swv))
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_pattern_statistics: field holds NaN/Inf");
    st.mean = swv / sw;
    for (p = 0; p < np; ++p) swd += g->w[p] * (V[p] - st.mean) * (V[p] - st.mean);
    st.std = sqrt(swd / sw);
    st.threshold = threshold;
    st.area_fraction = above / sw;
    h = g->n / 2;
    A = IMPINN__CAST(double *, impinn__calloc((size_t)h + 1, sizeof(double)));
    cnt = IMPINN__CAST(int *, impinn__calloc((size_t)h + 1, sizeof(int)));
    if (!A || !cnt) {
        IMPINN_FREE(A), IMPINN_FREE(cnt);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pattern_statistics: out of memory");
    }
    r = impinn_radial_spectrum(V, g->n, A, cnt, err);
    if (r != IMPINN_OK) {
        IMPINN_FREE(A), IMPINN_FREE(cnt);
        return r;
    }
    for (k = 1; k <= h; ++k) total += A[k] * cnt[k]; /* ring totals: mean times modes */
    big = fabs(st.max) > fabs(st.min) ? fabs(st.max) : fabs(st.min);
    /* A field constant up to round-off has no pattern (its spectrum is rounding noise). */
    st.wavenumber = total > (1e-12 * big) * (1e-12 * big) ? impinn_spectrum_peak(A, h) : 0.0;
    st.wavelength = st.wavenumber > 0.0 ? 1.0 / st.wavenumber : 0.0;
    kc = (int)floor(st.wavenumber + 0.5);
    for (k = kc - 1; kc > 0 && k <= kc + 1; ++k)
        if (k >= 1 && k <= h) peak += A[k] * cnt[k];
    st.peak_fraction = kc > 0 ? peak / total : 0.0;
    IMPINN_FREE(A), IMPINN_FREE(cnt);
    *out = st;
    impinn__ok(err);
    return IMPINN_OK;
}
