/* ==========================================================================================
   5. IM-PINN: the network, its second-order jets, the losses, Adam, the trainer, checkpoints.

   Network. x = (u, v, tau), tau = t / T. Gaussian Fourier features
       gamma(x) = [cos(2 pi B x), sin(2 pi B x)],  B in R^{m x 3}, B_ij ~ N(0, sigma^2), fixed;
   then `depth` tanh layers of `width` (Xavier-uniform weights, zero biases) and a linear head
   with 2 outputs through softplus, so U, V >= 0. Parameters: W (out x in, row-major) then b,
   layer by layer. The paper config (m 128, 4 x 128) has 82,690 parameters.

   Jets. Every point carries channels of each activation: value, d/du, d/dv, d/dtau and the
   metric second-order channel L = g^ij d_i d_j with the point's own inverse metric. A linear
   layer maps every channel like a value (bias on the value only); an activation phi maps
       y = phi(a),  y_c = phi'(a) a_c,  L y = phi'(a) L a + phi''(a) Q(a),
       Q(a) = g^11 a_u^2 + 2 g^12 a_u a_v + g^22 a_v^2,
   and on the outputs  Delta_M U = L U - c (z_u U_u + z_v U_v)  (section 4). PDE points carry
   5 channels, boundary points 3 (value, d_u, d_v), initial points 1. All channels of a point
   set pass a layer as ONE matrix product of (channels x points) rows through IMPINN_GEMM,
   chunk by chunk: up to IMPINN_PINN_CHUNK (256) points at a time (whole time slices when
   the mass loss or causality slices the PDE points), so a chunk's activations stay in cache
   from its forward pass to its backward pass and the workspace is a few MB at any batch size.

   Losses (mean over each point set; a term with weight 0 is not computed):
     r_U = U_t - Du Delta_M U + U V^2 - F (1 - U),   U_t = U_tau / T   (physical time)
     r_V = V_t - Dv Delta_M V - U V^2 + (F + k) V
     L_pde  = mean(r_U^2 + r_V^2)
     L_bc   = mean(f_U^2 + f_V^2), conormal flux f = g^1j psi_j on u = 0, 1; g^2j psi_j on v = 0, 1
     L_ic   = mean((U - U0)^2 + (V - V0)^2) at t = 0 with the scene's initial condition
     L_mass = mean over S time slices of (MC estimate of int_M r_U dM)^2,
              int_M r_U dM ~ (1/n_s) sum_i sqrt(g_i) r_U,i  over the slice's PDE points
     total  = w_pde L_pde + w_bc L_bc + w_ic L_ic + lambda_mass(it) L_mass,
     lambda_mass ramps linearly from 0 to scene.mass_weight over scene.mass_warmup iterations.
   When the mass loss or causal weighting is on, the PDE points are drawn as S slices sharing
   one time each (increasing with s), so those terms reuse the PDE residuals (no extra network
   evaluations).

   Cost. An iteration is R = 5 n_pde + 3 n_bc + n_ic rows through the GEMMs: forward
   2R(2m w + (depth-1) w^2 + 2w) FLOPs, weight gradients as many, input gradients
   2R((depth-1) w^2 + 2w): 21.0 GFLOP at the paper config. Everything else (features, jets,
   losses, geometry, sampling, Adam) is vectorized elementwise work, under 20% of an
   iteration; bench/PERFORMANCE.md has the measured tables. impinn_pinn_get_timings says
   where the time of a model goes.
   Threads (optional: compile with -fopenmp, `make OMP=1`). The chunks of an evaluation are
   cut into IMPINN_PINN_GROUPS (8) groups of about equal work, each with its own gradient,
   added in group order; min(OpenMP threads at impinn_pinn_create, 8) threads run the groups.
   So with the built-in GEMM the results are bit-identical for every thread count (with a
   BLAS, for a fixed one when the BLAS is deterministic). Set OPENBLAS_NUM_THREADS=1 with
   OMP=1 and OpenBLAS, so OpenBLAS does not start threads inside ours. Causal weighting runs
   its PDE chunks in order (threads only inside each chunk's GEMMs and loops).
   ========================================================================================== */

typedef enum impinn_sampler {
    IMPINN_SAMPLER_UNIFORM = 0,   /* i.i.d. uniform points */
    IMPINN_SAMPLER_STRATIFIED = 1 /* Latin hypercube: one point per stratum in each coordinate */
} impinn_sampler;

/* An initial condition for a time window: writes U, V at (u, v). Must be thread-compatible
   with the model (called from impinn_pinn_sample). */
typedef void (*impinn_ic_fn)(void *user, double u, double v, double *U, double *V);

