/* embed: impinn inside a host program that owns its time loop, as a cloth animation would.
   Every frame the host advances the SFEM to the frame's time (step by step, no files) and reads
   the fields where it needs them: at markers that move over the cloth. A PINN trained in
   memory answers the same (u, v, t) queries up to its horizon. Prints one CSV line per marker
   and frame; --verify checks the frame values against a run that only counts steps; --movie
   writes the SFEM's V of every frame as an animated PNG.

   usage: build/embed [--frames N] [--frame-dt DT] [--iters N] [--verify] [--movie PATH] */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MARKERS 3
#define SFEM_DT 0.5 /* the SFEM's step; a frame's time span must be a multiple of it */
#define MOVIE 64    /* --movie: MOVIE x MOVIE cells a frame */

static void usage(FILE *f)
{
    fprintf(f, "usage: embed [--frames N] [--frame-dt DT] [--iters N] [--verify] [--movie PATH]\n"
               "  --frames N     frames after t = 0 (default 40)\n"
               "  --frame-dt DT  simulated time a frame, a multiple of %g (default 2.5)\n"
               "  --iters N      PINN iterations a time window, 0: no PINN (default 300)\n"
               "  --verify       check every frame value against a run of counted steps\n"
               "  --movie PATH   V of every frame as an animated PNG\n",
               SFEM_DT);
}

/* The host's own state: markers circling the cloth's centre at their own speeds. */
static void marker_at(int k, double t, double *u, double *v)
{
    const double r = 0.15 + 0.12 * k, w = 0.02 * (k + 1);
    *u = 0.5 + r * cos(w * t + 2.0 * k);
    *v = 0.5 + r * sin(w * t + 2.0 * k);
}

