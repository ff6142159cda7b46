/* train_mpi: data-parallel IM-PINN training over MPI ranks (make mpi; needs mpicc).
     mpirun -np P build_mpi/train_mpi [scene] [--until T1] [--iters N] [--minutes M] [--paper]
                 [--batch N] [--seed S] [--out DIR] [--resume CKPT] [--save-every N]
   The marching recipe (build/train's) by default: windows up to T1, N iterations or an even
   share of M minutes each (rank 0's clock decides when a window ends, for every rank);
   --paper trains the paper's single network for N iterations. Every rank holds a replica;
   each draws its own sample block of every batch (batch N PDE points per rank, so the global
   batch is P N) and the gradients are summed with MPI_Allreduce through impinn's allreduce
   hook. P ranks train exactly what one process trains with batch P N in P sample blocks
   (tests/mpi/test_mpi.c and tests/test_parallel.c check it, windows included). Rank 0 alone
   writes the checkpoint (atomically) every --save-every iterations, after checking that all
   replicas hold the same weights, and at the end, and the loss history; --resume needs the
   same P. SIGINT/SIGTERM on any rank stop all of them at the same iteration, after a
   checkpoint (exit 130). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"
#include <mpi.h>

#define PROG "train_mpi"

/* impinn's hook: the sum over the ranks, in place. */
static int mpi_sum(void *user, double *data, size_t n)
{
    return MPI_Allreduce(MPI_IN_PLACE, data, (int)n, MPI_DOUBLE, MPI_SUM, *(MPI_Comm *)user);
}

typedef struct run {
    MPI_Comm comm;
    int rank, save_every, drifted;
    impinn_pinn *model;
    const char *ckpt;
    ex_history loss; /* rank 0's */
} run;

/* Replicas stay identical when the allreduce hands every rank the same bits, which MPI
   implementations do for sums but the standard does not promise: compare the weights' CRC-32
   over the ranks (max of crc and of ~crc in one call). */
static int replicas_differ(run *r)
{
    size_t n;
    const impinn_real *w = impinn_pinn_params(r->model, &n);
    uint64_t c[2];
    c[0] = impinn_crc32(w, n * sizeof *w);
    c[1] = ~c[0];
    MPI_Allreduce(MPI_IN_PLACE, c, 2, MPI_UINT64_T, MPI_MAX, r->comm);
    return c[0] != ~c[1];
}

/* After every iteration: rank 0 logs (the library's log_every would print on every rank)
   and saves after checking the replicas; all ranks agree on stopping. */
static int after_iteration(const impinn_progress *pr, void *user)
{
    run *r = (run *)user;
    int stop = ex_stop != 0, any = 0;
    impinn_error err;
    if (r->save_every > 0 && pr->iteration % r->save_every == 0 && replicas_differ(r)) {
        r->drifted = 1;
        return 1;
    }
    if (r->rank == 0) {
        ex_history_add(&r->loss, pr);
        if (pr->iteration % 50 == 0 || pr->iteration == pr->target) {
            printf("train_mpi: it %lld  loss %.3e  pde %.3e  bc %.3e  ic %.3e  mass %.3e  "
                   "%.2f s\n", (long long)pr->iteration, pr->losses.total, pr->losses.pde,
                   pr->losses.bc, pr->losses.ic, pr->losses.mass, pr->seconds);
            fflush(stdout);
        }
        if (r->save_every > 0 && pr->iteration % r->save_every == 0 &&
            impinn_pinn_save(r->model, r->ckpt, &err) != IMPINN_OK)
            ex_fail(PROG, &err);
    }
    MPI_Allreduce(&stop, &any, 1, MPI_INT, MPI_MAX, r->comm);
    return any;
}