typedef struct impinn_pinn_config {
    /* network */
    int fourier_m;        /* m, number of frequencies (features 2m); 128 */
    double fourier_sigma; /* sigma of B; 10 */
    int depth;            /* hidden tanh layers; 4 */
    int width;            /* units per hidden layer; 128 */
    /* batches, drawn fresh every iteration */
    int n_pde;       /* collocation points in [0,1]^2 x [0,T]; 8192 */
    int n_bc;        /* boundary points; 2048 */
    int n_ic;        /* initial points; 2048 */
    int mass_slices; /* S time slices of the mass loss; 32 */
    impinn_sampler sampler;
    /* loss weights (the mass weight and its ramp come from the scene) */
    double w_pde, w_bc, w_ic;
    /* Adam and the learning-rate schedule:
       lr(it) = lr * min(1, (it + 1) / warmup_iters) * decay_rate^(it / decay_steps) */
    double lr, beta1, beta2, adam_eps;
    int warmup_iters;
    double decay_rate;
    int decay_steps;
    double clip_norm; /* clip the gradient's 2-norm to this; 0 = off */
    /* trainer */
    uint64_t seed;     /* B, initial weights and every batch derive from it */
    int log_every;     /* a progress line on stderr every N iterations; 0 = silent */
    int max_rollbacks; /* consecutive divergence rollbacks before IMPINN_ERR_DIVERGED; 5 */
    int inject_nan_at; /* test hook: poison the gradient at this iteration; -1 = never */
    /* Time window and causality (time-marching): PDE points lie in [t_start, t_end] (physical
       time; t_end <= 0 means T) and initial points at t_start, with targets from ic_fn (NULL:
       the scene's initial condition; then t_start should be 0). causal_eps > 0 weights the
       residual of time slice s by w_s = exp(-causal_eps sum_{k<s} L_k), L_k the slice's mean
       squared residual, held constant in the gradient (Wang, Sankaran, Perdikaris 2022). */
    double t_start, t_end;
    double causal_eps;
    impinn_ic_fn ic_fn;
    void *ic_user;
} impinn_pinn_config;

/* Loss terms of one iteration (unweighted), their weighted total, and gradient facts. */
typedef struct impinn_losses {
    double total;        /* weighted sum */
    double pde, bc, ic, mass;
    double pde_weighted; /* the causally weighted PDE mean the total uses (= pde without causality) */
    double mass_weight; /* lambda_mass used this iteration */
    double causal_min;  /* smallest causal slice weight (1 when causality is off) */
    double grad_norm;   /* 2-norm of the total gradient (before clipping) */
    double lr;          /* learning rate used */
} impinn_losses;

/* Passed to the training callback after every iteration. */
typedef struct impinn_progress {
    int64_t iteration;  /* iterations done so far (including resumed ones) */
    int64_t target;     /* iteration count the current impinn_pinn_train call runs to */
    impinn_losses losses;
    double seconds;     /* wall time of this impinn_pinn_train call so far */
    int rolled_back;    /* 1 when this iteration diverged and the state was rolled back */
} impinn_progress;

/* Return non-zero to stop training (impinn_pinn_train then returns IMPINN_ERR_INTERRUPTED). */
typedef int (*impinn_progress_fn)(const impinn_progress *progress, void *user);

/* The model and its trainer state: network, Adam moments, RNG, workspace. Opaque; one object
   must not be used from two threads at once (different objects are independent; its own
   OpenMP threads are internal). */
typedef struct impinn_pinn impinn_pinn;

/* Paper configuration: m 128, sigma 10, 4 x 128, 8192 / 2048 / 2048 points, Adam 1e-3. */
IMPINN_DEF void impinn_pinn_config_default(impinn_pinn_config *config);
/* Parameter count of an architecture: 2m*w + w + (depth-1)(w*w + w) + 2w + 2. */
IMPINN_DEF size_t impinn_pinn_param_count(const impinn_pinn_config *config);

/* Create a model for a prepared scene (copied; later edits to *scene do not reach the model).
   Allocates all workspace once (the point sets, and one chunk workspace, 8 MB at the paper
   size, per thread that may run chunks); nothing is allocated per iteration. Errors:
   IMPINN_ERR_ARGUMENT / RANGE for bad sizes (named), IMPINN_ERR_NOMEM. On error *out is
   NULL. Free with impinn_pinn_destroy. */
IMPINN_DEF impinn_result impinn_pinn_create(impinn_pinn **out, const impinn_scene *scene,
                                            const impinn_pinn_config *config, impinn_error *err);
IMPINN_DEF void impinn_pinn_destroy(impinn_pinn *pinn);

/* Move the model to the time window [t_start, t_end] (physical time) with initial
   condition ic_fn (NULL: the scene's), keeping weights and Adam state (a warm start).
   Errors: IMPINN_ERR_RANGE unless 0 <= t_start < t_end <= T. */
IMPINN_DEF impinn_result impinn_pinn_set_window(impinn_pinn *pinn, double t_start, double t_end,
                                                impinn_ic_fn ic_fn, void *ic_user,
                                                impinn_error *err);

