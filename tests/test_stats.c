/* Pattern statistics: moments and area fractions of cosine patterns against closed forms, the
   dominant wavelength of stripes, oblique and superposed waves of known wavelength, the ring
   spectrum against a direct O(n^4) DFT and Parseval, manifold weighting against a 1D
   integral, bad arguments. */

/* V = a + b cos(2 pi (kx u + ky v) + phase) on the grid. */
static void stats_wave(const impinn_metric_grid *g, double a, double b, int kx, int ky,
                       double phase, double *V)
{
    size_t p, np = (size_t)g->n * g->n;
    for (p = 0; p < np; ++p)
        V[p] = a + b * cos(2.0 * IMPINN__PI * (kx * g->u[p] + ky * g->v[p]) + phase);
}

static void stats_moments_of_a_cosine_stripe_match_closed_forms(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    impinn_pattern_stats st;
    double *V;
    const int n = 240, m = 5;
    impinn_scene_init_flat(&sc); /* flat: equal weights */
    CHECK(impinn_metric_grid_create(&g, &sc, n, NULL) == IMPINN_OK);
    V = (double *)malloc(sizeof(double) * n * n);
    stats_wave(&g, 0.2, 0.1, m, 0, 0.3, V);
    /* Sums of cos and cos^2 over equispaced cell centres are exact for 0 < 2m < n:
       mean a, std |b| / sqrt(2). */
    CHECK(impinn_pattern_statistics(V, &g, 0.25, &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.mean, 0.2, 1e-12);
    CHECK_NEAR(st.std, 0.1 / sqrt(2.0), 1e-12);
    CHECK_NEAR(st.max, 0.3, 1e-4);
    CHECK_NEAR(st.min, 0.1, 1e-4);
    /* V > a + b/2 where cos > 1/2: a fraction arccos(1/2) / pi = 1/3 of every period; the grid
       misplaces at most one cell column at each of the 2m crossings. */
    CHECK_NEAR(st.threshold, 0.25, 0);
    CHECK_NEAR(st.area_fraction, 1.0 / 3.0, 2.0 * m / n);
    CHECK(impinn_pattern_statistics(V, &g, 0.2 - 0.1 * sqrt(0.5), &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.area_fraction, 0.75, 2.0 * m / n); /* arccos(-1/sqrt 2) / pi */
    CHECK(impinn_pattern_statistics(V, &g, 1.0, &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.area_fraction, 0.0, 0);
    CHECK(impinn_pattern_statistics(V, &g, 0.0, &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.area_fraction, 1.0, 1e-15);
    free(V);
    impinn_metric_grid_destroy(&g);
}

static void stats_wavelength_of_known_waves_is_exact(void)
{
    /* Every wave vector here has integer components and integer length, so all power lies in
       one ring and its neighbours hold none: the parabola leaves kappa* as it is. */
    static const int ring10[8][2] = {{10, 0}, {0, 10}, {6, 8}, {8, 6},
                                     {-6, 8}, {-8, 6}, {8, -6}, {6, -8}};
    impinn_scene flat, cloth;
    impinn_metric_grid g;
    impinn_pattern_stats st;
    impinn_rng rng;
    const int sizes[3] = {128, 127, 64};
    int s, w;
    impinn_scene_init_flat(&flat);
    impinn_scene_init_cloth(&cloth, NULL);
    impinn_rng_seed(&rng, 5);
    for (s = 0; s < 3; ++s) {
        const int n = sizes[s];
        double *V = (double *)malloc(sizeof(double) * n * n), *W;
        size_t p;
        /* the curved cloth's weights do not enter the spectrum (parametric square) */
        CHECK(impinn_metric_grid_create(&g, s == 1 ? &cloth : &flat, n, NULL) == IMPINN_OK);
        stats_wave(&g, 0.2, 0.1, 10, 0, 0.7, V);
        CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, NULL) == IMPINN_OK);
        CHECK_NEAR(st.wavelength, 0.1, 1e-12);
        CHECK_NEAR(st.wavenumber, 10.0, 1e-12);
        CHECK_NEAR(st.peak_fraction, 1.0, 1e-12);
        stats_wave(&g, 0.2, 0.1, 6, -8, 2.0, V); /* oblique: |(6, -8)| = 10 */
        CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, NULL) == IMPINN_OK);
        CHECK_NEAR(st.wavelength, 0.1, 1e-12);
        /* an isotropic labyrinth stand-in: eight directions of |k| = 10, random phases */
        W = (double *)malloc(sizeof(double) * n * n);
        for (p = 0; p < (size_t)n * n; ++p) V[p] = 0.0;
        for (w = 0; w < 8; ++w) {
            stats_wave(&g, 0.0, 0.05, ring10[w][0], ring10[w][1],
                       2.0 * IMPINN__PI * impinn_rng_uniform(&rng), W);
            for (p = 0; p < (size_t)n * n; ++p) V[p] += W[p];
        }
        CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, NULL) == IMPINN_OK);
        CHECK_NEAR(st.wavelength, 0.1, 1e-12);
        /* a checkerboard of period 1/12 in u and v: |(12, 0)| = |(0, 12)| = 12 */
        stats_wave(&g, 0.0, 0.1, 12, 0, 0.0, V);
        stats_wave(&g, 0.0, 0.1, 0, 12, 1.0, W);
        for (p = 0; p < (size_t)n * n; ++p) V[p] += W[p];
        CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, NULL) == IMPINN_OK);
        CHECK_NEAR(st.wavelength, 1.0 / 12.0, 1e-12);
        free(V), free(W);
        impinn_metric_grid_destroy(&g);
    }
}

