/* own_surface: the geometry of a surface of your own. impinn_geometry_from_height takes the
   height jet h = (z, z_u, z_v, z_uu, z_uv, z_vv) of any graph surface z(u, v) at a point and
   returns the metric, the Laplace-Beltrami coefficient and the curvatures there (impinn.h
   section 4): the formulas the solvers use on a scene's cloth. Here a Gaussian bump
       z = a exp(-r^2 / (2 s^2)),  r^2 = (u - 1/2)^2 + (v - 1/2)^2,
   is printed from its top down its flank, checked at the top against the closed forms
   K = a^2 / s^4 and H = -a / s^2, and its total curvature is integrated with sqrt(det g) as
   the area element: Gauss-Bonnet makes it 0 for a surface that is flat at the square's edges.
   The solvers take a scene (wrinkles, GRF, sag: scene_string.c), not a height function.
   usage: build/own_surface [--amplitude A] [--width S]
   Siblings: geometry.c (a scene's statistics and maps), scene_string.c (a scene from text). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

typedef struct bump {
    double a, s; /* height at the top and width, parametric units */
} bump;

/* The bump's height jet at (u, v) in closed form: what impinn_height gives for a scene. */
static void bump_height(const bump *b, double u, double v, double h[6])
{
    const double x = u - 0.5, y = v - 0.5, s2 = b->s * b->s;
    const double z = b->a * exp(-(x * x + y * y) / (2.0 * s2));
    h[0] = z;
    h[1] = -z * x / s2, h[2] = -z * y / s2;                       /* z_u, z_v */
    h[3] = z * (x * x / s2 - 1.0) / s2, h[5] = z * (y * y / s2 - 1.0) / s2; /* z_uu, z_vv */
    h[4] = z * x * y / (s2 * s2);                                 /* z_uv */
}

int main(int argc, char **argv)
{
    const int n = 400; /* the quadrature grid: n x n cell centres */
    const double rs[6] = {0.0, 0.5, 1.0, 1.5, 2.0, 3.0}; /* distances from the top, in s */
    bump b = {0.1, 0.1};
    double h[6], total_K = 0.0, abs_K = 0.0, area = 0.0;
    impinn_geom g;
    int i, j;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[++i] : NULL;
        int ok;
        if (!strcmp(a, "--help") || !strcmp(a, "-h"))
            return printf("usage: own_surface [--amplitude A] [--width S]\n"
                          "  --amplitude A  height of the bump (default 0.1)\n"
                          "  --width S      its width, at most 0.12 so that the edges are "
                          "flat (default 0.1)\n"), 0;
        else if (!strcmp(a, "--amplitude")) ok = ex_number("own_surface", a, v, -1, 1, &b.a);
        else if (!strcmp(a, "--width")) ok = ex_number("own_surface", a, v, 0.02, 0.12, &b.s);
        else return fprintf(stderr, "own_surface: unknown option '%s' (see --help)\n", a), 2;
        if (!ok) return 2;
    }
    printf("own_surface: a bump of height %g and width %g\n", b.a, b.s);
    printf("  r/s       z         sqrt(det g)   K            H\n");
    for (i = 0; i < 6; ++i) { /* along the u axis through the top */
        bump_height(&b, 0.5 + rs[i] * b.s, 0.5, h);
        impinn_geometry_from_height(h, &g);
        printf("  %-8g  %-8.5f  %-12.6f  %-11.5g  %.5g\n", rs[i], g.z, g.sqrt_g, g.K, g.H);
    } /* K > 0 inside r = s, a dome; 0 at the inflection r = s; < 0 on the saddle-like flank */
    bump_height(&b, 0.5, 0.5, h);
    impinn_geometry_from_height(h, &g);
    printf("own_surface: at the top K = %.6g (a^2/s^4 = %.6g), H = %.6g (-a/s^2 = %.6g)\n", g.K,
           b.a * b.a / pow(b.s, 4), g.H, -b.a / (b.s * b.s));

    /* Midpoint rule with dM = sqrt(det g) du dv, as impinn_metric_grid weighs its cells. */
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            bump_height(&b, (i + 0.5) / n, (j + 0.5) / n, h);
            impinn_geometry_from_height(h, &g);
            area += g.sqrt_g / ((double)n * n);
            total_K += g.K * g.sqrt_g / ((double)n * n);
            abs_K += fabs(g.K) * g.sqrt_g / ((double)n * n);
        }
    printf("own_surface: area %.6f; total curvature int K dM = %.2e of int |K| dM = %.4g "
           "(Gauss-Bonnet: 0)\n", area, total_K, abs_K);
    return 0;
}