int main(int argc, char **argv)
{
    double frames = 40, frame_dt = 2.5, iters = 300, horizon = 0.0, worst = 0.0;
    double uvt[3 * MARKERS], *keep, *movie_v = NULL;
    const char *movie = NULL;
    impinn_metric_grid grid;
    impinn_scene scene;
    impinn_sfem_config opt;
    impinn_sfem sfem;
    impinn_pinn_config cfg;
    impinn_pinn *pinn = NULL;
    impinn_prediction smp[MARKERS];
    impinn_error err;
    int i, f, k, verify = 0;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        long l = 0;
        int ok = 1;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(stdout), 0;
        else if (!strcmp(a, "--verify")) verify = 1;
        else if (!strcmp(a, "--movie") && v && *v) movie = v, ++i;
        else if (!strcmp(a, "--frames"))
            ok = ex_integer("embed", a, v, 1, 1000000, &l), frames = (double)l, ++i;
        else if (!strcmp(a, "--iters"))
            ok = ex_integer("embed", a, v, 0, 1000000000, &l), iters = (double)l, ++i;
        else if (!strcmp(a, "--frame-dt")) {
            if (!ex_number("embed", a, v, 1e-9, 1e6, &frame_dt)) return 2;
            if (fabs(frame_dt / SFEM_DT - floor(frame_dt / SFEM_DT + 0.5)) > 1e-9)
                return fprintf(stderr, "embed: --frame-dt %g: need a multiple of %g\n", frame_dt,
                               SFEM_DT), 2;
            ++i;
        } else {
            return fprintf(stderr, "embed: bad option or value at '%s' (see --help)\n", a), 2;
        }
        if (!ok) return 2;
    }
    if (impinn_scene_init_cloth(&scene, &err) != IMPINN_OK)
        return fprintf(stderr, "embed: %s\n", err.message), 1;
    if (frames * frame_dt > scene.T)
        return fprintf(stderr, "embed: --frames x --frame-dt = %g is past T = %g\n",
                       frames * frame_dt, scene.T), 2;

    /* The SFEM: second order in time, on a 100 x 100 mesh (a few ms a step). */
    impinn_sfem_config_init(&opt);
    opt.n = 100;
    opt.dt = SFEM_DT;
    opt.scheme = IMPINN_SFEM_SBDF2;
    if (impinn_sfem_create(&sfem, &scene, &opt, &err) != IMPINN_OK)
        return fprintf(stderr, "embed: %s\n", err.message), 1;

    /* A PINN, trained here for the first two time windows (t <= 5): no checkpoint file. */
    if (iters > 0) {
        impinn_window_info w;
        impinn_pinn_config_init(&cfg);
        cfg.log_every = 0; /* the host prints, not the library */
        if (impinn_pinn_create(&pinn, &scene, &cfg, &err) != IMPINN_OK ||
            impinn_pinn_march(pinn, 5.0, 0.0, (int64_t)iters, NULL, NULL, &err) != IMPINN_OK ||
            impinn_pinn_window(pinn, &w, &err) != IMPINN_OK)
            return fprintf(stderr, "embed: %s\n", err.message), 1;
        horizon = w.horizon;
        fprintf(stderr, "embed: PINN trained to t = %g (%g iterations a window)\n", horizon,
                iters);
    }

    keep = (double *)malloc(sizeof(double) * 2 * MARKERS * ((size_t)frames + 1));
    if (movie) movie_v = (double *)malloc(sizeof(double) * MOVIE * MOVIE * ((size_t)frames + 1));
    if (!keep || (movie && !movie_v)) return fprintf(stderr, "embed: out of memory\n"), 1;
    if (movie && impinn_metric_grid_create(&grid, &scene, MOVIE, &err) != IMPINN_OK)
        return fprintf(stderr, "embed: %s\n", err.message), 1;
    printf("frame,t,marker,u,v,U_sfem,V_sfem,U_pinn,V_pinn\n");
    for (f = 0; f <= (int)frames; ++f) { /* the host's frame loop */
        const double t = f * frame_dt;
        if (impinn_sfem_advance_to(&sfem, t, &err) != IMPINN_OK)
            return fprintf(stderr, "embed: %s\n", err.message), 1;
        for (k = 0; k < MARKERS; ++k) {
            marker_at(k, t, &uvt[3 * k], &uvt[3 * k + 1]);
            uvt[3 * k + 2] = t;
        }
        if (pinn && t <= horizon && impinn_pinn_predict(pinn, MARKERS, uvt, 0, smp, &err))
            return fprintf(stderr, "embed: %s\n", err.message), 1;
        for (k = 0; k < MARKERS; ++k) {
            double *U = &keep[2 * (f * MARKERS + k)];
            impinn_sfem_eval(&sfem, uvt[3 * k], uvt[3 * k + 1], &U[0], &U[1]);
            printf("%d,%g,%d,%.6f,%.6f,%.9f,%.9f", f, t, k, uvt[3 * k], uvt[3 * k + 1], U[0], U[1]);
            if (pinn && t <= horizon) printf(",%.6f,%.6f\n", smp[k].U, smp[k].V);
            else printf(",,\n");
        }
        if (movie) impinn_sfem_eval_grid(&sfem, &grid, NULL, movie_v + (size_t)MOVIE * MOVIE * f);
    }
    if (movie) { /* one colour scale over every frame */
        const double **fp = (const double **)malloc(sizeof(double *) * ((size_t)frames + 1));
        if (!fp) return fprintf(stderr, "embed: out of memory\n"), 1;
        for (f = 0; f <= (int)frames; ++f) fp[f] = movie_v + (size_t)MOVIE * MOVIE * f;
        if (impinn_heatmap_movie_write(movie, fp, (int)frames + 1, MOVIE, MOVIE, 0, 0, NULL, 100,
                                       &err) != IMPINN_OK)
            return fprintf(stderr, "embed: %s\n", err.message), 1;
        free((void *)fp);
        impinn_metric_grid_destroy(&grid);
        fprintf(stderr, "embed: wrote %s\n", movie);
    }

    /* --verify: the same solver advanced by counting steps of SFEM_DT from t = 0, read at each
       frame's step count, must give the host's values (the same steps, so to round-off). */
    if (verify) {
        impinn_sfem ref;
        const long per_frame = (long)floor(frame_dt / SFEM_DT + 0.5);
        if (impinn_sfem_create(&ref, &scene, &opt, &err) != IMPINN_OK)
            return fprintf(stderr, "embed: %s\n", err.message), 1;
        for (f = 0; f <= (int)frames; ++f) {
            if (f > 0 && impinn_sfem_step(&ref, (int)per_frame, &err) != IMPINN_OK)
                return fprintf(stderr, "embed: %s\n", err.message), 1;
            for (k = 0; k < MARKERS; ++k) {
                double u, v, U, V;
                const double *H = &keep[2 * (f * MARKERS + k)];
                marker_at(k, f * frame_dt, &u, &v);
                impinn_sfem_eval(&ref, u, v, &U, &V);
                worst = fmax(worst, fmax(fabs(U - H[0]), fabs(V - H[1])));
            }
        }
        impinn_sfem_destroy(&ref);
        fprintf(stderr, "embed: verify %s: max |difference| %.3g over %d frames\n",
                worst <= 1e-12 ? "ok" : "FAILED", worst, (int)frames + 1);
    }
    free(keep);
    free(movie_v);
    impinn_pinn_destroy(pinn);
    impinn_sfem_destroy(&sfem);
    return worst <= 1e-12 ? 0 : 1;
}