static void stats_wavelength_between_rings_is_interpolated(void)
{
    /* |(7, 7)| = 9.90: the power sits in ring 10 alone, so kappa* = 10 (within a ring);
       a stripe of 10.5 cycles leaks into rings 10 and 11 and the parabola lands between. */
    impinn_scene sc;
    impinn_metric_grid g;
    impinn_pattern_stats st;
    const int n = 256;
    double *V = (double *)malloc(sizeof(double) * n * n);
    size_t p;
    impinn_scene_init_flat(&sc);
    CHECK(impinn_metric_grid_create(&g, &sc, n, NULL) == IMPINN_OK);
    stats_wave(&g, 0.0, 1.0, 7, 7, 0.0, V);
    CHECK(impinn_pattern_statistics(V, &g, 0.0, &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.wavenumber, 7.0 * sqrt(2.0), 0.5);
    for (p = 0; p < (size_t)n * n; ++p) V[p] = cos(2.0 * IMPINN__PI * 10.5 * g.u[p]);
    CHECK(impinn_pattern_statistics(V, &g, 0.0, &st, NULL) == IMPINN_OK);
    CHECK(st.wavenumber > 10.0 && st.wavenumber < 11.0);
    CHECK_NEAR(st.wavenumber, 10.5, 0.3);
    free(V);
    impinn_metric_grid_destroy(&g);
}

static void stats_ring_spectrum_matches_a_direct_dft_and_parseval(void)
{
    const int sizes[2] = {12, 9};
    impinn_rng rng;
    int s;
    impinn_rng_seed(&rng, 11);
    for (s = 0; s < 2; ++s) {
        const int n = sizes[s], h = n / 2;
        double f[144], A[7], ref_sum[7] = {0}, mean = 0.0, var = 0.0, total = 0.0, corner = 0.0;
        int count[7], ref_cnt[7] = {0}, i, j, kx, ky, q, modes = 0;
        for (i = 0; i < n * n; ++i) f[i] = impinn_rng_normal(&rng), mean += f[i];
        mean /= n * n;
        for (i = 0; i < n * n; ++i) var += (f[i] - mean) * (f[i] - mean) / (n * n);
        CHECK(impinn_radial_spectrum(f, n, A, count, NULL) == IMPINN_OK);
        /* every mode kx, ky in (-n/2, n/2], summed directly */
        for (ky = -((n - 1) / 2); ky <= h; ++ky)
            for (kx = -((n - 1) / 2); kx <= h; ++kx) {
                double re = 0.0, im = 0.0, P;
                int ring = (int)floor(sqrt((double)(kx * kx + ky * ky)) + 0.5);
                for (j = 0; j < n; ++j)
                    for (i = 0; i < n; ++i) {
                        double ph = -2.0 * IMPINN__PI * (double)(kx * i + ky * j) / n;
                        re += (f[j * n + i] - mean) * cos(ph);
                        im += (f[j * n + i] - mean) * sin(ph);
                    }
                P = (re * re + im * im) / ((double)n * n * n * n);
                ++modes;
                total += P;
                if (ring >= 1 && ring <= h) ref_sum[ring] += P, ref_cnt[ring]++;
                else if (ring > h) corner += P;
            }
        CHECK(modes == n * n);
        CHECK_NEAR(total, var, 1e-12 * var); /* Parseval */
        CHECK_NEAR(A[0], 0.0, 0);
        for (q = 1; q <= h; ++q) {
            CHECK(count[q] == ref_cnt[q]);
            CHECK_REL(A[q], ref_sum[q] / ref_cnt[q], 1e-11, 1e-300);
            corner += A[q] * count[q];
        }
        CHECK_NEAR(corner, var, 1e-12 * var); /* the rings plus the corners hold everything */
    }
}

static void stats_area_fraction_is_manifold_weighted(void)
{
    /* z = A sin(1.5 pi u) (one wrinkle, wv = 0): W = sqrt(1 + (1.5 pi A cos(1.5 pi u))^2)
       depends on u alone, steeper near u = 0 than near u = 1/2..1. V = u: the area fraction
       with V > 1/2 is int_{1/2}^1 W du / int_0^1 W du (Simpson, 2e5 panels). */
    impinn_scene sc;
    impinn_metric_grid g;
    impinn_pattern_stats st;
    const int n = 256, N = 200000;
    const double A = 0.3, c = 1.5 * IMPINN__PI * A;
    double *V = (double *)malloc(sizeof(double) * n * n), num = 0.0, den = 0.0, ref, mean_ref;
    double numv = 0.0;
    size_t p;
    int i;
    impinn_scene_init_flat(&sc);
    sc.n_wrinkles = 1;
    sc.wrinkle[0].amplitude = A;
    sc.wrinkle[0].freq_u = 0.75;
    sc.wrinkle[0].freq_v = 0.0;
    sc.wrinkle[0].phase = 0.0;
    CHECK(impinn_scene_prepare(&sc, NULL) == IMPINN_OK);
    CHECK(impinn_metric_grid_create(&g, &sc, n, NULL) == IMPINN_OK);
    for (i = 0; i <= N; ++i) {
        double u = (double)i / N, cu = c * cos(1.5 * IMPINN__PI * u);
        double wt = (i == 0 || i == N) ? 1.0 : (i % 2 ? 4.0 : 2.0), W = sqrt(1.0 + cu * cu);
        den += wt * W;
        numv += wt * W * u;
        if (2 * i == N) num += 0.5 * wt * W; /* split the middle node between the halves */
        else if (2 * i > N) num += wt * W;
    }
    ref = num / den;
    mean_ref = numv / den;
    for (p = 0; p < (size_t)n * n; ++p) V[p] = g.u[p];
    CHECK(impinn_pattern_statistics(V, &g, 0.5, &st, NULL) == IMPINN_OK);
    CHECK(fabs(ref - 0.5) > 0.02); /* the weighting matters here */
    CHECK_NEAR(st.area_fraction, ref, 1e-5);
    CHECK_NEAR(st.mean, mean_ref, 1e-5);
    free(V);
    impinn_metric_grid_destroy(&g);
}

static void stats_constant_field_and_bad_arguments(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    impinn_pattern_stats st, keep;
    impinn_error err;
    double *V, A[3] = {7, 7, 7};
    const int n = 16;
    size_t p;
    impinn_scene_init_flat(&sc);
    CHECK(impinn_metric_grid_create(&g, &sc, n, NULL) == IMPINN_OK);
    V = (double *)malloc(sizeof(double) * n * n);
    for (p = 0; p < (size_t)n * n; ++p) V[p] = 0.3;
    CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, NULL) == IMPINN_OK);
    CHECK_NEAR(st.std, 0.0, 1e-14);
    CHECK_NEAR(st.wavelength, 0.0, 0);
    CHECK_NEAR(st.area_fraction, 1.0, 1e-15);
    memset(&keep, 0x5a, sizeof keep);
    st = keep;
    V[3] = NAN;
    CHECK(impinn_pattern_statistics(V, &g, 0.1, &st, &err) == IMPINN_ERR_NUMERIC);
    CHECK(strstr(err.message, "NaN") != NULL);
    CHECK(memcmp(&st, &keep, sizeof st) == 0);
    CHECK(impinn_pattern_statistics(NULL, &g, 0.1, &st, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pattern_statistics(V, NULL, 0.1, &st, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pattern_statistics(V, &g, 0.1, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(memcmp(&st, &keep, sizeof st) == 0);
    CHECK(impinn_radial_spectrum(V, 1, A, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, "n = 1") != NULL);
    CHECK(impinn_radial_spectrum(V, 4, A, NULL, &err) == IMPINN_ERR_NUMERIC);
    CHECK(A[0] == 7 && A[1] == 7 && A[2] == 7);
    CHECK(impinn_spectrum_peak(A, 0) == 0.0);
    A[1] = A[2] = 0.0;
    CHECK(impinn_spectrum_peak(A, 2) == 0.0);
    free(V);
    impinn_metric_grid_destroy(&g);
}

static void suite_stats(void)
{
    RUN(stats_moments_of_a_cosine_stripe_match_closed_forms);
    RUN(stats_wavelength_of_known_waves_is_exact);
    RUN(stats_wavelength_between_rings_is_interpolated);
    RUN(stats_ring_spectrum_matches_a_direct_dft_and_parseval);
    RUN(stats_area_fraction_is_manifold_weighted);
    RUN(stats_constant_field_and_bad_arguments);
}