/* Read-only views of the model's scene and configuration. */
IMPINN_DEF const impinn_scene *impinn_pinn_scene(const impinn_pinn *pinn);
IMPINN_DEF const impinn_pinn_config *impinn_pinn_get_config(const impinn_pinn *pinn);
/* Parameters (count in *n): writable, e.g. for tests or for loading weights yourself. */
IMPINN_DEF impinn_real *impinn_pinn_params(impinn_pinn *pinn, size_t *n);
/* Gradient of the last impinn_pinn_evaluate (count in *n). */
IMPINN_DEF const impinn_real *impinn_pinn_grad(const impinn_pinn *pinn, size_t *n);
/* Iterations done. */
IMPINN_DEF int64_t impinn_pinn_iteration(const impinn_pinn *pinn);

/* Where the time goes: wall seconds accumulated inside the model since it was created or
   last reset (a few clock reads per layer and chunk; negligible). Elementwise work is
   features + jets + loss. The parts count every call (impinn_pinn_sample, _evaluate, _step,
   _predict); total and steps count impinn_pinn_step only, so total - (sum of the parts) is
   the rest of a step (gradient zeroing, bookkeeping). With OpenMP the times are wall times
   of the calling thread (parallel loops included). */
typedef struct impinn_pinn_timings {
    double sampling;  /* drawing points and the initial-condition targets */
    double geometry;  /* metric, Laplace-Beltrami coefficients and feed rate at the points */
    double features;  /* Fourier features and their jets */
    double gemm;      /* every IMPINN_GEMM call (forward, input and weight gradients) */
    double jets;      /* activation jets forward and backward, biases, head */
    double loss;      /* residuals, loss terms and output adjoints */
    double optimizer; /* gradient norm, divergence snapshot, Adam */
    double total;     /* impinn_pinn_step calls, end to end */
    int64_t steps;    /* impinn_pinn_step calls timed */
} impinn_pinn_timings;
/* Copy the accumulated timings into *out. */
IMPINN_DEF void impinn_pinn_get_timings(const impinn_pinn *pinn, impinn_pinn_timings *out);
/* Zero them (e.g. after warm-up iterations). */
IMPINN_DEF void impinn_pinn_reset_timings(impinn_pinn *pinn);

/* Draw a fresh batch (PDE, boundary and initial points) from the model's RNG. */
IMPINN_DEF void impinn_pinn_sample(impinn_pinn *pinn);
/* Losses on the current batch at the current parameters and, when want_grad, their gradient
   (impinn_pinn_grad). Uses lambda_mass of the current iteration. Deterministic. */
IMPINN_DEF void impinn_pinn_evaluate(impinn_pinn *pinn, int want_grad, impinn_losses *out);
/* One training iteration: sample, evaluate, guard, clip, Adam. When the loss or gradient is not
   finite, the update is not applied: the state rolls back to the last good snapshot, the
   learning rate is halved, and IMPINN_ERR_NUMERIC is returned (the caller may go on); after
   config.max_rollbacks consecutive rollbacks it returns IMPINN_ERR_DIVERGED. */
IMPINN_DEF impinn_result impinn_pinn_step(impinn_pinn *pinn, impinn_losses *out,
                                          impinn_error *err);
/* Train until impinn_pinn_iteration() == iterations (an absolute count, so a resumed run
   continues to the same end). Prints a progress line on stderr every config.log_every
   iterations (iteration, each loss term, iterations/s, ETA). callback may be NULL. */
IMPINN_DEF impinn_result impinn_pinn_train(impinn_pinn *pinn, int64_t iterations,
                                           impinn_progress_fn callback, void *user,
                                           impinn_error *err);

/* Inference at n points uvt[3i..3i+2] = (u, v, t), t in physical time units. Fills U, V and,
   when derivatives != 0, U_t, V_t (per time unit) and lap_U, lap_V (Delta_M, per parametric
   length^2). Chunked through preallocated workspace: no allocation. */
typedef struct impinn_sample {
    double U, V, U_t, V_t, lap_U, lap_V;
} impinn_sample;
IMPINN_DEF impinn_result impinn_pinn_predict(impinn_pinn *pinn, size_t n, const double *uvt,
                                             int derivatives, impinn_sample *out,
                                             impinn_error *err);

/* Checkpoints (format in README "Checkpoint format"): scene text, configuration, B, weights,
   Adam moments, iteration, learning-rate scale and RNG state, little-endian with a CRC-32.
   Saving is atomic (temporary file, fsync, rename). */
IMPINN_DEF impinn_result impinn_pinn_save(const impinn_pinn *pinn, const char *path,
                                          impinn_error *err);
/* Create a model from a checkpoint (its own scene and configuration). On error *out = NULL. */
IMPINN_DEF impinn_result impinn_pinn_load(impinn_pinn **out, const char *path, impinn_error *err);
/* Restore a checkpoint into an existing model of the same architecture (resume). A truncated,
   corrupt or mismatched file fails and leaves *pinn untouched. */
IMPINN_DEF impinn_result impinn_pinn_restore(impinn_pinn *pinn, const char *path,
                                             impinn_error *err);
