/* Data-parallel training without MPI: P threads, each with its own replica, sum their
   gradients through an in-process allreduce hook; the run must follow one process that
   draws the same points as P sample blocks. The same check across processes, under mpirun,
   is tests/mpi/test_mpi.c. */
#include <pthread.h>

#include "parallel_common.h"

#define PAR_MAX_RANKS 4
#define PAR_ITERS 8

typedef struct par_shared {
    pthread_mutex_t mutex;
    pthread_cond_t cond;
    int ranks, arrived;
    unsigned long generation;
    const double *slot[PAR_MAX_RANKS];
} par_shared;

typedef struct par_rank {
    par_shared *shared;
    int rank;
    impinn_pinn *model;
    double *scratch; /* n_params + 7 */
    double loss[PAR_ITERS];
    impinn_result result;
} par_rank;

static void par_barrier(par_shared *sh)
{
    unsigned long gen;
    pthread_mutex_lock(&sh->mutex);
    gen = sh->generation;
    if (++sh->arrived == sh->ranks) {
        sh->arrived = 0;
        sh->generation++;
        pthread_cond_broadcast(&sh->cond);
    } else {
        while (gen == sh->generation) pthread_cond_wait(&sh->cond, &sh->mutex);
    }
    pthread_mutex_unlock(&sh->mutex);
}

/* Every rank publishes its buffer, sums all of them in rank order (so every rank gets the
   same bits), waits until all have read, then overwrites its own. */
static int par_allreduce(void *user, double *data, size_t n)
{
    par_rank *me = (par_rank *)user;
    par_shared *sh = me->shared;
    size_t i;
    int r;
    sh->slot[me->rank] = data;
    par_barrier(sh);
    for (i = 0; i < n; ++i) {
        double s = 0.0;
        for (r = 0; r < sh->ranks; ++r) s += sh->slot[r][i];
        me->scratch[i] = s;
    }
    par_barrier(sh);
    memcpy(data, me->scratch, n * sizeof(double));
    return 0;
}

static int par_record(const impinn_progress *pr, void *user)
{
    double *loss = (double *)user;
    if (pr->iteration >= 1 && pr->iteration <= PAR_ITERS) loss[pr->iteration - 1] = pr->losses.total;
    return 0;
}

static void *par_thread(void *arg)
{
    par_rank *me = (par_rank *)arg;
    me->result = impinn_pinn_train(me->model, PAR_ITERS, par_record, me->loss, NULL);
    return NULL;
}

/* P ranks (threads) with batch b each against one model with batch P b in P blocks: the
   first loss agrees to round-off (the same points), the trajectory to float rounding, and
   the replicas stay bit-identical. */
static void par_check(const char *what, const impinn_scene *scene, impinn_pinn_config c, int P)
{
    par_shared sh;
    par_rank rk[PAR_MAX_RANKS];
    pthread_t th[PAR_MAX_RANKS];
    impinn_pinn_config one = par_one_process(c, P);
    impinn_pinn *single = NULL;
    double loss[PAR_ITERS], gap;
    int r, it, ok = 1;
    /* measured: first loss 6e-16 in either precision; after 8 steps parameters 1.3e-7
       (float) and 2.3e-16 (double) */
    const double tol_first = sizeof(impinn_real) == 8 ? 1e-13 : 1e-6;
    const double tol_run = sizeof(impinn_real) == 8 ? 1e-12 : 1e-5;
    memset(&sh, 0, sizeof sh);
    memset(rk, 0, sizeof rk);
    pthread_mutex_init(&sh.mutex, NULL);
    pthread_cond_init(&sh.cond, NULL);
    sh.ranks = P;
    c.data_ranks = P;
    for (r = 0; r < P; ++r) {
        size_t n;
        rk[r].shared = &sh;
        rk[r].rank = r;
        ok &= impinn_pinn_create(&rk[r].model, scene, &c, NULL) == IMPINN_OK;
        if (!rk[r].model) break;
        impinn_pinn_params(rk[r].model, &n);
        rk[r].scratch = (double *)malloc((n + 7) * sizeof(double));
        ok &= rk[r].scratch != NULL;
        ok &= impinn_pinn_set_parallel(rk[r].model, r, par_allreduce, &rk[r], NULL) == IMPINN_OK;
    }
    ok &= impinn_pinn_create(&single, scene, &one, NULL) == IMPINN_OK;
    CHECK(ok);
    if (ok) {
        for (r = 0; r < P; ++r) pthread_create(&th[r], NULL, par_thread, &rk[r]);
        CHECK(impinn_pinn_train(single, PAR_ITERS, par_record, loss, NULL) == IMPINN_OK);
        for (r = 0; r < P; ++r) pthread_join(th[r], NULL);
        for (r = 0; r < P; ++r) {
            CHECK(rk[r].result == IMPINN_OK);
            CHECK(impinn_pinn_iteration(rk[r].model) == PAR_ITERS);
            CHECK(par_param_gap(rk[r].model, rk[0].model) == 0.0);
            for (it = 0; it < PAR_ITERS; ++it) CHECK(rk[r].loss[it] == rk[0].loss[it]);
        }
        CHECK_REL(rk[0].loss[0], loss[0], tol_first, 0.0);
        for (it = 1; it < PAR_ITERS; ++it) CHECK_REL(rk[0].loss[it], loss[it], tol_run, 0.0);
        gap = par_param_gap(rk[0].model, single);
        if (!(gap <= tol_run)) printf("    %s: parameter gap %.3g\n", what, gap);
        CHECK(gap <= tol_run);
        CHECK(gap > 0.0 || sizeof(impinn_real) == 8 || P == 1); /* a different sum order */
    }
    for (r = 0; r < P; ++r) {
        impinn_pinn_destroy(rk[r].model);
        free(rk[r].scratch);
    }
    impinn_pinn_destroy(single);
    pthread_mutex_destroy(&sh.mutex);
    pthread_cond_destroy(&sh.cond);
}

