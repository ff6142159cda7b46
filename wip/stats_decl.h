/* ==========================================================================================
   Metrics, continued: pattern statistics. At late times a Gray-Scott labyrinth moves, and a
   copy shifted by half a wavelength has a relative L2 error near 1 although it is the same
   pattern; these numbers compare patterns instead of points. All live on an
   impinn_metric_grid (n x n cell centres, weights w = sqrt(det g) / n^2, see Metrics):
     mean          = sum w V / sum w                  (= int V dM / area)
     std           = sqrt( sum w (V - mean)^2 / sum w )
     area_fraction = sum over V > threshold of w / sum w   (a fraction of the surface area)
   The spectrum is over the parametric square, the grid read as an n x n image (unweighted):
     f_ij = V_ij - (1/n^2) sum V,   F(kx, ky) = sum_ij f_ij exp(-2 pi i (kx i + ky j) / n)
     kx, ky integers in (-n/2, n/2] (cycles per unit side),  P(kx, ky) = |F|^2 / n^4,
     so sum over all modes of P = (1/n^2) sum f^2 (Parseval: the unweighted variance).
     Ring kappa = 1..n/2 holds the modes with round(sqrt(kx^2 + ky^2)) = kappa; the radially
     averaged power spectrum is A(kappa) = (sum of P over the ring) / (modes in the ring).
     Dominant wavenumber: kappa* = argmax A, refined by the vertex of the parabola through
     A(kappa* - 1), A(kappa*), A(kappa* + 1):  d = (A- - A+) / (2 (A- - 2 A0 + A+)), |d| <= 1/2
     (no refinement at kappa* = 1 or n/2); wavelength = 1 / (kappa* + d), parametric units.
   The DFT is plain (separable, O(n^3)): n = 256 takes ~0.1 s. It treats the square as
   periodic: a field that differs at opposite edges leaks some power into the low rings
   (~1/kappa^2), which a pattern's peak dominates. The wavelength is parametric: on the
   surface, lengths are stretched by up to sqrt(det g) along the slope.
   ========================================================================================== */

typedef struct impinn_pattern_stats {
    double mean, std;        /* manifold-weighted mean and standard deviation of the field */
    double min, max;         /* over the grid */
    double threshold;        /* the threshold of area_fraction */
    double area_fraction;    /* fraction of the surface area where the field > threshold */
    double wavenumber;       /* kappa* + d, cycles per unit parametric length; 0: none */
    double wavelength;       /* 1 / wavenumber, parametric units; 0 when the field is constant
                                (spectral power <= (1e-12 max |V|)^2: round-off only) */
    double peak_fraction;    /* power in rings round(kappa*) +- 1 / power in rings 1..n/2 */
} impinn_pattern_stats;

/* The radially averaged power spectrum of f (n x n values, f[j*n + i] at column i, row j, as
   on a metric grid) into A[0..n/2] (A[0] = 0: the mean is removed) and, when count is
   non-NULL, the number of modes in each ring into count[0..n/2]. n in 2..2048. Allocates
   O(n^2) scratch and frees it. Thread safe. Errors: ARGUMENT (NULL, n out of range), NUMERIC
   (f holds NaN/Inf), NOMEM; on error A and count are unchanged. */
IMPINN_DEF impinn_result impinn_radial_spectrum(const double *f, int n, double *A, int *count,
                                                impinn_error *err);

/* The dominant wavenumber of a ring spectrum A[0..kmax] (argmax over 1..kmax, refined by the
   parabola above); 0 when every A[1..kmax] is 0 or kmax < 1. Pure function. */
IMPINN_DEF double impinn_spectrum_peak(const double *A, int kmax);

/* Mean, std, min, max, area fraction (field > threshold) and dominant wavelength of the field
   V on the grid g (g->n^2 values; g->n <= 2048 for the spectrum). Thread safe. Errors:
   ARGUMENT (NULL, g->n > 2048), NUMERIC (NaN/Inf in V), NOMEM; on error *out is unchanged. */
IMPINN_DEF impinn_result impinn_pattern_statistics(const double *V, const impinn_metric_grid *g,
                                                   double threshold, impinn_pattern_stats *out,
                                                   impinn_error *err);