static void usage(void)
{
    printf("usage: mpirun -np P train_mpi [scene] [--until T1] [--iters N] [--minutes M] "
           "[--paper]\n                   [--batch N] [--seed S] [--out DIR] [--resume CKPT] "
           "[--save-every N]\n"
           "  scene          scene file (default: the embedded cloth)\n"
           "  --until T1     march the time windows up to T1 (default 100)\n"
           "  --iters N      iterations per window (with --paper: in all; default 1000)\n"
           "  --minutes M    wall budget spread over the windows (instead of --iters)\n"
           "  --paper        the paper's formulation: one network over [0, T]\n"
           "  --batch N      PDE points per rank and iteration; boundary (and initial, with\n"
           "                 --paper) get N/4 (default 512; --paper 2048)\n"
           "  --seed S       seed of B, weights and batches (default 1)\n"
           "  --out DIR      output folder of rank 0 (default out/train_mpi)\n"
           "  --resume CK    continue from a checkpoint written with the same P\n"
           "  --save-every N checkpoint every N iterations (default 100; 0: only at the end)\n");
}

/* Parse, build or load the model; returns 0 when the run can start, else an exit code
   (-1: --help was printed). */
static int setup(int argc, char **argv, int P, run *r, const char **out, long *iters,
                 double *until, double *minutes)
{
    const char *scene_path = NULL, *resume = NULL;
    long batch = 0, seed = 1, every = 100;
    int paper = 0;
    impinn_scene scene;
    impinn_pinn_config cfg;
    impinn_error err;
    impinn_result res;
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, takes_value = a[0] == '-' && strcmp(a, "--paper") != 0;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            if (r->rank == 0) usage();
            return -1;
        }
        if (!strcmp(a, "--paper")) paper = 1;
        else if (!strcmp(a, "--iters")) ok = ex_integer(PROG, a, v, 1, 100000000L, iters);
        else if (!strcmp(a, "--until")) ok = ex_number(PROG, a, v, 1e-9, 1e9, until);
        else if (!strcmp(a, "--minutes")) ok = ex_number(PROG, a, v, 1e-9, 1e9, minutes);
        else if (!strcmp(a, "--batch")) ok = ex_integer(PROG, a, v, 4, 4194304L, &batch);
        else if (!strcmp(a, "--seed")) ok = ex_integer(PROG, a, v, 0, 2147483647L, &seed);
        else if (!strcmp(a, "--save-every")) ok = ex_integer(PROG, a, v, 0, 100000000L, &every);
        else if (!strcmp(a, "--out") && v) *out = v;
        else if (!strcmp(a, "--resume") && v) resume = v;
        else if (!takes_value && !scene_path) scene_path = a;
        else ok = (fprintf(stderr, "train_mpi: bad argument '%s' (see --help)\n", a), 0);
        if (!ok) return 2;
        i += takes_value;
    }
    r->save_every = (int)every;
    if (resume && scene_path)
        return fprintf(stderr, "train_mpi: --resume takes the checkpoint's scene; drop '%s'\n",
                       scene_path), 2;
    if (resume) {
        res = impinn_pinn_load(&r->model, resume, &err);
        if (res == IMPINN_OK && (i = impinn_pinn_get_config(r->model)->data_ranks) != P) {
            fprintf(stderr, "train_mpi: %s was trained on %d ranks; resume with mpirun -np %d\n",
                    resume, i, i);
            return 2;
        }
    } else {
        res = scene_path ? impinn_scene_load(&scene, scene_path, &err)
                         : impinn_scene_init_cloth(&scene, &err);
        if (paper) impinn_pinn_config_init_paper(&cfg);
        else impinn_pinn_config_init(&cfg);
        cfg.n_pde = batch > 0 ? (int)batch : paper ? 2048 : cfg.n_pde;
        cfg.n_bc = cfg.n_pde / 4;
        if (paper) cfg.n_ic = cfg.n_pde / 4;
        cfg.march_iters = 0; /* impinn_pinn_march moves the windows on */
        if (cfg.mass_slices > cfg.n_pde) cfg.mass_slices = cfg.n_pde;
        cfg.seed = (uint64_t)seed;
        cfg.data_ranks = P;
        if (res == IMPINN_OK) res = impinn_pinn_create(&r->model, &scene, &cfg, &err);
    }
    if (res == IMPINN_OK)
        res = impinn_pinn_set_parallel(r->model, r->rank, mpi_sum, (void *)&r->comm, &err);
    if (res == IMPINN_OK) return 0;
    fprintf(stderr, "train_mpi: rank %d: %s\n", r->rank, err.message);
    return 1;
}

