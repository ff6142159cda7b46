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

#define PROG "train"
enum { N = 128, F = 41 }; /* picture side; movie frames */

typedef struct run {
    ex_history loss;
    double deadline; /* --paper --minutes: impinn_seconds() at which training stops; 0: none */
    int timed_out;
} run;

/* After every iteration: record the losses; stop on a signal or at the deadline. */
static int record(const impinn_progress *pr, void *user)
{
    run *h = (run *)user;
    if (h->deadline > 0 && impinn_seconds() >= h->deadline) h->timed_out = 1;
    ex_history_add(&h->loss, pr);
    return ex_stop != 0 || h->timed_out;
}

static void usage(void)
{
    printf("usage: train [scene] [--until T1] [--minutes M] [--iters N] [--paper] [--batch N]\n"
           "             [--set NAME=VALUE] [--seed S] [--out DIR] [--resume CKPT]\n"
           "             [--movie PATH]\n"
           "  scene        scene file (default: the embedded cloth)\n"
           "  --until T1   train the time windows up to T1 (default 100; at most T)\n"
           "  --minutes M  wall budget, spread evenly over the windows (default 4 unless\n"
           "               --iters is given)\n"
           "  --iters N    iterations per window (with --paper: in all; default 3000)\n"
           "  --paper      the paper's formulation: one network over [0, T], soft IC\n"
           "  --set K=V    set a numeric configuration field (e.g. hard_ic=0, width=128)\n"
           "  --batch N    PDE points per iteration; boundary and initial get N/4 (default 512;\n"
           "               --paper 2048)\n"
           "  --seed S     seed of B, weights and batches (default 1)\n"
           "  --out DIR    output folder (default out/train)\n"
           "  --resume CK  continue from a checkpoint (its scene and settings)\n"
           "  --movie PATH V over [0, T1] as an animated PNG (APNG)\n");
}

static int positive(const char *flag, const char *v, double *out)
{
    char *end;
    double x = v ? strtod(v, &end) : 0.0;
    if (v && end != v && !*end && x > 0.0 && x < 1e9) return *out = x, 1;
    fprintf(stderr, "train: %s '%s': expected a positive number\n", flag, v ? v : "");
    return 0;
}

/* --set NAME=VALUE: any numeric configuration field (the ablation switches). */
static int set_field(impinn_pinn_config *c, const char *kv)
{
    char name[64], *end;
    const char *eq = strchr(kv, '=');
    double x = eq ? strtod(eq + 1, &end) : 0.0;
    impinn_error err;
    if (!eq || (size_t)(eq - kv) >= sizeof name || end == eq + 1 || *end)
        return fprintf(stderr, "train: --set '%s': expected NAME=NUMBER\n", kv), 0;
    memcpy(name, kv, (size_t)(eq - kv));
    name[eq - kv] = 0;
    if (impinn_pinn_config_set(c, name, x, &err) == IMPINN_OK) return 1;
    return fprintf(stderr, "train: --set: %s\n", err.message), 0;
}

/* frames = 5: U and V at t = 0, T/4, .., T as heat maps DIR/U_t*.png, V_t*.png; frames = F:
   V at F times on one colour scale, a movie of the pattern forming, into the APNG `to`. */
