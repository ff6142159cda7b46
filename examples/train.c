/* train: the main job. Trains an IM-PINN on a scene (default: the embedded cloth) and writes
   U and V heat maps at five times, the loss history (CSV and SVG) and a checkpoint.
     build/train [scene] [--until T1] [--minutes M] [--iters N] [--paper] [--batch N]
                 [--set NAME=VALUE] [--seed S] [--out DIR] [--resume CKPT] [--movie PATH]
   The default model marches through time windows up to T1 (section 5, "Time-marching"); a
   wall budget of M minutes is spread evenly over the windows. --paper trains the paper's
   single network over [0, T] instead. Ctrl-C (SIGINT) or SIGTERM stops cleanly: the
   checkpoint is written atomically first, and `--resume DIR/model.ckpt` continues exactly
   where the run stopped. --movie PATH also writes V over time of the trained model as an
   animated PNG (41 frames on one colour scale). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static volatile sig_atomic_t stop_requested;
static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

typedef struct history {
    int64_t n, cap;
    double *it, *total, *pde, *bc, *ic, *mass, *seconds;
    double deadline; /* --paper --minutes: impinn_seconds() at which training stops; 0: none */
    int timed_out;
} history;

static int record(const impinn_progress *pr, void *user)
{
    history *h = (history *)user;
    if (h->deadline > 0 && impinn_seconds() >= h->deadline) h->timed_out = 1;
    if (h->n == h->cap && h->cap > 0) { /* keep every other entry: the history stays bounded */
        int64_t k;
        for (k = 0; k < h->n / 2; ++k) {
            double *col[7] = {h->it, h->total, h->pde, h->bc, h->ic, h->mass, h->seconds};
            int c;
            for (c = 0; c < 7; ++c) col[c][k] = col[c][2 * k + 1];
        }
        h->n /= 2;
    }
    if (h->n < h->cap) {
        int64_t k = h->n++;
        h->it[k] = (double)pr->iteration;
        h->total[k] = pr->losses.total;
        h->pde[k] = pr->losses.pde;
        h->bc[k] = pr->losses.bc;
        h->ic[k] = pr->losses.ic;
        h->mass[k] = pr->losses.mass;
        h->seconds[k] = pr->seconds;
    }
    return stop_requested != 0 || h->timed_out;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: train [scene] [--until T1] [--minutes M] [--iters N] [--paper] [--batch N]\n"
               "             [--set NAME=VALUE] [--seed S] [--out DIR] [--resume CKPT]\n"
               "             [--movie PATH]\n"
               "  scene        scene file (default: the embedded cloth)\n"
               "  --until T1   train the time windows up to T1 (default 100; at most T)\n"
               "  --minutes M  wall budget, spread evenly over the windows (default 4 unless\n"
               "               --iters is given)\n"
               "  --iters N    iterations per window (with --paper: in all; default 3000)\n"
               "  --paper      the paper's formulation: one network over [0, T], soft IC\n"
               "  --set K=V    set a numeric configuration field (e.g. hard_ic=0, width=128)\n"
               "  --batch N    PDE points per iteration; boundary and initial get N/4 (default 2048)\n"
               "  --seed S     seed of B, weights and batches (default 1)\n"
               "  --out DIR    output folder (default out/train)\n"
               "  --resume CK  continue from a checkpoint (its scene and settings)\n"
               "  --movie PATH V over [0, T1] as an animated PNG (APNG)\n");
}

/* --set NAME=VALUE: any numeric configuration field (the ablation switches). */
static int set_field(impinn_pinn_config *c, const char *kv)
{
    char name[64], *end;
    const char *eq = strchr(kv, '=');
    double x = eq ? strtod(eq + 1, &end) : 0.0;
    impinn_error err;
    if (!eq || (size_t)(eq - kv) >= sizeof name || end == eq + 1 || *end) {
        fprintf(stderr, "train: --set '%s': expected NAME=NUMBER\n", kv);
        return 0;
    }
    memcpy(name, kv, (size_t)(eq - kv));
    name[eq - kv] = 0;
    if (impinn_pinn_config_set(c, name, x, &err) != IMPINN_OK) {
        fprintf(stderr, "train: --set: %s\n", err.message);
        return 0;
    }
    return 1;
}

