/* embed: impinn inside a host program that owns its time loop, as a cloth animation would. The
   host has the three entry points of an engine plug-in: embed_init builds the solvers,
   embed_frame does one frame, embed_cleanup releases everything. A frame advances the SFEM to
   the frame's time (no files) and reads the fields at markers that move over the cloth, then
   trains the PINN with impinn_pinn_step for the frame's time budget, so training never stalls
   the animation. The PINN lags behind (a time window takes many frames), so the markers read
   it at the newest time it answers, t_pinn = min(t, end of its trained windows). The host's logger takes the library's lines too
   (cfg.log_fn). Prints one CSV line per marker and frame; --movie writes the SFEM's V of
   every frame as an APNG. Siblings: hello.c (the same pieces once, in a row), train.c
   (training to a checkpoint), resume.c (checkpoints), sfem.c (the reference alone);
   tests/test_sfem.c checks that advancing frame by frame equals one run of counted steps. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MARKERS 3
#define SFEM_DT 0.5 /* the SFEM's step; a frame's time span must be a multiple of it */
#define MOVIE 64    /* --movie: MOVIE x MOVIE cells a frame */

static void usage(FILE *f)
{
    fprintf(f, "usage: embed [--frames N] [--frame-dt DT] [--budget MS] [--iters N]"
               " [--movie PATH]\n"
               "  --frames N     frames after t = 0 (default 40)\n"
               "  --frame-dt DT  simulated time a frame, a multiple of %g (default 2.5)\n"
               "  --budget MS    PINN training time a frame (default 50 ms)\n"
               "  --iters N      PINN iterations a time window, 0: no PINN (default 40)\n"
               "  --movie PATH   V of every frame as an animated PNG\n",
               SFEM_DT);
}

/* The host: its settings, its frame counter and logger, and the library objects it owns. */
typedef struct host {
    long frames, iters, steps, frame;    /* steps: PINN iterations so far; frame: now */
    double frame_dt, budget, trained_to; /* budget in ms; the PINN answers t <= trained_to */
    const char *movie;
    impinn_scene scene;
    impinn_sfem sfem;
    impinn_pinn *pinn;
    impinn_metric_grid grid;
    double *movie_v; /* --movie: MOVIE x MOVIE values of V a frame */
} host;

/* The host's logger: every line, the library's ones included, tagged with the frame. */
static void host_log(void *user, const char *line)
{
    fprintf(stderr, "embed [frame %ld] %s\n", ((const host *)user)->frame, line);
}

static void host_say(host *h, const char *fmt, ...)
{
    char line[600];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    host_log(h, line);
}

/* The host's own state: markers circling the cloth's centre at their own speeds. */
static void marker_at(int k, double t, double *u, double *v)
{
    const double r = 0.15 + 0.12 * k, w = 0.02 * (k + 1);
    *u = 0.5 + r * cos(w * t + 2.0 * k);
    *v = 0.5 + r * sin(w * t + 2.0 * k);
}

static int embed_init(host *h, impinn_error *err)
{
    impinn_sfem_config opt;
    impinn_pinn_config cfg;
    impinn_sfem_config_init(&opt); /* second order in time on 100 x 100: a few ms a step */
    opt.n = 100, opt.dt = SFEM_DT, opt.scheme = IMPINN_SFEM_SBDF2;
    if (impinn_sfem_create(&h->sfem, &h->scene, &opt, err) != IMPINN_OK) return 0;
    impinn_pinn_config_init(&cfg);
    cfg.n_pde = 256, cfg.n_bc = 64, cfg.march_pool = 1024; /* small batches: short steps */
    cfg.march_iters = 0;   /* the host ends each window (train_until), not impinn_pinn_step */
    cfg.log_fn = host_log, cfg.log_user = h; /* the library's lines go to the host's log: */
    cfg.log_every = 10;                       /* progress every 10 steps, and rollbacks */
    if (h->iters > 0 && impinn_pinn_create(&h->pinn, &h->scene, &cfg, err) != IMPINN_OK) return 0;
    if (!h->movie) return 1;
    h->movie_v = (double *)malloc(sizeof(double) * MOVIE * MOVIE * ((size_t)h->frames + 1));
    if (!h->movie_v) return snprintf(err->message, sizeof err->message, "out of memory"), 0;
    return impinn_metric_grid_create(&h->grid, &h->scene, MOVIE, err) == IMPINN_OK;
}

/* PINN steps until the deadline: a window with its iterations done ends (the markers may read
   it from then on) and the next one starts, until the windows reach the last frame's time. */
static int train_until(host *h, double deadline, impinn_error *err)
{
    impinn_window_info w;
    impinn_result r;
    while (h->pinn && h->trained_to < h->frames * h->frame_dt && impinn_seconds() < deadline) {
        if (impinn_pinn_window(h->pinn, &w, err) != IMPINN_OK) return 0;
        if (w.iterations >= h->iters) {
            h->trained_to = w.t_end;
            host_say(h, "PINN window %d/%d trained at step %ld: answers t <= %g", w.index + 1,
                     w.count, h->steps, w.t_end);
            if (h->trained_to < h->frames * h->frame_dt &&
                impinn_pinn_next_window(h->pinn, err) != IMPINN_OK)
                return 0;
            continue;
        }
        r = impinn_pinn_step(h->pinn, NULL, err); /* its lines reach host_log (log_every) */
        if (r != IMPINN_OK && r != IMPINN_ERR_NUMERIC) return 0; /* NUMERIC: rolled back, go on */
        h->steps++;
    }
    return 1;
}