static int pictures(impinn_pinn *p, double T, int frames, const char *to, impinn_error *err)
{
    static double U[N * N], V[F][N * N];
    static char title[F][48];
    const double *fields[F];
    const char *titles[F];
    char path[1200];
    impinn_metric_grid g;
    int f, c, ok = 1, movie = frames == F;
    if (impinn_metric_grid_create(&g, impinn_pinn_scene(p), N, err) != IMPINN_OK) return 0;
    for (f = 0; f < frames && ok; ++f) {
        double t = T * f / (frames - 1);
        ok = impinn_pinn_eval_grid(p, &g, t, movie ? NULL : U, V[f], err) == IMPINN_OK;
        snprintf(title[f], sizeof title[f], "V AT T = %.4g", t);
        fields[f] = V[f];
        titles[f] = title[f];
        for (c = 0; c < 2 && ok && !movie; ++c) {
            snprintf(path, sizeof path, "%s/%c_t%g.png", to, "UV"[c], t);
            snprintf(title[f], sizeof title[f], "%c AT T = %g", "UV"[c], t);
            ok = impinn_heatmap_write(path, c ? V[f] : U, N, N, 0, 0, title[f], err) == IMPINN_OK;
        }
    }
    impinn_metric_grid_destroy(&g);
    return ok && (!movie || impinn_heatmap_movie_write(to, fields, F, N, N, 0, 0, titles, 100,
                                                        err) == IMPINN_OK);
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/train", *resume = NULL, *movie = NULL, *sets[16];
    long iters = 3000, batch = 0, seed = 1;
    double until = 100.0, minutes = 4.0, t0;
    int i, have_iters = 0, have_minutes = 0, paper = 0, nsets = 0;
    static impinn_scene scene; /* large: not on the stack */
    impinn_pinn_config cfg;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_result r;
    run h = {{0, {NULL}}, 0.0, 0};
    char effects[128], path[1200];
    int64_t it0;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, takes_value = a[0] == '-' && strcmp(a, "--paper") != 0;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (!strcmp(a, "--paper")) paper = 1;
        else if (!takes_value && scene_path)
            return fprintf(stderr, "train: more than one scene given ('%s')\n", a), 2;
        else if (!takes_value) scene_path = a;
        else if (!strcmp(a, "--iters"))
            ok = have_iters = ex_integer(PROG, a, v, 1, 100000000L, &iters);
        else if (!strcmp(a, "--until")) ok = positive(a, v, &until);
        else if (!strcmp(a, "--minutes")) ok = have_minutes = positive(a, v, &minutes);
        else if (!strcmp(a, "--batch")) ok = ex_integer(PROG, a, v, 4, 4194304L, &batch);
        else if (!strcmp(a, "--seed")) ok = ex_integer(PROG, a, v, 0, 2147483647L, &seed);
        else if (!strcmp(a, "--out")) ok = ex_text(PROG, a, v, &out);
        else if (!strcmp(a, "--resume")) ok = ex_text(PROG, a, v, &resume);
        else if (!strcmp(a, "--movie")) ok = ex_text(PROG, a, v, &movie);
        else if (!strcmp(a, "--set") && (!v || nsets == 16))
            return fprintf(stderr, "train: --set needs NAME=VALUE (at most 16)\n"), 2;
        else if (!strcmp(a, "--set")) sets[nsets++] = v;
        else return fprintf(stderr, "train: unknown option '%s' (see --help)\n", a), 2;
        if (!ok) return 2;
        i += takes_value;
    }
    if (resume && scene_path) {
        fprintf(stderr, "train: --resume takes the checkpoint's scene; drop '%s'\n", scene_path);
        return 2;
    }
    if (resume) {
        r = impinn_pinn_load(&p, resume, &err);
    } else {
        r = scene_path ? impinn_scene_load(&scene, scene_path, &err)
                       : impinn_scene_init_cloth(&scene, &err);
        if (r == IMPINN_OK) {
            if (paper) impinn_pinn_config_init_paper(&cfg);
            else impinn_pinn_config_init(&cfg);
            if (batch == 0) batch = paper ? 2048 : cfg.n_pde;
            cfg.n_pde = (int)batch;
            cfg.n_bc = (int)(batch / 4);
            if (paper || !cfg.hard_ic) cfg.n_ic = (int)(batch / 4);
            cfg.march_iters = 0; /* this program moves the windows on */
            for (i = 0; i < nsets; ++i)
                if (!set_field(&cfg, sets[i])) return 2;
            if (cfg.mass_slices > cfg.n_pde) cfg.mass_slices = cfg.n_pde;
            cfg.seed = (uint64_t)seed;
            cfg.log_every = 50;
            r = impinn_pinn_create(&p, &scene, &cfg, &err);
        }
    }
    if (r != IMPINN_OK) return ex_fail(PROG, &err);
    cfg = *impinn_pinn_get_config(p);
    if (!have_minutes && (!cfg.march || have_iters)) minutes = 0; /* --iters alone: no clock */
    if (until > impinn_pinn_scene(p)->T) until = impinn_pinn_scene(p)->T;
    if (!ex_make_dirs(PROG, out)) return 1;
    printf("train: effects %s | m %d, %d x %d, %zu parameters | batch %d/%d/%d | %s | gemm %s | "
           "real %s\n",
           impinn_scene_effects_string(impinn_pinn_scene(p), effects, sizeof effects),
           cfg.fourier_m, cfg.depth, cfg.width, impinn_pinn_param_count(&cfg), cfg.n_pde,
           cfg.n_bc, cfg.n_ic, cfg.march ? "marching" : "paper formulation",
           impinn_gemm_backend(), sizeof(impinn_real) == 4 ? "float" : "double");
    if (cfg.march)
        printf("train: windows up to t = %g, %s\n", until,
               minutes > 0 ? "a wall budget spread over them" : "--iters iterations each");
    if (!ex_history_init(&h.loss)) return 1;
    ex_catch_stop();
    t0 = impinn_seconds();
    it0 = impinn_pinn_iteration(p);
    if (cfg.march) {
        r = impinn_pinn_march(p, until, minutes * 60.0, have_iters ? iters : 0, record, &h, &err);
    } else {
        if (minutes > 0) h.deadline = t0 + minutes * 60.0;
        r = impinn_pinn_train(p, iters, record, &h, &err);
        if (r == IMPINN_ERR_INTERRUPTED && h.timed_out && !ex_stop) r = IMPINN_OK;
    }
    if (r != IMPINN_OK) ex_fail(PROG, &err); /* interrupted or diverged: still save */
    if (r != IMPINN_OK && r != IMPINN_ERR_INTERRUPTED && r != IMPINN_ERR_DIVERGED) return 1;
    /* The checkpoint first: it is what an interrupted run needs to resume. */
    snprintf(path, sizeof path, "%s/model.ckpt", out);
    if (impinn_pinn_save(p, path, &err) != IMPINN_OK) return ex_fail(PROG, &err);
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
    if (!ex_history_write(&h.loss, out, "IM-PINN TRAINING", &err) ||
        !pictures(p, until, 5, out, &err))
        return ex_fail(PROG, &err);
    printf("train: wrote %s/loss.csv, loss.svg, U_t*.png, V_t*.png\n", out);
    if (movie && !pictures(p, until, F, movie, &err)) return ex_fail(PROG, &err);
    if (movie) printf("train: wrote %s (V over [0, %g])\n", movie, until);
    free(h.loss.col[0]);
    impinn_pinn_destroy(p);
    return r == IMPINN_OK ? 0 : 1;
}