static int write_fields(impinn_pinn *p, double T, const char *dir, impinn_error *err)
{
    enum { N = 128 };
    static double U[N * N], V[N * N];
    impinn_metric_grid g;
    int f, ok = 1;
    char path[1200], title[64];
    if (impinn_metric_grid_create(&g, impinn_pinn_scene(p), N, err) != IMPINN_OK) return 0;
    for (f = 0; f <= 4 && ok; ++f) {
        double t = T * f / 4.0;
        ok = impinn_pinn_eval_grid(p, &g, t, U, V, err) == IMPINN_OK;
        snprintf(path, sizeof path, "%s/U_t%g.png", dir, t);
        snprintf(title, sizeof title, "U AT T = %g", t);
        ok = ok && impinn_heatmap_write(path, U, N, N, 0, 0, title, err) == IMPINN_OK;
        snprintf(path, sizeof path, "%s/V_t%g.png", dir, t);
        snprintf(title, sizeof title, "V AT T = %g", t);
        ok = ok && impinn_heatmap_write(path, V, N, N, 0, 0, title, err) == IMPINN_OK;
    }
    impinn_metric_grid_destroy(&g);
    return ok;
}

/* V at 41 times in [0, T] on one colour scale: a movie of the pattern forming. */
static int write_movie(impinn_pinn *p, double T, const char *path, impinn_error *err)
{
    enum { N = 128, F = 41 };
    static double V[F][N * N];
    static char title[F][48];
    const double *fields[F];
    const char *titles[F];
    impinn_metric_grid g;
    int f, ok = 1;
    if (impinn_metric_grid_create(&g, impinn_pinn_scene(p), N, err) != IMPINN_OK) return 0;
    for (f = 0; f < F && ok; ++f) {
        ok = impinn_pinn_eval_grid(p, &g, T * f / (F - 1), NULL, V[f], err) == IMPINN_OK;
        snprintf(title[f], sizeof title[f], "V AT T = %.4g", T * f / (F - 1));
        fields[f] = V[f];
        titles[f] = title[f];
    }
    impinn_metric_grid_destroy(&g);
    return ok && impinn_heatmap_movie_write(path, fields, F, N, N, 0, 0, titles, 100, err) ==
                     IMPINN_OK;
}

