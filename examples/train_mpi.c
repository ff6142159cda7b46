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
#include "train_common.h"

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
    char ckpt[1200];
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

/* Parse; the model (tc_model), replica r->rank of P; 0 to go on, else the exit (-1: --help). */
static int setup(int argc, char **argv, int P, run *r, tc_options *o)
{
    long every = 100;
    impinn_error err;
    int i, code;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, takes_value = a[0] == '-' && strcmp(a, "--paper") != 0;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return -1;
        if (tc_option(o, a, v, &ok)) {} /* --paper, --iters, --batch, --seed */
        else if (!strcmp(a, "--until")) ok = ex_number(PROG, a, v, 1e-9, 1e9, &o->until);
        else if (!strcmp(a, "--minutes")) ok = ex_number(PROG, a, v, 1e-9, 1e9, &o->minutes);
        else if (!strcmp(a, "--save-every")) ok = ex_integer(PROG, a, v, 0, 100000000L, &every);
        else if (!strcmp(a, "--out") && v) o->out = v;
        else if (!strcmp(a, "--resume") && v) o->resume = v;
        else if (!takes_value && !o->scene_path) o->scene_path = a;
        else ok = (fprintf(stderr, "train_mpi: bad argument '%s' (see --help)\n", a), 0);
        if (!ok) return 2;
        i += takes_value;
    }
    r->save_every = (int)every;
    if (o->resume && o->scene_path)
        return fprintf(stderr, "train_mpi: --resume takes the checkpoint's scene; drop '%s'\n",
                       o->scene_path), 2;
    code = tc_model(&r->model, o, P, 0, &err); /* no --set here: 0 or 1 */
    if (!code && o->resume && (i = impinn_pinn_get_config(r->model)->data_ranks) != P) {
        fprintf(stderr, "train_mpi: %s was trained on %d ranks; resume with mpirun -np %d\n",
                o->resume, i, i);
        return 2;
    }
    if (!code) code = impinn_pinn_set_parallel(r->model, r->rank, mpi_sum, &r->comm, &err);
    if (!code) return 0;
    fprintf(stderr, "train_mpi: rank %d: %s\n", r->rank, err.message);
    return 1;
}

int main(int argc, char **argv)
{
    tc_options o = {.prog = PROG, .out = "out/train_mpi", .seed = 1, .until = 100.0};
    int P, code, march;
    run r;
    impinn_error err;
    impinn_result res = IMPINN_OK;
    impinn_pinn_timings tm;
    double t0, sec;
    memset(&r, 0, sizeof r);
    tc_mpi_start(&argc, &argv, &r.rank, &P);
    r.comm = MPI_COMM_WORLD;
    code = setup(argc, argv, P, &r, &o);
    if (code < 0 && r.rank == 0) usage();
    code = tc_mpi_agree(code); /* any rank's failure stops all */
    if (code != 0) {
        impinn_pinn_destroy(r.model);
        MPI_Finalize();
        return code < 0 ? 0 : code;
    }
    snprintf(r.ckpt, sizeof r.ckpt, "%s/model.ckpt", o.out);
    march = impinn_pinn_get_config(r.model)->march;
    if (o.iters == 0 && (!march || o.minutes <= 0)) o.iters = 1000;
    if (r.rank == 0) {
        if (!ex_make_dirs(PROG, o.out) || !ex_history_init(&r.loss)) MPI_Abort(r.comm, 1);
        const impinn_pinn_config *c = impinn_pinn_get_config(r.model);
        printf("train_mpi: %d ranks x batch %d (global %d) | %zu parameters | ", P, c->n_pde,
               P * c->n_pde, impinn_pinn_param_count(c));
        if (!march) printf("paper, to iteration %ld\n", o.iters);
        else if (o.iters > 0)
            printf("marching to t = %g, %ld iterations a window\n", o.until, o.iters);
        else printf("marching to t = %g in %g minutes\n", o.until, o.minutes);
    }
    ex_catch_stop();
    MPI_Barrier(r.comm);
    t0 = impinn_seconds();
    if (march)
        res = impinn_pinn_march(r.model, o.until, o.minutes * 60.0, o.iters, after_iteration, &r,
                                &err);
    else if (impinn_pinn_iteration(r.model) < o.iters)
        res = impinn_pinn_train(r.model, o.iters, after_iteration, &r, &err);
    sec = impinn_seconds() - t0;
    if (r.drifted && r.rank == 0)
        fprintf(stderr, "train_mpi: the replicas' weights differ at iteration %lld (the MPI sum "
                "is not bitwise the same on every rank); not saving\n",
                (long long)impinn_pinn_iteration(r.model));
    if (!r.drifted && res != IMPINN_OK && res != IMPINN_ERR_INTERRUPTED)
        fprintf(stderr, "train_mpi: rank %d: %s\n", r.rank, err.message);
    impinn_pinn_get_timings(r.model, &tm);
    if (r.rank == 0 && !r.drifted) { /* the checkpoint, then the loss history */
        if (impinn_pinn_save(r.model, r.ckpt, &err) != IMPINN_OK ||
            !ex_history_write(&r.loss, o.out, NULL, &err)) {
            ex_fail(PROG, &err);
            res = IMPINN_ERR_IO;
        }
        if (tm.steps > 0)
            printf("train_mpi: %lld iterations in %.2f s: %.4f s/iteration, allreduce %.4f s "
                   "(%.1f%%); checkpoint %s\n", (long long)tm.steps, sec, tm.total / tm.steps,
                   tm.communication / tm.steps, 100.0 * tm.communication / tm.total, r.ckpt);
    }
    free(r.loss.col[0]);
    impinn_pinn_destroy(r.model);
    MPI_Finalize();
    return r.drifted ? 1 : res == IMPINN_OK ? 0 : res == IMPINN_ERR_INTERRUPTED ? 130 : 1;
}
