/* probe: query a trained IM-PINN checkpoint at points.
     build/probe CKPT [points.csv]
   points.csv holds "u,v,t" lines (t in physical time units; '#' lines and a "u,v,t" header are
   skipped). Without a file, a 5 x 5 grid at t = 0, T/2 and T is probed (a marching model: T is
   the end of its trained windows, and later times are refused). Prints CSV:
     u,v,t,U,V,U_t,V_t,lap_U,lap_V,z,z_u,z_v,sqrt_g,K,H
   Every line is validated before anything is printed. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void usage(FILE *f)
{
    fprintf(f, "usage: probe CKPT [points.csv]\n"
               "  Prints u,v,t,U,V,U_t,V_t,lap_U,lap_V,z,z_u,z_v,sqrt_g,K,H as CSV.\n"
               "  points.csv: one 'u,v,t' per line, u and v in [0,1], t in [0,T].\n");
}

/* Reads "u,v,t" lines into a growing array; returns the count or -1 with a message. */
static long read_points(const char *path, double T, double **out)
{
    FILE *f = fopen(path, "r");
    char line[1024];
    long n = 0, cap = 0, lineno = 0;
    double *pts = NULL;
    if (!f) {
        fprintf(stderr, "probe: %s: cannot open\n", path);
        return -1;
    }
    while (fgets(line, sizeof line, f)) {
        double x[3];
        char *p = line, *end;
        int k;
        ++lineno;
        if (!strchr(line, '\n') && !feof(f)) {
            fprintf(stderr, "probe: %s:%ld: line longer than 1023 characters\n", path, lineno);
            goto fail;
        }
        while (*p == ' ' || *p == '\t') ++p;
        if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0' || strncmp(p, "u,v,t", 5) == 0)
            continue;
        for (k = 0; k < 3; ++k) {
            x[k] = strtod(p, &end);
            if (end == p || !(x[k] - x[k] == 0)) {
                fprintf(stderr, "probe: %s:%ld: value %d is not a finite number\n", path, lineno,
                        k + 1);
                goto fail;
            }
            p = end;
            while (*p == ' ' || *p == '\t') ++p;
            if (k < 2) {
                if (*p != ',') {
                    fprintf(stderr, "probe: %s:%ld: expected 'u,v,t'\n", path, lineno);
                    goto fail;
                }
                ++p;
            }
        }
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') ++p;
        if (*p) {
            fprintf(stderr, "probe: %s:%ld: trailing characters after t\n", path, lineno);
            goto fail;
        }
        if (x[0] < 0 || x[0] > 1 || x[1] < 0 || x[1] > 1 || x[2] < 0 || x[2] > T) {
            fprintf(stderr, "probe: %s:%ld: point (%g, %g, %g) outside [0,1]^2 x [0,%g]\n", path,
                    lineno, x[0], x[1], x[2], T);
            goto fail;
        }
        if (n == cap) {
            double *grown;
            cap = cap ? 2 * cap : 256;
            grown = (double *)realloc(pts, (size_t)cap * 3 * sizeof(double));
            if (!grown) {
                fprintf(stderr, "probe: out of memory\n");
                goto fail;
            }
            pts = grown;
        }
        memcpy(pts + 3 * n, x, sizeof x);
        ++n;
    }
    fclose(f);
    *out = pts;
    return n;
fail:
    fclose(f);
    free(pts);
    return -1;
}

int main(int argc, char **argv)
{
    impinn_pinn *pinn = NULL;
    impinn_error err;
    impinn_prediction *res;
    double *pts = NULL, T;
    long n, i;
    if (argc >= 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h"))) {
        usage(stdout);
        return 0;
    }
    if (argc < 2 || argc > 3 || argv[1][0] == '-') {
        usage(stderr);
        return 2;
    }
    if (impinn_pinn_load(&pinn, argv[1], &err) != IMPINN_OK) {
        fprintf(stderr, "probe: %s\n", err.message);
        return 1;
    }
    T = impinn_pinn_scene(pinn)->T;
    {   /* a marching model answers up to the end of its trained windows */
        impinn_window_info w;
        if (impinn_pinn_window(pinn, &w, NULL) == IMPINN_OK) T = w.horizon;
    }
    if (argc == 3) {
        n = read_points(argv[2], T, &pts);
        if (n < 0) {
            impinn_pinn_destroy(pinn);
            return 1;
        }
    } else {
        int a, b, c;
        n = 75;
        pts = (double *)malloc(75 * 3 * sizeof(double));
        if (!pts) return 1;
        for (c = 0; c < 3; ++c)
            for (b = 0; b < 5; ++b)
                for (a = 0; a < 5; ++a) {
                    double *x = pts + 3 * (c * 25 + b * 5 + a);
                    x[0] = a / 4.0;
                    x[1] = b / 4.0;
                    x[2] = c * T / 2.0;
                }
    }
    res = (impinn_prediction *)malloc((size_t)(n > 0 ? n : 1) * sizeof *res);
    if (!res || impinn_pinn_predict(pinn, (size_t)n, pts, 1, res, &err) != IMPINN_OK) {
        fprintf(stderr, "probe: %s\n", res ? err.message : "out of memory");
        return 1;
    }
    printf("u,v,t,U,V,U_t,V_t,lap_U,lap_V,z,z_u,z_v,sqrt_g,K,H\n");
    for (i = 0; i < n; ++i) {
        const double *x = pts + 3 * i;
        impinn_geom g;
        impinn_geometry(impinn_pinn_scene(pinn), x[0], x[1], &g);
        printf("%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
               x[0], x[1], x[2], res[i].U, res[i].V, res[i].U_t, res[i].V_t, res[i].lap_U,
               res[i].lap_V, g.z, g.zu, g.zv, g.sqrt_g, g.K, g.H);
    }
    free(res);
    free(pts);
    impinn_pinn_destroy(pinn);
    return 0;
}