static int write_history(const history *h, const char *dir, impinn_error *err)
{
    char path[1200];
    impinn_plot plot;
    ex_csv csv;
    int64_t k;
    snprintf(path, sizeof path, "%s/loss.csv", dir);
    if (!ex_csv_open(&csv, path, "iteration,total,pde,bc,ic,mass,seconds")) {
        fprintf(stderr, "train: %s: cannot write\n", csv.tmp);
        return 0;
    }
    for (k = 0; k < h->n; ++k)
        ex_csv_row(&csv, "%.0f,%.9g,%.9g,%.9g,%.9g,%.9g,%.4f\n", h->it[k], h->total[k],
                   h->pde[k], h->bc[k], h->ic[k], h->mass[k], h->seconds[k]);
    if (!ex_csv_commit(&csv)) {
        fprintf(stderr, "train: %s: write failed\n", path);
        return 0;
    }
    impinn_plot_init(&plot, "IM-PINN TRAINING", "iteration", "loss");
    plot.log_y = 1;
    impinn_plot_add(&plot, "total", (int)h->n, h->it, h->total);
    impinn_plot_add(&plot, "pde", (int)h->n, h->it, h->pde);
    impinn_plot_add(&plot, "bc", (int)h->n, h->it, h->bc);
    impinn_plot_add(&plot, "ic", (int)h->n, h->it, h->ic);
    impinn_plot_add(&plot, "mass", (int)h->n, h->it, h->mass);
    snprintf(path, sizeof path, "%s/loss.svg", dir);
    return impinn_plot_write_svg(path, &plot, err) == IMPINN_OK;
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/train", *resume = NULL, *movie = NULL;
    long iters = 3000, batch = 2048, seed = 1;
    double until = 100.0, minutes = 4.0;
    int i, have_iters = 0, have_minutes = 0, paper = 0, nsets = 0;
    const char *sets[16];
    impinn_scene *scene = (impinn_scene *)malloc(sizeof *scene);
    impinn_pinn_config cfg;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_result r;
    history h;
    char effects[128], path[1200];
    double t0;
    int64_t it0;
    if (!scene) return 1;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--iters")) {
            if (!ex_integer("train", a, v, 1, 100000000L, &iters)) return 2;
            have_iters = 1;
            ++i;
        } else if (!strcmp(a, "--until") || !strcmp(a, "--minutes")) {
            char *end;
            double x = v ? strtod(v, &end) : 0.0;
            if (!v || end == v || *end || !(x > 0.0 && x < 1e9)) {
                fprintf(stderr, "train: %s '%s': expected a positive number\n", a, v ? v : "");
                return 2;
            }
            if (!strcmp(a, "--until")) until = x;
            else {
                minutes = x;
                have_minutes = 1;
            }
            ++i;
        } else if (!strcmp(a, "--paper")) {
            paper = 1;
        } else if (!strcmp(a, "--set")) {
            if (!v || nsets == 16) {
                fprintf(stderr, "train: --set needs NAME=VALUE (at most 16)\n");
                return 2;
            }
            sets[nsets++] = v;
            ++i;
        } else if (!strcmp(a, "--batch")) {
            if (!ex_integer("train", a, v, 4, 4194304L, &batch)) return 2;
            ++i;
        } else if (!strcmp(a, "--seed")) {
            if (!ex_integer("train", a, v, 0, 2147483647L, &seed)) return 2;
            ++i;
        } else if (!strcmp(a, "--out") || !strcmp(a, "--resume") || !strcmp(a, "--movie")) {
            if (!v || !*v) {
                fprintf(stderr, "train: %s needs a value\n", a);
                return 2;
            }
            if (!strcmp(a, "--out")) out = v;
            else if (!strcmp(a, "--movie")) movie = v;
            else resume = v;
            ++i;
        } else if (a[0] == '-') {
            fprintf(stderr, "train: unknown option '%s' (see --help)\n", a);
            return 2;
        } else if (!scene_path) {
            scene_path = a;
        } else {
            fprintf(stderr, "train: more than one scene given ('%s')\n", a);
            return 2;
        }
    }
    if (resume) {
        if (scene_path) {
            fprintf(stderr, "train: --resume takes the checkpoint's scene; drop '%s'\n", scene_path);
            return 2;
        }
        r = impinn_pinn_load(&p, resume, &err);
    } else {
        r = scene_path ? impinn_scene_load(scene, scene_path, &err) : impinn_scene_init_cloth(scene, &err);
        if (r == IMPINN_OK) {
            if (paper) impinn_pinn_config_init_paper(&cfg);
            else impinn_pinn_config_init(&cfg);
            cfg.n_pde = (int)batch;
            cfg.n_bc = (int)(batch / 4);
            if (paper || !cfg.hard_ic) cfg.n_ic = (int)(batch / 4);
            cfg.march_iters = 0; /* this program moves the windows on */
            for (i = 0; i < nsets; ++i)
                if (!set_field(&cfg, sets[i])) return 2;
            if (cfg.mass_slices > cfg.n_pde) cfg.mass_slices = cfg.n_pde;
            cfg.seed = (uint64_t)seed;
            cfg.log_every = 50;
            r = impinn_pinn_create(&p, scene, &cfg, &err);
        }
    }
    if (r != IMPINN_OK) {
        fprintf(stderr, "train: %s\n", err.message);
        return 1;
    }
    cfg = *impinn_pinn_get_config(p);
    if (cfg.march && have_iters && !have_minutes) minutes = 0; /* --iters alone: no clock */
    if (!cfg.march && !have_minutes) minutes = 0;
    if (until > impinn_pinn_scene(p)->T) until = impinn_pinn_scene(p)->T;
    if (impinn_make_dirs(out, &err) != IMPINN_OK) {
        fprintf(stderr, "train: %s\n", err.message);
        return 1;
    }
    printf("train: effects %s | m %d, %d x %d, %zu parameters | batch %d/%d/%d | %s | gemm %s | "
           "real %s\n",
           impinn_scene_effects_string(impinn_pinn_scene(p), effects, sizeof effects),
           cfg.fourier_m, cfg.depth, cfg.width, impinn_pinn_param_count(&cfg), cfg.n_pde,
           cfg.n_bc, cfg.n_ic, cfg.march ? "marching" : "paper formulation",
           impinn_gemm_backend(), sizeof(impinn_real) == 4 ? "float" : "double");
    if (cfg.march)
        printf("train: windows up to t = %g, %s\n", until,
               minutes > 0 ? "a wall budget spread over them" : "--iters iterations each");
    h.n = 0;
    h.cap = 100000;
    h.deadline = 0.0;
    h.it = (double *)calloc((size_t)h.cap * 7, sizeof(double));
    if (!h.it) return 1;
    h.total = h.it + h.cap;
    h.pde = h.total + h.cap;
    h.bc = h.pde + h.cap;
    h.ic = h.bc + h.cap;
    h.mass = h.ic + h.cap;
    h.seconds = h.mass + h.cap;
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    t0 = impinn_seconds();
    it0 = impinn_pinn_iteration(p);
    if (cfg.march) {
        r = impinn_pinn_march(p, until, minutes * 60.0, have_iters ? iters : 0, record, &h, &err);
    } else {
        if (minutes > 0) h.deadline = t0 + minutes * 60.0;
        r = impinn_pinn_train(p, iters, record, &h, &err);
        if (r == IMPINN_ERR_INTERRUPTED && h.timed_out && !stop_requested) r = IMPINN_OK;
    }
    snprintf(path, sizeof path, "%s/model.ckpt", out);
    if (r != IMPINN_OK && r != IMPINN_ERR_INTERRUPTED && r != IMPINN_ERR_DIVERGED) {
        fprintf(stderr, "train: %s\n", err.message);
        return 1;
    }
    if (r != IMPINN_OK) fprintf(stderr, "train: %s\n", err.message);
    /* The checkpoint first: it is what an interrupted run needs to resume. */
    if (impinn_pinn_save(p, path, &err) != IMPINN_OK) {
        fprintf(stderr, "train: %s\n", err.message);
        return 1;
    }
    printf("train: %lld iterations in %.1f s (%.2f it/s); checkpoint %s\n",
           (long long)impinn_pinn_iteration(p), impinn_seconds() - t0,
           (impinn_pinn_iteration(p) - it0) / (impinn_seconds() - t0 + 1e-9), path);
    if (r == IMPINN_ERR_INTERRUPTED) return 130;
    if (cfg.march) { /* pictures up to T1, or to where an interrupted run got */
        impinn_window_info w;
        impinn_pinn_window(p, &w, NULL);
        if (w.horizon < until) until = w.horizon;
    } else {
        until = impinn_pinn_scene(p)->T;
    }
    if (!write_history(&h, out, &err) || !write_fields(p, until, out, &err)) {
        fprintf(stderr, "train: %s\n", err.message);
        return 1;
    }
    printf("train: wrote %s/loss.csv, loss.svg, U_t*.png, V_t*.png\n", out);
    if (movie) {
        if (!write_movie(p, until, movie, &err)) {
            fprintf(stderr, "train: %s\n", err.message);
            return 1;
        }
        printf("train: wrote %s (V over [0, %g])\n", movie, until);
    }
    free(h.it);
    free(scene);
    impinn_pinn_destroy(p);
    return r == IMPINN_OK ? 0 : 1;
}