/* V of every frame as one APNG, one colour scale over every frame. */
static int write_movie(host *h, impinn_error *err)
{
    const double **fp = (const double **)malloc(sizeof(double *) * ((size_t)h->frames + 1));
    long f;
    int ok;
    if (!fp) return snprintf(err->message, sizeof err->message, "out of memory"), 0;
    for (f = 0; f <= h->frames; ++f) fp[f] = h->movie_v + (size_t)MOVIE * MOVIE * f;
    ok = impinn_heatmap_movie_write(h->movie, fp, (int)h->frames + 1, MOVIE, MOVIE, 0, 0, NULL,
                                    100, err) == IMPINN_OK;
    free((void *)fp);
    if (ok) host_say(h, "wrote %s", h->movie);
    return ok;
}

static int embed_frame(host *h, int f, impinn_error *err)
{
    const double t = f * h->frame_dt, tp = t < h->trained_to ? t : h->trained_to;
    double uvt[3 * MARKERS], U, V;
    impinn_prediction at[MARKERS];
    int k;
    h->frame = f;
    if (impinn_sfem_advance_to(&h->sfem, t, err) != IMPINN_OK) return 0;
    for (k = 0; k < MARKERS; ++k) {
        marker_at(k, t, &uvt[3 * k], &uvt[3 * k + 1]);
        uvt[3 * k + 2] = tp; /* where the PINN's windows reach */
    }
    if (h->pinn && impinn_pinn_predict(h->pinn, MARKERS, uvt, 0, at, err) != IMPINN_OK) return 0;
    if (f == 0) printf("frame,t,marker,u,v,U_sfem,V_sfem,t_pinn,U_pinn,V_pinn\n");
    for (k = 0; k < MARKERS; ++k) {
        impinn_sfem_state_at(&h->sfem, uvt[3 * k], uvt[3 * k + 1], &U, &V);
        printf("%d,%g,%d,%.6f,%.6f,%.9f,%.9f", f, t, k, uvt[3 * k], uvt[3 * k + 1], U, V);
        if (h->pinn) printf(",%g,%.6f,%.6f\n", tp, at[k].U, at[k].V);
        else printf(",,,\n");
    }
    if (h->movie)
        impinn_sfem_eval_grid(&h->sfem, &h->grid, NULL, h->movie_v + (size_t)MOVIE * MOVIE * f);
    if (f < h->frames) return train_until(h, impinn_seconds() + 1e-3 * h->budget, err);
    if (h->pinn) /* the last frame */
        host_say(h, "PINN: %ld steps in %d frames of %g ms; answers t <= %g", h->steps, f,
                 h->budget, h->trained_to);
    return !h->movie || write_movie(h, err);
}

static void embed_cleanup(host *h)
{
    impinn_metric_grid_destroy(&h->grid);
    free(h->movie_v);
    impinn_pinn_destroy(h->pinn);
    impinn_sfem_destroy(&h->sfem);
}

int main(int argc, char **argv)
{
    host h;
    impinn_error err;
    int i, f, ok = 1;
    memset(&h, 0, sizeof h);
    h.frames = 40, h.iters = 40, h.frame_dt = 2.5, h.budget = 50; /* ms: a few windows */
    for (i = 1; ok && i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[++i] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(stdout), 0;
        else if (!strcmp(a, "--movie")) ok = ex_text("embed", a, v, &h.movie);
        else if (!strcmp(a, "--frames")) ok = ex_integer("embed", a, v, 1, 1000000, &h.frames);
        else if (!strcmp(a, "--iters")) ok = ex_integer("embed", a, v, 0, 1000000000, &h.iters);
        else if (!strcmp(a, "--budget")) ok = ex_number("embed", a, v, 0, 1e6, &h.budget);
        else if (!strcmp(a, "--frame-dt")) ok = ex_number("embed", a, v, 1e-9, 1e6, &h.frame_dt);
        else return fprintf(stderr, "embed: unknown option '%s' (see --help)\n", a), 2;
    }
    if (!ok) return 2;
    if (fabs(h.frame_dt / SFEM_DT - floor(h.frame_dt / SFEM_DT + 0.5)) > 1e-9)
        return fprintf(stderr, "embed: --frame-dt %g: need a multiple of %g\n", h.frame_dt,
                       SFEM_DT), 2;
    if (impinn_scene_init_cloth(&h.scene, &err) != IMPINN_OK) return ex_fail("embed", &err);
    if (h.frames * h.frame_dt > h.scene.T)
        return fprintf(stderr, "embed: --frames x --frame-dt = %g is past T = %g\n",
                       h.frames * h.frame_dt, h.scene.T), 2;
    ok = embed_init(&h, &err);
    for (f = 0; ok && f <= h.frames; ++f) ok = embed_frame(&h, f, &err);
    if (!ok) ex_fail("embed", &err);
    embed_cleanup(&h);
    return ok ? 0 : 1;
}