int main(int argc, char **argv)
{
    const char *out = "out/train_mpi";
    long iters = 0;
    double until = 100.0, minutes = 0.0;
    int P, code, march;
    run r;
    impinn_error err;
    impinn_result res = IMPINN_OK;
    impinn_pinn_timings tm;
    char ckpt[1200];
    double t0, sec;
    MPI_Init(&argc, &argv);
    memset(&r, 0, sizeof r);
    r.comm = MPI_COMM_WORLD;
    MPI_Comm_size(r.comm, &P);
    MPI_Comm_rank(r.comm, &r.rank);
    code = setup(argc, argv, P, &r, &out, &iters, &until, &minutes);
    MPI_Allreduce(MPI_IN_PLACE, &code, 1, MPI_INT, MPI_MAX, r.comm); /* any rank's failure */
    if (code != 0) {
        impinn_pinn_destroy(r.model);
        MPI_Finalize();
        return code < 0 ? 0 : code;
    }
    snprintf(ckpt, sizeof ckpt, "%s/model.ckpt", out);
    r.ckpt = ckpt;
    march = impinn_pinn_get_config(r.model)->march;
    if (until > impinn_pinn_scene(r.model)->T) until = impinn_pinn_scene(r.model)->T;
    if (iters == 0 && (!march || minutes <= 0)) iters = 1000;
    if (r.rank == 0) {
        if (!ex_make_dirs(PROG, out) || !ex_history_init(&r.loss)) MPI_Abort(r.comm, 1);
        const impinn_pinn_config *c = impinn_pinn_get_config(r.model);
        printf("train_mpi: %d ranks x batch %d (global %d) | %zu parameters | ", P, c->n_pde,
               P * c->n_pde, impinn_pinn_param_count(c));
        if (!march) printf("paper, to iteration %ld\n", iters);
        else if (iters > 0) printf("marching to t = %g, %ld iterations a window\n", until, iters);
        else printf("marching to t = %g in %g minutes\n", until, minutes);
    }
    ex_catch_stop();
    MPI_Barrier(r.comm);
    t0 = impinn_seconds();
    if (march)
        res = impinn_pinn_march(r.model, until, minutes * 60.0, iters, after_iteration, &r, &err);
    else if (impinn_pinn_iteration(r.model) < iters)
        res = impinn_pinn_train(r.model, iters, after_iteration, &r, &err);
    sec = impinn_seconds() - t0;
    if (r.drifted && r.rank == 0)
        fprintf(stderr, "train_mpi: the replicas' weights differ at iteration %lld (the MPI sum "
                "is not bitwise the same on every rank); not saving\n",
                (long long)impinn_pinn_iteration(r.model));
    if (!r.drifted && res != IMPINN_OK && res != IMPINN_ERR_INTERRUPTED)
        fprintf(stderr, "train_mpi: rank %d: %s\n", r.rank, err.message);
    impinn_pinn_get_timings(r.model, &tm);
    if (r.rank == 0 && !r.drifted) { /* the checkpoint, then the loss history */
        if (impinn_pinn_save(r.model, ckpt, &err) != IMPINN_OK ||
            !ex_history_write(&r.loss, out, NULL, &err)) {
            ex_fail(PROG, &err);
            res = IMPINN_ERR_IO;
        }
        if (tm.steps > 0)
            printf("train_mpi: %lld iterations in %.2f s: %.4f s/iteration, allreduce %.4f s "
                   "(%.1f%%); checkpoint %s\n", (long long)tm.steps, sec, tm.total / tm.steps,
                   tm.communication / tm.steps, 100.0 * tm.communication / tm.total, ckpt);
    }
    free(r.loss.col[0]);
    impinn_pinn_destroy(r.model);
    MPI_Finalize();
    return r.drifted ? 1 : res == IMPINN_OK ? 0 : res == IMPINN_ERR_INTERRUPTED ? 130 : 1;
}
