/* Data-parallel training across MPI processes (make mpi; run by tests/mpi.sh as
     mpirun -np 2 --oversubscribe build_mpi/test_mpi).
   P ranks with batch b each must train what one process trains with batch P b in P sample
   blocks (rank 0 runs that process too), to float rounding; the replicas stay bit-identical;
   a checkpoint written by rank 0 and restored on every rank resumes exactly. Ends with
   "N passed, M failed" (printed by rank 0; a check that fails on any rank fails the test). */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"
#include "../harness.h"
#include "../parallel_common.h"

#include <mpi.h>
#include <stdlib.h>

#define MPI_ITERS 10

static int mpi_rank, mpi_size;

static int mpi_sum(void *user, double *data, size_t n)
{
    (void)user;
    return MPI_Allreduce(MPI_IN_PLACE, data, (int)n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
}

static int mpi_record(const impinn_progress *pr, void *user)
{
    double *loss = (double *)user;
    if (pr->iteration >= 1 && pr->iteration <= MPI_ITERS) loss[pr->iteration - 1] = pr->losses.total;
    return 0;
}

/* A replica for this rank. */
static impinn_pinn *mpi_replica(const impinn_scene *s, impinn_pinn_config c)
{
    impinn_pinn *p = NULL;
    c.data_ranks = mpi_size;
    CHECK(impinn_pinn_create(&p, s, &c, NULL) == IMPINN_OK);
    if (p) CHECK(impinn_pinn_set_parallel(p, mpi_rank, mpi_sum, NULL, NULL) == IMPINN_OK);
    return p;
}

/* The parameters are the same bits on every rank: rank 0's, broadcast, compared. */
static int mpi_replicas_identical(impinn_pinn *p)
{
    size_t n;
    impinn_real *mine = impinn_pinn_params(p, &n);
    impinn_real *root = (impinn_real *)malloc(n * sizeof(impinn_real));
    int same, all = 0;
    if (!root) return 0;
    memcpy(root, mine, n * sizeof(impinn_real));
    MPI_Bcast(root, (int)(n * sizeof(impinn_real)), MPI_BYTE, 0, MPI_COMM_WORLD);
    same = memcmp(root, mine, n * sizeof(impinn_real)) == 0;
    MPI_Allreduce(&same, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    free(root);
    return all;
}

static void mpi_check_equivalence(const impinn_scene *s, impinn_pinn_config c)
{
    impinn_pinn *p = mpi_replica(s, c), *one = NULL;
    double loss[MPI_ITERS], ref[MPI_ITERS];
    /* measured with 2 ranks: first loss 2e-16, parameters after 10 steps 1.6e-7 (float) */
    const double tol_first = sizeof(impinn_real) == 8 ? 1e-13 : 1e-6;
    const double tol_run = sizeof(impinn_real) == 8 ? 1e-12 : 1e-5;
    int it;
    if (!p) return;
    CHECK(impinn_pinn_train(p, MPI_ITERS, mpi_record, loss, NULL) == IMPINN_OK);
    CHECK(mpi_replicas_identical(p));
    if (mpi_rank == 0) {
        impinn_pinn_config oc = par_one_process(c, mpi_size);
        CHECK(impinn_pinn_create(&one, s, &oc, NULL) == IMPINN_OK);
        if (one) {
            double gap;
            CHECK(impinn_pinn_train(one, MPI_ITERS, mpi_record, ref, NULL) == IMPINN_OK);
            CHECK_REL(loss[0], ref[0], tol_first, 0.0);
            for (it = 1; it < MPI_ITERS; ++it) CHECK_REL(loss[it], ref[it], tol_run, 0.0);
            gap = par_param_gap(p, one);
            printf("    %d ranks vs one process: first loss %.3g relative, parameters %.3g\n",
                   mpi_size, fabs(loss[0] - ref[0]) / ref[0], gap);
            CHECK(gap <= tol_run);
        }
        impinn_pinn_destroy(one);
    }
    impinn_pinn_destroy(p);
}

static void mpi_ranks_equal_one_process_with_all_blocks_on_the_cloth(void)
{
    impinn_scene s;
    par_cloth(&s);
    mpi_check_equivalence(&s, par_config());
}

static void mpi_ranks_equal_one_process_with_causal_weights(void)
{
    impinn_scene s;
    impinn_pinn_config c = par_config();
    par_cloth(&s);
    c.causal_eps = 1.0;
    mpi_check_equivalence(&s, c);
}

/* The marching recipe: MPI_ITERS iterations cross three window edges (march_iters 3), each
   computing U_k+1 on the pool on every replica. */
static void mpi_marching_ranks_equal_one_process_across_window_edges(void)
{
    impinn_scene s;
    par_cloth(&s);
    mpi_check_equivalence(&s, par_march_config());
}

/* Rank 0 saves at MPI_ITERS / 2, every rank loads it and continues: the same bits as the
   uninterrupted run. */
static void mpi_checkpoint_from_rank_0_resumes_exactly_on_every_rank(void)
{
    const char *path = "build/tests/mpi_resume.ckpt";
    impinn_scene s;
    impinn_pinn_config c = par_config();
    impinn_pinn *full, *half, *resumed = NULL;
    int same, all = 0;
    size_t n;
    par_cloth(&s);
    full = mpi_replica(&s, c);
    half = mpi_replica(&s, c);
    if (!full || !half) return;
    CHECK(impinn_pinn_train(full, MPI_ITERS, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_train(half, MPI_ITERS / 2, NULL, NULL, NULL) == IMPINN_OK);
    if (mpi_rank == 0) CHECK(impinn_pinn_save(half, path, NULL) == IMPINN_OK);
    MPI_Barrier(MPI_COMM_WORLD);
    CHECK(impinn_pinn_load(&resumed, path, NULL) == IMPINN_OK);
    if (resumed) {
        CHECK(impinn_pinn_get_config(resumed)->data_ranks == mpi_size);
        CHECK(impinn_pinn_set_parallel(resumed, mpi_rank, mpi_sum, NULL, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_train(resumed, MPI_ITERS, NULL, NULL, NULL) == IMPINN_OK);
        impinn_pinn_params(full, &n);
        same = memcmp(impinn_pinn_params(full, NULL), impinn_pinn_params(resumed, NULL),
                      n * sizeof(impinn_real)) == 0;
        MPI_Allreduce(&same, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
        CHECK(all);
    }
    MPI_Barrier(MPI_COMM_WORLD);
    if (mpi_rank == 0) remove(path);
    impinn_pinn_destroy(resumed);
    impinn_pinn_destroy(half);
    impinn_pinn_destroy(full);
}

/* A test passes when it passes on every rank. */
static void mpi_run(const char *name, harness_fn fn)
{
    int failed;
    harness_current_failed = 0;
    fn();
    failed = harness_current_failed;
    MPI_Allreduce(MPI_IN_PLACE, &failed, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
    if (failed) harness_failed++;
    else harness_passed++;
    if (mpi_rank == 0) printf("%s %s\n", failed ? "FAIL" : "ok  ", name);
    fflush(stdout);
}
#define MPI_RUN(fn) mpi_run(#fn, fn)

int main(int argc, char **argv)
{
    (void)harness_run; /* mpi_run replaces it: a test passes only on every rank */
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &mpi_rank);
    MPI_Comm_size(MPI_COMM_WORLD, &mpi_size);
    if (mpi_rank == 0)
        printf("impinn %s MPI tests, %d ranks, real = %s\n", impinn_version(), mpi_size,
               sizeof(impinn_real) == 8 ? "double" : "float");
    MPI_RUN(mpi_ranks_equal_one_process_with_all_blocks_on_the_cloth);
    MPI_RUN(mpi_ranks_equal_one_process_with_causal_weights);
    MPI_RUN(mpi_marching_ranks_equal_one_process_across_window_edges);
    MPI_RUN(mpi_checkpoint_from_rank_0_resumes_exactly_on_every_rank);
    if (mpi_rank == 0) printf("%d passed, %d failed\n", harness_passed, harness_failed);
    MPI_Finalize();
    return harness_failed ? 1 : 0;
}