static void par_two_ranks_equal_one_process_with_both_blocks_on_the_cloth(void)
{
    impinn_scene s;
    par_cloth(&s);
    par_check("cloth, mass loss, stratified", &s, par_config(), 2);
}

static void par_three_ranks_equal_one_process_with_three_blocks(void)
{
    impinn_scene s;
    par_cloth(&s);
    par_check("cloth, 3 ranks", &s, par_config(), 3);
}

static void par_causal_weights_run_per_block_in_both_layouts(void)
{
    impinn_scene s;
    impinn_pinn_config c = par_config();
    par_cloth(&s);
    c.causal_eps = 1.0;
    par_check("causal", &s, c, 2);
}

static void par_uniform_sampler_without_slices_matches_too(void)
{
    impinn_scene s;
    impinn_pinn_config c = par_config();
    par_cloth(&s);
    s.effects &= ~IMPINN_EFFECT_MASS;
    s.mass_weight = 0.0;
    impinn_scene_prepare(&s, NULL);
    c.sampler = IMPINN_SAMPLER_UNIFORM;
    par_check("uniform, no slices", &s, c, 2);
}

/* The time-marching recipe over ranks: sample blocks draw from the same pool on every rank,
   and the window edges (U_k+1 and the residual scales on the pool) are the same on every
   replica, so P ranks train what one process trains with P blocks across window edges. */
static void par_marching_ranks_equal_one_process_across_window_edges(void)
{
    impinn_scene s;
    par_cloth(&s);
    par_check("marching, two window edges", &s, par_march_config(), 2);
}

/* A wall-budget march over two ranks (threads): each window's budget, and so the stretch of
   its learning-rate schedule (decay_budget), is rank 0's, so the replicas take the same rate
   at every iteration and stay bit-identical; without the shared budget their two clocks
   would give two schedules. */
typedef struct par_wall {
    par_rank *rank;
    int n;
    double lr[4096];
    int64_t it[4096]; /* the window iteration of each */
} par_wall;

static int par_record_lr(const impinn_progress *pr, void *user)
{
    par_wall *w = (par_wall *)user;
    if (w->n < 4096) w->lr[w->n] = pr->losses.lr, w->it[w->n++] = w->rank->model->win_iter - 1;
    return 0;
}

static void *par_march_thread(void *arg)
{
    par_wall *w = (par_wall *)arg;
    w->rank->result = impinn_pinn_march(w->rank->model, 5.0, 0.6, 0, par_record_lr, w, NULL);
    return NULL;
}

