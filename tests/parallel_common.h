/* Shared by the data-parallel tests (tests/test_parallel.c with threads as ranks, and
   tests/mpi/test_mpi.c with MPI processes): a small model on the default cloth and the
   distance between two models' parameters. */
#ifndef IMPINN_TEST_PARALLEL_COMMON_H
#define IMPINN_TEST_PARALLEL_COMMON_H

/* Largest |a - b| over the parameters, relative to the largest |b|. */
static double par_param_gap(impinn_pinn *a, impinn_pinn *b)
{
    size_t n, i;
    const impinn_real *x = impinn_pinn_params(a, &n), *y = impinn_pinn_params(b, NULL);
    double gap = 0.0, scale = 0.0;
    for (i = 0; i < n; ++i) {
        double d = fabs((double)x[i] - (double)y[i]);
        if (d > gap) gap = d;
        if (fabs((double)y[i]) > scale) scale = fabs((double)y[i]);
    }
    return gap / scale;
}

static impinn_pinn_config par_config(void)
{
    impinn_pinn_config c;
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 12;
    c.fourier_sigma = 2.0;
    c.depth = 2;
    c.width = 24;
    c.n_pde = 96; /* per rank */
    c.n_bc = 32;
    c.n_ic = 32;
    c.mass_slices = 6;
    c.lr = 3e-3;
    c.seed = 21;
    return c;
}

/* One process that draws what P ranks of configuration c draw: every count times P, in P
   sample blocks. */
static impinn_pinn_config par_one_process(impinn_pinn_config c, int P)
{
    c.n_pde *= P;
    c.n_bc *= P;
    c.n_ic *= P;
    c.mass_slices *= P;
    c.sample_blocks = P;
    c.data_ranks = 1;
    return c;
}

/* par_config as a marching model (the recipe's formulation): a small pool, and windows that
   move on after 3 iterations, so a run of 8 iterations crosses two window edges (each of
   which computes U_k+1 on the pool from the frozen window). */
static impinn_pinn_config par_march_config(void)
{
    impinn_pinn_config c = par_config();
    c.march = 1;
    c.hard_ic = 1;
    c.n_ic = 0;
    c.march_pool = 192;
    c.march_iters = 3;
    c.fourier_sigma_t = 1.0;
    return c;
}

static void par_cloth(impinn_scene *s)
{
    impinn_scene_init_cloth(s, NULL);
    s->mass_warmup = 0; /* the mass term from the first iteration */
    impinn_scene_prepare(s, NULL);
}

#endif