static void par_wall_budget_march_gives_every_rank_rank_0s_schedule(void)
{
    static par_wall w[2];
    par_shared sh;
    par_rank rk[2];
    pthread_t th[2];
    impinn_scene s;
    impinn_pinn_config c = par_march_config();
    int r, i, ok = 1;
    par_cloth(&s);
    c.march_iters = 0;   /* the wall budget alone moves the windows on */
    c.decay_budget = 1;  /* any window of more than one iteration is stretched */
    c.decay_rate = 0.5, c.decay_steps = 50, c.warmup_iters = 0;
    c.data_ranks = 2;
    memset(&sh, 0, sizeof sh);
    memset(rk, 0, sizeof rk);
    pthread_mutex_init(&sh.mutex, NULL);
    pthread_cond_init(&sh.cond, NULL);
    sh.ranks = 2;
    for (r = 0; r < 2; ++r) {
        size_t n;
        rk[r].shared = &sh;
        rk[r].rank = r;
        w[r].rank = &rk[r];
        w[r].n = 0;
        ok &= impinn_pinn_create(&rk[r].model, &s, &c, NULL) == IMPINN_OK;
        if (!rk[r].model) break;
        impinn_pinn_params(rk[r].model, &n);
        rk[r].scratch = (double *)malloc((n + 7) * sizeof(double));
        ok &= rk[r].scratch != NULL;
        ok &= impinn_pinn_set_parallel(rk[r].model, r, par_allreduce, &rk[r], NULL) == IMPINN_OK;
    }
    CHECK(ok);
    if (ok) {
        for (r = 0; r < 2; ++r) pthread_create(&th[r], NULL, par_march_thread, &w[r]);
        for (r = 0; r < 2; ++r) pthread_join(th[r], NULL);
        CHECK(rk[0].result == IMPINN_OK && rk[1].result == IMPINN_OK);
        CHECK(w[0].n == w[1].n && w[0].n > 0);
        for (i = 0; i < w[0].n && i < w[1].n; ++i) {
            const double plain = c.lr * pow(c.decay_rate, (double)w[0].it[i] / c.decay_steps);
            CHECK(w[0].lr[i] == w[1].lr[i]);
            /* past the iterations that time the rate (2-101): stretched */
            if (w[0].it[i] >= 101) CHECK(w[0].lr[i] > 1.01 * plain);
        }
        CHECK(par_param_gap(rk[0].model, rk[1].model) == 0.0);
    }
    for (r = 0; r < 2; ++r) {
        impinn_pinn_destroy(rk[r].model);
        free(rk[r].scratch);
    }
    pthread_mutex_destroy(&sh.mutex);
    pthread_cond_destroy(&sh.cond);
}

static int par_identity(void *user, double *data, size_t n)
{
    (void)user;
    (void)data;
    (void)n;
    return 0;
}

static int par_broken(void *user, double *data, size_t n)
{
    (void)user;
    (void)data;
    (void)n;
    return 7;
}

/* Bad ranks, a missing hook, a failing hook and a hook over the wrong number of ranks are
   errors that name the problem, and a failed step changes nothing. */
static void par_bad_hooks_and_ranks_fail_without_changing_the_model(void)
{
    impinn_scene s;
    impinn_pinn_config c = par_config();
    impinn_pinn *p = NULL;
    impinn_error e;
    impinn_real *before;
    size_t n;
    par_cloth(&s);
    c.data_ranks = 2;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    impinn_pinn_params(p, &n);
    before = (impinn_real *)malloc(n * sizeof(impinn_real));
    if (!before) return;
    memcpy(before, impinn_pinn_params(p, NULL), n * sizeof(impinn_real));
    CHECK(impinn_pinn_set_parallel(p, 2, par_identity, NULL, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "rank 2") != NULL);
    CHECK(impinn_pinn_set_parallel(p, -1, par_identity, NULL, &e) == IMPINN_ERR_RANGE);
    CHECK(impinn_pinn_set_parallel(p, 1, NULL, NULL, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_rank(p) == 0);
    CHECK(impinn_pinn_step(p, NULL, &e) == IMPINN_ERR_ARGUMENT && strstr(e.message, "hook"));
    CHECK(impinn_pinn_set_parallel(p, 1, par_identity, NULL, &e) == IMPINN_OK);
    CHECK(impinn_pinn_rank(p) == 1);
    CHECK(impinn_pinn_step(p, NULL, &e) == IMPINN_ERR_MISMATCH);
    CHECK(strstr(e.message, "1 ranks") && strstr(e.message, "data_ranks = 2"));
    CHECK(impinn_pinn_set_parallel(p, 1, par_broken, NULL, &e) == IMPINN_OK);
    CHECK(impinn_pinn_train(p, 3, NULL, NULL, &e) == IMPINN_ERR_IO);
    CHECK(strstr(e.message, "returned 7") != NULL);
    CHECK(impinn_pinn_iteration(p) == 0);
    CHECK(memcmp(before, impinn_pinn_params(p, NULL), n * sizeof(impinn_real)) == 0);
    free(before);
    impinn_pinn_destroy(p);
}

/* Block counts must divide the batch; slices must divide too when the PDE points are sliced. */
static void par_blocks_that_do_not_divide_the_batch_are_rejected(void)
{
    impinn_scene s;
    impinn_pinn_config c = par_config();
    impinn_pinn *p = NULL;
    impinn_error e;
    par_cloth(&s);
    c.sample_blocks = 5;
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_ERR_RANGE && p == NULL);
    CHECK(strstr(e.message, "n_pde") && strstr(e.message, "sample_blocks = 5"));
    c.sample_blocks = 4; /* 96, 32, 32 divide; 6 slices do not */
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_ERR_RANGE && p == NULL);
    CHECK(strstr(e.message, "mass_slices") != NULL);
    c.mass_slices = 8;
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_OK);
    impinn_pinn_destroy(p);
}

/* Version 2 checkpoints keep sample_blocks, data_ranks and max_total_rollbacks; a version 1
   file (without them) still loads, as one block on one rank with the default budget. */
static void par_checkpoint_keeps_the_layout_and_reads_version_1(void)
{
    const char *path = "build/tests/par.ckpt", *v1 = "build/tests/par_v1.ckpt";
    impinn_scene s;
    impinn_pinn_config c = par_config();
    impinn_pinn *p = NULL, *q = NULL;
    unsigned char *b = NULL;
    size_t n = 0;
    uint32_t crc;
    FILE *f;
    par_cloth(&s);
    c.sample_blocks = 2;
    c.data_ranks = 3;
    c.max_total_rollbacks = 7;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        CHECK(impinn_pinn_get_config(q)->sample_blocks == 2);
        CHECK(impinn_pinn_get_config(q)->data_ranks == 3);
        CHECK(impinn_pinn_get_config(q)->max_total_rollbacks == 7);
        CHECK(impinn_pinn_rank(q) == 0); /* the rank belongs to the run */
        impinn_pinn_destroy(q);
        q = NULL;
    }
    /* version 1 from version 12: drop the float64 after the first thirteen (marching,
       march_focus, learning, state inputs, SOAP, the pseudo-time term and the Neumann
       relaxation and its start: the last thirteen of twenty-six, at 12 + 96 + 104) and the
       int32 after the first twelve of twenty-four (offset 12 + 48), renumber, re-CRC */
    CHECK(impinn__read_file(path, 1u << 30, &b, &n, NULL) == IMPINN_OK);
    if (b && n > 316) {
        memmove(b + 212, b + 316, n - 316);
        n -= 104;
        memmove(b + 60, b + 108, n - 108);
        n -= 48;
        b[8] = 1;
        crc = impinn_crc32(b, n - 4);
        b[n - 4] = (unsigned char)crc;
        b[n - 3] = (unsigned char)(crc >> 8);
        b[n - 2] = (unsigned char)(crc >> 16);
        b[n - 1] = (unsigned char)(crc >> 24);
        f = fopen(v1, "wb");
        CHECK(f && fwrite(b, 1, n, f) == n);
        if (f) fclose(f);
        CHECK(impinn_pinn_load(&q, v1, NULL) == IMPINN_OK);
        if (q) {
            CHECK(impinn_pinn_get_config(q)->sample_blocks == 1);
            CHECK(impinn_pinn_get_config(q)->data_ranks == 1);
            CHECK(impinn_pinn_get_config(q)->max_total_rollbacks == 20);
            CHECK(par_param_gap(q, p) == 0.0);
        }
    }
    impinn_pinn_destroy(q);
    impinn_pinn_destroy(p);
    free(b);
    remove(path);
    remove(v1);
}

static void suite_parallel(void)
{
    RUN(par_two_ranks_equal_one_process_with_both_blocks_on_the_cloth);
    RUN(par_three_ranks_equal_one_process_with_three_blocks);
    RUN(par_causal_weights_run_per_block_in_both_layouts);
    RUN(par_uniform_sampler_without_slices_matches_too);
    RUN(par_marching_ranks_equal_one_process_across_window_edges);
    RUN(par_wall_budget_march_gives_every_rank_rank_0s_schedule);
    RUN(par_bad_hooks_and_ranks_fail_without_changing_the_model);
    RUN(par_blocks_that_do_not_divide_the_batch_are_rejected);
    RUN(par_checkpoint_keeps_the_layout_and_reads_version_1);
}
