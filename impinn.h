/* impinn.h - v0.17.0 - Intrinsic-Metric PINN and Surface FEM for reaction-diffusion on cloth.
   Single-file C library, public domain or MIT (see end of file). libc and libm only.

   WHAT IT DOES
     Solves the Gray-Scott reaction-diffusion system on a curved "stochastic cloth" surface
     z(u,v) over the parametric unit square with an Intrinsic-Metric Physics-Informed Neural
     Network (IM-PINN), and checks it against a Surface Finite Element (SFEM) reference.

       dU/dt = Du Delta_M U - U V^2 + F(u,v) (1 - U)
       dV/dt = Dv Delta_M V + U V^2 - (F(u,v) + k) V,   no-flux boundaries, t in [0, T]

   HOW TO USE
     In exactly one C or C++ file (never in a header):
         #define IMPINN_IMPLEMENTATION
         #include "impinn.h"
     Everywhere else just #include "impinn.h". Link with -lm.

     The quickstart, examples/hello.c (whose lines these are: tests/cli.sh fails when they
     drift apart): a PINN on the default cloth, the SFEM reference to the same time, one
     shared error metric, one picture.

         impinn_scene scene;
         impinn_pinn_config cfg;
         impinn_pinn *pinn = NULL;
         impinn_sfem sfem = {0};                                 // empty until created
         impinn_sfem_config opt;
         impinn_metric_grid grid = {0};
         impinn_error err;
         int ok = impinn_scene_init_cloth(&scene, &err) == IMPINN_OK; // the embedded cloth
         impinn_pinn_config_init(&cfg);                          // the time-marching recipe
         cfg.n_pde = 256, cfg.n_bc = 64, cfg.march_pool = 1024;  // small batches: a second
         ok = ok && impinn_pinn_create(&pinn, &scene, &cfg, &err) == IMPINN_OK &&
              impinn_pinn_march(pinn, t, 0.0, 300, NULL, NULL, &err) == IMPINN_OK; // 300 its
         impinn_sfem_config_init(&opt);                          // the reference solver
         opt.n = 100;
         ok = ok && impinn_sfem_create(&sfem, &scene, &opt, &err) == IMPINN_OK &&
              impinn_sfem_advance_to(&sfem, t, &err) == IMPINN_OK;
         ok = ok && impinn_metric_grid_create(&grid, &scene, N, &err) == IMPINN_OK && // quadrature
              impinn_pinn_eval_grid(pinn, &grid, t, PU, PV, &err) == IMPINN_OK;
         if (ok) {
             impinn_sfem_eval_grid(&sfem, &grid, SU, SV);
             printf("hello: t = %g, relative L2 of PINN vs SFEM: U %.3g, V %.3g\n", t,
                    impinn_rel_l2(PU, SU, &grid), impinn_rel_l2(PV, SV, &grid));   // the metric
             ok = impinn_heatmap_write(picture, PV, N, N, 0, 0, "PINN V AT T = 2", &err) ==
                  IMPINN_OK;
         }
         impinn_metric_grid_destroy(&grid);                      // every path: release all
         impinn_sfem_destroy(&sfem);
         impinn_pinn_destroy(pinn);

     A longer training (the default recipe, 13 windows: t <= 106) is
     impinn_pinn_march(pinn, 106, 0, 1000, NULL, NULL, &err) with cfg as initialised, then
     impinn_pinn_save(pinn, "cloth.ckpt", &err) (atomic); cfg.log_every = 100 prints progress
     (to stderr, or to cfg.log_fn).

     Every public function is documented where it is declared: what it does, units, who owns
     what, thread safety, and the errors it returns.

     Data-parallel training over P processes (MPI or any transport; the header stays
     MPI-free): the same scene, configuration and seed on every rank, cfg.data_ranks = P,
     then impinn_pinn_set_parallel(pinn, rank, sum_fn, user, &err) with a function that sums
     doubles in place over the ranks (MPI_Allreduce). P ranks with batch b train what one
     process trains with batch P b and cfg.sample_blocks = P (section 5, "Data-parallel
     training"; examples/train_mpi.c, examples/ensemble.c).

   COMPILE-TIME OPTIONS (define before the #include that has IMPINN_IMPLEMENTATION)
     IMPINN_STATIC          all functions static (private to one translation unit)
     IMPINN_DOUBLE          impinn_real is double instead of float (checking, tests)
     IMPINN_USE_CBLAS       route every matrix product to cblas_sgemm / cblas_dgemm
     IMPINN_GEMM(...)       your own GEMM (a GPU BLAS); contract in section 2
     IMPINN_MALLOC(sz) / IMPINN_FREE(p)   your allocator (define both or neither)
     IMPINN_ASSERT(x)       your assert (default: assert from <assert.h>)
     IMPINN_PINN_CHUNK      points per network chunk (default 256; sliced PDE sets: whole slices)
     IMPINN_PINN_GROUPS     chunk groups with their own gradient; at most this many threads (8)
     -fopenmp               threads over chunk groups, GEMM row blocks and the SFEM step
                            (bit-identical results for the built-in GEMM and the SFEM at any
                            thread count)

   CONVENTIONS
     Errors are values: every fallible function returns impinn_result and fills an optional
     impinn_error (message names what and where). On error the caller's objects are unchanged.
     No global mutable state: everything lives in structs you own. A function is thread safe
     when different threads pass different objects, unless its documentation says otherwise.
     Units: u, v are dimensionless parametric coordinates in [0,1]; t is in the scene's time
     units (t in [0, T]); Du, Dv in (parametric length)^2 per time unit; F, k per time unit.
     Names. impinn_<noun>_init[_<variant>](x, ...) fills a caller-owned plain struct with its
     defaults and owns nothing (impinn_scene_init_flat / _init_cloth, impinn_pinn_config_init /
     _init_paper, impinn_sfem_config_init, impinn_plot_init, impinn_mass_balance_init): call
     it first, then edit fields; a zeroed or uninitialised struct is not a valid one.
     impinn_<noun>_create(&x, ...) makes an object that holds memory and
     impinn_<noun>_destroy(x) releases it (impinn_pinn, impinn_sfem, impinn_metric_grid).
     A failed create leaves x empty (a NULL handle, a zeroed struct), and destroy accepts an
     empty x, so one cleanup path serves success and failure alike.
     Ownership. An object whose results users read in bulk is a transparent struct in the
     caller's memory (impinn_sfem: U, V, z, the mesh; impinn_metric_grid: points and weights):
     read its documented members freely, write none, and leave the members under "private"
     (their names end in _) alone. The model is an opaque handle (impinn_pinn *): its state is
     workspace whose layout changes between versions, and everything a user needs from it
     has a function (predict, eval_grid, params, window, save).
     "sample" means drawing random points (impinn_pinn_sample, impinn_sampler,
     sample_blocks); a model's values at given points are a prediction (impinn_pinn_predict,
     impinn_prediction), the SFEM's its state at a point (impinn_sfem_state_at), and on a
     metric grid either's is an evaluation (impinn_pinn_eval_grid, impinn_sfem_eval_grid);
     the training objective on a batch is the losses (impinn_pinn_losses, impinn_losses).
     Getters are the noun they return (impinn_pinn_scene, _params, _grad, _iteration, _rank,
     _window, _coefficients), with get_ only where that noun is already a type's name
     (impinn_pinn_get_config, impinn_pinn_get_timings: C gives a type and a function one
     namespace). The names impinn_pinn_evaluate and impinn_sfem_eval (before v0.8) remain as
     macros for the new ones until v1.0.

   CONTENTS (the file reads in the order data flows)
     1. Basics: version, reals, results and errors, log lines, RNG, CRC-32, folders, clock
     2. Linear algebra: the IMPINN_GEMM contract and the built-in kernel
     3. Scene: the struct, the text format, the default cloth, effects
     4. Geometry: height, metric, Laplace-Beltrami coefficients, curvature, statistics
     5. IM-PINN: Fourier-feature MLP, second-order jets, losses, Adam, trainer, data-parallel
        hook, time-marching windows, checkpoints
     6. SFEM reference: mesh, cotangent stiffness, lumped mass, first- and second-order IMEX
        steps, adaptive steps, threads
     7. Inverse problems: observations, learnable coefficients, the SFEM fit, the PINN fit
     8. Metrics: manifold-weighted relative L2, mass balance, pattern statistics
     9. Output: PNG heat maps, APNG movies, colormap, SVG plots, VTK
*/
#ifndef IMPINN_H
#define IMPINN_H

#define IMPINN_VERSION_MAJOR 0
#define IMPINN_VERSION_MINOR 17
#define IMPINN_VERSION_PATCH 0
#define IMPINN_VERSION_STRING "0.17.0"

#include <stddef.h>
#include <stdint.h>

#ifndef IMPINN_DEF
#if defined(IMPINN_STATIC) && (defined(__GNUC__) || defined(__clang__))
#define IMPINN_DEF static __attribute__((unused)) /* unused API stays warning-free */
#elif defined(IMPINN_STATIC)
#define IMPINN_DEF static
#else
#define IMPINN_DEF extern
#endif
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The names before v0.8, kept until v1.0 (see CONVENTIONS, "Names"). */
#define impinn_pinn_evaluate impinn_pinn_losses
#define impinn_sfem_eval impinn_sfem_state_at

/* ==========================================================================================
   1. Basics
   ========================================================================================== */

/* The network's number type: float by default (speed), double with IMPINN_DOUBLE (checking).
   Geometry, scene and SFEM always compute in double. */
#ifdef IMPINN_DOUBLE
typedef double impinn_real;
#else
typedef float impinn_real;
#endif

/* The version string, IMPINN_VERSION_STRING ("major.minor.patch"). Thread safe. */
IMPINN_DEF const char *impinn_version(void);

typedef enum impinn_result {
    IMPINN_OK = 0,
    IMPINN_ERR_ARGUMENT,    /* a parameter is invalid (NULL, out of range, NaN) */
    IMPINN_ERR_NOMEM,       /* allocation failed */
    IMPINN_ERR_IO,          /* a file could not be opened, read or written */
    IMPINN_ERR_PARSE,       /* text input is malformed (scene file, points file, flag) */
    IMPINN_ERR_RANGE,       /* a value parses but lies outside its allowed range */
    IMPINN_ERR_FORMAT,      /* binary input is corrupt or truncated (checkpoint) */
    IMPINN_ERR_MISMATCH,    /* input is valid but does not fit (architecture, size) */
    IMPINN_ERR_NUMERIC,     /* a computation produced NaN/Inf or lost all precision */
    IMPINN_ERR_DIVERGED,    /* training diverged repeatedly and stopped */
    IMPINN_ERR_INTERRUPTED  /* stopped on request (signal, callback) */
} impinn_result;

/* A short, static description of a result code ("out of memory"). Thread safe. */
IMPINN_DEF const char *impinn_error_string(impinn_result code);

/* Filled by fallible functions when non-NULL. message names what was wrong and where, e.g.
   "scene.txt:12: key 'Du': negative diffusion -1". Owned by the caller. */
typedef struct impinn_error {
    impinn_result code;
    char message[512];
} impinn_error;

/* Where the library's progress lines go: one call per line, `line` without its newline (valid
   during the call only). Set it in impinn_pinn_config.log_fn; NULL writes to stderr. A
   function that does nothing silences the library. */
typedef void (*impinn_log_fn)(void *user, const char *line);

/* Random numbers: xoshiro256** seeded by splitmix64. The same seed gives the same stream on
   every platform. The state is a plain struct you own (copy it to fork a stream). */
typedef struct impinn_rng {
    uint64_t s[4];
} impinn_rng;

IMPINN_DEF void impinn_rng_seed(impinn_rng *rng, uint64_t seed);
/* Next 64 random bits. */
IMPINN_DEF uint64_t impinn_rng_next(impinn_rng *rng);
/* Uniform in [0, 1) with 53 random bits. */
IMPINN_DEF double impinn_rng_uniform(impinn_rng *rng);
/* Standard normal N(0, 1) (Box-Muller on two uniforms; no cached second value, so the stream
   position is a pure function of the number of calls). */
IMPINN_DEF double impinn_rng_normal(impinn_rng *rng);
/* Independent stream `index` derived from `seed` (rank- or thread-partitioned sampling). */
IMPINN_DEF void impinn_rng_stream(impinn_rng *rng, uint64_t seed, uint64_t index);

/* CRC-32 of n bytes: the one of PNG, zlib, gzip and ZIP (reflected polynomial 0xEDB88320,
   initial value and final xor 0xFFFFFFFF). impinn_crc32("123456789", 9) == 0xCBF43926.
   data may be NULL when n == 0. Thread safe (constant tables only). */
IMPINN_DEF uint32_t impinn_crc32(const void *data, size_t n);
/* Continue a CRC-32 over more bytes, like zlib's crc32(crc, buf, len): start from crc = 0;
   impinn_crc32_update(impinn_crc32(a, na), b, nb) is the CRC-32 of a followed by b. */
IMPINN_DEF uint32_t impinn_crc32_update(uint32_t crc, const void *data, size_t n);

/* Create a folder and its missing parents (mkdir -p), for output folders. On Linux, macOS and
   other POSIX systems (any -std); elsewhere it returns IMPINN_ERR_IO unless the folder
   exists. Errors name the path. */
IMPINN_DEF impinn_result impinn_make_dirs(const char *path, impinn_error *err);

/* Wall-clock seconds from an arbitrary origin, for budgets, progress lines and benchmarks.
   Monotonic with POSIX clocks (_POSIX_C_SOURCE set), gettimeofday on POSIX systems under
   strict ISO C, timespec_get in C11 elsewhere; only a system with none of these falls back
   to processor time (clock(), which counts every thread). Thread safe. */
IMPINN_DEF double impinn_seconds(void);

/* ==========================================================================================
   2. Linear algebra: every matrix product of the library goes through IMPINN_GEMM.

   Contract (row-major, like cblas with CblasRowMajor):
       IMPINN_GEMM(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc)
       C[M x N] = alpha * op(A)[M x K] * op(B)[K x N] + beta * C
     transA, transB: int, 0 = as stored, 1 = transposed. op(A) = A (M x K, row stride lda >= K)
     or A^T (A stored K x M, lda >= M); likewise B (K x N, ldb >= N, or N x K, ldb >= K).
     ldc >= N. When beta == 0, C is never read (it may hold NaN). M, N or K may be 0, and
     alpha may be 0: then A and B are not read and C = beta C. All pointers are impinn_real.
   Define IMPINN_GEMM yourself (before the implementation) to use another BLAS, e.g. a GPU one.
   ========================================================================================== */

/* The built-in kernel: cache-blocked (packed B panels, register-blocked micro-kernels with
   AVX-512 or AVX2 intrinsics when the compiler targets them, portable C otherwise). No heap;
   about 62 KiB of stack. Thread safe (no shared state). With -fopenmp, row blocks are split
   across threads and the result is bit-identical for every thread count. */
IMPINN_DEF void impinn_gemm_builtin(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                    const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                    impinn_real beta, impinn_real *C, int ldc);
/* The reference triple loop, for tests. Same contract. */
IMPINN_DEF void impinn_gemm_naive(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                  const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                  impinn_real beta, impinn_real *C, int ldc);
/* Whatever IMPINN_GEMM resolves to, as a function (for code outside the implementation file). */
IMPINN_DEF void impinn_gemm(int transA, int transB, int M, int N, int K, impinn_real alpha,
                            const impinn_real *A, int lda, const impinn_real *B, int ldb,
                            impinn_real beta, impinn_real *C, int ldc);
/* Name of the GEMM backend compiled in: "builtin-avx512", "builtin-avx2", "builtin", "cblas" or
   "user". */
IMPINN_DEF const char *impinn_gemm_backend(void);

/* ==========================================================================================
   3. Scene: one plain struct that says everything about a problem. Text format:
       # comment                       (also after a value)
       key = value
       wrinkle = A wu wv phase         (repeatable, one mode per line, at most IMPINN_MAX_WRINKLES)
       potential_freq = p q
   Keys and defaults (impinn_scene_init_flat; the embedded default cloth is
   impinn_scene_init_cloth):
     geometry  wrinkle (none), grf_sigma 0, grf_length 0.1, grf_modes 256, grf_seed 1, sag 0
     physics   Du 2e-5, Dv 1e-5, F0 0.04, k 0.06, T 2000
     potential potential_eps 0, potential_freq 2 2
     initial   ic = seeds | noise, ic_amplitude 0.01, ic_count 8, ic_radius 0.06, ic_seed 7
     mass      mass_weight 0 (lambda_mass max), mass_warmup 5000 (iterations of the ramp)
   Formulas:
     z = sum_k A_k sin(2 pi wu_k u + phase_k) cos(2 pi wv_k v) + grf_sigma G(u,v)
         - sag sin(pi u) sin(pi v)
     G = sqrt(2/M) sum_j cos(2 pi kappa_j . (u,v) + theta_j), kappa_j ~ N(0, (2 pi l)^-2 I),
         theta_j ~ U[0, 2 pi) drawn from grf_seed; covariance exp(-|d|^2 / (2 l^2)).
     F(u,v) = F0 (1 + eps cos(2 pi p u) sin(2 pi q v))
     initial condition: see impinn_initial_condition.
   ========================================================================================== */

#define IMPINN_MAX_WRINKLES 16
#define IMPINN_MAX_GRF_MODES 2048
#define IMPINN_MAX_SEEDS 64
#define IMPINN_NOISE_MODES 24 /* smooth cosine modes of the noise in the initial condition */

typedef struct impinn_wrinkle {
    double amplitude; /* A, height units (same as u, v) */
    double freq_u;    /* wu, cycles over the unit square */
    double freq_v;    /* wv */
    double phase;     /* radians */
} impinn_wrinkle;

typedef enum impinn_ic_kind {
    IMPINN_IC_SEEDS = 0, /* Pearson-style finite patches (U ~ 0.5, V ~ 0.25): patterns form */
    IMPINN_IC_NOISE = 1  /* (1, 0) plus a small smooth perturbation: decays to (1, 0) */
} impinn_ic_kind;

/* Effects a scene can have; absent effects are never evaluated. */
enum {
    IMPINN_EFFECT_WRINKLES = 1 << 0,
    IMPINN_EFFECT_GRF = 1 << 1,
    IMPINN_EFFECT_SAG = 1 << 2,
    IMPINN_EFFECT_POTENTIAL = 1 << 3,
    IMPINN_EFFECT_REACTION = 1 << 4,
    IMPINN_EFFECT_DIFFUSION = 1 << 5,
    IMPINN_EFFECT_MASS = 1 << 6,
    IMPINN_EFFECT_CURVED = IMPINN_EFFECT_WRINKLES | IMPINN_EFFECT_GRF | IMPINN_EFFECT_SAG
};

/* Evaluation counters, owned by the caller and attached with scene->counters (NULL: none).
   They let a test prove that absent effects cost nothing. Not thread safe: give each thread
   its own scene copy with its own counters, or none. */
typedef struct impinn_counters {
    uint64_t geometry;  /* impinn_height calls that evaluated any height term */
    uint64_t wrinkles;  /* wrinkle-mode evaluations */
    uint64_t grf;       /* GRF-mode evaluations */
    uint64_t sag;       /* sag evaluations */
    uint64_t potential; /* phi evaluations */
} impinn_counters;

typedef struct impinn_scene {
    /* geometry */
    int n_wrinkles;
    impinn_wrinkle wrinkle[IMPINN_MAX_WRINKLES];
    double grf_sigma;  /* amplitude of the GRF term, height units */
    double grf_length; /* correlation length l, parametric units, > 0 */
    int grf_modes;     /* M, 1..IMPINN_MAX_GRF_MODES */
    uint64_t grf_seed;
    double sag; /* depth of the sag at the centre, height units */
    /* physics */
    double Du, Dv; /* diffusion, >= 0 */
    double F0, k;  /* feed and kill rates, >= 0 */
    double T;      /* final time, > 0 */
    double potential_eps;
    int potential_p, potential_q;
    /* initial condition */
    impinn_ic_kind ic;
    double ic_amplitude; /* noise amplitude, >= 0 */
    int ic_count;        /* seeds: number of patches, 1..IMPINN_MAX_SEEDS */
    double ic_radius;    /* seeds: patch radius, (0, 0.5] */
    uint64_t ic_seed;
    /* mass constraint (training) */
    double mass_weight; /* lambda_mass maximum, >= 0; 0 = no mass loss */
    int mass_warmup;    /* iterations of the linear ramp 0 -> mass_weight, >= 0 */

    /* Derived by impinn_scene_prepare (read-only for users; call it after editing fields). */
    unsigned effects; /* IMPINN_EFFECT_* bits */
    double grf_kx[IMPINN_MAX_GRF_MODES], grf_ky[IMPINN_MAX_GRF_MODES];
    double grf_theta[IMPINN_MAX_GRF_MODES];
    double seed_u[IMPINN_MAX_SEEDS], seed_v[IMPINN_MAX_SEEDS];
    int noise_pu[IMPINN_NOISE_MODES], noise_pv[IMPINN_NOISE_MODES];
    double noise_cU[IMPINN_NOISE_MODES], noise_cV[IMPINN_NOISE_MODES];

    impinn_counters *counters; /* optional, caller-owned; not part of the scene's meaning */
} impinn_scene;

/* Fill *scene with the documented key defaults (a flat square with the paper's physics and the
   seeds initial condition) and prepare it. Never fails. */
IMPINN_DEF void impinn_scene_init_flat(impinn_scene *scene);
/* The embedded default cloth: wrinkles + GRF + sag + potential, statistics near the paper's
   Table 2 (its text: impinn_scene_cloth_text, tests/scenes/cloth.txt). *scene may be
   uninitialised; its counters pointer is set to NULL. Returns IMPINN_OK (the embedded text is
   tested). */
IMPINN_DEF impinn_result impinn_scene_init_cloth(impinn_scene *scene, impinn_error *err);
/* The embedded default scene as text (static storage). */
IMPINN_DEF const char *impinn_scene_cloth_text(void);
/* Parse scene text on top of the key defaults (keys not in the text get their defaults).
   `source` names the text in messages (a file name; NULL means "<string>"). On error *scene is
   unchanged and err names source, line and key: "cloth.txt:12: key 'Du': ...". Unknown keys,
   duplicate keys (except wrinkle), malformed numbers, NaN/Inf, out-of-range values, NUL bytes
   and lines longer than 1023 characters are errors; NULL scene or text is IMPINN_ERR_ARGUMENT.
   Numbers use '.' as the decimal point whatever the locale (so do impinn_scene_to_text and
   every writer). scene->counters is kept, so *scene must be initialised
   (impinn_scene_init_flat). */
IMPINN_DEF impinn_result impinn_scene_parse(impinn_scene *scene, const char *text,
                                            const char *source, impinn_error *err);
/* Read and parse a scene file of at most 1 MiB. Missing, unreadable or oversized files are
   IMPINN_ERR_IO naming the path; otherwise as impinn_scene_parse. */
IMPINN_DEF impinn_result impinn_scene_load(impinn_scene *scene, const char *path,
                                           impinn_error *err);
/* Write the scene as text that impinn_scene_parse reads back to the same scene (17 significant
   digits). Returns the length written (excluding the NUL) or, when cap is too small, the length
   needed (like snprintf). */
IMPINN_DEF size_t impinn_scene_to_text(const impinn_scene *scene, char *buf, size_t cap);
/* Validate fields, derive the GRF modes, IC seeds and noise modes from their seeds, and set
   scene->effects. On error the derived fields are unchanged. Call after editing fields. */
IMPINN_DEF impinn_result impinn_scene_prepare(impinn_scene *scene, impinn_error *err);
/* Writes the active effects as "wrinkles+grf+sag+potential+reaction+diffusion" into buf. */
IMPINN_DEF const char *impinn_scene_effects_string(const impinn_scene *scene, char *buf,
                                                   size_t cap);

/* Feed rate F(u,v) = F0 (1 + eps cos(2 pi p u) sin(2 pi q v)); phi is not evaluated when
   eps == 0. Per time unit. */
IMPINN_DEF double impinn_feed_rate(const impinn_scene *scene, double u, double v);
/* The potential phi(u,v) = cos(2 pi p u) sin(2 pi q v), dimensionless. */
IMPINN_DEF double impinn_potential(const impinn_scene *scene, double u, double v);
/* The rates the PDE asks of a state at (u,v), per time unit:
     f_U = Du lap_U - U V^2 + F(u,v) (1 - U),   f_V = Dv lap_V + U V^2 - (F(u,v) + k) V
   with lap_U, lap_V = Delta_M U, Delta_M V (an impinn_prediction's, for instance). A state
   that follows the PDE has dU/dt = f_U: the difference is the PDE residual. */
IMPINN_DEF void impinn_pde_rates(const impinn_scene *scene, double u, double v, double U,
                                 double V, double lap_U, double lap_V, double *f_U, double *f_V);

/* The initial condition, a C-infinity function of (u,v), the same for the PINN and the SFEM.
   Smooth noise n_c(u,v) = sum_j c_j cos(pi a_j u) cos(pi b_j v) (zero normal slope in (u,v),
   random integer a_j, b_j in 1..16, c_j ~ N(0, 1/J); on a curved surface the conormal flux
   g^kj d_j is not zero, nor where a seed overlaps an edge: see config neumann_relax).
     noise: U = 1 - amp nU,  V = amp nV^2
     seeds: w = 1 - prod_j (1 - w_j), w_j = (1 - tanh((|x - c_j|^2 - r^2) / (r^2/2))) / 2
            U = 1 - w/2 + amp nU,  V = w/4 + amp nV^2 */
IMPINN_DEF void impinn_initial_condition(const impinn_scene *scene, double u, double v, double *U,
                                         double *V);

/* ==========================================================================================
   4. Geometry of the graph surface r(u,v) = (u, v, z(u,v)) (a Monge patch).
     g_ij = delta_ij + z_i z_j,  det g = W^2 = 1 + z_u^2 + z_v^2,  dM = W du dv
     g^ij = delta_ij - z_i z_j / W^2
     Delta_M psi = g^ij psi_ij - c (z_u psi_u + z_v psi_v),  c = g^ij z_ij / W^2
     K = (z_uu z_vv - z_uv^2) / W^4
     H = ((1 + z_v^2) z_uu - 2 z_u z_v z_uv + (1 + z_u^2) z_vv) / (2 W^3)
   ========================================================================================== */

typedef struct impinn_geom {
    double z, zu, zv, zuu, zuv, zvv; /* height and its derivatives */
    double det_g, sqrt_g;            /* W^2 and W */
    double g11, g12, g22;            /* metric */
    double gi11, gi12, gi22;         /* inverse metric */
    double lb_c;                     /* c of Delta_M above */
    double K, H;                     /* Gaussian and mean curvature */
} impinn_geom;

/* z and its derivatives: h[0..5] = z, z_u, z_v, z_uu, z_uv, z_vv at (u,v), in closed form.
   Evaluates only the effects the scene has (a flat scene returns zeros at no cost). */
IMPINN_DEF void impinn_height(const impinn_scene *scene, double u, double v, double h[6]);
/* Everything in impinn_geom at (u,v). */
IMPINN_DEF void impinn_geometry(const impinn_scene *scene, double u, double v, impinn_geom *g);
/* The same from any height jet h = (z, z_u, z_v, z_uu, z_uv, z_vv): use it for your own graph
   surfaces. Pure function, thread safe. */
IMPINN_DEF void impinn_geometry_from_height(const double h[6], impinn_geom *g);

typedef struct impinn_field_stats {
    double mean, std, min, max;
} impinn_field_stats;

typedef struct impinn_geometry_stats {
    impinn_field_stats z, K, H, det_g;
    double area; /* surface area, integral of W over the square (midpoint rule) */
    int n;       /* grid size used */
} impinn_geometry_stats;

/* Statistics of z, K, H and det g over an n x n grid of cell centres (the paper's Table 2),
   and the surface area. n >= 2. */
IMPINN_DEF impinn_result impinn_geometry_statistics(const impinn_scene *scene, int n,
                                                    impinn_geometry_stats *out,
                                                    impinn_error *err);

/* ==========================================================================================
   5. IM-PINN: the network, its second-order jets, the losses, Adam, the trainer, checkpoints.

   Two formulations share this machinery. The paper's (impinn_pinn_config_init_paper, march = 0):
   one network over [0, T] with tau = t / T, described first. The default one
   (impinn_pinn_config_init, march = 1): one network per time window of local time
   s in [0, 1], a hard initial condition and scaled residuals; see "Time-marching" below
   impinn_pinn_rank for what it changes.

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
   iteration; bench/README.md has the measured tables. impinn_pinn_get_timings says
   where the time of a model goes.
   Threads (compile with -fopenmp, as `make` does by default; without it the header is plain
   C99 with libc and libm, one thread). The chunks of an evaluation are cut into
   IMPINN_PINN_GROUPS (8) groups of about equal work, each with its own gradient, added in
   group order; min(OpenMP threads at impinn_pinn_create, 8) threads run the groups. So with
   the built-in GEMM the results are bit-identical for every thread count (with a BLAS, for a
   fixed one when the BLAS is deterministic). With OpenBLAS and -fopenmp set
   OPENBLAS_NUM_THREADS=1, so OpenBLAS does not start threads inside ours (`make
   BLAS=openblas` builds without -fopenmp and leaves the threads to OpenBLAS). MPI ranks on
   one machine: OMP_NUM_THREADS = cores / ranks. Causal weighting runs its PDE chunks in order
   (threads only inside each chunk's GEMMs and loops).
   ========================================================================================== */

typedef enum impinn_sampler {
    IMPINN_SAMPLER_UNIFORM = 0,   /* i.i.d. uniform points */
    IMPINN_SAMPLER_STRATIFIED = 1 /* Latin hypercube: one point per stratum in each coordinate */
} impinn_sampler;

/* An initial condition for a time window: writes U, V at (u, v). Must be thread-compatible
   with the model (called from impinn_pinn_sample). */
typedef void (*impinn_ic_fn)(void *user, double u, double v, double *U, double *V);

typedef struct impinn_pinn_config {
    /* The number after ';' in each comment is the default of impinn_pinn_config_init (the
       recipe), with the paper's value (impinn_pinn_config_init_paper) beside it where the
       two differ. */
    /* network */
    int fourier_m;        /* m, number of frequencies (features 2m); 128 */
    double fourier_sigma; /* sigma of B; 3 (paper 10) */
    int depth;            /* hidden tanh layers; 3 (paper 4) */
    int width;            /* units per hidden layer; 64 (paper 128) */
    /* batches, drawn fresh every iteration */
    int n_pde;       /* collocation points in [0,1]^2 x [0,T]; 512 (paper 8192) */
    int n_bc;        /* boundary points; 128 (paper 2048) */
    int n_ic;        /* initial points; 0 (paper 2048: the soft initial condition) */
    int mass_slices; /* S time slices of the mass loss; 16 (paper 32) */
    impinn_sampler sampler; /* IMPINN_SAMPLER_STRATIFIED */
    /* loss weights (the mass weight and its ramp come from the scene); 1, 1, 1 */
    double w_pde, w_bc, w_ic;
    /* Adam and the learning-rate schedule:
       lr(it) = lr * min(1, (it + 1) / warmup_iters) * decay_rate^(it / (decay_steps * x))
       lr 3e-3 (paper 1e-3), beta1 0.9, beta2 0.999, adam_eps 1e-8; warmup_iters 200 (paper 0),
       decay_rate 0.5 (paper 1: constant), decay_steps 500 (paper 1000); when marching, it
       counts the iterations of the current window. x = 1, except in impinn_pinn_march with
       decay_budget > 0: a window that has B > decay_budget iterations to run (its
       iters_per_window or march_iters, the smaller, or under a wall budget its share at the
       rate of its iterations 2-101 if that is less) decays x = B / decay_budget times slower,
       so that it ends at the learning rate a window of decay_budget iterations ends at.
       decay_budget 0 (off; paper 0). */
    double lr, beta1, beta2, adam_eps;
    int warmup_iters;
    double decay_rate;
    int decay_steps;
    int decay_budget;
    double clip_norm; /* clip the gradient's 2-norm to this; 0 = off */
    /* SOAP (soap_every = N > 0; 10, paper 0 = Adam alone). For each weight matrix W (out o x
       in i) with gradient G: factors L = b L + (1 - b) G G^T and R = b R + (1 - b) G^T G
       (b = soap_beta, 0.95), whose eigenbases QL, QR are refreshed every N iterations by one
       power step Q <- orth((L + delta I) Q) (warm-started from the previous basis, delta
       1e-5 of L's largest diagonal entry); Adam then runs on G' = QL^T G QR, its second
       moment kept in that basis and its first moment rotated from W's, and the step is
       QL (m' / (sqrt(v') + eps)) QR^T. Biases keep Adam. A rollback (non-finite loss)
       restores the weights and moments, not the factors and bases. Adam in a basis where
       the curvature is nearly diagonal: measured to fit a marching window in fewer
       iterations (bench/README "SOAP"). */
    int soap_every;
    double soap_beta;
    /* Pseudo-time term tau (marching only; 0 = off, paper 0): the training gradient of each
       PDE residual also pushes N straight against it, with weight 1 / tau (section 5,
       "Time-marching"). Losses are unchanged; impinn_pinn_losses returns the loss's own
       gradient, impinn_pinn_step adds the term. 0.3, measured at no cost. */
    double pseudo_tau;
    /* Neumann relaxation tau_b (time units; marching with hard_ic only; 0 = off, paper 0).
       The Neumann residual is the conormal flux of N (section 5, "Time-marching"), so U keeps
       the flux its window starts with: U_0's for good, and the scene's initial condition need
       not have zero flux (the default cloth's U_0 has an RMS flux of 1.46 on the edges, 13.7
       where a seed spot overlaps the right edge; the SFEM's is 0). With tau_b > 0 window k's
       residual is flux(N) + rho_k flux(U_k) / (D_k sigma_k), rho_k = 1 - exp(-D_k / tau_b),
       so U's flux falls to exp(-D_k / tau_b) of U_k's over the window: the initial flux
       decays as exp(-t / tau_b) (from neumann_relax_from on). Measured from t = 0 at equal
       work: tau_b = 30 is worse to t ~ 50 (V at t = 25 0.038 -> 0.087) and better from t ~ 100
       on (0.122 -> 0.080 at t = 300); the 30-minute t <= 2000 run of one seed 0.519 -> 0.427
       at t = 2000 but 0.171 -> 0.210 at t = 500 (bench/README "The boundary flux the march
       keeps"). From t = 50 on: neumann_relax_from. */
    double neumann_relax;
    /* Start of the Neumann relaxation t_on (time units; 0 = from t = 0, paper 0): windows
       that start before t_on keep their flux (rho_k = 0). The first windows are short and
       their rates small (D_k sigma_k tiny), so a relaxed flux is a large target in N's units
       there (window 0's Neumann loss starts near 800 against a PDE loss near 1) and spoils
       them; from t_on = 50 on, tau_b = 30 keeps them as they were and still gets the later
       gain: at equal work V at t = 300 0.122 -> 0.064 (seed 1), 0.128 -> 0.083 (seed 2); in
       the 30-minute t <= 2000 runs of three seeds V at t = 500 0.156 / 0.165 / 0.171 ->
       0.133 / 0.147 / 0.160 and at t = 2000 0.399 / 0.444 / 0.519 -> 0.388 / 0.415 / 0.470,
       every seed below the best constant field. Off by default until make run, the t <= 500
       command and the PINN fit are measured with it (bench/README "Starting the relaxation
       later"). */
    double neumann_relax_from;
    /* trainer */
    uint64_t seed;     /* B, initial weights and every batch derive from it; 1 */
    int log_every;     /* a progress line every N iterations (to log_fn); 0 = none */
    impinn_log_fn log_fn; /* receives every line the library prints; NULL: stderr. Not saved
                             in checkpoints (code, not data): a loaded model logs to stderr */
    void *log_user;       /* passed to log_fn */
    int max_rollbacks; /* consecutive divergence rollbacks before IMPINN_ERR_DIVERGED; 5 */
    int max_total_rollbacks; /* rollbacks in all before IMPINN_ERR_DIVERGED (each halves the
                                learning rate for good, so 20 leave 2^-20 of it); 20 */
    /* Time window and causality (time-marching): PDE points lie in [t_start, t_end] (physical
       time; t_end <= 0 means T) and initial points at t_start, with targets from ic_fn (NULL:
       the scene's initial condition; then t_start should be 0). causal_eps > 0 weights the
       residual of time slice s by w_s = exp(-causal_eps sum_{k<s} L_k), L_k the slice's mean
       squared residual, held constant in the gradient (Wang, Sankaran, Perdikaris 2022).
       Defaults 0, 0 (all of [0, T]) and 0 (no causal weights). */
    double t_start, t_end;
    double causal_eps;
    impinn_ic_fn ic_fn;
    void *ic_user;
    /* Blocked sampling and data parallelism (section "Data-parallel training" below). The
       batch is drawn as sample_blocks equal blocks, block j from its own RNG stream; the
       counts n_pde, n_bc, n_ic (and mass_slices when the PDE points are sliced) must divide by
       it. data_ranks is the number of processes that each train a replica on their own
       blocks and sum gradients through an allreduce hook (impinn_pinn_set_parallel).
       Defaults 1 and 1: one process, one block. */
    int sample_blocks;
    int data_ranks;
    /* Time-marching (section "Time-marching" below; march = 0 is the paper's formulation and
       every field below is then unused). Windows [e_k, e_k+1] of lengths
       D_k = min(march_max, march_first * march_growth^k), the last one cut at T. */
    int march;              /* 1: one network per window, local time s in [0, 1] as input;
                               1 (paper 0) */
    double march_first;     /* D_0, time units; 2 */
    double march_growth;    /* D_k+1 / D_k, >= 1; 1.5 */
    double march_max;       /* longest window, time units; 10 */
    int march_iters;        /* impinn_pinn_train advances to the next window after this many
                               iterations in a window; 0: only impinn_pinn_next_window does;
                               1000 */
    int hard_ic;            /* 1: U = U_k + s D_k sigma_U N (the IC holds exactly); 0: IC
                               loss; 1 */
    int march_pool;         /* fixed spatial collocation points per model (PDE batches are
                               drawn from them; boundary pool: a quarter as many); 262144
                               (v0.11: 16384). ~300 bytes a point; each window's end costs a
                               forward pass over them */
    double fourier_sigma_t; /* sigma of the time column of B, 0: fourier_sigma; 1 (paper 0) */
    int gradnorm_every;     /* grad-norm weights every N iterations; 0: off (weights 1); 0 */
    double gradnorm_momentum; /* w <- m w + (1 - m) w_new; 0.9 */
    double march_focus;     /* f in [0, 1): the share of PDE draws that follow the rate at the
                               window's start (the fronts), importance-weighted; 0: uniform;
                               0 */
    int learn;              /* IMPINN_LEARN bits of the coefficients trained beside the network
                               (section 7, "The PINN method"; marching only); 0: none */
    double w_data;          /* weight of the data loss (impinn_pinn_set_observations); 1 */
    double coef_lr;         /* Adam's step for the learned coefficients, in their log (eps:
                               linear) space; 1e-3 */
    int march_state;        /* 1: U_k and V_k, the window's initial state, are two more inputs
                               of the first layer (section 5, "Time-marching"; ignored without
                               marching); 0 */
    double state_scale;     /* q: they enter as q U_k and q V_k; 16 */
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
    double pde_u, pde_v; /* the two halves of pde: mean r_U^2 and mean r_V^2 (marching) */
    double data;        /* mean squared misfit to the window's observations, in units of the
                           window's change D sigma (section 7); 0 without observations */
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

/* The paper's configuration: m 128, sigma 10, 4 x 128, 8192 / 2048 / 2048 points, Adam 1e-3,
   one network over [0, T] with input t / T and a soft initial condition (march = 0). */
IMPINN_DEF void impinn_pinn_config_init_paper(impinn_pinn_config *config);
/* The recipe that learns the pattern (bench/README "PINN accuracy"): time-marching windows
   with local time, residuals scaled to O(1), a hard initial condition (grad-norm weights
   off: measured to cost accuracy here, bench/README "Ablation") and a smaller network:
   m 128, sigma 3, sigma_t 1, 3 x 64, 512 PDE / 128 boundary points, SOAP (soap_every 10)
   at 3e-3 with a 200-iteration warm-up and halving every 500 iterations, both per window,
   and the pseudo-time term (pseudo_tau 0.3). */
IMPINN_DEF void impinn_pinn_config_init(impinn_pinn_config *config);
/* Set the numeric field `name` of a configuration ("width", "hard_ic", "causal_eps", ...:
   every int and double field by its C name; integer fields take value rounded toward zero).
   Ranges are checked by impinn_pinn_create. For command lines and ablations (build/train
   --set, bench_accuracy --recipe). Errors: ARGUMENT (NULL, unknown name, a non-finite value or
   an integer field's value outside int); on error *config is unchanged. */
IMPINN_DEF impinn_result impinn_pinn_config_set(impinn_pinn_config *config, const char *name,
                                                double value, impinn_error *err);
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
   condition ic_fn (NULL: the scene's), keeping weights and Adam state (a warm start): the
   paper formulation's manual marching (march = 0). Errors: IMPINN_ERR_RANGE unless
   0 <= t_start < t_end <= T; IMPINN_ERR_ARGUMENT for a marching model (march = 1), whose
   windows move with impinn_pinn_next_window. */
IMPINN_DEF impinn_result impinn_pinn_set_window(impinn_pinn *pinn, double t_start, double t_end,
                                                impinn_ic_fn ic_fn, void *ic_user,
                                                impinn_error *err);

/* Read-only views of the model's scene and configuration. */
IMPINN_DEF const impinn_scene *impinn_pinn_scene(const impinn_pinn *pinn);
IMPINN_DEF const impinn_pinn_config *impinn_pinn_get_config(const impinn_pinn *pinn);
/* Parameters (count in *n): writable, e.g. for tests or for loading weights yourself. */
IMPINN_DEF impinn_real *impinn_pinn_params(impinn_pinn *pinn, size_t *n);
/* Gradient of the last impinn_pinn_losses (count in *n). */
IMPINN_DEF const impinn_real *impinn_pinn_grad(const impinn_pinn *pinn, size_t *n);
/* Iterations done. */
IMPINN_DEF int64_t impinn_pinn_iteration(const impinn_pinn *pinn);

/* Where the time goes: wall seconds accumulated inside the model since it was created or
   last reset (a few clock reads per layer and chunk; negligible). Elementwise work is
   features + jets + loss. The parts count every call (impinn_pinn_sample, _losses, _step,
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
    double communication; /* the allreduce hook (data-parallel training), waiting included */
    double total;     /* impinn_pinn_step calls, end to end */
    int64_t steps;    /* impinn_pinn_step calls timed */
} impinn_pinn_timings;
/* Copy the accumulated timings into *out. */
IMPINN_DEF void impinn_pinn_get_timings(const impinn_pinn *pinn, impinn_pinn_timings *out);
/* Zero them (e.g. after warm-up iterations). */
IMPINN_DEF void impinn_pinn_reset_timings(impinn_pinn *pinn);

/* Draw a fresh batch (PDE, boundary and initial points): one draw of the model's RNG keys
   the batch, and sample block j of it comes from impinn_rng_stream(key, rank *
   sample_blocks + j) (see "Data-parallel training"). */
IMPINN_DEF void impinn_pinn_sample(impinn_pinn *pinn);
/* Losses on the current batch at the current parameters and, when want_grad, their gradient
   (impinn_pinn_grad). Uses lambda_mass of the current iteration. Deterministic. With a
   data-parallel hook (impinn_pinn_set_parallel) the results are the means over all ranks and
   the call is collective. */
IMPINN_DEF void impinn_pinn_losses(impinn_pinn *pinn, int want_grad, impinn_losses *out);
/* One training iteration: sample, losses and the training gradient (the loss's, plus the
   pseudo-time term when pseudo_tau > 0), guard, clip, Adam or SOAP. When the loss or
   gradient is not finite, the update is not applied: the state rolls back to the last good
   snapshot, the learning rate is halved, and IMPINN_ERR_NUMERIC is returned (the caller may
   go on); after config.max_rollbacks consecutive rollbacks, or config.max_total_rollbacks in
   all, it returns IMPINN_ERR_DIVERGED. With config.log_every > 0 it writes to config.log_fn
   (NULL: stderr) the progress line of every log_every-th iteration (iteration, each loss
   term, iterations/s since the previous line) and the message of every rollback, so a host
   that steps the model itself reads the same lines as impinn_pinn_train's. */
IMPINN_DEF impinn_result impinn_pinn_step(impinn_pinn *pinn, impinn_losses *out,
                                          impinn_error *err);
/* Train until impinn_pinn_iteration() == iterations (an absolute count, so a resumed run
   continues to the same end) by impinn_pinn_step, whose progress lines then also give the
   target and an ETA (and the last iteration gets one too). callback may be NULL. */
IMPINN_DEF impinn_result impinn_pinn_train(impinn_pinn *pinn, int64_t iterations,
                                           impinn_progress_fn callback, void *user,
                                           impinn_error *err);

/* Data-parallel training (MPI or any transport: the header never includes mpi.h).
   P processes ("ranks") each hold a replica made with the same scene, configuration and seed,
   config.data_ranks = P; rank r draws the global blocks r * sample_blocks + j
   (j < sample_blocks) of every batch. Block b of a batch comes from
   impinn_rng_stream(key, b), key being one draw of the model's own RNG per batch (the same
   on every rank), so P ranks with batch b draw exactly the points of one process with batch
   P b and sample_blocks = P. Each rank computes the losses (means over its points) and
   gradient of its blocks; then the hook sums, in place over the ranks, the n_params + 7
   doubles [gradient, total, pde, pde_weighted, bc, ic, mass, 1] and every rank divides by P:
   the mean of P equal-sized local means is the mean over all P b points, and the mass and
   causal terms, whose time slices lie inside blocks, average the same way. Every rank then
   holds the same gradient, takes the same divergence decision and applies the same Adam
   update: the replicas stay identical without broadcasting weights. Causal weights run over
   the slices of each block (so both layouts weight alike). causal_min and the marching
   halves pde_u and pde_v stay per rank (progress figures; the summed total already holds
   them).
   With a hook, impinn_pinn_losses and impinn_pinn_step are collective: every rank calls
   them in the same order. Cost per iteration: the local work of b points plus one allreduce
   of 8 (n_params + 7) bytes (0.66 MB at the paper size). Checkpoints: write from one rank
   (all hold the same state), restore on every rank with the same P.

   The hook: sum n doubles in place over all ranks, every rank receiving the sum (MPI:
   MPI_Allreduce(MPI_IN_PLACE, data, n, MPI_DOUBLE, MPI_SUM, comm)); return 0 on success.
   Called from the thread that calls impinn_pinn_step. */
typedef int (*impinn_allreduce_fn)(void *user, double *data, size_t n);

/* Make the model rank `rank` of config.data_ranks with the hook fn (user is passed to it).
   fn may be NULL only when data_ranks == 1 (it then removes a hook). Errors:
   IMPINN_ERR_RANGE unless 0 <= rank < data_ranks, IMPINN_ERR_ARGUMENT (NULL model, a
   missing hook); on error the model is unchanged. Not saved in checkpoints (it belongs to
   the run): set it again after impinn_pinn_load. impinn_pinn_step on a model with
   data_ranks > 1 and no hook fails with IMPINN_ERR_ARGUMENT; a hook that returns non-zero,
   or sums over a different number of ranks than data_ranks, makes impinn_pinn_step fail
   with IMPINN_ERR_IO or IMPINN_ERR_MISMATCH and leaves the model as it was. */
IMPINN_DEF impinn_result impinn_pinn_set_parallel(impinn_pinn *pinn, int rank,
                                                  impinn_allreduce_fn fn, void *user,
                                                  impinn_error *err);
/* This model's rank (0 unless set). */
IMPINN_DEF int impinn_pinn_rank(const impinn_pinn *pinn);

/* Time-marching (config.march = 1). Window k = [e_k, e_k+1], D_k = e_k+1 - e_k, holds its own
   network N_k(u, v, s) of local time s = (t - e_k) / D_k in [0, 1] (Fourier time column of
   scale fourier_sigma_t), with a linear head. With hard_ic = 1
       U(x, t) = U_k(x) + s D_k sigma_U,k N_k^U(x, s)       (V likewise)
   where U_k is the state at e_k: the scene's initial condition for k = 0 (its value, gradient
   and Delta_M in closed form), else window k-1 at s = 1, network jets included, so U_k and
   Delta_M U_k are exact and U is continuous across every window edge. sigma_U,k is the RMS of
   the physical rate Du Delta_M U_k + R_U(U_k, V_k) over the collocation pool at e_k, so N is
   O(1). Residuals are in window units, divided by that scale:
       r_U = (U_s - D_k (Du Delta_M U + R_U)) / (D_k sigma_U,k),   U_s = dU/ds
   and the Neumann residual is the conormal flux of N, so U keeps the boundary flux of U_k
   (which N cannot change at s = 0) instead of N chasing it; neumann_relax tau_b > 0 adds
   rho_k flux(U_k) / (D_k sigma_k), rho_k = 1 - exp(-D_k / tau_b), in the windows that start
   at or after neumann_relax_from t_on, so that a flux the initial condition has decays as
   exp(-(t - e) / tau_b) from the first such edge e instead of staying. With hard_ic = 0,
   U = N_k^U and an IC loss pulls N_k(x, 0) to U_k (the paper's soft condition, per window).
   State inputs (march_state = 1): the first layer also reads q U_k(x) and q V_k(x), q =
   state_scale, beside the 2m Fourier features, so N_k(x, s, U_k, V_k). A front that travels
   at speed c has U_t = -c dU/dxi, a function of the local state along its profile; with the
   state as an input one smooth map serves every front of the pattern instead of being
   relearned at each place. Their jets come from U_k's (value, d_u, d_v; d_s = 0; the L
   channel g^ij d_ij U_k = Delta_M U_k + c (z_u U_u + z_v U_v)), which the pool, the
   boundary pool and predict hold already, so the residuals stay exact and no derivative
   beyond the second is needed. Off in the recipe: measured to win at equal work (400
   iterations a window) but not in the 30-minute runs (bench/README "State inputs").
   Causal weights (causal_eps) act on these O(1) residuals, so eps is chosen once: a window
   starts with slice losses ~1, the last of S slices at weight exp(-eps (S - 1)); eps = 0.3
   with S = 16 starts it at 0.01 and opens it as the earlier slices fall (measured to help),
   eps = 1 starts it at 3e-7 and it never opens (measured to stall). Progress reports the
   smallest weight. Grad-norm weights (every
   gradnorm_every iterations; off in the default recipe, where they were measured to cost
   accuracy): with g_i the gradient of term i (pde U, pde V, bc, ic) alone,
   w_i = (sum_j |g_j|) / (n |g_i|) over the n active terms, clamped to [0.1, 10] (a nearly met
   constraint has a tiny gradient, and an unclamped weight then grows without bound and
   takes the gradient), smoothed by gradnorm_momentum.
   The PDE points of a batch are drawn from a fixed pool of march_pool spatial points (so U_k
   and its jets are computed once per window, not per iteration) with fresh local times. The
   pool must be large against the network: the same points serve every window, and a pool the
   network can fit point by point (16384, two residuals each, against 24,898 weights, each point
   drawn ~90 times a window at 3000 iterations) leaves small wiggles between its points whose
   Laplacian the next windows cannot follow, so the state grows rough and the late windows fit
   nothing (measured: the rate the state asks 38x the truth's at t = 2000). 262144 points cost
   one forward pass over them at each window's end (~1 s on one core).
   Front sampling (march_focus = f > 0): pool point i is drawn with probability
       P_i = (1 - f) / n + f rho_i / sum_j rho_j,  rho_i = |rate_U,i| / sigma_U + |rate_V,i| / sigma_V
   (the physical rates at e_k, where the fronts are) and its residuals carry sqrt(w_i),
   w_i = 1 / (n P_i), so the batch mean of w r^2 estimates the pool's mean of r^2 (unbiased;
   w <= 1 / (1 - f)); the mass term then weights by sqrt(w) too. Measured: a gain at a few
   hundred iterations a window (to t = 300), none in the 30-minute runs from t = 500 on and a
   loss at t = 500 with ~3,500 a window (bench/README), so the default is 0.
   Pseudo-time term (pseudo_tau = tau > 0): in the gradient that impinn_pinn_step follows,
   each residual is r_U + (N^U - N^U_-) / tau, N_- the network at the current parameters
   (likewise V). Its value is 0, so every loss is unchanged, and the gradient gains
       (1 / tau) sum_i (dL/dr_U,i) dN^U_i/dtheta    (likewise V; times sqrt(w_i) with focus),
   the step of the pseudo-time iteration N <- N - dtau r, which moves N straight against its
   residual. The plain gradient reaches N only through the operator's adjoint
   (dL/dN = J^T r, J = dr/dN = 1 + s d_s - (D / sigma) dR/dU - ...), which damps smooth,
   slowly varying errors such as a front that lags. It is Scale-PINN's sequential correction
   (the change since the previous iteration over a pseudo-time step) without its smoothing
   operator, evaluated where that change is 0. Measured at equal work (400 iterations a
   window to t = 300): V's error at t = 300 on the flat square 0.64 -> 0.30 with Adam and
   0.32 -> 0.19 with SOAP (tau = 0.3), on the cloth 0.43 -> 0.29 with SOAP (bench/README
   "Pseudo-time term").
   The learning-rate schedule runs on the iterations of the current window (warm start: the
   weights and Adam moments carry over to the next window). */
typedef struct impinn_window_info {
    int index;               /* current window k (0-based) */
    int count;               /* windows that cover [0, T] */
    double t_start, t_end;   /* e_k, e_k+1 (time units) */
    int64_t iterations;      /* iterations done in window k */
    double scale_U, scale_V; /* sigma_U,k and sigma_V,k (per time unit) */
    double weights[4];       /* grad-norm weights of pde U, pde V, bc, ic */
    double horizon;          /* predict answers every t in [0, horizon] */
} impinn_window_info;

/* The marching state now. Errors: ARGUMENT (NULL, or a model with march = 0). */
IMPINN_DEF impinn_result impinn_pinn_window(const impinn_pinn *pinn, impinn_window_info *out,
                                            impinn_error *err);
/* The marching model's PDE collocation pool: *u and *v point at its march_pool parametric
   points (owned by the model, valid until it is destroyed; read only). Returns the count; 0
   (and NULL pointers) for NULL arguments or a model with march = 0. A diagnostic: the pool is
   fixed for the whole run, so the residual at these points, against the residual between
   them, shows how far the chained windows fit the pool rather than the surface
   (bench/march_diagnose.c). */
IMPINN_DEF int impinn_pinn_pool(const impinn_pinn *pinn, const double **u, const double **v);
/* End window k: its network is frozen, U_k+1 = window k at s = 1 is computed at the pool
   points with its jets, the residual scales of window k+1 are measured there, and training
   continues (warm start) in window k+1. Errors: ARGUMENT (march = 0), RANGE (k is the last
   window), NUMERIC (a non-finite state; the model is unchanged), NOMEM. */
IMPINN_DEF impinn_result impinn_pinn_next_window(impinn_pinn *pinn, impinn_error *err);
/* Go back to the start of window k (1 <= k <= the current window) to train the windows from
   there again, with config's training fields when config is not NULL: windows k, k+1, ... are
   dropped, window k starts warm from window k-1's frozen weights (as impinn_pinn_next_window
   left it), and U_k and the scales of window k are the ones training made (the frozen windows
   replayed over the pools, deferred to the first call that trains: a forward pass over the
   pools a window). The iteration count, the random stream, the optimizer's moments (Adam's,
   SOAP's factors and bases), the grad-norm weights and the learning-rate scale that rollbacks
   halved go on from where they are, so a retrained window draws new batches; the count of
   consecutive rollbacks starts again. Changeable (read at every iteration or window): lr,
   beta1, beta2, adam_eps, decay_rate, decay_steps, warmup_iters, decay_budget, clip_norm,
   w_pde, w_bc, w_ic, gradnorm_momentum, soap_beta, pseudo_tau, neumann_relax,
   neumann_relax_from, log_every, log_fn, log_user, max_rollbacks, max_total_rollbacks; every
   other field sized buffers, pools, the window table, the batches' slices or the network at
   create, or shaped the frozen windows, and must equal the model's (ic_fn and ic_user are
   taken as given). The fast loop for late windows: rewind a trained model to a window edge,
   retrain a few windows with one change, and score them against the exact dynamics from the
   model's state there (impinn_sfem_set_state; bench/late_window.c). Errors (the model
   unchanged): ARGUMENT (NULL model, march = 0, learned coefficients, a fixed field changed:
   named), RANGE (k outside [1, current window], or a changed field out of its range). */
IMPINN_DEF impinn_result impinn_pinn_rewind(impinn_pinn *pinn, int k,
                                            const impinn_pinn_config *config, impinn_error *err);
/* Train the windows up to the one that holds t_until (0 < t_until <= T), each for an even
   share of the wall seconds left (seconds > 0) and at most iters_per_window iterations of it
   (> 0); at least one of the two budgets must be set. A resumed model continues from its
   window and iteration count. With config.decay_budget > 0 each window's learning rate decays
   over its budget (the schedule's x, impinn_pinn_config); under a wall budget that depends on
   the machine's speed, so only iteration budgets repeat bit for bit. Between windows
   impinn_pinn_next_window runs, and with config.log_every > 0 a line "impinn: window k/K done
   (t = e), ETA" goes to log_fn. callback is impinn_pinn_train's (return non-zero to stop:
   IMPINN_ERR_INTERRUPTED). Data-parallel (a hook set, data_ranks > 1): call it on every rank
   with the same arguments; a wall budget then runs on rank 0's clock (the hook sums one
   "window over" flag after every iteration, and once a window its budget), so every rank
   moves on at the same iteration with the same schedule; a callback that stops must agree
   over the ranks too (examples/train_mpi.c). Errors: ARGUMENT (march = 0, no budget, t_until
   outside (0, T]) and those of impinn_pinn_train and impinn_pinn_next_window. */
IMPINN_DEF impinn_result impinn_pinn_march(impinn_pinn *pinn, double t_until, double seconds,
                                           int64_t iters_per_window, impinn_progress_fn callback,
                                           void *user, impinn_error *err);
/* Window edge e_k for a configuration and end time T (e_0 = 0; e_k = T for k >= count). */
IMPINN_DEF double impinn_march_edge(const impinn_pinn_config *config, double T, int k);

/* Inference at n points uvt[3i..3i+2] = (u, v, t), t in physical time units. Fills U, V and,
   when derivatives != 0, U_t, V_t (per time unit) and lap_U, lap_V (Delta_M, per parametric
   length^2). Chunked through preallocated workspace: no allocation. A marching model answers
   from the window that holds t (the later one at an edge), and only t <= horizon
   (impinn_pinn_window): later times are an IMPINN_ERR_RANGE. */
typedef struct impinn_prediction {
    double U, V, U_t, V_t, lap_U, lap_V;
} impinn_prediction;
IMPINN_DEF impinn_result impinn_pinn_predict(impinn_pinn *pinn, size_t n, const double *uvt,
                                             int derivatives, impinn_prediction *out,
                                             impinn_error *err);

/* Checkpoints: scene text, configuration, B, weights, Adam moments, iteration, learning-rate
   scale and RNG state, little-endian with a CRC-32. Saving is atomic (temporary file, fsync,
   rename). A reader checks the magic, the version, the CRC and every size before it touches a
   model; impinn_pinn_restore into an existing model also checks the architecture.
   The byte layout of version 12 (size in bytes, field):
     8       magic IMPINNCK
     4       u32 format version (12)
     96      24 x i32: fourier_m, depth, width, n_pde, n_bc, n_ic, mass_slices, sampler,
             warmup_iters, decay_steps, log_every, max_rollbacks, sample_blocks, data_ranks,
             max_total_rollbacks, march, march_iters, hard_ic, march_pool, gradnorm_every, learn,
             march_state, soap_every, decay_budget
     208     26 x f64: fourier_sigma, w_pde, w_bc, w_ic, lr, beta1, beta2, adam_eps, decay_rate,
             clip_norm, t_start, t_end, causal_eps, march_first, march_growth, march_max,
             fourier_sigma_t, gradnorm_momentum, march_focus, w_data, coef_lr, state_scale,
             soap_beta, pseudo_tau, neumann_relax, neumann_relax_from
     8       u64 seed
     8       i64 iteration
     8       f64 learning-rate scale (halved by each rollback)
     32      4 x u64 RNG state (xoshiro256**)
     8       u64 parameter count P
     4       u32 scene text length L
     L       scene text (impinn_scene_to_text, parses back to the same scene)
     24m     3m x f64 Fourier matrix B (row-major m x 3)
     8P      P x f64 parameters (per layer: W row-major out x in, then b)
     8P      P x f64 Adam first moments
     8P      P x f64 square roots of the Adam second moments (RMS: v itself overflows float;
             with SOAP, a weight matrix's are those of its rotated gradient)
     8S      SOAP only (soap_every > 0): per weight matrix (out o x in i, layers in order) its
             factors L (o x o) and R (i x i), then its bases QL and QR, row-major f64;
             S = sum 2 (o^2 + i^2)
     4       marching only (march = 1): u32 current window k
     8       marching only: i64 iterations done in window k
     32      marching only: 4 x f64 grad-norm weights (PDE U, PDE V, Neumann, IC)
     8kP     marching only: k x P x f64, the frozen weights of windows 0 ... k-1
     16(k+1) marching only: (k + 1) x 2 x f64, the scales sigma_U, sigma_V of windows 0 ... k
     120     learned coefficients only (learn != 0): 5 x (f64 coordinate, f64 Adam m, f64 Adam v),
             in the order F0, k, Du, Dv, eps
     8       learned coefficients only: i64 Adam steps of the coefficients
     4       learned coefficients only: u32 CRC-32 of the observations trained on
     40(k+1) learned coefficients only: (k + 1) x 5 x f64, the coefficients at the start of windows
             0 ... k
     4       u32 CRC-32 (IEEE) of every byte before it
   A marching model's U_k at the pools is not stored: the first call that trains on (sample,
   losses, step, train, next_window, restore) replays the frozen windows over the pools with
   the operations of training, in the same order, so a resumed run is bit-identical to an
   uninterrupted one (tested), and a model loaded to predict never pays for it (one forward
   pass over the pools a frozen window: ~1 s a window on one core at march_pool 262144).
   Version 8 files and older, which lack the scales, replay at loading.
   With learned coefficients the scene text holds their starting values, and the replay sets each
   window's coefficients before its scales, as training did. The observations are not stored:
   attach the same ones with impinn_pinn_set_observations after loading (other ones are refused by
   their CRC).
   Values are stored as f64 whatever impinn_real is, so float and double builds read each other's
   checkpoints (float -> f64 -> float is exact). Version 11 files (v0.16) load with
   neumann_relax_from = 0 (the relaxation from t = 0, as they were trained). Version 10 files
   (v0.13-v0.15) load with neumann_relax = 0 (the boundary flux kept, as they were trained).
   Version 9 files (v0.12) load with decay_budget = 0 (the schedule they were trained with).
   Version 8 files (v0.11) load with their own march_pool (16384, the default then). Version 7
   files (v0.10) load without the pseudo-time term (pseudo_tau = 0, as they were trained).
   Version 6 files (v0.9) load with Adam (soap_every = 0, as they were trained). Version 5 files
   (v0.6-v0.8) load without state inputs (march_state = 0, as they were trained). Version 4 files
   (v0.5) load without learned coefficients. Version 3 files (v0.3-v0.4, 18 x f64) load with
   march_focus = 0 (uniform sampling, as they were trained). Version 2 files (v0.2, 15 x i32 and
   13 x f64, without the marching fields) load as the paper's formulation (march = 0); version 1
   files (v0.1, 12 x i32, without sample_blocks, data_ranks and max_total_rollbacks) still load,
   as one block on one rank with max_total_rollbacks = 20. The rank of a data-parallel replica
   and its allreduce hook belong to the run, not to the file: set them again with
   impinn_pinn_set_parallel after loading. */
IMPINN_DEF impinn_result impinn_pinn_save(const impinn_pinn *pinn, const char *path,
                                          impinn_error *err);
/* Create a model from a checkpoint (its own scene and configuration). On error *out = NULL.
   A marching model (version 9 or later) is ready to predict at once; the first call that
   trains on first rebuilds U_k at its pools (one forward pass over them a frozen window). */
IMPINN_DEF impinn_result impinn_pinn_load(impinn_pinn **out, const char *path, impinn_error *err);
/* Restore a checkpoint into an existing model of the same architecture (resume). A truncated,
   corrupt or mismatched file fails and leaves *pinn untouched. */
IMPINN_DEF impinn_result impinn_pinn_restore(impinn_pinn *pinn, const char *path,
                                             impinn_error *err);

/* ==========================================================================================
   6. SFEM reference: P1 surface finite elements for Gray-Scott on the lifted grid.

   Mesh. n x n vertices x_ij = (u_i, v_j, z(u_i, v_j)), u_i = i/(n-1), v_j = j/(n-1), vertex
     index j*n + i. Cell (i,j) is split along its diagonal (i,j)-(i+1,j+1). Edge lengths are
     the 3D chords |x_a - x_b|. All further geometry is intrinsic (lengths only):
       area      Kahan's stable Heron, a >= b >= c:
                 A = sqrt((a+(b+c)) (c-(a-b)) (c+(a-b)) (a+(b-c))) / 4
       cot       cot(angle opposite a) = (b^2 + c^2 - a^2) / (4 A)
       weight    w_ij = (cot alpha_ij + cot beta_ij) / 2 over the one or two opposite angles
     Mollification (Sharp-Crane): with delta = mollify * (mean edge length), the smallest
       eps = max(0, max over triangles and corners of delta - (l_i + l_j - l_k)) is added to
       every length, so every triangle inequality holds with margin delta. On a lifted smooth
       graph eps is 0 (every lifted triangle has area >= h^2/2); it guards slivers.
     Intrinsic Delaunay (Fisher-Springborn-Bobenko-Schroder): while an interior edge has
       w_ij < 0 it is flipped in the intrinsic metric (the two triangles are unfolded into
       the plane; the new edge length is the distance of the two opposite corners). The
       polyhedral surface and its vertices are unchanged; only the connectivity and the
       weights change, and every interior weight ends >= 0. A boundary edge cannot flip: the
       few whose one opposite angle stays obtuse (a handful on a steep 200 x 200 cloth) get
       w = 0 with delaunay = 1, a rank-one PSD change of K local to that edge (K stays
       symmetric with zero row sums). Then every off-diagonal of K is <= 0, M + dt D K is an
       M-matrix with lumped mass, and the discrete maximum principle holds.
   Assembly. K_ij = -w_ij (i != j), K_ii = sum_j w_ij: symmetric, zero row sums, PSD.
     Lumped (barycentric) mass m_i = sum over triangles at i of A_t / 3. Consistent mass
     (option): M_ij = sum A_t / 12 (i != j), M_ii = sum A_t / 6; its row sums are m_i.
   Time stepping (Neumann natural; R_U = -U V^2 + F (1 - U), R_V = U V^2 - (F + k) V, F =
     impinn_feed_rate at the vertices, plus cfg.source when set). The reaction always uses the
     lumped mass m (diagonal), the time derivative M (lumped m or consistent). First order:
       IMEX        (M + dt Du K) U' = M U + dt m R_U(U, V)        (reaction explicit)
                   (M + dt Dv K) V' = M V + dt m R_V(U, V)
       LINEARIZED  (M + dt Du K + dt m (V^2 + F)) U' = M U + dt m F
                   (M + dt Dv K + dt m (F + k))   V' = M V + dt m U V^2
                   the loss terms -(V^2 + F) U and -(F + k) V implicit on the diagonal, the
                   sources F and U V^2 explicit: with lumped mass and all weights >= 0 the
                   matrices are M-matrices and U', V' >= 0 for every dt > 0.
     Second order (Ascher-Ruuth-Wetton 1995), one family with step ratio w = dt / dt_prev:
       (a0 M + th dt D K) X' = M (al0 X + al1 X_prev) - (1 - th) dt D K X
                               + dt m (be0 R(X) + be1 R(X_prev))
       SBDF2  a0 = (1 + 2w)/(1 + w), al0 = 1 + w, al1 = -w^2/(1 + w), th = 1, be0 = 1 + w,
              be1 = -w: variable-step BDF2 with the reaction extrapolated linearly to t + dt
       CNAB2  a0 = 1, al0 = 1, al1 = 0, th = 1/2, be0 = 1 + w/2, be1 = -w/2: Crank-Nicolson
              with the reaction extrapolated to the midpoint t + dt/2 (Adams-Bashforth 2)
     (IMEX is a0 = al0 = th = be0 = 1.) The first step after init or set_state has no X_prev
     and is taken with the one-step member (SBDF1 = IMEX; CN with R(X)): its O(dt^2) local
     error keeps the global order 2. Steps grow by at most 2x (variable-step BDF2 is
     zero-stable below 1 + sqrt 2), and advance_to reaches its time in equal steps. Neither
     second-order scheme keeps U, V >= 0 by construction (al1 < 0, be1 < 0, and CN's explicit
     half of K); measured limits are in bench/README.md.
   Adaptive steps (cfg.tol > 0). Milne's device: the solution X' is compared with the
     extrapolation of the history of the scheme's own order (linear for first order,
     quadratic for second), est = max over U, V of |X' - pred|_dM / |X'|_dM; a step with
     est > tol is rejected and retried shorter (factor max(0.2, 0.9 (tol/est)^(1/(p+1)))).
     The next step is dt (0.9 (tol/est)^(0.7/(p+1)) (est_prev/tol)^(0.4/(p+1))) (a PI
     controller, Gustafsson 1991), the factor clamped to [0.2, 2] and to 1 after a
     rejection, dt to [dt_min, dt_max]. While the history holds fewer than p + 1 states
     (the first steps, and after set_state) the predictor has the order the history allows
     (X^n itself, then linear): a larger estimate, so the first steps start short and are
     checked too. est measures the local error of the step within a factor of a few
     (bench/README.md): tol is a knob for the error per step, not a bound.
   Solver. The two systems are solved together by Jacobi-preconditioned CG (SPD,
     mass-dominated: condition about 1 + 8 dt D / h^2), started from the Lagrange
     extrapolation of the last cfg.extrapolate + 1 solutions to t + dt (error O(dt^(p+1)): at
     the paper's parameters 3 to 6 iterations a solve instead of 15 from X^n). The matrix is
     applied as a symmetric 4-offset stencil (offsets 1, n-1, n, n+1 of the vertex index,
     which hold every lifted edge and most flipped ones) plus a short list of longer
     intrinsic edges. Threads (OpenMP) split every loop of a step into fixed blocks of 512
     rows; sums are added per block, then in block order, so results are bit-identical for
     any thread count.
   Mass balance (discrete, exact). Since 1^T K = 0 and 1^T M = m^T, with Q = m^T U:
       a0 (Q^(n+1) - Q^n) + al1 (Q^n - Q^(n-1)) = dt m^T R~^n
     (R~ the reaction the step used; IMEX: Q^(n+1) - Q^n = dt m^T R_U^n). So the mass changes
     by the filtered reaction rho^n = (dt m^T R~^n - al1 rho^(n-1)) / a0, and
     int U dM(t) - int U dM(0) - sum_n rho^n is zero up to the solver's residual 1^T r. With
     mass_fix (default) each solution is shifted by the constant c = 1^T r / 1^T A 1 (a
     direction K does not see; |c| ~ cg_tol), which makes it zero to round-off. IMEX keeps
     U, V >= 0 (all weights >= 0, lumped mass) while dt (V^2 + F) <= 1 and dt (F + k) <= 1;
     LINEARIZED for any dt.
   ========================================================================================== */

typedef enum impinn_sfem_scheme {
    IMPINN_SFEM_IMEX = 0,       /* first order: diffusion implicit, reaction explicit */
    IMPINN_SFEM_LINEARIZED = 1, /* first order: also the linear loss terms implicit
                                   (positivity for any dt) */
    IMPINN_SFEM_SBDF2 = 2,      /* second order: BDF2 diffusion, extrapolated reaction */
    IMPINN_SFEM_CNAB2 = 3       /* second order: Crank-Nicolson diffusion, Adams-Bashforth 2
                                   reaction */
} impinn_sfem_scheme;
#define IMPINN_SFEM_SCHEME_COUNT 4

/* The scheme's name as programs spell it: "imex", "linearized", "sbdf2", "cnab2"; NULL for a
   value outside the enum. Static storage, thread safe. */
IMPINN_DEF const char *impinn_sfem_scheme_name(int scheme);

struct impinn_sfem;
/* A source added to the reaction terms: fill SU[i], SV[i] (1/time) for every vertex i
   (u = (i % n)/(n - 1), v = (i / n)/(n - 1)) at time t. Called from the step for the
   explicit time levels it uses (t^n, and t^(n-1) for the two-step schemes), once a time:
   the values must depend on i and t only, since they are kept for the next step and for
   retries (set_state forgets them). It must not change the solver. Used for forcing and
   for manufactured solutions. */
typedef void (*impinn_sfem_source_fn)(void *user, double t, const struct impinn_sfem *s,
                                      double *SU, double *SV);

/* Configuration of impinn_sfem_create. Start from impinn_sfem_config_init and edit. */
typedef struct impinn_sfem_config {
    int n;                     /* vertices per side, 2..4096 (default 200: 40,000 vertices) */
    double dt;                 /* time step, > 0 (default 1; t in scene time units) */
    int delaunay;              /* 1: intrinsic Delaunay flips, and boundary edges (which
                                  cannot flip) whose opposite angle stays obtuse get weight 0
                                  (default); 2: flips only; 0: the lifted grid as it is */
    int consistent_mass;       /* 1: consistent mass in the time derivative (default 0) */
    impinn_sfem_scheme scheme; /* default IMPINN_SFEM_IMEX */
    double mollify;            /* margin delta / mean edge length, <= 0.1 (default 1e-6);
                                  <= 0: off, a degenerate triangle is then rejected */
    double cg_tol;             /* stop at ||b - A x||_2 <= cg_tol ||b||_2 (default 1e-10) */
    int cg_max_iter;           /* per solve (default 1000); reaching it is not an error */
    int mass_fix;              /* 1: shift each solution onto the exact balance (default 1) */
    int extrapolate;           /* CG starts from the Lagrange extrapolation of this order of
                                  the last steps, 0..5 (default 4); 0: from X^n */
    double tol;                /* > 0: adaptive steps holding the estimated local error of each
                                  step to tol (relative, L2(dM), the worse of U and V); dt is
                                  then the first step (default 0: fixed dt) */
    double dt_min, dt_max;     /* adaptive limits (defaults 1e-6 and 50); a step that would
                                  need dt < dt_min is a NUMERIC error */
    int threads;               /* OpenMP threads of the step (compiled with -fopenmp): 0 = the
                                  OpenMP default, 1 = serial (default 0). Results are
                                  bit-identical for every count (fixed-block reductions) */
    impinn_sfem_source_fn source; /* optional (default NULL) */
    void *source_user;         /* passed to source */
} impinn_sfem_config;

/* Mesh quality of the triangulation in use (after mollification and flips). */
typedef struct impinn_mesh_quality {
    int vertices, triangles, edges; /* edges: distinct vertex pairs after flips */
    double min_angle_deg, max_angle_deg;
    int negative_lifted;   /* edges with w < 0 on the lifted grid, before any flip */
    int negative_weights;  /* edges with w < 0 in the operator in use (after flips and
                              clamping; w < 0 means below -1e-12 (1 + |cot a| + |cot b|)) */
    int negative_boundary; /* boundary edges with w < 0 after the flips (not flippable) */
    int clamped;           /* of these, set to w = 0 (delaunay = 1) */
    double min_weight;     /* smallest w_ij in use */
    int flips;             /* intrinsic edge flips performed */
    double mollify_eps;    /* length added to every edge (0 when none was needed) */
    double area;           /* sum of triangle areas (= sum of lumped masses) */
} impinn_mesh_quality;

/* Solver state. Allocated by impinn_sfem_create, released by impinn_sfem_destroy. Fields are
   read-only for users except U and V (see impinn_sfem_set_state). Not thread safe: one
   thread per object (different objects in different threads are fine). */
typedef struct impinn_sfem {
    impinn_sfem_config cfg;
    impinn_mesh_quality quality;
    int n, nv;          /* vertices per side, n*n vertices */
    double Du, Dv, k;   /* from the scene */
    double *z;          /* heights at the vertices [nv] */
    double *F;          /* feed rate at the vertices [nv] */
    double *U, *V;      /* current fields [nv] */
    double *mass;       /* lumped mass m_i [nv]: the dM weights of the vertices */
    /* stiffness: diagonal and CSR off-diagonal part (rows = vertices, columns ascending) */
    double *K_diag;     /* [nv] */
    int *row_ptr;       /* [nv + 1] */
    int *col;           /* [nnz] */
    double *K_off;      /* [nnz] */
    double *M_diag, *M_off; /* consistent mass ([nv], [nnz]); NULL when lumped */
    int nnz;            /* off-diagonal entries */
    int ntri;           /* triangles of the triangulation in use */
    int *tri;           /* [3 ntri] vertex indices (counter-clockwise in (u,v) before flips) */
    /* time and statistics */
    double t;           /* current time */
    long steps;         /* steps taken */
    int last_iters[2];  /* CG iterations of the last step, U and V */
    double last_resid[2]; /* relative residuals ||b - A x|| / ||b|| of the last step */
    long total_iters;   /* CG iterations, U and V summed, since init */
    double last_step_seconds, total_step_seconds; /* rejected attempts included */
    /* time-step statistics (also with fixed dt): accepted steps are `steps` */
    long rejected;      /* adaptive steps rejected by the error test and retried */
    double dt_min_used, dt_max_used; /* smallest and largest accepted step */
    double dt_next;     /* the step the controller proposes next (fixed: cfg.dt) */
    double last_error;  /* error estimate of the last step / tol (adaptive; 0 before one) */
    /* mass balance of the scheme (U): see the section comment */
    double mass0;       /* m^T U at t = 0 (or at impinn_sfem_set_state) */
    double reaction;    /* sum_n dt_n m^T R_U^n */
    double reaction_abs; /* sum_n dt_n m^T |R_U^n| */
    /* private */
    double *w_;          /* workspace: pair vectors, 2 blocks of nv + 2 halo_ each */
    double *ks_, *ms_;   /* K (and consistent M) off-diagonals as 4 offset arrays */
    double *as_;         /* consistent mass: a M + b K per component [2][4] */
    double as_key_[4];   /* the (a_0, b_0, a_1, b_1) as_ holds */
    int *rem_row_, *rem_col_; /* off-diagonals outside the stencil, both directions, by row */
    double *rem_k_, *rem_m_;
    int nrem_, halo_, lag_, off_[4];
    int prev_valid_;     /* steps of extrapolation history held */
    int hist_[8];        /* ring of history slots: X^(n-1), X^(n-2), ... */
    double hdt_[8];      /* t^n - t^(n-1), t^(n-1) - t^(n-2), ... */
    double rho_prev_;    /* the last step's filtered reaction (two-step balance) */
    double dkey_[3], dsum_[2]; /* (a0, bk_0, bk_1) the D, ID, E slots hold, and sum E */
    double src_t_[2];    /* times of the source held in the S0, S1 slots (-inf: none) */
    double err_prev_;    /* the controller's previous error ratio */
    int threads_, nblk_; /* threads in use; row blocks of IMPINN__SFEM_BS */
    double *blk_;        /* per-block partial sums [nblk_ * 8] */
    int *rem_blk_;       /* first remainder entry of each row block [nblk_ + 1] */
} impinn_sfem;

/* Mass figures of the scheme at the current time (all integrals with dM = lumped mass). */
typedef struct impinn_sfem_balance {
    double t;
    double mass;        /* int U dM */
    double drift;       /* int U dM(t) - int U dM(0): the physical change, not an error */
    double reaction;    /* int_0^t int R_U dM dt, the scheme's own left-endpoint sum */
    double residual;    /* drift - reaction */
    double residual_rel; /* residual / int_0^t int |R_U| dM dt (0 before the first step) */
    double mass_V;      /* int V dM */
} impinn_sfem_balance;

/* CG report for impinn_sfem_solve. */
typedef struct impinn_cg_info {
    int iterations;
    double residual; /* ||b - A x||_2 / ||b||_2 (recursive residual) */
} impinn_cg_info;

/* n = 200, dt = 1, delaunay = 1 (flips + boundary clamp), lumped, IMEX, mollify = 1e-6,
   cg_tol = 1e-10, cg_max_iter = 1000, mass_fix = 1, extrapolate = 4, tol = 0 (fixed dt),
   dt_min = 1e-6, dt_max = 50, threads = 0, no source. */
IMPINN_DEF void impinn_sfem_config_init(impinn_sfem_config *config);
/* Set the numeric field `name` of an SFEM configuration ("n", "dt", "scheme", "tol",
   "threads", ...: every field above but source and source_user, by its C name), checking the
   range impinn_sfem_create checks, so a command line can name the bad option at once.
   Integer fields need an integral value. Errors: ARGUMENT (NULL, unknown name), RANGE
   ("sfem.tol = 2 (need 0 <= tol < 1; 0 is fixed dt)"); on error *config is unchanged. */
IMPINN_DEF impinn_result impinn_sfem_config_set(impinn_sfem_config *config, const char *name,
                                                double value, impinn_error *err);

/* Build the mesh, its quality report, K and M, F at the vertices and the scene's initial
   condition (impinn_initial_condition) at the vertices; t = 0. `config` comes from
   impinn_sfem_config_init, then edited.
   Errors (*s is then zeroed, which impinn_sfem_destroy accepts): ARGUMENT for NULL pointers;
   RANGE for n outside 2..4096, dt <= 0 or not finite, NaN or out-of-range options, a scene
   with negative or non-finite Du, Dv, F0, k or T <= 0; NUMERIC when a height is not finite
   or a triangle is degenerate with mollification off; NOMEM. The scene is read, not kept.
   Cost: O(n^2) time plus n^2 height evaluations; memory about 55 n^2 doubles kept, 85 n^2 at
   the peak of the build (n = 1000: 0.7 GB). Release with impinn_sfem_destroy. */
IMPINN_DEF impinn_result impinn_sfem_create(impinn_sfem *s, const impinn_scene *scene,
                                            const impinn_sfem_config *config, impinn_error *err);
/* Release everything; *s is zeroed. NULL or a zeroed struct is fine. */
IMPINN_DEF void impinn_sfem_destroy(impinn_sfem *s);

/* Take `steps` time steps: of cfg.dt (two-step schemes: at most 2x the previous step), or,
   adaptive, `steps` accepted steps of the controller's length. No allocation. Errors:
   ARGUMENT (steps < 0); NUMERIC when a field turns NaN/Inf with fixed dt, or when an adaptive
   step would need dt < dt_min (the state is then the one before the failing step). CG
   stopping at cg_max_iter is reported in last_resid, not as an error. */
IMPINN_DEF impinn_result impinn_sfem_step(impinn_sfem *s, int steps, impinn_error *err);
/* Advance to time t_end exactly: IMEX and LINEARIZED with fixed dt take steps of dt, the
   last one shortened to land on t_end; SBDF2, CNAB2 and adaptive steps divide what is left
   into equal steps no longer than the planned one (no short last step to spoil the step
   ratio). t_end < s->t (or NaN) is an ARGUMENT error; t_end == s->t does nothing. */
IMPINN_DEF impinn_result impinn_sfem_advance_to(impinn_sfem *s, double t_end, impinn_error *err);
/* Replace the state: t, U, V (nv values each, copied) and restart the balance at t.
   Errors: NULL, non-finite values. On error nothing changes. */
IMPINN_DEF impinn_result impinn_sfem_set_state(impinn_sfem *s, double t, const double *U,
                                               const double *V, impinn_error *err);
/* The scheme's mass figures now. */
IMPINN_DEF impinn_sfem_balance impinn_sfem_mass_balance(const impinn_sfem *s);

/* Values of the P1 fields at (u,v) (clamped into [0,1]^2) by barycentric interpolation in
   the parametric triangle of the lifted grid (also with flips: the intrinsic triangulation
   shares the vertices and nodal values). U or V may be NULL. */
IMPINN_DEF void impinn_sfem_state_at(const impinn_sfem *s, double u, double v, double *U,
                                     double *V);
/* The same for any nodal field f[nv]. */
IMPINN_DEF double impinn_sfem_interpolate(const impinn_sfem *s, const double *f, double u,
                                          double v);

/* y = (a M + b K) x for the mesh's M (lumped, or consistent when enabled) and K. */
IMPINN_DEF void impinn_sfem_apply(const impinn_sfem *s, double a, double b, const double *x,
                                  double *y);
/* Solve (a M + b K) x = rhs by Jacobi-PCG with x as the initial guess (a > 0, b >= 0), to
   cfg.cg_tol within cfg.cg_max_iter. Uses s's workspace (not during a step). Errors:
   ARGUMENT (a <= 0, b < 0, NaN, NULL), NUMERIC (breakdown). */
IMPINN_DEF impinn_result impinn_sfem_solve(impinn_sfem *s, double a, double b, const double *rhs,
                                           double *x, impinn_cg_info *info, impinn_error *err);

/* ==========================================================================================
   7. Inverse problems: the coefficients behind an observed pattern.
     Someone who has seen a pattern on a surface asks which F0, k, Du, Dv (and eps, the
     amplitude of the chemical potential) make it. Observations are scattered values of V
     (and optionally U) at (u, v, t), t in the scene's time units. The scene supplies the
     surface, the initial condition and the starting values; two methods fit the rest:
       impinn_sfem_fit    Levenberg-Marquardt through the reference solver: each trial runs
                          the SFEM from t = 0 to the last observation; sensitivities come
                          from finite differences (no derivatives of the solver are needed).
       impinn_pinn_fit    the same Gauss-Newton fit with marching PINNs as the forward
                          model, sensitivities from warm-started marches ("The PINN fit"
                          below): what build/infer's default method runs.
       the PINN method    impinn_pinn_config.learn: the coefficients are trained beside the
                          marching network ("The PINN method" below). It fails on sparse
                          snapshots (bench/README), and impinn_pinn_fit replaces it there.
     Estimates live in log space for F0, k, Du, Dv (so they stay positive) and in linear
     space for eps; each is clamped to impinn_coef_range.
   ========================================================================================== */

/* The learnable coefficients: indices, and bits of a mask (IMPINN_LEARN(IMPINN_COEF_K)). */
enum { IMPINN_COEF_F0, IMPINN_COEF_K, IMPINN_COEF_DU, IMPINN_COEF_DV, IMPINN_COEF_EPS,
       IMPINN_COEF_COUNT };
#define IMPINN_LEARN(c) (1 << (c))
#define IMPINN_LEARN_ALL ((1 << IMPINN_COEF_COUNT) - 1)

/* "F0", "k", "Du", "Dv", "eps" (the scene keys are F0, k, Du, Dv, potential_eps); NULL for an
   index outside [0, IMPINN_COEF_COUNT). Thread safe. */
IMPINN_DEF const char *impinn_coef_name(int c);
/* The physical range an estimate is kept in: F0, k in [1e-4, 0.5] per time unit; Du, Dv in
   [1e-9, 1e-2] (parametric length)^2 per time unit; eps in [-1, 1]. */
IMPINN_DEF void impinn_coef_range(int c, double *lo, double *hi);
/* The scene's value of coefficient c (F0, k, Du, Dv or potential_eps); NaN outside. */
IMPINN_DEF double impinn_scene_coef(const impinn_scene *scene, int c);
/* Set coefficient c and re-derive the scene's effects (impinn_scene_prepare). Errors: ARGUMENT
   (NULL, c outside), RANGE (x outside impinn_coef_range or not finite); the scene is then
   unchanged. */
IMPINN_DEF impinn_result impinn_scene_set_coef(impinn_scene *scene, int c, double x,
                                               impinn_error *err);
/* Parse a comma-separated list of names ("F0,k,Du,Dv"; "eps" or "potential_eps"; spaces
   allowed) into a mask of IMPINN_LEARN bits. Errors: PARSE naming the unknown entry, or an
   empty list; *mask is then unchanged. */
IMPINN_DEF impinn_result impinn_learn_parse(const char *list, int *mask, impinn_error *err);

/* One observation: V (and U, NaN when not observed) at parametric (u, v) and time t. */
typedef struct impinn_observation {
    double u, v, t, U, V;
} impinn_observation;

/* A set of observations, sorted by time (rows of one time keep their file order). Made by
   impinn_observations_parse / _load, released by impinn_observations_destroy. */
typedef struct impinn_observations {
    impinn_observation *rows; /* [n] */
    size_t n;
    int has_U;                /* 1 when U was observed too (header u,v,t,U,V) */
    int n_times;              /* distinct observation times */
    double *times;            /* [n_times], ascending */
    size_t *first;            /* [n_times + 1]: rows of times[j] are [first[j], first[j+1]) */
} impinn_observations;

/* Observations from CSV text: a header line `u,v,t,V` or `u,v,t,U,V` (spaces around names
   allowed), then one row per observation; '#' starts a comment line; blank lines are skipped.
   `source` names the text in messages. Every value must be a finite number; u and v must lie
   in [0, 1]; t in [0, t_max] (t_max: the horizon asked for; pass INFINITY for none).
   Errors name source, line and column ("obs.csv:12: column 3 (t): -1 is negative"): PARSE for
   a wrong header, a row with the wrong number of fields, text that is not a number, NaN or
   infinity, or no observations at all; RANGE for u, v, t outside; ARGUMENT for NULL; NOMEM.
   On error *obs is unchanged. */
IMPINN_DEF impinn_result impinn_observations_parse(impinn_observations *obs, const char *text,
                                                   size_t len, const char *source, double t_max,
                                                   impinn_error *err);
/* The same from a file (at most 256 MiB); IO errors name the path. */
IMPINN_DEF impinn_result impinn_observations_load(impinn_observations *obs, const char *path,
                                                  double t_max, impinn_error *err);
/* Write observations as CSV (the header follows has_U; 17 significant digits, C locale),
   atomically. Errors: ARGUMENT, IO naming the path. */
IMPINN_DEF impinn_result impinn_observations_save(const impinn_observations *obs,
                                                  const char *path, impinn_error *err);
/* Release the rows; *obs is zeroed. NULL or a zeroed struct is fine. */
IMPINN_DEF void impinn_observations_destroy(impinn_observations *obs);

/* Synthetic observations from a solver state: `count` points drawn uniformly in [0, 1]^2 from
   rng, the SFEM's V (and U when with_U) there at time s->t, each multiplied by
   (1 + noise N(0, 1)) (relative noise: 0.01 is 1%). Appends to *obs (a zeroed struct to
   start), keeping it sorted; s->t must not be earlier than obs's last time. For tests,
   benchmarks and examples/observe.c. Errors: ARGUMENT, NOMEM (then *obs is unchanged). */
IMPINN_DEF impinn_result impinn_observations_add_sfem(impinn_observations *obs,
                                                      const impinn_sfem *s, size_t count,
                                                      int with_U, double noise, impinn_rng *rng,
                                                      impinn_error *err);

/* The SFEM fit. */
typedef struct impinn_fit_config {
    int learn;                /* IMPINN_LEARN bits (default F0, k, Du, Dv) */
    impinn_sfem_config sfem;  /* the solver of each trial (default impinn_sfem_config_init) */
    int max_iterations;       /* Levenberg-Marquardt iterations per level (default 20) */
    double tol;               /* stop when a step lowers the misfit by less than tol of it
                                 (default 1e-4) */
    int mesh_check;           /* 1 (default): fit first on the coarse level (n/2, 2 dt), start
                                 the fine fit there, and count the difference as spread */
    impinn_log_fn log_fn;     /* one line per iteration when non-NULL (default NULL: silent) */
    void *log_user;
} impinn_fit_config;

#define IMPINN_FIT_MAX_HISTORY 128

/* What a fit found. Arrays are indexed by IMPINN_COEF_*; entries not learned hold the
   scene's value and a zero spread. */
typedef struct impinn_fit_report {
    int learn;
    double start[IMPINN_COEF_COUNT];    /* the scene's values */
    double estimate[IMPINN_COEF_COUNT];
    double spread[IMPINN_COEF_COUNT];   /* sqrt(spread_noise^2 + spread_mesh^2) */
    double spread_noise[IMPINN_COEF_COUNT]; /* 1 sigma from the misfit's curvature and the
                                               residuals (the sandwich covariance: HC1;
                                               impinn_pinn_fit: cluster-robust) */
    double spread_mesh[IMPINN_COEF_COUNT];  /* |fine estimate - coarse estimate|
                                               (impinn_pinn_fit: s_model) */
    double rms;               /* RMS of model - observation at the estimate */
    int iterations;           /* accepted Levenberg-Marquardt steps, both levels */
    int solves;               /* SFEM runs, both levels */
    double seconds;           /* wall time of the fit */
    int n_history;            /* estimates after each accepted step (coarse level first) */
    double history[IMPINN_FIT_MAX_HISTORY][IMPINN_COEF_COUNT];
} impinn_fit_report;

/* learn = F0, k, Du, Dv; the default SFEM options; 20 iterations; tol 1e-4; mesh_check 1. */
IMPINN_DEF void impinn_fit_config_init(impinn_fit_config *config);
/* Fit the learned coefficients of `scene` to `obs` through the SFEM: minimise
   sum_i (model_i - obs_i)^2 over V (and U where observed) with Levenberg-Marquardt steps
   (J^T J + lambda diag(J^T J)) d = -J^T r, J by forward differences of 1e-4 in the estimate's
   space. Cost: (learned + ~1.5) SFEM runs to the last observation time per iteration; the
   default cloth with n = 200, dt = 1 and four coefficients takes about a minute on 2 cores.
   Errors: ARGUMENT (NULL, no coefficient learned, fewer observations than coefficients, a
   learned log-space coefficient whose starting value is 0), RANGE, NOMEM; NUMERIC when the
   SFEM fails at the starting values. Thread safe for distinct reports. */
IMPINN_DEF impinn_result impinn_sfem_fit(const impinn_scene *scene, const impinn_observations *obs,
                                         const impinn_fit_config *config, impinn_fit_report *out,
                                         impinn_error *err);

/* --- The PINN method -------------------------------------------------------------------
   Set impinn_pinn_config.learn to the IMPINN_LEARN bits of the unknown coefficients (the
   marching recipe only) and attach observations. The estimates then live beside the network:
     - the residuals of every window use the current estimates, and their gradient with the
       network held fixed is exact and cheap, since the residuals are linear in Du, Dv, F, k
       (F = F0 (1 + eps phi)): dr_U/dDu = -Delta_M U, dr_U/dF = -(1 - U), dr_V/dDv = -Delta_M V,
       dr_V/dF = dr_V/dk = V, each over the window's scale D sigma;
     - one shared estimate over all windows, with its own Adam state (cfg.coef_lr), carried
       from window to window and updated only in windows that hold observations (elsewhere
       the free network could absorb any value);
     - a data loss on the window's observations, U = h U_k + psi(s) A N at each one's local
       time, e = (U - U_obs) / (D sigma) in the units of the residuals, weight cfg.w_data;
     - the spread of an estimate is sqrt(s_w^2 + d^2): s_w the standard deviation of its
       values at the ends of the windows that held observations (how much they disagree;
       NaN, and so the spread, with fewer than two), d its distance from the start. The d
       term is deliberately pessimistic: measured on the cloth (bench/README, "The inverse
       problem"), this method's error is of the order of the distance it travels, and s_w
       alone claimed up to 28 times too much certainty.
   Checkpoints keep the estimates, their Adam state and their history; the observations are
   not stored, only their CRC: attach the same ones again after impinn_pinn_load. */

/* Attach observations to a marching model (copied; rows beyond the scene's T are dropped).
   The data loss applies to the current window at once. Errors: ARGUMENT (NULL, not a
   marching model), MISMATCH (the model was trained with other observations: CRC differs),
   NOMEM; on error the model is unchanged. */
IMPINN_DEF impinn_result impinn_pinn_set_observations(impinn_pinn *pinn,
                                                      const impinn_observations *obs,
                                                      impinn_error *err);

/* The PINN's estimates, in the fit report's shape: start, estimate and spread per
   coefficient (spread_noise = spread, spread_mesh = 0; see above), rms NaN (no single misfit
   over all windows: impinn_losses.data is the window's), iterations = training iterations,
   seconds 0, and the history: the estimates at the start of each window so far (the first
   IMPINN_FIT_MAX_HISTORY - 1 of them), then now. Thread safe for distinct reports. */
IMPINN_DEF void impinn_pinn_coefficients(const impinn_pinn *pinn, impinn_fit_report *out);

/* --- The PINN fit (impinn_pinn_fit) --------------------------------------------------------
   The method above lets each data window jump to its observation, and the estimates then
   explain the jump instead of the dynamics (bench/README, "The inverse problem"). The
   information in a snapshot is how the march since t = 0 depends on the coefficients, so
   impinn_pinn_fit does what impinn_sfem_fit does, with marching PINNs as the forward model:
   Gauss-Newton on S = sum_i (model_i - obs_i)^2,
       (J^T J + lambda diag J^T J) d = -J^T r,  lambda = 1e-3,  |d_j| <= max_step,
   in the estimate's space (log c; eps linear). Each trial is a march to the stage's horizon
   warm-started window by window from the current model (window k starts from the current
   model's window k, not from window k - 1), tune_iters iterations a window at the constant
   rate tune_lr: the networks move only as far as the new coefficients move the state, so
   the differences between such marches are sensitivities, not training noise. J's column j
   is (r(x + h_j e_j) - r(x)) / h_j with fd_step h_j, both marches warm-started alike.
     Stages (time continuation): the fit grows its horizon through `stages` observation
   times (the first, the last and evenly between), with stage_iterations Gauss-Newton steps
   at each, so a step is taken where the misfit is still nearly linear in the coefficients
   (the pattern's sensitivity grows with t: bench/README). The first march, at the start
   values, is the recipe's (march_iters a window); before each later stage the current model
   marches on to the new horizon: its windows stay as they are, and the new ones train as the
   first march's, march_iters a window at the recipe's schedule (not at the warm-started
   marches' constant tune_lr, which left them less trained).
     A step is accepted when its warm-started march lowers S below the reference march's
   (the march at the current estimate, warm-started alike); otherwise the stage ends at the
   current estimate, with the reference as the current model.
     Spread: sqrt(s_noise^2 + s_model^2). s_noise is the cluster-robust sandwich covariance
   of the last accepted step's Jacobian and residuals (one cluster per observation time and
   4 x 4 cell of (u, v)): the residual at the estimate is mostly the forward model's own
   error, smooth in space, and the per-residual sandwich of impinn_sfem_fit would count its
   thousands of correlated values as independent. s_model = sqrt(s_later^2 + d^2): s_later =
   |estimate - the first stage's estimate| (0 with one stage), what the observations after
   the first horizon changed, as impinn_sfem_fit's mesh spread is what the fine level
   changed; and d = |estimate - start|, deliberately pessimistic as in the PINN method above:
   the forward model's own bias does not show in either other term, and without d Dv's
   error was 14.8 spreads in one of three runs of the issue's 30-minute command
   (bench/README "The PINN fit").
     Cost: (learned + 2) warm-started marches a step (the reference at x, one per column,
   the trial), each over the windows up to the horizon; with seconds > 0 the iteration
   counts are scaled, after each warm-started march has measured the machine again, so that
   the whole plan ends on time (the first march has the share its iterations ask for; a
   window gets at least 10), and once a step has been accepted a step that would not fit at
   10 iterations a window is not begun. Observations at t = 0 count in the misfit but set no
   stage. */
typedef struct impinn_pinn_fit_config {
    int learn;                  /* IMPINN_LEARN bits (default F0, k, Du, Dv) */
    impinn_pinn_config pinn;    /* the marching recipe (default impinn_pinn_config_init;
                                   learn and march_iters are ignored) */
    double seconds;             /* wall budget; 0 (default): the iteration counts as set */
    int64_t march_iters;        /* a new window's iterations, the recipe's (default 3000) */
    int64_t tune_iters;         /* a warm-started window's iterations (default 300) */
    double tune_lr;             /* their constant learning rate (default 3e-4) */
    double fd_step[IMPINN_COEF_COUNT]; /* default F0 0.03, k 0.01, Du 0.03, Dv 0.03, eps 0.05 */
    double max_step;            /* largest change of a coordinate per step (default 0.2) */
    int stages;                 /* horizons (default 3; at most the observation times) */
    int stage_iterations;       /* Gauss-Newton steps a stage (default 2 on the first, then
                                   1: 0 means that) */
    impinn_log_fn log_fn;       /* one line per step when non-NULL (default NULL: silent) */
    void *log_user;
    impinn_progress_fn callback; /* after every training iteration of every march when
                                    non-NULL; non-zero stops the fit (below) */
    void *callback_user;
} impinn_pinn_fit_config;

/* The defaults above. */
IMPINN_DEF void impinn_pinn_fit_config_init(impinn_pinn_fit_config *config);
/* Fit the learned coefficients of `scene` to `obs` through marching PINNs (above). On
   success *out holds the report (solves = warm-started marches, iterations = accepted steps,
   history: the start, then the estimate after each accepted step; rms over every
   observation at the final model; spread_mesh = s_model) and, when model is not NULL,
   *model the final model (trained at the estimates, up to the last observation time; the
   caller destroys it). Errors: ARGUMENT (NULL, nothing learned, fewer observations than learned
   coefficients, a start of 0 in log space, observations past the scene's T or all at
   t = 0), RANGE (bad configuration values), NOMEM, NUMERIC (a march fails at the current
   estimates), and those of impinn_pinn_create for cfg->pinn. Nothing is changed on error.
   INTERRUPTED (the callback stopped it) is the one exception: the fit ends where it is, as if
   its budget had run out, and *out and *model are filled as on success with the last accepted
   estimate and its model (the march at that estimate; a march cut short covers fewer windows,
   and rms is NaN when it does not reach every observation). A spread the fit has not measured
   yet (stopped before its first Jacobian) is NaN, never 0. Thread safe for distinct
   arguments. */
IMPINN_DEF impinn_result impinn_pinn_fit(const impinn_scene *scene, const impinn_observations *obs,
                                         const impinn_pinn_fit_config *config,
                                         impinn_fit_report *out, impinn_pinn **model,
                                         impinn_error *err);

/* ==========================================================================================
   8. Metrics: one quadrature for every solver (the SFEM, the PINN, anything).
     Grid: the n x n parametric cell centres u_i = (i + 1/2)/n, v_j = (j + 1/2)/n, index
       j*n + i, weights w = sqrt(det g)(u_i, v_j) / n^2 (midpoint rule for dM = W du dv;
       sum w = the area of impinn_geometry_statistics at the same n).
     Relative L2 (the paper's manifold-weighted error):
       rel_l2(a, b) = sqrt( sum w (a - b)^2 / sum w b^2 )
     Mass balance from snapshots (t_k, U_k, V_k), k = 0..K on the grid:
       mass_k = sum w U_k,  R_k = sum w R_U(U_k, V_k),  A_k = sum w |R_U(U_k, V_k)|,
       R_U = -U V^2 + F (1 - U) with F = impinn_feed_rate at the grid points,
       drift = mass_K - mass_0,  reaction = sum_k (t_k - t_(k-1)) (R_k + R_(k-1)) / 2,
       reaction_abs likewise with A,  residual = drift - reaction,
       residual_rel = residual / reaction_abs (0 while reaction_abs is 0).
     residual_rel measures how well a solution obeys d/dt int U dM = int R_U dM, with the
     same quadrature whatever produced it; it tends to 0 with the snapshot spacing and the
     grid for any consistent solution. drift is physics (Gray-Scott is not conservative).
   ========================================================================================== */

typedef struct impinn_metric_grid {
    int n;         /* cells per side; n*n points */
    double *u, *v; /* [n*n] cell centres */
    double *w;     /* [n*n] quadrature weights sqrt(g) / n^2 */
    double *F;     /* [n*n] feed rate at the points */
    double area;   /* sum w */
} impinn_metric_grid;

/* Build the grid for a scene: n in 2..8192. On error *g is zeroed. Thread safe per object. */
IMPINN_DEF impinn_result impinn_metric_grid_create(impinn_metric_grid *g, const impinn_scene *scene,
                                                 int n, impinn_error *err);
IMPINN_DEF void impinn_metric_grid_destroy(impinn_metric_grid *g);
/* The manifold-weighted relative L2 of a against the reference b (n*n values each, on the
   grid). Returns 0 when a == b everywhere, +Inf when b is zero but a is not; NaN inputs give
   NaN. Pure function. */
IMPINN_DEF double impinn_rel_l2(const double *a, const double *b, const impinn_metric_grid *g);
/* sum w f: the integral of f dM. */
IMPINN_DEF double impinn_metric_integral(const double *f, const impinn_metric_grid *g);
/* The SFEM fields at the grid's points (impinn_sfem_interpolate). U or V may be NULL. */
IMPINN_DEF void impinn_sfem_eval_grid(const impinn_sfem *s, const impinn_metric_grid *g,
                                      double *U, double *V);
/* The PINN's counterpart: U and V of the model at time t on the n*n grid points (U or V may
   be NULL), through impinn_pinn_predict in blocks of its chunk size, so the values are those
   of one impinn_pinn_predict call over every point. Reads only g->n, g->u and g->v: a grid
   filled by hand (any n*n points) works too. Allocates a block buffer per call. Errors: those
   of impinn_pinn_predict (RANGE for t past a marching model's horizon), ARGUMENT, NOMEM. */
IMPINN_DEF impinn_result impinn_pinn_eval_grid(impinn_pinn *pinn, const impinn_metric_grid *g,
                                               double t, double *U, double *V,
                                               impinn_error *err);

/* Mass-balance accumulator: zero it with impinn_mass_balance_init, feed snapshots in
   increasing time. Plain struct, caller-owned. */
typedef struct impinn_mass_balance {
    int count;           /* snapshots fed */
    double t0, t;        /* first and last snapshot times */
    double mass0, mass;  /* int U dM at t0 and at t */
    double drift;        /* mass - mass0 */
    double reaction;     /* int_t0^t int R_U dM dt (trapezoid) */
    double reaction_abs; /* int_t0^t int |R_U| dM dt (trapezoid) */
    double residual;     /* drift - reaction */
    double residual_rel; /* residual / reaction_abs (0 while reaction_abs == 0) */
    double R_last, A_last; /* int R_U dM and int |R_U| dM at the last snapshot */
} impinn_mass_balance;

IMPINN_DEF void impinn_mass_balance_init(impinn_mass_balance *mb);
/* Add the snapshot (t, U, V) (n*n values each on g). Errors: ARGUMENT for NULL, t not finite
   or t <= the previous t; NUMERIC when a field holds NaN/Inf. On error mb is unchanged. */
IMPINN_DEF impinn_result impinn_mass_balance_add(impinn_mass_balance *mb,
                                                 const impinn_metric_grid *g, double t,
                                                 const double *U, const double *V,
                                                 impinn_error *err);

/* ==========================================================================================
   Metrics, continued: pattern statistics. At late times a Gray-Scott labyrinth moves, and a
   copy shifted by half a wavelength has a relative L2 error near 1 although it is the same
   pattern; these numbers compare patterns instead of points. All live on an
   impinn_metric_grid (n x n cell centres, weights w = sqrt(det g) / n^2, see Metrics):
     mean          = sum w V / sum w                  (= int V dM / area)
     std           = sqrt( sum w (V - mean)^2 / sum w )
     area_fraction = sum over V > threshold of w / sum w   (a fraction of the surface area)
   The spectrum is over the parametric square, the grid read as an n x n image (unweighted):
     f_ij = V_ij - (1/n^2) sum V,   F(kx, ky) = sum_ij f_ij exp(-2 pi i (kx i + ky j) / n)
     kx, ky integers in (-n/2, n/2] (cycles per unit side),  P(kx, ky) = |F|^2 / n^4,
     so sum over all modes of P = (1/n^2) sum f^2 (Parseval: the unweighted variance).
     Ring kappa = 1..n/2 holds the modes with round(sqrt(kx^2 + ky^2)) = kappa; the radially
     averaged power spectrum is A(kappa) = (sum of P over the ring) / (modes in the ring).
     Dominant wavenumber: kappa* = argmax A, refined by the vertex of the parabola through
     A(kappa* - 1), A(kappa*), A(kappa* + 1):  d = (A- - A+) / (2 (A- - 2 A0 + A+)), |d| <= 1/2
     (no refinement at kappa* = 1 or n/2); wavelength = 1 / (kappa* + d), parametric units.
   The DFT is plain (separable, O(n^3)): n = 256 takes ~0.1 s. It treats the square as
   periodic: a field that differs at opposite edges leaks some power into the low rings
   (~1/kappa^2), which a pattern's peak dominates. The wavelength is parametric: on the
   surface, lengths are stretched by up to sqrt(det g) along the slope.
   ========================================================================================== */

typedef struct impinn_pattern_stats {
    double mean, std;        /* manifold-weighted mean and standard deviation of the field */
    double min, max;         /* over the grid */
    double threshold;        /* the threshold of area_fraction */
    double area_fraction;    /* fraction of the surface area where the field > threshold */
    double wavenumber;       /* kappa* + d, cycles per unit parametric length; 0: none */
    double wavelength;       /* 1 / wavenumber, parametric units; 0 when the field is constant
                                (spectral power <= (1e-12 max |V|)^2: round-off only) */
    double peak_fraction;    /* power in rings round(kappa*) +- 1 / power in rings 1..n/2 */
} impinn_pattern_stats;

/* The radially averaged power spectrum of f (n x n values, f[j*n + i] at column i, row j, as
   on a metric grid) into A[0..n/2] (A[0] = 0: the mean is removed) and, when count is
   non-NULL, the number of modes in each ring into count[0..n/2]. n in 2..2048. Allocates
   O(n^2) scratch and frees it. Thread safe. Errors: ARGUMENT (NULL, n out of range), NUMERIC
   (f holds NaN/Inf), NOMEM; on error A and count are unchanged. */
IMPINN_DEF impinn_result impinn_radial_spectrum(const double *f, int n, double *A, int *count,
                                                impinn_error *err);

/* The dominant wavenumber of a ring spectrum A[0..kmax] (argmax over 1..kmax, refined by the
   parabola above); 0 when every A[1..kmax] is 0 or kmax < 1. Pure function. */
IMPINN_DEF double impinn_spectrum_peak(const double *A, int kmax);

/* Mean, std, min, max, area fraction (field > threshold) and dominant wavelength of the field
   V on the grid g (g->n^2 values; g->n <= 2048 for the spectrum). Thread safe. Errors:
   ARGUMENT (NULL, g->n > 2048), NUMERIC (NaN/Inf in V), NOMEM; on error *out is unchanged. */
IMPINN_DEF impinn_result impinn_pattern_statistics(const double *V, const impinn_metric_grid *g,
                                                   double threshold, impinn_pattern_stats *out,
                                                   impinn_error *err);

/* ==========================================================================================
   9. Output: pictures where people would rather look than read.
     PNG      8-bit RGB, no dependency (lossless deflate: LZ77 with the fixed Huffman codes)
     APNG     animated PNG of RGB frames or of heat maps on one colour scale (a field over time)
     heat map a scalar field over the parametric square in viridis, with a labelled colour bar
     SVG      line plots (loss histories, accuracy vs time) with linear or log axes
     VTK      legacy ASCII polydata: a triangle mesh with per-vertex fields (ParaView, VisIt)
   Every writer replaces its file atomically: <path> keeps its old content or gets the complete
   new one, never a partial file (a "<path>.tmp" is written, then renamed). Each returns
   impinn_result and, on error, names the path in err. Thread safe when threads write different
   paths. Numbers are written with a '.' decimal point whatever the locale (LC_NUMERIC).
   ========================================================================================== */

/* Write an 8-bit RGB PNG. rgb holds width * height * 3 bytes: row-major, top row first, R G B
   per pixel (sRGB). width, height >= 1 and the image must fit one IDAT chunk (3 w h + h < 2^31,
   about 700 megapixels). Deflated when that is smaller (heat maps: ~0.05 bytes a pixel), else
   stored (random pixels: ~3 bytes a pixel); needs ~2 x 3 w h bytes of scratch memory, without
   which the image is stored rather than failing. Errors: IMPINN_ERR_ARGUMENT
   (NULL, sizes), IMPINN_ERR_IO (cannot create or write the file). */
IMPINN_DEF impinn_result impinn_png_write_rgb(const char *path, int width, int height,
                                              const unsigned char *rgb, impinn_error *err);

/* The viridis colour map (matplotlib's: perceptually uniform, lightness increasing, readable in
   grey and by colour-blind viewers). t in [0, 1] -> 8-bit sRGB in rgb[0..2]: t = 0 is #440154
   (dark purple), t = 1 is #FDE725 (yellow). t is clamped to [0, 1] (+Inf gives the t = 1 colour);
   NaN gives magenta #FF00FF, which viridis never uses. Piecewise linear through 52 of the 256
   table entries (within 1/255 of the full table). Thread safe. */
IMPINN_DEF void impinn_colormap(double t, unsigned char rgb[3]);

/* Smallest and largest finite value of f[0..n-1], NaN and +-Inf ignored. Returns how many values
   are finite; when none, *lo = *hi = 0. lo or hi may be NULL; f may be NULL when n == 0. */
IMPINN_DEF size_t impinn_field_range(const double *f, size_t n, double *lo, double *hi);

/* Heat map PNG of a field on an nx x ny grid over the parametric square: field[j * nx + i] is
   the value at (u_i, v_j); u runs left to right and v bottom to top (v = 1 is the top row).
   Colours: impinn_colormap((value - lo) / (hi - lo)); values outside [lo, hi] clamp to the end
   colours and NaN is magenta. lo == hi (e.g. both 0) means the data's range, exactly as
   impinn_field_range computes it (call that to print the range; a constant field shows the middle
   colour). Each axis with fewer than 256 cells is enlarged by pixel repetition (an integer
   factor per axis) to at least 256 pixels. A colour bar on the right is labelled with hi, the
   middle and lo (printf "%.4g") and title (NULL: none) is printed above the map, in a built-in
   5x7 pixel font: digits, A-Z, a-z, space and + - . , : = ( ) [ ] / _ % ' ! ? < > * ^ |;
   other characters print as '?'. Errors: IMPINN_ERR_ARGUMENT (NULL, nx or ny < 1,
   nx or ny > 16384, non-finite lo or hi, lo > hi), IMPINN_ERR_NOMEM, IMPINN_ERR_IO. */
IMPINN_DEF impinn_result impinn_heatmap_write(const char *path, const double *field, int nx,
                                              int ny, double lo, double hi, const char *title,
                                              impinn_error *err);

/* An animated PNG (APNG, the PNG extension every current browser plays; other viewers show
   frame 0): `frames` >= 1 RGB images of width x height, rgb holding them one after another
   (each laid out as impinn_png_write_rgb's), each shown delay_ms milliseconds (0..65535),
   looping forever. Each frame is compressed like the PNG writer's image and must fit one
   chunk. Errors: IMPINN_ERR_ARGUMENT (NULL, sizes, delay), IMPINN_ERR_IO. */
IMPINN_DEF impinn_result impinn_apng_write_rgb(const char *path, int width, int height,
                                               int frames, const unsigned char *rgb,
                                               int delay_ms, impinn_error *err);
/* A movie of heat maps: frame k is impinn_heatmap_write's picture of fields[k] (nx x ny each)
   titled titles[k] (titles NULL, or an entry NULL: no title), all on one colour scale:
   [lo, hi], or with lo == hi the finite range over every frame, so colours compare across
   time. Errors: those of impinn_heatmap_write and impinn_apng_write_rgb. */
IMPINN_DEF impinn_result impinn_heatmap_movie_write(const char *path, const double *const *fields,
                                                    int frames, int nx, int ny, double lo,
                                                    double hi, const char *const *titles,
                                                    int delay_ms, impinn_error *err);

/* SVG line plots. Start with impinn_plot_init (every field's default is its zero), then add
   series with impinn_plot_add or set fields directly. The plot only points at the caller's
   strings and arrays (nothing is copied or freed): they must live until it is written. */
#define IMPINN_PLOT_MAX_SERIES 16

typedef struct impinn_plot_series {
    const char *name;  /* legend text; NULL or "": not in the legend */
    int n;             /* number of points, >= 0 */
    const double *x;   /* n abscissae; NULL: x_i = i (0, 1, 2, ...) */
    const double *y;   /* n ordinates; non-NULL when n > 0 */
    const char *color; /* any SVG colour ("#d62728", "black"); NULL: palette colour number k */
    int markers;       /* nonzero: a dot at every drawn point */
    int no_line;       /* nonzero: no connecting line (markers only, if markers is set) */
} impinn_plot_series;

typedef struct impinn_plot {
    const char *title, *xlabel, *ylabel; /* NULL: none */
    int log_x, log_y;     /* nonzero: logarithmic axis, ticks at decades */
    double x_min, x_max;  /* axis range; x_min == x_max (e.g. both 0): from the data */
    double y_min, y_max;  /* likewise; a given range clips what lies outside it */
    int width, height;    /* picture size in pixels, 160..16384; init: 640 and 400 */
    int legend;           /* 0: upper right, 1: upper left, 2: lower left, 3: lower right,
                             -1: no legend */
    int n_series;         /* 0..IMPINN_PLOT_MAX_SERIES */
    impinn_plot_series series[IMPINN_PLOT_MAX_SERIES];
} impinn_plot;

/* Fill *plot with the defaults (640 x 400 pixels, linear axes whose ranges follow the data,
   legend upper right, no series) and set its title and axis labels (each may be NULL). */
IMPINN_DEF void impinn_plot_init(impinn_plot *plot, const char *title, const char *xlabel,
                                 const char *ylabel);
/* Append a series of n points (x may be NULL: x_i = i); other fields of the series stay zero,
   set them through plot->series[index]. Returns the index, or -1 when the plot already has
   IMPINN_PLOT_MAX_SERIES series or n < 0. */
IMPINN_DEF int impinn_plot_add(impinn_plot *plot, const char *name, int n, const double *x,
                               const double *y);
/* Write the plot as SVG 1.1: a frame with ticks, numeric tick labels and light grid lines (on a
   log axis at decades, labelled 10^k, with unlabelled ticks at 2..9 x 10^k), title, axis labels,
   a legend and one <path> per series that has a drawable point (distinct palette colours; each
   path breaks where points are skipped). A point is skipped when x or y is NaN or +-Inf, or is
   <= 0 on a log axis. Text is XML-escaped. Errors: IMPINN_ERR_ARGUMENT (NULL plot, n_series,
   a series with n < 0 or a NULL y, size, legend, a range that is not finite, min > max or
   <= 0 on a log axis), IMPINN_ERR_IO. */
IMPINN_DEF impinn_result impinn_plot_write_svg(const char *path, const impinn_plot *plot,
                                               impinn_error *err);

/* Write a triangle mesh as legacy VTK (ASCII "# vtk DataFile Version 3.0", DATASET POLYDATA):
   POINTS from xyz (3 doubles per vertex), POLYGONS from tri (3 zero-based vertex indices per
   triangle, left out when n_triangles == 0) and, when n_fields > 0, POINT_DATA with one
   "SCALARS <name> double 1" / "LOOKUP_TABLE default" block per field (fields[f][v] is field f at
   vertex v; whitespace in names becomes '_'). Numbers use the shortest of %.15g and %.17g that
   reads back to the same double, so the file round-trips exactly. Errors: IMPINN_ERR_ARGUMENT
   (n_vertices < 1, NULL arrays, a triangle index outside [0, n_vertices), a non-finite
   coordinate or field value, an empty field name), IMPINN_ERR_IO. Nothing is written on error. */
IMPINN_DEF impinn_result impinn_vtk_write(const char *path, int n_vertices, const double *xyz,
                                          int n_triangles, const int *tri, int n_fields,
                                          const char *const *field_names,
                                          const double *const *fields, impinn_error *err);
/* The SFEM's state for ParaView: the lifted surface (vertex (u_i, v_j, z), the parametric
   triangulation split along (i,j)-(i+1,j+1), flat facets; the intrinsic flips change the
   operator, not the picture) with U and V at the vertices, through impinn_vtk_write. Errors:
   ARGUMENT (NULL, no solver), NOMEM, and those of impinn_vtk_write. */
IMPINN_DEF impinn_result impinn_sfem_write_vtk(const impinn_sfem *s, const char *path,
                                               impinn_error *err);

#ifdef __cplusplus
}
#endif

#endif /* IMPINN_H */

/* ==========================================================================================
   IMPLEMENTATION
   ========================================================================================== */
#ifdef IMPINN_IMPLEMENTATION
#ifndef IMPINN_IMPLEMENTATION_DONE
#define IMPINN_IMPLEMENTATION_DONE

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* POSIX systems get wall-clock time, durable saves and folders even under strict ISO C
   (cc -std=c99 leaves _POSIX_C_SOURCE unset): glibc and macOS still declare gettimeofday,
   mkdir and fsync then, and fileno, the one they hide, is declared here with its POSIX
   signature. */
#if defined(__unix__) || defined(__unix) || (defined(__APPLE__) && defined(__MACH__))
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/types.h>
#include <unistd.h>
#define IMPINN__POSIX 1
#if !defined(__cplusplus) && !defined(_POSIX_C_SOURCE) && !defined(fileno)
int fileno(FILE *stream);
#endif
#endif

#if defined(IMPINN_MALLOC) && defined(IMPINN_FREE)
#elif !defined(IMPINN_MALLOC) && !defined(IMPINN_FREE)
#define IMPINN_MALLOC(sz) malloc(sz)
#define IMPINN_FREE(p) free(p)
#else
#error "impinn.h: define both IMPINN_MALLOC and IMPINN_FREE, or neither"
#endif

#ifndef IMPINN_ASSERT
#include <assert.h>
#define IMPINN_ASSERT(x) assert(x)
#endif

#ifdef __cplusplus
#define IMPINN__CAST(type, x) static_cast<type>(x)
#else
#define IMPINN__CAST(type, x) ((type)(x))
#endif

/* Private functions may go unused in an IMPINN_STATIC build. */
#if defined(__GNUC__) || defined(__clang__)
#define IMPINN__UNUSED __attribute__((unused))
#else
#define IMPINN__UNUSED
#endif
#define IMPINN__PRIVATE static IMPINN__UNUSED

#define IMPINN__PI 3.14159265358979323846

/* Elementwise loops run over blocks of exactly IMPINN__VB elements (then one shorter block):
   a loop with a constant trip count that is a multiple of the vector length is what gcc -O2
   (its "very cheap" cost model) vectorizes; restrict tells it the rows do not overlap. */
#define IMPINN__VB 16
#if defined(__cplusplus)
#define IMPINN__NOALIAS __restrict
#else
#define IMPINN__NOALIAS restrict
#endif
#if defined(__GNUC__) || defined(__clang__)
#define IMPINN__INLINE static inline __attribute__((always_inline))
#elif defined(_MSC_VER)
#define IMPINN__INLINE static __forceinline
#else
#define IMPINN__INLINE static inline
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------
   1. Basics
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF const char *impinn_version(void) { return IMPINN_VERSION_STRING; }

IMPINN_DEF const char *impinn_error_string(impinn_result code)
{
    switch (code) {
    case IMPINN_OK: return "ok";
    case IMPINN_ERR_ARGUMENT: return "invalid argument";
    case IMPINN_ERR_NOMEM: return "out of memory";
    case IMPINN_ERR_IO: return "input/output error";
    case IMPINN_ERR_PARSE: return "malformed input";
    case IMPINN_ERR_RANGE: return "value out of range";
    case IMPINN_ERR_FORMAT: return "corrupt or truncated file";
    case IMPINN_ERR_MISMATCH: return "input does not match";
    case IMPINN_ERR_NUMERIC: return "numerical failure (NaN or Inf)";
    case IMPINN_ERR_DIVERGED: return "training diverged";
    case IMPINN_ERR_INTERRUPTED: return "interrupted";
    }
    return "unknown error";
}

/* Record an error and return its code: `return impinn__fail(err, IMPINN_ERR_IO, "...", ...);` */
#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 3, 4)))
#endif
IMPINN__PRIVATE impinn_result impinn__fail(impinn_error *err, impinn_result code, const char *fmt,
                                           ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        err->code = code;
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
    }
    return code;
}

IMPINN__PRIVATE void impinn__ok(impinn_error *err)
{
    if (err) {
        err->code = IMPINN_OK;
        err->message[0] = '\0';
    }
}

/* One line to a log function (NULL: stderr), formatted without its newline. */
#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 3, 4)))
#endif
IMPINN__PRIVATE void impinn__log(impinn_log_fn fn, void *user, const char *fmt, ...)
{
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (fn) fn(user, line);
    else fprintf(stderr, "%s\n", line);
}

IMPINN__PRIVATE void *impinn__alloc(size_t bytes)
{
    return IMPINN_MALLOC(bytes ? bytes : 1);
}

/* Zeroed allocation of n elements of `size` bytes, overflow-checked. */
IMPINN__PRIVATE void *impinn__calloc(size_t n, size_t size)
{
    void *p;
    if (size && n > (size_t)-1 / size) return NULL;
    p = impinn__alloc(n * size);
    if (p) memset(p, 0, n * size);
    return p;
}

static uint64_t impinn__splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

IMPINN_DEF void impinn_rng_seed(impinn_rng *rng, uint64_t seed)
{
    int i;
    for (i = 0; i < 4; ++i) rng->s[i] = impinn__splitmix64(&seed);
}

IMPINN_DEF void impinn_rng_stream(impinn_rng *rng, uint64_t seed, uint64_t index)
{
    uint64_t mix = seed ^ (0xD1B54A32D192ED03ull * (index + 1));
    impinn_rng_seed(rng, impinn__splitmix64(&mix));
}

static uint64_t impinn__rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

IMPINN_DEF uint64_t impinn_rng_next(impinn_rng *rng)
{
    uint64_t *s = rng->s;
    uint64_t result = impinn__rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = impinn__rotl(s[3], 45);
    return result;
}

IMPINN_DEF double impinn_rng_uniform(impinn_rng *rng)
{
    return (double)(impinn_rng_next(rng) >> 11) * (1.0 / 9007199254740992.0);
}

IMPINN_DEF double impinn_rng_normal(impinn_rng *rng)
{
    double u1 = 1.0 - impinn_rng_uniform(rng); /* (0, 1]: log is finite */
    double u2 = impinn_rng_uniform(rng);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * IMPINN__PI * u2);
}

IMPINN_DEF double impinn_seconds(void)
{
#if defined(IMPINN__POSIX) && defined(CLOCK_MONOTONIC)
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#elif defined(IMPINN__POSIX)
    struct timeval tv; /* strict ISO C hides clock_gettime; gettimeofday is still wall time */
    gettimeofday(&tv, NULL);
    return (double)tv.tv_sec + 1e-6 * (double)tv.tv_usec;
#elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L && defined(TIME_UTC)
    struct timespec ts;
    timespec_get(&ts, TIME_UTC);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#else
    return (double)clock() / (double)CLOCKS_PER_SEC;
#endif
}

/* Numbers in files are C numbers, with '.' as the decimal point, whatever the program's
   locale: printf and strtod follow LC_NUMERIC, which an application may have set
   (setlocale(LC_ALL, "") in a German desktop program prints 0.5 as "0,5"). The locale's point
   is read from printf itself (no localeconv: nothing shared is touched); a locale whose point
   is more than one byte is not translated. */
static char impinn__locale_point(void)
{
    char t[8];
    snprintf(t, sizeof t, "%.1f", 0.5);
    return t[1];
}

/* The locale's decimal point dp (impinn__locale_point, read once per file) back to '.' in
   the n characters printf wrote to s. */
static void impinn__c_point(char *s, size_t n, char dp)
{
    size_t i;
    if (dp == '.') return;
    for (i = 0; i < n && s[i]; ++i)
        if (s[i] == dp) s[i] = '.';
}

/* strtod for C numbers: '.' is the decimal point in any locale, and the locale's own point
   (',') ends a number as it does in C. Numbers longer than 127 characters stop there. */
static double impinn__strtod_c(const char *s, char **end, char dp)
{
    char buf[128], *e;
    size_t n;
    double v;
    if (dp == '.') return strtod(s, end);
    for (n = 0; n < sizeof buf - 1 && s[n] && s[n] != dp; ++n) buf[n] = s[n] == '.' ? dp : s[n];
    buf[n] = '\0';
    v = strtod(buf, &e);
    if (end) *end = (char *)s + (e - buf);
    return v;
}

/* Atomic output files: write to "<path>.tmp", then flush, fsync (POSIX builds), close and
   rename over <path>. A failure anywhere removes the temporary, so <path> either keeps its old
   content or gets the complete new one; never a partial file. */
typedef struct impinn__outfile {
    FILE *f;
    const char *path;
    char tmp[1040];
} impinn__outfile;

IMPINN__PRIVATE impinn_result impinn__outfile_open(impinn__outfile *o, const char *path,
                                                   impinn_error *err)
{
    o->f = NULL;
    o->path = path;
    if (!path || !*path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "output path is empty");
    if (strlen(path) > 1024)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "output path is longer than 1024 bytes");
    snprintf(o->tmp, sizeof o->tmp, "%s.tmp", path);
    o->f = fopen(o->tmp, "wb");
    if (!o->f)
        return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot create %s: %s", path, o->tmp,
                            strerror(errno));
    return IMPINN_OK;
}

IMPINN__PRIVATE void impinn__outfile_abort(impinn__outfile *o)
{
    if (o->f) fclose(o->f);
    o->f = NULL;
    remove(o->tmp);
}

IMPINN__PRIVATE impinn_result impinn__outfile_commit(impinn__outfile *o, impinn_error *err)
{
    int bad = ferror(o->f) || fflush(o->f) != 0;
#ifdef IMPINN__POSIX
    if (!bad) bad = fsync(fileno(o->f)) != 0;
#endif
    if (fclose(o->f) != 0) bad = 1;
    o->f = NULL;
    if (bad) {
        remove(o->tmp);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: write failed (disk full?)", o->path);
    }
    if (rename(o->tmp, o->path) != 0) {
        remove(o->tmp);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot replace the file", o->path);
    }
    return IMPINN_OK;
}

/* The one byte sink of the library: bytes go to a file (impinn__sink_open: atomic, committed
   by impinn__sink_close) or to memory (impinn__sink_mem: at most cap - 1 bytes and a NUL, like
   snprintf, counting all of them), with a running CRC and an error flag, so writers emit
   without checking each call. printf output gets a '.' decimal point whatever the locale.
   budget simulates a write failure after that many bytes (tests); (size_t)-1: none. */
typedef struct impinn__sink {
    impinn__outfile o; /* the file; o.f is NULL in memory mode */
    char *mem;         /* memory mode: the buffer (NULL: count only) and its capacity */
    size_t cap;
    size_t len;        /* bytes put so far */
    size_t budget;
    uint32_t crc; /* CRC-32 of the bytes passed to impinn__sink_put since it was set to 0 */
    int failed;
    char point; /* the locale's decimal point (impinn__locale_point) */
} impinn__sink;

#define IMPINN__NO_BUDGET ((size_t)-1)

static void impinn__sink_reset(impinn__sink *s, size_t budget)
{
    s->o.f = NULL;
    s->mem = NULL;
    s->cap = s->len = 0;
    s->budget = budget;
    s->crc = 0;
    s->failed = 0;
    s->point = impinn__locale_point();
}

static impinn_result impinn__sink_open(impinn__sink *s, const char *path, size_t budget,
                                       impinn_error *err)
{
    impinn__sink_reset(s, budget);
    return impinn__outfile_open(&s->o, path, err);
}

static void impinn__sink_mem(impinn__sink *s, char *buf, size_t cap)
{
    impinn__sink_reset(s, IMPINN__NO_BUDGET);
    s->mem = buf;
    s->cap = buf ? cap : 0;
    if (s->cap) buf[0] = '\0';
}

/* Takes n bytes off the budget; returns how many of them may still be written. */
static size_t impinn__sink_spend(impinn__sink *s, size_t n)
{
    if (s->budget == IMPINN__NO_BUDGET) return n;
    if (n > s->budget) {
        n = s->budget;
        s->failed = 1;
    }
    s->budget -= n;
    return n;
}

static void impinn__sink_put(impinn__sink *s, const void *data, size_t n)
{
    size_t k;
    if (s->failed || n == 0) return;
    k = impinn__sink_spend(s, n);
    if (s->o.f) {
        if (fwrite(data, 1, k, s->o.f) != k) s->failed = 1;
    } else if (s->len + 1 < s->cap) { /* memory: what fits, always NUL-terminated */
        size_t room = s->cap - 1 - s->len, c = k < room ? k : room;
        memcpy(s->mem + s->len, data, c);
        s->mem[s->len + c] = '\0';
    }
    s->crc = impinn_crc32_update(s->crc, data, k);
    s->len += k;
}

/* x as `nbytes` little-endian bytes (checkpoints). */
static void impinn__sink_le(impinn__sink *s, uint64_t x, int nbytes)
{
    unsigned char b[8];
    int i;
    for (i = 0; i < nbytes; ++i) b[i] = (unsigned char)(x >> (8 * i));
    impinn__sink_put(s, b, (size_t)nbytes);
}

static void impinn__sink_f64(impinn__sink *s, double x)
{
    uint64_t u;
    memcpy(&u, &x, 8);
    impinn__sink_le(s, u, 8);
}

#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 2, 3)))
#endif
static void impinn__sink_printf(impinn__sink *s, const char *fmt, ...)
{
    char line[512]; /* formats here are lines of markup and numbers; user text goes by _put */
    va_list ap;
    int n;
    if (s->failed) return;
    va_start(ap, fmt);
    n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    IMPINN_ASSERT(n >= 0 && (size_t)n < sizeof line);
    if (n < 0 || (size_t)n >= sizeof line) {
        s->failed = 1;
        return;
    }
    impinn__c_point(line, (size_t)n, s->point);
    impinn__sink_put(s, line, (size_t)n);
}

/* Commit when everything was written, else remove the temporary and report. */
static impinn_result impinn__sink_close(impinn__sink *s, impinn_error *err)
{
    if (s->failed || ferror(s->o.f)) {
        impinn__outfile_abort(&s->o);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: write failed (disk full?)", s->o.path);
    }
    if (impinn__outfile_commit(&s->o, err) != IMPINN_OK) return IMPINN_ERR_IO;
    impinn__ok(err);
    return IMPINN_OK;
}

/* The one whole-file reader (scene files, checkpoints): at most `limit` bytes into a
   NUL-terminated buffer (*size without the NUL; free it with IMPINN_FREE), streamed, so pipes
   work too. Errors name the path: IMPINN_ERR_IO (cannot open, read error, larger than limit:
   "<path>: larger than <limit> MiB, ..."), IMPINN_ERR_NOMEM. */
IMPINN__PRIVATE impinn_result impinn__read_file(const char *path, size_t limit,
                                                unsigned char **out, size_t *size,
                                                impinn_error *err)
{
    FILE *f;
    unsigned char *buf = NULL;
    size_t len = 0, cap = 0;
    int bad, errnum;
    *out = NULL;
    *size = 0;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "file path is NULL");
    f = fopen(path, "rb");
    if (!f) return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    errno = 0;
    for (;;) { /* grow to limit + 1 bytes at most: one byte more tells "too large" */
        size_t got;
        if (len == cap) {
            size_t next = cap ? 2 * cap : 65536;
            unsigned char *nb;
            if (next > limit + 1) next = limit + 1;
            if (next == cap) break;
            nb = IMPINN__CAST(unsigned char *, impinn__alloc(next + 1));
            if (!nb) {
                fclose(f);
                IMPINN_FREE(buf);
                return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
            }
            if (len) memcpy(nb, buf, len);
            IMPINN_FREE(buf);
            buf = nb;
            cap = next;
        }
        got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (got == 0 || ferror(f) || feof(f)) break;
    }
    bad = ferror(f);
    errnum = errno;
    fclose(f);
    if (bad || len > limit) {
        IMPINN_FREE(buf);
        if (bad)
            return impinn__fail(err, IMPINN_ERR_IO, "%s: read error: %s", path,
                                errnum ? strerror(errnum) : "unknown cause");
        return impinn__fail(err, IMPINN_ERR_IO, "%s: larger than %lu MiB, the most it may hold",
                            path, (unsigned long)(limit >> 20));
    }
    if (!buf) { /* an empty file */
        buf = IMPINN__CAST(unsigned char *, impinn__alloc(1));
        if (!buf) return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
    }
    buf[len] = 0;
    *out = buf;
    *size = len;
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_make_dirs(const char *path, impinn_error *err)
{
    char buf[1024];
    size_t i, len = path ? strlen(path) : 0;
    if (len == 0 || len >= sizeof buf)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "folder path is empty or too long");
    memcpy(buf, path, len + 1);
    for (i = 1; i <= len; ++i) {
        if (buf[i] == '/' || buf[i] == '\0') {
            char c = buf[i];
            buf[i] = '\0';
#ifdef IMPINN__POSIX
            if (mkdir(buf, 0777) != 0 && errno != EEXIST)
                return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot create folder %s: %s", path,
                                    buf, strerror(errno));
#endif
            buf[i] = c;
        }
    }
#ifndef IMPINN__POSIX
    {
        FILE *probe;
        char name[1100];
        snprintf(name, sizeof name, "%s/.impinn_probe", path);
        probe = fopen(name, "wb");
        if (!probe)
            return impinn__fail(err, IMPINN_ERR_IO, "%s: folder missing (no mkdir without POSIX)",
                                path);
        fclose(probe);
        remove(name);
    }
#endif
    return IMPINN_OK;
}

/* Finite check that survives -ffast-math folding of x != x. */
IMPINN__PRIVATE int impinn__finite(double x) { return x - x == 0.0; }

/* CRC-32 four bits at a time: entry k is the CRC register after shifting the 4-bit value k
   through the reflected polynomial 0xEDB88320. 16 constants, nothing to build at run time. */
static const uint32_t impinn__crc_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

IMPINN_DEF uint32_t impinn_crc32_update(uint32_t crc, const void *data, size_t n)
{
    const unsigned char *p = IMPINN__CAST(const unsigned char *, data);
    size_t i;
#define IMPINN__CRC_BYTE(b)                                                                    \
    crc ^= (b);                                                                                \
    crc = (crc >> 4) ^ impinn__crc_nibble[crc & 15u];                                          \
    crc = (crc >> 4) ^ impinn__crc_nibble[crc & 15u];
    crc = ~crc; /* the register holds the complement between calls (zlib convention) */
    for (i = 0; i + 4 <= n; i += 4) { /* 4 bytes a turn: a quarter of the loop tests */
        IMPINN__CRC_BYTE(p[i]) IMPINN__CRC_BYTE(p[i + 1]) IMPINN__CRC_BYTE(p[i + 2])
        IMPINN__CRC_BYTE(p[i + 3])
    }
    for (; i < n; ++i) {
        IMPINN__CRC_BYTE(p[i])
    }
#undef IMPINN__CRC_BYTE
    return ~crc;
}

IMPINN_DEF uint32_t impinn_crc32(const void *data, size_t n)
{
    return impinn_crc32_update(0, data, n);
}


/* ------------------------------------------------------------------------------------------
   2. Linear algebra
   ------------------------------------------------------------------------------------------ */

/* The reference loop, the built-in blocked GEMM, the cblas wrapper and the IMPINN_GEMM choice.

   Built-in kernel (Goto/BLIS scheme, row-major):
     C rows are cut into super blocks of MO rows (their A rows and C rows stay in L2), K into
     equal chunks of at most KC, N into blocks of NC columns. Per (chunk, block) the slice
     op(B)[kc x nc] is packed into NR-wide zero-padded panels, and the micro-kernel computes
     an MR x NR register tile of C, reading A in place (rows, or columns when transA; the
     portable build packs row panels) and B from the panel. Edge tiles run the same kernel on
     a packed A edge panel and/or a local C tile. So every C element gets the same operations
     wherever it lies: with acc_q = sum over p in chunk q, in order of p (fused multiply-add),
       C = alpha acc_0 + beta C,  then  C = alpha acc_q + C  for q = 1, 2, ...
     and the result does not depend on how rows are split between threads. Workspace: at most
     about 62 KiB of stack (float, AVX-512), no heap. Very small N (<= 8, A not transposed:
     the output head) takes dot products along K instead, 4 rows x 2 columns at a time. */

IMPINN_DEF void impinn_gemm_naive(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                  const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                  impinn_real beta, impinn_real *C, int ldc)
{
    int i, j, p;
    for (i = 0; i < M; ++i) {
        for (j = 0; j < N; ++j) {
            double acc = 0.0, c;
            for (p = 0; p < K; ++p) {
                double a = transA ? A[(size_t)p * lda + i] : A[(size_t)i * lda + p];
                double b = transB ? B[(size_t)j * ldb + p] : B[(size_t)p * ldb + j];
                acc += a * b;
            }
            /* beta == 0: C is not read (it may hold NaN) */
            c = beta == 0 ? 0.0 : (double)beta * (double)C[(size_t)i * ldc + j];
            C[(size_t)i * ldc + j] = (impinn_real)((double)alpha * acc + c);
        }
    }
}

/* C = beta C for an M x N block (K = 0 or alpha = 0); beta == 0 writes zeros without reading. */
static void impinn__gemm_scale(int M, int N, impinn_real beta, impinn_real *C, int ldc)
{
    int i, j;
    for (i = 0; i < M; ++i) {
        impinn_real *c = C + (size_t)i * ldc;
        if (beta == 0)
            for (j = 0; j < N; ++j) c[j] = 0;
        else if (beta != 1)
            for (j = 0; j < N; ++j) c[j] *= beta;
    }
}

/* ---- Instruction set and register blocking -------------------------------------------- */

#if defined(__AVX512F__) && defined(__FMA__)
#define IMPINN__GEMM_ISA 2
#define IMPINN__GEMM_BUILTIN_NAME "builtin-avx512"
#elif defined(__AVX2__) && defined(__FMA__)
#define IMPINN__GEMM_ISA 1
#define IMPINN__GEMM_BUILTIN_NAME "builtin-avx2"
#else
#define IMPINN__GEMM_ISA 0
#define IMPINN__GEMM_BUILTIN_NAME "builtin"
#endif

#if IMPINN__GEMM_ISA
#include <immintrin.h>
#endif

/* INLINE: the kernel body, specialized at each call. NOINLINE: the two drivers, whose ~60 and
   ~32 KiB stack buffers must not add up in one inlined frame. */
#if defined(__GNUC__) || defined(__clang__)
#define IMPINN__GEMM_INLINE static inline __attribute__((always_inline))
#define IMPINN__GEMM_NOINLINE static __attribute__((noinline))
#elif defined(_MSC_VER)
#define IMPINN__GEMM_INLINE static __forceinline
#define IMPINN__GEMM_NOINLINE static __declspec(noinline)
#else
#define IMPINN__GEMM_INLINE static
#define IMPINN__GEMM_NOINLINE static
#endif

/* impinn__v: one SIMD register of reals, VL lanes. A micro-tile is MR rows x NR = 2 VL
   columns: AVX-512 14 x 2 accumulators (28 of 32 zmm), AVX2 6 x 2 (12 of 16 ymm). */
#if IMPINN__GEMM_ISA == 2 && defined(IMPINN_DOUBLE)
typedef __m512d impinn__v;
#define IMPINN__VL 8
#define IMPINN__VLOAD _mm512_loadu_pd
#define IMPINN__VSTORE _mm512_storeu_pd
#define IMPINN__VSET1 _mm512_set1_pd
#define IMPINN__VFMA _mm512_fmadd_pd
#define IMPINN__VMUL _mm512_mul_pd
#define IMPINN__VZERO _mm512_setzero_pd
#define IMPINN__VHSUM impinn__gemm_hsum
/* Lane sum by a fixed tree. (_mm512_reduce_add_* trips -Wmaybe-uninitialized in g++ 12; the
   zero-masked extracts below have no undefined source operand.) */
IMPINN__GEMM_INLINE double impinn__gemm_hsum(__m512d v)
{
    __m256d h = _mm256_add_pd(_mm512_maskz_extractf64x4_pd(0xF, v, 0),
                              _mm512_maskz_extractf64x4_pd(0xF, v, 1));
    __m128d s = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd(h, 1));
    return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}
#elif IMPINN__GEMM_ISA == 2
typedef __m512 impinn__v;
#define IMPINN__VL 16
#define IMPINN__VLOAD _mm512_loadu_ps
#define IMPINN__VSTORE _mm512_storeu_ps
#define IMPINN__VSET1 _mm512_set1_ps
#define IMPINN__VFMA _mm512_fmadd_ps
#define IMPINN__VMUL _mm512_mul_ps
#define IMPINN__VZERO _mm512_setzero_ps
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE float impinn__gemm_hsum(__m512 v) /* see the double version */
{
    __m128 lo = _mm_add_ps(_mm512_maskz_extractf32x4_ps(0xF, v, 0),
                           _mm512_maskz_extractf32x4_ps(0xF, v, 1));
    __m128 hi = _mm_add_ps(_mm512_maskz_extractf32x4_ps(0xF, v, 2),
                           _mm512_maskz_extractf32x4_ps(0xF, v, 3));
    __m128 s = _mm_add_ps(lo, hi);
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
}
#elif IMPINN__GEMM_ISA == 1 && defined(IMPINN_DOUBLE)
typedef __m256d impinn__v;
#define IMPINN__VL 4
#define IMPINN__VLOAD _mm256_loadu_pd
#define IMPINN__VSTORE _mm256_storeu_pd
#define IMPINN__VSET1 _mm256_set1_pd
#define IMPINN__VFMA _mm256_fmadd_pd
#define IMPINN__VMUL _mm256_mul_pd
#define IMPINN__VZERO _mm256_setzero_pd
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE double impinn__gemm_hsum(__m256d v)
{
    __m128d s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
    return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}
#elif IMPINN__GEMM_ISA == 1
typedef __m256 impinn__v;
#define IMPINN__VL 8
#define IMPINN__VLOAD _mm256_loadu_ps
#define IMPINN__VSTORE _mm256_storeu_ps
#define IMPINN__VSET1 _mm256_set1_ps
#define IMPINN__VFMA _mm256_fmadd_ps
#define IMPINN__VMUL _mm256_mul_ps
#define IMPINN__VZERO _mm256_setzero_ps
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE float impinn__gemm_hsum(__m256 v)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
}
#else
typedef impinn_real impinn__v; /* portable: one lane (used by the dot-product path) */
#define IMPINN__VL 1
#define IMPINN__VLOAD(p) (*(p))
#define IMPINN__VFMA(x, y, z) ((x) * (y) + (z))
#define IMPINN__VZERO() ((impinn_real)0)
#define IMPINN__VHSUM(x) (x)
#endif

#if IMPINN__GEMM_ISA == 2
#define IMPINN__GEMM_MR 14
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) \
    X(12) X(13)
#elif IMPINN__GEMM_ISA == 1
#define IMPINN__GEMM_MR 6
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3) X(4) X(5)
#else
#define IMPINN__GEMM_MR 4 /* portable: 4 x 8 (float) or 4 x 4 (double) scalar accumulators */
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3)
#endif

/* The portable kernel is vectorized (by gcc) only when it reads A by columns: there A's row
   panels are packed too. */
#define IMPINN__GEMM_PACK_ROWS (!IMPINN__GEMM_ISA)

#if IMPINN__GEMM_ISA
#define IMPINN__GEMM_NR (2 * IMPINN__VL)
#elif defined(IMPINN_DOUBLE)
#define IMPINN__GEMM_NR 4
#else
#define IMPINN__GEMM_NR 8
#endif

/* Cache blocking. The packed B slice (KC x NC) is 48 KiB (float) or 32 KiB (double); with the
   A edge panel and a C tile the stack workspace stays near 60 KiB. NC is a multiple of NR. */
#ifdef IMPINN_DOUBLE
#define IMPINN__GEMM_KC 128
#define IMPINN__GEMM_NC 32
#else
#define IMPINN__GEMM_KC 192
#define IMPINN__GEMM_NC 64
#endif
#define IMPINN__GEMM_L2 (384 * 1024) /* bytes of A rows a super block may keep in L2 */
#define IMPINN__GEMM_SMALL_N 8       /* N up to this (and transA = 0): dot-product path */
/* K chunk of the dot-product path when op(B) columns are packed: SMALL_N x DOT_KC = 32 KiB */
#define IMPINN__GEMM_DOT_KC (4096 / sizeof(impinn_real))

/* 64-byte aligned pointer into a stack array that has 64 spare bytes. */
#define IMPINN__GEMM_ALIGN(buf) ((impinn_real *)(((uintptr_t)(buf) + 63) & ~(uintptr_t)63))
#define IMPINN__GEMM_PAD (64 / sizeof(impinn_real))

/* ---- Micro-kernel ---------------------------------------------------------------------
   acc(i,j) = sum_{p<kc} a(i,p) b[p NR + j]  for i < rows, j < NR, with a(i,p) = a[i rsa + p csa]
   c(i,j) = alpha acc + beta c   (beta == 0: c is not read; beta == 1: alpha acc + c).
   rows (<= MR) is a constant at each call site, so unused rows compile away; each row gets the
   same operations whatever `rows` is. */

#if IMPINN__GEMM_ISA
IMPINN__GEMM_INLINE void impinn__gemm_kernel(int rows, int kc, const impinn_real *a,
                                             size_t rsa, size_t csa, const impinn_real *b,
                                             impinn_real *c, size_t ldc, impinn_real alpha,
                                             impinn_real beta)
{
    int p;
    impinn__v va;
#define IMPINN__K_DECL(i) impinn__v c##i##l = IMPINN__VZERO(), c##i##h = IMPINN__VZERO();
    IMPINN__GEMM_ROWS(IMPINN__K_DECL)
#undef IMPINN__K_DECL
    for (p = 0; p < kc; ++p) {
        impinn__v b0 = IMPINN__VLOAD(b), b1 = IMPINN__VLOAD(b + IMPINN__VL);
#define IMPINN__K_FMA(i)                                                                      \
    if ((i) < rows) {                                                                         \
        impinn__v ai = IMPINN__VSET1(a[(i) * rsa]);                                           \
        c##i##l = IMPINN__VFMA(ai, b0, c##i##l);                                              \
        c##i##h = IMPINN__VFMA(ai, b1, c##i##h);                                              \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_FMA)
#undef IMPINN__K_FMA
        a += csa;
        b += IMPINN__GEMM_NR;
    }
    va = IMPINN__VSET1(alpha);
    if (beta == 0) {
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        IMPINN__VSTORE(c + (i) * ldc, IMPINN__VMUL(va, c##i##l));                             \
        IMPINN__VSTORE(c + (i) * ldc + IMPINN__VL, IMPINN__VMUL(va, c##i##h));                \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    } else if (beta == 1) {
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        impinn_real *ci = c + (i) * ldc;                                                      \
        IMPINN__VSTORE(ci, IMPINN__VFMA(va, c##i##l, IMPINN__VLOAD(ci)));                     \
        IMPINN__VSTORE(ci + IMPINN__VL,                                                       \
                       IMPINN__VFMA(va, c##i##h, IMPINN__VLOAD(ci + IMPINN__VL)));            \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    } else {
        impinn__v vb = IMPINN__VSET1(beta);
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        impinn_real *ci = c + (i) * ldc;                                                      \
        IMPINN__VSTORE(ci, IMPINN__VFMA(va, c##i##l, IMPINN__VMUL(vb, IMPINN__VLOAD(ci))));   \
        IMPINN__VSTORE(ci + IMPINN__VL,                                                       \
                       IMPINN__VFMA(va, c##i##h,                                              \
                                    IMPINN__VMUL(vb, IMPINN__VLOAD(ci + IMPINN__VL))));       \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    }
}
#else
/* Portable: MR x NR scalar accumulators written out one by one, so that they live in registers
   and the compiler's SLP vectorizer (gcc -O2) packs each row into SIMD registers. */
#ifdef IMPINN_DOUBLE
#define IMPINN__GEMM_COLS(X, i) X(i, 0) X(i, 1) X(i, 2) X(i, 3)
#else
#define IMPINN__GEMM_COLS(X, i) X(i, 0) X(i, 1) X(i, 2) X(i, 3) X(i, 4) X(i, 5) X(i, 6) X(i, 7)
#endif
IMPINN__GEMM_INLINE void impinn__gemm_kernel(int rows, int kc, const impinn_real *a,
                                             size_t rsa, size_t csa, const impinn_real *b,
                                             impinn_real *c, size_t ldc, impinn_real alpha,
                                             impinn_real beta)
{
    int p;
#define IMPINN__K_DECL1(i, j) impinn_real c##i##_##j = 0;
#define IMPINN__K_DECL(i) IMPINN__GEMM_COLS(IMPINN__K_DECL1, i)
    IMPINN__GEMM_ROWS(IMPINN__K_DECL)
    for (p = 0; p < kc; ++p) {
#define IMPINN__K_FMA1(i, j) c##i##_##j += a##i * b[j];
#define IMPINN__K_FMA(i)                                                                      \
    if ((i) < rows) {                                                                         \
        impinn_real a##i = a[(i) * rsa];                                                      \
        IMPINN__GEMM_COLS(IMPINN__K_FMA1, i)                                                  \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_FMA)
        a += csa;
        b += IMPINN__GEMM_NR;
    }
#define IMPINN__K_ROW(i)                                                                      \
    if ((i) < rows) {                                                                         \
        IMPINN__GEMM_COLS(IMPINN__K_ST, i)                                                    \
    }
    if (beta == 0) {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j;
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    } else if (beta == 1) {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j + c[(i) * ldc + (j)];
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    } else {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j + beta * c[(i) * ldc + (j)];
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    }
#undef IMPINN__K_DECL1
#undef IMPINN__K_DECL
#undef IMPINN__K_FMA1
#undef IMPINN__K_FMA
#undef IMPINN__K_ROW
}
#endif

/* The two A layouts the kernel reads: rows (A as stored, a(i,p) = a[i lda + p]) and columns
   (A^T as stored, or a packed edge panel: a(i,p) = a[p lda + i]); edge panels of at most 4
   rows (M = 2 output head, M = 128 = 9 x 14 + 2) run a 4-row kernel. */
static void impinn__gemm_micro_rows(int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, lda, 1, b, c, ldc, alpha, beta);
}

static void impinn__gemm_micro_cols(int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, 1, lda, b, c, ldc, alpha, beta);
}

static void impinn__gemm_micro_edge(int mr, int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    if (mr <= 4 && IMPINN__GEMM_MR > 4)
        impinn__gemm_kernel(4, kc, a, 1, lda, b, c, ldc, alpha, beta);
    else
        impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, 1, lda, b, c, ldc, alpha, beta);
}

/* ---- Packing ------------------------------------------------------------------------- */

/* bp[q][p][jj] = op(B)(p, q NR + jj) for p < kc, q NR + jj < nc, zero beyond nc (panels are
   always NR wide). b points at op(B)(0, 0) of the slice. */
static void impinn__gemm_pack_b(int transB, int kc, int nc, const impinn_real *b, size_t ldb,
                                impinn_real *bp)
{
    const int NR = IMPINN__GEMM_NR;
    int q, p, jj;
    for (q = 0; q < nc; q += NR, bp += (size_t)kc * NR) {
        int nr = nc - q < NR ? nc - q : NR;
        if (!transB) {
            for (p = 0; p < kc; ++p) {
                const impinn_real *src = b + (size_t)p * ldb + q;
                impinn_real *dst = bp + (size_t)p * NR;
                if (nr == NR) { /* constant size: the compiler emits vector moves */
                    memcpy(dst, src, NR * sizeof *dst);
                    continue;
                }
                for (jj = 0; jj < nr; ++jj) dst[jj] = src[jj];
                for (; jj < NR; ++jj) dst[jj] = 0;
            }
        } else {
            /* op(B)(p, j) = b[j ldb + p]: read along rows of B, write panel columns */
            for (jj = 0; jj < nr; ++jj) {
                const impinn_real *src = b + (size_t)(q + jj) * ldb;
                for (p = 0; p < kc; ++p) bp[(size_t)p * NR + jj] = src[p];
            }
            for (; jj < NR; ++jj)
                for (p = 0; p < kc; ++p) bp[(size_t)p * NR + jj] = 0;
        }
    }
}

/* ep[p MR + i] = op(A)(i, p) for i < mr, zero for mr <= i < MR; a points at op(A)(0, 0). */
static void impinn__gemm_pack_a_edge(int transA, int mr, int kc, const impinn_real *a,
                                     size_t lda, impinn_real *ep)
{
    const int MR = IMPINN__GEMM_MR;
    int i, p;
    for (p = 0; p < kc; ++p, ep += MR) {
        for (i = 0; i < mr; ++i) ep[i] = transA ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
        for (; i < MR; ++i) ep[i] = 0;
    }
}

/* ---- The blocked product for rows [m0, m1) ------------------------------------------- */

IMPINN__GEMM_NOINLINE void impinn__gemm_blocked(int transA, int transB, int m0, int m1, int N,
                                                int K, impinn_real alpha, const impinn_real *A,
                                                size_t lda, const impinn_real *B, size_t ldb,
                                                impinn_real beta, impinn_real *C, size_t ldc)
{
    enum { MR = IMPINN__GEMM_MR, NR = IMPINN__GEMM_NR, KC = IMPINN__GEMM_KC };
    enum { NC = IMPINN__GEMM_NC, PAD = IMPINN__GEMM_PAD };
    impinn_real bbuf[KC * NC + PAD], ebuf[MR * KC + PAD], tbuf[MR * NR + PAD];
    impinn_real *bp = IMPINN__GEMM_ALIGN(bbuf), *ep = IMPINN__GEMM_ALIGN(ebuf);
    impinn_real *tile = IMPINN__GEMM_ALIGN(tbuf);
    /* K in equal chunks of at most KC: a short last chunk would waste kernel calls */
    int nchunks = (K + KC - 1) / KC, kcu = (K + nchunks - 1) / nchunks;
    int mo = m1 - m0, io, jc, pc, ir, jr, i, j;
    for (i = 0; i < MR * NR; ++i) tile[i] = 0; /* its padding lanes are computed, not stored */
    if (N > NC || nchunks > 1) {
        /* The super block's A slice (mo x kc, reused for every NC block) and, with several K
           chunks, its C rows (mo x N, reused for every chunk) stay in L2. */
        size_t per_row = (size_t)kcu + (nchunks > 1 ? (size_t)N : 0);
        mo = (int)(IMPINN__GEMM_L2 / (per_row * sizeof(impinn_real))) / MR * MR;
        if (mo < 4 * MR) mo = 4 * MR;
    }
    for (io = m0; io < m1; io += mo) {
        int ie = m1 - io < mo ? m1 : io + mo;
        for (pc = 0; pc < K; pc += kcu) {
            int kc = K - pc < kcu ? K - pc : kcu;
            impinn_real bk = pc == 0 ? beta : (impinn_real)1; /* later chunks accumulate */
            int ir_edge = io + (ie - io) / MR * MR; /* the block's last, partial panel */
            if (ir_edge < ie && !IMPINN__GEMM_PACK_ROWS) /* packed once for every NC block */
                impinn__gemm_pack_a_edge(transA, ie - ir_edge, kc,
                                         transA ? A + (size_t)pc * lda + ir_edge
                                                : A + (size_t)ir_edge * lda + pc,
                                         lda, ep);
            for (jc = 0; jc < N; jc += NC) {
                int nc = N - jc < NC ? N - jc : NC;
                impinn__gemm_pack_b(transB, kc, nc,
                                    transB ? B + (size_t)jc * ldb + pc : B + (size_t)pc * ldb + jc,
                                    ldb, bp);
                for (ir = io; ir < ie; ir += MR) {
                    int mr = ie - ir < MR ? ie - ir : MR;
                    const impinn_real *a =
                        transA ? A + (size_t)pc * lda + ir : A + (size_t)ir * lda + pc;
                    int packed = mr < MR || (IMPINN__GEMM_PACK_ROWS && !transA);
                    if (packed && IMPINN__GEMM_PACK_ROWS)
                        impinn__gemm_pack_a_edge(transA, mr, kc, a, lda, ep);
#if IMPINN__GEMM_ISA
                    if (!transA && jc == 0 && ir + 2 * MR <= ie) {
                        /* The next panel's A rows come from memory on the first NC block:
                           ask for them now (a few % on the 57344-row layers). */
                        const char *nx = (const char *)(a + MR * lda);
                        size_t bytes = (size_t)kc * sizeof(impinn_real), row, off;
                        for (row = 0; row < MR; ++row, nx += lda * sizeof(impinn_real))
                            for (off = 0; off < bytes; off += 64)
                                _mm_prefetch(nx + off, _MM_HINT_T0);
                    }
#endif
                    for (jr = 0; jr < nc; jr += NR) {
                        int nr = nc - jr < NR ? nc - jr : NR;
                        const impinn_real *b = bp + (size_t)jr * kc;
                        impinn_real *c = C + (size_t)ir * ldc + jc + jr, *ct = c;
                        size_t ldt = ldc;
                        if (mr < MR || nr < NR) { /* edge: full kernel on a local tile */
                            ct = tile;
                            ldt = NR;
                            if (bk != 0)
                                for (i = 0; i < mr; ++i)
                                    for (j = 0; j < nr; ++j) tile[i * NR + j] = c[i * ldc + j];
                        }
                        if (packed)
                            impinn__gemm_micro_edge(mr, kc, ep, MR, b, ct, ldt, alpha, bk);
                        else if (transA)
                            impinn__gemm_micro_cols(kc, a, lda, b, ct, ldt, alpha, bk);
                        else
                            impinn__gemm_micro_rows(kc, a, lda, b, ct, ldt, alpha, bk);
                        if (ct == tile)
                            for (i = 0; i < mr; ++i)
                                for (j = 0; j < nr; ++j) c[i * ldc + j] = tile[i * NR + j];
                    }
                }
            }
        }
    }
}

/* s[2r + c] = sum_{p<k} a_r[p] b_c[p] for 4 rows a_r and 2 columns b_c (8 accumulators, one
   per FMA in flight), lanes summed by a fixed tree, then the k % VL tail in order. */
static void impinn__gemm_dot4x2(int k, const impinn_real *const *a, const impinn_real *b0,
                                const impinn_real *b1, impinn_real *s)
{
    impinn__v s00 = IMPINN__VZERO(), s01 = IMPINN__VZERO(), s10 = IMPINN__VZERO();
    impinn__v s11 = IMPINN__VZERO(), s20 = IMPINN__VZERO(), s21 = IMPINN__VZERO();
    impinn__v s30 = IMPINN__VZERO(), s31 = IMPINN__VZERO();
    const impinn_real *a0 = a[0], *a1 = a[1], *a2 = a[2], *a3 = a[3];
    int p, r;
    for (p = 0; p + IMPINN__VL <= k; p += IMPINN__VL) {
        impinn__v y0 = IMPINN__VLOAD(b0 + p), y1 = IMPINN__VLOAD(b1 + p), x;
        x = IMPINN__VLOAD(a0 + p);
        s00 = IMPINN__VFMA(x, y0, s00);
        s01 = IMPINN__VFMA(x, y1, s01);
        x = IMPINN__VLOAD(a1 + p);
        s10 = IMPINN__VFMA(x, y0, s10);
        s11 = IMPINN__VFMA(x, y1, s11);
        x = IMPINN__VLOAD(a2 + p);
        s20 = IMPINN__VFMA(x, y0, s20);
        s21 = IMPINN__VFMA(x, y1, s21);
        x = IMPINN__VLOAD(a3 + p);
        s30 = IMPINN__VFMA(x, y0, s30);
        s31 = IMPINN__VFMA(x, y1, s31);
    }
    s[0] = IMPINN__VHSUM(s00);
    s[1] = IMPINN__VHSUM(s01);
    s[2] = IMPINN__VHSUM(s10);
    s[3] = IMPINN__VHSUM(s11);
    s[4] = IMPINN__VHSUM(s20);
    s[5] = IMPINN__VHSUM(s21);
    s[6] = IMPINN__VHSUM(s30);
    s[7] = IMPINN__VHSUM(s31);
    for (; p < k; ++p)
        for (r = 0; r < 4; ++r) {
            s[2 * r] += a[r][p] * b0[p];
            s[2 * r + 1] += a[r][p] * b1[p];
        }
}

/* Small N, A as stored: C(i,j) = alpha dot(A row i, op(B) column j) + beta C(i,j), 4 rows x 2
   columns at a time (edge rows/columns repeat the last one and are not stored). op(B)
   columns are rows of B when transB; else they are packed in chunks of DOT_KC. */
IMPINN__GEMM_NOINLINE void impinn__gemm_small_n(int transB, int m0, int m1, int N, int K,
                                                impinn_real alpha, const impinn_real *A,
                                                size_t lda, const impinn_real *B, size_t ldb,
                                                impinn_real beta, impinn_real *C, size_t ldc)
{
    enum { KD = IMPINN__GEMM_DOT_KC, PAD = IMPINN__GEMM_PAD };
    impinn_real tbuf[IMPINN__GEMM_SMALL_N * KD + PAD], *bt = IMPINN__GEMM_ALIGN(tbuf), s[8];
    int kd = transB ? K : KD, pc, i, j, r, p;
    for (pc = 0; pc < K; pc += kd) {
        int kc = K - pc < kd ? K - pc : kd;
        impinn_real bk = pc == 0 ? beta : (impinn_real)1;
        if (!transB)
            for (p = 0; p < kc; ++p)
                for (j = 0; j < N; ++j) bt[(size_t)j * kc + p] = B[(size_t)(pc + p) * ldb + j];
        for (i = m0; i < m1; i += 4) {
            const impinn_real *a[4];
            for (r = 0; r < 4; ++r) a[r] = A + (size_t)(i + r < m1 ? i + r : m1 - 1) * lda + pc;
            for (j = 0; j < N; j += 2) {
                int j1 = j + 1 < N ? j + 1 : j;
                const impinn_real *b0 = transB ? B + (size_t)j * ldb + pc : bt + (size_t)j * kc;
                const impinn_real *b1 = transB ? B + (size_t)j1 * ldb + pc : bt + (size_t)j1 * kc;
                impinn__gemm_dot4x2(kc, a, b0, b1, s);
                for (r = 0; r < 4 && i + r < m1; ++r) {
                    impinn_real *c = C + (size_t)(i + r) * ldc + j;
                    c[0] = bk == 0 ? alpha * s[2 * r] : alpha * s[2 * r] + bk * c[0];
                    if (j1 == j) continue;
                    c[1] = bk == 0 ? alpha * s[2 * r + 1] : alpha * s[2 * r + 1] + bk * c[1];
                }
            }
        }
    }
}

/* Rows [m0, m1) of C; the path depends only on the shape, never on m0, m1. */
static void impinn__gemm_rows(int transA, int transB, int m0, int m1, int N, int K,
                              impinn_real alpha, const impinn_real *A, size_t lda,
                              const impinn_real *B, size_t ldb, impinn_real beta, impinn_real *C,
                              size_t ldc)
{
    if (!transA && N <= IMPINN__GEMM_SMALL_N) {
        impinn__gemm_small_n(transB, m0, m1, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
        return;
    }
    impinn__gemm_blocked(transA, transB, m0, m1, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

#ifdef _OPENMP
#include <omp.h>
#endif

IMPINN_DEF void impinn_gemm_builtin(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                    const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                    impinn_real beta, impinn_real *C, int ldc)
{
    if (M <= 0 || N <= 0) return;
    if (K <= 0 || alpha == 0) { /* op(A) op(B) is not needed (as in BLAS) */
        impinn__gemm_scale(M, N, beta, C, ldc);
        return;
    }
#ifdef _OPENMP
    {
        /* Contiguous MR-aligned row ranges, one per thread, each computed exactly as a serial
           call would: the result is the same for every thread count. */
        int panels = (M + IMPINN__GEMM_MR - 1) / IMPINN__GEMM_MR, nt = omp_get_max_threads(), t;
        if (nt > panels) nt = panels;
        if (2.0 * M * N * K < 4e6 || omp_in_parallel()) nt = 1;
        if (nt > 1) {
#pragma omp parallel for num_threads(nt) schedule(static)
            for (t = 0; t < nt; ++t) {
                int m0 = (int)((long long)panels * t / nt) * IMPINN__GEMM_MR;
                int m1 = (int)((long long)panels * (t + 1) / nt) * IMPINN__GEMM_MR;
                impinn__gemm_rows(transA, transB, m0, m1 < M ? m1 : M, N, K, alpha, A,
                                  (size_t)lda, B, (size_t)ldb, beta, C, (size_t)ldc);
            }
            return;
        }
    }
#endif
    impinn__gemm_rows(transA, transB, 0, M, N, K, alpha, A, (size_t)lda, B, (size_t)ldb, beta, C,
                      (size_t)ldc);
}

/* ---- Backend choice: the user's IMPINN_GEMM, cblas, or the built-in ------------------- */

#if defined(IMPINN_GEMM)
#define IMPINN__GEMM_NAME "user"
#elif defined(IMPINN_USE_CBLAS)
#include <cblas.h>
/* cblas with the empty cases done here (cblas rejects lda = 0 when K = 0). */
static void impinn__gemm_cblas(int transA, int transB, int M, int N, int K, impinn_real alpha,
                               const impinn_real *A, int lda, const impinn_real *B, int ldb,
                               impinn_real beta, impinn_real *C, int ldc)
{
    if (M <= 0 || N <= 0) return;
    if (K <= 0) {
        impinn__gemm_scale(M, N, beta, C, ldc);
        return;
    }
#ifdef IMPINN_DOUBLE
    cblas_dgemm(CblasRowMajor, transA ? CblasTrans : CblasNoTrans,
                transB ? CblasTrans : CblasNoTrans, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#else
    cblas_sgemm(CblasRowMajor, transA ? CblasTrans : CblasNoTrans,
                transB ? CblasTrans : CblasNoTrans, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#endif
}
#define IMPINN_GEMM impinn__gemm_cblas
#define IMPINN__GEMM_NAME "cblas"
#else
#define IMPINN_GEMM impinn_gemm_builtin
#define IMPINN__GEMM_NAME IMPINN__GEMM_BUILTIN_NAME
#endif

IMPINN_DEF void impinn_gemm(int transA, int transB, int M, int N, int K, impinn_real alpha,
                            const impinn_real *A, int lda, const impinn_real *B, int ldb,
                            impinn_real beta, impinn_real *C, int ldc)
{
    IMPINN_GEMM(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

IMPINN_DEF const char *impinn_gemm_backend(void) { return IMPINN__GEMM_NAME; }

/* ------------------------------------------------------------------------------------------
   3. Scene
   ------------------------------------------------------------------------------------------ */

/* The Gray-Scott rates, the one place the reaction is written (the model of section 3):
     f_U = dU - U V^2 + F (1 - U),   f_V = dV + U V^2 - (F + k) V,
   with the diffusion terms dU = Du Delta_M U and dV = Dv Delta_M V passed in (0 for the
   reaction alone). The PINN residuals, its window scales, the SFEM, the mass balance and
   impinn_pde_rates call it, all in this order of operations. */
static void impinn__gs_rates(double dU, double dV, double U, double V, double F, double k,
                             double *fU, double *fV)
{
    const double uvv = U * V * V;
    *fU = dU - uvv + F * (1.0 - U);
    *fV = dV + uvv - (F + k) * V;
}

/* The reaction's part of the residuals r = rate_t - (rates) backwards: from gU = dL/dr_U and
   gV = dL/dr_V to dL/dU and dL/dV (r_U carries U V^2 - F (1 - U), r_V -U V^2 + (F + k) V). */
static void impinn__gs_adjoint(double gU, double gV, double U, double V, double F, double k,
                               double *dU, double *dV)
{
    *dU = gU * (V * V + F) - gV * V * V;
    *dV = gU * 2.0 * U * V + gV * (F + k - 2.0 * U * V);
}

/* Every scene key, one line each, in the order impinn_scene_to_text writes them and
   impinn_scene_prepare checks them: X(kind, field, default, lo, hi, why). kind REAL (double),
   INT (int) or SEED (uint64_t, no range) keys set the field of their name; WRINKLE (the
   repeatable "wrinkle = A wu wv phase", default none), FREQ ("potential_freq = p q", both
   default to `default`) and IC ("seeds" or "noise") are parsed by their own code. This one
   list makes the key table, the defaults of impinn_scene_init_flat and the range checks. */
#define IMPINN__SCENE_KEYS(X) \
    X(WRINKLE, wrinkle, 0, 0, 0, "") \
    X(REAL, grf_sigma, 0.0, -10, 10, "|sigma| <= 10") \
    X(REAL, grf_length, 0.1, 1e-4, 1e3, "1e-4 <= l <= 1000") \
    X(INT, grf_modes, 256, 1, IMPINN_MAX_GRF_MODES, "1 <= modes <= 2048") \
    X(SEED, grf_seed, 1, 0, 0, "") \
    X(REAL, sag, 0.0, -10, 10, "|sag| <= 10") \
    X(REAL, Du, 2e-5, 0, 1e6, "0 <= Du <= 1e6") \
    X(REAL, Dv, 1e-5, 0, 1e6, "0 <= Dv <= 1e6") \
    X(REAL, F0, 0.04, 0, 1e3, "0 <= F0 <= 1000") \
    X(REAL, k, 0.06, 0, 1e3, "0 <= k <= 1000") \
    X(REAL, T, 2000.0, 1e-9, 1e9, "0 < T <= 1e9") \
    X(REAL, potential_eps, 0.0, -1, 1, "|eps| <= 1 keeps F >= 0") \
    X(FREQ, potential_freq, 2, -1000, 1000, "") \
    X(IC, ic, IMPINN_IC_SEEDS, 0, 1, "seeds or noise") \
    X(REAL, ic_amplitude, 0.01, 0, 1, "0 <= amp <= 1") \
    X(INT, ic_count, 8, 1, IMPINN_MAX_SEEDS, "1 <= count <= 64") \
    X(REAL, ic_radius, 0.06, 1e-3, 0.5, "0.001 <= r <= 0.5") \
    X(SEED, ic_seed, 7, 0, 0, "") \
    X(REAL, mass_weight, 0.0, 0, 1e12, ">= 0") \
    X(INT, mass_warmup, 5000, 0, 1e9, ">= 0")

IMPINN_DEF void impinn_scene_init_flat(impinn_scene *scene)
{
    memset(scene, 0, sizeof *scene); /* no wrinkles, no counters */
#define IMPINN__DEF_WRINKLE(f, d)
#define IMPINN__DEF_REAL(f, d) scene->f = d;
#define IMPINN__DEF_INT(f, d) scene->f = d;
#define IMPINN__DEF_SEED(f, d) scene->f = d;
#define IMPINN__DEF_FREQ(f, d) scene->potential_p = scene->potential_q = d;
#define IMPINN__DEF_IC(f, d) scene->f = d;
#define IMPINN__DEF(kind, f, d, lo, hi, why) IMPINN__DEF_##kind(f, d)
    IMPINN__SCENE_KEYS(IMPINN__DEF)
#undef IMPINN__DEF
#undef IMPINN__DEF_WRINKLE
#undef IMPINN__DEF_REAL
#undef IMPINN__DEF_INT
#undef IMPINN__DEF_SEED
#undef IMPINN__DEF_FREQ
#undef IMPINN__DEF_IC
    impinn_scene_prepare(scene, NULL);
}

/* Checks one scalar: finite and inside [lo, hi]; names the key on failure. */
/* A range rule as the user reads it: "1 <= mass_slices <= c->n_pde" -> "... <= n_pde". */
static const char *impinn__field_names(const char *rule, char *buf, size_t cap)
{
    size_t n = 0;
    while (*rule && n + 1 < cap) {
        if (strncmp(rule, "c->", 3) == 0) rule += 3;
        else buf[n++] = *rule++;
    }
    buf[n] = '\0';
    return buf;
}

static impinn_result impinn__check_range(impinn_error *err, const char *key, double x, double lo,
                                         double hi, const char *why)
{
    char rule[128];
    if (!impinn__finite(x))
        return impinn__fail(err, IMPINN_ERR_RANGE, "key '%s': value is not finite", key);
    if (x < lo || x > hi)
        return impinn__fail(err, IMPINN_ERR_RANGE, "key '%s': %.17g is out of range (%s)", key, x,
                            impinn__field_names(why, rule, sizeof rule));
    return IMPINN_OK;
}

/* The wrinkle modes: how many, and each one's four numbers. */
static impinn_result impinn__check_wrinkles(const impinn_scene *s, impinn_error *err)
{
    impinn_result r = IMPINN_OK;
    int i;
    if (s->n_wrinkles < 0 || s->n_wrinkles > IMPINN_MAX_WRINKLES)
        return impinn__fail(err, IMPINN_ERR_RANGE, "key 'wrinkle': %d modes, at most %d allowed",
                            s->n_wrinkles, IMPINN_MAX_WRINKLES);
    for (i = 0; i < s->n_wrinkles && r == IMPINN_OK; ++i) {
        const impinn_wrinkle *w = &s->wrinkle[i];
        if ((r = impinn__check_range(err, "wrinkle", w->amplitude, -10, 10, "|A| <= 10")) ||
            (r = impinn__check_range(err, "wrinkle", w->freq_u, -1e3, 1e3, "|wu| <= 1000")) ||
            (r = impinn__check_range(err, "wrinkle", w->freq_v, -1e3, 1e3, "|wv| <= 1000")) ||
            (r = impinn__check_range(err, "wrinkle", w->phase, -1e6, 1e6, "|phase| <= 1e6")))
            return r;
    }
    return r;
}

/* Every key in its range (the one set of limits; messages say "key 'X': ..."). */
static impinn_result impinn__scene_check(const impinn_scene *s, impinn_error *err)
{
    impinn_result r;
#define IMPINN__CHK_WRINKLE(f, lo, hi, why) if ((r = impinn__check_wrinkles(s, err))) return r;
#define IMPINN__CHK_REAL(f, lo, hi, why)                                                       \
    if ((r = impinn__check_range(err, #f, s->f, lo, hi, why))) return r;
#define IMPINN__CHK_INT(f, lo, hi, why) IMPINN__CHK_REAL(f, lo, hi, why)
#define IMPINN__CHK_SEED(f, lo, hi, why)
#define IMPINN__CHK_FREQ(f, lo, hi, why)                                                       \
    if ((r = impinn__check_range(err, #f, s->potential_p, lo, hi, "|p| <= 1000")) ||          \
        (r = impinn__check_range(err, #f, s->potential_q, lo, hi, "|q| <= 1000")))            \
        return r;
#define IMPINN__CHK_IC(f, lo, hi, why) IMPINN__CHK_REAL(f, lo, hi, why)
#define IMPINN__CHK(kind, f, d, lo, hi, why) IMPINN__CHK_##kind(f, lo, hi, why)
    IMPINN__SCENE_KEYS(IMPINN__CHK)
#undef IMPINN__CHK
#undef IMPINN__CHK_WRINKLE
#undef IMPINN__CHK_REAL
#undef IMPINN__CHK_INT
#undef IMPINN__CHK_SEED
#undef IMPINN__CHK_FREQ
#undef IMPINN__CHK_IC
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_scene_prepare(impinn_scene *s, impinn_error *err)
{
    impinn_rng rng;
    int i, j;
    impinn_result r;
    unsigned effects = 0;
    if (!s) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_scene_prepare: scene is NULL");
    if ((r = impinn__scene_check(s, err)) != IMPINN_OK) return r;

    /* GRF modes: kappa ~ N(0, (2 pi l)^-2 I), theta ~ U[0, 2 pi); drawn only when the field
       is there (sigma != 0), since the draws are most of a parse. */
    impinn_rng_seed(&rng, s->grf_seed);
    for (j = 0; j < (s->grf_sigma != 0.0 ? s->grf_modes : 0); ++j) {
        double sd = 1.0 / (2.0 * IMPINN__PI * s->grf_length);
        s->grf_kx[j] = sd * impinn_rng_normal(&rng);
        s->grf_ky[j] = sd * impinn_rng_normal(&rng);
        s->grf_theta[j] = 2.0 * IMPINN__PI * impinn_rng_uniform(&rng);
    }
    memset(s->grf_kx + j, 0, sizeof(double) * (size_t)(IMPINN_MAX_GRF_MODES - j));
    memset(s->grf_ky + j, 0, sizeof(double) * (size_t)(IMPINN_MAX_GRF_MODES - j));
    memset(s->grf_theta + j, 0, sizeof(double) * (size_t)(IMPINN_MAX_GRF_MODES - j));

    /* Seed centres keep a radius away from the edges. */
    impinn_rng_seed(&rng, s->ic_seed);
    for (j = 0; j < IMPINN_MAX_SEEDS; ++j) {
        double lo = s->ic_radius, span = 1.0 - 2.0 * s->ic_radius;
        s->seed_u[j] = lo + span * impinn_rng_uniform(&rng);
        s->seed_v[j] = lo + span * impinn_rng_uniform(&rng);
    }
    for (j = 0; j < IMPINN_NOISE_MODES; ++j) {
        s->noise_pu[j] = 1 + (int)(impinn_rng_next(&rng) % 16);
        s->noise_pv[j] = 1 + (int)(impinn_rng_next(&rng) % 16);
        s->noise_cU[j] = impinn_rng_normal(&rng) / sqrt((double)IMPINN_NOISE_MODES);
        s->noise_cV[j] = impinn_rng_normal(&rng) / sqrt((double)IMPINN_NOISE_MODES);
    }

    for (i = 0; i < s->n_wrinkles; ++i)
        if (s->wrinkle[i].amplitude != 0.0) effects |= IMPINN_EFFECT_WRINKLES;
    if (s->grf_sigma != 0.0) effects |= IMPINN_EFFECT_GRF;
    if (s->sag != 0.0) effects |= IMPINN_EFFECT_SAG;
    if (s->potential_eps != 0.0 && s->F0 != 0.0) effects |= IMPINN_EFFECT_POTENTIAL;
    effects |= IMPINN_EFFECT_REACTION; /* U V^2 is always there */
    if (s->Du != 0.0 || s->Dv != 0.0) effects |= IMPINN_EFFECT_DIFFUSION;
    if (s->mass_weight > 0.0) effects |= IMPINN_EFFECT_MASS;
    s->effects = effects;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF const char *impinn_scene_effects_string(const impinn_scene *s, char *buf, size_t cap)
{
    static const char *const names[] = {"wrinkles",  "grf",       "sag", "potential",
                                        "reaction", "diffusion", "mass"};
    size_t len = 0;
    int i;
    if (!buf || cap == 0) return "";
    buf[0] = '\0';
    for (i = 0; i < 7; ++i) {
        if (s->effects & (1u << i)) {
            int n = snprintf(buf + len, cap - len, "%s%s", len ? "+" : "", names[i]);
            if (n < 0 || (size_t)n >= cap - len) break;
            len += (size_t)n;
        }
    }
    if (len == 0) snprintf(buf, cap, "none");
    return buf;
}

IMPINN_DEF void impinn_initial_condition(const impinn_scene *s, double u, double v, double *U,
                                         double *V)
{
    double nU = 0.0, nV = 0.0, amp = s->ic_amplitude;
    int j;
    if (amp != 0.0) {
        for (j = 0; j < IMPINN_NOISE_MODES; ++j) {
            double m = cos(IMPINN__PI * s->noise_pu[j] * u) * cos(IMPINN__PI * s->noise_pv[j] * v);
            nU += s->noise_cU[j] * m;
            nV += s->noise_cV[j] * m;
        }
    }
    if (s->ic == IMPINN_IC_NOISE) {
        *U = 1.0 - amp * nU;
        *V = amp * nV * nV;
    } else {
        double r2 = s->ic_radius * s->ic_radius, keep = 1.0, w;
        for (j = 0; j < s->ic_count; ++j) {
            double du = u - s->seed_u[j], dv = v - s->seed_v[j];
            double wj = 0.5 * (1.0 - tanh((du * du + dv * dv - r2) / (0.5 * r2)));
            keep *= 1.0 - wj;
        }
        w = 1.0 - keep;
        *U = 1.0 - 0.5 * w + amp * nU;
        *V = 0.25 * w + amp * nV * nV;
    }
}

/* Scene text: the embedded default cloth, parsing, loading and writing. */

/* The default cloth. The paper gives only the statistics of its cloth (Table 2), not the
   wrinkle parameters; these were tuned to match them (see the comment in the text). Kept below
   the 4095 characters every C99 compiler must accept in one string literal. */
static const char impinn__default_scene_text[] =
    "# impinn default scene: the paper's stochastic cloth and Gray-Scott physics.\n"
    "#\n"
    "# The paper gives no cloth parameters, only the cloth's statistics (its Table 2). These\n"
    "# were tuned to them with impinn_geometry_statistics on a 1000 x 1000 grid:\n"
    "#            this cloth                    paper (Table 2)\n"
    "#   z        std 0.0377 in [-0.131, 0.114]  std 0.038 in [-0.114, 0.117]\n"
    "#   K        std 453 in [-3401, 4934]       std 448 in [-2489, 3580]\n"
    "#   H        std 14.4 in [-70.5, 65.6]      std 14.5 in [-59.9, 58.2]\n"
    "#   det g    mean 2.50 std 1.33 max 9.33    mean 2.62 std 1.29 max 8.50\n"
    "#   area     1.534                          1.62 (mean W <= sqrt(mean det g) = 1.619)\n"
    "\n"
    "# geometry: z = sum A sin(2 pi wu u + phase) cos(2 pi wv v) + grf_sigma G - sag S\n"
    "#          A       wu     wv     phase\n"
    "wrinkle = 0.047    5.3    3.8    0\n"
    "wrinkle = 0.029    3.2    5.25   1.3\n"
    "wrinkle = 0.008    5.9    3.0    2.1\n"
    "grf_sigma = 0.027\n"
    "grf_length = 0.066\n"
    "grf_modes = 128\n"
    "grf_seed = 1\n"
    "sag = 0.009\n"
    "\n"
    "# physics (the paper's)\n"
    "Du = 2e-5\n"
    "Dv = 1e-5\n"
    "F0 = 0.04\n"
    "k = 0.06\n"
    "T = 2000\n"
    "\n"
    "# chemical potential: F = F0 (1 + eps cos(4 pi u) sin(4 pi v))\n"
    "potential_eps = 0.1\n"
    "potential_freq = 2 2\n"
    "\n"
    "# initial condition: seeds (the paper's noise start decays to U = 1, V = 0)\n"
    "ic = seeds\n"
    "ic_amplitude = 0.01\n"
    "ic_count = 8\n"
    "ic_radius = 0.06\n"
    "ic_seed = 7\n"
    "\n"
    "# mass loss: lambda_mass ramps 0 -> 1 over 5000 iterations\n"
    "mass_weight = 1\n"
    "mass_warmup = 5000\n";

#define IMPINN__SCENE_LINE_MAX 1023         /* longest accepted line, excluding the newline */
#define IMPINN__SCENE_FILE_MAX (1ul << 20) /* impinn_scene_load reads at most 1 MiB */

enum {
    IMPINN__SK_REAL,    /* one double */
    IMPINN__SK_INT,     /* one int (written as an integer, range checked by prepare) */
    IMPINN__SK_SEED,    /* one uint64_t, decimal digits only */
    IMPINN__SK_WRINKLE, /* A wu wv phase, appended to scene->wrinkle */
    IMPINN__SK_FREQ,    /* potential_freq: two ints p q */
    IMPINN__SK_IC       /* seeds | noise */
};

typedef struct impinn__scene_key {
    const char *name;
    int kind;
    size_t offset; /* of the field, for REAL, INT and SEED */
} impinn__scene_key;

/* Every key (IMPINN__SCENE_KEYS), in the order impinn_scene_to_text writes them. */
#define IMPINN__KEY_REAL(f) {#f, IMPINN__SK_REAL, offsetof(impinn_scene, f)},
#define IMPINN__KEY_INT(f) {#f, IMPINN__SK_INT, offsetof(impinn_scene, f)},
#define IMPINN__KEY_SEED(f) {#f, IMPINN__SK_SEED, offsetof(impinn_scene, f)},
#define IMPINN__KEY_WRINKLE(f) {#f, IMPINN__SK_WRINKLE, 0},
#define IMPINN__KEY_FREQ(f) {#f, IMPINN__SK_FREQ, 0},
#define IMPINN__KEY_IC(f) {#f, IMPINN__SK_IC, 0},
#define IMPINN__KEY(kind, f, d, lo, hi, why) IMPINN__KEY_##kind(f)
static const impinn__scene_key impinn__scene_keys[] = {IMPINN__SCENE_KEYS(IMPINN__KEY)};
#undef IMPINN__KEY
#undef IMPINN__KEY_REAL
#undef IMPINN__KEY_INT
#undef IMPINN__KEY_SEED
#undef IMPINN__KEY_WRINKLE
#undef IMPINN__KEY_FREQ
#undef IMPINN__KEY_IC
#define IMPINN__SCENE_NKEYS ((int)(sizeof impinn__scene_keys / sizeof impinn__scene_keys[0]))

/* The field at offset `off`, for writing (REAL, INT, SEED keys). */
static void *impinn__scene_field(impinn_scene *s, size_t off) { return (char *)s + off; }

static int impinn__scene_key_index(const char *name)
{
    int i;
    for (i = 0; i < IMPINN__SCENE_NKEYS; ++i)
        if (strcmp(impinn__scene_keys[i].name, name) == 0) return i;
    return -1;
}

/* Equal ignoring ASCII case (for the hint on "du = ..."). */
static int impinn__scene_same_letters(const char *a, const char *b)
{
    for (; *a && *b; ++a, ++b) {
        char x = (*a >= 'A' && *a <= 'Z') ? (char)(*a - 'A' + 'a') : *a;
        char y = (*b >= 'A' && *b <= 'Z') ? (char)(*b - 'A' + 'a') : *b;
        if (x != y) return 0;
    }
    return *a == *b;
}

/* ASCII only: the locale's isspace would also take bytes of UTF-8 text. */
static int impinn__scene_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/* Where a message points: "<source>:<line>: key '<key>': ". */
typedef struct impinn__scene_where {
    const char *source;
    int line;
    const char *key; /* NULL or "" when the line has none */
    impinn_error *err;
} impinn__scene_where;

#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 3, 4)))
#endif
static impinn_result impinn__scene_fail(const impinn__scene_where *at, impinn_result code,
                                        const char *fmt, ...)
{
    char what[sizeof at->err->message];
    va_list ap;
    if (!at->err) return code;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    if (at->key && at->key[0])
        return impinn__fail(at->err, code, "%s:%d: key '%s': %s", at->source, at->line, at->key,
                            what);
    return impinn__fail(at->err, code, "%s:%d: %s", at->source, at->line, what);
}

/* A whole token as a finite double: strtod must consume all of it. */
static impinn_result impinn__scene_number(const impinn__scene_where *at, const char *tok,
                                          double *x)
{
    char *end;
    double v = impinn__strtod_c(tok, &end, impinn__locale_point());
    if (end == tok || *end != '\0')
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "'%s' is not a number", tok);
    if (!impinn__finite(v))
        return impinn__scene_fail(at, IMPINN_ERR_RANGE, "'%s' is not a finite number", tok);
    *x = v;
    return IMPINN_OK;
}

/* A number with an integral value that fits an int (its real range is checked by prepare). */
static impinn_result impinn__scene_integer(const impinn__scene_where *at, const char *tok, int *n)
{
    double x = 0.0;
    impinn_result r = impinn__scene_number(at, tok, &x);
    if (r) return r;
    if (x != floor(x))
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "'%s' is not an integer", tok);
    if (x < -2147483647.0 || x > 2147483647.0)
        return impinn__scene_fail(at, IMPINN_ERR_RANGE, "%s is out of range for an integer",
                                  tok);
    *n = (int)x;
    return IMPINN_OK;
}

/* Decimal digits only (strtoull alone would take "-1" as 2^64 - 1 and "0x10" as 16). */
static impinn_result impinn__scene_seed(const impinn__scene_where *at, const char *tok,
                                        uint64_t *seed)
{
    const char *p = tok;
    uint64_t v = 0;
    if (*p == '+') ++p;
    if (*p == '-' && p[1] >= '0' && p[1] <= '9') {
        for (++p; *p >= '0' && *p <= '9'; ++p) {}
        if (*p == '\0')
            return impinn__scene_fail(at, IMPINN_ERR_RANGE, "seed %s is negative (need >= 0)",
                                      tok);
        p = tok;
    }
    if (*p < '0' || *p > '9')
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "'%s' is not a non-negative integer",
                                  tok);
    for (; *p >= '0' && *p <= '9'; ++p) {
        uint64_t d = (uint64_t)(*p - '0');
        if (v > (UINT64_MAX - d) / 10)
            return impinn__scene_fail(at, IMPINN_ERR_RANGE,
                                      "seed %s does not fit 64 bits (max 18446744073709551615)",
                                      tok);
        v = 10 * v + d;
    }
    if (*p != '\0')
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "'%s' is not a non-negative integer",
                                  tok);
    *seed = v;
    return IMPINN_OK;
}

/* Copies the leading key-like word of a raw line into key (for messages about lines that are
   rejected before they are split: overlong, NUL byte). */
static void impinn__scene_peek_key(const char *line, size_t n, char *key, size_t cap)
{
    size_t i = 0, k = 0;
    while (i < n && impinn__scene_space(line[i])) ++i;
    while (i < n && k + 1 < cap && line[i] != '\0' && line[i] != '=' && line[i] != '#' &&
           !impinn__scene_space(line[i]))
        key[k++] = line[i++];
    key[k] = '\0';
}

/* Parse state: the working scene and where each key was set (0: not set). */
typedef struct impinn__scene_parser {
    impinn_scene *s;
    int key_line[IMPINN__SCENE_NKEYS];
    int wrinkle_line[IMPINN_MAX_WRINKLES];
} impinn__scene_parser;

/* One line of n bytes (no newline). */
/* A line, step 1: copied into buf without its comment and surrounding blanks; *text is NULL
   for a blank or comment line. Too long a line or a NUL byte is an error. */
static impinn_result impinn__scene_clean(impinn__scene_where *at, const char *raw, size_t n,
                                         char *buf, char **text)
{
    char peek[64], *p, *hash, *end;
    *text = NULL;
    if (n > IMPINN__SCENE_LINE_MAX || memchr(raw, '\0', n)) {
        impinn__scene_peek_key(raw, n, peek, sizeof peek);
        at->key = peek;
        if (n > IMPINN__SCENE_LINE_MAX)
            return impinn__scene_fail(at, IMPINN_ERR_PARSE,
                                      "line is longer than %d characters (%lu)",
                                      IMPINN__SCENE_LINE_MAX, (unsigned long)n);
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "NUL byte in the text");
    }
    memcpy(buf, raw, n);
    buf[n] = '\0';
    hash = strchr(buf, '#');
    if (hash) *hash = '\0';
    for (p = buf; impinn__scene_space(*p); ++p) {}
    for (end = p + strlen(p); end > p && impinn__scene_space(end[-1]); --end) {}
    *end = '\0';
    if (*p) *text = p;
    return IMPINN_OK;
}

/* Step 2: "key = value" split at '='; the key must be known (a hint when only its case is
   wrong) and set once (wrinkle lines repeat). *val is the text after '='. */
static impinn_result impinn__scene_key_of(const impinn__scene_parser *ps,
                                          impinn__scene_where *at, char *text, int *ki,
                                          char **val)
{
    char peek[64], *key, *end, *eq = strchr(text, '=');
    int i;
    if (!eq) {
        impinn__scene_peek_key(text, strlen(text), peek, sizeof peek);
        at->key = peek;
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "missing '=' (expected 'key = value')");
    }
    *eq = '\0';
    key = text;
    for (end = eq; end > key && impinn__scene_space(end[-1]); --end) {}
    *end = '\0';
    if (*key == '\0') return impinn__scene_fail(at, IMPINN_ERR_PARSE, "missing key before '='");
    *ki = impinn__scene_key_index(key);
    if (*ki < 0) {
        at->key = key;
        for (i = 0; i < IMPINN__SCENE_NKEYS; ++i)
            if (impinn__scene_same_letters(impinn__scene_keys[i].name, key))
                return impinn__scene_fail(at, IMPINN_ERR_PARSE,
                                          "unknown key (did you mean '%s'? case matters)",
                                          impinn__scene_keys[i].name);
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "unknown key");
    }
    at->key = impinn__scene_keys[*ki].name;
    if (impinn__scene_keys[*ki].kind != IMPINN__SK_WRINKLE && ps->key_line[*ki])
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "duplicate key (first set on line %d)",
                                  ps->key_line[*ki]);
    *val = eq + 1;
    return IMPINN_OK;
}

/* Step 3: the value split on blanks into tok[0..4]; the count must be the key's. */
static impinn_result impinn__scene_tokens(impinn__scene_where *at, const impinn__scene_key *sk,
                                          char *val, char *tok[5])
{
    int ntok = 0, want;
    char *p;
    for (; impinn__scene_space(*val); ++val) {}
    if (*val == '\0') return impinn__scene_fail(at, IMPINN_ERR_PARSE, "empty value");
    for (p = val; *p;) { /* count every token, keep the first five */
        if (ntok < 5) tok[ntok] = p;
        ++ntok;
        while (*p && !impinn__scene_space(*p)) ++p;
        if (*p) *p++ = '\0';
        while (impinn__scene_space(*p)) ++p;
    }
    want = sk->kind == IMPINN__SK_WRINKLE ? 4 : sk->kind == IMPINN__SK_FREQ ? 2 : 1;
    if (ntok == want) return IMPINN_OK;
    if (sk->kind == IMPINN__SK_WRINKLE)
        return impinn__scene_fail(at, IMPINN_ERR_PARSE,
                                  "expected 4 values (A wu wv phase), got %d", ntok);
    if (sk->kind == IMPINN__SK_FREQ)
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "expected 2 integers (p q), got %d",
                                  ntok);
    return impinn__scene_fail(at, IMPINN_ERR_PARSE, "expected 1 value, got %d", ntok);
}

/* Step 4: the tokens parsed by the key's kind into the scene. */
static impinn_result impinn__scene_set(impinn__scene_parser *ps, impinn__scene_where *at,
                                       const impinn__scene_key *sk, char *tok[5])
{
    impinn_scene *s = ps->s;
    impinn_result r;
    int i;
    switch (sk->kind) {
    case IMPINN__SK_REAL: {
        double x = 0.0;
        if ((r = impinn__scene_number(at, tok[0], &x))) return r;
        memcpy(impinn__scene_field(s, sk->offset), &x, sizeof x);
        break;
    }
    case IMPINN__SK_INT: {
        int v = 0;
        if ((r = impinn__scene_integer(at, tok[0], &v))) return r;
        memcpy(impinn__scene_field(s, sk->offset), &v, sizeof v);
        break;
    }
    case IMPINN__SK_SEED: {
        uint64_t v = 0;
        if ((r = impinn__scene_seed(at, tok[0], &v))) return r;
        memcpy(impinn__scene_field(s, sk->offset), &v, sizeof v);
        break;
    }
    case IMPINN__SK_WRINKLE: {
        double x[4] = {0.0, 0.0, 0.0, 0.0};
        impinn_wrinkle *w;
        if (s->n_wrinkles >= IMPINN_MAX_WRINKLES)
            return impinn__scene_fail(at, IMPINN_ERR_RANGE,
                                      "too many wrinkle lines (at most %d)", IMPINN_MAX_WRINKLES);
        for (i = 0; i < 4; ++i)
            if ((r = impinn__scene_number(at, tok[i], &x[i]))) return r;
        ps->wrinkle_line[s->n_wrinkles] = at->line;
        w = &s->wrinkle[s->n_wrinkles++];
        w->amplitude = x[0];
        w->freq_u = x[1];
        w->freq_v = x[2];
        w->phase = x[3];
        break;
    }
    case IMPINN__SK_FREQ: {
        int p_ = 0, q_ = 0;
        if ((r = impinn__scene_integer(at, tok[0], &p_)) ||
            (r = impinn__scene_integer(at, tok[1], &q_)))
            return r;
        s->potential_p = p_;
        s->potential_q = q_;
        break;
    }
    default: /* IMPINN__SK_IC */
        if (strcmp(tok[0], "seeds") == 0) s->ic = IMPINN_IC_SEEDS;
        else if (strcmp(tok[0], "noise") == 0) s->ic = IMPINN_IC_NOISE;
        else
            return impinn__scene_fail(at, IMPINN_ERR_PARSE, "'%s' is not 'seeds' or 'noise'",
                                      tok[0]);
        break;
    }
    return IMPINN_OK;
}

/* One line of scene text: clean it, find its key, split its value, set the field. */
static impinn_result impinn__scene_line(impinn__scene_parser *ps, impinn__scene_where *at,
                                        const char *raw, size_t n)
{
    char buf[IMPINN__SCENE_LINE_MAX + 1], *text, *val = NULL;
    char *tok[5] = {NULL, NULL, NULL, NULL, NULL};
    int ki = -1;
    impinn_result r;
    at->key = NULL;
    if ((r = impinn__scene_clean(at, raw, n, buf, &text)) || !text) return r;
    if ((r = impinn__scene_key_of(ps, at, text, &ki, &val)) ||
        (r = impinn__scene_tokens(at, &impinn__scene_keys[ki], val, tok)) ||
        (r = impinn__scene_set(ps, at, &impinn__scene_keys[ki], tok)))
        return r;
    ps->key_line[ki] = at->line;
    return IMPINN_OK;
}

/* The key a message of impinn_scene_prepare names ("key 'Du': ..."), or -1. */
static int impinn__scene_message_key(const char *message)
{
    char name[32];
    const char *p = strstr(message, "key '"), *q;
    if (!p) return -1;
    p += 5;
    q = strchr(p, '\'');
    if (!q || (size_t)(q - p) >= sizeof name) return -1;
    memcpy(name, p, (size_t)(q - p));
    name[q - p] = '\0';
    return impinn__scene_key_index(name);
}

/* Range errors come from impinn_scene_prepare (one set of limits); this finds the line that
   set the key it names. Wrinkles: prepare checks them in order, so the first prefix of the
   wrinkle list that fails on 'wrinkle' ends at the bad one. */
static int impinn__scene_range_line(impinn__scene_parser *ps, int ki)
{
    impinn_scene *s = ps->s;
    impinn_error e;
    int i, keep = s->n_wrinkles, line = 0;
    if (impinn__scene_keys[ki].kind != IMPINN__SK_WRINKLE) return ps->key_line[ki];
    for (i = 0; i < keep && !line; ++i) {
        s->n_wrinkles = i + 1;
        if (impinn__scene_check(s, &e) != IMPINN_OK && impinn__scene_message_key(e.message) == ki)
            line = ps->wrinkle_line[i];
    }
    s->n_wrinkles = keep;
    return line;
}

/* Parses len bytes (a NUL among them is an error). keep_counters: keep scene->counters
   (impinn_scene_parse), or set it to NULL (impinn_scene_init_cloth: *scene may be garbage).
   draw = 0 checks the ranges but leaves the random draws of impinn_scene_prepare undone:
   only tests/fuzz/fuzz_scene_text.c does that, to fuzz the parser alone at full speed. */
static impinn_result impinn__scene_parse_n(impinn_scene *scene, const char *text, size_t len,
                                           const char *source, int keep_counters, int draw,
                                           impinn_error *err)
{
    impinn__scene_parser ps;
    impinn__scene_where at;
    impinn_error perr;
    impinn_result r = IMPINN_OK;
    size_t pos = 0;

    if (!source) source = "<string>";
    if (!scene || !text)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: impinn_scene_parse: %s is NULL",
                            source, scene ? "text" : "scene");
    memset(&ps, 0, sizeof ps);
    /* The scene is ~60 KB: too big for every caller's stack. */
    ps.s = IMPINN__CAST(impinn_scene *, impinn__alloc(sizeof *ps.s));
    if (!ps.s) return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", source);
    impinn_scene_init_flat(ps.s);
    at.source = source;
    at.line = 0;
    at.key = NULL;
    at.err = err;

    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0) pos = 3; /* UTF-8 byte order mark */
    while (pos < len && r == IMPINN_OK) {
        const char *line = text + pos;
        const char *nl = IMPINN__CAST(const char *, memchr(line, '\n', len - pos));
        size_t n = nl ? (size_t)(nl - line) : len - pos;
        pos += n + (nl ? 1 : 0);
        at.line++;
        r = impinn__scene_line(&ps, &at, line, n);
    }
    if (r == IMPINN_OK && (draw ? impinn_scene_prepare(ps.s, &perr)
                                : impinn__scene_check(ps.s, &perr)) != IMPINN_OK) {
        int ki = impinn__scene_message_key(perr.message);
        int line = ki >= 0 ? impinn__scene_range_line(&ps, ki) : 0;
        r = perr.code;
        if (line > 0)
            impinn__fail(err, r, "%s:%d: %s", source, line, perr.message);
        else
            impinn__fail(err, r, "%s: %s", source, perr.message);
    }
    if (r == IMPINN_OK) {
        impinn_counters *counters = keep_counters ? scene->counters : NULL;
        memcpy(scene, ps.s, sizeof *scene); /* memcpy: padding bytes too */
        scene->counters = counters;
        impinn__ok(err);
    }
    IMPINN_FREE(ps.s);
    return r;
}

IMPINN_DEF const char *impinn_scene_cloth_text(void) { return impinn__default_scene_text; }

IMPINN_DEF impinn_result impinn_scene_init_cloth(impinn_scene *scene, impinn_error *err)
{
    return impinn__scene_parse_n(scene, impinn__default_scene_text,
                                 sizeof impinn__default_scene_text - 1, "<default>", 0, 1, err);
}

IMPINN_DEF impinn_result impinn_scene_parse(impinn_scene *scene, const char *text,
                                            const char *source, impinn_error *err)
{
    return impinn__scene_parse_n(scene, text, text ? strlen(text) : 0, source, 1, 1, err);
}

IMPINN_DEF impinn_result impinn_scene_load(impinn_scene *scene, const char *path,
                                           impinn_error *err)
{
    unsigned char *buf;
    size_t len;
    impinn_result r;
    if (!scene || !path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_scene_load: %s is NULL",
                            scene ? "path" : "scene");
    r = impinn__read_file(path, IMPINN__SCENE_FILE_MAX, &buf, &len, err);
    if (r != IMPINN_OK) return r;
    r = impinn__scene_parse_n(scene, (const char *)buf, len, path, 1, 1, err);
    IMPINN_FREE(buf);
    return r;
}

/* snprintf into a fixed buffer that keeps counting past its end. */
IMPINN_DEF size_t impinn_scene_to_text(const impinn_scene *scene, char *buf, size_t cap)
{
    impinn__sink tb;
    const char *base = (const char *)scene;
    int i, j;
    impinn__sink_mem(&tb, buf, cap);
    if (!scene) return 0;
    impinn__sink_printf(&tb, "# impinn scene (every key; 17 significant digits)\n");
    for (i = 0; i < IMPINN__SCENE_NKEYS; ++i) {
        const impinn__scene_key *sk = &impinn__scene_keys[i];
        double x;
        int n;
        uint64_t seed;
        switch (sk->kind) {
        case IMPINN__SK_REAL:
            memcpy(&x, base + sk->offset, sizeof x);
            impinn__sink_printf(&tb, "%s = %.17g\n", sk->name, x);
            break;
        case IMPINN__SK_INT:
            memcpy(&n, base + sk->offset, sizeof n);
            impinn__sink_printf(&tb, "%s = %d\n", sk->name, n);
            break;
        case IMPINN__SK_SEED:
            memcpy(&seed, base + sk->offset, sizeof seed);
            impinn__sink_printf(&tb, "%s = %llu\n", sk->name, (unsigned long long)seed);
            break;
        case IMPINN__SK_WRINKLE:
            for (j = 0; j < scene->n_wrinkles && j < IMPINN_MAX_WRINKLES; ++j) {
                const impinn_wrinkle *w = &scene->wrinkle[j];
                impinn__sink_printf(&tb, "wrinkle = %.17g %.17g %.17g %.17g\n", w->amplitude,
                                    w->freq_u, w->freq_v, w->phase);
            }
            break;
        case IMPINN__SK_FREQ:
            impinn__sink_printf(&tb, "potential_freq = %d %d\n", scene->potential_p,
                                scene->potential_q);
            break;
        default:
            impinn__sink_printf(&tb, "ic = %s\n",
                                scene->ic == IMPINN_IC_NOISE ? "noise" : "seeds");
            break;
        }
    }
    return tb.len;
}

/* ------------------------------------------------------------------------------------------
   4. Geometry
   ------------------------------------------------------------------------------------------ */

/* --- vectorizable sin and cos ------------------------------------------------------------- */

/* sin x and cos x in double for |x| <= 1e6, to about 1 ulp of 1 (error <= 2.3e-16, tested):
   k = nearest integer to x / (pi/2) by the 1.5 * 2^52 rounding trick (its low bits are k mod 4),
   r = x - k pi/2 in two parts (Cody-Waite; pio2_1 has 33 bits, so k pio2_1 is exact for
   |k| < 2^20), then the fdlibm minimax polynomials on |r| <= pi/4,
     sin r = r + r^3 (S1 + z S2 + ... + z^5 S6),  cos r = 1 - z/2 + z^2 (C1 + ... + z^5 C6),
   z = r^2, and the quadrant k mod 4 swaps and negates them with bit masks (no branches, so
   the compiler vectorizes it). Larger or non-finite |x| go to libm (impinn__sincos_block). */
IMPINN__INLINE void impinn__sincos1(double x, double *s, double *c)
{
    const double M = 6755399441055744.0; /* 1.5 * 2^52 */
    double t = x * 6.36619772367581382433e-01 + M, k = t - M, z, sp, cp;
    double r = (x - k * 1.57079632673412561417e+00) - k * 6.07710050650619224932e-11;
    uint64_t tb, sb, cb, odd, sv, cv;
    z = r * r;
    sp = r + r * z * (-1.66666666666666324348e-01 +
                      z * (8.33333333332248946124e-03 +
                           z * (-1.98412698298579493134e-04 +
                                z * (2.75573137070700676789e-06 +
                                     z * (-2.50507602534068634195e-08 +
                                          z * 1.58969099521155010221e-10)))));
    cp = 1.0 - 0.5 * z +
         z * z * (4.16666666666666019037e-02 +
                  z * (-1.38888888888741095749e-03 +
                       z * (2.48015872894767294178e-05 +
                            z * (-2.75573143513906633035e-07 +
                                 z * (2.08757232129817482790e-09 +
                                      z * -1.13596475577881948265e-11)))));
    memcpy(&tb, &t, 8);
    memcpy(&sb, &sp, 8);
    memcpy(&cb, &cp, 8);
    odd = (uint64_t)0 - (tb & 1); /* k odd: sin x = +-cos r, cos x = -+sin r */
    sv = ((cb & odd) | (sb & ~odd)) ^ ((tb & 2) << 62);       /* k = 2, 3: sin x < 0 */
    cv = ((sb & odd) | (cb & ~odd)) ^ (((tb + 1) & 2) << 62); /* k = 1, 2: cos x < 0 */
    memcpy(s, &sv, 8);
    memcpy(c, &cv, 8);
}

/* s[j], c[j] = sin, cos of x[j] for j < len (len <= IMPINN__VB; a constant at hot call sites). */
IMPINN__INLINE void impinn__sincos_block(int len, const double *IMPINN__NOALIAS x,
                                         double *IMPINN__NOALIAS s, double *IMPINN__NOALIAS c)
{
    int j, bad = 0;
    for (j = 0; j < len; ++j) impinn__sincos1(x[j], &s[j], &c[j]); /* must vectorize */
    for (j = 0; j < len; ++j) bad |= !(fabs(x[j]) <= 1e6);
    if (bad)
        for (j = 0; j < len; ++j)
            if (!(fabs(x[j]) <= 1e6)) {
                s[j] = sin(x[j]);
                c[j] = cos(x[j]);
            }
}

/* The public-facing check of the kernel above (tests): sin and cos of x. */
IMPINN__PRIVATE void impinn__sincos(double x, double *s, double *c)
{
    impinn__sincos_block(1, &x, s, c);
}

/* --- height and feed kernels -------------------------------------------------------------- */

/* sin and cos of x[0..len): libm when libm = 1 (the public one-point functions, whose values
   predate the fast kernel), else impinn__sincos_block (the PINN's batches; within 2.3e-16).
   A constant at every call site, so the branch folds away. */
IMPINN__INLINE void impinn__sincos_n(int len, const double *IMPINN__NOALIAS x,
                                     double *IMPINN__NOALIAS s, double *IMPINN__NOALIAS c,
                                     int libm)
{
    int j;
    if (!libm) {
        impinn__sincos_block(len, x, s, c);
        return;
    }
    for (j = 0; j < len; ++j) {
        s[j] = sin(x[j]);
        c[j] = cos(x[j]);
    }
}

/* The height jets h[k][j] = (z, z_u, z_v, z_uu, z_uv, z_vv) at len <= VB points of a curved
   scene: wrinkles, then GRF modes, then sag, each summed in this order. The one place these
   formulas live: impinn_height is its one-point case (libm = 1) and the PINN's batches
   (impinn__geometry_block) the VB-point one. */
IMPINN__INLINE void impinn__height_block(int len, const impinn_scene *s,
                                         const double *IMPINN__NOALIAS u,
                                         const double *IMPINN__NOALIAS v,
                                         double h[6][IMPINN__VB], int libm)
{
    const double tp = 2.0 * IMPINN__PI, pi = IMPINN__PI;
    double x1[IMPINN__VB], x2[IMPINN__VB], s1[IMPINN__VB], c1[IMPINN__VB];
    double s2[IMPINN__VB], c2[IMPINN__VB];
    int j, k;
    for (k = 0; k < 6; ++k)
        for (j = 0; j < len; ++j) h[k][j] = 0.0;
    if (s->effects & IMPINN_EFFECT_WRINKLES) {
        for (k = 0; k < s->n_wrinkles; ++k) {
            const impinn_wrinkle *w = &s->wrinkle[k];
            const double a = tp * w->freq_u, b = tp * w->freq_v, A = w->amplitude;
            for (j = 0; j < len; ++j) {
                x1[j] = a * u[j] + w->phase;
                x2[j] = b * v[j];
            }
            impinn__sincos_n(len, x1, s1, c1, libm); /* su, cu */
            impinn__sincos_n(len, x2, s2, c2, libm); /* sv, cv */
            for (j = 0; j < len; ++j) {
                h[0][j] += A * s1[j] * c2[j];
                h[1][j] += A * a * c1[j] * c2[j];
                h[2][j] -= A * b * s1[j] * s2[j];
                h[3][j] -= A * a * a * s1[j] * c2[j];
                h[4][j] -= A * a * b * c1[j] * s2[j];
                h[5][j] -= A * b * b * s1[j] * c2[j];
            }
        }
    }
    if (s->effects & IMPINN_EFFECT_GRF) {
        const double cg = s->grf_sigma * sqrt(2.0 / s->grf_modes);
        for (k = 0; k < s->grf_modes; ++k) {
            const double ku = tp * s->grf_kx[k], kv = tp * s->grf_ky[k], th = s->grf_theta[k];
            for (j = 0; j < len; ++j) x1[j] = ku * u[j] + kv * v[j] + th;
            impinn__sincos_n(len, x1, s1, c1, libm);
            for (j = 0; j < len; ++j) {
                const double cs = cg * c1[j], sn = cg * s1[j];
                h[0][j] += cs;
                h[1][j] -= ku * sn;
                h[2][j] -= kv * sn;
                h[3][j] -= ku * ku * cs;
                h[4][j] -= ku * kv * cs;
                h[5][j] -= kv * kv * cs;
            }
        }
    }
    if (s->effects & IMPINN_EFFECT_SAG) {
        const double d = -s->sag;
        for (j = 0; j < len; ++j) {
            x1[j] = pi * u[j];
            x2[j] = pi * v[j];
        }
        impinn__sincos_n(len, x1, s1, c1, libm);
        impinn__sincos_n(len, x2, s2, c2, libm);
        for (j = 0; j < len; ++j) {
            h[0][j] += d * s1[j] * s2[j];
            h[1][j] += d * pi * c1[j] * s2[j];
            h[2][j] += d * pi * s1[j] * c2[j];
            h[3][j] -= d * pi * pi * s1[j] * s2[j];
            h[4][j] += d * pi * pi * c1[j] * c2[j];
            h[5][j] -= d * pi * pi * s1[j] * s2[j];
        }
    }
}

/* phi = cos(2 pi p u) sin(2 pi q v) at len <= VB points (libm as above). */
IMPINN__INLINE void impinn__potential_block(int len, const impinn_scene *s,
                                            const double *IMPINN__NOALIAS u,
                                            const double *IMPINN__NOALIAS v,
                                            double *IMPINN__NOALIAS phi, int libm)
{
    double x1[IMPINN__VB], x2[IMPINN__VB], s1[IMPINN__VB], c1[IMPINN__VB], s2[IMPINN__VB];
    double c2[IMPINN__VB];
    const double a = 2.0 * IMPINN__PI * s->potential_p, b = 2.0 * IMPINN__PI * s->potential_q;
    int j;
    for (j = 0; j < len; ++j) {
        x1[j] = a * u[j];
        x2[j] = b * v[j];
    }
    impinn__sincos_n(len, x1, s1, c1, libm);
    impinn__sincos_n(len, x2, s2, c2, libm);
    for (j = 0; j < len; ++j) phi[j] = c1[j] * s2[j];
}

/* F = F0 (1 + eps phi) at len <= VB points of a scene with the potential effect. */
IMPINN__INLINE void impinn__feed_block(int len, const impinn_scene *s,
                                       const double *IMPINN__NOALIAS u,
                                       const double *IMPINN__NOALIAS v,
                                       double *IMPINN__NOALIAS F, int libm)
{
    int j;
    impinn__potential_block(len, s, u, v, F, libm);
    for (j = 0; j < len; ++j) F[j] = s->F0 * (1.0 + s->potential_eps * F[j]);
}

IMPINN_DEF void impinn_height(const impinn_scene *s, double u, double v, double h[6])
{
    double hb[6][IMPINN__VB];
    int k;
    for (k = 0; k < 6; ++k) h[k] = 0.0;
    if (!(s->effects & IMPINN_EFFECT_CURVED)) return;
    if (s->counters) {
        impinn_counters *cn = s->counters;
        cn->geometry++;
        if (s->effects & IMPINN_EFFECT_WRINKLES) cn->wrinkles += (uint64_t)s->n_wrinkles;
        if (s->effects & IMPINN_EFFECT_GRF) cn->grf += (uint64_t)s->grf_modes;
        if (s->effects & IMPINN_EFFECT_SAG) cn->sag++;
    }
    impinn__height_block(1, s, &u, &v, hb, 1);
    for (k = 0; k < 6; ++k) h[k] = hb[k][0];
}

IMPINN_DEF double impinn_potential(const impinn_scene *s, double u, double v)
{
    double phi;
    if (s->counters) s->counters->potential++;
    impinn__potential_block(1, s, &u, &v, &phi, 1);
    return phi;
}

IMPINN_DEF double impinn_feed_rate(const impinn_scene *s, double u, double v)
{
    double F;
    if (!(s->effects & IMPINN_EFFECT_POTENTIAL)) return s->F0;
    if (s->counters) s->counters->potential++;
    impinn__feed_block(1, s, &u, &v, &F, 1);
    return F;
}

IMPINN_DEF void impinn_pde_rates(const impinn_scene *s, double u, double v, double U,
                                 double V, double lap_U, double lap_V, double *f_U, double *f_V)
{
    impinn__gs_rates(s->Du * lap_U, s->Dv * lap_V, U, V, impinn_feed_rate(s, u, v), s->k, f_U,
                     f_V);
}

IMPINN_DEF void impinn_geometry(const impinn_scene *s, double u, double v, impinn_geom *g)
{
    double h[6];
    impinn_height(s, u, v, h);
    impinn_geometry_from_height(h, g);
}

IMPINN_DEF void impinn_geometry_from_height(const double h[6], impinn_geom *g)
{
    double W2, iW2;
    g->z = h[0];
    g->zu = h[1];
    g->zv = h[2];
    g->zuu = h[3];
    g->zuv = h[4];
    g->zvv = h[5];
    W2 = 1.0 + h[1] * h[1] + h[2] * h[2];
    iW2 = 1.0 / W2;
    g->det_g = W2;
    g->sqrt_g = sqrt(W2);
    g->g11 = 1.0 + h[1] * h[1];
    g->g12 = h[1] * h[2];
    g->g22 = 1.0 + h[2] * h[2];
    /* g^-1 = adj(g) / W^2: products only, full precision at any slope (the equal form
       delta_ij - z_i z_j / W^2 cancels: at |z_u| = 1e8, 1 - z_u^2 / W^2 is 0). */
    g->gi11 = g->g22 * iW2;
    g->gi12 = -h[1] * h[2] * iW2;
    g->gi22 = g->g11 * iW2;
    g->lb_c = (g->gi11 * h[3] + 2.0 * g->gi12 * h[4] + g->gi22 * h[5]) * iW2;
    g->K = (h[3] * h[5] - h[4] * h[4]) * iW2 * iW2;
    g->H = (g->g22 * h[3] - 2.0 * h[1] * h[2] * h[4] + g->g11 * h[5]) / (2.0 * W2 * g->sqrt_g);
}

/* Streaming mean/variance (Welford) with min and max. */
typedef struct impinn__welford {
    double n, mean, m2, min, max;
} impinn__welford;

static void impinn__welford_add(impinn__welford *w, double x)
{
    double d;
    if (w->n == 0) w->min = w->max = x;
    if (x < w->min) w->min = x;
    if (x > w->max) w->max = x;
    w->n += 1.0;
    d = x - w->mean;
    w->mean += d / w->n;
    w->m2 += d * (x - w->mean);
}

static impinn_field_stats impinn__welford_stats(const impinn__welford *w)
{
    impinn_field_stats st;
    st.mean = w->mean;
    st.std = w->n > 0 ? sqrt(w->m2 / w->n) : 0.0;
    st.min = w->min;
    st.max = w->max;
    return st;
}

IMPINN_DEF impinn_result impinn_geometry_statistics(const impinn_scene *s, int n,
                                                    impinn_geometry_stats *out, impinn_error *err)
{
    impinn__welford wz, wk, wh, wd;
    double area = 0.0, hcell;
    int i, j;
    if (!s || !out)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_geometry_statistics: NULL argument");
    if (n < 2 || n > 100000)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_geometry_statistics: grid size n = %d (need 2..100000)", n);
    memset(&wz, 0, sizeof wz);
    wk = wh = wd = wz;
    hcell = 1.0 / n;
    for (j = 0; j < n; ++j) {
        for (i = 0; i < n; ++i) {
            impinn_geom g;
            impinn_geometry(s, (i + 0.5) * hcell, (j + 0.5) * hcell, &g);
            impinn__welford_add(&wz, g.z);
            impinn__welford_add(&wk, g.K);
            impinn__welford_add(&wh, g.H);
            impinn__welford_add(&wd, g.det_g);
            area += g.sqrt_g;
        }
    }
    out->z = impinn__welford_stats(&wz);
    out->K = impinn__welford_stats(&wk);
    out->H = impinn__welford_stats(&wh);
    out->det_g = impinn__welford_stats(&wd);
    out->area = area * hcell * hcell;
    out->n = n;
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   5. IM-PINN
   ------------------------------------------------------------------------------------------ */

/* Jet channels, as row blocks of every activation matrix: row c*n + i holds channel c of
   point i (n points in the chunk), c = 0 value, 1 d/du, 2 d/dv, 3 d/dt, 4 Delta_M. PDE sets
   carry all 5, boundary sets the first 3, initial sets the value. */

/* Points pass the network in chunks of at most this many points (a PDE set with mass or
   causal slices in chunks of whole slices). The activations of a chunk live in one workspace
   (8 MB at the paper size, whatever the batch) that stays in cache from the forward pass to
   the backward pass; layer products are (channels x chunk points) x width GEMMs. Results
   depend on the chunk size only through the order of sums (fixed: runs are reproducible). */
#ifndef IMPINN_PINN_CHUNK
#define IMPINN_PINN_CHUNK 256
#endif

/* Chunks are split into this many groups of about equal work, each accumulating its own
   gradient (summed in group order at the end), so results never depend on which thread ran
   which group, nor on the thread count. With OpenMP, up to min(threads, groups) threads run
   groups at once (dynamic schedule: a thread slowed by other load takes fewer groups). */
#ifndef IMPINN_PINN_GROUPS
#define IMPINN_PINN_GROUPS 8
#endif

/* Optional threads (compile with -fopenmp): groups of chunks run in parallel (above); loops
   over independent points (geometry, and inside a chunk when it runs alone) are split
   statically; sums over points stay serial. */
#ifdef _OPENMP
#include <omp.h>
#define IMPINN__PRAGMA(x) _Pragma(#x)
#define IMPINN__OMP_FOR(cond)                                                                  \
    IMPINN__PRAGMA(omp parallel for schedule(static) if ((cond) && !omp_in_parallel()))
#else
#define IMPINN__OMP_FOR(cond)
#endif
/* Elements (points x channels x columns) below which a loop is not worth a parallel region. */
#define IMPINN__OMP_MIN 32768

/* One batch of points with its per-point geometry and its outputs. */
typedef struct impinn__pointset {
    int cap, n, nch; /* capacity, points in use, channels */
    int curved;      /* per-point metric present (else the identity metric is implied) */
    double *u, *v, *tau;
    double *gi11, *gi12, *gi22; /* inverse metric */
    double *cu, *cv;            /* lb_c * z_u, lb_c * z_v: the first-order part of Delta_M */
    double *sqrt_g, *F;         /* area element, feed rate */
    double *a, *b;              /* boundary: conormal row (g^k1, g^k2); initial: U0, V0;
                                   PDE: a = slice mass means, b = r_V per point */
    double *res, *w;            /* PDE: r_U per point; causal weight per slice */
    impinn_real *Y, *Ybar;      /* softplus outputs (U, V) with their jets and their adjoints:
                                   row c n + i, 2 columns */
    double *sx;                 /* state inputs (march_state): [IMPINN__SX i + 5 sp + c] U_k
                                   (sp 0) and V_k (sp 1) in the network's channels c: value,
                                   d_u, d_v, d_s = 0, g^ij d_ij */
} impinn__pointset;
enum { IMPINN__SX = 2 * 5 }; /* state inputs a point: 2 species x 5 channels */

/* A marching window k: its span [e, e + D] (time units) and the residual scales sigma_U,k and
   sigma_V,k (per time unit) measured at its start. */
typedef struct impinn__span {
    double e, D, sigma[2];
} impinn__span;

/* The activations of one chunk: rows = channels x points, at most 5 x p->chunk. */
typedef struct impinn__work {
    impinn_real *X;           /* Fourier features, rows x 2m */
    impinn_real **Z, **H;     /* per hidden layer: pre- and post-activation, rows x width */
    impinn_real *Zo, *Yo;     /* head: pre-activation and softplus output, rows x 2 */
    impinn_real *Zbar, *Hbar; /* backward scratch, rows x max(width, 2) */
    impinn_pinn_timings t;    /* time spent with this workspace (one thread at a time) */
} impinn__work;

/* One chunk of an evaluation: points [i0, i1) of a set (IMPINN__SET_*), holding the PDE time
   slices [s0, s1) when the PDE set is sliced. */
typedef struct impinn__task {
    int kind, i0, i1, s0, s1;
} impinn__task;
enum { IMPINN__SET_PDE = 0, IMPINN__SET_BC = 1, IMPINN__SET_IC = 2, IMPINN__SET_DATA = 3 };

/* Doubles the allreduce hook sums after the gradient: total, pde, pde_weighted, bc, ic, mass
   and a 1 per rank (impinn__allreduce). */
enum { IMPINN__REDUCE_TERMS = 7 };
/* With learned coefficients (cfg.learn) the hook also sums their gradients and the data term. */
enum { IMPINN__REDUCE_COEF = IMPINN_COEF_COUNT + 1 };

struct impinn_pinn {
    impinn_scene scene;
    impinn_pinn_config cfg;
    size_t n_params;
    size_t *offset;     /* start of layer l's W in params; b follows W */
    double *B;          /* Fourier matrix m x 3 (as drawn, N(0, sigma^2)) */
    double *Bf;         /* derived, 6 rows of m: 2 pi B_j1, 2 pi B_j2, 2 pi B_j3 (bu, bv, bt),
                           bu^2, 2 bu bv, bv^2 (the metric form of feature j) */
    impinn_real *params, *grad, *adam_m; /* adam_m: Adam's first moment m */
    impinn_real *adam_sqrt_v; /* sqrt of Adam's second moment v (v overflows float) */
    impinn_real *soap;        /* soap_every > 0: per weight matrix l (out o x in i) its
                                 factors L (o x o), R (i x i), then bases QL, QR; soap_n reals */
    impinn_real *soap_tmp;    /* 4 x soap_big reals of scratch: T, G, G', m' */
    double *soap_orth;        /* soap_big doubles: one basis while it is orthonormalised */
    size_t soap_n, soap_big;
    impinn_real *snap_params, *snap_m, *snap_sqrt_v; /* last good state (divergence guard) */
    int64_t snap_iteration, snap_win_iter;
    int64_t iteration;
    double lr_scale; /* halved on every rollback */
    double decay_stretch; /* x of the schedule (>= 1): set by impinn_pinn_march, else 1 */
    double pseudo_inv; /* 1 / pseudo_tau while impinn_pinn_step takes its gradient, else 0 */
    int consecutive_rollbacks;
    /* progress lines (log_every > 0): the target of the running impinn_pinn_train (0: none),
       the iteration and time of the last line (the rate is measured between lines) */
    int64_t log_target, log_it0;
    double log_t0;
    int64_t test_nan_at; /* test hook (tests set it; no public way): poison the gradient
                            once at this iteration; -1 = never */
    int nan_injected; /* the test hook fires once */
    impinn_rng rng;
    impinn__pointset pde, bc, ic, inf;
    int chunk;                /* points per chunk (capacity of a workspace) */
    int nwork;                /* workspaces: one per thread that may run chunks at once */
    impinn__work *work;
    impinn_real *ggrad;       /* IMPINN_PINN_GROUPS gradients, n_params each */
    impinn__task *tasks;      /* the chunks of one evaluation, and their loss sums */
    double *task_sum;
    int max_tasks;
    int *perm;                /* sampler scratch */
    int rank;                 /* data parallelism: this replica's rank, hook, reduce buffer */
    impinn_allreduce_fn allreduce;
    void *allreduce_user;
    double *reduce_buf;       /* n_params + IMPINN__REDUCE_TERMS */
    impinn_result comm_status; /* of the last evaluation's allreduce, with its message */
    char comm_message[160];
    impinn_pinn_timings timing;
    /* time-marching (cfg.march): window k = win, its iterations, the frozen windows */
    int win, nwin;            /* current window, windows covering [0, T] */
    int64_t win_iter;
    impinn__span *wins;     /* [nwin]: each window's span and residual scales */
    impinn_real *wstore;      /* [nwin * n_params]: each window's weights (filled when done) */
    impinn__pointset pool, bpool; /* fixed PDE and boundary pools with their geometry */
    double *base, *bbase;     /* U_k jets at the pools (impinn__pool_chain): [8][pool] U, U_u,
                                 U_v, lap U, then V; [6][bpool] U, U_u, U_v, V, V_u, V_v */
    int pool_stale;           /* loaded with stored scales: base and bbase still hold U_0 until
                                 impinn__pool_ready replays the frozen windows over them */
    int *pidx, *bidx;         /* pool index of each PDE and boundary batch point */
    double *pcdf, *psw;       /* march_focus > 0: the pool's sampling CDF in window k and the
                                 square roots of the importance weights (impinn__march_scales) */
    double *pscr;             /* predict: [chunk * 9] the chain of U_k jets (8 a point) and
                                 each point's local time */
    int *pwin;                /* predict: [chunk] window of each point */
    double gn_w[4];           /* grad-norm weights: pde U, pde V, bc, ic */
    int term_mask;            /* terms whose adjoints are set (bits as gn_w); -1: all */
    /* inverse problems (cfg.learn, section 7): coordinates x = log c (eps: x = c), Adam's
       moments, the gradient dL/dx of the last evaluation, the divergence guard's copies */
    double coef_x[IMPINN_COEF_COUNT], coef_m[IMPINN_COEF_COUNT], coef_v[IMPINN_COEF_COUNT];
    double coef_g[IMPINN_COEF_COUNT], snap_coef[3][IMPINN_COEF_COUNT];
    int64_t coef_steps, snap_coef_steps;
    double *coef_at;          /* [(nwin + 1) * COUNT]: the coefficients at each window's start */
    double *pphi;             /* [pool]: phi at the pool points, F = F0 (1 + eps phi) */
    double *cgrad;            /* [COUNT * n_pde]: dL/dc of each PDE point (summed in order) */
    impinn_observation *obs;  /* the attached observations (a copy), sorted by time */
    size_t n_obs;
    int obs_U;
    uint32_t obs_crc;         /* CRC-32 of their bytes (0: none attached yet) */
    impinn__pointset dat;     /* the current window's observations: local time in tau, the
                                 observed U (NaN: not observed) in a, V in b */
    double *dbase;            /* [2 * dat.cap]: U_k and V_k at them (a chain of values) */
    int data_chunks;          /* chunks of dat counted in max_tasks */
};

/* The numeric fields of impinn_pinn_config, one line each, in the order their ranges are
   checked: X(kind, field, default, paper, lo, hi, slot, since), the shape of the scene's and
   the SFEM's tables (kind, field, default, range, then the table's own columns). kind I (int),
   D (double) or E (enum: range checked, not settable by name); default the value of
   impinn_pinn_config_init (the recipe), paper that of impinn_pinn_config_init_paper; [lo, hi]
   the allowed range (a bound may name another field through c); slot the field's place
   among the int32 (I, E) or float64 (D) records of a checkpoint, present in files of version
   >= since. This one list makes the defaults, impinn__check_config, impinn_pinn_config_set's
   names and the checkpoint's order and size. A new field is one line: the next free slot of
   its kind, since = the new IMPINN__CKPT_VERSION (older files then keep the paper value). */
#define IMPINN__PINN_FIELDS(X) \
    X(I, fourier_m, 128, 128, 1, 4096, 0, 1) \
    /* sigma: measured 12 -> 8 -> 6 -> 5 -> 4 -> 3 each better (bench/README) */ \
    X(D, fourier_sigma, 3.0, 10.0, 0, 1e4, 0, 1) \
    X(I, depth, 3, 4, 1, 64, 1, 1) \
    X(I, width, 64, 128, 1, 4096, 2, 1) \
    /* n_pde: measured at equal wall time 2048 -> 1024 -> 512 each better, 256 worse */ \
    X(I, n_pde, 512, 8192, 1, 4194304, 3, 1) \
    X(I, n_bc, 128, 2048, 0, 4194304, 4, 1) \
    X(I, n_ic, 0, 2048, 0, 4194304, 5, 1) \
    X(I, mass_slices, 16, 32, 1, c->n_pde, 6, 1) \
    X(E, sampler, IMPINN_SAMPLER_STRATIFIED, IMPINN_SAMPLER_STRATIFIED, 0, 1, 7, 1) \
    X(D, w_pde, 1.0, 1.0, 0, 1e12, 1, 1) \
    X(D, w_bc, 1.0, 1.0, 0, 1e12, 2, 1) \
    X(D, w_ic, 1.0, 1.0, 0, 1e12, 3, 1) \
    X(D, lr, 3e-3, 1e-3, 1e-12, 10, 4, 1) \
    X(D, beta1, 0.9, 0.9, 0, 0.999999, 5, 1) \
    X(D, beta2, 0.999, 0.999, 0, 0.99999999, 6, 1) \
    X(D, adam_eps, 1e-8, 1e-8, 1e-30, 1, 7, 1) \
    /* warm-up per window: a warm start hit by the full rate forgets itself */ \
    X(I, warmup_iters, 200, 0, 0, 1e9, 8, 1) \
    /* per window: lr 3e-3 * min(1, (it + 1) / 200) * 0.5^(it / 500) */ \
    X(D, decay_rate, 0.5, 1.0, 1e-6, 1, 8, 1) \
    X(I, decay_steps, 500, 1000, 1, 1e9, 9, 1) \
    X(D, clip_norm, 0.0, 0.0, 0, 1e12, 9, 1) \
    X(I, log_every, 0, 0, 0, 1e9, 10, 1) \
    X(I, max_rollbacks, 5, 5, 0, 1000, 11, 1) \
    X(I, max_total_rollbacks, 20, 20, 0, 1000, 14, 2) \
    X(D, t_start, 0.0, 0.0, 0, 1e9, 10, 1) \
    X(D, t_end, 0.0, 0.0, 0, 1e9, 11, 1) \
    X(D, causal_eps, 0.0, 0.0, 0, 1e12, 12, 1) \
    X(I, sample_blocks, 1, 1, 1, c->n_pde, 12, 2) \
    X(I, data_ranks, 1, 1, 1, 1048576, 13, 2) \
    X(I, march, 1, 0, 0, 1, 15, 3) \
    X(D, march_first, 2.0, 2.0, 1e-9, 1e9, 13, 3) \
    X(D, march_growth, 1.5, 1.5, 1, 100, 14, 3) \
    X(D, march_max, 10.0, 10.0, 1e-9, 1e9, 15, 3) \
    X(I, march_iters, 1000, 1000, 0, 1e9, 16, 3) \
    X(I, hard_ic, 1, 1, 0, 1, 17, 3) \
    /* pool: at the 30-minute runs' work (3000 iterations a window to t = 500) V's error at
       t = 500 0.30 (16384) -> 0.20 (65536) -> 0.16 (262144); a small pool is overfitted, the
       state rough between its points (bench/README "The collocation pool") */ \
    X(I, march_pool, 262144, 262144, 16, 4194304, 18, 3) \
    X(D, fourier_sigma_t, 1.0, 0.0, 0, 1e4, 16, 3) \
    /* grad-norm weights: measured to cost accuracy here (bench/README) */ \
    X(I, gradnorm_every, 0, 0, 0, 1e9, 19, 3) \
    X(D, gradnorm_momentum, 0.9, 0.9, 0, 0.999999, 17, 3) \
    /* front sampling: at equal work to t = 300 V 0.50 -> 0.40 with state inputs, but in the
       30-minute runs the same from t = 500 on (to 2000) and worse at t = 500 (0.46 against
       0.37, to 500), so off by default (bench/README "Front sampling ... at 30 minutes") */ \
    X(D, march_focus, 0.0, 0.0, 0, 0.99, 18, 4) \
    X(I, learn, 0, 0, 0, IMPINN_LEARN_ALL, 20, 5) \
    X(D, w_data, 1.0, 1.0, 0, 1e12, 19, 5) \
    X(D, coef_lr, 1e-3, 1e-3, 0, 1, 20, 5) \
    /* state inputs: at equal work to t = 300 V 0.675 -> 0.50 (scale 16; 0.51-0.55 at 4-25,
       0.75 at 60), but in the 30-minute runs no better from t = 500 on (to 2000) and a little
       worse at t = 500 (to 500), so off by default (bench/README "State inputs") */ \
    X(I, march_state, 0, 0, 0, 1, 21, 6) \
    X(D, state_scale, 16.0, 16.0, 0, 1e3, 21, 6) \
    /* SOAP: at equal work V's error at t = 300 0.64 -> 0.32 (flat square, Adam -> SOAP), and
       in the 30-minute t <= 500 command 0.40 -> 0.30 at t = 500 (bench/README "SOAP") */ \
    X(I, soap_every, 10, 0, 0, 1e9, 22, 7) \
    X(D, soap_beta, 0.95, 0.95, 0, 0.999999, 22, 7) \
    /* pseudo-time term: at equal work V's error at t = 300 0.32 -> 0.19 (flat, SOAP; tau
       0.03 0.35, 0.1 0.23, 0.3 0.19, 1 0.20) and 0.43 -> 0.29 on the cloth */ \
    X(D, pseudo_tau, 0.3, 0.0, 0, 1e6, 23, 8) \
    /* decay over the window's budget: at 11,000 iterations a window V's error at t = 25 /
       100 / 250 0.036 / 0.076 / 0.118 (decay_steps 500) -> 0.029 / 0.070 / 0.113 (2000, about
       decay_budget 3000's stretch), but in the 30-minute t <= 500 command with 3000 V at
       t = 500 0.146 -> 0.154, so off by default (bench/README "The learning rate over a
       window's budget") */ \
    X(I, decay_budget, 0, 0, 0, 1e9, 23, 10) \
    /* Neumann relaxation and its start: off until every command is measured with them (the
       measurements: the config's comments) */ \
    X(D, neumann_relax, 0.0, 0.0, 0, 1e9, 24, 11) \
    X(D, neumann_relax_from, 0.0, 0.0, 0, 1e9, 25, 12)

/* Record counts of the table's kinds: int32 records (I and E) and float64 records. */
#define IMPINN__COUNT_I(f) +1
#define IMPINN__COUNT_E(f) +1
#define IMPINN__COUNT_D(f)
#define IMPINN__COUNT_INT(kind, f, def, paper, lo, hi, slot, since) IMPINN__COUNT_##kind(f)
#define IMPINN__COUNT_REAL(kind, f, def, paper, lo, hi, slot, since) IMPINN__COUNT_##kind##R(f)
#define IMPINN__COUNT_IR(f)
#define IMPINN__COUNT_ER(f)
#define IMPINN__COUNT_DR(f) +1
enum {
    IMPINN__PINN_INTS = 0 IMPINN__PINN_FIELDS(IMPINN__COUNT_INT),
    IMPINN__PINN_REALS = 0 IMPINN__PINN_FIELDS(IMPINN__COUNT_REAL)
};

/* The table's default column (recipe != 0) or its paper column into a zeroed *c. */
static void impinn__pinn_config_fill(impinn_pinn_config *c, int recipe)
{
    memset(c, 0, sizeof *c); /* ic_fn, ic_user, log_fn, log_user: NULL */
#define IMPINN__FILL(kind, f, def, paper, lo, hi, slot, since) c->f = recipe ? def : paper;
    IMPINN__PINN_FIELDS(IMPINN__FILL)
#undef IMPINN__FILL
    c->seed = 1;
}

IMPINN_DEF void impinn_pinn_config_init_paper(impinn_pinn_config *c)
{
    impinn__pinn_config_fill(c, 0);
}

IMPINN_DEF void impinn_pinn_config_init(impinn_pinn_config *c)
{
    impinn__pinn_config_fill(c, 1);
}

IMPINN_DEF impinn_result impinn_pinn_config_set(impinn_pinn_config *c, const char *name,
                                                double value, impinn_error *err)
{
#define IMPINN__SET_I(f) {#f, NULL, &c->f},
#define IMPINN__SET_D(f) {#f, &c->f, NULL},
#define IMPINN__SET_E(f)
#define IMPINN__SET(kind, f, def, paper, lo, hi, slot, since) IMPINN__SET_##kind(f)
    const struct { const char *name; double *d; int *i; } fields[] = {
        IMPINN__PINN_FIELDS(IMPINN__SET)};
#undef IMPINN__SET
#undef IMPINN__SET_I
#undef IMPINN__SET_D
#undef IMPINN__SET_E
    size_t k;
    if (!c || !name)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_config_set: NULL argument");
    for (k = 0; k < sizeof fields / sizeof fields[0]; ++k) {
        if (strcmp(fields[k].name, name) != 0) continue;
        if (!impinn__finite(value) ||
            (fields[k].i && (value <= -2147483649.0 || value >= 2147483648.0)))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "pinn.%s: %g is not a valid value", name, value);
        if (fields[k].i) *fields[k].i = (int)value;
        else *fields[k].d = value;
        impinn__ok(err);
        return IMPINN_OK;
    }
    return impinn__fail(err, IMPINN_ERR_ARGUMENT, "pinn.%s: no such numeric field", name);
}

/* Whether the first layer reads U_k and V_k (march_state; only marching has a U_k). */
static int impinn__state_on(const impinn_pinn_config *c) { return c->march && c->march_state; }

/* Columns of the first layer's input: 2m Fourier features, then U_k and V_k when on. */
static size_t impinn__in0(const impinn_pinn_config *c)
{
    return 2 * (size_t)c->fourier_m + (impinn__state_on(c) ? 2 : 0);
}

/* Weight matrix l's shape: out o x in i (l = depth is the head). */
static void impinn__layer_shape(const impinn_pinn_config *c, int l, int *o, int *i)
{
    *o = l == c->depth ? 2 : c->width;
    *i = l == 0 ? (int)impinn__in0(c) : c->width;
}

/* SOAP's state size, 2 (o^2 + i^2) reals per weight matrix (0 with soap_every = 0), and in
   *big the largest max(o, i)^2, the size of one scratch matrix. */
static size_t impinn__soap_count(const impinn_pinn_config *c, size_t *big)
{
    size_t n = 0;
    int l, o, i;
    *big = 0;
    if (c->soap_every <= 0) return 0;
    for (l = 0; l <= c->depth; ++l) {
        size_t m;
        impinn__layer_shape(c, l, &o, &i);
        n += 2 * ((size_t)o * o + (size_t)i * i);
        m = (size_t)(o > i ? o : i);
        if (m * m > *big) *big = m * m;
    }
    return n;
}

IMPINN_DEF size_t impinn_pinn_param_count(const impinn_pinn_config *c)
{
    size_t m2 = impinn__in0(c), w = (size_t)c->width;
    return m2 * w + w + (size_t)(c->depth - 1) * (w * w + w) + 2 * w + 2;
}

static impinn_result impinn__check_config(const impinn_pinn_config *c, impinn_error *err)
{
    impinn_result r;
#define IMPINN__RULE(kind, field, def, paper, lo, hi, slot, since)                     \
    if ((r = impinn__check_range(err, "pinn." #field, (double)c->field, lo, hi,                \
                                 #lo " <= " #field " <= " #hi)) != IMPINN_OK)                 \
        return r;
    IMPINN__PINN_FIELDS(IMPINN__RULE)
#undef IMPINN__RULE
    if (c->march && c->march_max < c->march_first)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "pinn.march_max: %g is shorter than march_first = %g",
                            c->march_max, c->march_first);
    if (c->learn && !c->march)
        return impinn__fail(err, IMPINN_ERR_RANGE, "pinn.learn: learned coefficients need the "
                            "marching recipe (march = 1)");
    {   /* every sample block holds the same number of points */
        const int count[3] = {c->n_pde, c->n_bc, c->n_ic};
        const char *name[3] = {"n_pde", "n_bc", "n_ic"};
        int k;
        for (k = 0; k < 3; ++k)
            if (count[k] % c->sample_blocks)
                return impinn__fail(err, IMPINN_ERR_RANGE,
                                    "pinn.%s: %d is not a multiple of sample_blocks = %d",
                                    name[k], count[k], c->sample_blocks);
    }
    return IMPINN_OK;
}

static void impinn__pointset_free(impinn__pointset *ps)
{
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i) {
        IMPINN_FREE(*d[i]);
        *d[i] = NULL;
    }
    IMPINN_FREE(ps->Y);
    IMPINN_FREE(ps->Ybar);
    IMPINN_FREE(ps->sx);
    memset(ps, 0, sizeof *ps);
}

static int impinn__pointset_alloc(impinn__pointset *ps, int cap, int nch)
{
    size_t rows = (size_t)cap * (size_t)nch;
    int ok = 1;
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    memset(ps, 0, sizeof *ps);
    ps->cap = cap;
    ps->nch = nch;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i)
        ok &= (*d[i] = IMPINN__CAST(double *, impinn__calloc((size_t)cap, sizeof(double)))) != 0;
    ok &= (ps->Y = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (ps->Ybar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    return ok;
}

/* The state inputs of a set (march_state): IMPINN__SX doubles a point. */
static int impinn__pointset_state_alloc(impinn__pointset *ps)
{
    ps->sx = IMPINN__CAST(double *, impinn__calloc((size_t)ps->cap * IMPINN__SX, sizeof(double)));
    return ps->sx != NULL;
}

static void impinn__work_free(impinn__work *w, int depth)
{
    int l;
    if (w->Z)
        for (l = 0; l < depth; ++l) IMPINN_FREE(w->Z[l]);
    if (w->H)
        for (l = 0; l < depth; ++l) IMPINN_FREE(w->H[l]);
    IMPINN_FREE(w->Z);
    IMPINN_FREE(w->H);
    IMPINN_FREE(w->X);
    IMPINN_FREE(w->Zo);
    IMPINN_FREE(w->Yo);
    IMPINN_FREE(w->Zbar);
    IMPINN_FREE(w->Hbar);
    memset(w, 0, sizeof *w);
}

/* Workspace for chunks of `rows` rows (5 channels x chunk points). */
static int impinn__work_alloc(impinn__work *w, size_t rows, const impinn_pinn_config *c)
{
    size_t wd = (size_t)c->width, m2 = impinn__in0(c), cols = wd > 2 ? wd : 2;
    int l, ok = 1;
    memset(w, 0, sizeof *w);
    w->Z = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth, sizeof(void *)));
    w->H = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth, sizeof(void *)));
    if (!w->Z || !w->H) return 0;
    for (l = 0; l < c->depth; ++l) {
        ok &= (w->Z[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * wd, sizeof(impinn_real)))) != 0;
        ok &= (w->H[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * wd, sizeof(impinn_real)))) != 0;
    }
    ok &= (w->X = IMPINN__CAST(impinn_real *, impinn__calloc(rows * m2, sizeof(impinn_real)))) != 0;
    ok &= (w->Zo = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (w->Yo = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (w->Zbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)))) != 0;
    ok &= (w->Hbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)))) != 0;
    return ok;
}

static int impinn__mass_on(const impinn_pinn *p)
{
    return (p->scene.effects & IMPINN_EFFECT_MASS) != 0;
}

/* PDE points come in S time slices when a slice-wise term (mass, causality) needs them. */
static int impinn__sliced(const impinn_pinn *p)
{
    return impinn__mass_on(p) || p->cfg.causal_eps > 0.0;
}

IMPINN_DEF void impinn_pinn_destroy(impinn_pinn *p)
{
    if (!p) return;
    impinn__pointset_free(&p->pde);
    impinn__pointset_free(&p->bc);
    impinn__pointset_free(&p->ic);
    impinn__pointset_free(&p->inf);
    if (p->work) {
        int k;
        for (k = 0; k < p->nwork; ++k) impinn__work_free(&p->work[k], p->cfg.depth);
    }
    IMPINN_FREE(p->work);
    IMPINN_FREE(p->ggrad);
    IMPINN_FREE(p->tasks);
    IMPINN_FREE(p->task_sum);
    IMPINN_FREE(p->offset);
    IMPINN_FREE(p->B);
    IMPINN_FREE(p->Bf);
    IMPINN_FREE(p->params);
    IMPINN_FREE(p->grad);
    IMPINN_FREE(p->adam_m);
    IMPINN_FREE(p->adam_sqrt_v);
    IMPINN_FREE(p->snap_params);
    IMPINN_FREE(p->snap_m);
    IMPINN_FREE(p->snap_sqrt_v);
    IMPINN_FREE(p->soap);
    IMPINN_FREE(p->soap_tmp);
    IMPINN_FREE(p->soap_orth);
    IMPINN_FREE(p->perm);
    IMPINN_FREE(p->reduce_buf);
    impinn__pointset_free(&p->pool);
    impinn__pointset_free(&p->bpool);
    IMPINN_FREE(p->base);
    IMPINN_FREE(p->bbase);
    IMPINN_FREE(p->pidx);
    IMPINN_FREE(p->pcdf);
    IMPINN_FREE(p->psw);
    IMPINN_FREE(p->bidx);
    IMPINN_FREE(p->wins);
    IMPINN_FREE(p->wstore);
    IMPINN_FREE(p->pscr);
    IMPINN_FREE(p->pwin);
    IMPINN_FREE(p->coef_at);
    IMPINN_FREE(p->pphi);
    IMPINN_FREE(p->cgrad);
    IMPINN_FREE(p->obs);
    impinn__pointset_free(&p->dat);
    IMPINN_FREE(p->dbase);
    IMPINN_FREE(p);
}

/* The feature rows derived from B (after drawing or loading it). */
static void impinn__fourier_derive(impinn_pinn *p)
{
    const int m = p->cfg.fourier_m;
    double *bu = p->Bf, *bv = bu + m, *bt = bv + m, *quu = bt + m, *quv = quu + m;
    double *qvv = quv + m;
    int j;
    for (j = 0; j < m; ++j) {
        bu[j] = 2.0 * IMPINN__PI * p->B[3 * j];
        bv[j] = 2.0 * IMPINN__PI * p->B[3 * j + 1];
        bt[j] = 2.0 * IMPINN__PI * p->B[3 * j + 2];
        quu[j] = bu[j] * bu[j];
        quv[j] = 2.0 * bu[j] * bv[j];
        qvv[j] = bv[j] * bv[j];
    }
}

static impinn_result impinn__march_init(impinn_pinn *p, impinn_error *err);
static void impinn__soap_reset(impinn_pinn *p);

IMPINN_DEF impinn_result impinn_pinn_create(impinn_pinn **out, const impinn_scene *scene,
                                            const impinn_pinn_config *config, impinn_error *err)
{
    impinn_pinn *p;
    impinn_result r;
    const impinn_pinn_config *c = config;
    size_t P, i, off;
    int l, ok = 1, maxn, chunk, slice, k;
    if (out) *out = NULL;
    if (!out || !scene || !config)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_create: NULL argument");
    if ((r = impinn__check_config(config, err)) != IMPINN_OK) return r;
    p = IMPINN__CAST(impinn_pinn *, impinn__calloc(1, sizeof *p));
    if (!p) return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pinn_create: out of memory");
    p->scene = *scene;
    p->scene.counters = scene->counters;
    if ((r = impinn_scene_prepare(&p->scene, err)) != IMPINN_OK) {
        IMPINN_FREE(p);
        return r;
    }
    p->cfg = *config;
    if (impinn__sliced(p) && c->mass_slices % c->sample_blocks) { /* whole slices per block */
        IMPINN_FREE(p);
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "pinn.mass_slices: %d is not a multiple of sample_blocks = %d",
                            c->mass_slices, c->sample_blocks);
    }
    P = impinn_pinn_param_count(c);
    p->n_params = P;
    p->offset = IMPINN__CAST(size_t *, impinn__calloc((size_t)c->depth + 1, sizeof(size_t)));
    p->B = IMPINN__CAST(double *, impinn__calloc((size_t)c->fourier_m * 3, sizeof(double)));
    p->Bf = IMPINN__CAST(double *, impinn__calloc((size_t)c->fourier_m * 6, sizeof(double)));
    p->params = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->grad = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->adam_m = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->adam_sqrt_v = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_params = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_m = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_sqrt_v = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->soap_n = impinn__soap_count(c, &p->soap_big);
    if (p->soap_n) {
        p->soap = IMPINN__CAST(impinn_real *, impinn__calloc(p->soap_n, sizeof(impinn_real)));
        p->soap_tmp =
            IMPINN__CAST(impinn_real *, impinn__calloc(4 * p->soap_big, sizeof(impinn_real)));
        p->soap_orth = IMPINN__CAST(double *, impinn__calloc(p->soap_big, sizeof(double)));
    }
    maxn = c->n_pde;
    if (c->n_bc > maxn) maxn = c->n_bc;
    if (c->n_ic > maxn) maxn = c->n_ic;
    p->perm = IMPINN__CAST(int *, impinn__calloc((size_t)maxn * 3, sizeof(int)));
    /* Chunk capacity: IMPINN_PINN_CHUNK points (fewer when every set is smaller), and at
       least the largest PDE time slice, ceil(n_pde / S), since slices are never split. */
    chunk = IMPINN_PINN_CHUNK > 0 ? IMPINN_PINN_CHUNK : 1;
    if (chunk > maxn) chunk = maxn;
    slice = (c->n_pde + c->mass_slices - 1) / c->mass_slices;
    if (slice > chunk) chunk = slice;
    p->chunk = chunk;
#ifdef _OPENMP
    p->nwork = omp_get_max_threads();
#else
    p->nwork = 1;
#endif
    if (p->nwork > IMPINN_PINN_GROUPS) p->nwork = IMPINN_PINN_GROUPS;
    if (p->nwork < 1) p->nwork = 1;
    /* chunks: at most S sliced PDE chunks or ceil(n / chunk) per set */
    p->max_tasks = c->mass_slices + (c->n_pde + chunk - 1) / chunk + (c->n_bc + chunk - 1) / chunk +
                   (c->n_ic + chunk - 1) / chunk + 3;
    p->work = IMPINN__CAST(impinn__work *, impinn__calloc((size_t)p->nwork, sizeof(impinn__work)));
    p->ggrad = IMPINN__CAST(impinn_real *, impinn__calloc(P * IMPINN_PINN_GROUPS, sizeof(impinn_real)));
    p->tasks = IMPINN__CAST(impinn__task *,
                            impinn__calloc((size_t)p->max_tasks, sizeof(impinn__task)));
    p->task_sum = IMPINN__CAST(double *, impinn__calloc((size_t)p->max_tasks, sizeof(double)));
    p->reduce_buf = IMPINN__CAST(
        double *, impinn__calloc(P + IMPINN__REDUCE_TERMS + IMPINN__REDUCE_COEF, sizeof(double)));
    ok = p->offset && p->B && p->Bf && p->params && p->grad && p->adam_m && p->adam_sqrt_v &&
         p->snap_params && p->snap_m && p->snap_sqrt_v && p->perm && p->work && p->ggrad &&
         p->tasks && p->task_sum && p->reduce_buf &&
         (!p->soap_n || (p->soap && p->soap_tmp && p->soap_orth));
    ok = ok && impinn__pointset_alloc(&p->pde, c->n_pde, 5);
    ok = ok && impinn__pointset_alloc(&p->bc, c->n_bc > 0 ? c->n_bc : 1, 3);
    ok = ok && impinn__pointset_alloc(&p->ic, c->n_ic > 0 ? c->n_ic : 1, 1);
    ok = ok && impinn__pointset_alloc(&p->inf, chunk, 5);
    if (ok && impinn__state_on(c))
        ok = impinn__pointset_state_alloc(&p->pde) && impinn__pointset_state_alloc(&p->bc) &&
             impinn__pointset_state_alloc(&p->ic) && impinn__pointset_state_alloc(&p->inf);
    for (k = 0; k < p->nwork && ok; ++k)
        ok = impinn__work_alloc(&p->work[k], (size_t)chunk * 5, c);
    if (!ok) {
        impinn_pinn_destroy(p);
        return impinn__fail(err, IMPINN_ERR_NOMEM,
                            "impinn_pinn_create: out of memory for %zu parameters and %d points",
                            P, maxn);
    }
    /* Layer offsets; B and Xavier-uniform weights from the seed, biases zero. */
    impinn_rng_seed(&p->rng, c->seed);
    for (i = 0; i < (size_t)c->fourier_m * 3; ++i) { /* marching: the time column's own scale */
        double sig = c->march && i % 3 == 2 && c->fourier_sigma_t > 0.0 ? c->fourier_sigma_t
                                                                         : c->fourier_sigma;
        p->B[i] = sig * impinn_rng_normal(&p->rng);
    }
    impinn__fourier_derive(p);
    off = 0;
    for (l = 0; l <= c->depth; ++l) {
        int o, i_;
        size_t in, outn;
        double a;
        impinn__layer_shape(c, l, &o, &i_);
        in = (size_t)i_;
        outn = (size_t)o;
        a = sqrt(6.0 / (double)(in + outn));
        p->offset[l] = off;
        for (i = 0; i < in * outn; ++i)
            p->params[off + i] = (impinn_real)(a * (2.0 * impinn_rng_uniform(&p->rng) - 1.0));
        off += in * outn + outn;
    }
    IMPINN_ASSERT(off == P);
    impinn__soap_reset(p);
    p->lr_scale = 1.0;
    p->decay_stretch = 1.0;
    p->test_nan_at = -1;
    p->term_mask = -1;
    for (k = 0; k < 4; ++k) p->gn_w[k] = 1.0;
    if (c->march) { /* a zero head: every window starts by holding its initial state */
        for (i = p->offset[c->depth]; i < P; ++i) p->params[i] = 0;
        if ((r = impinn__march_init(p, err)) != IMPINN_OK) {
            impinn_pinn_destroy(p);
            return r;
        }
    }
    memcpy(p->snap_params, p->params, P * sizeof(impinn_real));
    *out = p;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF const impinn_scene *impinn_pinn_scene(const impinn_pinn *p) { return &p->scene; }
IMPINN_DEF const impinn_pinn_config *impinn_pinn_get_config(const impinn_pinn *p)
{
    return &p->cfg;
}
IMPINN_DEF impinn_real *impinn_pinn_params(impinn_pinn *p, size_t *n)
{
    if (n) *n = p->n_params;
    return p->params;
}
IMPINN_DEF const impinn_real *impinn_pinn_grad(const impinn_pinn *p, size_t *n)
{
    if (n) *n = p->n_params;
    return p->grad;
}
IMPINN_DEF int64_t impinn_pinn_iteration(const impinn_pinn *p) { return p->iteration; }

IMPINN_DEF impinn_result impinn_pinn_set_parallel(impinn_pinn *p, int rank,
                                                  impinn_allreduce_fn fn, void *user,
                                                  impinn_error *err)
{
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_set_parallel: NULL model");
    if (rank < 0 || rank >= p->cfg.data_ranks)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_set_parallel: rank %d is outside [0, data_ranks = %d)",
                            rank, p->cfg.data_ranks);
    if (!fn && p->cfg.data_ranks > 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_set_parallel: data_ranks = %d needs an allreduce hook",
                            p->cfg.data_ranks);
    p->rank = rank;
    p->allreduce = fn;
    p->allreduce_user = user;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF int impinn_pinn_rank(const impinn_pinn *p) { return p ? p->rank : 0; }

IMPINN_DEF void impinn_pinn_get_timings(const impinn_pinn *p, impinn_pinn_timings *out)
{
    if (p && out) *out = p->timing;
}
IMPINN_DEF void impinn_pinn_reset_timings(impinn_pinn *p)
{
    if (p) memset(&p->timing, 0, sizeof p->timing);
}

/* --- geometry and sampling ---------------------------------------------------------------- */

/* impinn_geometry (section 4) for len <= VB points at once: section 4's height kernel with
   impinn__sincos_block for the modes (the cost: every GRF mode at every point), then
   impinn_geometry_from_height point by point. */
IMPINN__INLINE void impinn__geometry_block(int len, const impinn_scene *s,
                                           const double *IMPINN__NOALIAS u,
                                           const double *IMPINN__NOALIAS v,
                                           impinn__pointset *ps, int i0)
{
    double hb[6][IMPINN__VB];
    int j, k;
    impinn__height_block(len, s, u, v, hb, 0);
    for (j = 0; j < len; ++j) { /* the metric from the heights: section 4's own formulas */
        double h[6];
        impinn_geom g;
        for (k = 0; k < 6; ++k) h[k] = hb[k][j];
        impinn_geometry_from_height(h, &g);
        ps->gi11[i0 + j] = g.gi11;
        ps->gi12[i0 + j] = g.gi12;
        ps->gi22[i0 + j] = g.gi22;
        ps->cu[i0 + j] = g.lb_c * g.zu;
        ps->cv[i0 + j] = g.lb_c * g.zv;
        ps->sqrt_g[i0 + j] = g.sqrt_g;
    }
}

/* Per-point metric data and feed rate for points [0, n) of a set whose u, v are filled. The
   scene's counters advance as if impinn_geometry and impinn_feed_rate ran per point. */
static void impinn__pointset_geometry(impinn_pinn *p, impinn__pointset *ps)
{
    const impinn_scene *s = &p->scene;
    const int n = ps->n, nb = (n + IMPINN__VB - 1) / IMPINN__VB;
    const int pot = (s->effects & IMPINN_EFFECT_POTENTIAL) != 0;
    double t0 = impinn_seconds();
    int blk;
    ps->curved = (s->effects & IMPINN_EFFECT_CURVED) != 0;
    IMPINN__OMP_FOR(ps->curved && n >= 256)
    for (blk = 0; blk < nb; ++blk) {
        const int i = blk * IMPINN__VB, len = n - i < IMPINN__VB ? n - i : IMPINN__VB;
        int j;
        if (ps->curved) {
            if (len == IMPINN__VB)
                impinn__geometry_block(IMPINN__VB, s, ps->u + i, ps->v + i, ps, i);
            else
                impinn__geometry_block(len, s, ps->u + i, ps->v + i, ps, i);
        } else {
            for (j = i; j < i + len; ++j) {
                ps->gi11[j] = ps->gi22[j] = ps->sqrt_g[j] = 1.0;
                ps->gi12[j] = ps->cu[j] = ps->cv[j] = 0.0;
            }
        }
        if (!pot) {
            for (j = i; j < i + len; ++j) ps->F[j] = s->F0;
        } else if (len == IMPINN__VB) {
            impinn__feed_block(IMPINN__VB, s, ps->u + i, ps->v + i, ps->F + i, 0);
        } else {
            impinn__feed_block(len, s, ps->u + i, ps->v + i, ps->F + i, 0);
        }
    }
    if (s->counters) {
        impinn_counters *cn = s->counters;
        if (ps->curved) {
            cn->geometry += (uint64_t)n;
            if (s->effects & IMPINN_EFFECT_WRINKLES) cn->wrinkles += (uint64_t)n * s->n_wrinkles;
            if (s->effects & IMPINN_EFFECT_GRF) cn->grf += (uint64_t)n * s->grf_modes;
            if (s->effects & IMPINN_EFFECT_SAG) cn->sag += (uint64_t)n;
        }
        if (pot) cn->potential += (uint64_t)n;
    }
    p->timing.geometry += impinn_seconds() - t0;
}
/* perm[0..n) = a random permutation of 0..n-1 (Fisher-Yates). */
static void impinn__permutation(impinn_rng *rng, int *perm, int n)
{
    int i;
    for (i = 0; i < n; ++i) perm[i] = i;
    for (i = n - 1; i > 0; --i) {
        int j = (int)(impinn_rng_uniform(rng) * (i + 1)), t = perm[i];
        perm[i] = perm[j];
        perm[j] = t;
    }
}

/* n draws in [0, 1): i.i.d. uniform, or one per stratum [k/n, (k+1)/n) in random order. */
static void impinn__draw(impinn_pinn *p, impinn_rng *rng, double *x, int n)
{
    int i;
    if (p->cfg.sampler == IMPINN_SAMPLER_STRATIFIED) {
        impinn__permutation(rng, p->perm, n);
        for (i = 0; i < n; ++i) x[i] = (p->perm[i] + impinn_rng_uniform(rng)) / n;
    } else {
        for (i = 0; i < n; ++i) x[i] = impinn_rng_uniform(rng);
    }
}

/* The training window as tau = t / T. */
static void impinn__window(const impinn_pinn *p, double *lo, double *hi)
{
    double T = p->scene.T, t1 = p->cfg.t_end > 0.0 ? p->cfg.t_end : T;
    *lo = p->cfg.t_start / T;
    *hi = t1 / T;
}

IMPINN_DEF impinn_result impinn_pinn_set_window(impinn_pinn *p, double t_start, double t_end,
                                                impinn_ic_fn ic_fn, void *ic_user,
                                                impinn_error *err)
{
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_set_window: NULL model");
    if (p->cfg.march)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_set_window: a marching model (march = 1) moves with "
                            "impinn_pinn_next_window");
    if (!impinn__finite(t_start) || !impinn__finite(t_end) || t_start < 0.0 ||
        t_end <= t_start || t_end > p->scene.T)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_set_window: window [%g, %g] is not inside [0, T = %g]",
                            t_start, t_end, p->scene.T);
    p->cfg.t_start = t_start;
    p->cfg.t_end = t_end;
    p->cfg.ic_fn = ic_fn;
    p->cfg.ic_user = ic_user;
    impinn__ok(err);
    return IMPINN_OK;
}

/* Block `blk` (points [i0, i0 + n) of each set) of a batch, from its own stream rng, in the
   window tau in [lo, hi]. */
static void impinn__sample_block(impinn_pinn *p, impinn_rng *rng, int blk, double lo, double hi)
{
    const int nb = p->cfg.sample_blocks, S = p->cfg.mass_slices / nb;
    double *x;
    int i, n, i0;
    /* PDE points: space-filling (u, v); sliced: S slices share one time each, increasing. */
    n = p->cfg.n_pde / nb;
    i0 = blk * n;
    x = p->pde.u + i0;
    impinn__draw(p, rng, x, n);
    impinn__draw(p, rng, p->pde.v + i0, n);
    x = p->pde.tau + i0;
    if (impinn__sliced(p)) {
        double *slice_t = p->pde.res + i0; /* scratch until the residuals are computed */
        for (i = 0; i < S; ++i) {
            double r = impinn_rng_uniform(rng);
            if (p->cfg.sampler == IMPINN_SAMPLER_STRATIFIED) r = (i + r) / S;
            slice_t[i] = lo + (hi - lo) * r;
        }
        if (p->cfg.sampler != IMPINN_SAMPLER_STRATIFIED) { /* sort (insertion; S is small) */
            for (i = 1; i < S; ++i) {
                double r = slice_t[i];
                int j = i - 1;
                for (; j >= 0 && slice_t[j] > r; --j) slice_t[j + 1] = slice_t[j];
                slice_t[j + 1] = r;
            }
        }
        for (i = 0; i < n; ++i) x[i] = slice_t[(int)((int64_t)i * S / n)];
    } else {
        impinn__draw(p, rng, x, n);
        for (i = 0; i < n; ++i) x[i] = lo + (hi - lo) * x[i];
    }

    /* Boundary points: the four edges in turn, position and time space-filling. */
    n = p->cfg.n_bc / nb;
    i0 = blk * n;
    if (n > 0) {
        impinn__pointset *ps = &p->bc;
        impinn__draw(p, rng, ps->a + i0, n);
        impinn__draw(p, rng, ps->tau + i0, n);
        for (i = 0; i < n; ++i) {
            int side = i & 3;
            double sv = ps->a[i0 + i];
            ps->tau[i0 + i] = lo + (hi - lo) * ps->tau[i0 + i];
            ps->u[i0 + i] = side == 0 ? 0.0 : side == 1 ? 1.0 : sv;
            ps->v[i0 + i] = side == 2 ? 0.0 : side == 3 ? 1.0 : sv;
        }
    }

    /* Initial points: (u, v) space-filling at the window's start. */
    n = p->cfg.n_ic / nb;
    i0 = blk * n;
    if (n > 0) {
        impinn__draw(p, rng, p->ic.u + i0, n);
        impinn__draw(p, rng, p->ic.v + i0, n);
    }
}

static void impinn__gather(impinn__pointset *dst, const impinn__pointset *src, const int *idx,
                           int i0, int n);

/* U_k's jets at n points, in the one layout the pools, predict's chain and the observations
   share: component c (0 value, 1 d_u, 2 d_v, 3 Delta_M; the first nc of them) of species sp
   (0 U, 1 V) at point q is at[(sp * nc + c) * n + q]. */
typedef struct impinn__chain {
    double *at;
    size_t n;
    int nc;
} impinn__chain;

static impinn__chain impinn__chain_of(double *at, size_t n, int nc)
{
    impinn__chain c;
    c.at = at;
    c.n = n;
    c.nc = nc;
    return c;
}

/* The pools' chains: set 0 the PDE pool (all four components), 1 the boundary pool (no
   Delta_M: the flux needs only the gradient). */
static impinn__chain impinn__pool_chain(impinn_pinn *p, int set)
{
    return set ? impinn__chain_of(p->bbase, (size_t)p->bpool.n, 3)
               : impinn__chain_of(p->base, (size_t)p->pool.n, 4);
}

/* Component c of species sp at point q (0 where the chain does not hold it). */
static double impinn__chain_get(const impinn__chain *c, int sp, int comp, size_t q)
{
    return comp < c->nc ? c->at[((size_t)sp * c->nc + comp) * c->n + q] : 0.0;
}

/* The state-input channels of point i of a set from U_k's value, gradient and Delta_M
   (lap) for species sp: the L channel is g^ij d_ij = Delta_M + c (z_u d_u + z_v d_v). */
static void impinn__state_put(impinn__pointset *ps, int i, int sp, double f, double fu,
                              double fv, double lap)
{
    double *x = ps->sx + IMPINN__SX * (size_t)i + 5 * sp;
    x[0] = f;
    x[1] = fu;
    x[2] = fv;
    x[3] = 0.0; /* U_k does not depend on the window's time */
    x[4] = lap + ps->cu[i] * fu + ps->cv[i] * fv;
}

/* The state inputs of a set that is read by value only (soft-IC and observation sets). */
static void impinn__state_values(impinn__pointset *ps, int i, double U, double V)
{
    ps->sx[IMPINN__SX * (size_t)i] = U;
    ps->sx[IMPINN__SX * (size_t)i + 5] = V;
}

/* State inputs of points [0, dst->n) from chain c, point i at idx[i] (NULL: i0 + i). */
static void impinn__state_gather(impinn__pointset *dst, const impinn__chain *c, const int *idx,
                                 size_t i0)
{
    int i, sp;
    for (i = 0; i < dst->n; ++i) {
        const size_t q = idx ? (size_t)idx[i] : i0 + (size_t)i;
        for (sp = 0; sp < 2; ++sp)
            impinn__state_put(dst, i, sp, impinn__chain_get(c, sp, 0, q),
                              impinn__chain_get(c, sp, 1, q), impinn__chain_get(c, sp, 2, q),
                              impinn__chain_get(c, sp, 3, q));
    }
}

/* Marching: the space-filling draws in [0, 1) pick pool points (stratified over the pool
   order), whose geometry and initial state were computed once. */
static void impinn__march_sample(impinn_pinn *p)
{
    const int np = p->pool.n, nb = p->bpool.n;
    const impinn__chain pool = impinn__pool_chain(p, 0), bpool = impinn__pool_chain(p, 1);
    int i;
    for (i = 0; i < p->pde.n; ++i) {
        int q = (int)(p->pde.u[i] * np);
        if (p->pcdf) { /* the first pool point whose CDF exceeds the draw (bisection) */
            int lo = 0, hi = np - 1;
            while (lo < hi) {
                int mid = lo + (hi - lo) / 2;
                if (p->pcdf[mid] > p->pde.u[i]) hi = mid;
                else lo = mid + 1;
            }
            q = lo;
        }
        p->pidx[i] = q < np ? q : np - 1;
    }
    impinn__gather(&p->pde, &p->pool, p->pidx, 0, p->pde.n);
    p->bc.n = p->cfg.n_bc;
    for (i = 0; i < p->bc.n; ++i) {
        int q = (int)(p->bc.a[i] * nb);
        p->bidx[i] = q < nb ? q : nb - 1;
    }
    if (p->bc.n > 0) impinn__gather(&p->bc, &p->bpool, p->bidx, 0, p->bc.n);
    if (p->pde.sx) {
        impinn__state_gather(&p->pde, &pool, p->pidx, 0);
        impinn__state_gather(&p->bc, &bpool, p->bidx, 0);
    }
    p->ic.n = p->cfg.hard_ic ? 0 : p->cfg.n_ic;
    for (i = 0; i < p->ic.n; ++i) { /* soft condition: targets U_k, V_k at pool points */
        int q = (int)(p->ic.u[i] * np);
        q = q < np ? q : np - 1;
        p->ic.u[i] = p->pool.u[q];
        p->ic.v[i] = p->pool.v[q];
        p->ic.tau[i] = 0.0;
        p->ic.a[i] = impinn__chain_get(&pool, 0, 0, (size_t)q);
        p->ic.b[i] = impinn__chain_get(&pool, 1, 0, (size_t)q);
        if (p->ic.sx) impinn__state_values(&p->ic, i, p->ic.a[i], p->ic.b[i]);
    }
    p->ic.curved = 0;
}

static void impinn__pool_ready(impinn_pinn *p);

IMPINN_DEF void impinn_pinn_sample(impinn_pinn *p)
{
    impinn__pointset *ps;
    const int nb = p->cfg.sample_blocks;
    double lo, hi, t0, geo0 = p->timing.geometry;
    uint64_t key;
    int i, j;
    if (p->cfg.march) impinn__pool_ready(p);
    t0 = impinn_seconds();
    key = impinn_rng_next(&p->rng); /* one draw per batch, the same on every rank */
    impinn__window(p, &lo, &hi);
    if (p->cfg.march) { /* local time s in [0, 1] */
        lo = 0.0;
        hi = 1.0;
    }
    for (j = 0; j < nb; ++j) {
        impinn_rng rng;
        impinn_rng_stream(&rng, key, (uint64_t)p->rank * (uint64_t)nb + (uint64_t)j);
        impinn__sample_block(p, &rng, j, lo, hi);
    }
    p->pde.n = p->cfg.n_pde;
    if (p->cfg.march) {
        impinn__march_sample(p);
        p->timing.sampling += impinn_seconds() - t0;
        return;
    }
    impinn__pointset_geometry(p, &p->pde);

    ps = &p->bc;
    ps->n = p->cfg.n_bc;
    if (ps->n > 0) {
        const int n = ps->n / nb;
        impinn__pointset_geometry(p, ps);
        for (i = 0; i < ps->n; ++i) { /* conormal row: g^1j on u = 0, 1; g^2j on v = 0, 1 */
            int uside = ((i % n) & 3) < 2; /* the side of the point inside its block */
            ps->a[i] = uside ? ps->gi11[i] : ps->gi12[i];
            ps->b[i] = uside ? ps->gi12[i] : ps->gi22[i];
        }
    }

    ps = &p->ic;
    ps->n = p->cfg.n_ic;
    if (ps->n > 0) {
        ps->curved = 0; /* one channel: the metric is never used */
        for (i = 0; i < ps->n; ++i) ps->tau[i] = lo;
        if (p->cfg.ic_fn) { /* the user's callback: called from this thread only */
            for (i = 0; i < ps->n; ++i)
                p->cfg.ic_fn(p->cfg.ic_user, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
        } else { /* pure function of the point: points in parallel */
            const impinn_scene *sc = &p->scene;
            IMPINN__OMP_FOR(ps->n >= 256)
            for (i = 0; i < ps->n; ++i)
                impinn_initial_condition(sc, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
        }
    }
    p->timing.sampling += impinn_seconds() - t0 - (p->timing.geometry - geo0);
}


/* --- forward ------------------------------------------------------------------------------ */

/* Points [i0, i0 + n) of a set, as one chunk: row c n + k of a chunk matrix holds channel c
   of point i0 + k. */
typedef struct impinn__chunk {
    const impinn__pointset *ps;
    int i0, n, nch;
} impinn__chunk;

/* The inverse metric of chunk point k (g12 as stored, not doubled). */
static void impinn__chunk_metric(const impinn__chunk *ch, int k, impinn_real *g11,
                                 impinn_real *g12, impinn_real *g22)
{
    const impinn__pointset *ps = ch->ps;
    *g11 = (impinn_real)(ps->curved ? ps->gi11[ch->i0 + k] : 1.0);
    *g12 = (impinn_real)(ps->curved ? ps->gi12[ch->i0 + k] : 0.0);
    *g22 = (impinn_real)(ps->curved ? ps->gi22[ch->i0 + k] : 1.0);
}

/* Fourier features of one point, frequencies [j0, j0 + len). Feature j has phase
   a = b . x with b = 2 pi B_j, linear in x = (u, v, tau), so
     d_c cos a = -sin a b_c,  d_c sin a = cos a b_c,
     L cos a = -cos a Q(b),   L sin a = -sin a Q(b),  Q(b) = g^11 b_u^2 + 2 g^12 b_u b_v + g^22 b_v^2.
   x points at the point's value row (cos part; sin part at + m); channel rows follow at
   multiples of cs. Every store loop reads only local arrays (nothing can alias). */
IMPINN__INLINE void impinn__feature_block(int len, const double *Bf, int m, int j0, double u,
                                          double v, double tau, double g11, double g12,
                                          double g22, int nch, impinn_real *x, size_t cs)
{
    const double *bu = Bf + j0, *bv = bu + m, *bt = bv + m, *quu = bt + m, *quv = quu + m;
    const double *qvv = quv + m;
    double ph[IMPINN__VB], sn[IMPINN__VB], cn[IMPINN__VB], f[IMPINN__VB];
    impinn_real *row;
    int j, c;
    for (j = 0; j < len; ++j) ph[j] = bu[j] * u + bv[j] * v + bt[j] * tau;
    impinn__sincos_block(len, ph, sn, cn);
    row = x + j0;
    for (j = 0; j < len; ++j) row[j] = (impinn_real)cn[j];
    row += m;
    for (j = 0; j < len; ++j) row[j] = (impinn_real)sn[j];
    for (c = 1; c < nch; ++c) {
        /* f = b_u, b_v, b_tau for c = 1, 2, 3: (-sin a f, cos a f); c = 4: Q, (-cos a Q, -sin a Q) */
        const double *src = c == 1 ? bu : c == 2 ? bv : bt;
        if (c < 4)
            for (j = 0; j < len; ++j) f[j] = src[j];
        else
            for (j = 0; j < len; ++j) f[j] = g11 * quu[j] + g12 * quv[j] + g22 * qvv[j];
        row = x + (size_t)c * cs + j0;
        if (c < 4) {
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-sn[j] * f[j]);
            row += m;
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(cn[j] * f[j]);
        } else {
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-cn[j] * f[j]);
            row += m;
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-sn[j] * f[j]);
        }
    }
}

static void impinn__features(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch)
{
    const int m = p->cfg.fourier_m, n = ch->n, nch = ch->nch;
    const size_t cols = impinn__in0(&p->cfg), cs = (size_t)n * cols;
    const int state = impinn__state_on(&p->cfg);
    const double q = p->cfg.state_scale;
    const impinn__pointset *ps = ch->ps;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR(cs * (size_t)nch >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int i = ch->i0 + k;
        const double g11 = ps->curved ? ps->gi11[i] : 1.0, g12 = ps->curved ? ps->gi12[i] : 0.0;
        const double g22 = ps->curved ? ps->gi22[i] : 1.0;
        impinn_real *x = wk->X + (size_t)k * cols;
        int j0;
        for (j0 = 0; j0 + IMPINN__VB <= m; j0 += IMPINN__VB)
            impinn__feature_block(IMPINN__VB, p->Bf, m, j0, ps->u[i], ps->v[i], ps->tau[i], g11,
                                  g12, g22, nch, x, cs);
        if (j0 < m)
            impinn__feature_block(m - j0, p->Bf, m, j0, ps->u[i], ps->v[i], ps->tau[i], g11, g12,
                                  g22, nch, x, cs);
        if (state) { /* columns 2m, 2m + 1: q U_k, q V_k */
            const double *sx = ps->sx + IMPINN__SX * (size_t)i;
            int sp, c;
            for (sp = 0; sp < 2; ++sp)
                for (c = 0; c < nch; ++c)
                    x[(size_t)c * cs + 2 * (size_t)m + sp] = (impinn_real)(q * sx[5 * sp + c]);
        }
    }
    wk->t.features += impinn_seconds() - t0;
}

/* The derivatives of an activation at a: d[0] = phi, d[1..3] = phi', phi'', phi'''.
   tanh: t = 1 - y^2, phi' = t, phi'' = -2 y t, phi''' = -2 t (t - 2 y^2).
   softplus, stable for any a: phi = max(a, 0) + log1p(exp(-|a|)), s = sigmoid(a),
   phi' = s, phi'' = s (1 - s), phi''' = s (1 - s)(1 - 2 s). */
static void impinn__activation(int softplus, double a, double d[4])
{
    if (softplus) {
        double e = exp(-fabs(a)), s = a >= 0 ? 1.0 / (1.0 + e) : e / (1.0 + e);
        d[0] = (a > 0 ? a : 0.0) + log1p(e);
        d[1] = s;
        d[2] = s * (1.0 - s);
        d[3] = d[2] * (1.0 - 2.0 * s);
    } else {
        double y = tanh(a), t = 1.0 - y * y;
        d[0] = y;
        d[1] = t;
        d[2] = -2.0 * y * t;
        d[3] = -2.0 * t * (t - 2.0 * y * y);
    }
}

/* tanh for float rows that the compiler can vectorize (libm's tanhf is a scalar call):
   tanh|x| = 1 - 2 / (e^{2|x|} + 1), e^y = 2^n e^r with n = round(y / ln 2), |r| <= ln2 / 2,
   e^r by its degree-6 Taylor polynomial (relative error < 2e-7), 2^n from the exponent bits.
   Absolute error <= 1.2e-7 on all of R (tested). 2|x| is clamped to 40 (tanh(20) = 1 in float;
   keeps 2^n finite) on the bits: for y >= 0 (NaN included) the bit order is the number order,
   and an integer min has none of the branches or NaN rules that stop vectorization. The
   double build keeps libm's tanh. */
IMPINN__INLINE float impinn__tanh_fast(float x)
{
    float y = fabsf(x) * 2.0f, e, r, poly;
    int32_t n;
    uint32_t bits, xb, nan_mask;
    memcpy(&bits, &y, sizeof bits);
    bits = bits < 0x42200000u ? bits : 0x42200000u; /* 40.0f */
    memcpy(&y, &bits, sizeof y);
    n = (int32_t)(y * 1.44269504f + 0.5f);
    r = y - (float)n * 0.693145751953125f - (float)n * 1.428606765330187e-6f;
    poly = 1.0f + r * (1.0f + r * (0.5f + r * (1.6666667e-1f + r * (4.1666668e-2f +
                                                                   r * (8.3333338e-3f +
                                                                        r * 1.3888889e-3f)))));
    bits = (uint32_t)(n + 127) << 23;
    memcpy(&e, &bits, sizeof e);
    e *= poly;
    y = 1.0f - 2.0f / (e + 1.0f);
    /* NaN must propagate (the clamp above made it 40): an integer mask select, which the
       vectorizer if-converts (a float `x != x ? x : ...` stops it: "control flow in loop") */
    memcpy(&xb, &x, sizeof xb);
    memcpy(&bits, &y, sizeof bits);
    nan_mask = 0u - (uint32_t)((xb & 0x7fffffffu) > 0x7f800000u);
    bits = ((bits | (xb & 0x80000000u)) & ~nan_mask) | (xb & nan_mask); /* copysign, or x */
    memcpy(&y, &bits, sizeof y);
    return y;
}
#ifdef IMPINN_DOUBLE
#define IMPINN__TANH(x) tanh(x)
#else
#define IMPINN__TANH(x) impinn__tanh_fast(x)
#endif

/* tanh jets of one point, columns [0, len) (rows already offset):
     y = tanh(a + bias),  t = 1 - y^2,  y_c = t a_c (c = u, v, tau),
     L y = t L a + phi'' Q(a) = t (L a - 2 y Q(a)),  Q(a) = g^11 a_u^2 + 2 g^12 a_u a_v + g^22 a_v^2
   (g2 = 2 g^12). nch = 1, 3 or 5 at each call site. */
IMPINN__INLINE void impinn__tanh_fwd_block(
    int len, int nch, const impinn_real *IMPINN__NOALIAS bias,
    const impinn_real *IMPINN__NOALIAS z0, const impinn_real *IMPINN__NOALIAS zu,
    const impinn_real *IMPINN__NOALIAS zv, const impinn_real *IMPINN__NOALIAS zt,
    const impinn_real *IMPINN__NOALIAS zl, impinn_real *IMPINN__NOALIAS h0,
    impinn_real *IMPINN__NOALIAS hu, impinn_real *IMPINN__NOALIAS hv,
    impinn_real *IMPINN__NOALIAS ht, impinn_real *IMPINN__NOALIAS hl, impinn_real g11,
    impinn_real g2, impinn_real g22)
{
    int j;
    if (nch == 5) {
        for (j = 0; j < len; ++j) { /* must vectorize */
            impinn_real y = IMPINN__TANH(z0[j] + bias[j]), t = 1 - y * y, au = zu[j], av = zv[j];
            impinn_real q = g11 * au * au + g2 * au * av + g22 * av * av;
            h0[j] = y;
            hu[j] = t * au;
            hv[j] = t * av;
            ht[j] = t * zt[j];
            hl[j] = t * (zl[j] - 2 * y * q);
        }
    } else if (nch == 3) {
        for (j = 0; j < len; ++j) { /* must vectorize */
            impinn_real y = IMPINN__TANH(z0[j] + bias[j]), t = 1 - y * y;
            h0[j] = y;
            hu[j] = t * zu[j];
            hv[j] = t * zv[j];
        }
    } else {
        for (j = 0; j < len; ++j) h0[j] = IMPINN__TANH(z0[j] + bias[j]); /* must vectorize */
    }
}

/* CALL(len, nc) over the columns [j, width) of a row, in blocks of IMPINN__VB and a last
   short one, with nc the literal channel count 5, 3 or 1: each call inlines a block function
   whose length and channel count are constants, the shape the vectorizer accepts. Uses the
   caller's j, width and nch. */
#define IMPINN__BLOCKS_OF(CALL, nc)                                                            \
    do {                                                                                       \
        for (; j + IMPINN__VB <= width; j += IMPINN__VB) CALL(IMPINN__VB, nc);                 \
        if (j < width) CALL(width - j, nc);                                                    \
    } while (0)
#define IMPINN__BY_BLOCKS(CALL)                                                                \
    do {                                                                                       \
        if (nch == 5) IMPINN__BLOCKS_OF(CALL, 5);                                              \
        else if (nch == 3) IMPINN__BLOCKS_OF(CALL, 3);                                         \
        else IMPINN__BLOCKS_OF(CALL, 1);                                                       \
    } while (0)

/* Channel c of chunk point k in a (channels * n) x width chunk matrix. */
#define IMPINN__ROW(M, c, k) ((M) + ((size_t)(c) * n + (size_t)(k)) * (size_t)width)

static void impinn__tanh_forward(impinn__work *wk, const impinn__chunk *ch, int width,
                                 const impinn_real *bias, const impinn_real *Z, impinn_real *H)
{
    const int n = ch->n, nch = ch->nch;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR((size_t)n * nch * width >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int c3 = nch >= 3, c5 = nch == 5;
        const impinn_real *z0 = IMPINN__ROW(Z, 0, k), *zu = c3 ? IMPINN__ROW(Z, 1, k) : z0;
        const impinn_real *zv = c3 ? IMPINN__ROW(Z, 2, k) : z0, *zt = c5 ? IMPINN__ROW(Z, 3, k) : z0;
        const impinn_real *zl = c5 ? IMPINN__ROW(Z, 4, k) : z0;
        impinn_real *h0 = IMPINN__ROW(H, 0, k), *hu = c3 ? IMPINN__ROW(H, 1, k) : NULL;
        impinn_real *hv = c3 ? IMPINN__ROW(H, 2, k) : NULL, *ht = c5 ? IMPINN__ROW(H, 3, k) : NULL;
        impinn_real *hl = c5 ? IMPINN__ROW(H, 4, k) : NULL;
        impinn_real g11, g12, g22;
        int j = 0;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
        g12 *= 2;
#define IMPINN__FWD(len, nc)                                                                   \
    impinn__tanh_fwd_block(len, nc, bias + j, z0 + j, zu + j, zv + j, zt + j, zl + j, h0 + j,   \
                           c3 ? hu + j : NULL, c3 ? hv + j : NULL, c5 ? ht + j : NULL,          \
                           c5 ? hl + j : NULL, g11, g12, g22)
        IMPINN__BY_BLOCKS(IMPINN__FWD);
#undef IMPINN__FWD
    }
    wk->t.jets += impinn_seconds() - t0;
}

/* Reverse of impinn__tanh_fwd_block: given the adjoints b of (y, y_c, L y), the adjoints o of
   (a, a_c, L a), every derivative from the stored y (no tanh is recomputed), d1..d3 as in
   impinn__activation:
     o_c = b_c d1 + b_L d2 dQ/da_c  (dQ/da_u = 2 (g^11 a_u + g^12 a_v), likewise v),
     o_tau = b_tau d1,  o_L = b_L d1,
     o = b d1 + d2 (b_u a_u + b_v a_v + b_tau a_tau) + b_L (d2 L a + d3 Q). */
IMPINN__INLINE void impinn__tanh_bwd_block(
    int len, int nch, const impinn_real *IMPINN__NOALIAS y0,
    const impinn_real *IMPINN__NOALIAS zu, const impinn_real *IMPINN__NOALIAS zv,
    const impinn_real *IMPINN__NOALIAS zt, const impinn_real *IMPINN__NOALIAS zl,
    const impinn_real *IMPINN__NOALIAS b0, const impinn_real *IMPINN__NOALIAS bu,
    const impinn_real *IMPINN__NOALIAS bv, const impinn_real *IMPINN__NOALIAS bt,
    const impinn_real *IMPINN__NOALIAS bl, impinn_real *IMPINN__NOALIAS o0,
    impinn_real *IMPINN__NOALIAS ou, impinn_real *IMPINN__NOALIAS ov,
    impinn_real *IMPINN__NOALIAS ot, impinn_real *IMPINN__NOALIAS ol, impinn_real g11,
    impinn_real g12, impinn_real g22)
{
    int j;
    if (nch == 5) {
        for (j = 0; j < len; ++j) { /* must vectorize */
            impinn_real y = y0[j], t = 1 - y * y, d1 = t, d2 = -2 * y * t;
            impinn_real d3 = -2 * t * (t - 2 * y * y), au = zu[j], av = zv[j], hu = bu[j];
            impinn_real hv = bv[j], hl = bl[j], ht = bt[j];
            impinn_real zb = b0[j] * d1 + d2 * (hu * au + hv * av);
            impinn_real q = g11 * au * au + 2 * g12 * au * av + g22 * av * av;
            ou[j] = hu * d1 + hl * d2 * 2 * (g11 * au + g12 * av);
            ov[j] = hv * d1 + hl * d2 * 2 * (g12 * au + g22 * av);
            zb += d2 * ht * zt[j] + hl * (d2 * zl[j] + d3 * q);
            ot[j] = ht * d1;
            ol[j] = hl * d1;
            o0[j] = zb;
        }
    } else if (nch == 3) {
        for (j = 0; j < len; ++j) { /* must vectorize */
            impinn_real y = y0[j], t = 1 - y * y, d2 = -2 * y * t, hu = bu[j], hv = bv[j];
            o0[j] = b0[j] * t + d2 * (hu * zu[j] + hv * zv[j]);
            ou[j] = hu * t;
            ov[j] = hv * t;
        }
    } else {
        for (j = 0; j < len; ++j) o0[j] = b0[j] * (1 - y0[j] * y0[j]); /* must vectorize */
    }
}

static void impinn__tanh_backward(impinn__work *wk, const impinn__chunk *ch, int width,
                                  const impinn_real *Z, const impinn_real *H,
                                  const impinn_real *Hb, impinn_real *Zb)
{
    const int n = ch->n, nch = ch->nch;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR((size_t)n * nch * width >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int c3 = nch >= 3, c5 = nch == 5;
        const impinn_real *y0 = IMPINN__ROW(H, 0, k), *b0 = IMPINN__ROW(Hb, 0, k);
        const impinn_real *zu = c3 ? IMPINN__ROW(Z, 1, k) : y0, *zv = c3 ? IMPINN__ROW(Z, 2, k) : y0;
        const impinn_real *zt = c5 ? IMPINN__ROW(Z, 3, k) : y0, *zl = c5 ? IMPINN__ROW(Z, 4, k) : y0;
        const impinn_real *bu = c3 ? IMPINN__ROW(Hb, 1, k) : b0, *bv = c3 ? IMPINN__ROW(Hb, 2, k) : b0;
        const impinn_real *bt = c5 ? IMPINN__ROW(Hb, 3, k) : b0, *bl = c5 ? IMPINN__ROW(Hb, 4, k) : b0;
        impinn_real *o0 = IMPINN__ROW(Zb, 0, k), *ou = c3 ? IMPINN__ROW(Zb, 1, k) : NULL;
        impinn_real *ov = c3 ? IMPINN__ROW(Zb, 2, k) : NULL, *ot = c5 ? IMPINN__ROW(Zb, 3, k) : NULL;
        impinn_real *ol = c5 ? IMPINN__ROW(Zb, 4, k) : NULL;
        impinn_real g11, g12, g22;
        int j = 0;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
#define IMPINN__BWD(len, nc)                                                                   \
    impinn__tanh_bwd_block(len, nc, y0 + j, zu + j, zv + j, zt + j, zl + j, b0 + j, bu + j,     \
                           bv + j, bt + j, bl + j, o0 + j, c3 ? ou + j : NULL,                  \
                           c3 ? ov + j : NULL, c5 ? ot + j : NULL, c5 ? ol + j : NULL, g11,     \
                           g12, g22)
        IMPINN__BY_BLOCKS(IMPINN__BWD);
#undef IMPINN__BWD
    }
    wk->t.jets += impinn_seconds() - t0;
}

IMPINN__INLINE void impinn__add_block(int len, const impinn_real *IMPINN__NOALIAS src,
                                      impinn_real *IMPINN__NOALIAS dst)
{
    int j;
    for (j = 0; j < len; ++j) dst[j] += src[j];
}

/* db += sum over the chunk's points of the value rows of Zb (in point order). */
static void impinn__bias_grad(impinn__work *wk, int n, int width, const impinn_real *Zb,
                              impinn_real *db)
{
    double t0 = impinn_seconds();
    int k, j;
    for (k = 0; k < n; ++k) {
        const impinn_real *row = Zb + (size_t)k * width;
        for (j = 0; j + IMPINN__VB <= width; j += IMPINN__VB)
            impinn__add_block(IMPINN__VB, row + j, db + j);
        if (j < width) impinn__add_block(width - j, row + j, db + j);
    }
    wk->t.jets += impinn_seconds() - t0;
}

/* The head's activation: softplus, or the identity (marching: N may take either sign). */
static void impinn__head(int linear, double a, double d[4])
{
    if (!linear) {
        impinn__activation(1, a, d);
        return;
    }
    d[0] = a;
    d[1] = 1.0;
    d[2] = d[3] = 0.0;
}

/* Softplus head (2 columns) in double through impinn__activation:
     y = phi(a), y_c = phi' a_c, L y = phi' L a + phi'' Q(a). */
static void impinn__softplus_forward(const impinn__chunk *ch, int linear, const impinn_real *Z,
                                     impinn_real *H)
{
    const int n = ch->n, nch = ch->nch, width = 2;
    int k, s;
    for (k = 0; k < n; ++k) {
        impinn_real g11, g12, g22;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
        for (s = 0; s < 2; ++s) {
            double d[4];
            impinn__head(linear, IMPINN__ROW(Z, 0, k)[s], d);
            IMPINN__ROW(H, 0, k)[s] = (impinn_real)d[0];
            if (nch >= 3) {
                double au = IMPINN__ROW(Z, 1, k)[s], av = IMPINN__ROW(Z, 2, k)[s];
                IMPINN__ROW(H, 1, k)[s] = (impinn_real)(d[1] * au);
                IMPINN__ROW(H, 2, k)[s] = (impinn_real)(d[1] * av);
                if (nch == 5) {
                    double q = g11 * au * au + 2.0 * g12 * au * av + g22 * av * av;
                    IMPINN__ROW(H, 3, k)[s] = (impinn_real)(d[1] * IMPINN__ROW(Z, 3, k)[s]);
                    IMPINN__ROW(H, 4, k)[s] =
                        (impinn_real)(d[1] * IMPINN__ROW(Z, 4, k)[s] + d[2] * q);
                }
            }
        }
    }
}

/* Reverse of impinn__softplus_forward (the formulas of impinn__tanh_bwd_block with the softplus
   derivatives). */
static void impinn__softplus_backward(const impinn__chunk *ch, int linear, const impinn_real *Z,
                                      const impinn_real *Hb, impinn_real *Zb)
{
    const int n = ch->n, nch = ch->nch, width = 2;
    int k, s;
    for (k = 0; k < n; ++k) {
        impinn_real g11r, g12r, g22r;
        double g11, g12, g22;
        impinn__chunk_metric(ch, k, &g11r, &g12r, &g22r);
        g11 = g11r;
        g12 = g12r;
        g22 = g22r;
        for (s = 0; s < 2; ++s) {
            double d[4], zb;
            impinn__head(linear, IMPINN__ROW(Z, 0, k)[s], d);
            zb = IMPINN__ROW(Hb, 0, k)[s] * d[1];
            if (nch >= 3) {
                double au = IMPINN__ROW(Z, 1, k)[s], av = IMPINN__ROW(Z, 2, k)[s];
                double hu = IMPINN__ROW(Hb, 1, k)[s], hv = IMPINN__ROW(Hb, 2, k)[s];
                zb += d[2] * (hu * au + hv * av);
                if (nch == 5) {
                    double hl = IMPINN__ROW(Hb, 4, k)[s], ht = IMPINN__ROW(Hb, 3, k)[s];
                    double q = g11 * au * au + 2 * g12 * au * av + g22 * av * av;
                    IMPINN__ROW(Zb, 1, k)[s] =
                        (impinn_real)(hu * d[1] + hl * d[2] * 2 * (g11 * au + g12 * av));
                    IMPINN__ROW(Zb, 2, k)[s] =
                        (impinn_real)(hv * d[1] + hl * d[2] * 2 * (g12 * au + g22 * av));
                    zb += d[2] * ht * IMPINN__ROW(Z, 3, k)[s] +
                          hl * (d[2] * IMPINN__ROW(Z, 4, k)[s] + d[3] * q);
                    IMPINN__ROW(Zb, 3, k)[s] = (impinn_real)(ht * d[1]);
                    IMPINN__ROW(Zb, 4, k)[s] = (impinn_real)(hl * d[1]);
                } else {
                    IMPINN__ROW(Zb, 1, k)[s] = (impinn_real)(hu * d[1]);
                    IMPINN__ROW(Zb, 2, k)[s] = (impinn_real)(hv * d[1]);
                }
            }
            IMPINN__ROW(Zb, 0, k)[s] = (impinn_real)zb;
        }
    }
}
#undef IMPINN__ROW

/* IMPINN_GEMM with alpha = 1, timed. */
static void impinn__gemm(impinn__work *wk, int ta, int tb, int M, int N, int K,
                         const impinn_real *A, int lda, const impinn_real *B, int ldb,
                         impinn_real beta, impinn_real *C, int ldc)
{
    double t0 = impinn_seconds();
    IMPINN_GEMM(ta, tb, M, N, K, (impinn_real)1, A, lda, B, ldb, beta, C, ldc);
    wk->t.gemm += impinn_seconds() - t0;
}

/* Output channel c of point i, species s (0 = U, 1 = V), in a set's Y or Ybar. */
#define IMPINN__OUT(ps, arr, c, i, s) ((ps)->arr[((size_t)(c) * (ps)->n + (i)) * 2 + (s)])

/* Delta_M of network output sp at point i from its jets (section 5): channel 4 holds
   g^ij d_ij N, so Delta_M N = Y4 - (c_u N_u + c_v N_v). The one place this is written. */
static double impinn__out_lap(const impinn__pointset *ps, int i, int sp)
{
    return IMPINN__OUT(ps, Y, 4, i, sp) -
           (ps->cu[i] * IMPINN__OUT(ps, Y, 1, i, sp) + ps->cv[i] * IMPINN__OUT(ps, Y, 2, i, sp));
}

/* Network forward over all channels of a chunk: one GEMM per layer over nch * n rows; the
   outputs go to the set's Y. Activations stay in wk for impinn__backward. */
static void impinn__forward(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ch->nch * ch->n, w = c->width;
    const impinn_real *in_act = wk->X, *W, *b;
    const impinn__pointset *ps = ch->ps;
    int l, in = (int)impinn__in0(c), k, ci;
    double t0;
    impinn__features(p, wk, ch);
    for (l = 0; l < c->depth; ++l) {
        W = p->params + p->offset[l];
        b = W + (size_t)w * in;
        impinn__gemm(wk, 0, 1, rows, w, in, in_act, in, W, in, (impinn_real)0, wk->Z[l], w);
        impinn__tanh_forward(wk, ch, w, b, wk->Z[l], wk->H[l]);
        in_act = wk->H[l];
        in = w;
    }
    W = p->params + p->offset[c->depth];
    b = W + (size_t)2 * in;
    impinn__gemm(wk, 0, 1, rows, 2, in, in_act, in, W, in, (impinn_real)0, wk->Zo, 2);
    t0 = impinn_seconds();
    for (k = 0; k < ch->n; ++k) { /* the bias moves only the value channel */
        wk->Zo[2 * k] += b[0];
        wk->Zo[2 * k + 1] += b[1];
    }
    impinn__softplus_forward(ch, c->march, wk->Zo, wk->Yo);
    for (ci = 0; ci < ch->nch; ++ci)
        memcpy(&IMPINN__OUT(ps, Y, ci, ch->i0, 0), wk->Yo + (size_t)ci * ch->n * 2,
               (size_t)ch->n * 2 * sizeof(impinn_real));
    wk->t.jets += impinn_seconds() - t0;
}

/* Reverse pass of the chunk from the set's Ybar, accumulating into grad (dW over all
   channels in one GEMM per layer). Needs the activations of impinn__forward on this chunk. */
static void impinn__backward(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch,
                             impinn_real *grad)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ch->nch * ch->n, w = c->width, d = c->depth;
    const impinn__pointset *ps = ch->ps;
    impinn_real *dW, *db;
    int l, k, ci;
    double t0 = impinn_seconds();
    for (ci = 0; ci < ch->nch; ++ci) /* Yo (free now) holds the chunk's output adjoints */
        memcpy(wk->Yo + (size_t)ci * ch->n * 2, &IMPINN__OUT(ps, Ybar, ci, ch->i0, 0),
               (size_t)ch->n * 2 * sizeof(impinn_real));
    impinn__softplus_backward(ch, c->march, wk->Zo, wk->Yo, wk->Zbar);
    dW = grad + p->offset[d];
    db = dW + (size_t)2 * w;
    for (k = 0; k < ch->n; ++k) {
        db[0] += wk->Zbar[2 * k];
        db[1] += wk->Zbar[2 * k + 1];
    }
    wk->t.jets += impinn_seconds() - t0;
    impinn__gemm(wk, 1, 0, 2, w, rows, wk->Zbar, 2, wk->H[d - 1], w, (impinn_real)1, dW, w);
    impinn__gemm(wk, 0, 0, rows, w, 2, wk->Zbar, 2, p->params + p->offset[d], w, (impinn_real)0,
                 wk->Hbar, w);
    for (l = d - 1; l >= 0; --l) {
        const int in = l == 0 ? (int)impinn__in0(c) : w;
        const impinn_real *prev = l == 0 ? wk->X : wk->H[l - 1];
        impinn__tanh_backward(wk, ch, w, wk->Z[l], wk->H[l], wk->Hbar, wk->Zbar);
        dW = grad + p->offset[l];
        db = dW + (size_t)w * in;
        impinn__gemm(wk, 1, 0, w, in, rows, wk->Zbar, w, prev, in, (impinn_real)1, dW, in);
        impinn__bias_grad(wk, ch->n, w, wk->Zbar, db);
        if (l == 0) break; /* the Fourier features have no parameters */
        impinn__gemm(wk, 0, 0, rows, in, w, wk->Zbar, w, p->params + p->offset[l], in,
                     (impinn_real)0, wk->Hbar, in);
    }
}

/* --- learned coefficients (section 7, "The PINN method") ---------------------------------- */

/* Names, ranges, scene fields and coordinates of the learnable coefficients (section 7). */
static const char *const impinn__coef_names[IMPINN_COEF_COUNT] = {"F0", "k", "Du", "Dv", "eps"};
static const double impinn__coef_lo[IMPINN_COEF_COUNT] = {1e-4, 1e-4, 1e-9, 1e-9, -1.0};
static const double impinn__coef_hi[IMPINN_COEF_COUNT] = {0.5, 0.5, 1e-2, 1e-2, 1.0};

static double *impinn__coef_field(impinn_scene *s, int c)
{
    switch (c) {
    case IMPINN_COEF_F0: return &s->F0;
    case IMPINN_COEF_K: return &s->k;
    case IMPINN_COEF_DU: return &s->Du;
    case IMPINN_COEF_DV: return &s->Dv;
    case IMPINN_COEF_EPS: return &s->potential_eps;
    default: return NULL;
    }
}

/* The estimate space: log for the positive coefficients, linear for eps. */
static double impinn__fit_value(int c, double x) { return c == IMPINN_COEF_EPS ? x : exp(x); }
static double impinn__fit_coord(int c, double v) { return c == IMPINN_COEF_EPS ? v : log(v); }
static double impinn__fit_clamp(int c, double x)
{
    const double lo = impinn__fit_coord(c, impinn__coef_lo[c]);
    const double hi = impinn__fit_coord(c, impinn__coef_hi[c]);
    return x < lo ? lo : x > hi ? hi : x;
}

static double impinn__coef_value(const impinn_pinn *p, int c)
{
    return impinn__fit_value(c, p->coef_x[c]);
}

/* F = F0 (1 + eps phi) at the pool from the scene, when F0 or eps is learned (the batches
   copy F from there). pphi keeps phi for the gradient dF/deps = F0 phi. */
static void impinn__coef_pool(impinn_pinn *p)
{
    const int n = p->pool.n;
    int i;
    if (!(p->cfg.learn & (IMPINN_LEARN(IMPINN_COEF_F0) | IMPINN_LEARN(IMPINN_COEF_EPS))))
        return;
    for (i = 0; i < n; i += IMPINN__VB) { /* as impinn__pointset_geometry, bit for bit */
        const int len = n - i < IMPINN__VB ? n - i : IMPINN__VB;
        if (len == IMPINN__VB)
            impinn__feed_block(IMPINN__VB, &p->scene, p->pool.u + i, p->pool.v + i,
                               p->pool.F + i, 0);
        else
            impinn__feed_block(len, &p->scene, p->pool.u + i, p->pool.v + i, p->pool.F + i, 0);
    }
}

/* The learned coefficients from their coordinates into the model's scene and pool. */
static void impinn__coef_apply(impinn_pinn *p)
{
    int c;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c)
        if (p->cfg.learn & IMPINN_LEARN(c))
            *impinn__coef_field(&p->scene, c) = impinn__coef_value(p, c);
    impinn__coef_pool(p);
}

/* Coefficient values v[COUNT] into the scene and the pool, as they were at a window's start
   (a checkpoint's replay; the coordinates are not touched). */
static void impinn__coef_set(impinn_pinn *p, const double *v)
{
    int c;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c)
        if (p->cfg.learn & IMPINN_LEARN(c)) *impinn__coef_field(&p->scene, c) = v[c];
    impinn__coef_pool(p);
}

/* The model's scene with the coefficients it started from (what a checkpoint stores). */
static void impinn__start_scene(const impinn_pinn *p, impinn_scene *out)
{
    int c;
    *out = p->scene;
    for (c = 0; c < IMPINN_COEF_COUNT && p->coef_at; ++c)
        *impinn__coef_field(out, c) = p->coef_at[c];
}

/* The coefficients of the current scene, at window k's start. */
static void impinn__coef_mark(impinn_pinn *p, int k)
{
    int c;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c)
        p->coef_at[(size_t)k * IMPINN_COEF_COUNT + c] = impinn_scene_coef(&p->scene, c);
}

/* Starting coordinates from the scene (each inside impinn_coef_range, log-space ones > 0)
   and phi at the pool. */
static impinn_result impinn__coef_init(impinn_pinn *p, impinn_error *err)
{
    int c, i;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        const double v = impinn_scene_coef(&p->scene, c);
        if (!(p->cfg.learn & IMPINN_LEARN(c))) continue;
        if (!(v >= impinn__coef_lo[c] && v <= impinn__coef_hi[c]))
            return impinn__fail(err, IMPINN_ERR_RANGE, "pinn.learn: the starting %s = %g is "
                                "outside [%g, %g]", impinn__coef_names[c], v, impinn__coef_lo[c],
                                impinn__coef_hi[c]);
        p->coef_x[c] = impinn__fit_coord(c, v);
    }
    for (i = 0; i < p->pool.n; i += IMPINN__VB) { /* as impinn__pointset_geometry's F */
        const int len = p->pool.n - i < IMPINN__VB ? p->pool.n - i : IMPINN__VB;
        if (len == IMPINN__VB)
            impinn__potential_block(IMPINN__VB, &p->scene, p->pool.u + i, p->pool.v + i,
                                    p->pphi + i, 0);
        else
            impinn__potential_block(len, &p->scene, p->pool.u + i, p->pool.v + i, p->pphi + i, 0);
    }
    impinn__coef_mark(p, 0); /* the scene keeps its exact values until the first step */
    return IMPINN_OK;
}

/* --- losses ------------------------------------------------------------------------------- */

static double impinn__mass_weight_at(const impinn_pinn *p, int64_t it)
{
    const impinn_scene *s = &p->scene;
    if (!impinn__mass_on(p)) return 0.0;
    if (s->mass_warmup <= 0 || it >= s->mass_warmup) return s->mass_weight;
    return s->mass_weight * (double)it / (double)s->mass_warmup;
}

/* End of time slice `slice` of the PDE set (slices [0, S) partition the points in order). */
static int impinn__slice_end(const impinn_pinn *p, int slice)
{
    const int S = impinn__sliced(p) ? p->cfg.mass_slices : 1;
    return (int)(((int64_t)slice + 1) * p->pde.n / S);
}

/* The factors of window k's ansatz U = h U_k + psi(s) A N (section 5, "Time-marching"):
   hard IC h = 1, psi = s, A = D sigma (per species); soft IC h = 0, psi = 1, A = 1. */
typedef struct impinn__factors {
    double h, dpsi, A[2]; /* dpsi = psi'(s) */
} impinn__factors;

static impinn__factors impinn__march_factors(const impinn_pinn *p, int k)
{
    const impinn__span *span = &p->wins[k];
    impinn__factors fa;
    fa.h = p->cfg.hard_ic ? 1.0 : 0.0;
    fa.dpsi = p->cfg.hard_ic ? 1.0 : 0.0;
    fa.A[0] = p->cfg.hard_ic ? span->D * span->sigma[0] : 1.0;
    fa.A[1] = p->cfg.hard_ic ? span->D * span->sigma[1] : 1.0;
    return fa;
}

/* psi(s) at local time s: s with the hard condition (U = U_k at s = 0), else 1. */
static double impinn__march_psi(const impinn_pinn *p, double s)
{
    return p->cfg.hard_ic ? s : 1.0;
}

/* What impinn__ansatz computes beside the value. */
enum { IMPINN__ANSATZ_GRAD = 1, IMPINN__ANSATZ_RATE = 2 };

/* One species' field with its jets at a point: value, d_u, d_v, d_s (per unit of window
   time) and Delta_M. */
typedef struct impinn__fjet {
    double f, u, v, s, lap;
} impinn__fjet;

/* The marching ansatz at point i of set ps for species sp, from N's output channels there and
   U_k's jets at column q of chain c, with psi = psi(s):
     U = h U_k + psi A N,  U_u = h U_k,u + psi A N_u (and v)          (parts & GRAD)
     U_s = A (psi' N + psi N_s),  Delta_M U = h Delta_M U_k + psi A Delta_M N   (parts & RATE)
   Each part needs its channels of N in ps (GRAD: 3, RATE: 5) and of U_k in c. The other
   fields are 0. */
static impinn__fjet impinn__ansatz(const impinn__pointset *ps, int i, int sp,
                                   const impinn__chain *c, size_t q, const impinn__factors *fa,
                                   double psi, int parts)
{
    const double a = psi * fa->A[sp], N = IMPINN__OUT(ps, Y, 0, i, sp);
    impinn__fjet r;
    memset(&r, 0, sizeof r);
    r.f = fa->h * impinn__chain_get(c, sp, 0, q) + a * N;
    if (parts & IMPINN__ANSATZ_GRAD) {
        r.u = fa->h * impinn__chain_get(c, sp, 1, q) + a * IMPINN__OUT(ps, Y, 1, i, sp);
        r.v = fa->h * impinn__chain_get(c, sp, 2, q) + a * IMPINN__OUT(ps, Y, 2, i, sp);
    }
    if (parts & IMPINN__ANSATZ_RATE) {
        r.s = fa->A[sp] * (fa->dpsi * N + psi * IMPINN__OUT(ps, Y, 3, i, sp));
        r.lap = fa->h * impinn__chain_get(c, sp, 3, q) + a * impinn__out_lap(ps, i, sp);
    }
    return r;
}

/* Marching residuals of PDE points [i0, i1) (section 5, "Time-marching"): with the ansatz
   at the pool's U_k jets (impinn__ansatz),
   r_U = (U_s - D (Du Delta_M U + R_U)) / (D sigma_U); likewise V. Fills res (r_U) and b (r_V);
   returns the sum of r_U^2 + r_V^2. */
static double impinn__march_residuals(impinn_pinn *p, int i0, int i1)
{
    impinn__pointset *ps = &p->pde;
    const impinn_scene *s = &p->scene;
    const impinn__span *span = &p->wins[p->win];
    const double D = span->D;
    const impinn__factors fa = impinn__march_factors(p, p->win);
    const impinn__chain pool = impinn__pool_chain(p, 0);
    double sum = 0.0;
    int i, sp;
    for (i = i0; i < i1; ++i) {
        const double psi = impinn__march_psi(p, ps->tau[i]);
        impinn__fjet X[2];
        double fU, fV, rU, rV;
        for (sp = 0; sp < 2; ++sp)
            X[sp] = impinn__ansatz(ps, i, sp, &pool, (size_t)p->pidx[i], &fa, psi,
                                   IMPINN__ANSATZ_RATE);
        impinn__gs_rates(s->Du * X[0].lap, s->Dv * X[1].lap, X[0].f, X[1].f, ps->F[i], s->k,
                         &fU, &fV);
        rU = (X[0].s - D * fU) / (D * span->sigma[0]);
        rV = (X[1].s - D * fV) / (D * span->sigma[1]);
        if (p->psw) { /* importance weight: the mean of w r^2 is the pool's mean of r^2 */
            rU *= p->psw[p->pidx[i]];
            rV *= p->psw[p->pidx[i]];
        }
        sum += rU * rU + rV * rV;
        ps->res[i] = rU;
        ps->b[i] = rV;
    }
    return sum;
}

/* Output adjoints of PDE point i from gU = dL/dr_U, gV = dL/dr_V (impinn__march_residuals
   backwards: first to U, U_s, Delta_M U, then through the ansatz to N's channels). */
static void impinn__march_adjoints(impinn_pinn *p, int i, double gU, double gV)
{
    impinn__pointset *ps = &p->pde;
    const impinn_scene *s = &p->scene;
    const impinn__span *span = &p->wins[p->win];
    const double D = span->D;
    const impinn__factors fa = impinn__march_factors(p, p->win);
    const impinn__chain pool = impinn__pool_chain(p, 0);
    const double psi = impinn__march_psi(p, ps->tau[i]), F = ps->F[i];
    impinn__fjet X[2];
    double eU, eV, dX[2], dXs[2], dlap[2];
    int sp;
    for (sp = 0; sp < 2; ++sp)
        X[sp] = impinn__ansatz(ps, i, sp, &pool, (size_t)p->pidx[i], &fa, psi,
                               p->cgrad ? IMPINN__ANSATZ_RATE : 0);
    eU = gU / (D * span->sigma[0]);
    eV = gV / (D * span->sigma[1]);
    if (p->psw) { /* the residuals carry sqrt(w) (impinn__march_residuals) */
        eU *= p->psw[p->pidx[i]];
        eV *= p->psw[p->pidx[i]];
    }
    dXs[0] = eU;
    dXs[1] = eV;
    dlap[0] = -eU * D * s->Du;
    dlap[1] = -eV * D * s->Dv;
    impinn__gs_adjoint(eU, eV, X[0].f, X[1].f, F, s->k, &dX[0], &dX[1]);
    dX[0] *= D;
    dX[1] *= D;
    if (p->cgrad) { /* dL/dc: the residuals are linear in Du, Dv, F and k */
        const size_t n = (size_t)p->cfg.n_pde;
        const double dF = D * (eV * X[1].f - eU * (1.0 - X[0].f));
        p->cgrad[IMPINN_COEF_F0 * n + i] = dF * (1.0 + s->potential_eps * p->pphi[p->pidx[i]]);
        p->cgrad[IMPINN_COEF_K * n + i] = D * eV * X[1].f;
        p->cgrad[IMPINN_COEF_DU * n + i] = -D * eU * X[0].lap;
        p->cgrad[IMPINN_COEF_DV * n + i] = -D * eV * X[1].lap;
        p->cgrad[IMPINN_COEF_EPS * n + i] = dF * s->F0 * p->pphi[p->pidx[i]];
    }
    for (sp = 0; sp < 2; ++sp) { /* the ansatz transposed */
        const double a = psi * fa.A[sp];
        /* the pseudo-time term (N - N^-) / tau of r_sp: its value is 0, its N-adjoint is
           dL/dr_sp / tau (times sqrt(w), as the residual carries it) */
        const double pseudo =
            p->pseudo_inv * (sp ? gV : gU) * (p->psw ? p->psw[p->pidx[i]] : 1.0);
        IMPINN__OUT(ps, Ybar, 0, i, sp) =
            (impinn_real)(a * dX[sp] + fa.dpsi * fa.A[sp] * dXs[sp] + pseudo);
        IMPINN__OUT(ps, Ybar, 1, i, sp) = (impinn_real)(-a * ps->cu[i] * dlap[sp]);
        IMPINN__OUT(ps, Ybar, 2, i, sp) = (impinn_real)(-a * ps->cv[i] * dlap[sp]);
        IMPINN__OUT(ps, Ybar, 3, i, sp) = (impinn_real)(a * dXs[sp]);
        IMPINN__OUT(ps, Ybar, 4, i, sp) = (impinn_real)(a * dlap[sp]);
    }
}

/* Running causal sums over the slices of one evaluation (in slice order). */
typedef struct impinn__causal_sums {
    double weighted, before, min_w;
} impinn__causal_sums;

/* PDE, mass and causal terms of PDE points [i0, i1), which hold the whole slices [s0, s1)
   when the set is sliced; with want_grad, the output adjoints in Ybar.
     r_U = U_t - Du Delta_M U + U V^2 - F (1 - U),  r_V = V_t - Dv Delta_M V - U V^2 + (F + k) V
   Per slice s (points [lo, hi)):
     mass   m_s = (1/n_s) sum_i sqrt(g_i) r_U,i,   L_mass = (1/S) sum_s m_s^2
     causal w_s = exp(-eps sum_{k<s} L_k),  L_k = mean of r_U^2 + r_V^2 over slice k,
            k running over the earlier slices of the same sample block,
            weighted pde = (1/S) sum_s w_s L_s  (w_s held constant: no gradient through it)
   m_s is kept in ps->a[s] and w_s in ps->w[s]. With causality the chunks come in slice order,
   so w_s is known when its chunk is reached. Returns the chunk's sum of r_U^2 + r_V^2. */
static double impinn__loss_pde(impinn_pinn *p, int i0, int i1, int s0, int s1, int want_grad,
                               double lambda_mass, impinn__causal_sums *acc)
{
    impinn__pointset *ps = &p->pde;
    const impinn_scene *s = &p->scene;
    const int n = ps->n, S = impinn__sliced(p) ? p->cfg.mass_slices : 1;
    const int mass_on = impinn__mass_on(p), sliced = impinn__sliced(p);
    const double invT = 1.0 / s->T, wp = p->cfg.w_pde, eps = p->cfg.causal_eps;
    const int march = p->cfg.march;
    const double wU = p->gn_w[0] * (p->term_mask & 1 ? 1.0 : 0.0);
    const double wV = p->gn_w[1] * (p->term_mask & 2 ? 1.0 : 0.0);
    double sum = 0.0;
    int i, slice, lo, hi;
    if (march) sum = impinn__march_residuals(p, i0, i1);
    for (i = i0; i < i1 && !march; ++i) {
        double U = IMPINN__OUT(ps, Y, 0, i, 0), V = IMPINN__OUT(ps, Y, 0, i, 1);
        double lapU = impinn__out_lap(ps, i, 0), lapV = impinn__out_lap(ps, i, 1);
        double fU, fV, rU, rV;
        impinn__gs_rates(s->Du * lapU, s->Dv * lapV, U, V, ps->F[i], s->k, &fU, &fV);
        rU = IMPINN__OUT(ps, Y, 3, i, 0) * invT - fU;
        rV = IMPINN__OUT(ps, Y, 3, i, 1) * invT - fV;
        sum += rU * rU + rV * rV;
        ps->res[i] = rU;
        ps->b[i] = rV;
    }
    if (!sliced) {
        s0 = 0;
        s1 = 0; /* one slice of the whole set: no slice-wise term, nothing to do per slice */
    }
    for (slice = s0, lo = i0; slice < s1; ++slice, lo = hi) {
        double ma = 0.0, sq = 0.0;
        hi = impinn__slice_end(p, slice);
        for (i = lo; i < hi; ++i) {
            ma += ps->sqrt_g[i] * ps->res[i];
            sq += ps->res[i] * ps->res[i] + ps->b[i] * ps->b[i];
        }
        sq = hi > lo ? sq / (hi - lo) : 0.0;
        if (slice % (S / p->cfg.sample_blocks) == 0) acc->before = 0.0; /* per block */
        ps->a[slice] = hi > lo ? ma / (hi - lo) : 0.0;
        ps->w[slice] = eps > 0.0 ? exp(-eps * acc->before) : 1.0;
        if (ps->w[slice] < acc->min_w) acc->min_w = ps->w[slice];
        acc->weighted += ps->w[slice] * sq;
        acc->before += sq;
    }
    if (!want_grad) return sum;
    for (slice = s0, lo = i0; lo < i1; ++slice, lo = hi) {
        hi = sliced ? impinn__slice_end(p, slice) : i1;
        for (i = lo; i < hi; ++i) {
            double U = IMPINN__OUT(ps, Y, 0, i, 0), V = IMPINN__OUT(ps, Y, 0, i, 1), F = ps->F[i];
            double dU, dV;
            double scale = eps > 0.0 ? wp * ps->w[slice] * 2.0 / ((double)(hi - lo) * S)
                                     : wp * 2.0 / n;
            double gU = scale * wU * ps->res[i], gV = scale * wV * ps->b[i];
            if (mass_on && lambda_mass > 0.0 && (p->term_mask & 1))
                gU += lambda_mass * 2.0 * ps->a[slice] * ps->sqrt_g[i] / ((double)(hi - lo) * S);
            if (march) {
                impinn__march_adjoints(p, i, gU, gV);
                continue;
            }
            /* d r_U: U_tau/T, -Du L U, +Du (cu U_u + cv U_v), the reaction; likewise r_V */
            impinn__gs_adjoint(gU, gV, U, V, F, s->k, &dU, &dV);
            IMPINN__OUT(ps, Ybar, 0, i, 0) = (impinn_real)dU;
            IMPINN__OUT(ps, Ybar, 0, i, 1) = (impinn_real)dV;
            IMPINN__OUT(ps, Ybar, 1, i, 0) = (impinn_real)(s->Du * ps->cu[i] * gU);
            IMPINN__OUT(ps, Ybar, 1, i, 1) = (impinn_real)(s->Dv * ps->cu[i] * gV);
            IMPINN__OUT(ps, Ybar, 2, i, 0) = (impinn_real)(s->Du * ps->cv[i] * gU);
            IMPINN__OUT(ps, Ybar, 2, i, 1) = (impinn_real)(s->Dv * ps->cv[i] * gV);
            IMPINN__OUT(ps, Ybar, 3, i, 0) = (impinn_real)(gU * invT);
            IMPINN__OUT(ps, Ybar, 3, i, 1) = (impinn_real)(gV * invT);
            IMPINN__OUT(ps, Ybar, 4, i, 0) = (impinn_real)(-s->Du * gU);
            IMPINN__OUT(ps, Ybar, 4, i, 1) = (impinn_real)(-s->Dv * gV);
        }
    }
    return sum;
}

/* Neumann loss of points [i0, i1): conormal fluxes f = a psi_u + b psi_v with (a, b) the
   metric row; returns the chunk's sum of f_U^2 + f_V^2. */
static double impinn__loss_bc(impinn_pinn *p, int i0, int i1, int want_grad)
{
    impinn__pointset *ps = &p->bc;
    const int n = ps->n;
    const double w = p->cfg.w_bc * p->gn_w[2] * (p->term_mask & 4 ? 1.0 : 0.0);
    /* marching with the hard condition: the flux of N, the increment (U - U_k) / (s A), so U
       keeps the boundary flux of U_k (which N cannot change at s = 0); with neumann_relax
       tau_b (in windows from neumann_relax_from on), plus rho flux(U_k) / A: U's flux then
       falls to 1 - rho of U_k's over the window */
    const double tau_b = p->cfg.march && p->cfg.hard_ic ? p->cfg.neumann_relax : 0.0;
    double sum = 0.0, rho = 0.0, A[2] = {1.0, 1.0};
    int i, sp;
    if (tau_b > 0 && p->wins[p->win].e >= p->cfg.neumann_relax_from * (1.0 - 1e-12)) {
        const impinn__factors fa = impinn__march_factors(p, p->win);
        rho = 1.0 - exp(-p->wins[p->win].D / tau_b);
        A[0] = fa.A[0];
        A[1] = fa.A[1];
    }
    const impinn__chain base = impinn__pool_chain(p, 1); /* U_k's jets (marching only) */
    for (i = i0; i < i1; ++i) {
        for (sp = 0; sp < 2; ++sp) {
            double f = ps->a[i] * IMPINN__OUT(ps, Y, 1, i, sp) + ps->b[i] * IMPINN__OUT(ps, Y, 2, i, sp);
            if (rho > 0) { /* U_k's flux at the boundary-pool point drawn */
                const size_t q = (size_t)p->bidx[i];
                f += rho * (ps->a[i] * impinn__chain_get(&base, sp, 1, q) +
                            ps->b[i] * impinn__chain_get(&base, sp, 2, q)) / A[sp];
            }
            sum += f * f;
            if (want_grad) {
                IMPINN__OUT(ps, Ybar, 0, i, sp) = 0;
                IMPINN__OUT(ps, Ybar, 1, i, sp) = (impinn_real)(w * 2.0 * f * ps->a[i] / n);
                IMPINN__OUT(ps, Ybar, 2, i, sp) = (impinn_real)(w * 2.0 * f * ps->b[i] / n);
            }
        }
    }
    return sum;
}

/* Initial loss of points [i0, i1): returns the chunk's sum of e_U^2 + e_V^2. */
static double impinn__loss_ic(impinn_pinn *p, int i0, int i1, int want_grad)
{
    impinn__pointset *ps = &p->ic;
    const int n = ps->n;
    const double w = p->cfg.w_ic * p->gn_w[3] * (p->term_mask & 8 ? 1.0 : 0.0);
    double sum = 0.0;
    int i;
    for (i = i0; i < i1; ++i) {
        double eU = IMPINN__OUT(ps, Y, 0, i, 0) - ps->a[i], eV = IMPINN__OUT(ps, Y, 0, i, 1) - ps->b[i];
        sum += eU * eU + eV * eV;
        if (want_grad) {
            IMPINN__OUT(ps, Ybar, 0, i, 0) = (impinn_real)(w * 2.0 * eU / n);
            IMPINN__OUT(ps, Ybar, 0, i, 1) = (impinn_real)(w * 2.0 * eV / n);
        }
    }
    return sum;
}

/* Data loss of the window's observations [i0, i1) (section 7): with the ansatz
   U = h U_k + psi(s) A N at the observation's local time s, e = (U - U_obs) / (D sigma_U),
   likewise V; the mean of e^2 over the observed values. Returns the chunk's sum of e^2. */
static double impinn__loss_data(impinn_pinn *p, int i0, int i1, int want_grad)
{
    impinn__pointset *ps = &p->dat;
    const impinn__span *span = &p->wins[p->win];
    const double D = span->D;
    const double m = (double)ps->n * (p->obs_U ? 2 : 1), w = p->cfg.w_data;
    const impinn__factors fa = impinn__march_factors(p, p->win);
    const impinn__chain at = impinn__chain_of(p->dbase, (size_t)ps->cap, 1);
    double sum = 0.0;
    int i, sp;
    for (i = i0; i < i1; ++i) {
        const double psi = impinn__march_psi(p, ps->tau[i]);
        for (sp = 0; sp < 2; ++sp) {
            const double target = sp ? ps->b[i] : ps->a[i], scale = D * span->sigma[sp];
            const double X = impinn__ansatz(ps, i, sp, &at, (size_t)i, &fa, psi, 0).f;
            const double e = target == target ? (X - target) / scale : 0.0; /* NaN: not seen */
            sum += e * e;
            if (want_grad)
                IMPINN__OUT(ps, Ybar, 0, i, sp) =
                    (impinn_real)(w * 2.0 * e * psi * fa.A[sp] / (scale * m));
        }
    }
    return sum;
}

static impinn__pointset *impinn__set(impinn_pinn *p, int kind)
{
    return kind == IMPINN__SET_PDE  ? &p->pde
           : kind == IMPINN__SET_BC   ? &p->bc
           : kind == IMPINN__SET_DATA ? &p->dat
                                      : &p->ic;
}

/* Appends the chunks of one set to t (sliced PDE: whole slices, as many as fit in a chunk,
   at least one); returns their count. */
static int impinn__plan(impinn_pinn *p, int kind, impinn__task *t)
{
    const impinn__pointset *ps = impinn__set(p, kind);
    const int sliced = kind == IMPINN__SET_PDE && impinn__sliced(p);
    const int S = sliced ? p->cfg.mass_slices : 1;
    int n = 0, i0, i1, s0 = 0, s1 = 0;
    for (i0 = 0; i0 < ps->n; i0 = i1, s0 = s1, ++n) {
        if (sliced) {
            s1 = s0 + 1;
            while (s1 < S && impinn__slice_end(p, s1) - i0 <= p->chunk) ++s1;
            i1 = impinn__slice_end(p, s1 - 1);
        } else {
            i1 = ps->n - i0 < p->chunk ? ps->n : i0 + p->chunk;
        }
        t[n].kind = kind;
        t[n].i0 = i0;
        t[n].i1 = i1;
        t[n].s0 = s0;
        t[n].s1 = s1;
    }
    return n;
}

/* One chunk: forward, its loss terms, and (want_grad) backward into grad while its
   activations are still in cache. Returns the chunk's loss sum. */
static double impinn__run_task(impinn_pinn *p, impinn__work *wk, const impinn__task *t,
                               int want_grad, double lambda, impinn__causal_sums *acc,
                               impinn_real *grad)
{
    impinn__chunk ch;
    double sum, t0;
    ch.ps = impinn__set(p, t->kind);
    ch.i0 = t->i0;
    ch.n = t->i1 - t->i0;
    ch.nch = ch.ps->nch;
    impinn__forward(p, wk, &ch);
    t0 = impinn_seconds();
    if (t->kind == IMPINN__SET_PDE)
        sum = impinn__loss_pde(p, t->i0, t->i1, t->s0, t->s1, want_grad, lambda, acc);
    else if (t->kind == IMPINN__SET_BC)
        sum = impinn__loss_bc(p, t->i0, t->i1, want_grad);
    else if (t->kind == IMPINN__SET_DATA)
        sum = impinn__loss_data(p, t->i0, t->i1, want_grad);
    else
        sum = impinn__loss_ic(p, t->i0, t->i1, want_grad);
    wk->t.loss += impinn_seconds() - t0;
    if (want_grad) impinn__backward(p, wk, &ch, grad);
    return sum;
}

static double impinn__task_rows(impinn_pinn *p, const impinn__task *t)
{
    return (double)(t->i1 - t->i0) * impinn__set(p, t->kind)->nch;
}

IMPINN__INLINE void impinn__sum_block(int len, const impinn_real *IMPINN__NOALIAS src,
                                      impinn_real *IMPINN__NOALIAS dst)
{
    int j;
    for (j = 0; j < len; ++j) dst[j] += src[j];
}

/* The workspaces' times into the model's (summed over threads). */
static void impinn__merge_timings(impinn_pinn *p)
{
    int k;
    for (k = 0; k < p->nwork; ++k) {
        impinn_pinn_timings *a = &p->timing, *b = &p->work[k].t;
        a->features += b->features;
        a->gemm += b->gemm;
        a->jets += b->jets;
        a->loss += b->loss;
        memset(b, 0, sizeof *b);
    }
}

/* The mean over the ranks of the gradient and the loss terms: one call of the hook on
   [gradient, total, pde, pde_weighted, bc, ic, mass, 1], then a division by the summed 1s
   (which must be data_ranks). A failed hook leaves NaN losses and comm_status set, which
   impinn_pinn_step reports before anything is updated. */
static void impinn__allreduce(impinn_pinn *p, int want_grad, impinn_losses *L)
{
    enum { NF = IMPINN__REDUCE_TERMS - 1 }; /* the loss terms, then the 1 */
    const size_t P = want_grad ? p->n_params : 0, E = p->cfg.learn ? IMPINN__REDUCE_COEF : 0;
    double *buf = p->reduce_buf, *terms = p->reduce_buf + P, t0 = impinn_seconds(), inv;
    double *extra = terms + IMPINN__REDUCE_TERMS, *fields[NF];
    size_t i;
    int rc;
    fields[0] = &L->total;
    fields[1] = &L->pde;
    fields[2] = &L->pde_weighted;
    fields[3] = &L->bc;
    fields[4] = &L->ic;
    fields[5] = &L->mass;
    for (i = 0; i < P; ++i) buf[i] = p->grad[i];
    for (i = 0; i < NF; ++i) terms[i] = *fields[i];
    terms[NF] = 1.0;
    for (i = 0; i < E; ++i) extra[i] = i < IMPINN_COEF_COUNT ? p->coef_g[i] : L->data;
    rc = p->allreduce(p->allreduce_user, buf, P + IMPINN__REDUCE_TERMS + E);
    p->timing.communication += impinn_seconds() - t0;
    if (rc != 0 || terms[NF] != (double)p->cfg.data_ranks) {
        p->comm_status = rc != 0 ? IMPINN_ERR_IO : IMPINN_ERR_MISMATCH;
        if (rc != 0)
            snprintf(p->comm_message, sizeof p->comm_message,
                     "the allreduce hook returned %d", rc);
        else
            snprintf(p->comm_message, sizeof p->comm_message,
                     "the allreduce hook summed over %g ranks, but data_ranks = %d", terms[NF],
                     p->cfg.data_ranks);
        for (i = 0; i < NF; ++i) *fields[i] = NAN;
        return;
    }
    inv = 1.0 / terms[NF];
    for (i = 0; i < P; ++i) p->grad[i] = (impinn_real)(buf[i] * inv);
    for (i = 0; i < NF; ++i) *fields[i] = terms[i] * inv;
    for (i = 0; i < E; ++i) *(i < IMPINN_COEF_COUNT ? &p->coef_g[i] : &L->data) = extra[i] * inv;
}

IMPINN_DEF void impinn_pinn_losses(impinn_pinn *p, int want_grad, impinn_losses *out)
{
    enum { G = IMPINN_PINN_GROUPS };
    const impinn_pinn_config *c = &p->cfg;
    const size_t P = p->n_params;
    const int S = impinn__sliced(p) ? c->mass_slices : 1;
    impinn_losses L;
    impinn__causal_sums acc;
    double lambda = impinn__mass_weight_at(p, p->iteration), norm = 0.0, rows = 0, cum = 0, t0;
    double sums[4] = {0, 0, 0, 0}, pde_term, w_bc = 1.0, w_ic = 1.0; /* w: grad-norm weights */
    int nt = 0, npde = 0, first = 0, gb[G + 1], k, g, nth = 1;
    size_t i;
    if (c->march) impinn__pool_ready(p); /* the batch's U_k comes from the pools */
    memset(&L, 0, sizeof L);
    memset(&acc, 0, sizeof acc);
    acc.min_w = 1.0;
    if (want_grad) memset(p->grad, 0, P * sizeof(impinn_real));
    L.mass_weight = lambda;
    if (c->w_pde > 0.0 || lambda > 0.0) nt = npde = impinn__plan(p, IMPINN__SET_PDE, p->tasks);
    if (c->w_bc > 0.0 && p->bc.n > 0) nt += impinn__plan(p, IMPINN__SET_BC, p->tasks + nt);
    if (c->w_ic > 0.0 && p->ic.n > 0) nt += impinn__plan(p, IMPINN__SET_IC, p->tasks + nt);
    if (c->w_data > 0.0 && p->dat.n > 0) nt += impinn__plan(p, IMPINN__SET_DATA, p->tasks + nt);
    IMPINN_ASSERT(nt <= p->max_tasks);
    /* Causal weights need the slices before: those chunks run in order, alone (threads only
       inside each chunk), straight into p->grad. */
    if (c->causal_eps > 0.0) {
        for (k = 0; k < npde; ++k)
            p->task_sum[k] = impinn__run_task(p, &p->work[0], &p->tasks[k], want_grad, lambda,
                                              &acc, p->grad);
        first = npde;
    }
    /* The others in G groups of consecutive chunks of about equal rows (channels x points):
       group g holds the chunks whose middle row lies in [g, g + 1) * rows / G. */
    for (k = first; k < nt; ++k) rows += impinn__task_rows(p, &p->tasks[k]);
    for (g = 0, k = first; g < G; ++g) {
        gb[g] = k;
        while (k < nt && cum + 0.5 * impinn__task_rows(p, &p->tasks[k]) < rows * (g + 1) / G)
            cum += impinn__task_rows(p, &p->tasks[k++]);
    }
    gb[G] = nt;
#ifdef _OPENMP
    nth = omp_get_max_threads() < p->nwork ? omp_get_max_threads() : p->nwork;
#pragma omp parallel for schedule(dynamic, 1) num_threads(nth) if (nth > 1)
#endif
    for (g = 0; g < G; ++g) {
        impinn__causal_sums none;
#ifdef _OPENMP
        impinn__work *wk = &p->work[omp_get_thread_num()];
#else
        impinn__work *wk = &p->work[0];
#endif
        impinn_real *gg = p->ggrad + (size_t)g * P;
        int q;
        memset(&none, 0, sizeof none);
        none.min_w = 1.0;
        if (want_grad && gb[g] < gb[g + 1]) memset(gg, 0, P * sizeof(impinn_real));
        for (q = gb[g]; q < gb[g + 1]; ++q)
            p->task_sum[q] = impinn__run_task(p, wk, &p->tasks[q], want_grad, lambda, &none, gg);
    }
    (void)nth;
    t0 = impinn_seconds();
    if (want_grad) /* group gradients in group order */
        for (g = 0; g < G; ++g) {
            const impinn_real *gg = p->ggrad + (size_t)g * P;
            if (gb[g] == gb[g + 1]) continue;
            for (i = 0; i + IMPINN__VB <= P; i += IMPINN__VB)
                impinn__sum_block(IMPINN__VB, gg + i, p->grad + i);
            if (i < P) impinn__sum_block((int)(P - i), gg + i, p->grad + i);
        }
    for (k = 0; k < nt; ++k) sums[p->tasks[k].kind] += p->task_sum[k]; /* in chunk order */
    if (npde > 0) {
        L.pde = sums[IMPINN__SET_PDE] / p->pde.n;
        if (impinn__mass_on(p)) {
            double msum = 0.0;
            for (k = 0; k < S; ++k) msum += p->pde.a[k] * p->pde.a[k];
            L.mass = msum / S;
        }
        L.pde_weighted = c->causal_eps > 0.0 ? acc.weighted / S : L.pde;
    }
    L.causal_min = acc.min_w;
    if (p->bc.n > 0) L.bc = sums[IMPINN__SET_BC] / p->bc.n;
    if (p->ic.n > 0) L.ic = sums[IMPINN__SET_IC] / p->ic.n;
    if (p->dat.n > 0) L.data = sums[IMPINN__SET_DATA] / ((double)p->dat.n * (p->obs_U ? 2 : 1));
    if (p->cgrad && want_grad) { /* per-point coefficient gradients in point order */
        const size_t n = (size_t)p->pde.n;
        int cc;
        for (cc = 0; cc < IMPINN_COEF_COUNT; ++cc) {
            double g = 0.0;
            if (npde > 0 && (c->learn & IMPINN_LEARN(cc)))
                for (i = 0; i < n; ++i) g += p->cgrad[(size_t)cc * c->n_pde + i];
            p->coef_g[cc] = cc == IMPINN_COEF_EPS ? g : g * impinn__coef_value(p, cc);
        }
    }
    pde_term = L.pde_weighted;
    if (c->march && npde > 0) { /* the U and V halves, each with its grad-norm weight */
        double half[2] = {0, 0}, wh[2] = {0, 0};
        int lo = 0, hi, sl;
        for (sl = 0; sl < S; ++sl, lo = hi) {
            double q[2] = {0, 0};
            hi = impinn__slice_end(p, sl);
            for (k = lo; k < hi; ++k) {
                q[0] += p->pde.res[k] * p->pde.res[k];
                q[1] += p->pde.b[k] * p->pde.b[k];
            }
            for (g = 0; g < 2; ++g) {
                half[g] += q[g];
                if (c->causal_eps > 0.0 && hi > lo) wh[g] += p->pde.w[sl] * q[g] / (hi - lo) / S;
            }
        }
        for (g = 0; g < 2; ++g) {
            half[g] /= p->pde.n;
            if (c->causal_eps <= 0.0) wh[g] = half[g];
        }
        L.pde_u = half[0];
        L.pde_v = half[1];
        pde_term = p->gn_w[0] * wh[0] + p->gn_w[1] * wh[1];
        w_bc = p->gn_w[2];
        w_ic = p->gn_w[3];
    }
    L.total = c->w_pde * pde_term + c->w_bc * w_bc * L.bc + c->w_ic * w_ic * L.ic + lambda * L.mass;
    L.total += c->w_data * L.data;
    p->timing.optimizer += impinn_seconds() - t0;
    p->comm_status = IMPINN_OK;
    if (p->allreduce) impinn__allreduce(p, want_grad, &L);
    t0 = impinn_seconds();
    if (want_grad) {
        for (i = 0; i < P; ++i) norm += (double)p->grad[i] * p->grad[i];
        L.grad_norm = sqrt(norm);
    }
    p->timing.optimizer += impinn_seconds() - t0;
    impinn__merge_timings(p);
    if (out) *out = L;
}

/* --- optimizer and trainer ---------------------------------------------------------------- */

static double impinn__lr_at(const impinn_pinn *p, int64_t it)
{
    const impinn_pinn_config *c = &p->cfg;
    double warm = c->warmup_iters > 0 && it < c->warmup_iters
                      ? (double)(it + 1) / (double)c->warmup_iters
                      : 1.0;
    return c->lr * warm *
           pow(c->decay_rate, (double)it / ((double)c->decay_steps * p->decay_stretch)) *
           p->lr_scale;
}

/* Adam with bias correction: m = b1 m + (1 - b1) g, v = b2 v + (1 - b2) g^2,
   theta -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps), t = iteration + 1, for the
   parameters [i0, i1). */
static void impinn__adam_range(impinn_pinn *p, double lr, double gscale, size_t i0, size_t i1)
{
    const impinn_pinn_config *c = &p->cfg;
    const double t = (double)(p->iteration + 1);
    const double bc1 = 1.0 - pow(c->beta1, t), bc2 = 1.0 - pow(c->beta2, t);
    const double b1 = c->beta1, b2 = c->beta2, eps = c->adam_eps;
    size_t i;
    for (i = i0; i < i1; ++i) {
        double g = p->grad[i] * gscale, r = p->adam_sqrt_v[i];
        double m = b1 * p->adam_m[i] + (1.0 - b1) * g;
        double v = b2 * r * r + (1.0 - b2) * g * g;
        p->adam_m[i] = (impinn_real)m;
        p->adam_sqrt_v[i] = (impinn_real)sqrt(v); /* sqrt(v): v overflows float once |g| > 5.8e20 */
        p->params[i] -= (impinn_real)(lr * (m / bc1) / (sqrt(v / bc2) + eps));
    }
}

static void impinn__adam(impinn_pinn *p, double lr, double gscale)
{
    impinn__adam_range(p, lr, gscale, 0, p->n_params);
}

/* SOAP's factors to zero and its bases to the identity (no-op without SOAP). */
static void impinn__soap_reset(impinn_pinn *p)
{
    impinn_real *at = p->soap;
    int l, o, i, k;
    if (!p->soap) return;
    memset(p->soap, 0, p->soap_n * sizeof(impinn_real));
    for (l = 0; l <= p->cfg.depth; ++l) {
        impinn__layer_shape(&p->cfg, l, &o, &i);
        at += (size_t)o * o + (size_t)i * i; /* past L and R */
        for (k = 0; k < o; ++k) at[(size_t)k * o + k] = 1;
        at += (size_t)o * o;
        for (k = 0; k < i; ++k) at[(size_t)k * i + k] = 1;
        at += (size_t)i * i;
    }
}

/* One power step towards the eigenbasis of the symmetric n x n factor A: Q <- orth(P),
   P = (A + delta I) Q, delta = 1e-5 max_i A_ii, by block classical Gram-Schmidt with
   reorthogonalisation (CGS2): each block of 32 columns of P is projected off the finished
   columns twice through IMPINN_GEMM, then made orthonormal within itself in double (each
   column projected out twice). The shift has A's eigenvectors and keeps the old basis
   vectors where A is (nearly) singular, so no column of P vanishes unless A = 0; one that
   does is replaced by the old basis vector, or a unit vector, made orthogonal to every
   column before it. P, Q0, B: n^2 reals of scratch; c: n^2 doubles. */
static void impinn__soap_orth(int n, const impinn_real *A, impinn_real *Q, impinn_real *P,
                              impinn_real *Q0, impinn_real *B, double *c)
{
    enum { NB = 32 };
    int a0, a, b, k, cand, pass;
    double scale = 0.0, delta = 0.0;
    for (k = 0; k < n; ++k)
        if (A[(size_t)k * n + k] > delta) delta = A[(size_t)k * n + k];
    delta *= 1e-5;
    memcpy(Q0, Q, (size_t)n * n * sizeof(impinn_real));
    for (k = 0; k < n * n; ++k) P[k] = (impinn_real)(delta * Q[k]);
    IMPINN_GEMM(0, 0, n, n, n, (impinn_real)1, A, n, Q, n, (impinn_real)1, P, n);
    for (k = 0; k < n * n; ++k)
        if (fabs(P[k]) > scale) scale = fabs(P[k]);
    for (a0 = 0; a0 < n; a0 += NB) {
        const int nb = n - a0 < NB ? n - a0 : NB;
        for (pass = 0; pass < 2 && a0 > 0; ++pass) { /* P_blk -= Q_done (Q_done^T P_blk) */
            IMPINN_GEMM(1, 0, a0, nb, n, (impinn_real)1, Q, n, P + a0, n, (impinn_real)0, B, nb);
            IMPINN_GEMM(0, 0, n, nb, a0, (impinn_real)-1, Q, n, B, nb, (impinn_real)1, P + a0, n);
        }
        for (a = a0; a < a0 + nb; ++a) {
            double *ca = c + (size_t)a * n;
            for (cand = 0; cand <= n + 1; ++cand) {
                double nr = 0.0, floor_ = cand == 0 ? 1e-7 * scale : 1e-3;
                const int lo = cand == 0 ? a0 : 0; /* a candidate: against every earlier one */
                for (k = 0; k < n; ++k)
                    ca[k] = cand == 0 ? P[(size_t)k * n + a]
                            : cand == 1 ? Q0[(size_t)k * n + a]
                                        : (double)(k == cand - 2);
                for (pass = 0; pass < 2; ++pass)
                    for (b = lo; b < a; ++b) {
                        const double *cb = c + (size_t)b * n;
                        double d = 0.0;
                        for (k = 0; k < n; ++k) d += ca[k] * cb[k];
                        for (k = 0; k < n; ++k) ca[k] -= d * cb[k];
                    }
                for (k = 0; k < n; ++k) nr += ca[k] * ca[k];
                nr = sqrt(nr);
                if (nr > floor_ && nr > 0.0) {
                    for (k = 0; k < n; ++k) ca[k] /= nr;
                    break;
                }
            }
            for (k = 0; k < n; ++k) Q[(size_t)k * n + a] = (impinn_real)ca[k];
        }
    }
}

/* SOAP (impinn_pinn_config, "SOAP"): per weight matrix, the factors, every soap_every
   iterations the bases, then Adam in the rotated basis; biases by Adam. gscale multiplies
   the gradient (clipping). Deterministic: fixed-order GEMMs and loops. */
static void impinn__soap(impinn_pinn *p, double lr, double gscale)
{
    const impinn_pinn_config *c = &p->cfg;
    const double t = (double)(p->iteration + 1);
    const double bc1 = 1.0 - pow(c->beta1, t), bc2 = 1.0 - pow(c->beta2, t);
    const double b1 = c->beta1, b2 = c->beta2, eps = c->adam_eps;
    const impinn_real bs = (impinn_real)c->soap_beta, ob = (impinn_real)(1.0 - c->soap_beta);
    const int refresh = p->iteration % c->soap_every == 0;
    impinn_real *at = p->soap, *T = p->soap_tmp, *Gs = T + p->soap_big;
    impinn_real *Gp = Gs + p->soap_big, *Mp = Gp + p->soap_big;
    int l, o, in;
    size_t k;
    for (l = 0; l <= c->depth; ++l) {
        const size_t off = p->offset[l];
        impinn_real *L, *R, *QL, *QR, *M = p->adam_m + off, *S = p->adam_sqrt_v + off;
        size_t nw;
        impinn__layer_shape(c, l, &o, &in);
        nw = (size_t)o * in;
        L = at;
        R = L + (size_t)o * o;
        QL = R + (size_t)in * in;
        QR = QL + (size_t)o * o;
        at = QR + (size_t)in * in;
        for (k = 0; k < nw; ++k) Gs[k] = (impinn_real)(p->grad[off + k] * gscale);
        IMPINN_GEMM(0, 1, o, o, in, ob, Gs, in, Gs, in, bs, L, o);  /* L = b L + (1-b) G G^T */
        IMPINN_GEMM(1, 0, in, in, o, ob, Gs, in, Gs, in, bs, R, in); /* R = b R + (1-b) G^T G */
        if (refresh) { /* Gp, Mp are free until the rotations below */
            impinn__soap_orth(o, L, QL, T, Gp, Mp, p->soap_orth);
            impinn__soap_orth(in, R, QR, T, Gp, Mp, p->soap_orth);
        }
        for (k = 0; k < nw; ++k) M[k] = (impinn_real)(b1 * M[k] + (1.0 - b1) * Gs[k]);
        /* G' = QL^T G QR and m' = QL^T M QR */
        IMPINN_GEMM(1, 0, o, in, o, (impinn_real)1, QL, o, Gs, in, (impinn_real)0, T, in);
        IMPINN_GEMM(0, 0, o, in, in, (impinn_real)1, T, in, QR, in, (impinn_real)0, Gp, in);
        IMPINN_GEMM(1, 0, o, in, o, (impinn_real)1, QL, o, M, in, (impinn_real)0, T, in);
        IMPINN_GEMM(0, 0, o, in, in, (impinn_real)1, T, in, QR, in, (impinn_real)0, Mp, in);
        for (k = 0; k < nw; ++k) { /* Adam's step in the rotated basis, into Mp */
            double g = Gp[k], r = S[k];
            double v = b2 * r * r + (1.0 - b2) * g * g;
            S[k] = (impinn_real)sqrt(v);
            Mp[k] = (impinn_real)((Mp[k] / bc1) / (sqrt(v / bc2) + eps));
        }
        /* the step QL m'' QR^T, into Gp */
        IMPINN_GEMM(0, 0, o, in, o, (impinn_real)1, QL, o, Mp, in, (impinn_real)0, T, in);
        IMPINN_GEMM(0, 1, o, in, in, (impinn_real)1, T, in, QR, in, (impinn_real)0, Gp, in);
        for (k = 0; k < nw; ++k) p->params[off + k] -= (impinn_real)(lr * Gp[k]);
        impinn__adam_range(p, lr, gscale, off + nw, off + nw + (size_t)o); /* the bias */
    }
}


static void impinn__snapshot(impinn_pinn *p, int restore)
{
    size_t bytes = p->n_params * sizeof(impinn_real);
    if (restore) {
        memcpy(p->params, p->snap_params, bytes);
        memcpy(p->adam_m, p->snap_m, bytes);
        memcpy(p->adam_sqrt_v, p->snap_sqrt_v, bytes);
        p->iteration = p->snap_iteration;
        p->win_iter = p->snap_win_iter;
        if (p->cfg.learn) {
            memcpy(p->coef_x, p->snap_coef[0], sizeof p->coef_x);
            memcpy(p->coef_m, p->snap_coef[1], sizeof p->coef_m);
            memcpy(p->coef_v, p->snap_coef[2], sizeof p->coef_v);
            p->coef_steps = p->snap_coef_steps;
            impinn__coef_apply(p);
        }
    } else {
        memcpy(p->snap_params, p->params, bytes);
        memcpy(p->snap_m, p->adam_m, bytes);
        memcpy(p->snap_sqrt_v, p->adam_sqrt_v, bytes);
        p->snap_iteration = p->iteration;
        p->snap_win_iter = p->win_iter;
        memcpy(p->snap_coef[0], p->coef_x, sizeof p->coef_x);
        memcpy(p->snap_coef[1], p->coef_m, sizeof p->coef_m);
        memcpy(p->snap_coef[2], p->coef_v, sizeof p->coef_v);
        p->snap_coef_steps = p->coef_steps;
    }
}

/* Adam on the learned coefficients' coordinates, in windows that hold observations only:
   elsewhere nothing ties them to the data, and the free network could absorb any value.
   Each coordinate is then clamped to its range (impinn_coef_range). */
static void impinn__coef_adam(impinn_pinn *p)
{
    const impinn_pinn_config *c = &p->cfg;
    double t, bc1, bc2;
    int k;
    if (!c->learn || p->dat.n == 0 || c->coef_lr <= 0.0) return;
    t = (double)++p->coef_steps;
    bc1 = 1.0 - pow(c->beta1, t);
    bc2 = 1.0 - pow(c->beta2, t);
    for (k = 0; k < IMPINN_COEF_COUNT; ++k) {
        const double g = p->coef_g[k];
        if (!(c->learn & IMPINN_LEARN(k))) continue;
        p->coef_m[k] = c->beta1 * p->coef_m[k] + (1.0 - c->beta1) * g;
        p->coef_v[k] = c->beta2 * p->coef_v[k] + (1.0 - c->beta2) * g * g;
        p->coef_x[k] = impinn__fit_clamp(
            k, p->coef_x[k] - c->coef_lr * (p->coef_m[k] / bc1) /
                                  (sqrt(p->coef_v[k] / bc2) + c->adam_eps));
    }
    impinn__coef_apply(p);
}

/* Grad-norm weights on the current batch: the gradient of each active term alone (unit
   weights), w_i = (sum_j |g_j|) / (n |g_i|) clamped to [0.1, 10], blended into gn_w with the
   momentum. A term
   whose gradient is zero or not finite keeps its weight. */
static void impinn__gradnorm(impinn_pinn *p)
{
    const impinn_pinn_config *c = &p->cfg;
    double norm[4] = {0, 0, 0, 0}, keep[4], sum = 0.0, m = c->gradnorm_momentum;
    int active[4], t, n = 0;
    active[0] = active[1] = c->w_pde > 0.0;
    active[2] = c->w_bc > 0.0 && c->n_bc > 0;
    active[3] = !c->hard_ic && c->w_ic > 0.0 && c->n_ic > 0;
    memcpy(keep, p->gn_w, sizeof keep);
    for (t = 0; t < 4; ++t) p->gn_w[t] = 1.0;
    for (t = 0; t < 4; ++t) {
        impinn_losses L;
        if (!active[t]) continue;
        p->term_mask = 1 << t;
        impinn_pinn_losses(p, 1, &L);
        norm[t] = L.grad_norm;
        if (impinn__finite(norm[t]) && norm[t] > 0.0) {
            sum += norm[t];
            ++n;
        } else {
            active[t] = 0;
        }
    }
    p->term_mask = -1;
    memcpy(p->gn_w, keep, sizeof keep);
    for (t = 0; t < 4 && n > 0; ++t)
        if (active[t]) {
            double w = sum / (n * norm[t]);
            w = w < 0.1 ? 0.1 : w > 10.0 ? 10.0 : w;
            p->gn_w[t] = m * p->gn_w[t] + (1.0 - m) * w;
        }
}

/* The progress line at the current iteration: iterations a second since the last line, and
   the target and ETA while impinn_pinn_train runs to one (a target past 2^40 means "until
   stopped": none). */
static void impinn__progress_line(impinn_pinn *p, const impinn_losses *L)
{
    const double now = impinn_seconds();
    const int64_t it = p->iteration, target = p->log_target;
    const double rate = now > p->log_t0 ? (double)(it - p->log_it0) / (now - p->log_t0) : 0.0;
    char etas[32] = "", goal[32] = "";
    if (target > 0 && target < ((int64_t)1 << 40)) {
        const double eta = rate > 0 && target > it ? (double)(target - it) / rate : 0.0;
        snprintf(etas, sizeof etas, "  ETA %d:%02d", (int)(eta / 60), (int)eta % 60);
        snprintf(goal, sizeof goal, "/%lld", (long long)target);
    }
    p->log_t0 = now;
    p->log_it0 = it;
    if (p->cfg.march) {
        const impinn__span *span = &p->wins[p->win];
        char coefs[160] = "";
        int c, n = 0;
        for (c = 0; c < IMPINN_COEF_COUNT && p->cfg.learn; ++c) /* the estimates, when learned */
            if ((p->cfg.learn & IMPINN_LEARN(c)) && n >= 0 && n < (int)sizeof coefs)
                n += snprintf(coefs + n, sizeof coefs - (size_t)n, "%s%s %.5g", n ? " " : "  ",
                              impinn__coef_names[c], impinn_scene_coef(&p->scene, c));
        if (p->n_obs && n >= 0 && n < (int)sizeof coefs)
            snprintf(coefs + n, sizeof coefs - (size_t)n, "  data %.3e (%d)", L->data, p->dat.n);
        impinn__log(p->cfg.log_fn, p->cfg.log_user,
                "impinn: it %lld%s  window %d/%d [%g, %g] it %lld  loss %.3e  pde U %.3e  "
                "V %.3e  bc %.3e  ic %.3e  w %.3g %.3g %.3g  causal min %.3f  lr %.2e  "
                "%.1f it/s%s%s",
                (long long)it, goal, p->win + 1, p->nwin, span->e, span->e + span->D,
                (long long)p->win_iter, L->total, L->pde_u, L->pde_v, L->bc, L->ic, p->gn_w[0],
                p->gn_w[1], p->gn_w[2], L->causal_min, L->lr, rate, etas, coefs);
        return;
    }
    impinn__log(p->cfg.log_fn, p->cfg.log_user,
            "impinn: it %lld%s  loss %.3e  pde %.3e  bc %.3e  ic %.3e  mass %.3e (x%.3g)  "
            "lr %.2e  %.2f it/s%s",
            (long long)it, goal, L->total, L->pde, L->bc, L->ic, L->mass, L->mass_weight, L->lr,
            rate, etas);
}

IMPINN_DEF impinn_result impinn_pinn_step(impinn_pinn *p, impinn_losses *out, impinn_error *err)
{
    impinn_losses L;
    impinn_error local; /* the rollback's message for the log when the caller passes no err */
    double scale = 1.0, t0 = impinn_seconds(), t1;
    int64_t it = p->iteration;
    if (!err) err = &local;
    if (p->log_t0 == 0.0) { /* the first step: the progress rate counts from here */
        p->log_t0 = t0;
        p->log_it0 = it;
    }
    if (p->cfg.data_ranks > 1 && !p->allreduce)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_step: data_ranks = %d but no allreduce hook is set "
                            "(impinn_pinn_set_parallel)", p->cfg.data_ranks);
    if (p->cfg.learn && p->obs_crc && !p->obs)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_step: the model learns from observations: attach them "
                            "again after loading (impinn_pinn_set_observations)");
    if (p->cfg.march && p->cfg.march_iters > 0 && p->win_iter >= p->cfg.march_iters &&
        p->win + 1 < p->nwin) {
        impinn_result r = impinn_pinn_next_window(p, err);
        if (r != IMPINN_OK) return r;
    }
    impinn_pinn_sample(p);
    if (p->cfg.march && p->cfg.gradnorm_every > 0 && p->win_iter % p->cfg.gradnorm_every == 0)
        impinn__gradnorm(p);
    p->pseudo_inv = p->cfg.march && p->cfg.pseudo_tau > 0 ? 1.0 / p->cfg.pseudo_tau : 0.0;
    impinn_pinn_losses(p, 1, &L); /* the training gradient: the loss's, with the pseudo term */
    p->pseudo_inv = 0.0;
    if (p->comm_status != IMPINN_OK) { /* nothing updated; every rank sees its own failure */
        if (out) *out = L;
        return impinn__fail(err, p->comm_status, "iteration %lld: %s", (long long)it,
                            p->comm_message);
    }
    t1 = impinn_seconds();
    if (p->test_nan_at >= 0 && it == p->test_nan_at && !p->nan_injected) {
        p->nan_injected = 1;
        p->grad[0] = (impinn_real)NAN;
        L.grad_norm = NAN;
    }
    L.lr = impinn__lr_at(p, p->cfg.march ? p->win_iter : it);
    if (out) *out = L;
    if (p->cfg.learn) {
        int k;
        for (k = 0; k < IMPINN_COEF_COUNT; ++k)
            if (!impinn__finite(p->coef_g[k])) L.grad_norm = NAN;
    }
    if (!impinn__finite(L.total) || !impinn__finite(L.grad_norm)) {
        /* Never let NaN/Inf reach the weights: back to the state before the last update. */
        int64_t back = p->snap_iteration;
        impinn__snapshot(p, 1);
        p->lr_scale *= 0.5;
        p->timing.optimizer += impinn_seconds() - t1;
        p->timing.total += impinn_seconds() - t0;
        p->timing.steps++;
        if (++p->consecutive_rollbacks > p->cfg.max_rollbacks)
            return impinn__fail(err, IMPINN_ERR_DIVERGED,
                                "training diverged: %d consecutive non-finite iterations "
                                "(last at iteration %lld)",
                                p->consecutive_rollbacks, (long long)it);
        /* lr_scale is 2^-(rollbacks so far): a power of two, so the comparison is exact */
        if (p->lr_scale < ldexp(1.0, -p->cfg.max_total_rollbacks))
            return impinn__fail(err, IMPINN_ERR_DIVERGED,
                                "training diverged: more than max_total_rollbacks = %d "
                                "rollbacks in all (last at iteration %lld); the learning rate "
                                "is down to %g of its schedule",
                                p->cfg.max_total_rollbacks, (long long)it, p->lr_scale);
        impinn__fail(err, IMPINN_ERR_NUMERIC,
                     "iteration %lld: non-finite loss or gradient; rolled back to iteration "
                     "%lld, learning rate scaled to %g",
                     (long long)it, (long long)back, p->lr_scale);
        if (p->cfg.log_every > 0) impinn__log(p->cfg.log_fn, p->cfg.log_user, "impinn: %s",
                                              err->message);
        p->log_t0 = impinn_seconds(); /* the next line's rate from the rolled-back state */
        p->log_it0 = p->iteration;
        return IMPINN_ERR_NUMERIC;
    }
    p->consecutive_rollbacks = 0;
    impinn__snapshot(p, 0);
    if (p->cfg.clip_norm > 0.0 && L.grad_norm > p->cfg.clip_norm)
        scale = p->cfg.clip_norm / L.grad_norm;
    if (p->soap) impinn__soap(p, L.lr, scale);
    else impinn__adam(p, L.lr, scale);
    impinn__coef_adam(p);
    p->iteration++;
    p->win_iter++;
    p->timing.optimizer += impinn_seconds() - t1;
    p->timing.total += impinn_seconds() - t0;
    p->timing.steps++;
    if (p->cfg.log_every > 0 && p->iteration % p->cfg.log_every == 0)
        impinn__progress_line(p, &L);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_pinn_train(impinn_pinn *p, int64_t iterations,
                                           impinn_progress_fn callback, void *user,
                                           impinn_error *err)
{
    const double t0 = impinn_seconds();
    const int every = p->cfg.log_every;
    impinn_result r = IMPINN_OK;
    if (iterations < 0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_train: iterations < 0");
    p->log_target = iterations;
    while (p->iteration < iterations) {
        impinn_progress pr;
        r = impinn_pinn_step(p, &pr.losses, err); /* it logs its lines and rollbacks */
        if (r != IMPINN_OK && r != IMPINN_ERR_NUMERIC) break; /* NUMERIC: rolled back */
        pr.iteration = p->iteration;
        pr.target = iterations;
        pr.seconds = impinn_seconds() - t0;
        pr.rolled_back = r != IMPINN_OK;
        if (every > 0 && p->iteration == iterations && iterations % every != 0)
            impinn__progress_line(p, &pr.losses); /* the last one, off the log_every grid */
        r = IMPINN_OK;
        if (callback && callback(&pr, user)) {
            r = impinn__fail(err, IMPINN_ERR_INTERRUPTED,
                             "training stopped by the callback at iteration %lld",
                             (long long)p->iteration);
            break;
        }
    }
    p->log_target = 0;
    if (r == IMPINN_OK) impinn__ok(err);
    return r;
}


/* --- time-marching ------------------------------------------------------------------------ */

IMPINN_DEF double impinn_march_edge(const impinn_pinn_config *c, double T, int k)
{
    double e = 0.0, len = c->march_first;
    int j;
    for (j = 0; j < k && e < T * (1.0 - 1e-12); ++j) {
        e += len < c->march_max ? len : c->march_max;
        len *= c->march_growth;
        if (len > c->march_max) len = c->march_max;
    }
    return e < T * (1.0 - 1e-12) ? e : T; /* an edge within round-off of T is T */
}

#define IMPINN__MAX_WINDOWS 65536

/* Windows that cover [0, T] (the edges of impinn_march_edge in one pass); more than
   IMPINN__MAX_WINDOWS gives IMPINN__MAX_WINDOWS + 1. */
static int impinn__march_count(const impinn_pinn_config *c, double T)
{
    double e = 0.0, len = c->march_first;
    int k = 0;
    while (e < T * (1.0 - 1e-12) && k <= IMPINN__MAX_WINDOWS) {
        e += len < c->march_max ? len : c->march_max;
        len *= c->march_growth;
        if (len > c->march_max) len = c->march_max;
        ++k;
    }
    return k;
}

/* Second-order jets in (u, v): value, d_u, d_v, d_uu, d_uv, d_vv. */
typedef struct impinn__jet {
    double f, u, v, uu, uv, vv;
} impinn__jet;

static impinn__jet impinn__jet_mul(impinn__jet a, impinn__jet b)
{
    impinn__jet r;
    r.f = a.f * b.f;
    r.u = a.u * b.f + a.f * b.u;
    r.v = a.v * b.f + a.f * b.v;
    r.uu = a.uu * b.f + 2.0 * a.u * b.u + a.f * b.uu;
    r.uv = a.uv * b.f + a.u * b.v + a.v * b.u + a.f * b.uv;
    r.vv = a.vv * b.f + 2.0 * a.v * b.v + a.f * b.vv;
    return r;
}

/* g(a) for a scalar function with g(a.f) = d0, g' = d1, g'' = d2. */
static impinn__jet impinn__jet_map(impinn__jet a, double d0, double d1, double d2)
{
    impinn__jet r;
    r.f = d0;
    r.u = d1 * a.u;
    r.v = d1 * a.v;
    r.uu = d2 * a.u * a.u + d1 * a.uu;
    r.uv = d2 * a.u * a.v + d1 * a.uv;
    r.vv = d2 * a.v * a.v + d1 * a.vv;
    return r;
}

static impinn__jet impinn__jet_axpb(impinn__jet a, double x, double b) /* x a + b */
{
    a.f = x * a.f + b;
    a.u *= x;
    a.v *= x;
    a.uu *= x;
    a.uv *= x;
    a.vv *= x;
    return a;
}

static impinn__jet impinn__jet_add(impinn__jet a, impinn__jet b)
{
    a.f += b.f;
    a.u += b.u;
    a.v += b.v;
    a.uu += b.uu;
    a.uv += b.uv;
    a.vv += b.vv;
    return a;
}

/* The scene's initial condition (impinn_initial_condition) with its jets in closed form. */
static void impinn__ic_jets(const impinn_scene *s, double u, double v, impinn__jet out[2])
{
    impinn__jet nU, nV, zero;
    double amp = s->ic_amplitude;
    int j;
    memset(&zero, 0, sizeof zero);
    nU = nV = zero;
    if (amp != 0.0) {
        for (j = 0; j < IMPINN_NOISE_MODES; ++j) {
            double a = IMPINN__PI * s->noise_pu[j], b = IMPINN__PI * s->noise_pv[j];
            double ca = cos(a * u), sa = sin(a * u), cb = cos(b * v), sb = sin(b * v);
            impinn__jet m;
            m.f = ca * cb;
            m.u = -a * sa * cb;
            m.v = -b * ca * sb;
            m.uu = -a * a * ca * cb;
            m.uv = a * b * sa * sb;
            m.vv = -b * b * ca * cb;
            nU = impinn__jet_add(nU, impinn__jet_axpb(m, s->noise_cU[j], 0.0));
            nV = impinn__jet_add(nV, impinn__jet_axpb(m, s->noise_cV[j], 0.0));
        }
    }
    nV = impinn__jet_axpb(impinn__jet_mul(nV, nV), amp, 0.0);
    if (s->ic == IMPINN_IC_NOISE) {
        out[0] = impinn__jet_axpb(nU, -amp, 1.0);
        out[1] = nV;
    } else {
        double r2 = s->ic_radius * s->ic_radius;
        impinn__jet keep = zero, w;
        keep.f = 1.0;
        for (j = 0; j < s->ic_count; ++j) {
            double du = u - s->seed_u[j], dv = v - s->seed_v[j], th;
            impinn__jet q;
            q.f = (du * du + dv * dv - r2) / (0.5 * r2);
            q.u = 2.0 * du / (0.5 * r2);
            q.v = 2.0 * dv / (0.5 * r2);
            q.uu = q.vv = 2.0 / (0.5 * r2);
            q.uv = 0.0;
            th = tanh(q.f); /* 1 - w_j = (1 + tanh q) / 2 */
            keep = impinn__jet_mul(keep, impinn__jet_map(q, 0.5 * (1.0 + th), 0.5 * (1.0 - th * th),
                                                         -th * (1.0 - th * th)));
        }
        w = impinn__jet_axpb(keep, -1.0, 1.0);
        out[0] = impinn__jet_add(impinn__jet_axpb(w, -0.5, 1.0), impinn__jet_axpb(nU, amp, 0.0));
        out[1] = impinn__jet_add(impinn__jet_axpb(w, 0.25, 0.0), nV);
    }
}

/* Delta_M of a jet at point i of a set with geometry: g^ij f_ij - (cu f_u + cv f_v). */
static double impinn__jet_lap(const impinn__jet *f, const impinn__pointset *ps, int i)
{
    return ps->gi11[i] * f->uu + 2.0 * ps->gi12[i] * f->uv + ps->gi22[i] * f->vv -
           (ps->cu[i] * f->u + ps->cv[i] * f->v);
}

/* Copy the geometry of points idx[0..n) (or src points [i0, i0 + n) when idx is NULL) of src
   into dst points [0, n). */
static void impinn__gather(impinn__pointset *dst, const impinn__pointset *src, const int *idx,
                           int i0, int n)
{
    double *const d[] = {dst->u, dst->v, dst->gi11, dst->gi12, dst->gi22, dst->cu, dst->cv,
                         dst->sqrt_g, dst->F, dst->a, dst->b};
    const double *const sr[] = {src->u, src->v, src->gi11, src->gi12, src->gi22, src->cu,
                                src->cv, src->sqrt_g, src->F, src->a, src->b};
    size_t f;
    int i;
    for (f = 0; f < sizeof d / sizeof d[0]; ++f)
        for (i = 0; i < n; ++i) d[f][i] = sr[f][idx ? idx[i] : i0 + i];
    dst->curved = src->curved;
}

/* Window k's edge e_k and length D_k, from the configuration. */
static void impinn__span_place(impinn_pinn *p, int k)
{
    impinn__span *span = &p->wins[k];
    span->e = impinn_march_edge(&p->cfg, p->scene.T, k);
    span->D = impinn_march_edge(&p->cfg, p->scene.T, k + 1) - span->e;
}

/* sigma of window k from its initial state: RMS over the pool of Du Delta_M U_k + R_U (and V),
   floored at 1e-4 per time unit (a state at rest still gives finite residuals). */
static void impinn__march_scales(impinn_pinn *p, int k)
{
    const impinn_scene *s = &p->scene;
    const int n = p->pool.n;
    const impinn__chain pool = impinn__pool_chain(p, 0);
    double su = 0.0, sv = 0.0;
    impinn__span *span = &p->wins[k];
    int i;
    for (i = 0; i < n; ++i) {
        const size_t q = (size_t)i;
        double fu, fv;
        const double U = impinn__chain_get(&pool, 0, 0, q), V = impinn__chain_get(&pool, 1, 0, q);
        impinn__gs_rates(s->Du * impinn__chain_get(&pool, 0, 3, q),
                         s->Dv * impinn__chain_get(&pool, 1, 3, q), U, V, p->pool.F[i], s->k,
                         &fu, &fv);
        su += fu * fu;
        sv += fv * fv;
        if (p->pcdf) { /* |rates| for front sampling, scaled below */
            p->psw[i] = fabs(fu);
            p->pcdf[i] = fabs(fv);
        }
    }
    su = sqrt(su / n);
    sv = sqrt(sv / n);
    impinn__span_place(p, k);
    span->sigma[0] = su > 1e-4 ? su : 1e-4;
    span->sigma[1] = sv > 1e-4 ? sv : 1e-4;
    if (p->pcdf) { /* front sampling: rho_i = |rate_U| / sigma_U + |rate_V| / sigma_V */
        const double f = p->cfg.march_focus;
        double total = 0.0, run = 0.0;
        for (i = 0; i < n; ++i) {
            p->psw[i] = p->psw[i] / span->sigma[0] + p->pcdf[i] / span->sigma[1];
            total += p->psw[i];
        }
        for (i = 0; i < n; ++i) { /* P_i = (1 - f) / n + f rho_i / sum rho; w_i = 1 / (n P_i) */
            double pr = (1.0 - f) / n + (total > 0.0 ? f * p->psw[i] / total : f / n);
            run += pr;
            p->pcdf[i] = run;
            p->psw[i] = sqrt(1.0 / (n * pr));
        }
        for (i = 0; i < n; ++i) p->pcdf[i] /= run; /* exactly 1 at the end */
    }
}


/* Window j's network with the weights wts at the ps->n points of ps (their local times in
   ps->tau, their geometry for ps->nch channels), fed U_j from chain c (point i at column
   q0 + i); then U_j+1 = the ansatz at s = 1 into the chain, for every point when pwin is NULL,
   else for the points past window j (pwin[i] > j). N stays in ps's outputs. The one place a
   frozen window's weights are run. */
static void impinn__chain_window(impinn_pinn *p, impinn__pointset *ps, impinn__chain *c,
                                 size_t q0, int j, impinn_real *wts, const int *pwin)
{
    impinn_real *keep = p->params;
    const impinn__factors fa = impinn__march_factors(p, j);
    const int parts =
        (c->nc > 1 ? IMPINN__ANSATZ_GRAD : 0) | (c->nc > 3 ? IMPINN__ANSATZ_RATE : 0);
    impinn__chunk ch;
    int i, sp;
    if (ps->sx) impinn__state_gather(ps, c, NULL, q0);
    ch.ps = ps;
    ch.i0 = 0;
    ch.n = ps->n;
    ch.nch = ps->nch;
    p->params = wts;
    impinn__forward(p, &p->work[0], &ch);
    p->params = keep;
    for (i = 0; i < ps->n; ++i) {
        const size_t q = q0 + (size_t)i;
        if (pwin && pwin[i] <= j) continue;
        for (sp = 0; sp < 2; ++sp) {
            const impinn__fjet X = impinn__ansatz(ps, i, sp, c, q, &fa, 1.0, parts);
            const double val[4] = {X.f, X.u, X.v, X.lap};
            int comp;
            for (comp = 0; comp < c->nc; ++comp)
                c->at[((size_t)sp * c->nc + comp) * c->n + q] = val[comp];
        }
    }
}

/* U_k+1 = window k at s = 1 with the weights wts, at both pools (in place), in chunks of
   p->chunk points through p->inf, in pool order (deterministic). */
static void impinn__march_advance_base(impinn_pinn *p, int k, impinn_real *wts)
{
    impinn__pointset *inf = &p->inf;
    int set;
    for (set = 0; set < 2; ++set) {
        impinn__pointset *pool = set ? &p->bpool : &p->pool;
        impinn__chain c = impinn__pool_chain(p, set);
        const int n = pool->n, nch = set ? 3 : 5;
        int i0, i;
        for (i0 = 0; i0 < n; i0 += p->chunk) {
            int cnt = n - i0 < p->chunk ? n - i0 : p->chunk;
            impinn__gather(inf, pool, NULL, i0, cnt);
            for (i = 0; i < cnt; ++i) inf->tau[i] = 1.0;
            inf->n = cnt;
            inf->nch = nch;
            impinn__chain_window(p, inf, &c, (size_t)i0, k, wts, NULL);
        }
    }
    inf->nch = 5;
    impinn__merge_timings(p);
}

/* U_0 (the scene's initial condition) with its jets into chain c at the points [0, c->n) of
   ps (Delta_M from ps's geometry when c holds it). */
static void impinn__chain_ic(const impinn_scene *s, const impinn__pointset *ps, impinn__chain *c)
{
    size_t i;
    int sp;
    for (i = 0; i < c->n; ++i) {
        impinn__jet f[2];
        impinn__ic_jets(s, ps->u[i], ps->v[i], f);
        for (sp = 0; sp < 2; ++sp) {
            double *b = c->at + (size_t)sp * c->nc * c->n + i;
            b[0] = f[sp].f;
            if (c->nc > 1) {
                b[c->n] = f[sp].u;
                b[2 * c->n] = f[sp].v;
            }
            if (c->nc > 3) b[3 * c->n] = impinn__jet_lap(&f[sp], ps, (int)i);
        }
    }
}

/* U_0 with its jets at both pools. */
static void impinn__march_ic_base(impinn_pinn *p)
{
    impinn__chain pool = impinn__pool_chain(p, 0), bpool = impinn__pool_chain(p, 1);
    impinn__chain_ic(&p->scene, &p->pool, &pool);
    impinn__chain_ic(&p->scene, &p->bpool, &bpool);
}

/* U_k at the pools of a model loaded from a file with stored window scales (version 9): the
   frozen windows replayed over the pools with the operations of training, in the same order
   (each window's coefficients before its scales), so a resumed run is bit-identical. Deferred
   from loading to the first use of the pools (sampling, losses, the next window, a restore),
   which is why a loaded model predicts at once: a replay costs a forward pass over the pools
   per frozen window. */
static void impinn__pool_ready(impinn_pinn *p)
{
    int j;
    if (!p->pool_stale) return;
    p->pool_stale = 0;
    for (j = 0; j < p->win; ++j) {
        impinn__march_advance_base(p, j, p->wstore + (size_t)j * p->n_params);
        if (p->cfg.learn) impinn__coef_set(p, p->coef_at + (size_t)(j + 1) * IMPINN_COEF_COUNT);
        impinn__march_scales(p, j + 1);
    }
    if (p->cfg.learn) impinn__coef_apply(p); /* the current estimates */
}

/* Pools, window table and U_0: called by impinn_pinn_create for march = 1. The pools come
   from their own stream of the seed (Latin hypercube in (u, v); boundary points in turn on
   the four sides), so the model's RNG stream is the same as without marching. */
static impinn_result impinn__march_init(impinn_pinn *p, impinn_error *err)
{
    const impinn_pinn_config *c = &p->cfg;
    const int np = c->march_pool, nb = c->march_pool / 4 > 4 ? c->march_pool / 4 : 4;
    impinn_rng rng;
    impinn_result r;
    int i, ok;
    p->nwin = impinn__march_count(c, p->scene.T);
    if (p->nwin > IMPINN__MAX_WINDOWS)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "pinn.march_first: windows of %g (growth %g, at most %g) need more "
                            "than %d windows to reach T = %g", c->march_first, c->march_growth,
                            c->march_max, IMPINN__MAX_WINDOWS, p->scene.T);
    ok = impinn__pointset_alloc(&p->pool, np, 5) && impinn__pointset_alloc(&p->bpool, nb, 3);
    p->base = IMPINN__CAST(double *, impinn__calloc((size_t)np * 8, sizeof(double)));
    p->bbase = IMPINN__CAST(double *, impinn__calloc((size_t)nb * 6, sizeof(double)));
    p->pidx = IMPINN__CAST(int *, impinn__calloc((size_t)c->n_pde + 1, sizeof(int)));
    p->bidx = IMPINN__CAST(int *, impinn__calloc((size_t)c->n_bc + 1, sizeof(int)));
    p->wins = IMPINN__CAST(impinn__span *, impinn__calloc((size_t)p->nwin, sizeof *p->wins));
    p->wstore = IMPINN__CAST(impinn_real *,
                             impinn__calloc((size_t)p->nwin * p->n_params, sizeof(impinn_real)));
    p->pscr = IMPINN__CAST(double *, impinn__calloc((size_t)p->chunk * 9, sizeof(double)));
    p->pwin = IMPINN__CAST(int *, impinn__calloc((size_t)p->chunk, sizeof(int)));
    if (c->march_focus > 0.0) {
        p->pcdf = IMPINN__CAST(double *, impinn__calloc((size_t)np, sizeof(double)));
        p->psw = IMPINN__CAST(double *, impinn__calloc((size_t)np, sizeof(double)));
    }
    if (c->learn) {
        p->coef_at = IMPINN__CAST(double *, impinn__calloc((size_t)(p->nwin + 1) *
                                                               IMPINN_COEF_COUNT, sizeof(double)));
        p->pphi = IMPINN__CAST(double *, impinn__calloc((size_t)np, sizeof(double)));
        p->cgrad = IMPINN__CAST(double *, impinn__calloc((size_t)c->n_pde * IMPINN_COEF_COUNT,
                                                         sizeof(double)));
    }
    if (!ok || !p->base || !p->bbase || !p->pidx || !p->bidx || !p->wins || !p->wstore ||
        !p->pscr || !p->pwin || (c->march_focus > 0.0 && (!p->pcdf || !p->psw)) ||
        (c->learn && (!p->coef_at || !p->pphi || !p->cgrad)))
        return impinn__fail(err, IMPINN_ERR_NOMEM,
                            "impinn_pinn_create: out of memory for %d marching windows", p->nwin);
    impinn_rng_stream(&rng, c->seed, 0x706f6f6cu);
    p->pool.n = np;
    for (i = 0; i < np; ++i) p->pool.u[i] = (i + impinn_rng_uniform(&rng)) / np;
    for (i = np - 1; i > 0; --i) { /* pair the u strata with a random order of v strata */
        int j = (int)(impinn_rng_uniform(&rng) * (i + 1));
        double t = p->pool.u[i];
        p->pool.u[i] = p->pool.u[j];
        p->pool.u[j] = t;
    }
    for (i = 0; i < np; ++i) p->pool.v[i] = (i + impinn_rng_uniform(&rng)) / np;
    impinn__pointset_geometry(p, &p->pool);
    p->bpool.n = nb;
    for (i = 0; i < nb; ++i) {
        int side = i & 3;
        double sv = ((i >> 2) + impinn_rng_uniform(&rng)) / ((nb + 3) / 4);
        p->bpool.u[i] = side == 0 ? 0.0 : side == 1 ? 1.0 : sv;
        p->bpool.v[i] = side == 2 ? 0.0 : side == 3 ? 1.0 : sv;
    }
    impinn__pointset_geometry(p, &p->bpool);
    for (i = 0; i < nb; ++i) { /* conormal row: g^1j on u = 0, 1; g^2j on v = 0, 1 */
        int uside = (i & 3) < 2;
        p->bpool.a[i] = uside ? p->bpool.gi11[i] : p->bpool.gi12[i];
        p->bpool.b[i] = uside ? p->bpool.gi12[i] : p->bpool.gi22[i];
    }
    impinn__march_ic_base(p);
    if (c->learn && (r = impinn__coef_init(p, err)) != IMPINN_OK) return r;
    impinn__march_scales(p, 0);
    p->win = 0;
    p->win_iter = 0;
    return IMPINN_OK;
}

static void impinn__march_predict(impinn_pinn *p, int n, const double *uvt, int derivatives,
                                  impinn_prediction *out);

/* Whether an observation at time t belongs to window k = [e0, e1]: e0 < t <= e1, and window 0
   also takes t = 0 (every window edge within round-off of e1 counts as e1). */
static int impinn__in_window(double t, int k, double e0, double e1)
{
    return (t > e0 || (k == 0 && t == 0.0)) && t <= e1 * (1 + 1e-12);
}

/* The attached observations of window k = win (impinn__in_window),
   into p->dat with their local times, and U_k, V_k there from the frozen windows (the same
   operations as impinn_pinn_predict at t = e_k). */
static void impinn__data_window(impinn_pinn *p)
{
    impinn__pointset *ps = &p->dat;
    const impinn__span *span = &p->wins[p->win];
    const double e0 = span->e, e1 = span->e + span->D;
    double uvt[3 * 64];
    impinn_prediction pr[64];
    const int lim = p->chunk < 64 ? p->chunk : 64;
    size_t r;
    int i, j, cnt;
    ps->n = 0;
    for (r = 0; r < p->n_obs && ps->cap > 0; ++r) {
        const impinn_observation *o = p->obs + r;
        if (!impinn__in_window(o->t, p->win, e0, e1)) continue;
        if (ps->n == ps->cap) break; /* cannot happen: cap is the largest window's count */
        ps->u[ps->n] = o->u;
        ps->v[ps->n] = o->v;
        ps->tau[ps->n] = (o->t - e0) / span->D;
        ps->a[ps->n] = o->U;
        ps->b[ps->n] = o->V;
        ps->n++;
    }
    ps->curved = 0;
    for (i = 0; i < ps->n; i += cnt) {
        cnt = ps->n - i < lim ? ps->n - i : lim;
        for (j = 0; j < cnt; ++j) {
            uvt[3 * j] = ps->u[i + j];
            uvt[3 * j + 1] = ps->v[i + j];
            uvt[3 * j + 2] = e0;
        }
        impinn__march_predict(p, cnt, uvt, 0, pr);
        for (j = 0; j < cnt; ++j) {
            p->dbase[i + j] = pr[j].U; /* a chain of values (impinn__loss_data) */
            p->dbase[(size_t)ps->cap + i + j] = pr[j].V;
            if (ps->sx) impinn__state_values(ps, i + j, pr[j].U, pr[j].V);
        }
    }
}

IMPINN_DEF impinn_result impinn_pinn_set_observations(impinn_pinn *p,
                                                      const impinn_observations *obs,
                                                      impinn_error *err)
{
    impinn_observation *copy;
    impinn__pointset dat;
    impinn__task *tasks;
    double *task_sum, *dbase;
    size_t n = 0, r;
    uint32_t crc;
    int k, most = 0, chunks;
    if (!p || !obs || (obs->n && !obs->rows) || !p->cfg.march)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_set_observations: %s",
                            p && obs && p->cfg.march ? "no rows" : "NULL, or not a marching model");
    while (n < obs->n && obs->rows[n].t <= p->scene.T) ++n;
    crc = n ? impinn_crc32(obs->rows, n * sizeof *obs->rows) : 0;
    if (crc == 0) crc = 1; /* 0 means "none attached" */
    if (p->obs_crc && p->obs_crc != crc && p->iteration > 0)
        return impinn__fail(err, IMPINN_ERR_MISMATCH, "impinn_pinn_set_observations: the model "
                            "was trained with other observations (CRC %08x, these %08x)",
                            (unsigned)p->obs_crc, (unsigned)crc);
    for (k = 0; k < p->nwin; ++k) { /* the largest window's count sizes the set */
        const double e0 = impinn_march_edge(&p->cfg, p->scene.T, k);
        const double e1 = impinn_march_edge(&p->cfg, p->scene.T, k + 1);
        int cnt = 0;
        for (r = 0; r < n; ++r) cnt += impinn__in_window(obs->rows[r].t, k, e0, e1);
        if (cnt > most) most = cnt;
    }
    memset(&dat, 0, sizeof dat);
    chunks = (most + p->chunk - 1) / p->chunk;
    copy = IMPINN__CAST(impinn_observation *, impinn__calloc(n ? n : 1, sizeof *copy));
    dbase = IMPINN__CAST(double *, impinn__calloc((size_t)2 * (most ? most : 1), sizeof(double)));
    tasks = IMPINN__CAST(impinn__task *, impinn__calloc((size_t)(p->max_tasks + chunks),
                                                        sizeof(impinn__task)));
    task_sum = IMPINN__CAST(double *, impinn__calloc((size_t)(p->max_tasks + chunks),
                                                     sizeof(double)));
    if (!copy || !dbase || !tasks || !task_sum ||
        !impinn__pointset_alloc(&dat, most ? most : 1, 1) ||
        (p->pde.sx && !impinn__pointset_state_alloc(&dat))) {
        IMPINN_FREE(copy);
        IMPINN_FREE(dbase);
        IMPINN_FREE(tasks);
        IMPINN_FREE(task_sum);
        impinn__pointset_free(&dat);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pinn_set_observations: out of memory "
                            "for %zu observations", n);
    }
    if (n) memcpy(copy, obs->rows, n * sizeof *copy);
    IMPINN_FREE(p->obs);
    IMPINN_FREE(p->dbase);
    IMPINN_FREE(p->tasks);
    IMPINN_FREE(p->task_sum);
    impinn__pointset_free(&p->dat);
    p->obs = copy;
    p->n_obs = n;
    p->obs_U = obs->has_U;
    p->obs_crc = crc;
    p->dat = dat;
    p->dat.cap = most;
    p->dbase = dbase;
    p->tasks = tasks;
    p->task_sum = task_sum;
    p->max_tasks += chunks - p->data_chunks;
    p->data_chunks = chunks;
    impinn__data_window(p);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF void impinn_pinn_coefficients(const impinn_pinn *p, impinn_fit_report *out)
{
    double sum[IMPINN_COEF_COUNT] = {0}, sq[IMPINN_COEF_COUNT] = {0};
    int c, k, nd = 0;
    memset(out, 0, sizeof *out);
    out->learn = p->cfg.learn;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        out->estimate[c] = impinn_scene_coef(&p->scene, c);
        out->start[c] = p->coef_at ? p->coef_at[c] : out->estimate[c];
    }
    for (k = 0; k <= p->win && p->coef_at; ++k) { /* windows with data: their end values */
        const double e0 = p->wins[k].e, e1 = e0 + p->wins[k].D;
        const double *end = k < p->win ? p->coef_at + (size_t)(k + 1) * IMPINN_COEF_COUNT
                                       : out->estimate;
        size_t r;
        int seen = 0;
        for (r = 0; r < p->n_obs && !seen; ++r) seen = impinn__in_window(p->obs[r].t, k, e0, e1);
        if (!seen || (k == p->win && p->win_iter == 0)) continue;
        for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
            sum[c] += end[c];
            sq[c] += end[c] * end[c];
        }
        ++nd;
    }
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) { /* sqrt(var over data windows + travel^2) */
        const double travel = out->estimate[c] - out->start[c];
        double var = nd > 1 ? (sq[c] - sum[c] * sum[c] / nd) / (nd - 1) : NAN;
        if (!(out->learn & IMPINN_LEARN(c))) continue;
        out->spread[c] = out->spread_noise[c] = sqrt((var > 0.0 ? var : var == var ? 0.0 : NAN) +
                                                     travel * travel);
    }
    out->rms = NAN;
    out->iterations = (int)(p->iteration < 2147483647 ? p->iteration : 2147483647);
    for (k = 0; k <= p->win && p->coef_at && out->n_history < IMPINN_FIT_MAX_HISTORY; ++k)
        memcpy(out->history[out->n_history++], p->coef_at + (size_t)k * IMPINN_COEF_COUNT,
               sizeof out->history[0]);
    if (p->coef_at && out->n_history < IMPINN_FIT_MAX_HISTORY)
        memcpy(out->history[out->n_history++], out->estimate, sizeof out->estimate);
}

IMPINN_DEF impinn_result impinn_pinn_next_window(impinn_pinn *p, impinn_error *err)
{
    size_t bytes, i;
    if (!p || !p->cfg.march)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_next_window: %s",
                            p ? "the model is not marching (march = 0)" : "NULL model");
    if (p->win + 1 >= p->nwin)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_next_window: window %d of %d already ends at T = %g",
                            p->win, p->nwin, p->scene.T);
    for (i = 0; i < p->n_params; ++i)
        if (!impinn__finite(p->params[i]))
            return impinn__fail(err, IMPINN_ERR_NUMERIC,
                                "impinn_pinn_next_window: weight %zu is not finite", i);
    impinn__pool_ready(p);
    bytes = p->n_params * sizeof(impinn_real);
    memcpy(p->wstore + (size_t)p->win * p->n_params, p->params, bytes);
    impinn__march_advance_base(p, p->win, p->params);
    p->win++;
    p->win_iter = 0;
    if (p->cfg.learn) impinn__coef_mark(p, p->win);
    impinn__march_scales(p, p->win);
    impinn__data_window(p);
    impinn__snapshot(p, 0);
    impinn__ok(err);
    return IMPINN_OK;
}

/* impinn_pinn_rewind's changeable fields (its comment says why these). */
static int impinn__rewind_field(const char *name)
{
    static const char *const names[] = {
        "lr", "beta1", "beta2", "adam_eps", "decay_rate", "decay_steps", "warmup_iters",
        "decay_budget", "clip_norm", "w_pde", "w_bc", "w_ic", "gradnorm_momentum", "soap_beta",
        "pseudo_tau", "neumann_relax", "neumann_relax_from", "log_every", "max_rollbacks",
        "max_total_rollbacks"};
    size_t i;
    for (i = 0; i < sizeof names / sizeof names[0]; ++i)
        if (strcmp(names[i], name) == 0) return 1;
    return 0;
}

IMPINN_DEF impinn_result impinn_pinn_rewind(impinn_pinn *p, int k, const impinn_pinn_config *config,
                                            impinn_error *err)
{
    impinn_result r;
    if (!p || !p->cfg.march || p->cfg.learn)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_rewind: %s",
                            !p ? "NULL model"
                            : !p->cfg.march ? "the model is not marching (march = 0)"
                                            : "a model with learned coefficients cannot rewind");
    if (p->win < 1)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_rewind: the model is in window 0, no earlier one to "
                            "rewind to");
    if (k < 1 || k > p->win)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_rewind: window %d is not in 1 ... %d (the current one)",
                            k, p->win);
    if (config) {
        if ((r = impinn__check_config(config, err)) != IMPINN_OK) return r;
#define IMPINN__SAME(kind, f, def, paper, lo, hi, slot, since)                                 \
        if (config->f != p->cfg.f && !impinn__rewind_field(#f))                                \
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,                                      \
                                "impinn_pinn_rewind: pinn." #f " is fixed when the model is "  \
                                "created (%g, asked %g)", (double)p->cfg.f, (double)config->f);
        IMPINN__PINN_FIELDS(IMPINN__SAME)
#undef IMPINN__SAME
        if (config->seed != p->cfg.seed)
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "impinn_pinn_rewind: pinn.seed is fixed when the model is created");
        p->cfg = *config;
    }
    memcpy(p->params, p->wstore + (size_t)(k - 1) * p->n_params, p->n_params * sizeof(impinn_real));
    p->win = k;
    p->win_iter = 0;
    p->consecutive_rollbacks = 0;
    impinn__march_ic_base(p); /* the replay starts from U_0 */
    p->pool_stale = 1;
    impinn__data_window(p);
    impinn__snapshot(p, 0);
    impinn__ok(err);
    return IMPINN_OK;
}

/* The schedule's stretch for a window of `budget` iterations (config decay_budget). */
static void impinn__set_decay_stretch(impinn_pinn *p, double budget)
{
    const int ref = p->cfg.decay_budget;
    p->decay_stretch = ref > 0 && budget > ref ? budget / ref : 1.0;
}

/* impinn_pinn_march's callback around the user's: it also stops a window at its deadline. */
typedef struct impinn__march_stop {
    impinn_pinn *p;
    impinn_progress_fn fn;
    void *user;
    double deadline; /* impinn_seconds() at which the window ends; 0: none */
    double start;    /* impinn_seconds() after the window's first iteration in this call */
    int64_t done;    /* the window's iterations before this call */
    int64_t iters;   /* the iteration budget of a window (iters_per_window, march_iters); 0 */
    int win, timed_out, user_stopped;
} impinn__march_stop;

/* Iterations of a window whose rate sets its budget under a wall deadline. */
#define IMPINN__RATE_ITERS 100

static int impinn__march_check(const impinn_progress *pr, void *u)
{
    impinn__march_stop *m = (impinn__march_stop *)u;
    impinn_pinn *p = m->p;
    const int64_t n = p->win_iter - m->done; /* iterations of this window in this call */
    if (m->fn && m->fn(pr, m->user)) m->user_stopped = 1;
    /* timed from the first iteration on: a loaded model's first one also replays its pools */
    if (m->deadline > 0 && p->win == m->win && n == 1) m->start = impinn_seconds();
    if (m->deadline > 0 && p->win == m->win && n == 1 + IMPINN__RATE_ITERS) {
        /* the window's budget at its own rate so far; rank 0's for every rank, which reach
           this iteration together (the learning rate must agree over the replicas) */
        const double now = impinn_seconds();
        double budget = (double)p->win_iter + IMPINN__RATE_ITERS * (m->deadline - now) /
                                                  (now > m->start ? now - m->start : 1e-9);
        if (m->iters > 0 && budget > (double)m->iters) budget = (double)m->iters;
        if (p->allreduce && p->cfg.data_ranks > 1) {
            if (p->rank != 0) budget = 0.0;
            if (p->allreduce(p->allreduce_user, &budget, 1) != 0) { /* as a late window */
                budget = 0.0;
                m->timed_out = 1;
            }
        }
        impinn__set_decay_stretch(p, budget);
    }
    if (m->deadline > 0) {
        double late = impinn_seconds() >= m->deadline;
        if (p->allreduce && p->cfg.data_ranks > 1) { /* rank 0's clock, for every rank */
            if (p->rank != 0) late = 0.0;
            if (p->allreduce(p->allreduce_user, &late, 1) != 0) late = 1.0;
        }
        if (late > 0.0) m->timed_out = 1;
    }
    return m->user_stopped || m->timed_out;
}

/* The last window of a march to t (the window that holds t). */
static int impinn__march_last(const impinn_pinn_config *c, double T, double t)
{
    int last = 0;
    while (impinn_march_edge(c, T, last + 1) < t * (1 - 1e-12)) ++last;
    return last;
}

IMPINN_DEF impinn_result impinn_pinn_march(impinn_pinn *p, double t_until, double seconds,
                                           int64_t iters, impinn_progress_fn callback,
                                           void *user, impinn_error *err)
{
    double end;
    int last;
    impinn_result r = IMPINN_OK;
    if (!p || !p->cfg.march || !(seconds > 0 || iters > 0) || !(t_until > 0) ||
        t_until > p->scene.T)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pinn_march: needs a marching model, a time or iteration "
                            "budget and 0 < t_until <= T (t_until = %g)", t_until);
    end = impinn_seconds() + (seconds > 0 ? seconds : 0.0);
    last = impinn__march_last(&p->cfg, p->scene.T, t_until);
    while (p->win <= last) {
        impinn__march_stop m;
        const int64_t done = p->win_iter;
        m.p = p;
        m.fn = callback;
        m.user = user;
        m.timed_out = m.user_stopped = 0;
        m.start = impinn_seconds();
        m.done = done;
        m.win = p->win;
        m.iters = iters > 0 ? iters : 0;
        if (p->cfg.march_iters > 0 && (m.iters == 0 || p->cfg.march_iters < m.iters))
            m.iters = p->cfg.march_iters; /* impinn_pinn_step moves on after march_iters */
        m.deadline = seconds > 0 ? m.start + (end - m.start) / (last - p->win + 1) : 0.0;
        /* an iteration budget sets the stretch now; a wall one after the first iterations
           (until then the previous window's or 1: the warm-up, where it hardly matters) */
        if (m.iters > 0) impinn__set_decay_stretch(p, (double)m.iters);
        r = impinn_pinn_train(p, p->iteration + (iters <= 0 ? (int64_t)1 << 40
                                                 : iters > done ? iters - done : 0),
                              impinn__march_check, &m, err);
        if (r == IMPINN_ERR_INTERRUPTED && m.timed_out && !m.user_stopped) r = IMPINN_OK;
        if (r != IMPINN_OK || p->win == last) break;
        if ((r = impinn_pinn_next_window(p, err)) != IMPINN_OK) break;
        if (p->cfg.log_every > 0) {
            double left = end - impinn_seconds();
            left = left > 0 ? left : 0; /* an overrun shows as 0:00, not as a negative time */
            if (seconds > 0)
                impinn__log(p->cfg.log_fn, p->cfg.log_user,
                            "impinn: window %d/%d done (t = %g), ETA %d:%02d", p->win,
                            last + 1, p->wins[p->win].e, (int)(left / 60), (int)left % 60);
            else
                impinn__log(p->cfg.log_fn, p->cfg.log_user,
                            "impinn: window %d/%d done (t = %g)", p->win, last + 1,
                        p->wins[p->win].e);
        }
    }
    p->decay_stretch = 1.0; /* impinn_pinn_train alone keeps the plain schedule */
    if (r == IMPINN_OK) impinn__ok(err);
    return r;
}

/* t up to which the model answers: the end of the current window once it has trained. */
static double impinn__march_horizon(const impinn_pinn *p)
{
    const impinn__span *span = &p->wins[p->win];
    return p->win_iter > 0 ? span->e + span->D : span->e;
}

IMPINN_DEF impinn_result impinn_pinn_window(const impinn_pinn *p, impinn_window_info *out,
                                            impinn_error *err)
{
    const impinn__span *span;
    int k;
    if (!p || !out || !p->cfg.march)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_window: %s",
                            p && out ? "the model is not marching (march = 0)" : "NULL argument");
    span = &p->wins[p->win];
    out->index = p->win;
    out->count = p->nwin;
    out->t_start = span->e;
    out->t_end = span->e + span->D;
    out->iterations = p->win_iter;
    out->scale_U = span->sigma[0];
    out->scale_V = span->sigma[1];
    for (k = 0; k < 4; ++k) out->weights[k] = p->gn_w[k];
    out->horizon = impinn__march_horizon(p);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF int impinn_pinn_pool(const impinn_pinn *p, const double **u, const double **v)
{
    const int ok = p && u && v && p->cfg.march;
    if (u) *u = ok ? p->pool.u : NULL;
    if (v) *v = ok ? p->pool.v : NULL;
    return ok ? p->pool.n : 0;
}

/* Marching inference for n <= chunk points (t checked against the horizon): U_0 from the
   closed-form jets, then windows 0, 1, ... in turn: a point whose window is later takes
   U_j+1 = window j at s = 1, a point in window j takes its value at its own s. */
static void impinn__march_predict(impinn_pinn *p, int n, const double *uvt, int derivatives,
                                  impinn_prediction *out)
{
    impinn__pointset *ps = &p->inf;
    double *sl = p->pscr + 8 * (size_t)n;
    impinn__chain c = impinn__chain_of(p->pscr, (size_t)n, derivatives ? 4 : 1);
    const int parts = derivatives ? IMPINN__ANSATZ_RATE : 0;
    int i, j, kmax = 0;
    ps->n = n;
    for (i = 0; i < n; ++i) {
        const double t = uvt[3 * i + 2];
        int k = 0;
        ps->u[i] = uvt[3 * i];
        ps->v[i] = uvt[3 * i + 1];
        while (k + 1 <= p->win && t >= p->wins[k + 1].e) ++k;
        p->pwin[i] = k;
        sl[i] = (t - p->wins[k].e) / p->wins[k].D;
        if (k > kmax) kmax = k;
    }
    if (derivatives) impinn__pointset_geometry(p, ps);
    else ps->curved = 0;
    impinn__chain_ic(&p->scene, ps, &c);
    ps->nch = derivatives ? 5 : 1;
    for (j = 0; j <= kmax; ++j) {
        const impinn__factors fa = impinn__march_factors(p, j);
        for (i = 0; i < n; ++i) ps->tau[i] = p->pwin[i] == j ? sl[i] : 1.0;
        impinn__chain_window(p, ps, &c, 0, j,
                             j == p->win ? p->params : p->wstore + (size_t)j * p->n_params,
                             p->pwin);
        for (i = 0; i < n; ++i) { /* window j's own points (their U_j is left in the chain) */
            const double psi = impinn__march_psi(p, sl[i]), D = p->wins[j].D;
            impinn__fjet X[2];
            int sp;
            if (p->pwin[i] != j) continue;
            for (sp = 0; sp < 2; ++sp)
                X[sp] = impinn__ansatz(ps, i, sp, &c, (size_t)i, &fa, psi, parts);
            out[i].U = X[0].f;
            out[i].V = X[1].f;
            out[i].U_t = X[0].s / D;
            out[i].V_t = X[1].s / D;
            out[i].lap_U = X[0].lap;
            out[i].lap_V = X[1].lap;
        }
    }
    ps->nch = 5;
    impinn__merge_timings(p);
}

IMPINN_DEF impinn_result impinn_pinn_predict(impinn_pinn *p, size_t n, const double *uvt,
                                             int derivatives, impinn_prediction *out,
                                             impinn_error *err)
{
    impinn__pointset *ps;
    const impinn_scene *s;
    impinn__chunk ch;
    size_t start, i;
    if (!p || (n && (!uvt || !out)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_predict: NULL argument");
    ps = &p->inf;
    s = &p->scene;
    for (i = 0; i < n; ++i) {
        const double *x = uvt + 3 * i;
        if (!impinn__finite(x[0]) || !impinn__finite(x[1]) || !impinn__finite(x[2]))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "impinn_pinn_predict: point %zu is not finite", i);
    }
    if (p->cfg.march) {
        const double horizon = impinn__march_horizon(p);
        for (i = 0; i < n; ++i)
            if (uvt[3 * i + 2] < 0.0 || uvt[3 * i + 2] > horizon)
                return impinn__fail(err, IMPINN_ERR_RANGE,
                                    "impinn_pinn_predict: point %zu has t = %g outside the "
                                    "trained span [0, %g]", i, uvt[3 * i + 2], horizon);
        for (start = 0; start < n; start += (size_t)ps->cap) {
            int cnt = (int)(n - start < (size_t)ps->cap ? n - start : (size_t)ps->cap);
            impinn__march_predict(p, cnt, uvt + 3 * start, derivatives, out + start);
        }
        impinn__ok(err);
        return IMPINN_OK;
    }
    ps->nch = derivatives ? 5 : 1;
    ch.ps = ps;
    ch.i0 = 0;
    ch.nch = ps->nch;
    for (start = 0; start < n; start += (size_t)ps->cap) {
        int k, cnt = (int)(n - start < (size_t)ps->cap ? n - start : (size_t)ps->cap);
        ps->n = cnt;
        for (k = 0; k < cnt; ++k) {
            const double *x = uvt + 3 * (start + k);
            ps->u[k] = x[0];
            ps->v[k] = x[1];
            ps->tau[k] = x[2] / s->T;
        }
        if (derivatives) impinn__pointset_geometry(p, ps);
        else ps->curved = 0;
        ch.n = cnt;
        impinn__forward(p, &p->work[0], &ch);
        impinn__merge_timings(p);
        for (k = 0; k < cnt; ++k) {
            impinn_prediction *o = out + start + k;
            o->U = IMPINN__OUT(ps, Y, 0, k, 0);
            o->V = IMPINN__OUT(ps, Y, 0, k, 1);
            o->U_t = o->V_t = o->lap_U = o->lap_V = 0.0;
            if (derivatives) {
                o->U_t = IMPINN__OUT(ps, Y, 3, k, 0) / s->T;
                o->V_t = IMPINN__OUT(ps, Y, 3, k, 1) / s->T;
                o->lap_U = impinn__out_lap(ps, k, 0);
                o->lap_V = impinn__out_lap(ps, k, 1);
            }
        }
    }
    impinn__ok(err);
    return IMPINN_OK;
}
/* --- checkpoints -------------------------------------------------------------------------- */

/* Little-endian reader over a checkpoint's bytes; it flags overruns (writing goes through
   impinn__sink). */
typedef struct impinn__bytes {
    unsigned char *p;
    size_t n, pos;
    int bad;
} impinn__bytes;

static uint64_t impinn__get(impinn__bytes *b, int nbytes)
{
    uint64_t x = 0;
    int i;
    if (b->pos + (size_t)nbytes > b->n) {
        b->bad = 1;
        return 0;
    }
    for (i = 0; i < nbytes; ++i) x |= (uint64_t)b->p[b->pos++] << (8 * i);
    return x;
}

static double impinn__get_f64(impinn__bytes *b)
{
    uint64_t u = impinn__get(b, 8);
    double x;
    memcpy(&x, &u, 8);
    return x;
}

#define IMPINN__CKPT_MAGIC "IMPINNCK"
#define IMPINN__CKPT_VERSION 12u

/* The configuration records of a version-`version` file: the int32 records by slot (I and E
   fields of IMPINN__PINN_FIELDS present since that version: 12 in version 1, 15 in version 2,
   20 in version 3 and 4), then the float64 ones likewise (13, 13, 18, 19), then the seed. A
   v1 or v2 file is the paper's formulation (march = 0); fields a version lacks keep the value
   already in *c (impinn_pinn_load starts from the paper configuration). The initial
   condition and log callbacks are code, not data: a loaded model has the scene's initial
   condition (set it again with impinn_pinn_set_window) and logs to stderr. */
/* The records' places: ints[slot] and reals[slot] (NULL: the sampler, an enum), and how many
   of each a version-`version` file holds. */
static void impinn__ckpt_slots(impinn_pinn_config *c, uint32_t version,
                               int *ints[IMPINN__PINN_INTS], double *reals[IMPINN__PINN_REALS],
                               size_t *nints, size_t *nreals)
{
    *nints = *nreals = 0;
#define IMPINN__CK_I(f, slot, since) ints[slot] = &c->f, *nints += (uint32_t)(since) <= version;
#define IMPINN__CK_E(f, slot, since) ints[slot] = NULL, *nints += (uint32_t)(since) <= version;
#define IMPINN__CK_D(f, slot, since) reals[slot] = &c->f, *nreals += (uint32_t)(since) <= version;
#define IMPINN__CK(kind, f, def, paper, lo, hi, slot, since) IMPINN__CK_##kind(f, slot, since)
    IMPINN__PINN_FIELDS(IMPINN__CK)
#undef IMPINN__CK
#undef IMPINN__CK_I
#undef IMPINN__CK_E
#undef IMPINN__CK_D
}

static void impinn__ckpt_config_write(impinn__sink *s, impinn_pinn_config *c)
{
    int *ints[IMPINN__PINN_INTS];
    double *reals[IMPINN__PINN_REALS];
    size_t i, nints, nreals;
    impinn__ckpt_slots(c, IMPINN__CKPT_VERSION, ints, reals, &nints, &nreals);
    for (i = 0; i < nints; ++i)
        impinn__sink_le(s, (uint32_t)(ints[i] ? *ints[i] : (int)c->sampler), 4);
    for (i = 0; i < nreals; ++i) impinn__sink_f64(s, *reals[i]);
    impinn__sink_le(s, c->seed, 8);
}

static void impinn__ckpt_config_read(impinn__bytes *b, impinn_pinn_config *c, uint32_t version)
{
    int *ints[IMPINN__PINN_INTS];
    double *reals[IMPINN__PINN_REALS];
    size_t i, nints, nreals;
    impinn__ckpt_slots(c, version, ints, reals, &nints, &nreals);
    for (i = 0; i < nints; ++i) {
        int v = (int)(int32_t)(uint32_t)impinn__get(b, 4);
        if (ints[i]) *ints[i] = v;
        else c->sampler = v == 1 ? IMPINN_SAMPLER_STRATIFIED : IMPINN_SAMPLER_UNIFORM;
    }
    for (i = 0; i < nreals; ++i) *reals[i] = impinn__get_f64(b);
    c->seed = impinn__get(b, 8);
}

IMPINN_DEF impinn_result impinn_pinn_save(const impinn_pinn *p, const char *path,
                                          impinn_error *err)
{
    impinn__sink s;
    impinn_pinn_config cfg;
    impinn_result r;
    size_t text_len, i, m3;
    char *text;
    impinn_scene *start;
    if (!p || !path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_save: NULL argument");
    start = IMPINN__CAST(impinn_scene *, impinn__alloc(sizeof *start)); /* 50 KB: heap */
    if (!start)
        return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory for checkpoint", path);
    impinn__start_scene(p, start);
    text_len = impinn_scene_to_text(start, NULL, 0);
    text = IMPINN__CAST(char *, impinn__alloc(text_len + 1));
    if (text) impinn_scene_to_text(start, text, text_len + 1);
    IMPINN_FREE(start);
    if (!text) return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory for checkpoint", path);
    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) {
        IMPINN_FREE(text);
        return r;
    }
    m3 = (size_t)p->cfg.fourier_m * 3;
    impinn__sink_put(&s, IMPINN__CKPT_MAGIC, 8);
    impinn__sink_le(&s, IMPINN__CKPT_VERSION, 4);
    cfg = p->cfg;
    impinn__ckpt_config_write(&s, &cfg);
    impinn__sink_le(&s, (uint64_t)p->iteration, 8);
    impinn__sink_f64(&s, p->lr_scale);
    for (i = 0; i < 4; ++i) impinn__sink_le(&s, p->rng.s[i], 8);
    impinn__sink_le(&s, (uint64_t)p->n_params, 8);
    impinn__sink_le(&s, (uint32_t)text_len, 4);
    impinn__sink_put(&s, text, text_len);
    IMPINN_FREE(text);
    for (i = 0; i < m3; ++i) impinn__sink_f64(&s, p->B[i]);
    for (i = 0; i < p->n_params; ++i) impinn__sink_f64(&s, p->params[i]);
    for (i = 0; i < p->n_params; ++i) impinn__sink_f64(&s, p->adam_m[i]);
    for (i = 0; i < p->n_params; ++i) impinn__sink_f64(&s, p->adam_sqrt_v[i]);
    for (i = 0; i < p->soap_n; ++i) impinn__sink_f64(&s, p->soap[i]); /* v7, soap_every > 0 */
    if (p->cfg.march) { /* marching state: the current window, its weights, the frozen ones */
        impinn__sink_le(&s, (uint32_t)p->win, 4);
        impinn__sink_le(&s, (uint64_t)p->win_iter, 8);
        for (i = 0; i < 4; ++i) impinn__sink_f64(&s, p->gn_w[i]);
        for (i = 0; i < (size_t)p->win * p->n_params; ++i) impinn__sink_f64(&s, p->wstore[i]);
        for (i = 0; i <= (size_t)p->win; ++i) { /* v9: the scales, so loading replays nothing */
            impinn__sink_f64(&s, p->wins[i].sigma[0]);
            impinn__sink_f64(&s, p->wins[i].sigma[1]);
        }
        if (p->cfg.learn) { /* v5: the estimates, their Adam state and history, the data CRC */
            for (i = 0; i < IMPINN_COEF_COUNT; ++i) {
                impinn__sink_f64(&s, p->coef_x[i]);
                impinn__sink_f64(&s, p->coef_m[i]);
                impinn__sink_f64(&s, p->coef_v[i]);
            }
            impinn__sink_le(&s, (uint64_t)p->coef_steps, 8);
            impinn__sink_le(&s, p->obs_crc, 4);
            for (i = 0; i < (size_t)(p->win + 1) * IMPINN_COEF_COUNT; ++i)
                impinn__sink_f64(&s, p->coef_at[i]);
        }
    }
    impinn__sink_le(&s, s.crc, 4); /* the CRC-32 of every byte before it */
    return impinn__sink_close(&s, err);
}

/* The marching part of a checkpoint into a fresh model: window, its iteration count, the
   grad-norm weights, the frozen windows' weights and (version 9) the window scales. U_k at the
   pools is rebuilt from the weights by impinn__pool_ready: at the first use of the pools, or
   here for older files, whose scales come from the same replay. */
#define IMPINN__CKPT_LEARN_BYTES(win) \
    (8 * 3 * (size_t)IMPINN_COEF_COUNT + 8 + 4 + 8 * ((size_t)(win) + 1) * IMPINN_COEF_COUNT)
static impinn_result impinn__ckpt_march(impinn_pinn *p, impinn__bytes *b, uint32_t version,
                                        const char *path, impinn_error *err)
{
    const size_t P = p->n_params;
    uint32_t win;
    int64_t win_iter;
    size_t i;
    int j, ok = 1;
    if (b->n - b->pos < 4 + 8 + 32)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: truncated marching state", path);
    win = (uint32_t)impinn__get(b, 4);
    win_iter = (int64_t)impinn__get(b, 8);
    for (i = 0; i < 4; ++i) {
        p->gn_w[i] = impinn__get_f64(b);
        ok &= impinn__finite(p->gn_w[i]) && p->gn_w[i] > 0.0;
    }
    if (!ok || win >= (uint32_t)p->nwin || win_iter < 0 || win_iter > ((int64_t)1 << 53) ||
        b->n - b->pos != 8 * (size_t)win * P + (version >= 9 ? 16 * ((size_t)win + 1) : 0) +
                             (p->cfg.learn ? IMPINN__CKPT_LEARN_BYTES(win) : 0))
        return impinn__fail(err, IMPINN_ERR_FORMAT,
                            "%s: marching state (window %u of %d) does not match the payload",
                            path, win, p->nwin);
    for (i = 0; i < (size_t)win * P; ++i) {
        p->wstore[i] = (impinn_real)impinn__get_f64(b);
        ok &= impinn__finite(p->wstore[i]);
    }
    if (!ok)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: a frozen window weight is not finite",
                            path);
    for (j = 0; version >= 9 && j <= (int)win; ++j) { /* the scales (floored at 1e-4) */
        impinn__span_place(p, j);
        for (i = 0; i < 2; ++i) {
            p->wins[j].sigma[i] = impinn__get_f64(b);
            ok &= impinn__finite(p->wins[j].sigma[i]) && p->wins[j].sigma[i] >= 1e-4;
        }
    }
    if (!ok)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: a window scale is not finite or is "
                            "below its floor 1e-4", path);
    if (p->cfg.learn) {
        for (i = 0; i < IMPINN_COEF_COUNT; ++i) {
            p->coef_x[i] = impinn__get_f64(b);
            p->coef_m[i] = impinn__get_f64(b);
            p->coef_v[i] = impinn__get_f64(b);
            ok &= impinn__finite(p->coef_x[i]) && impinn__finite(p->coef_m[i]) &&
                  p->coef_v[i] >= 0.0 && impinn__finite(p->coef_v[i]) &&
                  p->coef_x[i] == impinn__fit_clamp((int)i, p->coef_x[i]);
        }
        p->coef_steps = (int64_t)impinn__get(b, 8);
        p->obs_crc = (uint32_t)impinn__get(b, 4);
        for (i = 0; i < ((size_t)win + 1) * IMPINN_COEF_COUNT; ++i) {
            p->coef_at[i] = impinn__get_f64(b);
            ok &= impinn__finite(p->coef_at[i]);
        }
        ok &= p->coef_steps >= 0;
        for (i = 0; i < IMPINN_COEF_COUNT; ++i) /* the file's scene holds the start */
            ok &= p->coef_at[i] == impinn_scene_coef(&p->scene, (int)i);
        if (!ok)
            return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: a learned coefficient's state is "
                                "not finite, outside its range, or not the scene's start", path);
    }
    p->win = (int)win;
    p->win_iter = win_iter;
    p->pool_stale = 1;
    if (version < 9) impinn__pool_ready(p); /* the scales come from the replay */
    else if (p->cfg.learn) impinn__coef_apply(p); /* the current estimates */
    return IMPINN_OK;
}

/* A checkpoint's header (everything before the weights), read from the whole file in b and
   checked before anything is allocated for the model: magic, CRC, version, configuration,
   counters, the scene text (parsed into h->scene, which the caller frees) and the payload size.
   On success b->pos is at the payload and b->n excludes the CRC. Errors name `path`; on error
   h->scene is NULL. The fuzz target tests/fuzz/fuzz_checkpoint_header.c calls it directly. */
typedef struct impinn__ckpt_head {
    uint32_t version;
    impinn_pinn_config cfg;
    int64_t iteration;
    double lr_scale;
    uint64_t rng[4], nparams;
    impinn_scene *scene;
} impinn__ckpt_head;

IMPINN__PRIVATE impinn_result impinn__ckpt_head_read(impinn__bytes *b, const char *path,
                                                     impinn__ckpt_head *h, impinn_error *err)
{
    impinn_result r;
    uint32_t crc_file, text_len;
    size_t i, fixed, big;
    char *text;
    impinn_error cerr;
    h->scene = NULL;
    if (b->n < 8 + 4 + 4 || memcmp(b->p, IMPINN__CKPT_MAGIC, 8) != 0)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: not an impinn checkpoint (bad magic)",
                            path);
    crc_file = (uint32_t)b->p[b->n - 4] | (uint32_t)b->p[b->n - 3] << 8 |
               (uint32_t)b->p[b->n - 2] << 16 | (uint32_t)b->p[b->n - 1] << 24;
    if (impinn_crc32(b->p, b->n - 4) != crc_file)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: CRC mismatch (corrupt or truncated file)",
                            path);
    b->n -= 4;
    b->pos = 8;
    h->version = (uint32_t)impinn__get(b, 4);
    if (h->version < 1 || h->version > IMPINN__CKPT_VERSION)
        return impinn__fail(err, IMPINN_ERR_FORMAT,
                            "%s: checkpoint version %u, this build reads 1 to %u", path,
                            h->version, IMPINN__CKPT_VERSION);
    impinn_pinn_config_init_paper(&h->cfg); /* fields a version lacks keep the paper's values */
    impinn__ckpt_config_read(b, &h->cfg, h->version);
    h->iteration = (int64_t)impinn__get(b, 8);
    h->lr_scale = impinn__get_f64(b);
    for (i = 0; i < 4; ++i) h->rng[i] = impinn__get(b, 8);
    h->nparams = impinn__get(b, 8);
    text_len = (uint32_t)impinn__get(b, 4);
    if (b->bad || text_len > b->n - b->pos)
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: truncated header", path);
    if (impinn__check_config(&h->cfg, &cerr) != IMPINN_OK) /* own record: no overlap */
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: bad configuration: %s", path,
                            cerr.message);
    /* lr_scale only ever halves from 1; 2^53 iterations keep iteration + 1 exact and finite */
    if (h->nparams != impinn_pinn_param_count(&h->cfg) || h->iteration < 0 ||
        h->iteration > ((int64_t)1 << 53) || !(h->lr_scale >= 0.0 && h->lr_scale <= 1.0))
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: inconsistent sizes or state", path);
    text = IMPINN__CAST(char *, impinn__alloc((size_t)text_len + 1));
    h->scene = IMPINN__CAST(impinn_scene *, impinn__alloc(sizeof *h->scene));
    if (!text || !h->scene) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
        goto fail;
    }
    memcpy(text, b->p + b->pos, text_len);
    text[text_len] = 0;
    b->pos += text_len;
    impinn_scene_init_flat(h->scene);
    if ((r = impinn_scene_parse(h->scene, text, path, err)) != IMPINN_OK) goto fail;
    IMPINN_FREE(text);
    fixed = (size_t)h->cfg.fourier_m * 3 + impinn__soap_count(&h->cfg, &big); /* B, SOAP */
    if (b->n - b->pos < 8 * (fixed + 3 * (size_t)h->nparams) ||
        (!h->cfg.march && b->n - b->pos != 8 * (fixed + 3 * (size_t)h->nparams))) {
        IMPINN_FREE(h->scene);
        h->scene = NULL;
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: payload size does not match the header",
                            path);
    }
    return IMPINN_OK;
fail:
    IMPINN_FREE(text);
    IMPINN_FREE(h->scene);
    h->scene = NULL;
    return r;
}

IMPINN_DEF impinn_result impinn_pinn_load(impinn_pinn **out, const char *path, impinn_error *err)
{
    impinn__bytes b;
    impinn__ckpt_head h;
    impinn_pinn *p = NULL;
    impinn_result r;
    size_t i, m3;
    int finite = 1;
    if (out) *out = NULL;
    if (!out) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_load: out is NULL");
    memset(&b, 0, sizeof b);
    h.scene = NULL;
    if ((r = impinn__read_file(path, (size_t)1 << 31, &b.p, &b.n, err)) != IMPINN_OK) return r;
    if ((r = impinn__ckpt_head_read(&b, path, &h, err)) != IMPINN_OK) goto done;
    if ((r = impinn_pinn_create(&p, h.scene, &h.cfg, err)) != IMPINN_OK) goto done;
    m3 = (size_t)h.cfg.fourier_m * 3;
    for (i = 0; i < m3; ++i) p->B[i] = impinn__get_f64(&b);
    impinn__fourier_derive(p);
    for (i = 0; i < p->n_params; ++i) p->params[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_m[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_sqrt_v[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->soap_n; ++i) {
        p->soap[i] = (impinn_real)impinn__get_f64(&b);
        finite &= impinn__finite(p->soap[i]);
    }
    for (i = 0; i < m3; ++i) finite &= impinn__finite(p->B[i]);
    for (i = 0; i < p->n_params; ++i)
        finite &= impinn__finite(p->params[i]) && impinn__finite(p->adam_m[i]) &&
                  impinn__finite(p->adam_sqrt_v[i]) && p->adam_sqrt_v[i] >= 0;
    if (!finite) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT,
                         "%s: a Fourier entry, weight, Adam moment or SOAP factor is not finite "
                         "(or a second moment is negative)", path);
        goto done;
    }
    if (h.cfg.march && (r = impinn__ckpt_march(p, &b, h.version, path, err)) != IMPINN_OK)
        goto done;
    p->iteration = h.iteration;
    p->lr_scale = h.lr_scale;
    for (i = 0; i < 4; ++i) p->rng.s[i] = h.rng[i];
    impinn__snapshot(p, 0);
    *out = p;
    p = NULL;
    impinn__ok(err);
    r = IMPINN_OK;
done:
    impinn_pinn_destroy(p);
    IMPINN_FREE(h.scene);
    IMPINN_FREE(b.p);
    return r;
}

IMPINN_DEF impinn_result impinn_pinn_restore(impinn_pinn *p, const char *path, impinn_error *err)
{
    impinn_pinn *q = NULL;
    impinn_result r;
    size_t bytes;
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_restore: model is NULL");
    if ((r = impinn_pinn_load(&q, path, err)) != IMPINN_OK) return r;
    if (q->cfg.fourier_m != p->cfg.fourier_m || q->cfg.depth != p->cfg.depth ||
        q->cfg.width != p->cfg.width) {
        r = impinn__fail(err, IMPINN_ERR_MISMATCH,
                         "%s: architecture m %d, %d x %d does not match the model's m %d, %d x %d",
                         path, q->cfg.fourier_m, q->cfg.depth, q->cfg.width, p->cfg.fourier_m,
                         p->cfg.depth, p->cfg.width);
        impinn_pinn_destroy(q);
        return r;
    }
    if (p->cfg.march || q->cfg.march) { /* U_k lives on the pools: same scene, seed, windows */
        char *ta = NULL, *tb = NULL;
        impinn_scene *sa = IMPINN__CAST(impinn_scene *, impinn__alloc(2 * sizeof *sa));
        impinn_scene *sb = sa + 1;
        size_t la, lb;
        int same;
        if (!sa) {
            impinn_pinn_destroy(q);
            return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
        }
        impinn__start_scene(p, sa); /* learned coefficients: the scenes they started from */
        impinn__start_scene(q, sb);
        la = impinn_scene_to_text(sa, NULL, 0);
        lb = impinn_scene_to_text(sb, NULL, 0);
        same = la == lb && p->cfg.march == q->cfg.march && p->cfg.seed == q->cfg.seed &&
               p->cfg.learn == q->cfg.learn &&
                   p->nwin == q->nwin && p->cfg.march_pool == q->cfg.march_pool &&
                   p->cfg.hard_ic == q->cfg.hard_ic && p->cfg.n_pde == q->cfg.n_pde &&
                   p->cfg.n_bc == q->cfg.n_bc && p->cfg.n_ic == q->cfg.n_ic;
        if (same) {
            ta = IMPINN__CAST(char *, impinn__alloc(la + 1));
            tb = IMPINN__CAST(char *, impinn__alloc(lb + 1));
            if (!ta || !tb) same = -1;
            else {
                impinn_scene_to_text(sa, ta, la + 1);
                impinn_scene_to_text(sb, tb, lb + 1);
                same = memcmp(ta, tb, la) == 0;
            }
        }
        IMPINN_FREE(sa);
        IMPINN_FREE(ta);
        IMPINN_FREE(tb);
        if (same != 1) {
            r = same < 0 ? impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path)
                         : impinn__fail(err, IMPINN_ERR_MISMATCH,
                                        "%s: a marching checkpoint restores only into a model "
                                        "of the same scene, seed, batch and windows", path);
            impinn_pinn_destroy(q);
            return r;
        }
        impinn__pool_ready(q);
        memcpy(p->base, q->base, (size_t)p->pool.n * 8 * sizeof(double));
        memcpy(p->bbase, q->bbase, (size_t)p->bpool.n * 6 * sizeof(double));
        memcpy(p->wins, q->wins, (size_t)p->nwin * sizeof *p->wins);
        memcpy(p->wstore, q->wstore, (size_t)p->nwin * p->n_params * sizeof(impinn_real));
        memcpy(p->gn_w, q->gn_w, sizeof p->gn_w);
        p->pool_stale = 0; /* the pools are q's, replayed */
        p->win = q->win;
        p->win_iter = q->win_iter;
        if (p->cfg.learn) {
            memcpy(p->coef_x, q->coef_x, sizeof p->coef_x);
            memcpy(p->coef_m, q->coef_m, sizeof p->coef_m);
            memcpy(p->coef_v, q->coef_v, sizeof p->coef_v);
            memcpy(p->coef_at, q->coef_at,
                   (size_t)(p->nwin + 1) * IMPINN_COEF_COUNT * sizeof(double));
            memcpy(p->pool.F, q->pool.F, (size_t)p->pool.n * sizeof(double));
            p->coef_steps = q->coef_steps;
            impinn__coef_set(p, q->coef_at); /* scene values as q has them now: */
            {
                int c;
                for (c = 0; c < IMPINN_COEF_COUNT; ++c)
                    *impinn__coef_field(&p->scene, c) = impinn_scene_coef(&q->scene, c);
            }
            if (p->obs_crc && q->obs_crc != p->obs_crc) p->n_obs = 0; /* not these data */
            p->obs_crc = q->obs_crc;
            impinn__data_window(p);
        }
    }
    bytes = p->n_params * sizeof(impinn_real);
    memcpy(p->B, q->B, (size_t)p->cfg.fourier_m * 3 * sizeof(double));
    impinn__fourier_derive(p);
    memcpy(p->params, q->params, bytes);
    memcpy(p->adam_m, q->adam_m, bytes);
    memcpy(p->adam_sqrt_v, q->adam_sqrt_v, bytes);
    if (p->soap && q->soap_n == p->soap_n) /* the same shapes: SOAP's state too */
        memcpy(p->soap, q->soap, p->soap_n * sizeof(impinn_real));
    else impinn__soap_reset(p); /* Adam's file into a SOAP model: bases start over */
    p->iteration = q->iteration;
    p->lr_scale = q->lr_scale;
    p->rng = q->rng;
    p->consecutive_rollbacks = 0;
    impinn__snapshot(p, 0);
    impinn_pinn_destroy(q);
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   6. SFEM reference
   ------------------------------------------------------------------------------------------ */

/* Every numeric field of impinn_sfem_config: X(kind, name, default, lo, hi, need). kind I is
   int, D double, E the scheme enum; a value must be finite and in [lo, hi], and `need` says so
   in the error message. This one list makes the defaults and the range checks. */
#define IMPINN__SFEM_FIELDS(X) \
    X(I, n, 200, 2, 4096, "2..4096 vertices per side") \
    X(D, dt, 1.0, 1e-300, 1e300, "a finite time step > 0") \
    X(I, delaunay, 1, 0, 2, "0..2") \
    X(I, consistent_mass, 0, 0, 1, "0 or 1") \
    X(E, scheme, IMPINN_SFEM_IMEX, 0, 3, "0..3: IMEX, LINEARIZED, SBDF2, CNAB2") \
    X(D, mollify, 1e-6, -1e300, 0.1, "finite, <= 0.1; <= 0 is off") \
    X(D, cg_tol, 1e-10, 1e-300, 0.999999, "0 < cg_tol < 1") \
    X(I, cg_max_iter, 1000, 1, 1e9, "1..1e9") \
    X(I, mass_fix, 1, 0, 1, "0 or 1") \
    X(I, extrapolate, 4, 0, IMPINN__SFEM_HIST, "0..5") \
    X(D, tol, 0.0, 0, 0.999999, "0 <= tol < 1; 0 is fixed dt") \
    X(D, dt_min, 1e-6, 1e-300, 1e300, "finite, > 0") \
    X(D, dt_max, 50.0, 1e-300, 1e300, "finite, > 0") \
    X(I, threads, 0, 0, 1024, "0..1024")

#define IMPINN__SFEM_DEF(kind, f, def, lo, hi, need) c->f = def;
IMPINN_DEF void impinn_sfem_config_init(impinn_sfem_config *c)
{
    memset(c, 0, sizeof *c); /* source = source_user = NULL */
    IMPINN__SFEM_FIELDS(IMPINN__SFEM_DEF)
}
#undef IMPINN__SFEM_DEF

/* Kahan's Heron: accurate for needles and caps. Returns 0 when the lengths violate a triangle
   inequality (or are not finite), so callers test area > 0. */
static double impinn__tri_area(double a, double b, double c)
{
    double t, p;
    if (a < b) { t = a; a = b; b = t; }
    if (b < c) { t = b; b = c; c = t; }
    if (a < b) { t = a; a = b; b = t; }
    p = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    return p > 0.0 ? 0.25 * sqrt(p) : 0.0; /* a NaN p also gives 0 */
}

/* cot of the angle opposite a in the triangle (a, b, c) of area A > 0. */
static double impinn__cot(double a, double b, double c, double A)
{
    return (b * b + c * c - a * a) / (4.0 * A);
}

/* An edge weight counts as negative below -1e-12 (1 + |cot a| + |cot b|): cot 90 deg is
   round-off, not a sign. The same test decides flips, so flipping terminates. */
static int impinn__weight_negative(double cot_a, double cot_b)
{
    return cot_a + cot_b < -1e-12 * (1.0 + fabs(cot_a) + fabs(cot_b));
}

/* Triangulation with intrinsic lengths: corner c of triangle t is slot 3t + c, its opposite
   edge runs from corner c+1 to corner c+2, len[slot] is that edge's length and twin[slot]
   the slot of the same edge in the neighbouring triangle (-1 on the boundary). */
typedef struct impinn__itri {
    int nv, ntri;
    int *vert, *twin;
    double *len;
} impinn__itri;

static int impinn__next3(int slot) { return slot % 3 == 2 ? slot - 2 : slot + 1; }

static double impinn__slot_area(const impinn__itri *m, int t)
{
    return impinn__tri_area(m->len[3 * t], m->len[3 * t + 1], m->len[3 * t + 2]);
}

/* cot of the angle at the corner of `slot` (opposite its edge). */
static double impinn__slot_cot(const impinn__itri *m, int slot)
{
    int t = slot / 3, s1 = impinn__next3(slot), s2 = impinn__next3(s1);
    double A = impinn__slot_area(m, t);
    return impinn__cot(m->len[slot], m->len[s1], m->len[s2], A);
}

/* Pair every slot with its twin: bucket the edges by their smaller vertex (counting sort),
   then match inside each bucket. O(edges). Returns 0 on allocation failure. */
static int impinn__itri_link(impinn__itri *m)
{
    int ns = 3 * m->ntri, s, v;
    int *start = IMPINN__CAST(int *, impinn__calloc((size_t)m->nv + 1, sizeof(int)));
    int *fill = IMPINN__CAST(int *, impinn__calloc((size_t)m->nv + 1, sizeof(int)));
    int *bucket = IMPINN__CAST(int *, impinn__calloc((size_t)ns, sizeof(int)));
    if (!start || !fill || !bucket) {
        IMPINN_FREE(start);
        IMPINN_FREE(fill);
        IMPINN_FREE(bucket);
        return 0;
    }
    for (s = 0; s < ns; ++s) {
        int a = m->vert[impinn__next3(s)], b = m->vert[impinn__next3(impinn__next3(s))];
        start[(a < b ? a : b) + 1]++;
        m->twin[s] = -1;
    }
    for (v = 0; v < m->nv; ++v) start[v + 1] += start[v];
    for (s = 0; s < ns; ++s) {
        int a = m->vert[impinn__next3(s)], b = m->vert[impinn__next3(impinn__next3(s))];
        int lo = a < b ? a : b;
        bucket[start[lo] + fill[lo]++] = s;
    }
    for (v = 0; v < m->nv; ++v) {
        int p, q;
        for (p = start[v]; p < start[v + 1]; ++p) {
            int sp = bucket[p], ap = m->vert[impinn__next3(sp)];
            int bp = m->vert[impinn__next3(impinn__next3(sp))];
            if (m->twin[sp] >= 0) continue;
            for (q = p + 1; q < start[v + 1]; ++q) {
                int sq = bucket[q], aq = m->vert[impinn__next3(sq)];
                int bq = m->vert[impinn__next3(impinn__next3(sq))];
                if (m->twin[sq] < 0 && aq == bp && bq == ap) {
                    m->twin[sp] = sq;
                    m->twin[sq] = sp;
                    break;
                }
            }
        }
    }
    IMPINN_FREE(start);
    IMPINN_FREE(fill);
    IMPINN_FREE(bucket);
    return 1;
}

/* Mollification: eps = max(0, max over corners of delta - (l_i + l_j - l_k)) added to every
   length makes every triangle inequality hold with margin delta (adding eps to all three
   lengths raises each l_i + l_j - l_k by eps). Returns eps. */
IMPINN__PRIVATE double impinn__mollify(double *len, int ntri, double delta)
{
    double eps = 0.0;
    int t, c;
    for (t = 0; t < ntri; ++t) {
        const double *l = len + 3 * t;
        for (c = 0; c < 3; ++c) {
            double slack = l[(c + 1) % 3] + l[(c + 2) % 3] - l[c];
            if (delta - slack > eps) eps = delta - slack;
        }
    }
    if (eps > 0.0)
        for (t = 0; t < 3 * ntri; ++t) len[t] += eps;
    return eps;
}

/* Flip the interior edge of `slot` (triangle t = (k, i, j), its corner k opposite the edge
   i-j; twin triangle (l, j, i)). The two triangles are laid out in the plane, i at the origin
   and j on the positive x axis, k above, l below; the new edge is k-l. Afterwards
   t = (k, i, l) and t2 = (l, j, k), both counter-clockwise. The two triangles may share more
   than the edge i-j (k = l around a vertex of degree 2, as intrinsic triangulations allow):
   a twin that is one of the four outer slots of the pair is renamed to its new slot, so the
   gluing survives. Returns 0 and changes nothing when the edge cannot flip: both sides in
   one triangle, or a new triangle that would have no area in floating point (a sliver). */
static int impinn__itri_flip(impinn__itri *m, int slot)
{
    int t = slot / 3, so = m->twin[slot], t2 = so / 3;
    int s1 = impinn__next3(slot), s2 = impinn__next3(s1);
    int o1 = impinn__next3(so), o2 = impinn__next3(o1);
    int k = m->vert[slot], i = m->vert[s1], j = m->vert[s2], l = m->vert[so];
    double lij = m->len[slot], ljk = m->len[s1], lki = m->len[s2];
    double lil = m->len[o1], llj = m->len[o2];
    double At = impinn__slot_area(m, t), At2 = impinn__slot_area(m, t2);
    double xk = (lij * lij + lki * lki - ljk * ljk) / (2.0 * lij), yk = 2.0 * At / lij;
    double xl = (lij * lij + lil * lil - llj * llj) / (2.0 * lij), yl = -2.0 * At2 / lij;
    double lkl = sqrt((xk - xl) * (xk - xl) + (yk - yl) * (yk - yl));
    int a = 3 * t, b = 3 * t2, q, r;
    int olds[4], news[4], tw[4]; /* the outer edges i-l, k-i, j-k, l-j: old and new slots */
    if (t == t2 || !(impinn__tri_area(lil, lkl, lki) > 0.0) ||
        !(impinn__tri_area(ljk, lkl, llj) > 0.0))
        return 0;
    olds[0] = o1; olds[1] = s2; olds[2] = s1; olds[3] = o2;
    news[0] = a; news[1] = a + 2; news[2] = b; news[3] = b + 2;
    for (q = 0; q < 4; ++q) {
        tw[q] = m->twin[olds[q]];
        for (r = 0; r < 4; ++r)
            if (tw[q] == olds[r]) {
                tw[q] = news[r];
                break;
            }
    }
    /* t = (k, i, l): opposite k is i-l, opposite i is l-k (new), opposite l is k-i */
    m->vert[a] = k; m->vert[a + 1] = i; m->vert[a + 2] = l;
    m->len[a] = lil; m->len[a + 1] = lkl; m->len[a + 2] = lki;
    /* t2 = (l, j, k): opposite l is j-k, opposite j is k-l (new), opposite k is l-j */
    m->vert[b] = l; m->vert[b + 1] = j; m->vert[b + 2] = k;
    m->len[b] = ljk; m->len[b + 1] = lkl; m->len[b + 2] = llj;
    m->twin[a + 1] = b + 1;
    m->twin[b + 1] = a + 1;
    for (q = 0; q < 4; ++q) {
        m->twin[news[q]] = tw[q];
        if (tw[q] >= 0) m->twin[tw[q]] = news[q];
    }
    return 1;
}

/* Weight-sign census: negative edges (interior and boundary) and the smallest weight. */
static void impinn__itri_census(const impinn__itri *m, int *neg, int *neg_boundary,
                                double *min_w)
{
    int s, ns = 3 * m->ntri;
    *neg = *neg_boundary = 0;
    *min_w = HUGE_VAL;
    for (s = 0; s < ns; ++s) {
        int o = m->twin[s];
        double ca, cb, w;
        if (o >= 0 && o < s) continue; /* each interior edge once */
        ca = impinn__slot_cot(m, s);
        cb = o >= 0 ? impinn__slot_cot(m, o) : 0.0;
        w = 0.5 * (ca + cb);
        if (w < *min_w) *min_w = w;
        if (impinn__weight_negative(ca, cb)) {
            (*neg)++;
            if (o < 0) (*neg_boundary)++;
        }
    }
}

/* The smallest weight, boundary edges counted as 0 (clamped) when negative. */
static double impinn__itri_min_interior(const impinn__itri *m)
{
    int s, ns = 3 * m->ntri;
    double min_w = HUGE_VAL;
    for (s = 0; s < ns; ++s) {
        int o = m->twin[s];
        double w;
        if (o >= 0 && o < s) continue;
        w = 0.5 * (impinn__slot_cot(m, s) + (o >= 0 ? impinn__slot_cot(m, o) : 0.0));
        if (o < 0 && w < 0.0) w = 0.0;
        if (w < min_w) min_w = w;
    }
    return min_w;
}

/* Fisher-Springborn-Bobenko-Schroder: a stack of slots to check; a non-Delaunay interior
   edge (cot alpha + cot beta < 0) is flipped and the four edges around it are re-checked.
   `mark` says a slot is on the stack (slots change meaning after a flip, but every slot on
   the stack is re-examined with its current edge, so nothing is missed). Returns the number
   of flips, or -1 (no memory) / -2 (no termination within the cap). */
static long impinn__itri_delaunay(impinn__itri *m)
{
    int ns = 3 * m->ntri, top = 0, s;
    long flips = 0, cap = 64L * ns + 1000;
    int *stack = IMPINN__CAST(int *, impinn__calloc((size_t)ns, sizeof(int)));
    unsigned char *mark = IMPINN__CAST(unsigned char *, impinn__calloc((size_t)ns, 1));
    if (!stack || !mark) {
        IMPINN_FREE(stack);
        IMPINN_FREE(mark);
        return -1;
    }
    for (s = ns - 1; s >= 0; --s) {
        stack[top++] = s;
        mark[s] = 1;
    }
    while (top > 0) {
        int o, a, b, q[4], e;
        s = stack[--top];
        mark[s] = 0;
        o = m->twin[s];
        if (o < 0) continue;
        if (!impinn__weight_negative(impinn__slot_cot(m, s), impinn__slot_cot(m, o))) continue;
        if (!impinn__itri_flip(m, s)) continue; /* stays negative: counted in the quality */
        if (++flips > cap) {
            flips = -2;
            break;
        }
        a = 3 * (s / 3);
        b = 3 * (o / 3);
        q[0] = a; q[1] = a + 2; q[2] = b; q[3] = b + 2;
        for (e = 0; e < 4; ++e) {
            int qe = q[e], tw = m->twin[qe];
            if (tw >= 0 && mark[tw]) continue; /* its twin slot is already queued */
            if (!mark[qe]) {
                mark[qe] = 1;
                stack[top++] = qe; /* fits: each slot is on the stack at most once */
            }
        }
    }
    IMPINN_FREE(stack);
    IMPINN_FREE(mark);
    return flips;
}

/* Sort a short row by column (insertion sort), carrying two value arrays along. */
static void impinn__sort_row(int *col, double *a, double *b, int len)
{
    int p, q;
    for (p = 1; p < len; ++p) {
        int c = col[p];
        double va = a[p], vb = b[p];
        for (q = p - 1; q >= 0 && col[q] > c; --q) {
            col[q + 1] = col[q];
            a[q + 1] = a[q];
            b[q + 1] = b[q];
        }
        col[q + 1] = c;
        a[q + 1] = va;
        b[q + 1] = vb;
    }
}

/* Assemble K (CSR off-diagonal + diagonal), the lumped mass and, when asked, the consistent
   mass from the intrinsic triangulation. K_diag is -(row sum of K_off) summed in row order,
   so K 1 == 0 in floating point exactly when the product sums in the same order. */
static impinn_result impinn__sfem_assemble(impinn_sfem *s, const impinn__itri *m,
                                           impinn_error *err)
{
    int nv = m->nv, t, c, v, p, nnz = 0;
    size_t cap = (size_t)6 * (size_t)m->ntri;
    int *cnt = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    int *tcol = IMPINN__CAST(int *, impinn__calloc(cap, sizeof(int)));
    double *tk = IMPINN__CAST(double *, impinn__calloc(cap, sizeof(double)));
    double *tm = IMPINN__CAST(double *, impinn__calloc(cap, sizeof(double)));
    int *fill = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    impinn_result r = IMPINN_OK;
    if (!cnt || !tcol || !tk || !tm || !fill) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory assembling K");
        goto done;
    }
    /* directed entries of every non-loop edge, bucketed by row */
    for (t = 0; t < m->ntri; ++t)
        for (c = 0; c < 3; ++c) {
            int a = m->vert[3 * t + (c + 1) % 3], b = m->vert[3 * t + (c + 2) % 3];
            if (a == b) continue;
            cnt[a + 1]++;
            cnt[b + 1]++;
        }
    for (v = 0; v < nv; ++v) cnt[v + 1] += cnt[v];
    for (t = 0; t < m->ntri; ++t) {
        double A = impinn__slot_area(m, t);
        for (c = 0; c < 3; ++c) {
            int sl = 3 * t + c, a = m->vert[3 * t + (c + 1) % 3], b = m->vert[3 * t + (c + 2) % 3];
            double w = 0.5 * impinn__slot_cot(m, sl);
            if (m->twin[sl] < 0 && w < 0.0 && s->cfg.delaunay == 1) { /* see quality.clamped */
                w = 0.0;
                s->quality.clamped++;
            }
            s->mass[m->vert[sl]] += A / 3.0;
            if (s->M_diag) s->M_diag[m->vert[sl]] += A / 6.0;
            if (a == b) {
                if (s->M_diag) s->M_diag[a] += A / 6.0; /* both loop entries are diagonal */
                continue;                               /* K: +w - w on the diagonal = 0 */
            }
            p = cnt[a] + fill[a]++;
            tcol[p] = b; tk[p] = -w; tm[p] = A / 12.0;
            p = cnt[b] + fill[b]++;
            tcol[p] = a; tk[p] = -w; tm[p] = A / 12.0;
        }
    }
    /* sort, merge duplicates, compact */
    s->row_ptr = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    if (!s->row_ptr) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (row_ptr)");
        goto done;
    }
    for (v = 0; v < nv; ++v) {
        int b0 = cnt[v], len = cnt[v + 1] - cnt[v], q;
        impinn__sort_row(tcol + b0, tk + b0, tm + b0, len);
        s->row_ptr[v] = nnz;
        for (q = 0; q < len; ++q) {
            if (nnz > s->row_ptr[v] && tcol[b0 + q] == tcol[nnz - 1]) { /* compaction moves left */
                tk[nnz - 1] += tk[b0 + q];
                tm[nnz - 1] += tm[b0 + q];
            } else {
                tcol[nnz] = tcol[b0 + q];
                tk[nnz] = tk[b0 + q];
                tm[nnz] = tm[b0 + q];
                nnz++;
            }
        }
    }
    s->row_ptr[nv] = nnz;
    s->nnz = nnz;
    s->col = IMPINN__CAST(int *, impinn__calloc((size_t)nnz, sizeof(int)));
    s->K_off = IMPINN__CAST(double *, impinn__calloc((size_t)nnz, sizeof(double)));
    if (s->M_diag) s->M_off = IMPINN__CAST(double *, impinn__calloc((size_t)nnz, sizeof(double)));
    if (!s->col || !s->K_off || (s->M_diag && !s->M_off)) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (CSR)");
        goto done;
    }
    memcpy(s->col, tcol, (size_t)nnz * sizeof(int));
    memcpy(s->K_off, tk, (size_t)nnz * sizeof(double));
    if (s->M_off) memcpy(s->M_off, tm, (size_t)nnz * sizeof(double));
    for (v = 0; v < nv; ++v) {
        double sum = 0.0;
        for (p = s->row_ptr[v]; p < s->row_ptr[v + 1]; ++p) sum += s->K_off[p];
        s->K_diag[v] = -sum;
    }
done:
    IMPINN_FREE(cnt);
    IMPINN_FREE(tcol);
    IMPINN_FREE(tk);
    IMPINN_FREE(tm);
    IMPINN_FREE(fill);
    return r;
}

#define IMPINN__SFEM_HIST 5 /* longest extrapolation history */
#define IMPINN__SFEM_BS 512 /* rows of a block: the unit of threading and of reductions */
#define IMPINN__SFEM_NSUM 8 /* partial sums a block kernel may return */
/* Workspace: pair vectors (component 0 = U, 1 = V), each component a block of nv values with
   halo_ zeros on both sides, so the stencil reads x[i +- (n+1)] without bounds tests. */
enum {
    IMPINN__SW_X,                                     /* solution / initial guess */
    IMPINN__SW_H0,                                    /* extrapolation history (a ring) */
    IMPINN__SW_B = IMPINN__SW_H0 + IMPINN__SFEM_HIST, /* right-hand side */
    IMPINN__SW_R, IMPINN__SW_P, IMPINN__SW_Q,         /* CG residual, direction, A p */
    IMPINN__SW_D, IMPINN__SW_ID,                      /* diagonal of A and its inverse */
    IMPINN__SW_E,                                     /* balance weights a0 m + rd */
    IMPINN__SW_S0, IMPINN__SW_S1,                     /* source at t^n and t^(n-1) */
    IMPINN__SW_COUNT
};
static double *impinn__sw(const impinn_sfem *s, int k, int c)
{
    size_t vs = (size_t)s->nv + 2 * (size_t)s->halo_;
    return s->w_ + (size_t)k * 2 * vs + (size_t)c * vs + (size_t)s->halo_;
}
/* Offset array o of a stencil (stride nv + halo_, halo_ zeros in front). */
static double *impinn__st(const impinn_sfem *s, double *base, int o)
{
    return base + (size_t)o * ((size_t)s->nv + (size_t)s->halo_) + (size_t)s->halo_;
}

#if defined(__cplusplus) && (defined(__GNUC__) || defined(__clang__))
#define IMPINN__RESTRICT __restrict__
#elif defined(__cplusplus)
#define IMPINN__RESTRICT
#else
#define IMPINN__RESTRICT restrict
#endif

IMPINN_DEF void impinn_sfem_destroy(impinn_sfem *s)
{
    if (!s) return;
    IMPINN_FREE(s->z);
    IMPINN_FREE(s->F);
    IMPINN_FREE(s->U);
    IMPINN_FREE(s->V);
    IMPINN_FREE(s->mass);
    IMPINN_FREE(s->K_diag);
    IMPINN_FREE(s->row_ptr);
    IMPINN_FREE(s->col);
    IMPINN_FREE(s->K_off);
    IMPINN_FREE(s->M_diag);
    IMPINN_FREE(s->M_off);
    IMPINN_FREE(s->tri);
    IMPINN_FREE(s->w_);
    IMPINN_FREE(s->ks_);
    IMPINN_FREE(s->ms_);
    IMPINN_FREE(s->as_);
    IMPINN_FREE(s->rem_row_);
    IMPINN_FREE(s->rem_col_);
    IMPINN_FREE(s->rem_k_);
    IMPINN_FREE(s->rem_m_);
    IMPINN_FREE(s->blk_);
    IMPINN_FREE(s->rem_blk_);
    memset(s, 0, sizeof *s);
}

/* Split the CSR off-diagonal into the symmetric stencil K_(i,i+o), o in {1, n-1, n, n+1}
   (every lifted-grid edge and most flipped ones), stored once for i < i+o, and a remainder
   (long intrinsic edges, both directions, sorted by row). lag_ = the largest |i - j|. */
static impinn_result impinn__sfem_split(impinn_sfem *s, impinn_error *err)
{
    const int n = s->n, nv = s->nv;
    size_t cs;
    int i, e, o, nrem = 0, lag = 0, q;
    s->off_[0] = 1;
    s->off_[1] = n - 1;
    s->off_[2] = n;
    s->off_[3] = n + 1;
    s->halo_ = n + 1;
    cs = (size_t)nv + (size_t)s->halo_;
    s->ks_ = IMPINN__CAST(double *, impinn__calloc(4 * cs, sizeof(double)));
    if (s->M_off) s->ms_ = IMPINN__CAST(double *, impinn__calloc(4 * cs, sizeof(double)));
    if (s->M_off) s->as_ = IMPINN__CAST(double *, impinn__calloc(8 * cs, sizeof(double)));
    if (!s->ks_ || (s->M_off && (!s->ms_ || !s->as_)))
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (stencil)");
    for (q = 0; q < 4; ++q) s->as_key_[q] = -1.0; /* nothing built yet */
    for (i = 0; i < nv; ++i)
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            int d = s->col[e] - i, hit = 0;
            if (d > lag) lag = d;
            if (-d > lag) lag = -d;
            for (o = 0; o < 4; ++o) hit |= d == s->off_[o] || -d == s->off_[o];
            if (!hit) nrem++;
        }
    s->lag_ = lag;
    s->nrem_ = nrem;
    s->rem_row_ = IMPINN__CAST(int *, impinn__calloc((size_t)nrem, sizeof(int)));
    s->rem_col_ = IMPINN__CAST(int *, impinn__calloc((size_t)nrem, sizeof(int)));
    s->rem_k_ = IMPINN__CAST(double *, impinn__calloc((size_t)nrem, sizeof(double)));
    s->rem_m_ = IMPINN__CAST(double *, impinn__calloc((size_t)nrem, sizeof(double)));
    if (!s->rem_row_ || !s->rem_col_ || !s->rem_k_ || !s->rem_m_)
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (stencil)");
    nrem = 0;
    for (i = 0; i < nv; ++i)
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            int d = s->col[e] - i, hit = -1;
            for (o = 3; o >= 0; --o) /* n = 2 has 1 == n - 1: the first match wins */
                if (d == s->off_[o] || -d == s->off_[o]) hit = o;
            if (hit >= 0) {
                if (d > 0) { /* the mirror entry (j, i) carries the same value */
                    impinn__st(s, s->ks_, hit)[i] = s->K_off[e];
                    if (s->ms_) impinn__st(s, s->ms_, hit)[i] = s->M_off[e];
                }
                continue;
            }
            s->rem_row_[nrem] = i;
            s->rem_col_[nrem] = s->col[e];
            s->rem_k_[nrem] = s->K_off[e];
            s->rem_m_[nrem] = s->M_off ? s->M_off[e] : 0.0;
            nrem++;
        }
    s->nblk_ = (nv + IMPINN__SFEM_BS - 1) / IMPINN__SFEM_BS;
    s->blk_ = IMPINN__CAST(double *, impinn__calloc((size_t)s->nblk_ * IMPINN__SFEM_NSUM,
                                                    sizeof(double)));
    s->rem_blk_ = IMPINN__CAST(int *, impinn__calloc((size_t)s->nblk_ + 1, sizeof(int)));
    if (!s->blk_ || !s->rem_blk_)
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (blocks)");
    for (q = 0, e = 0; q <= s->nblk_; ++q) { /* rem_row_ ascends */
        while (e < nrem && s->rem_row_[e] < q * IMPINN__SFEM_BS) ++e;
        s->rem_blk_[q] = e;
    }
    return IMPINN_OK;
}

#define IMPINN__SFEM_VALUE_I(f) "%d", o->f
#define IMPINN__SFEM_VALUE_E(f) "%d", (int)o->f
#define IMPINN__SFEM_VALUE_D(f) "%g", o->f
#define IMPINN__SFEM_CHK(kind, f, def, lo, hi, need) \
    if (!((double)o->f >= (lo) && (double)o->f <= (hi))) \
        return impinn__sfem_bad(err, #f, need, IMPINN__SFEM_VALUE_##kind(f));

/* "impinn_sfem_create: name = value (need ...)" */
static impinn_result impinn__sfem_bad(impinn_error *err, const char *name, const char *need,
                                      const char *fmt, ...)
{
    char value[64];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(value, sizeof value, fmt, ap);
    va_end(ap);
    return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_sfem_create: %s = %s (need %s)", name,
                        value, need);
}

#define IMPINN__SFEM_INTEGRAL_I 1
#define IMPINN__SFEM_INTEGRAL_E 1
#define IMPINN__SFEM_INTEGRAL_D 0
#define IMPINN__SFEM_STORE_I(f) c->f = (int)value;
#define IMPINN__SFEM_STORE_E(f) c->f = (impinn_sfem_scheme)(int)value;
#define IMPINN__SFEM_STORE_D(f) c->f = value;
#define IMPINN__SFEM_SET(kind, f, def, lo, hi, need)                                           \
    if (strcmp(name, #f) == 0) {                                                               \
        if (!(value >= (lo) && value <= (hi)) ||                                               \
            (IMPINN__SFEM_INTEGRAL_##kind && value != floor(value)))                           \
            return impinn__fail(err, IMPINN_ERR_RANGE, "sfem.%s = %g (need %s)", #f, value,    \
                                need);                                                         \
        IMPINN__SFEM_STORE_##kind(f) impinn__ok(err);                                          \
        return IMPINN_OK;                                                                      \
    }
IMPINN_DEF impinn_result impinn_sfem_config_set(impinn_sfem_config *c, const char *name,
                                                double value, impinn_error *err)
{
    if (!c || !name)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_config_set: NULL argument");
    IMPINN__SFEM_FIELDS(IMPINN__SFEM_SET) /* one test per field, the table's ranges */
    return impinn__fail(err, IMPINN_ERR_ARGUMENT, "sfem.%s: no such numeric field", name);
}
#undef IMPINN__SFEM_SET
#undef IMPINN__SFEM_STORE_I
#undef IMPINN__SFEM_STORE_E
#undef IMPINN__SFEM_STORE_D
#undef IMPINN__SFEM_INTEGRAL_I
#undef IMPINN__SFEM_INTEGRAL_E
#undef IMPINN__SFEM_INTEGRAL_D

static impinn_result impinn__sfem_check_options(const impinn_sfem_config *o, impinn_error *err)
{
    IMPINN__SFEM_FIELDS(IMPINN__SFEM_CHK) /* also catches NaN: every comparison fails */
    if (o->dt_min > o->dt_max)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_create: dt_min = %g, dt_max = %g (need dt_min <= dt_max)",
                            o->dt_min, o->dt_max);
    return IMPINN_OK;
}
#undef IMPINN__SFEM_CHK
#undef IMPINN__SFEM_VALUE_I
#undef IMPINN__SFEM_VALUE_E
#undef IMPINN__SFEM_VALUE_D

/* The lifted grid: heights and feed at the vertices, two triangles a cell with their 3D
   chord lengths; *mean_len = the mean edge length. */
static impinn_result impinn__sfem_lift(impinn_sfem *s, const impinn_scene *scene,
                                       impinn__itri *m, double *mean_len, impinn_error *err)
{
    const int n = s->n;
    const double h = 1.0 / (n - 1);
    int i, j, t;
    *mean_len = 0.0;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double hh[6], u = i * h, v = j * h;
            impinn_height(scene, u, v, hh);
            if (!impinn__finite(hh[0]))
                return impinn__fail(err, IMPINN_ERR_NUMERIC,
                                    "impinn_sfem_create: height z(%g, %g) = %g is not finite", u, v,
                                    hh[0]);
            s->z[j * n + i] = hh[0];
            s->F[j * n + i] = impinn_feed_rate(scene, u, v);
        }
    /* two triangles a cell, split along (i,j)-(i+1,j+1); lengths are 3D chords */
    for (j = 0, t = 0; j < n - 1; ++j)
        for (i = 0; i < n - 1; ++i) {
            int a = j * n + i, b = a + 1, cc = a + n + 1, d = a + n, k2, q;
            int tv[2][3];
            tv[0][0] = a; tv[0][1] = b; tv[0][2] = cc;
            tv[1][0] = a; tv[1][1] = cc; tv[1][2] = d;
            for (k2 = 0; k2 < 2; ++k2, ++t)
                for (q = 0; q < 3; ++q) {
                    int p0 = tv[k2][(q + 1) % 3], p1 = tv[k2][(q + 2) % 3];
                    double du = h * (p0 % n - p1 % n), dv = h * (p0 / n - p1 / n);
                    double dz = s->z[p0] - s->z[p1];
                    m->vert[3 * t + q] = tv[k2][q];
                    m->len[3 * t + q] = sqrt(du * du + dv * dv + dz * dz);
                    *mean_len += m->len[3 * t + q];
                }
        }
    *mean_len /= 3.0 * m->ntri;
    return IMPINN_OK;
}

/* Angle range and area of the triangulation in use, into the quality report. */
static void impinn__sfem_angles(impinn_sfem *s, const impinn__itri *m)
{
    double min_ang = HUGE_VAL, max_ang = 0.0, area = 0.0;
    int t, c;
    for (t = 0; t < m->ntri; ++t) {
        double A = impinn__slot_area(m, t);
        area += A;
        for (c = 0; c < 3; ++c) {
            const double *l = m->len + 3 * t;
            double a = l[c], b = l[(c + 1) % 3], cc = l[(c + 2) % 3];
            double ang = atan2(4.0 * A, b * b + cc * cc - a * a) * (180.0 / IMPINN__PI);
            if (ang < min_ang) min_ang = ang;
            if (ang > max_ang) max_ang = ang;
        }
    }
    s->quality.vertices = s->nv;
    s->quality.triangles = m->ntri;
    s->quality.min_angle_deg = min_ang;
    s->quality.max_angle_deg = max_ang;
    s->quality.area = area;
}

/* Mesh, quality, matrices. */
static impinn_result impinn__sfem_build(impinn_sfem *s, const impinn_scene *scene,
                                        impinn_error *err)
{
    int n = s->n, nv = s->nv, i, t;
    double h = 1.0 / (n - 1), mean_len = 0.0;
    impinn__itri m;
    impinn_result r = IMPINN_OK;
    long flips = 0;
    m.nv = nv;
    m.ntri = 2 * (n - 1) * (n - 1);
    m.vert = IMPINN__CAST(int *, impinn__calloc((size_t)3 * m.ntri, sizeof(int)));
    m.twin = IMPINN__CAST(int *, impinn__calloc((size_t)3 * m.ntri, sizeof(int)));
    m.len = IMPINN__CAST(double *, impinn__calloc((size_t)3 * m.ntri, sizeof(double)));
    if (!m.vert || !m.twin || !m.len) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (mesh, n = %d)",
                         n);
        goto done;
    }
    if ((r = impinn__sfem_lift(s, scene, &m, &mean_len, err)) != IMPINN_OK) goto done;
    if (!impinn__itri_link(&m)) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (adjacency)");
        goto done;
    }
    if (s->cfg.mollify > 0.0)
        s->quality.mollify_eps = impinn__mollify(m.len, m.ntri, s->cfg.mollify * mean_len);
    for (t = 0; t < m.ntri; ++t) {
        const double *l = m.len + 3 * t;
        double A = impinn__slot_area(&m, t);
        if (!(A > 0.0) || !impinn__finite(A)) {
            int a = m.vert[3 * t];
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_create: triangle %d at (u,v) = (%g, %g) is degenerate "
                             "(edge lengths %.17g, %.17g, %.17g); enable mollification "
                             "(config mollify > 0) or use a smoother surface", t, (a % n) * h,
                             (a / n) * h, l[0], l[1], l[2]);
            goto done;
        }
    }
    {
        int neg, negb;
        double mw;
        impinn__itri_census(&m, &neg, &negb, &mw);
        s->quality.negative_lifted = neg;
    }
    if (s->cfg.delaunay) {
        flips = impinn__itri_delaunay(&m);
        if (flips == -1) {
            r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (flips)");
            goto done;
        }
        if (flips == -2) {
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_create: intrinsic Delaunay flips did not terminate");
            goto done;
        }
    }
    s->quality.flips = (int)flips;
    impinn__itri_census(&m, &s->quality.negative_weights, &s->quality.negative_boundary,
                        &s->quality.min_weight);
    if (s->cfg.delaunay == 1) { /* the boundary weights that will be clamped to 0 */
        s->quality.negative_weights -= s->quality.negative_boundary;
        if (s->quality.negative_boundary > 0 && s->quality.min_weight < 0.0)
            s->quality.min_weight = impinn__itri_min_interior(&m);
    }
    impinn__sfem_angles(s, &m);
    if ((r = impinn__sfem_assemble(s, &m, err)) != IMPINN_OK) goto done;
    if ((r = impinn__sfem_split(s, err)) != IMPINN_OK) goto done;
    s->quality.edges = s->nnz / 2;
    s->ntri = m.ntri;
    s->tri = m.vert;
    m.vert = NULL;
    for (i = 0; i < nv; ++i)
        if (!impinn__finite(s->K_diag[i]) || !(s->mass[i] > 0.0)) {
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_create: vertex %d: stiffness or mass not finite", i);
            goto done;
        }
done:
    IMPINN_FREE(m.vert);
    IMPINN_FREE(m.twin);
    IMPINN_FREE(m.len);
    return r;
}

static impinn_result impinn__sfem_create(impinn_sfem *out, const impinn_scene *scene,
                                         const impinn_sfem_config *config, impinn_error *err);

IMPINN_DEF impinn_result impinn_sfem_create(impinn_sfem *out, const impinn_scene *scene,
                                            const impinn_sfem_config *config, impinn_error *err)
{
    impinn_result r = impinn__sfem_create(out, scene, config, err);
    if (r != IMPINN_OK && out) memset(out, 0, sizeof *out); /* empty: destroy accepts it */
    return r;
}

static impinn_result impinn__sfem_create(impinn_sfem *out, const impinn_scene *scene,
                                         const impinn_sfem_config *config, impinn_error *err)
{
    impinn_sfem_config o;
    impinn_sfem tmp, *s = &tmp;
    impinn_result r;
    size_t nv;
    int i;
    if (!out || !scene || !config)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_create: NULL argument");
    o = *config;
    if ((r = impinn__sfem_check_options(&o, err)) != IMPINN_OK) return r;
    if (!impinn__finite(scene->Du) || !impinn__finite(scene->Dv) || scene->Du < 0.0 ||
        scene->Dv < 0.0 || !impinn__finite(scene->k) || scene->k < 0.0 ||
        !impinn__finite(scene->F0) || scene->F0 < 0.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_create: scene Du = %g, Dv = %g, F0 = %g, k = %g (need "
                            "finite and >= 0)", scene->Du, scene->Dv, scene->F0, scene->k);
    if (!impinn__finite(scene->T) || scene->T <= 0.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_create: scene T = %g (need a finite T > 0)", scene->T);
    memset(s, 0, sizeof *s);
    s->cfg = o;
    s->n = o.n;
    s->nv = o.n * o.n;
    nv = (size_t)s->nv;
    s->Du = scene->Du;
    s->Dv = scene->Dv;
    s->k = scene->k;
    s->halo_ = o.n + 1;
    for (i = 0; i < IMPINN__SFEM_HIST; ++i) s->hist_[i] = i;
    s->z = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->F = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->U = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->V = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->mass = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->K_diag = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    if (o.consistent_mass) s->M_diag = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->w_ = IMPINN__CAST(double *, impinn__calloc((nv + 2 * (size_t)s->halo_) * 2 *
                                                      IMPINN__SW_COUNT, sizeof(double)));
    if (!s->z || !s->F || !s->U || !s->V || !s->mass || !s->K_diag || !s->w_ ||
        (o.consistent_mass && !s->M_diag)) {
        impinn_sfem_destroy(s);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_create: out of memory (n = %d)",
                            o.n);
    }
    if ((r = impinn__sfem_build(s, scene, err)) != IMPINN_OK) {
        impinn_sfem_destroy(s);
        return r;
    }
    for (i = 0; i < s->nv; ++i) {
        double h = 1.0 / (s->n - 1);
        impinn_initial_condition(scene, (i % s->n) * h, (i / s->n) * h, &s->U[i], &s->V[i]);
    }
    s->mass0 = 0.0;
    for (i = 0; i < s->nv; ++i) s->mass0 += s->mass[i] * s->U[i];
    s->dt_next = o.dt;
    s->dkey_[0] = -1.0; /* nothing built */
    s->src_t_[0] = s->src_t_[1] = -HUGE_VAL;
    s->threads_ = 1;
#ifdef _OPENMP
    s->threads_ = o.threads > 0 ? o.threads : omp_get_max_threads();
#endif
    *out = tmp;
    impinn__ok(err);
    return IMPINN_OK;
}

/* The pair operator A_c = diag(D_c) + scale_c (stencil_c + remainder_c), c = 0, 1. Lumped
   mass: stencil_c = K for both and scale_c = dt D_c. Consistent: stencil_c = a_c M + b_c K
   (built once per (a, b)) and scale_c = 1. Remainder values: ra_c M + rb_c K. */
typedef struct impinn__op {
    const double *D[2];
    double *st[2]; /* base of the 4 offset arrays */
    double scale[2], ra[2], rb[2];
} impinn__op;

static void impinn__sfem_op(impinn_sfem *s, const double a[2], const double b[2], impinn__op *op)
{
    int c, o, i;
    for (c = 0; c < 2; ++c) {
        op->D[c] = impinn__sw(s, IMPINN__SW_D, c);
        op->ra[c] = s->M_off ? a[c] : 0.0;
        op->rb[c] = b[c];
        if (!s->M_off) {
            op->st[c] = s->ks_;
            op->scale[c] = b[c];
            continue;
        }
        op->st[c] = s->as_ + (size_t)c * 4 * ((size_t)s->nv + (size_t)s->halo_);
        op->scale[c] = 1.0;
        if (s->as_key_[2 * c] != a[c] || s->as_key_[2 * c + 1] != b[c]) {
            for (o = 0; o < 4; ++o) {
                double *dst = impinn__st(s, op->st[c], o);
                const double *km = impinn__st(s, s->ks_, o), *mm = impinn__st(s, s->ms_, o);
                for (i = 0; i < s->nv; ++i) dst[i] = a[c] * mm[i] + b[c] * km[i];
            }
            s->as_key_[2 * c] = a[c];
            s->as_key_[2 * c + 1] = b[c];
        }
    }
}

/* y = A_c x on rows [lo, hi) of one component; returns sum x_i y_i over those rows. The four
   offset arrays give K_(i,i+o) and, read at i - o, K_(i,i-o) (symmetry). */
static double impinn__sfem_rows(const impinn_sfem *s, const impinn__op *op, int c, int lo, int hi,
                                const double *IMPINN__RESTRICT x, double *IMPINN__RESTRICT y)
{
    const double *IMPINN__RESTRICT d = op->D[c];
    const double *IMPINN__RESTRICT k0 = impinn__st(s, op->st[c], 0);
    const double *IMPINN__RESTRICT k1 = impinn__st(s, op->st[c], 1);
    const double *IMPINN__RESTRICT k2 = impinn__st(s, op->st[c], 2);
    const double *IMPINN__RESTRICT k3 = impinn__st(s, op->st[c], 3);
    const int o0 = s->off_[0], o1 = s->off_[1], o2 = s->off_[2], o3 = s->off_[3];
    const double sc = op->scale[c];
    double dot = 0.0, part[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int i, l;
    /* blocks of 8 with 8 partial sums: a fixed trip count that -O2 vectorizes */
    for (i = lo; i + 8 <= hi; i += 8)
        for (l = 0; l < 8; ++l) {
            const int j = i + l;
            double acc = k0[j] * x[j + o0] + k0[j - o0] * x[j - o0] + k1[j] * x[j + o1] +
                         k1[j - o1] * x[j - o1] + k2[j] * x[j + o2] + k2[j - o2] * x[j - o2] +
                         k3[j] * x[j + o3] + k3[j - o3] * x[j - o3];
            double yj = d[j] * x[j] + sc * acc;
            y[j] = yj;
            part[l] += x[j] * yj;
        }
    for (; i < hi; ++i) {
        double acc = k0[i] * x[i + o0] + k0[i - o0] * x[i - o0] + k1[i] * x[i + o1] +
                     k1[i - o1] * x[i - o1] + k2[i] * x[i + o2] + k2[i - o2] * x[i - o2] +
                     k3[i] * x[i + o3] + k3[i - o3] * x[i - o3];
        double yi = d[i] * x[i] + sc * acc;
        y[i] = yi;
        dot += x[i] * yi;
    }
    for (l = 0; l < 8; ++l) dot += part[l];
    return dot;
}

/* Block kernels: fn works on rows [lo, hi) of row block b and may leave up to
   IMPINN__SFEM_NSUM partial sums in sums (zeroed before the call). impinn__sfem_blocks runs
   every block (in parallel when threads_ > 1) and adds the sums in block order, so no result
   depends on the thread count. */
typedef void (*impinn__sfem_blk_fn)(impinn_sfem *s, void *ctx, int b, int lo, int hi,
                                    double *sums);

static void impinn__sfem_reduce(const impinn_sfem *s, int nsum, double *out)
{
    int b, j;
    for (j = 0; j < nsum; ++j) {
        out[j] = 0.0;
        for (b = 0; b < s->nblk_; ++b) out[j] += s->blk_[(size_t)b * IMPINN__SFEM_NSUM + j];
    }
}

static void impinn__sfem_blocks(impinn_sfem *s, impinn__sfem_blk_fn fn, void *ctx, int nsum,
                                double *out)
{
    const int nb = s->nblk_, nv = s->nv;
    int b;
#ifdef _OPENMP
    const int nt = s->threads_ < nb ? s->threads_ : nb;
#pragma omp parallel for schedule(static) num_threads(nt) if (nt > 1)
#endif
    for (b = 0; b < nb; ++b) {
        double *ps = s->blk_ + (size_t)b * IMPINN__SFEM_NSUM;
        const int lo = b * IMPINN__SFEM_BS;
        const int hi = lo + IMPINN__SFEM_BS < nv ? lo + IMPINN__SFEM_BS : nv;
        int j;
        for (j = 0; j < nsum; ++j) ps[j] = 0.0;
        fn(s, ctx, b, lo, hi, ps);
    }
    impinn__sfem_reduce(s, nsum, out);
}

/* CG state shared by the kernels: the operator, the active components, beta and alpha, and
   the alpha of an x update still owed (x += alpha p is applied lazily, in the sweep that
   next reads p, so the residual update does not stream x). */
typedef struct impinn__cg_ctx {
    const impinn__op *op;
    int act[2];
    double be[2], al[2], xal[2];
} impinn__cg_ctx;

/* x += xal p (an owed update), then p = D^-1 r + beta p for the active components, on rows
   [lo, hi). */
static void impinn__sfem_k_update(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sums)
{
    const impinn__cg_ctx *cx = (const impinn__cg_ctx *)ctx;
    int c, i, l;
    (void)b;
    (void)sums;
    for (c = 0; c < 2; ++c) {
        double *IMPINN__RESTRICT P = impinn__sw(s, IMPINN__SW_P, c);
        double *IMPINN__RESTRICT X = impinn__sw(s, IMPINN__SW_X, c);
        const double *IMPINN__RESTRICT R = impinn__sw(s, IMPINN__SW_R, c);
        const double *IMPINN__RESTRICT iD = impinn__sw(s, IMPINN__SW_ID, c);
        const double be = cx->be[c], xa = cx->xal[c];
        if (xa != 0.0) {
            if (cx->act[c]) {
                for (i = lo; i + 8 <= hi; i += 8) /* fixed trip count: vectorized at -O2 */
                    for (l = 0; l < 8; ++l) {
                        X[i + l] += xa * P[i + l];
                        P[i + l] = iD[i + l] * R[i + l] + be * P[i + l];
                    }
                for (; i < hi; ++i) {
                    X[i] += xa * P[i];
                    P[i] = iD[i] * R[i] + be * P[i];
                }
            } else {
                for (i = lo; i < hi; ++i) X[i] += xa * P[i];
            }
        } else if (cx->act[c]) {
            for (i = lo; i + 8 <= hi; i += 8)
                for (l = 0; l < 8; ++l) P[i + l] = iD[i + l] * R[i + l] + be * P[i + l];
            for (; i < hi; ++i) P[i] = iD[i] * R[i] + be * P[i];
        }
    }
}

/* q = A p on the rows of block b (stencil, then the block's remainder entries); sums[c] = the
   block's part of p.q. */
static void impinn__sfem_k_rows(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sums)
{
    const impinn__cg_ctx *cx = (const impinn__cg_ctx *)ctx;
    int c, e;
    for (c = 0; c < 2; ++c) {
        double *Q = impinn__sw(s, IMPINN__SW_Q, c);
        const double *P = impinn__sw(s, IMPINN__SW_P, c);
        const double ra = cx->op->ra[c], rb = cx->op->rb[c];
        double dot;
        if (!cx->act[c]) continue;
        dot = impinn__sfem_rows(s, cx->op, c, lo, hi, P, Q);
        for (e = s->rem_blk_[b]; e < s->rem_blk_[b + 1]; ++e) {
            const int r = s->rem_row_[e];
            const double v = (ra * s->rem_m_[e] + rb * s->rem_k_[e]) * P[s->rem_col_[e]];
            Q[r] += v;
            dot += P[r] * v;
        }
        sums[c] = dot;
    }
}

/* One CG sweep: the owed x update and p = D^-1 r + beta p, then q_c = A_c p_c for the active
   components, returning p.q per component. One thread fuses the two: the update runs lag_
   rows ahead of the product in the same sweep (one pass over memory instead of two), with the
   same block sums. */
static void impinn__sfem_matvec(impinn_sfem *s, impinn__cg_ctx *cx, double pq[2])
{
    int b, done = 0;
    if (s->threads_ > 1) {
        impinn__sfem_blocks(s, impinn__sfem_k_update, cx, 0, NULL);
        cx->xal[0] = cx->xal[1] = 0.0;
        impinn__sfem_blocks(s, impinn__sfem_k_rows, cx, 2, pq);
        return;
    }
    for (b = 0; b < s->nblk_; ++b) {
        double *ps = s->blk_ + (size_t)b * IMPINN__SFEM_NSUM;
        const int lo = b * IMPINN__SFEM_BS;
        const int hi = lo + IMPINN__SFEM_BS < s->nv ? lo + IMPINN__SFEM_BS : s->nv;
        const int ahead = hi + s->lag_ < s->nv ? hi + s->lag_ : s->nv;
        if (ahead > done) impinn__sfem_k_update(s, cx, b, done, ahead, NULL);
        done = ahead > done ? ahead : done;
        ps[0] = ps[1] = 0.0;
        impinn__sfem_k_rows(s, cx, b, lo, hi, ps);
    }
    cx->xal[0] = cx->xal[1] = 0.0;
    impinn__sfem_reduce(s, 2, pq);
}

/* r -= al q on the active components; sums (2c, 2c+1) = r.r and r.D^-1 r. (x += al p is owed
   to the next update sweep.) */
static void impinn__sfem_k_axpy(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sums)
{
    const impinn__cg_ctx *cx = (const impinn__cg_ctx *)ctx;
    int c, i, l;
    (void)b;
    for (c = 0; c < 2; ++c) {
        const double *IMPINN__RESTRICT q = impinn__sw(s, IMPINN__SW_Q, c);
        const double *IMPINN__RESTRICT iD = impinn__sw(s, IMPINN__SW_ID, c);
        double *IMPINN__RESTRICT r = impinn__sw(s, IMPINN__SW_R, c);
        double a8[8] = {0, 0, 0, 0, 0, 0, 0, 0}, b8[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        const double al = cx->al[c];
        double rr = 0.0, rz = 0.0;
        if (!cx->act[c]) continue;
        for (i = lo; i + 8 <= hi; i += 8) /* 8 partial sums: a fixed trip count */
            for (l = 0; l < 8; ++l) {
                const int j = i + l;
                const double rj = r[j] - al * q[j];
                r[j] = rj;
                a8[l] += rj * rj;
                b8[l] += rj * rj * iD[j];
            }
        for (; i < hi; ++i) {
            const double ri = r[i] - al * q[i];
            r[i] = ri;
            rr += ri * ri;
            rz += ri * ri * iD[i];
        }
        for (l = 0; l < 8; ++l) {
            rr += a8[l];
            rz += b8[l];
        }
        sums[2 * c] = rr;
        sums[2 * c + 1] = rz;
    }
}

/* r = b - q (q = A x0); sums (3c .. 3c+2) = b.b, r.r, r.D^-1 r. (p = D^-1 r is the first
   update sweep's, with beta = 0.) Sums here and below run in 8 lanes (a fixed order): one
   chain of dependent adds is latency-bound. */
static void impinn__sfem_k_resid(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sums)
{
    const impinn__cg_ctx *cx = (const impinn__cg_ctx *)ctx;
    int c, i, l;
    (void)b;
    for (c = 0; c < 2; ++c) {
        const double *B = impinn__sw(s, IMPINN__SW_B, c), *Q = impinn__sw(s, IMPINN__SW_Q, c);
        const double *iD = impinn__sw(s, IMPINN__SW_ID, c);
        double *R = impinn__sw(s, IMPINN__SW_R, c);
        double a8[8] = {0, 0, 0, 0, 0, 0, 0, 0}, b8[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        double c8[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        if (!cx->act[c]) continue;
        for (i = lo; i + 8 <= hi; i += 8)
            for (l = 0; l < 8; ++l) {
                const int j = i + l;
                const double r = B[j] - Q[j];
                R[j] = r;
                a8[l] += B[j] * B[j];
                b8[l] += r * r;
                c8[l] += r * r * iD[j];
            }
        for (; i < hi; ++i) {
            const double r = B[i] - Q[i];
            R[i] = r;
            a8[0] += B[i] * B[i];
            b8[0] += r * r;
            c8[0] += r * r * iD[i];
        }
        for (l = 0; l < 8; ++l) {
            sums[3 * c] += a8[l];
            sums[3 * c + 1] += b8[l];
            sums[3 * c + 2] += c8[l];
        }
    }
}

/* The first residual: q = A x0 on the block's rows (its remainder entries have their rows in
   the block), then r = b - q while q is in cache. x0 sits in the p slot, which later blocks
   still read: p is formed by the first update sweep. */
static void impinn__sfem_k_first(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sums)
{
    double pq[2] = {0, 0};
    impinn__sfem_k_rows(s, ctx, b, lo, hi, pq);
    impinn__sfem_k_resid(s, ctx, b, lo, hi, sums);
}

/* Jacobi-PCG on the pair of SPD systems A_c x_c = b_c (in the X, B, D, ID slots of the
   workspace), X holding the initial guess. Component c is skipped when want[c] is 0 and
   stops on its own at ||r_c|| <= tol ||b_c||. Returns 0, or 1 on a breakdown (p.Ap <= 0:
   not SPD, or NaN). */
static int impinn__sfem_cg2(impinn_sfem *s, const impinn__op *op, const int want[2],
                            int iters[2], double resid[2])
{
    const int nv = s->nv, maxit = s->cfg.cg_max_iter;
    const double tol2 = s->cfg.cg_tol * s->cfg.cg_tol;
    double bb[2], rr[2], rz[2], pq[2], sums[6];
    impinn__cg_ctx cx;
    int it, c, i, bad = 0;
    cx.op = op;
    /* r = b - A x0 (the op reads the P slot: X is copied there) */
    for (c = 0; c < 2; ++c) {
        cx.act[c] = want[c];
        cx.be[c] = cx.al[c] = cx.xal[c] = 0.0;
        iters[c] = 0;
        if (cx.act[c])
            memcpy(impinn__sw(s, IMPINN__SW_P, c), impinn__sw(s, IMPINN__SW_X, c),
                   (size_t)nv * sizeof(double));
    }
    impinn__sfem_blocks(s, impinn__sfem_k_first, &cx, 6, sums);
    for (c = 0; c < 2; ++c) {
        bb[c] = sums[3 * c];
        rr[c] = sums[3 * c + 1];
        rz[c] = sums[3 * c + 2];
        if (cx.act[c] && bb[c] == 0.0) { /* b = 0: x = 0 is the solution */
            double *X = impinn__sw(s, IMPINN__SW_X, c), *R = impinn__sw(s, IMPINN__SW_R, c);
            double *P = impinn__sw(s, IMPINN__SW_P, c);
            for (i = 0; i < nv; ++i) X[i] = R[i] = P[i] = 0.0;
            rr[c] = rz[c] = 0.0;
        }
        cx.act[c] = cx.act[c] && rr[c] > tol2 * bb[c];
    }
    for (it = 0; it < maxit && (cx.act[0] || cx.act[1]); ++it) {
        impinn__sfem_matvec(s, &cx, pq); /* it = 0: p = D^-1 r (beta 0) */
        for (c = 0; c < 2; ++c) {
            if (!cx.act[c]) continue;
            if (!(pq[c] > 0.0)) {
                bad = 1;
                cx.act[c] = 0;
                continue;
            }
            cx.al[c] = rz[c] / pq[c];
        }
        impinn__sfem_blocks(s, impinn__sfem_k_axpy, &cx, 4, sums);
        for (c = 0; c < 2; ++c) {
            if (!cx.act[c]) continue;
            cx.xal[c] = cx.al[c];
            iters[c]++;
            cx.be[c] = rz[c] > 0.0 ? sums[2 * c + 1] / rz[c] : 0.0;
            rr[c] = sums[2 * c];
            rz[c] = sums[2 * c + 1];
            if (rr[c] <= tol2 * bb[c]) cx.act[c] = 0;
        }
    }
    if (cx.xal[0] != 0.0 || cx.xal[1] != 0.0) { /* the owed x += al p */
        cx.act[0] = cx.act[1] = 0;
        impinn__sfem_blocks(s, impinn__sfem_k_update, &cx, 0, NULL);
    }
    for (c = 0; c < 2; ++c) resid[c] = bb[c] > 0.0 ? sqrt(rr[c] / bb[c]) : 0.0;
    return bad;
}

/* Coefficients of one step of the scheme family (see the section comment):
     (a0 M + th dt D K) X' = M (al0 X^n + al1 X^(n-1)) - (1 - th) dt D K X^n
                             + dt m (be0 R^n + be1 R^(n-1))
   two = 1 when X^(n-1) enters. Without a previous step the two-step schemes start with their
   one-step member (SBDF1 = IMEX, and CN with the reaction at t^n). */
typedef struct impinn__sfem_coef {
    double a0, th, al0, al1, be0, be1;
    int two;
} impinn__sfem_coef;

IMPINN_DEF const char *impinn_sfem_scheme_name(int scheme)
{
    static const char *const names[IMPINN_SFEM_SCHEME_COUNT] = {"imex", "linearized", "sbdf2",
                                                                "cnab2"};
    return scheme >= 0 && scheme < IMPINN_SFEM_SCHEME_COUNT ? names[scheme] : NULL;
}

static int impinn__sfem_two_step(const impinn_sfem *s)
{
    return s->cfg.scheme == IMPINN_SFEM_SBDF2 || s->cfg.scheme == IMPINN_SFEM_CNAB2;
}

static impinn__sfem_coef impinn__sfem_coefs(const impinn_sfem *s, double dt)
{
    impinn__sfem_coef c;
    const double w = s->prev_valid_ > 0 ? dt / s->hdt_[0] : 0.0; /* step ratio */
    c.a0 = c.th = c.al0 = c.be0 = 1.0;
    c.al1 = c.be1 = 0.0;
    c.two = 0;
    if (s->cfg.scheme == IMPINN_SFEM_CNAB2) c.th = 0.5;
    if (!impinn__sfem_two_step(s) || s->prev_valid_ == 0) return c;
    c.two = 1;
    if (s->cfg.scheme == IMPINN_SFEM_SBDF2) { /* variable-step BDF2, linear extrapolation */
        c.a0 = (1.0 + 2.0 * w) / (1.0 + w);
        c.al0 = 1.0 + w;
        c.al1 = -w * w / (1.0 + w);
        c.be0 = 1.0 + w;
        c.be1 = -w;
    } else { /* CN, the reaction extrapolated to the midpoint t^n + dt/2 */
        c.be0 = 1.0 + 0.5 * w;
        c.be1 = -0.5 * w;
    }
    return c;
}

/* Lagrange weights at t^n + dt of the history X^n, X^(n-1), ... (depth + 1 states at times
   tau_0 = 0, tau_1 = -h_1, tau_2 = -h_1 - h_2, ...): w_k = prod_(m != k) (dt - tau_m) /
   (tau_k - tau_m). The error of such an extrapolation is O(dt^(depth + 1)). */
static void impinn__sfem_lagrange(const impinn_sfem *s, double dt, int depth, double *w)
{
    double tau[IMPINN__SFEM_HIST + 1];
    int kk, mm;
    tau[0] = 0.0;
    for (kk = 1; kk <= depth; ++kk) tau[kk] = tau[kk - 1] - s->hdt_[kk - 1];
    for (kk = 0; kk <= depth; ++kk) {
        w[kk] = 1.0;
        for (mm = 0; mm <= depth; ++mm)
            if (mm != kk) w[kk] *= (dt - tau[mm]) / (tau[kk] - tau[mm]);
    }
}

/* What the kernels of one step share. H[k] is X^(n-1-k) (hist_ order); H[0] is X^(n-1). */
typedef struct impinn__step_ctx {
    double dt, bk[2];                   /* bk = th dt D */
    impinn__sfem_coef c;
    double wk[IMPINN__SFEM_HIST + 1];   /* initial guess: extrapolation weights */
    double wp[IMPINN__SFEM_HIST + 1];   /* error estimate: predictor weights */
    int depth, pdepth;                  /* their orders (pdepth < 0: no estimate) */
    const double *H[IMPINN__SFEM_HIST][2];
    const double *S0[2], *S1[2];        /* source at t^n and t^(n-1), or NULL */
    double shift[2];
    int fresh;                          /* rebuild D, ID, E (else they hold this step's) */
} impinn__step_ctx;

/* Pass 1 of a step: right-hand sides, diagonals, balance weights and the initial guess.
   rd is the implicit reaction on the diagonal (LINEARIZED), E = a0 m + rd the weights of the
   balance sum_i E_i x_i = target that the solution must satisfy. Sums: target (2), sum m R
   and sum m |R| of the explicit reaction, sum E (2). D, ID and E depend on the state only
   through rd: other schemes rebuild them only when (a0, th dt D) changes (no divisions in a
   run of equal steps). */
static void impinn__sfem_k_setup(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sum)
{
    const impinn__step_ctx *cx = (const impinn__step_ctx *)ctx;
    const impinn__sfem_coef *c = &cx->c;
    const int lin = s->cfg.scheme == IMPINN_SFEM_LINEARIZED, cn = c->th < 1.0;
    const double k = s->k, dt = cx->dt, kx = (1.0 - c->th) * dt;
    double *X0 = impinn__sw(s, IMPINN__SW_X, 0), *X1 = impinn__sw(s, IMPINN__SW_X, 1);
    double *B0 = impinn__sw(s, IMPINN__SW_B, 0), *B1 = impinn__sw(s, IMPINN__SW_B, 1);
    double *D0 = impinn__sw(s, IMPINN__SW_D, 0), *D1 = impinn__sw(s, IMPINN__SW_D, 1);
    double *I0 = impinn__sw(s, IMPINN__SW_ID, 0), *I1 = impinn__sw(s, IMPINN__SW_ID, 1);
    double *E0 = impinn__sw(s, IMPINN__SW_E, 0), *E1 = impinn__sw(s, IMPINN__SW_E, 1);
    const double *Md = s->M_diag ? s->M_diag : s->mass;
    const double *U1 = cx->c.two ? cx->H[0][0] : s->U, *V1 = cx->c.two ? cx->H[0][1] : s->V;
    int i, q, e;
    (void)b;
    for (i = lo; i < hi; ++i) {
        const double u = s->U[i], v = s->V[i], f = s->F[i], mi = s->mass[i];
        const double su = cx->S0[0] ? cx->S0[0][i] : 0.0, sv = cx->S0[1] ? cx->S0[1][i] : 0.0;
        double x0, x1, rd0 = 0.0, rd1 = 0.0, mu0 = u, mu1 = v, g0, g1;
        if (!lin) {
            double ru, rv;
            impinn__gs_rates(0.0, 0.0, u, v, f, k, &ru, &rv);
            ru += su;
            rv += sv;
            if (c->two) {
                const double u1 = U1[i], v1 = V1[i];
                const double su1 = cx->S1[0] ? cx->S1[0][i] : 0.0;
                const double sv1 = cx->S1[1] ? cx->S1[1][i] : 0.0;
                double ru1, rv1;
                impinn__gs_rates(0.0, 0.0, u1, v1, f, k, &ru1, &rv1);
                ru = c->be0 * ru + c->be1 * (ru1 + su1);
                rv = c->be0 * rv + c->be1 * (rv1 + sv1);
                mu0 = c->al0 * u + c->al1 * u1;
                mu1 = c->al0 * v + c->al1 * v1;
            }
            x0 = mi * dt * ru;
            x1 = mi * dt * rv;
            sum[2] += mi * ru;
            sum[3] += mi * fabs(ru);
        } else {
            x0 = mi * dt * (f + su);
            x1 = mi * dt * (u * v * v + sv); /* U V^2 explicit, -(F + k) V implicit */
            rd0 = mi * dt * (v * v + f);
            rd1 = mi * dt * (f + k);
        }
        sum[0] += mi * mu0 + x0;
        sum[1] += mi * mu1 + x1;
        if (s->M_off || cn) { /* M mu and (1 - th) dt D K X^n row by row (CSR) */
            double m0 = 0.0, m1 = 0.0, k0 = s->K_diag[i] * u, k1 = s->K_diag[i] * v;
            if (s->M_off) {
                m0 = s->M_diag[i] * mu0;
                m1 = s->M_diag[i] * mu1;
            }
            for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
                const int j = s->col[e];
                if (s->M_off) {
                    m0 += s->M_off[e] * (c->two ? c->al0 * s->U[j] + c->al1 * U1[j] : s->U[j]);
                    m1 += s->M_off[e] * (c->two ? c->al0 * s->V[j] + c->al1 * V1[j] : s->V[j]);
                }
                k0 += s->K_off[e] * s->U[j];
                k1 += s->K_off[e] * s->V[j];
            }
            B0[i] = x0 + (s->M_off ? m0 : mi * mu0) - (cn ? kx * s->Du * k0 : 0.0);
            B1[i] = x1 + (s->M_off ? m1 : mi * mu1) - (cn ? kx * s->Dv * k1 : 0.0);
        } else {
            B0[i] = x0 + mi * mu0;
            B1[i] = x1 + mi * mu1;
        }
        if (cx->fresh) {
            E0[i] = c->a0 * mi + rd0;
            E1[i] = c->a0 * mi + rd1;
            D0[i] = c->a0 * Md[i] + rd0 + cx->bk[0] * s->K_diag[i];
            D1[i] = c->a0 * Md[i] + rd1 + cx->bk[1] * s->K_diag[i];
            I0[i] = 1.0 / D0[i];
            I1[i] = 1.0 / D1[i];
            sum[4] += E0[i];
            sum[5] += E1[i];
        }
        g0 = cx->wk[0] * u;
        g1 = cx->wk[0] * v;
        for (q = 0; q < cx->depth; ++q) {
            g0 += cx->wk[q + 1] * cx->H[q][0][i];
            g1 += cx->wk[q + 1] * cx->H[q][1][i];
        }
        X0[i] = g0;
        X1[i] = g1;
    }
}

/* After the solve: sums (0, 1) = sum E x (a NaN or Inf anywhere in X shows there: E > 0);
   with a predictor, (2 + 2c, 3 + 2c) = sum m (x - pred)^2 and sum m x^2. */
static void impinn__sfem_k_check(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sum)
{
    const impinn__step_ctx *cx = (const impinn__step_ctx *)ctx;
    int c, i, q, l;
    (void)b;
    for (c = 0; c < 2; ++c) {
        const double *X = impinn__sw(s, IMPINN__SW_X, c), *E = impinn__sw(s, IMPINN__SW_E, c);
        const double *Y = c ? s->V : s->U;
        double a8[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        for (i = lo; i + 8 <= hi; i += 8)
            for (l = 0; l < 8; ++l) a8[l] += E[i + l] * X[i + l];
        for (; i < hi; ++i) a8[0] += E[i] * X[i];
        for (l = 0; l < 8; ++l) sum[c] += a8[l];
        if (cx->pdepth < 0) continue;
        for (i = lo; i < hi; ++i) {
            double pred = cx->wp[0] * Y[i], d;
            for (q = 0; q < cx->pdepth; ++q) pred += cx->wp[q + 1] * cx->H[q][c][i];
            d = X[i] - pred;
            sum[2 + 2 * c] += s->mass[i] * d * d;
            sum[3 + 2 * c] += s->mass[i] * X[i] * X[i];
        }
    }
}

/* Commit: the new history slot H[0] receives X^n, the fields the shifted solution. Sums
   (LINEARIZED, whose reaction uses the new U): sum m R_U, sum m |R_U|. */
static void impinn__sfem_k_commit(impinn_sfem *s, void *ctx, int b, int lo, int hi, double *sum)
{
    const impinn__step_ctx *cx = (const impinn__step_ctx *)ctx;
    const int lin = s->cfg.scheme == IMPINN_SFEM_LINEARIZED;
    const double *X0 = impinn__sw(s, IMPINN__SW_X, 0), *X1 = impinn__sw(s, IMPINN__SW_X, 1);
    double *H0 = impinn__sw(s, IMPINN__SW_H0 + s->hist_[0], 0);
    double *H1 = impinn__sw(s, IMPINN__SW_H0 + s->hist_[0], 1); /* = cx->H[0], writable */
    int i;
    (void)b;
    for (i = lo; i < hi; ++i) {
        const double un = X0[i] + cx->shift[0], vn = X1[i] + cx->shift[1];
        if (lin) {
            const double v = s->V[i], f = s->F[i];
            const double ru = f + (cx->S0[0] ? cx->S0[0][i] : 0.0) - (v * v + f) * un;
            sum[0] += s->mass[i] * ru;
            sum[1] += s->mass[i] * fabs(ru);
        }
        H0[i] = s->U[i];
        H1[i] = s->V[i];
        s->U[i] = un;
        s->V[i] = vn;
    }
}


/* The slot (0 or 1 of IMPINN__SW_S0, S1) that holds the source at time tt, evaluated only when
   neither holds it: a two-step scheme needs t^n and t^(n-1), the next step's t^(n-1) is this
   one's t^n, and a retried step asks for the same times. The slot holding `keep` is spared. */
static int impinn__sfem_source_slot(impinn_sfem *s, double tt, double keep)
{
    int k;
    for (k = 0; k < 2; ++k)
        if (s->src_t_[k] == tt) return k;
    k = s->src_t_[0] == keep ? 1 : 0;
    s->cfg.source(s->cfg.source_user, tt, s, impinn__sw(s, IMPINN__SW_S0 + k, 0),
                  impinn__sw(s, IMPINN__SW_S0 + k, 1));
    s->src_t_[k] = tt;
    return k;
}

/* One attempt at a step of length dt. *accepted = 0 when the adaptive error test failed or
   the attempt produced NaN/Inf in adaptive mode: the state is then unchanged and
   s->last_error says by how much (HUGE_VAL for a failed solve). */
static impinn_result impinn__sfem_one_step(impinn_sfem *s, double dt, int *accepted,
                                           impinn_error *err)
{
    const int order = impinn__sfem_two_step(s) ? 2 : 1, adaptive = s->cfg.tol > 0.0;
    const int want[2] = {1, 1};
    double a[2], sum[6], chk[6], ex[2], rho;
    impinn__step_ctx cx;
    impinn__op op;
    int bad, c, q;
    memset(&cx, 0, sizeof cx);
    cx.dt = dt;
    cx.c = impinn__sfem_coefs(s, dt);
    cx.bk[0] = cx.c.th * dt * s->Du;
    cx.bk[1] = cx.c.th * dt * s->Dv;
    cx.depth = s->prev_valid_ < s->cfg.extrapolate ? s->prev_valid_ : s->cfg.extrapolate;
    impinn__sfem_lagrange(s, dt, cx.depth, cx.wk);
    cx.pdepth = !adaptive ? -1 : s->prev_valid_ < order ? s->prev_valid_ : order;
    if (cx.pdepth >= 0) impinn__sfem_lagrange(s, dt, cx.pdepth, cx.wp);
    for (q = 0; q < IMPINN__SFEM_HIST; ++q)
        for (c = 0; c < 2; ++c) cx.H[q][c] = impinn__sw(s, IMPINN__SW_H0 + s->hist_[q], c);
    if (s->cfg.source) {
        const double t1 = cx.c.two ? s->t - s->hdt_[0] : -HUGE_VAL;
        const int k0 = impinn__sfem_source_slot(s, s->t, t1);
        for (c = 0; c < 2; ++c) cx.S0[c] = impinn__sw(s, IMPINN__SW_S0 + k0, c);
        if (cx.c.two) {
            const int k1 = impinn__sfem_source_slot(s, t1, s->t);
            for (c = 0; c < 2; ++c) cx.S1[c] = impinn__sw(s, IMPINN__SW_S0 + k1, c);
        }
    }
    cx.fresh = s->cfg.scheme == IMPINN_SFEM_LINEARIZED || s->dkey_[0] != cx.c.a0 ||
               s->dkey_[1] != cx.bk[0] || s->dkey_[2] != cx.bk[1];
    impinn__sfem_blocks(s, impinn__sfem_k_setup, &cx, 6, sum);
    if (cx.fresh) {
        s->dkey_[0] = cx.c.a0;
        s->dkey_[1] = cx.bk[0];
        s->dkey_[2] = cx.bk[1];
        s->dsum_[0] = sum[4];
        s->dsum_[1] = sum[5];
    }
    sum[4] = s->dsum_[0];
    sum[5] = s->dsum_[1];
    a[0] = a[1] = cx.c.a0;
    impinn__sfem_op(s, a, cx.bk, &op);
    bad = impinn__sfem_cg2(s, &op, want, s->last_iters, s->last_resid);
    s->total_iters += s->last_iters[0] + s->last_iters[1];
    impinn__sfem_blocks(s, impinn__sfem_k_check, &cx, 6, chk);
    /* exact balance: shift x_c by the constant that makes sum E x = target (K 1 = 0, so the
       shift changes A x only by E-weighted constants) */
    for (c = 0; c < 2; ++c) {
        ex[c] = chk[c];
        cx.shift[c] = s->cfg.mass_fix ? (sum[c] - ex[c]) / sum[4 + c] : 0.0;
    }
    if (bad || !impinn__finite(ex[0]) || !impinn__finite(ex[1]) ||
        !impinn__finite(cx.shift[0]) || !impinn__finite(cx.shift[1])) {
        if (adaptive) { /* a step too long to solve: the controller shortens it */
            s->last_error = HUGE_VAL;
            *accepted = 0;
            return IMPINN_OK;
        }
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_sfem_step: t = %g: %s; state kept at the start of the step",
                            s->t, bad ? "CG breakdown (matrix not positive definite)"
                                      : "the fields became NaN or Inf");
    }
    /* The estimate is |x - pred| itself, relative in L2(dM), the worse component (Milne's
       device with no constant: theory puts the step's error at 2/11 to 4/5 of it for BDF2,
       1/3 to 1 for Euler; measured 0.4 to 3.7 times it, bench/README.md). */
    if (cx.pdepth >= 0) {
        double e = 0.0;
        for (c = 0; c < 2; ++c) {
            const double rel = sqrt(chk[2 + 2 * c] / (chk[3 + 2 * c] > 1e-300 ? chk[3 + 2 * c]
                                                                                : 1e-300));
            if (rel > e) e = rel;
        }
        s->last_error = e / s->cfg.tol;
        if (!(s->last_error <= 1.0)) {
            *accepted = 0;
            return IMPINN_OK;
        }
    }
    /* the oldest history slot receives X^n and becomes hist_[0] */
    {
        int oldest = s->hist_[IMPINN__SFEM_HIST - 1];
        for (q = IMPINN__SFEM_HIST - 1; q > 0; --q) {
            s->hist_[q] = s->hist_[q - 1];
            s->hdt_[q] = s->hdt_[q - 1];
        }
        s->hist_[0] = oldest;
        s->hdt_[0] = dt;
        cx.H[0][0] = impinn__sw(s, IMPINN__SW_H0 + oldest, 0);
        cx.H[0][1] = impinn__sw(s, IMPINN__SW_H0 + oldest, 1);
    }
    impinn__sfem_blocks(s, impinn__sfem_k_commit, &cx, 2, chk);
    if (s->cfg.scheme == IMPINN_SFEM_LINEARIZED) {
        sum[2] = chk[0];
        sum[3] = chk[1];
    }
    /* the scheme's balance: a0 (Q' - Q^n) + al1 (Q^n - Q^(n-1)) = dt m^T R~, Q = m^T U, so
       the mass changes by the filtered reaction rho = (dt m^T R~ - al1 rho_prev) / a0 */
    rho = (dt * sum[2] - cx.c.al1 * s->rho_prev_) / cx.c.a0;
    s->reaction += rho;
    s->rho_prev_ = rho;
    s->reaction_abs += dt * sum[3];
    if (s->prev_valid_ < IMPINN__SFEM_HIST) s->prev_valid_++;
    s->t += dt;
    s->steps++;
    *accepted = 1;
    return IMPINN_OK;
}

/* The next step length for at most `rem` time left (HUGE_VAL: no target). Two-step schemes
   grow by at most 2x a step (variable-step BDF2 is zero-stable below 1 + sqrt 2) and, like
   adaptive steps, reach a target in equal steps rather than with one short last step. */
static double impinn__sfem_pick(const impinn_sfem *s, double rem)
{
    double h = s->cfg.tol > 0.0 ? s->dt_next : s->cfg.dt, k;
    if (impinn__sfem_two_step(s) && s->prev_valid_ > 0 && h > 2.0 * s->hdt_[0])
        h = 2.0 * s->hdt_[0];
    if (rem <= h * (1.0 + 1e-9)) return rem;
    if (!impinn__sfem_two_step(s) && s->cfg.tol <= 0.0) return h;
    if (rem == HUGE_VAL) return h;
    k = ceil(rem / h - 1e-9);
    return rem / k;
}

/* One accepted step of at most `rem`: retries shorter steps while the error test fails, then
   the PI controller (Gustafsson; exponents 0.7/(p+1) and 0.4/(p+1), factors in [0.2, 2],
   no growth right after a rejection) proposes the next step. */
static impinn_result impinn__sfem_advance(impinn_sfem *s, double rem, impinn_error *err)
{
    const double t_start = impinn_seconds(), kp = impinn__sfem_two_step(s) ? 3.0 : 2.0;
    const double planned = s->cfg.tol > 0.0 ? s->dt_next : s->cfg.dt;
    const double first = impinn__sfem_pick(s, rem);
    double h = first, fac;
    int accepted = 0, rejected = 0;
    impinn_result r;
    s->last_error = 0.0;
    for (;;) {
        if ((r = impinn__sfem_one_step(s, h, &accepted, err)) != IMPINN_OK) return r;
        if (accepted) break;
        s->rejected++;
        rejected = 1;
        if (h <= s->cfg.dt_min * (1.0 + 1e-12))
            return impinn__fail(err, IMPINN_ERR_NUMERIC,
                                "impinn_sfem_step: t = %g: the error estimate %.3g x tol = %g "
                                "needs dt < dt_min = %g; state kept", s->t, s->last_error,
                                s->cfg.tol, s->cfg.dt_min);
        fac = s->last_error < HUGE_VAL ? 0.9 * pow(s->last_error, -1.0 / kp) : 0.2;
        h *= fac < 0.2 ? 0.2 : fac;
        if (h < s->cfg.dt_min) h = s->cfg.dt_min;
    }
    if (s->cfg.tol > 0.0 && s->last_error > 0.0) {
        const double e = s->last_error > 1e-4 ? s->last_error : 1e-4;
        fac = 0.9 * pow(e, -0.7 / kp) * pow(s->err_prev_ > 0.0 ? s->err_prev_ : e, 0.4 / kp);
        if (fac > 2.0) fac = 2.0;
        if (fac < 0.2) fac = 0.2;
        if (rejected && fac > 1.0) fac = 1.0;
        s->dt_next = fac * h;
        /* a step cut short to land on a target (or by the growth cap) says nothing against the
           planned length; a rejected one does */
        if (!rejected && first < planned * (1.0 - 1e-9) && s->dt_next < planned)
            s->dt_next = fac < 1.0 ? fac * planned : planned;
        if (s->dt_next > s->cfg.dt_max) s->dt_next = s->cfg.dt_max;
        if (s->dt_next < s->cfg.dt_min) s->dt_next = s->cfg.dt_min;
        s->err_prev_ = e;
    }
    if (s->steps == 1 || h < s->dt_min_used) s->dt_min_used = h;
    if (h > s->dt_max_used) s->dt_max_used = h;
    s->last_step_seconds = impinn_seconds() - t_start;
    s->total_step_seconds += s->last_step_seconds;
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_step(impinn_sfem *s, int steps, impinn_error *err)
{
    int q;
    impinn_result r;
    if (!s || !s->w_) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_step: no solver");
    if (steps < 0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_step: steps = %d < 0", steps);
    for (q = 0; q < steps; ++q)
        if ((r = impinn__sfem_advance(s, HUGE_VAL, err)) != IMPINN_OK) return r;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_advance_to(impinn_sfem *s, double t_end, impinn_error *err)
{
    impinn_result r;
    if (!s || !s->w_)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_advance_to: no solver");
    if (!impinn__finite(t_end) || t_end < s->t)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_sfem_advance_to: t_end = %g (need finite, >= t = %g)", t_end,
                            s->t);
    /* a remainder below 1e-9 dt is dropped so round-off in t never costs a tiny extra step */
    while (t_end - s->t > 1e-9 * s->cfg.dt)
        if ((r = impinn__sfem_advance(s, t_end - s->t, err)) != IMPINN_OK) return r;
    s->t = t_end;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_set_state(impinn_sfem *s, double t, const double *U,
                                               const double *V, impinn_error *err)
{
    int i;
    double m0 = 0.0;
    if (!s || !s->w_ || !U || !V)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_set_state: NULL argument");
    if (!impinn__finite(t))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_set_state: t is not finite");
    for (i = 0; i < s->nv; ++i)
        if (!impinn__finite(U[i]) || !impinn__finite(V[i]))
            return impinn__fail(err, IMPINN_ERR_NUMERIC,
                                "impinn_sfem_set_state: vertex %d: U or V is not finite", i);
    for (i = 0; i < s->nv; ++i) {
        s->U[i] = U[i];
        s->V[i] = V[i];
        m0 += s->mass[i] * U[i];
    }
    s->t = t;
    s->mass0 = m0;
    s->reaction = s->reaction_abs = 0.0;
    s->prev_valid_ = 0; /* two-step schemes restart with their one-step member */
    s->rho_prev_ = s->err_prev_ = 0.0;
    s->src_t_[0] = s->src_t_[1] = -HUGE_VAL; /* a new state: evaluate the source afresh */
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_sfem_balance impinn_sfem_mass_balance(const impinn_sfem *s)
{
    impinn_sfem_balance b;
    int i;
    memset(&b, 0, sizeof b);
    b.t = s->t;
    for (i = 0; i < s->nv; ++i) {
        b.mass += s->mass[i] * s->U[i];
        b.mass_V += s->mass[i] * s->V[i];
    }
    b.drift = b.mass - s->mass0;
    b.reaction = s->reaction;
    b.residual = b.drift - b.reaction;
    b.residual_rel = s->reaction_abs > 0.0 ? b.residual / s->reaction_abs : 0.0;
    return b;
}

/* Barycentric interpolation in the parametric triangle of the lifted grid: cell (i,j) with
   local (x,y) in [0,1]^2; x >= y is the triangle (a, b, c), else (a, c, d). */
IMPINN_DEF double impinn_sfem_interpolate(const impinn_sfem *s, const double *f, double u,
                                          double v)
{
    const int n = s->n;
    double x, y, fa, fc;
    int i, j, a;
    if (!(u > 0.0)) u = 0.0; /* also maps NaN to 0 */
    if (!(v > 0.0)) v = 0.0;
    if (u > 1.0) u = 1.0;
    if (v > 1.0) v = 1.0;
    x = u * (n - 1);
    y = v * (n - 1);
    i = (int)x;
    j = (int)y;
    if (i > n - 2) i = n - 2;
    if (j > n - 2) j = n - 2;
    x -= i;
    y -= j;
    a = j * n + i;
    fa = f[a];
    fc = f[a + n + 1];
    if (x >= y) return (1.0 - x) * fa + (x - y) * f[a + 1] + y * fc;
    return (1.0 - y) * fa + (y - x) * f[a + n] + x * fc;
}

IMPINN_DEF void impinn_sfem_state_at(const impinn_sfem *s, double u, double v, double *U,
                                     double *V)
{
    if (U) *U = impinn_sfem_interpolate(s, s->U, u, v);
    if (V) *V = impinn_sfem_interpolate(s, s->V, u, v);
}

IMPINN_DEF void impinn_sfem_apply(const impinn_sfem *s, double a, double b, const double *x,
                                  double *y)
{
    int i, e;
    for (i = 0; i < s->nv; ++i) {
        double sk = 0.0, sm = 0.0;
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            sk += s->K_off[e] * x[s->col[e]];
            if (s->M_off) sm += s->M_off[e] * x[s->col[e]];
        }
        y[i] = a * ((s->M_diag ? s->M_diag[i] : s->mass[i]) * x[i] + sm) +
               b * (s->K_diag[i] * x[i] + sk);
    }
}

IMPINN_DEF impinn_result impinn_sfem_solve(impinn_sfem *s, double a, double b, const double *rhs,
                                           double *x, impinn_cg_info *info, impinn_error *err)
{
    double *X, *B, *D, *iD, ac[2], bc[2], res[2];
    const double *Md;
    const int want[2] = {1, 0}; /* component 1 idle */
    impinn__op op;
    int i, its[2], bad;
    if (!s || !s->w_ || !rhs || !x)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_solve: NULL argument");
    if (!impinn__finite(a) || !impinn__finite(b) || a <= 0.0 || b < 0.0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_sfem_solve: need a > 0 and b >= 0 (a = %g, b = %g)", a, b);
    X = impinn__sw(s, IMPINN__SW_X, 0);
    B = impinn__sw(s, IMPINN__SW_B, 0);
    D = impinn__sw(s, IMPINN__SW_D, 0);
    iD = impinn__sw(s, IMPINN__SW_ID, 0);
    Md = s->M_diag ? s->M_diag : s->mass;
    for (i = 0; i < s->nv; ++i) {
        X[i] = x[i];
        B[i] = rhs[i];
        D[i] = a * Md[i] + b * s->K_diag[i];
        iD[i] = 1.0 / D[i];
    }
    ac[0] = ac[1] = a;
    bc[0] = bc[1] = b;
    s->dkey_[0] = -1.0; /* the step rebuilds its D, ID and E */
    impinn__sfem_op(s, ac, bc, &op);
    bad = impinn__sfem_cg2(s, &op, want, its, res);
    for (i = 0; i < s->nv; ++i) x[i] = X[i];
    if (info) {
        info->iterations = its[0];
        info->residual = res[0];
    }
    /* the next step rebuilds X, B, D, ID and E (dkey_ reset above); the history is untouched */
    if (bad) return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_sfem_solve: CG breakdown");
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   7. Inverse problems
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF const char *impinn_coef_name(int c)
{
    return c >= 0 && c < IMPINN_COEF_COUNT ? impinn__coef_names[c] : NULL;
}

IMPINN_DEF void impinn_coef_range(int c, double *lo, double *hi)
{
    int ok = c >= 0 && c < IMPINN_COEF_COUNT;
    if (lo) *lo = ok ? impinn__coef_lo[c] : NAN;
    if (hi) *hi = ok ? impinn__coef_hi[c] : NAN;
}

IMPINN_DEF double impinn_scene_coef(const impinn_scene *s, int c)
{
    if (!s) return NAN;
    switch (c) {
    case IMPINN_COEF_F0: return s->F0;
    case IMPINN_COEF_K: return s->k;
    case IMPINN_COEF_DU: return s->Du;
    case IMPINN_COEF_DV: return s->Dv;
    case IMPINN_COEF_EPS: return s->potential_eps;
    default: return NAN;
    }
}

IMPINN_DEF impinn_result impinn_scene_set_coef(impinn_scene *s, int c, double x,
                                               impinn_error *err)
{
    impinn_scene trial;
    impinn_result r;
    if (!s || !impinn__coef_field(s, c))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_scene_set_coef: %s",
                            s ? "no such coefficient" : "NULL scene");
    if (!(x >= impinn__coef_lo[c] && x <= impinn__coef_hi[c]))
        return impinn__fail(err, IMPINN_ERR_RANGE, "coefficient %s = %g is outside [%g, %g]",
                            impinn__coef_names[c], x, impinn__coef_lo[c], impinn__coef_hi[c]);
    trial = *s;
    *impinn__coef_field(&trial, c) = x;
    r = impinn_scene_prepare(&trial, err);
    if (r == IMPINN_OK) *s = trial;
    return r;
}

IMPINN_DEF impinn_result impinn_learn_parse(const char *list, int *mask, impinn_error *err)
{
    int m = 0;
    const char *p = list;
    if (!list || !mask) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_learn_parse: NULL");
    for (;;) {
        const char *e;
        size_t n;
        int c, found = -1;
        while (*p == ' ') ++p;
        for (e = p; *e && *e != ','; ++e) {}
        n = (size_t)(e - p);
        while (n && p[n - 1] == ' ') --n;
        for (c = 0; c < IMPINN_COEF_COUNT; ++c)
            if (strlen(impinn__coef_names[c]) == n && strncmp(p, impinn__coef_names[c], n) == 0)
                found = c;
        if (n == 13 && strncmp(p, "potential_eps", 13) == 0) found = IMPINN_COEF_EPS;
        if (found < 0)
            return impinn__fail(err, IMPINN_ERR_PARSE,
                                "'%.*s' is not a coefficient (F0, k, Du, Dv, eps)",
                                (int)(n < 64 ? n : 64), p);
        m |= IMPINN_LEARN(found);
        if (!*e) break;
        p = e + 1;
    }
    *mask = m;
    impinn__ok(err);
    return IMPINN_OK;
}

/* --- observations ------------------------------------------------------------------------- */

#define IMPINN__OBS_FILE_MAX (256ul << 20)

typedef struct impinn__obs_key {
    double t;
    size_t index;
} impinn__obs_key;

static int impinn__obs_cmp(const void *a, const void *b)
{
    const impinn__obs_key *x = (const impinn__obs_key *)a, *y = (const impinn__obs_key *)b;
    if (x->t != y->t) return x->t < y->t ? -1 : 1;
    return x->index < y->index ? -1 : x->index > y->index;
}

/* Sort rows by time (stably) and fill times and first. rows is taken over; on failure it
   is released and NOMEM returned. */
static impinn_result impinn__obs_index(impinn_observations *o, impinn_observation *rows,
                                       size_t n, int has_U, impinn_error *err)
{
    impinn__obs_key *key = IMPINN__CAST(impinn__obs_key *, impinn__calloc(n, sizeof *key));
    impinn_observation *sorted =
        IMPINN__CAST(impinn_observation *, impinn__calloc(n, sizeof *sorted));
    double *times = NULL;
    size_t *first = NULL, i;
    int nt = 0;
    if (key && sorted) {
        for (i = 0; i < n; ++i) {
            key[i].t = rows[i].t;
            key[i].index = i;
        }
        qsort(key, n, sizeof *key, impinn__obs_cmp);
        for (i = 0; i < n; ++i) {
            sorted[i] = rows[key[i].index];
            nt += i == 0 || sorted[i].t != sorted[i - 1].t;
        }
        times = IMPINN__CAST(double *, impinn__calloc((size_t)nt, sizeof *times));
        first = IMPINN__CAST(size_t *, impinn__calloc((size_t)nt + 1, sizeof *first));
    }
    IMPINN_FREE(key);
    IMPINN_FREE(rows);
    if (!times || !first) {
        IMPINN_FREE(sorted);
        IMPINN_FREE(times);
        IMPINN_FREE(first);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "observations: out of memory for %zu rows", n);
    }
    for (i = 0, nt = 0; i < n; ++i)
        if (i == 0 || sorted[i].t != sorted[i - 1].t) {
            times[nt] = sorted[i].t;
            first[nt++] = i;
        }
    first[nt] = n;
    o->rows = sorted;
    o->n = n;
    o->has_U = has_U;
    o->n_times = nt;
    o->times = times;
    o->first = first;
    return IMPINN_OK;
}

/* The header's fields, trimmed, against `want` ("u,v,t,V"). */
static int impinn__obs_header_is(const char *line, size_t n, const char *want)
{
    size_t i = 0;
    while (i < n || *want) {
        while (i < n && (line[i] == ' ' || line[i] == '\t')) ++i;
        if (i < n && *want && line[i] == *want) {
            ++i;
            ++want;
            continue;
        }
        return i == n && !*want;
    }
    return 1;
}

IMPINN_DEF impinn_result impinn_observations_parse(impinn_observations *obs, const char *text,
                                                   size_t len, const char *source, double t_max,
                                                   impinn_error *err)
{
    static const char *const names[5] = {"u", "v", "t", "U", "V"};
    const char dp = impinn__locale_point();
    impinn_observation *rows = NULL;
    size_t n = 0, cap = 0, pos = 0;
    int line_no = 0, ncol = 0;
    if (!obs || (!text && len))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_observations_parse: NULL");
    if (!source) source = "<observations>";
    while (pos < len) {
        const char *line = text + pos, *end = (const char *)memchr(line, '\n', len - pos);
        size_t ln = end ? (size_t)(end - line) : len - pos, i = 0;
        double x[5];
        int col;
        pos += ln + (end ? 1 : 0);
        ++line_no;
        if (ln && line[ln - 1] == '\r') --ln;
        while (i < ln && (line[i] == ' ' || line[i] == '\t')) ++i;
        if (i == ln || line[i] == '#') continue;
        if (!ncol) {
            ncol = impinn__obs_header_is(line, ln, "u,v,t,V")     ? 4
                   : impinn__obs_header_is(line, ln, "u,v,t,U,V") ? 5
                                                                  : 0;
            if (!ncol) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_PARSE,
                                    "%s:%d: the header must be 'u,v,t,V' or 'u,v,t,U,V', not "
                                    "'%.*s'", source, line_no, (int)(ln < 80 ? ln : 80), line);
            }
            continue;
        }
        for (col = 0; col < ncol; ++col) { /* field col: from i to the next ',' */
            char buf[128], *stop;
            const int name = ncol == 4 && col == 3 ? 4 : col;
            size_t a = i, b, m;
            while (i < ln && line[i] != ',') ++i;
            b = i;
            while (a < b && (line[a] == ' ' || line[a] == '\t')) ++a;
            while (b > a && (line[b - 1] == ' ' || line[b - 1] == '\t')) --b;
            m = b - a < sizeof buf - 1 ? b - a : sizeof buf - 1;
            memcpy(buf, line + a, m);
            buf[m] = '\0';
            if ((i == ln) != (col == ncol - 1)) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_PARSE, "%s:%d: %s fields, the header has %d",
                                    source, line_no, i == ln ? "fewer" : "more", ncol);
            }
            ++i;
            x[name] = m ? impinn__strtod_c(buf, &stop, dp) : 0.0;
            if (!m || *stop) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_PARSE, "%s:%d: column %d (%s): '%s' is not a "
                                    "number", source, line_no, col + 1, names[name], buf);
            }
            if (!impinn__finite(x[name])) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_PARSE, "%s:%d: column %d (%s): '%s' is not "
                                    "finite", source, line_no, col + 1, names[name], buf);
            }
            if ((name < 2 && (x[name] < 0.0 || x[name] > 1.0)) ||
                (name == 2 && (x[name] < 0.0 || x[name] > t_max))) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_RANGE, "%s:%d: column %d (%s): %g is %s",
                                    source, line_no, col + 1, names[name], x[name],
                                    name < 2   ? "outside [0, 1]"
                                    : x[2] < 0 ? "negative"
                                               : "beyond the horizon asked for");
            }
        }
        if (ncol == 4) x[3] = NAN;
        if (n == cap) {
            size_t next = cap ? 2 * cap : 1024;
            impinn_observation *nr =
                IMPINN__CAST(impinn_observation *, impinn__calloc(next, sizeof *nr));
            if (!nr) {
                IMPINN_FREE(rows);
                return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", source);
            }
            if (n) memcpy(nr, rows, n * sizeof *nr);
            IMPINN_FREE(rows);
            rows = nr;
            cap = next;
        }
        rows[n].u = x[0];
        rows[n].v = x[1];
        rows[n].t = x[2];
        rows[n].U = x[3];
        rows[n].V = x[4];
        ++n;
    }
    if (!n) {
        IMPINN_FREE(rows);
        return impinn__fail(err, IMPINN_ERR_PARSE, "%s: no observations (%s)", source,
                            ncol ? "only a header" : "empty");
    }
    if (impinn__obs_index(obs, rows, n, ncol == 5, err) != IMPINN_OK) return IMPINN_ERR_NOMEM;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_observations_load(impinn_observations *obs, const char *path,
                                                  double t_max, impinn_error *err)
{
    unsigned char *buf;
    size_t len;
    impinn_result r;
    if (!obs || !path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_observations_load: NULL");
    r = impinn__read_file(path, IMPINN__OBS_FILE_MAX, &buf, &len, err);
    if (r != IMPINN_OK) return r;
    r = impinn_observations_parse(obs, (const char *)buf, len, path, t_max, err);
    IMPINN_FREE(buf);
    return r;
}

IMPINN_DEF impinn_result impinn_observations_save(const impinn_observations *obs,
                                                  const char *path, impinn_error *err)
{
    impinn__sink s;
    size_t i;
    impinn_result r;
    if (!obs || !path || (obs->n && !obs->rows))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_observations_save: NULL");
    r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err);
    if (r != IMPINN_OK) return r;
    impinn__sink_printf(&s, obs->has_U ? "u,v,t,U,V\n" : "u,v,t,V\n");
    for (i = 0; i < obs->n; ++i) {
        const impinn_observation *o = obs->rows + i;
        if (obs->has_U)
            impinn__sink_printf(&s, "%.17g,%.17g,%.17g,%.17g,%.17g\n", o->u, o->v, o->t, o->U,
                                o->V);
        else
            impinn__sink_printf(&s, "%.17g,%.17g,%.17g,%.17g\n", o->u, o->v, o->t, o->V);
    }
    return impinn__sink_close(&s, err);
}

IMPINN_DEF void impinn_observations_destroy(impinn_observations *obs)
{
    if (!obs) return;
    IMPINN_FREE(obs->rows);
    IMPINN_FREE(obs->times);
    IMPINN_FREE(obs->first);
    memset(obs, 0, sizeof *obs);
}

IMPINN_DEF impinn_result impinn_observations_add_sfem(impinn_observations *obs,
                                                      const impinn_sfem *s, size_t count,
                                                      int with_U, double noise, impinn_rng *rng,
                                                      impinn_error *err)
{
    impinn_observation *rows;
    impinn_observations next;
    size_t i;
    if (!obs || !s || !rng || !s->U || !count || !(noise >= 0.0) ||
        (obs->n && (with_U != obs->has_U || s->t < obs->times[obs->n_times - 1])))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_observations_add_sfem: %s",
                            obs && obs->n && with_U != obs->has_U ? "with_U differs from the set"
                            : obs && obs->n && s && s->t < obs->times[obs->n_times - 1]
                                ? "the solver's time is before the set's last time"
                                : "NULL, zero count or negative noise");
    rows = IMPINN__CAST(impinn_observation *, impinn__calloc(obs->n + count, sizeof *rows));
    if (!rows) return impinn__fail(err, IMPINN_ERR_NOMEM, "observations: out of memory");
    if (obs->n) memcpy(rows, obs->rows, obs->n * sizeof *rows);
    for (i = 0; i < count; ++i) {
        impinn_observation *o = rows + obs->n + i;
        o->u = impinn_rng_uniform(rng);
        o->v = impinn_rng_uniform(rng);
        o->t = s->t;
        impinn_sfem_state_at(s, o->u, o->v, &o->U, &o->V);
        o->V *= 1.0 + noise * impinn_rng_normal(rng);
        o->U = with_U ? o->U * (1.0 + noise * impinn_rng_normal(rng)) : NAN;
    }
    if (impinn__obs_index(&next, rows, obs->n + count, with_U, err) != IMPINN_OK)
        return IMPINN_ERR_NOMEM;
    impinn_observations_destroy(obs);
    *obs = next;
    impinn__ok(err);
    return IMPINN_OK;
}

/* --- the SFEM fit ------------------------------------------------------------------------- */

IMPINN_DEF void impinn_fit_config_init(impinn_fit_config *c)
{
    memset(c, 0, sizeof *c);
    c->learn = IMPINN_LEARN(IMPINN_COEF_F0) | IMPINN_LEARN(IMPINN_COEF_K) |
               IMPINN_LEARN(IMPINN_COEF_DU) | IMPINN_LEARN(IMPINN_COEF_DV);
    impinn_sfem_config_init(&c->sfem);
    c->max_iterations = 20;
    c->tol = 1e-4;
    c->mesh_check = 1;
}

/* One fit level: the solver options, the observations, the learned indices, the residuals. */
typedef struct impinn__fit {
    const impinn_scene *scene;
    const impinn_observations *obs;
    impinn_sfem_config sfem;
    int idx[IMPINN_COEF_COUNT], p;
    size_t m; /* residuals: one per V, one more per observed U */
    impinn_fit_report *rep;
} impinn__fit;

/* The scene at coordinates x: the fit's scene with the learned coefficients replaced. */
static impinn_result impinn__fit_scene(const impinn__fit *f, const double *x, impinn_scene *sc)
{
    int j;
    *sc = *f->scene;
    for (j = 0; j < f->p; ++j)
        *impinn__coef_field(sc, f->idx[j]) = impinn__fit_value(f->idx[j], x[j]);
    return impinn_scene_prepare(sc, NULL);
}

/* r = model - observation for the coordinates x; returns the sum of squares, or NaN when the
   solver fails (a trial the step control then rejects). */
static double impinn__fit_run(impinn__fit *f, const double *x, double *r)
{
    impinn_scene sc;
    impinn_sfem s;
    double sum = 0.0;
    size_t q = 0, i;
    int j, ok = 1;
    f->rep->solves++;
    if (impinn__fit_scene(f, x, &sc) != IMPINN_OK ||
        impinn_sfem_create(&s, &sc, &f->sfem, NULL) != IMPINN_OK)
        return NAN;
    for (j = 0; j < f->obs->n_times && ok; ++j) {
        ok = impinn_sfem_advance_to(&s, f->obs->times[j], NULL) == IMPINN_OK;
        for (i = f->obs->first[j]; i < f->obs->first[j + 1] && ok; ++i) {
            const impinn_observation *o = f->obs->rows + i;
            double U, V;
            impinn_sfem_state_at(&s, o->u, o->v, &U, &V);
            r[q++] = V - o->V;
            if (f->obs->has_U) r[q++] = U - o->U;
        }
    }
    impinn_sfem_destroy(&s);
    if (!ok) return NAN;
    for (i = 0; i < f->m; ++i) sum += r[i] * r[i];
    return impinn__finite(sum) ? sum : NAN;
}

/* Solve the p x p system A x = b (A symmetric positive definite) by Cholesky; 0 if singular. */
static int impinn__cholesky_solve(int p, const double *A, const double *b, double *x)
{
    double L[IMPINN_COEF_COUNT * IMPINN_COEF_COUNT];
    int i, j, k;
    for (i = 0; i < p; ++i)
        for (j = 0; j <= i; ++j) {
            double s = A[i * p + j];
            for (k = 0; k < j; ++k) s -= L[i * p + k] * L[j * p + k];
            if (i == j) {
                if (!(s > 0.0)) return 0;
                L[i * p + i] = sqrt(s);
            } else {
                L[i * p + j] = s / L[j * p + j];
            }
        }
    for (i = 0; i < p; ++i) { /* L y = b, then L^T x = y */
        double s = b[i];
        for (k = 0; k < i; ++k) s -= L[i * p + k] * x[k];
        x[i] = s / L[i * p + i];
    }
    for (i = p - 1; i >= 0; --i) {
        double s = x[i];
        for (k = i + 1; k < p; ++k) s -= L[k * p + i] * x[k];
        x[i] = s / L[i * p + i];
    }
    return 1;
}

static void impinn__fit_record(impinn__fit *f, const double *x)
{
    impinn_fit_report *rep = f->rep;
    int j;
    for (j = 0; j < f->p; ++j) rep->estimate[f->idx[j]] = impinn__fit_value(f->idx[j], x[j]);
    if (rep->n_history < IMPINN_FIT_MAX_HISTORY)
        memcpy(rep->history[rep->n_history++], rep->estimate, sizeof rep->estimate);
}

/* The learned indices of `learn` in f, their start coordinates in x, the residual count, and
   rep zeroed with the scene's values; errors (ARGUMENT) name `fn`. */
static impinn_result impinn__fit_begin(impinn__fit *f, impinn_fit_report *rep,
                                       const impinn_scene *scene, const impinn_observations *obs,
                                       int learn, double *x, const char *fn, impinn_error *err)
{
    int c;
    memset(f, 0, sizeof *f);
    memset(rep, 0, sizeof *rep);
    rep->learn = learn & IMPINN_LEARN_ALL;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        rep->start[c] = rep->estimate[c] = impinn_scene_coef(scene, c);
        if (!(rep->learn & IMPINN_LEARN(c))) continue;
        if (c != IMPINN_COEF_EPS && !(rep->start[c] > 0.0))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: cannot learn %s from the "
                                "starting value %g (it must be > 0)", fn,
                                impinn__coef_names[c], rep->start[c]);
        x[f->p] = impinn__fit_clamp(c, impinn__fit_coord(c, rep->start[c]));
        f->idx[f->p++] = c;
    }
    f->m = obs->n * (obs->has_U ? 2u : 1u);
    if (!f->p || f->m < (size_t)f->p)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %s", fn, f->p ?
                            "fewer observations than learned coefficients" :
                            "no coefficient to learn (config.learn is 0)");
    f->scene = scene;
    f->obs = obs;
    f->rep = rep;
    return IMPINN_OK;
}

/* The normal equations over m residuals: A = J^T J (p x p) and g = J^T r. */
static void impinn__fit_normal(int p, size_t m, const double *J, const double *r, double *A,
                               double *g)
{
    int j, k;
    size_t q;
    for (j = 0; j < p; ++j) {
        double s = 0.0;
        for (q = 0; q < m; ++q) s += J[(size_t)j * m + q] * r[q];
        g[j] = s;
        for (k = 0; k <= j; ++k) {
            double a = 0.0;
            for (q = 0; q < m; ++q) a += J[(size_t)j * m + q] * J[(size_t)k * m + q];
            A[j * p + k] = A[k * p + j] = a;
        }
    }
}

/* The Levenberg-Marquardt step d: (A + lambda diag A) d = -g; 0 when singular. */
static int impinn__fit_step(int p, const double *A, const double *g, double lambda, double *d)
{
    double M[IMPINN_COEF_COUNT * IMPINN_COEF_COUNT], ng[IMPINN_COEF_COUNT];
    int j;
    memcpy(M, A, sizeof(double) * (size_t)(p * p));
    for (j = 0; j < p; ++j) {
        M[j * p + j] += lambda * (A[j * p + j] > 0.0 ? A[j * p + j] : 1.0);
        ng[j] = -g[j];
    }
    return impinn__cholesky_solve(p, M, ng, d);
}

/* "  name value" for each learned coordinate of x, appended to line (n characters so far). */
static void impinn__fit_append(const impinn__fit *f, const double *x, char *line, size_t cap,
                               int n)
{
    int j;
    for (j = 0; j < f->p && n > 0 && (size_t)n < cap; ++j)
        n += snprintf(line + n, cap - (size_t)n, "  %s %.5g", impinn__coef_names[f->idx[j]],
                      impinn__fit_value(f->idx[j], x[j]));
}

/* The noise spread at the Jacobian J (p columns of m) and residuals r, A = J^T J: the
   sandwich (heteroscedasticity-consistent, HC1) covariance
     C = m / (m - p) A^-1 (sum_i r_i^2 J_i J_i^T) A^-1,
   which holds when the noise is larger where V is (relative noise) and the plain
   s^2 A^-1 would claim too much certainty; spread = sqrt(C_jj), times c in log space.
   With cluster (residual q in cluster[q] < G) the middle sum runs over clusters instead,
   sum_g s_g s_g^T with s_g = sum_{q in g} r_q J_q, times G' / (G' - 1) (m - 1) / (m - p)
   (G' the clusters that hold a residual)
   (cluster-robust, CR1): residuals that are correlated inside a cluster, as a forward
   model's smooth error is, then count as one sample each, not as independent ones. */
static void impinn__fit_spread(impinn__fit *f, size_t m, const double *A, const double *J,
                               const double *r, const int *cluster, int G)
{
    enum { C = IMPINN_COEF_COUNT };
    const int p = f->p;
    double Ainv[C * C], B[C * C], e[C], col[C], *sg = NULL, factor;
    int j, k, a, b, g, ok = 1;
    size_t q;
    for (j = 0; j < p && ok; ++j) {
        for (k = 0; k < p; ++k) e[k] = k == j;
        ok = impinn__cholesky_solve(p, A, e, col);
        for (k = 0; k < p; ++k) Ainv[k * p + j] = col[k];
    }
    if (cluster) {
        int used = 0; /* clusters that hold a residual */
        sg = IMPINN__CAST(double *, impinn__calloc((size_t)G * (size_t)(p + 1), sizeof(double)));
        ok = ok && sg;
        for (q = 0; q < m && ok; ++q) {
            for (j = 0; j < p; ++j) sg[cluster[q] * p + j] += r[q] * J[(size_t)j * m + q];
            if (!sg[(size_t)G * p + cluster[q]]) used++;
            sg[(size_t)G * p + cluster[q]] = 1.0;
        }
        ok = ok && used > 1;
        for (j = 0; j < p && ok; ++j)
            for (k = 0; k < p; ++k) {
                double sum = 0.0;
                for (g = 0; g < G; ++g) sum += sg[g * p + j] * sg[g * p + k];
                B[j * p + k] = sum;
            }
        IMPINN_FREE(sg);
        factor = used > 1 && m > (size_t)p ? (double)used / (used - 1) * (double)(m - 1) /
                                                 (double)(m - (size_t)p) : 1.0;
    } else {
        for (j = 0; j < p; ++j)
            for (k = 0; k < p; ++k) {
                double sum = 0.0;
                for (q = 0; q < m; ++q)
                    sum += r[q] * r[q] * J[(size_t)j * m + q] * J[(size_t)k * m + q];
                B[j * p + k] = sum;
            }
        factor = m > (size_t)p ? (double)m / (double)(m - (size_t)p) : 1.0;
    }
    for (j = 0; j < p; ++j) {
        const int c = f->idx[j];
        double v = 0.0;
        for (a = 0; a < p && ok; ++a)
            for (b = 0; b < p; ++b) v += Ainv[j * p + a] * B[a * p + b] * Ainv[b * p + j];
        v *= factor;
        f->rep->spread_noise[c] =
            ok && v >= 0.0 ? sqrt(v) * (c == IMPINN_COEF_EPS ? 1.0 : f->rep->estimate[c])
                           : INFINITY;
    }
}

/* Levenberg-Marquardt from x (updated in place) on one level; fills the noise spread from the
   last Jacobian. buf holds (p + 2) m doubles. */
static impinn_result impinn__fit_level(impinn__fit *f, const impinn_fit_config *cfg, double *x,
                                       double *buf, const char *level, impinn_error *err)
{
    const int p = f->p;
    const size_t m = f->m;
    double *r = buf, *rt = buf + m, *J = buf + 2 * m; /* J column j at J + j m */
    double A[IMPINN_COEF_COUNT * IMPINN_COEF_COUNT], g[IMPINN_COEF_COUNT], d[IMPINN_COEF_COUNT];
    double xt[IMPINN_COEF_COUNT], S, lambda = 1e-3, h = 1e-4;
    int it, j, small;
    size_t q;
    S = impinn__fit_run(f, x, r);
    if (!impinn__finite(S))
        return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_sfem_fit: the SFEM (%s level, "
                            "n = %d) fails at the starting values", level, f->sfem.n);
    for (it = 0; it < cfg->max_iterations; ++it) {
        double St = NAN;
        int accepted = 0, tries;
        for (j = 0; j < p; ++j) { /* forward differences */
            double Sj;
            memcpy(xt, x, sizeof xt);
            xt[j] += h;
            Sj = impinn__fit_run(f, xt, J + (size_t)j * m);
            if (!impinn__finite(Sj))
                return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_sfem_fit: the SFEM fails "
                                    "next to %s = %g", impinn__coef_names[f->idx[j]],
                                    impinn__fit_value(f->idx[j], x[j]));
            for (q = 0; q < m; ++q) J[(size_t)j * m + q] = (J[(size_t)j * m + q] - r[q]) / h;
        }
        impinn__fit_normal(p, m, J, r, A, g);
        impinn__fit_spread(f, m, A, J, r, NULL, 0);
        for (tries = 0; tries < 12 && !accepted; ++tries) {
            if (impinn__fit_step(p, A, g, lambda, d)) {
                for (j = 0; j < p; ++j) xt[j] = impinn__fit_clamp(f->idx[j], x[j] + d[j]);
                St = impinn__fit_run(f, xt, rt);
                accepted = impinn__finite(St) && St < S;
            }
            if (!accepted) lambda *= 4.0;
        }
        if (!accepted) break; /* no step lowers the misfit: a minimum at this resolution */
        lambda = lambda / 3.0 > 1e-9 ? lambda / 3.0 : 1e-9;
        memcpy(x, xt, sizeof xt);
        memcpy(r, rt, m * sizeof *r);
        f->rep->iterations++;
        impinn__fit_record(f, x);
        if (cfg->log_fn) {
            char line[256];
            impinn__fit_append(f, x, line, sizeof line,
                               snprintf(line, sizeof line, "impinn_sfem_fit: %s level, "
                                        "iteration %d, rms %.4g", level, it + 1,
                                        sqrt(St / (double)m)));
            cfg->log_fn(cfg->log_user, line);
        }
        small = S - St < cfg->tol * S;
        S = St;
        if (small) break;
    }
    f->rep->rms = sqrt(S / (double)m);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_fit(const impinn_scene *scene, const impinn_observations *obs,
                                         const impinn_fit_config *cfg, impinn_fit_report *out,
                                         impinn_error *err)
{
    impinn__fit f;
    impinn_fit_report rep;
    double x[IMPINN_COEF_COUNT], coarse[IMPINN_COEF_COUNT], *buf, t0 = impinn_seconds();
    impinn_result r = IMPINN_OK;
    int c, j;
    if (!scene || !obs || !cfg || !out || !obs->n)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_fit: NULL argument or no "
                            "observations");
    if (impinn__fit_begin(&f, &rep, scene, obs, cfg->learn, x, "impinn_sfem_fit", err) !=
        IMPINN_OK)
        return IMPINN_ERR_ARGUMENT;
    if (cfg->max_iterations < 0 || !(cfg->tol >= 0.0))
        return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_sfem_fit: max_iterations >= 0 and "
                            "tol >= 0 are needed");
    buf = IMPINN__CAST(double *, impinn__calloc(f.m * (size_t)(f.p + 2), sizeof(double)));
    if (!buf) return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_fit: out of memory");
    impinn__fit_record(&f, x);
    if (cfg->mesh_check) { /* the coarse level: half the vertices per side, twice the step */
        f.sfem = cfg->sfem;
        f.sfem.n = cfg->sfem.n / 2 > 2 ? cfg->sfem.n / 2 : 2;
        f.sfem.dt = 2.0 * cfg->sfem.dt;
        r = impinn__fit_level(&f, cfg, x, buf, "coarse", err);
        memcpy(coarse, x, sizeof x);
    }
    f.sfem = cfg->sfem;
    if (r == IMPINN_OK) r = impinn__fit_level(&f, cfg, x, buf, "fine", err);
    IMPINN_FREE(buf);
    if (r != IMPINN_OK) return r;
    for (j = 0; j < f.p; ++j) {
        c = f.idx[j];
        rep.spread_mesh[c] =
            cfg->mesh_check ? fabs(rep.estimate[c] - impinn__fit_value(c, coarse[j])) : 0.0;
        rep.spread[c] = sqrt(rep.spread_noise[c] * rep.spread_noise[c] +
                             rep.spread_mesh[c] * rep.spread_mesh[c]);
    }
    rep.seconds = impinn_seconds() - t0;
    *out = rep;
    impinn__ok(err);
    return IMPINN_OK;
}

/* --- the PINN fit ------------------------------------------------------------------------- */

IMPINN_DEF void impinn_pinn_fit_config_init(impinn_pinn_fit_config *c)
{
    static const double steps[IMPINN_COEF_COUNT] = {0.03, 0.01, 0.03, 0.03, 0.05};
    memset(c, 0, sizeof *c);
    c->learn = IMPINN_LEARN(IMPINN_COEF_F0) | IMPINN_LEARN(IMPINN_COEF_K) |
               IMPINN_LEARN(IMPINN_COEF_DU) | IMPINN_LEARN(IMPINN_COEF_DV);
    impinn_pinn_config_init(&c->pinn);
    c->march_iters = 3000;
    c->tune_iters = 300;
    c->tune_lr = 3e-4;
    memcpy(c->fd_step, steps, sizeof steps);
    c->max_step = 0.2;
    c->stages = 3;
}

/* The state of one impinn_pinn_fit call. */
typedef struct impinn__pfit {
    const impinn_pinn_fit_config *cfg;
    impinn__fit f;            /* the learned indices, observations and report (as the SFEM's) */
    impinn_pinn_config tune;  /* the warm-started marches' configuration */
    double *uvt;              /* [3 n] the observations' points */
    int *cluster;             /* [m] a residual's cluster: its time and 4 x 4 cell of (u, v) */
    impinn_prediction *pred;  /* [n] */
    double deadline;          /* impinn_seconds() at which the budget ends; 0: none */
    double sec_iter, sec_window; /* measured: seconds an iteration, and a window's overhead */
    double fresh_left, tune_left; /* windows of the plan still to train, each kind */
    int64_t last_iters;       /* iterations a window of the last warm-started march */
    impinn_scene *sc;         /* a trial's scene (large: one buffer for every march) */
    int stopped;              /* the callback stopped a march */
} impinn__pfit;

/* Iterations the plan's windows still to train ask for at the configured counts. */
static double impinn__pfit_work(const impinn__pfit *F)
{
    return F->fresh_left * (double)F->cfg->march_iters +
           F->tune_left * (double)F->cfg->tune_iters;
}

/* Warm-started windows one Gauss-Newton step trains: learned + 2 marches (the reference, one
   per column, the trial) over windows 0..last. */
static double impinn__pfit_step_windows(const impinn__pfit *F, int last)
{
    return (double)(F->f.p + 2) * (double)(last + 1);
}

/* Iterations a window of the given kind gets now: as configured without a budget, else
   scaled so that the plan's windows still to train end at the deadline. */
static int64_t impinn__pfit_iters(const impinn__pfit *F, int64_t base)
{
    double work, left, scale;
    if (F->deadline <= 0.0 || F->sec_iter <= 0.0) return base;
    work = impinn__pfit_work(F);
    left = F->deadline - impinn_seconds() - F->sec_window * (F->fresh_left + F->tune_left);
    scale = work > 0.0 ? left / (F->sec_iter * work) : 1.0;
    return (int64_t)(scale * (double)base) > 10 ? (int64_t)(scale * (double)base) : 10;
}

/* r = model - observation over the first m residuals (the rows up to the stage's horizon);
   returns the sum of squares, NaN when a prediction fails or is not finite. */
static double impinn__pfit_resid(impinn__pfit *F, impinn_pinn *q, size_t rows, double *r)
{
    const impinn_observations *o = F->f.obs;
    size_t i, k = 0;
    double sum = 0.0;
    if (impinn_pinn_predict(q, rows, F->uvt, 0, F->pred, NULL) != IMPINN_OK) return NAN;
    for (i = 0; i < rows; ++i) {
        r[k++] = F->pred[i].V - o->rows[i].V;
        if (o->has_U) r[k++] = F->pred[i].U - o->rows[i].U;
    }
    for (i = 0; i < k; ++i) sum += r[i] * r[i];
    return impinn__finite(sum) ? sum : NAN;
}

/* A march at coordinates x to window `last`, warm-started window by window from B (trained
   at least that far), into *out; its residuals into r. Returns the misfit (NaN on failure,
   *out then NULL; F->stopped set when the callback stopped it). */
static double impinn__pfit_retrain(impinn__pfit *F, const impinn_pinn *B, const double *x,
                                   int last, size_t rows, double *r, impinn_pinn **out)
{
    impinn_pinn *q = NULL;
    const int64_t iters = impinn__pfit_iters(F, F->cfg->tune_iters);
    const size_t bytes = B->n_params * sizeof(impinn_real);
    double t0 = impinn_seconds(), t_train = 0.0, S = NAN;
    int k, ok;
    *out = NULL;
    F->f.rep->solves++;
    ok = impinn__fit_scene(&F->f, x, F->sc) == IMPINN_OK &&
         impinn_pinn_create(&q, F->sc, &F->tune, NULL) == IMPINN_OK;
    for (k = 0; ok && k <= last; ++k) {
        double t1 = impinn_seconds();
        impinn_result res;
        memcpy(q->params, k < B->win ? B->wstore + (size_t)k * B->n_params : B->params, bytes);
        impinn__snapshot(q, 0); /* a rollback returns to these weights, not q's own */
        res = impinn_pinn_train(q, q->iteration + iters, F->cfg->callback, F->cfg->callback_user,
                                NULL);
        F->stopped |= res == IMPINN_ERR_INTERRUPTED;
        ok = res == IMPINN_OK;
        t_train += impinn_seconds() - t1;
        ok = ok && (k == last || impinn_pinn_next_window(q, NULL) == IMPINN_OK);
    }
    if (ok) S = impinn__pfit_resid(F, q, rows, r);
    if (!impinn__finite(S)) {
        impinn_pinn_destroy(q);
        return NAN;
    }
    F->tune_left -= last + 1;
    F->last_iters = iters;
    F->sec_iter = t_train / (double)(iters * (last + 1));
    F->sec_window = (impinn_seconds() - t0 - t_train) / (double)(last + 1);
    *out = q;
    return S;
}

IMPINN_DEF impinn_result impinn_pinn_fit(const impinn_scene *scene, const impinn_observations *obs,
                                         const impinn_pinn_fit_config *cfg,
                                         impinn_fit_report *out, impinn_pinn **model,
                                         impinn_error *err)
{
    enum { C = IMPINN_COEF_COUNT };
    impinn__pfit F;
    impinn_fit_report rep;
    impinn_pinn *B = NULL, *q = NULL;
    impinn_pinn_config first;
    impinn_scene *sc = NULL;
    double x[C], prev[C], kept[C], *r = NULL, *rt = NULL, *J = NULL;
    double t0 = impinn_seconds();
    double A[C * C], S = NAN;
    int horizon[64], steps[64], last[64], stages, s, c, j, j0, it;
    int have_prev = 0, have_spread = 0; /* the first stage's estimate; a Jacobian's spread */
    size_t i, k;
    impinn_result res = IMPINN_OK;
    if (!scene || !obs || !cfg || !out || !obs->n)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_fit: NULL argument or no "
                            "observations");
    memset(&F, 0, sizeof F);
    if (impinn__fit_begin(&F.f, &rep, scene, obs, cfg->learn, x, "impinn_pinn_fit", err) !=
        IMPINN_OK)
        return IMPINN_ERR_ARGUMENT;
    for (j = 0; j < F.f.p; ++j)
        if (!(cfg->fd_step[F.f.idx[j]] > 0.0 && cfg->fd_step[F.f.idx[j]] <= 1.0))
            return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_pinn_fit: fd_step[%s] = %g "
                                "(need 0 < step <= 1)", impinn__coef_names[F.f.idx[j]],
                                cfg->fd_step[F.f.idx[j]]);
    if (!(cfg->seconds >= 0.0) || cfg->march_iters < 1 || cfg->tune_iters < 1 ||
        !(cfg->tune_lr > 0.0 && cfg->tune_lr <= 10.0) ||
        !(cfg->max_step > 0.0 && cfg->max_step <= 10.0) || cfg->stages < 1 ||
        cfg->stage_iterations < 0)
        return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_pinn_fit: need seconds >= 0, "
                            "march_iters, tune_iters, stages >= 1, stage_iterations >= 0, "
                            "0 < tune_lr <= 10 and 0 < max_step <= 10");
    if (obs->times[obs->n_times - 1] > scene->T)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_fit: observations at t = %g "
                            "lie past the scene's T = %g", obs->times[obs->n_times - 1],
                            scene->T);
    first = cfg->pinn;
    first.learn = 0;
    first.march = 1;
    first.march_iters = 0; /* the fit moves the windows on */
    F.tune = first;
    F.tune.lr = cfg->tune_lr;
    F.tune.warmup_iters = 0;
    F.tune.decay_rate = 1.0;
    F.tune.log_every = 0;
    F.cfg = cfg;
    /* the stages: observation times from the first to the last, evenly by index */
    for (j0 = 0; j0 < obs->n_times && !(obs->times[j0] > 0.0); ++j0) {}
    if (j0 == obs->n_times)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_fit: every observation is "
                            "at t = 0, where the initial condition is known");
    stages = cfg->stages < obs->n_times - j0 ? cfg->stages : obs->n_times - j0;
    stages = stages < 64 ? stages : 64;
    for (s = 0; s < stages; ++s) {
        horizon[s] = obs->n_times - 1 -
                     (stages > 1 ? (stages - 1 - s) * (obs->n_times - 1 - j0) / (stages - 1) : 0);
        steps[s] = cfg->stage_iterations ? cfg->stage_iterations : s == 0 ? 2 : 1;
        last[s] = impinn__march_last(&first, scene->T, obs->times[horizon[s]]);
        F.tune_left += steps[s] * impinn__pfit_step_windows(&F, last[s]);
    }
    F.fresh_left = last[stages - 1] + 1;
    r = IMPINN__CAST(double *, impinn__calloc(F.f.m * (size_t)(F.f.p + 2), sizeof(double)));
    F.uvt = IMPINN__CAST(double *, impinn__calloc(3 * obs->n, sizeof(double)));
    F.pred = IMPINN__CAST(impinn_prediction *, impinn__calloc(obs->n, sizeof *F.pred));
    F.cluster = IMPINN__CAST(int *, impinn__calloc(F.f.m, sizeof(int)));
    sc = IMPINN__CAST(impinn_scene *, impinn__calloc(1, sizeof *sc));
    F.sc = sc;
    if (!r || !F.uvt || !F.pred || !F.cluster || !sc) {
        res = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pinn_fit: out of memory");
        goto done;
    }
    rt = r + F.f.m;
    J = r + 2 * F.f.m; /* column j at J + j m */
    for (j = 0, i = 0, k = 0; i < obs->n; ++i) {
        const impinn_observation *o = obs->rows + i;
        const int cu = o->u < 1.0 ? (int)(4.0 * o->u) : 3, cv = o->v < 1.0 ? (int)(4.0 * o->v) : 3;
        while (i >= obs->first[j + 1]) ++j; /* j: the row's time */
        F.uvt[3 * i] = o->u;
        F.uvt[3 * i + 1] = o->v;
        F.uvt[3 * i + 2] = o->t;
        F.cluster[k++] = 16 * j + 4 * cv + cu; /* V's residual, then U's (impinn__pfit_resid) */
        if (obs->has_U) F.cluster[k++] = 16 * j + 4 * cv + cu;
    }
    impinn__fit_record(&F.f, x);
    if ((res = impinn__fit_scene(&F.f, x, sc)) != IMPINN_OK) {
        impinn__fail(err, res, "impinn_pinn_fit: the scene at the start values is not valid");
        goto done;
    }
    if ((res = impinn_pinn_create(&B, sc, &first, err)) != IMPINN_OK) goto done;
    s = 0; /* the first march is the first stage's */
    if (cfg->seconds > 0.0) {
        const double work = impinn__pfit_work(&F);
        F.deadline = t0 + cfg->seconds;
        res = impinn_pinn_march(B, obs->times[horizon[0]],
                                cfg->seconds * (double)(last[0] + 1) *
                                    (double)cfg->march_iters / work,
                                0, cfg->callback, cfg->callback_user, err);
        F.sec_iter = (impinn_seconds() - t0) / (double)(B->iteration > 0 ? B->iteration : 1);
    } else {
        res = impinn_pinn_march(B, obs->times[horizon[0]], 0, cfg->march_iters, cfg->callback,
                                cfg->callback_user, err);
    }
    F.fresh_left -= last[0] + 1;
    F.stopped = res == IMPINN_ERR_INTERRUPTED;
    if (F.stopped) goto finish;
    if (res != IMPINN_OK) goto done;
    for (s = 0; s < stages; ++s) {
        const size_t rows = obs->first[horizon[s] + 1];
        const size_t m = rows * (obs->has_U ? 2u : 1u);
        if (s == 1) memcpy(prev, x, sizeof x), have_prev = 1; /* the first stage's estimate */
        if (s > 0 && B->win < last[s]) { /* march on to the new horizon: B's windows stay as
                                            they are, the new ones train as the first march's
                                            (B, a warm-started march, has tune's constant rate) */
            const int64_t n = impinn__pfit_iters(&F, cfg->march_iters);
            const int from = B->win;
            if ((res = impinn_pinn_next_window(B, err)) != IMPINN_OK) goto done;
            B->cfg.lr = first.lr;
            B->cfg.warmup_iters = first.warmup_iters;
            B->cfg.decay_rate = first.decay_rate;
            B->cfg.log_every = first.log_every; /* F.tune's four changes undone */
            res = impinn_pinn_march(B, obs->times[horizon[s]], 0, n, cfg->callback,
                                    cfg->callback_user, err);
            F.stopped = res == IMPINN_ERR_INTERRUPTED;
            if (F.stopped) goto finish;
            if (res != IMPINN_OK) goto done;
            F.fresh_left -= B->win - from;
        }
        for (it = 0; it < steps[s] && m >= (size_t)F.f.p; ++it) {
            double g[C], d[C], xt[C], big = 0.0, St;
            impinn_pinn *Q0;
            /* a step that no longer fits the budget at 10 iterations a window is not begun
               (once one was accepted: something must be learned) */
            if (F.deadline > 0.0 && rep.iterations > 0 &&
                impinn_seconds() + impinn__pfit_step_windows(&F, last[s]) *
                                       (F.sec_window + 10.0 * F.sec_iter) > F.deadline)
                break;
            S = impinn__pfit_retrain(&F, B, x, last[s], rows, r, &Q0);
            if (F.stopped) goto finish;
            if (!impinn__finite(S)) {
                res = impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_pinn_fit: the march at "
                                   "the current estimates fails (stage %d, t = %g)", s + 1,
                                   obs->times[horizon[s]]);
                goto done;
            }
            /* Q0: the reference the columns are retrained alike to (from B) */
            for (j = 0; j < F.f.p; ++j) {
                const int cj = F.f.idx[j];
                double h = cfg->fd_step[cj];
                if (impinn__fit_clamp(cj, x[j] + h) != x[j] + h) h = -h; /* stay in range */
                memcpy(xt, x, sizeof xt);
                xt[j] += h;
                if (!impinn__finite(impinn__pfit_retrain(&F, B, xt, last[s], rows, J + j * m,
                                                         &q))) {
                    impinn_pinn_destroy(Q0);
                    if (F.stopped) goto finish;
                    res = impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_pinn_fit: the march "
                                       "next to %s = %g fails", impinn__coef_names[F.f.idx[j]],
                                       impinn__fit_value(F.f.idx[j], x[j]));
                    goto done;
                }
                impinn_pinn_destroy(q);
                q = NULL;
                for (i = 0; i < m; ++i) J[j * m + i] = (J[j * m + i] - r[i]) / h;
            }
            impinn__fit_normal(F.f.p, m, J, r, A, g);
            memcpy(kept, rep.spread_noise, sizeof kept); /* restored if the step is not kept */
            impinn__fit_spread(&F.f, m, A, J, r, F.cluster, 16 * (horizon[s] + 1));
            have_spread = 1;
            if (!impinn__fit_step(F.f.p, A, g, 1e-3, d)) { /* Q0 is the model at x now */
                impinn_pinn_destroy(B);
                B = Q0;
                break;
            }
            for (j = 0; j < F.f.p; ++j) big = fabs(d[j]) > big ? fabs(d[j]) : big;
            for (j = 0; j < F.f.p; ++j) {
                if (big > cfg->max_step) d[j] *= cfg->max_step / big;
                xt[j] = impinn__fit_clamp(F.f.idx[j], x[j] + d[j]);
            }
            St = impinn__pfit_retrain(&F, B, xt, last[s], rows, rt, &q);
            if (F.stopped) { /* the step is dropped: B, the model it started from, stays */
                impinn_pinn_destroy(Q0);
                if (rep.iterations > 0) memcpy(rep.spread_noise, kept, sizeof kept);
                goto finish;
            }
            if (cfg->log_fn) {
                char line[320];
                impinn__fit_append(&F.f, xt, line, sizeof line,
                                   snprintf(line, sizeof line, "impinn_pinn_fit: stage %d "
                                            "(t <= %g), step %d (%lld iterations a window): "
                                            "rms %.4g -> %.4g%s", s + 1, obs->times[horizon[s]],
                                            it + 1, (long long)F.last_iters, sqrt(S / (double)m),
                                            sqrt(St / (double)m), St < S ? "" : " (rejected)"));
                cfg->log_fn(cfg->log_user, line);
            }
            impinn_pinn_destroy(B); /* Q0 or the trial is the current model now */
            if (!(St < S)) { /* no better: the stage ends at the current estimate */
                impinn_pinn_destroy(q);
                q = NULL;
                B = Q0;
                if (rep.iterations > 0) memcpy(rep.spread_noise, kept, sizeof kept);
                F.tune_left -= (steps[s] - it - 1) * impinn__pfit_step_windows(&F, last[s]);
                break;
            }
            impinn_pinn_destroy(Q0);
            B = q;
            q = NULL;
            S = St;
            memcpy(x, xt, sizeof xt);
            memcpy(r, rt, m * sizeof *r);
            rep.iterations++;
            impinn__fit_record(&F.f, x);
        }
    }
finish:
    for (j = 0; j < F.f.p; ++j) {
        c = F.f.idx[j];
        rep.estimate[c] = impinn__fit_value(c, x[j]);
        const double moved = fabs(rep.estimate[c] - rep.start[c]), /* deliberately pessimistic */
            later = have_prev ? fabs(rep.estimate[c] - impinn__fit_value(c, prev[j])) : 0.0;
        if (!have_spread) rep.spread_noise[c] = NAN; /* stopped before the first Jacobian */
        rep.spread_mesh[c] = sqrt(later * later + moved * moved);
        rep.spread[c] = sqrt(rep.spread_noise[c] * rep.spread_noise[c] +
                             rep.spread_mesh[c] * rep.spread_mesh[c]);
    }
    S = impinn__pfit_resid(&F, B, obs->n, r); /* the final model over every observation */
    rep.rms = sqrt(S / (double)F.f.m);
    rep.seconds = impinn_seconds() - t0;
    if (F.stopped)
        res = impinn__fail(err, IMPINN_ERR_INTERRUPTED, "impinn_pinn_fit: stopped by the "
                           "callback in stage %d of %d after %d accepted steps (the report "
                           "holds the estimate so far)", s + 1, stages, rep.iterations);
done:
    impinn_pinn_destroy(q);
    IMPINN_FREE(r);
    IMPINN_FREE(F.uvt);
    IMPINN_FREE(F.pred);
    IMPINN_FREE(F.cluster);
    IMPINN_FREE(sc);
    if (res != IMPINN_OK && res != IMPINN_ERR_INTERRUPTED) {
        impinn_pinn_destroy(B);
        return res;
    }
    *out = rep;
    if (model) *model = B;
    else impinn_pinn_destroy(B);
    if (res == IMPINN_OK) impinn__ok(err);
    return res;
}

/* ------------------------------------------------------------------------------------------
   8. Metrics
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF impinn_result impinn_metric_grid_create(impinn_metric_grid *g, const impinn_scene *scene,
                                                 int n, impinn_error *err)
{
    size_t np;
    int i, j;
    double area = 0.0;
    if (!g || !scene)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_metric_grid_create: NULL argument");
    if (n < 2 || n > 8192)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_metric_grid_create: n = %d cells per side (need 2..8192)", n);
    memset(g, 0, sizeof *g);
    np = (size_t)n * (size_t)n;
    g->u = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->v = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->w = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->F = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    if (!g->u || !g->v || !g->w || !g->F) {
        impinn_metric_grid_destroy(g);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_metric_grid_create: out of memory");
    }
    g->n = n;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            size_t p = (size_t)j * n + i;
            impinn_geom geo;
            g->u[p] = (i + 0.5) / n;
            g->v[p] = (j + 0.5) / n;
            impinn_geometry(scene, g->u[p], g->v[p], &geo);
            g->w[p] = geo.sqrt_g / ((double)n * n); /* midpoint rule for dM = W du dv */
            g->F[p] = impinn_feed_rate(scene, g->u[p], g->v[p]);
            area += g->w[p];
        }
    if (!impinn__finite(area)) {
        impinn_metric_grid_destroy(g);
        return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_metric_grid_create: metric not finite");
    }
    g->area = area;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF void impinn_metric_grid_destroy(impinn_metric_grid *g)
{
    if (!g) return;
    IMPINN_FREE(g->u);
    IMPINN_FREE(g->v);
    IMPINN_FREE(g->w);
    IMPINN_FREE(g->F);
    memset(g, 0, sizeof *g);
}

IMPINN_DEF double impinn_rel_l2(const double *a, const double *b, const impinn_metric_grid *g)
{
    double num = 0.0, den = 0.0;
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        double d = a[p] - b[p];
        num += g->w[p] * d * d;
        den += g->w[p] * b[p] * b[p];
    }
    if (num == 0.0) return 0.0;
    return den > 0.0 ? sqrt(num / den) : (num == num ? HUGE_VAL : num);
}

IMPINN_DEF double impinn_metric_integral(const double *f, const impinn_metric_grid *g)
{
    double sum = 0.0;
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) sum += g->w[p] * f[p];
    return sum;
}

IMPINN_DEF void impinn_sfem_eval_grid(const impinn_sfem *s, const impinn_metric_grid *g,
                                      double *U, double *V)
{
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        if (U) U[p] = impinn_sfem_interpolate(s, s->U, g->u[p], g->v[p]);
        if (V) V[p] = impinn_sfem_interpolate(s, s->V, g->u[p], g->v[p]);
    }
}

IMPINN_DEF impinn_result impinn_pinn_eval_grid(impinn_pinn *p, const impinn_metric_grid *g,
                                               double t, double *U, double *V,
                                               impinn_error *err)
{
    size_t np, start, i, block;
    double *uvt;
    impinn_prediction *smp;
    impinn_result r = IMPINN_OK;
    if (!p || !g || g->n < 0 || (g->n > 0 && (!g->u || !g->v)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_eval_grid: NULL argument");
    np = (size_t)g->n * (size_t)g->n;
    block = (size_t)p->inf.cap; /* whole predict chunks: the same values as one call */
    if (block > np) block = np ? np : 1;
    uvt = IMPINN__CAST(double *, impinn__calloc(block * 3, sizeof(double)));
    smp = IMPINN__CAST(impinn_prediction *, impinn__calloc(block, sizeof(impinn_prediction)));
    if (!uvt || !smp) r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pinn_eval_grid: out of memory");
    for (start = 0; r == IMPINN_OK && start < np; start += block) {
        size_t cnt = np - start < block ? np - start : block;
        for (i = 0; i < cnt; ++i) {
            uvt[3 * i] = g->u[start + i];
            uvt[3 * i + 1] = g->v[start + i];
            uvt[3 * i + 2] = t;
        }
        if ((r = impinn_pinn_predict(p, cnt, uvt, 0, smp, err)) != IMPINN_OK) break;
        for (i = 0; i < cnt; ++i) {
            if (U) U[start + i] = smp[i].U;
            if (V) V[start + i] = smp[i].V;
        }
    }
    IMPINN_FREE(uvt);
    IMPINN_FREE(smp);
    if (r == IMPINN_OK) impinn__ok(err);
    return r;
}

IMPINN_DEF void impinn_mass_balance_init(impinn_mass_balance *mb)
{
    if (mb) memset(mb, 0, sizeof *mb);
}

IMPINN_DEF impinn_result impinn_mass_balance_add(impinn_mass_balance *mb,
                                                 const impinn_metric_grid *g, double t,
                                                 const double *U, const double *V,
                                                 impinn_error *err)
{
    double mass = 0.0, R = 0.0, A = 0.0;
    size_t p, np;
    if (!mb || !g || !U || !V || !g->w)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_mass_balance_add: NULL argument");
    if (!impinn__finite(t) || (mb->count > 0 && !(t > mb->t)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_mass_balance_add: t = %g (need finite and > last t = %g)", t,
                            mb->t);
    np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        double u = U[p], Ru, Rv;
        impinn__gs_rates(0.0, 0.0, u, V[p], g->F[p], 0.0, &Ru, &Rv);
        mass += g->w[p] * u;
        R += g->w[p] * Ru;
        A += g->w[p] * fabs(Ru);
    }
    if (!impinn__finite(mass) || !impinn__finite(R))
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_mass_balance_add: t = %g: U or V holds NaN/Inf", t);
    if (mb->count == 0) {
        mb->t0 = t;
        mb->mass0 = mass;
    } else {
        double h = t - mb->t; /* trapezoid in time */
        mb->reaction += 0.5 * h * (R + mb->R_last);
        mb->reaction_abs += 0.5 * h * (A + mb->A_last);
    }
    mb->count++;
    mb->t = t;
    mb->mass = mass;
    mb->drift = mass - mb->mass0;
    mb->residual = mb->drift - mb->reaction;
    mb->residual_rel = mb->reaction_abs > 0.0 ? mb->residual / mb->reaction_abs : 0.0;
    mb->R_last = R;
    mb->A_last = A;
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   Metrics, continued: pattern statistics
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF impinn_result impinn_radial_spectrum(const double *f, int n, double *A, int *count,
                                                impinn_error *err)
{
    /* Real input: only kx = 0..n/2 is computed; F(-kx, -ky) = conj F(kx, ky), so a mode with
       0 < kx < n/2 also stands for its mirror (-kx, -ky), which lies on the same ring. */
    const int h = n / 2, nkx = n / 2 + 1;
    size_t np, p;
    double *cs, *sn, *gr, *gi, *sum, mean = 0.0;
    int i, j, kx, q, *cnt;
    if (!f || !A)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_radial_spectrum: NULL argument");
    if (n < 2 || n > 2048)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_radial_spectrum: n = %d (need 2..2048)", n);
    np = (size_t)n * (size_t)n;
    for (p = 0; p < np; ++p) mean += f[p];
    if (!impinn__finite(mean))
        return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_radial_spectrum: field holds NaN/Inf");
    mean /= (double)np;
    cs = IMPINN__CAST(double *, impinn__calloc((size_t)n * 2, sizeof(double)));
    gr = IMPINN__CAST(double *, impinn__calloc((size_t)n * nkx * 2, sizeof(double)));
    sum = IMPINN__CAST(double *, impinn__calloc((size_t)h + 1, sizeof(double)));
    cnt = IMPINN__CAST(int *, impinn__calloc((size_t)h + 1, sizeof(int)));
    if (!cs || !gr || !sum || !cnt) {
        IMPINN_FREE(cs), IMPINN_FREE(gr), IMPINN_FREE(sum), IMPINN_FREE(cnt);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_radial_spectrum: out of memory");
    }
    sn = cs + n;
    gi = gr + (size_t)n * nkx;
    for (i = 0; i < n; ++i) {
        cs[i] = cos(2.0 * IMPINN__PI * i / n);
        sn[i] = sin(2.0 * IMPINN__PI * i / n);
    }
    /* Rows: G_j(kx) = sum_i f_ij e^{-2 pi i kx i / n}, stored [j][kx]. */
    for (j = 0; j < n; ++j) {
        const double *row = f + (size_t)j * n;
        for (kx = 0; kx < nkx; ++kx) {
            double re = 0.0, im = 0.0;
            int m = 0; /* kx * i mod n */
            for (i = 0; i < n; ++i) {
                double x = row[i] - mean;
                re += x * cs[m];
                im -= x * sn[m];
                m += kx;
                if (m >= n) m -= n;
            }
            gr[(size_t)j * nkx + kx] = re;
            gi[(size_t)j * nkx + kx] = im;
        }
    }
    /* Columns: F(kx, ky) = sum_j G_j(kx) e^{-2 pi i ky j / n}; P = |F|^2 / n^4 into its ring. */
    for (q = 0; q <= h; ++q) sum[q] = 0.0, cnt[q] = 0;
    for (q = 0; q < n; ++q) {
        const int ky = q <= h ? q : q - n;
        for (kx = 0; kx < nkx; ++kx) {
            double re = 0.0, im = 0.0;
            int m = 0, ring, mult = (kx == 0 || 2 * kx == n) ? 1 : 2;
            ring = (int)floor(sqrt((double)kx * kx + (double)ky * ky) + 0.5);
            if (ring < 1 || ring > h) continue;
            for (j = 0; j < n; ++j) { /* (a + i b)(cos - i sin) */
                double a = gr[(size_t)j * nkx + kx], b = gi[(size_t)j * nkx + kx];
                re += a * cs[m] + b * sn[m];
                im += b * cs[m] - a * sn[m];
                m += q;
                if (m >= n) m -= n;
            }
            sum[ring] += mult * (re * re + im * im) / ((double)np * (double)np);
            cnt[ring] += mult;
        }
    }
    A[0] = 0.0;
    if (count) count[0] = 0;
    for (q = 1; q <= h; ++q) {
        A[q] = cnt[q] > 0 ? sum[q] / cnt[q] : 0.0;
        if (count) count[q] = cnt[q];
    }
    IMPINN_FREE(cs), IMPINN_FREE(gr), IMPINN_FREE(sum), IMPINN_FREE(cnt);
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF double impinn_spectrum_peak(const double *A, int kmax)
{
    int k, best = 0;
    double d = 0.0;
    if (!A || kmax < 1) return 0.0;
    for (k = 1; k <= kmax; ++k)
        if (A[k] > 0.0 && (best == 0 || A[k] > A[best])) best = k;
    if (best == 0) return 0.0;
    if (best > 1 && best < kmax) { /* vertex of the parabola through the three rings */
        double am = A[best - 1], a0 = A[best], ap = A[best + 1], c = am - 2.0 * a0 + ap;
        if (c < 0.0) d = 0.5 * (am - ap) / c;
        if (d > 0.5) d = 0.5;
        if (d < -0.5) d = -0.5;
    }
    return best + d;
}

IMPINN_DEF impinn_result impinn_pattern_statistics(const double *V, const impinn_metric_grid *g,
                                                   double threshold, impinn_pattern_stats *out,
                                                   impinn_error *err)
{
    impinn_pattern_stats st;
    double sw = 0.0, swv = 0.0, swd = 0.0, above = 0.0, *A, total = 0.0, peak = 0.0, big;
    size_t p, np;
    int h, k, kc, *cnt;
    impinn_result r;
    if (!V || !g || !g->w || !out)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pattern_statistics: NULL argument");
    if (g->n > 2048)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_pattern_statistics: grid n = %d (the spectrum needs <= 2048)",
                            g->n);
    np = (size_t)g->n * (size_t)g->n;
    memset(&st, 0, sizeof st);
    st.min = st.max = V[0];
    for (p = 0; p < np; ++p) {
        sw += g->w[p];
        swv += g->w[p] * V[p];
        if (V[p] > threshold) above += g->w[p];
        if (V[p] < st.min) st.min = V[p];
        if (V[p] > st.max) st.max = V[p];
    }
    if (!impinn__finite(swv))
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_pattern_statistics: field holds NaN/Inf");
    st.mean = swv / sw;
    for (p = 0; p < np; ++p) swd += g->w[p] * (V[p] - st.mean) * (V[p] - st.mean);
    st.std = sqrt(swd / sw);
    st.threshold = threshold;
    st.area_fraction = above / sw;
    h = g->n / 2;
    A = IMPINN__CAST(double *, impinn__calloc((size_t)h + 1, sizeof(double)));
    cnt = IMPINN__CAST(int *, impinn__calloc((size_t)h + 1, sizeof(int)));
    if (!A || !cnt) {
        IMPINN_FREE(A), IMPINN_FREE(cnt);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pattern_statistics: out of memory");
    }
    r = impinn_radial_spectrum(V, g->n, A, cnt, err);
    if (r != IMPINN_OK) {
        IMPINN_FREE(A), IMPINN_FREE(cnt);
        return r;
    }
    for (k = 1; k <= h; ++k) total += A[k] * cnt[k]; /* ring totals: mean times modes */
    big = fabs(st.max) > fabs(st.min) ? fabs(st.max) : fabs(st.min);
    /* A field constant up to round-off has no pattern (its spectrum is rounding noise). */
    st.wavenumber = total > (1e-12 * big) * (1e-12 * big) ? impinn_spectrum_peak(A, h) : 0.0;
    st.wavelength = st.wavenumber > 0.0 ? 1.0 / st.wavenumber : 0.0;
    kc = (int)floor(st.wavenumber + 0.5);
    for (k = kc - 1; kc > 0 && k <= kc + 1; ++k)
        if (k >= 1 && k <= h) peak += A[k] * cnt[k];
    st.peak_fraction = kc > 0 ? peak / total : 0.0;
    IMPINN_FREE(A), IMPINN_FREE(cnt);
    *out = st;
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   9. Output
   ------------------------------------------------------------------------------------------ */


/* Adler-32 (RFC 1950 section 8): a = 1 + sum of bytes, b = sum of the successive a, both mod
   65521; value b * 65536 + a. Start from adler = 1. The sums are reduced every 5552 bytes, the
   longest run that cannot overflow 32 bits. */
IMPINN__PRIVATE uint32_t impinn__adler32(uint32_t adler, const void *data, size_t n)
{
    const unsigned char *p = IMPINN__CAST(const unsigned char *, data);
    uint32_t a = adler & 0xFFFFu, b = adler >> 16;
    while (n > 0) {
        size_t k = n < 5552 ? n : 5552, i;
        for (i = 0; i < k; ++i) {
            a += p[i];
            b += a;
        }
        a %= 65521u;
        b %= 65521u;
        p += k;
        n -= k;
    }
    return (b << 16) | a;
}

/* ---- PNG (ISO/IEC 15948) with a zlib stream (RFC 1950) of deflate data (RFC 1951) */

static void impinn__be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* A chunk is: data length (big-endian), 4-byte type, data, CRC-32 of type and data. */
static void impinn__png_chunk_begin(impinn__sink *s, const char *type, uint32_t len)
{
    unsigned char b[4];
    impinn__be32(b, len);
    impinn__sink_put(s, b, 4);
    s->crc = 0;
    impinn__sink_put(s, type, 4);
}

static void impinn__png_chunk_end(impinn__sink *s)
{
    unsigned char b[4];
    impinn__be32(b, s->crc);
    impinn__sink_put(s, b, 4);
}

/* Stored deflate blocks: each is a header byte (BFINAL in bit 0, BTYPE = 00, rest padding), LEN
   and NLEN = ~LEN (16-bit little-endian), then LEN <= 65535 raw bytes. */
typedef struct impinn__zstored {
    impinn__sink *s;
    uint32_t adler;    /* Adler-32 of the raw bytes so far */
    size_t left;       /* raw bytes still to come, in all blocks */
    size_t block_left; /* raw bytes still to come in the current block */
} impinn__zstored;

static void impinn__zstored_put(impinn__zstored *z, const unsigned char *p, size_t n)
{
    while (n > 0) {
        size_t k;
        if (z->block_left == 0) {
            size_t len = z->left < 65535 ? z->left : 65535;
            unsigned char h[5];
            h[0] = (unsigned char)(z->left <= 65535 ? 1 : 0);
            h[1] = (unsigned char)(len & 255u);
            h[2] = (unsigned char)(len >> 8);
            h[3] = (unsigned char)(~len & 255u);
            h[4] = (unsigned char)((~len >> 8) & 255u);
            impinn__sink_put(z->s, h, 5);
            z->block_left = len;
        }
        k = n < z->block_left ? n : z->block_left;
        impinn__sink_put(z->s, p, k);
        z->adler = impinn__adler32(z->adler, p, k);
        z->block_left -= k;
        z->left -= k;
        p += k;
        n -= k;
    }
}

/* Bytes of the zlib stream of a w x h RGB image in stored blocks, the most a stream takes: each
   row is a filter-type byte (0: none) and 3 w bytes; the stream is a 2-byte header, 5 bytes per
   stored block, the raw bytes and the 4-byte Adler-32. */
static uint64_t impinn__png_zlen(int w, int h)
{
    const uint64_t raw = (uint64_t)h * (1u + 3u * (uint64_t)w);
    return 2 + 5 * ((raw + 65534) / 65535) + raw + 4;
}

/* Arguments every PNG writer checks; the image's zlib stream plus `extra` bytes must fit one
   chunk (length < 2^31). */
static impinn_result impinn__png_check(const char *path, int w, int h, const void *data,
                                       uint64_t extra, impinn_error *err)
{
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_png_write_rgb: path is NULL");
    if (!data) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: pixel data is NULL", path);
    if (w < 1 || h < 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: image size %d x %d (need >= 1)", path,
                            w, h);
    if (impinn__png_zlen(w, h) + extra > 0x7FFFFFFFu)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "%s: image %d x %d is too large for one PNG chunk", path, w, h);
    return IMPINN_OK;
}

/* The signature and IHDR: width, height, bit depth 8, colour type 2 (RGB), compression 0,
   filter 0, interlace 0. */
static void impinn__png_head(impinn__sink *s, int w, int h)
{
    static const unsigned char signature[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    unsigned char ihdr[13];
    impinn__sink_put(s, signature, 8);
    impinn__be32(ihdr, (uint32_t)w);
    impinn__be32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8;
    ihdr[9] = 2;
    ihdr[10] = ihdr[11] = ihdr[12] = 0;
    impinn__png_chunk_begin(s, "IHDR", 13);
    impinn__sink_put(s, ihdr, 13);
    impinn__png_chunk_end(s);
}

/* ---- Deflate: one block with the fixed Huffman codes (RFC 1951 3.2.6) and greedy LZ77
   matches found through hash chains over a 32 KiB window. Heat maps are cells of repeated
   colour, so this is ~30x smaller than stored blocks (a 41-frame n = 200 movie: 18.7 MB ->
   about 1 MB); dynamic codes or lazy matching would gain little more on such pictures. */

#define IMPINN__LZ_WINDOW 32768 /* the largest distance deflate can code */
#define IMPINN__LZ_HASH_BITS 15
#define IMPINN__LZ_CHAIN 32 /* candidates tried per position: speed against ratio */

typedef struct impinn__bitout {
    unsigned char *p;
    size_t n, cap; /* n may pass cap: the stream did not fit */
    uint32_t acc;  /* bits not yet written, the first one in bit 0 */
    int bits;
} impinn__bitout;

/* n <= 16 bits of v, least significant first (RFC 1951 3.1.1: data elements pack from the
   least significant bit of each byte). */
static void impinn__bit_put(impinn__bitout *b, uint32_t v, int n)
{
    b->acc |= v << b->bits;
    b->bits += n;
    while (b->bits >= 8) {
        if (b->n < b->cap) b->p[b->n] = (unsigned char)(b->acc & 255u);
        ++b->n;
        b->acc >>= 8;
        b->bits -= 8;
    }
}

/* A Huffman code of len bits goes out most significant bit first, hence the reversal. */
static void impinn__bit_code(impinn__bitout *b, unsigned code, int len)
{
    unsigned r = 0;
    int i;
    for (i = 0; i < len; ++i) r |= ((code >> i) & 1u) << (len - 1 - i);
    impinn__bit_put(b, r, len);
}

/* The fixed literal/length code: 0-143 in 8 bits from 0x30, 144-255 in 9 from 0x190,
   256-279 in 7 from 0, 280-287 in 8 from 0xC0. */
static void impinn__deflate_symbol(impinn__bitout *b, unsigned sym)
{
    if (sym < 144) impinn__bit_code(b, 0x30 + sym, 8);
    else if (sym < 256) impinn__bit_code(b, 0x190 + (sym - 144), 9);
    else if (sym < 280) impinn__bit_code(b, sym - 256, 7);
    else impinn__bit_code(b, 0xC0 + (sym - 280), 8);
}

/* A match of len (3..258) bytes dist (1..32768) back: length code 257 + i and its extra bits,
   then distance code d in 5 fixed bits and its extra bits (the tables of RFC 1951 3.2.5). */
static void impinn__deflate_match(impinn__bitout *b, unsigned len, unsigned dist)
{
    static const unsigned short len_base[29] = {3,  4,  5,  6,   7,   8,   9,   10,  11, 13,
                                                15, 17, 19, 23,  27,  31,  35,  43,  51, 59,
                                                67, 83, 99, 115, 131, 163, 195, 227, 258};
    static const unsigned char len_extra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                                2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    static const unsigned short dist_base[30] = {
        1,   2,   3,   4,   5,   7,    9,    13,   17,   25,   33,   49,   65,    97,    129,
        193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
    int i = 28, d = 29;
    while (len_base[i] > len) --i;
    impinn__deflate_symbol(b, 257u + (unsigned)i);
    impinn__bit_put(b, len - len_base[i], len_extra[i]);
    while (dist_base[d] > dist) --d;
    impinn__bit_code(b, (unsigned)d, 5);
    impinn__bit_put(b, dist - dist_base[d], d < 4 ? 0 : d / 2 - 1);
}

static unsigned impinn__lz_hash(const unsigned char *p)
{
    uint32_t x = ((uint32_t)p[0] << 16) | ((uint32_t)p[1] << 8) | p[2];
    return (unsigned)((x * 2654435761u) >> (32 - IMPINN__LZ_HASH_BITS)); /* Knuth's multiplier */
}

/* Deflate n bytes into out (cap bytes) as one final fixed-code block. head (2^15 entries) and
   prev (32768) are scratch. Returns the bytes written, or 0 when they would not fit in cap. */
static size_t impinn__deflate(const unsigned char *in, size_t n, unsigned char *out, size_t cap,
                              long *head, long *prev)
{
    impinn__bitout b;
    size_t i = 0, k;
    b.p = out, b.n = 0, b.cap = cap, b.acc = 0, b.bits = 0;
    for (k = 0; k < (size_t)1 << IMPINN__LZ_HASH_BITS; ++k) head[k] = -1;
    impinn__bit_put(&b, 1, 1); /* BFINAL */
    impinn__bit_put(&b, 1, 2); /* BTYPE 01: fixed codes */
    while (i < n && b.n <= cap) {
        size_t best = 0, dist = 0, step, max = n - i < 258 ? n - i : 258;
        if (max >= 3) {
            long cand = head[impinn__lz_hash(in + i)];
            int tries = IMPINN__LZ_CHAIN;
            while (cand >= 0 && i - (size_t)cand <= IMPINN__LZ_WINDOW && tries-- > 0) {
                const unsigned char *p = in + cand, *q = in + i;
                if (p[best] == q[best]) { /* cannot beat best otherwise */
                    size_t l = 0;
                    while (l < max && p[l] == q[l]) ++l;
                    if (l > best) {
                        best = l, dist = i - (size_t)cand;
                        if (l == max) break;
                    }
                }
                cand = prev[cand & (IMPINN__LZ_WINDOW - 1)];
            }
        }
        if (best >= 3) {
            impinn__deflate_match(&b, (unsigned)best, (unsigned)dist);
            step = best;
        } else {
            impinn__deflate_symbol(&b, in[i]);
            step = 1;
        }
        for (; step > 0; --step, ++i) /* every position enters the chains, matched or not */
            if (i + 3 <= n) {
                unsigned h = impinn__lz_hash(in + i);
                prev[i & (IMPINN__LZ_WINDOW - 1)] = head[h];
                head[h] = (long)i;
            }
    }
    impinn__deflate_symbol(&b, 256); /* end of block */
    if (b.bits > 0) impinn__bit_put(&b, 0, 8 - b.bits);
    return b.n <= cap ? b.n : 0;
}

/* The zlib stream of one image, made before its chunk is begun because a chunk states its
   length first: the rows, each after a filter-type byte 0 (none: the cells repeat exactly, so
   LZ77 does better on the bytes themselves), deflated when that fits in less than stored
   blocks take and memory allows, else stored (random pixels, or no memory: never an error). */
typedef struct impinn__zimage {
    unsigned char *raw;     /* the filtered rows, h (1 + 3 w) bytes; NULL: stream them stored */
    unsigned char *deflate; /* compressed data, deflate_len bytes (0: stored) */
    long *chains;           /* the LZ77 hash heads and chains */
    size_t raw_len, deflate_len, cap; /* cap: the bytes raw and deflate hold */
    uint32_t adler;
} impinn__zimage;

/* z's stream for the image rgb (w x h). z starts zeroed and keeps its scratch from one image
   to the next of the same size (a movie's frames: one allocation per movie), until
   impinn__zimage_free. */
static void impinn__zimage_make(impinn__zimage *z, const unsigned char *rgb, int w, int h)
{
    const size_t row = 3 * (size_t)w;
    const size_t heads = (size_t)1 << IMPINN__LZ_HASH_BITS;
    int y;
    z->raw_len = (size_t)h * (1 + row);
    z->deflate_len = 0;
    if (z->cap < z->raw_len) {
        IMPINN_FREE(z->raw);
        IMPINN_FREE(z->deflate);
        z->raw = IMPINN__CAST(unsigned char *, IMPINN_MALLOC(z->raw_len));
        z->deflate = IMPINN__CAST(unsigned char *, IMPINN_MALLOC(z->raw_len));
        z->cap = z->raw && z->deflate ? z->raw_len : 0;
    }
    if (!z->chains)
        z->chains = IMPINN__CAST(long *, IMPINN_MALLOC(sizeof(long) * (heads + IMPINN__LZ_WINDOW)));
    if (z->raw && z->cap >= z->raw_len) {
        for (y = 0; y < h; ++y) {
            z->raw[(size_t)y * (1 + row)] = 0;
            memcpy(z->raw + (size_t)y * (1 + row) + 1, rgb + (size_t)y * row, row);
        }
        z->adler = impinn__adler32(1, z->raw, z->raw_len);
        if (z->chains)
            z->deflate_len = impinn__deflate(z->raw, z->raw_len, z->deflate, z->raw_len,
                                             z->chains, z->chains + heads);
    }
}

static void impinn__zimage_free(impinn__zimage *z)
{
    IMPINN_FREE(z->raw);
    IMPINN_FREE(z->deflate);
    IMPINN_FREE(z->chains);
    memset(z, 0, sizeof *z);
}

/* Bytes of the zlib stream impinn__zimage_put writes. */
static uint32_t impinn__zimage_len(const impinn__zimage *z, int w, int h)
{
    return z->deflate_len ? (uint32_t)(2 + z->deflate_len + 4) : (uint32_t)impinn__png_zlen(w, h);
}

/* The zlib stream inside the current chunk: header 0x78 0x01 (deflate, 32 KiB window, no
   dictionary; 0x7801 % 31 == 0), the deflate data, the Adler-32 of the filtered rows. */
static void impinn__zimage_put(impinn__sink *s, const impinn__zimage *z, const unsigned char *rgb,
                               int w, int h)
{
    unsigned char b[4];
    b[0] = 0x78;
    b[1] = 0x01;
    impinn__sink_put(s, b, 2);
    if (z->deflate_len) {
        impinn__sink_put(s, z->deflate, z->deflate_len);
        impinn__be32(b, z->adler);
    } else {
        const size_t row = 3 * (size_t)w;
        impinn__zstored st;
        int y;
        st.s = s;
        st.adler = 1;
        st.left = (size_t)h * (1 + row);
        st.block_left = 0;
        for (y = 0; y < h && !s->failed; ++y) {
            static const unsigned char filter_none = 0;
            impinn__zstored_put(&st, &filter_none, 1);
            impinn__zstored_put(&st, rgb + (size_t)y * row, row);
        }
        impinn__be32(b, st.adler);
    }
    impinn__sink_put(s, b, 4);
}

static void impinn__png_end(impinn__sink *s)
{
    impinn__png_chunk_begin(s, "IEND", 0);
    impinn__png_chunk_end(s);
}

/* impinn_png_write_rgb with a simulated failure after `budget` bytes (tests). */
static impinn_result impinn__png_write(const char *path, int w, int h, const unsigned char *rgb,
                                       size_t budget, impinn_error *err)
{
    impinn__sink s;
    impinn__zimage z;
    impinn_result r;
    if ((r = impinn__png_check(path, w, h, rgb, 0, err)) != IMPINN_OK) return r;
    if ((r = impinn__sink_open(&s, path, budget, err)) != IMPINN_OK) return r;
    memset(&z, 0, sizeof z);
    impinn__zimage_make(&z, rgb, w, h);
    impinn__png_head(&s, w, h);
    impinn__png_chunk_begin(&s, "IDAT", impinn__zimage_len(&z, w, h));
    impinn__zimage_put(&s, &z, rgb, w, h);
    impinn__png_chunk_end(&s);
    impinn__png_end(&s);
    impinn__zimage_free(&z);
    return impinn__sink_close(&s, err);
}

/* APNG: after IHDR an acTL (frame count, plays: 0 = forever); frame 0 is an fcTL and the IDAT
   (the image non-APNG viewers show), frame k > 0 an fcTL and an fdAT (a sequence number, then
   the zlib stream). fcTL and fdAT share one sequence 0, 1, 2, ... An fcTL says: sequence,
   width, height, x and y offsets 0, delay delay_ms / 1000 s, dispose and blend op 0 (each
   frame replaces the whole canvas). The frames come from frame(user, k), in order. */
static impinn_result impinn__apng_write(const char *path, int w, int h, int frames, int delay_ms,
                                        const unsigned char *(*frame)(void *user, int k),
                                        void *user, impinn_error *err)
{
    unsigned char b[26];
    uint32_t seq = 0;
    impinn__sink s;
    impinn__zimage z; /* its scratch serves every frame */
    impinn_result r;
    int k;
    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) return r;
    memset(&z, 0, sizeof z);
    impinn__png_head(&s, w, h);
    impinn__be32(b, (uint32_t)frames);
    impinn__be32(b + 4, 0);
    impinn__png_chunk_begin(&s, "acTL", 8);
    impinn__sink_put(&s, b, 8);
    impinn__png_chunk_end(&s);
    for (k = 0; k < frames && !s.failed; ++k) {
        impinn__be32(b, seq++);
        impinn__be32(b + 4, (uint32_t)w);
        impinn__be32(b + 8, (uint32_t)h);
        impinn__be32(b + 12, 0);
        impinn__be32(b + 16, 0);
        b[20] = (unsigned char)(delay_ms >> 8);
        b[21] = (unsigned char)(delay_ms & 255);
        b[22] = 1000 >> 8;
        b[23] = 1000 & 255;
        b[24] = b[25] = 0;
        impinn__png_chunk_begin(&s, "fcTL", 26);
        impinn__sink_put(&s, b, 26);
        impinn__png_chunk_end(&s);
        {
            const unsigned char *rgb = frame(user, k);
            impinn__zimage_make(&z, rgb, w, h);
            if (k == 0) {
                impinn__png_chunk_begin(&s, "IDAT", impinn__zimage_len(&z, w, h));
            } else {
                impinn__png_chunk_begin(&s, "fdAT", 4 + impinn__zimage_len(&z, w, h));
                impinn__be32(b, seq++);
                impinn__sink_put(&s, b, 4);
            }
            impinn__zimage_put(&s, &z, rgb, w, h);
        }
        impinn__png_chunk_end(&s);
    }
    impinn__zimage_free(&z);
    impinn__png_end(&s);
    return impinn__sink_close(&s, err);
}

static impinn_result impinn__apng_check(const char *path, int w, int h, int frames,
                                        const void *data, int delay_ms, impinn_error *err)
{
    impinn_result r = impinn__png_check(path, w, h, data, 4, err);
    if (r != IMPINN_OK) return r;
    if (frames < 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d frames (need >= 1)", path, frames);
    if (delay_ms < 0 || delay_ms > 65535)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: frame delay %d ms (need 0..65535)",
                            path, delay_ms);
    return IMPINN_OK;
}

typedef struct impinn__rgb_frames {
    const unsigned char *rgb;
    size_t bytes; /* of one frame */
} impinn__rgb_frames;

static const unsigned char *impinn__rgb_frame(void *user, int k)
{
    const impinn__rgb_frames *f = (const impinn__rgb_frames *)user;
    return f->rgb + (size_t)k * f->bytes;
}

IMPINN_DEF impinn_result impinn_apng_write_rgb(const char *path, int width, int height,
                                               int frames, const unsigned char *rgb,
                                               int delay_ms, impinn_error *err)
{
    impinn__rgb_frames f;
    impinn_result r = impinn__apng_check(path, width, height, frames, rgb, delay_ms, err);
    if (r != IMPINN_OK) return r;
    f.rgb = rgb;
    f.bytes = 3 * (size_t)width * (size_t)height;
    return impinn__apng_write(path, width, height, frames, delay_ms, impinn__rgb_frame, &f, err);
}

IMPINN_DEF impinn_result impinn_png_write_rgb(const char *path, int width, int height,
                                              const unsigned char *rgb, impinn_error *err)
{
    return impinn__png_write(path, width, height, rgb, IMPINN__NO_BUDGET, err);
}

/* ---- Colour map */

/* matplotlib's viridis (van der Walt and Smith, CC0), entries 0, 5, 10, ..., 255 of its 256,
   rounded to 8 bits. Linear interpolation stays within 0.92/255 of the full table. */
static const unsigned char impinn__viridis[52][3] = {
    {68, 1, 84},    {70, 8, 92},    {71, 16, 99},   {72, 23, 105},  {72, 29, 111},
    {72, 36, 117},  {71, 42, 122},  {70, 48, 126},  {69, 55, 129},  {67, 61, 132},
    {65, 66, 135},  {63, 72, 137},  {61, 78, 138},  {58, 83, 139},  {56, 89, 140},
    {53, 94, 141},  {51, 99, 141},  {49, 104, 142}, {46, 109, 142}, {44, 113, 142},
    {42, 118, 142}, {41, 123, 142}, {39, 128, 142}, {37, 132, 142}, {35, 137, 142},
    {33, 142, 141}, {32, 146, 140}, {31, 151, 139}, {30, 156, 137}, {31, 161, 136},
    {33, 165, 133}, {36, 170, 131}, {40, 174, 128}, {46, 179, 124}, {53, 183, 121},
    {61, 188, 116}, {70, 192, 111}, {80, 196, 106}, {90, 200, 100}, {101, 203, 94},
    {112, 207, 87}, {124, 210, 80}, {137, 213, 72}, {149, 216, 64}, {162, 218, 55},
    {176, 221, 47}, {189, 223, 38}, {202, 225, 31}, {216, 226, 25}, {229, 228, 25},
    {241, 229, 29}, {253, 231, 37}};

IMPINN_DEF void impinn_colormap(double t, unsigned char rgb[3])
{
    double x, f;
    int i, c;
    if (!impinn__finite(t)) {
        if (!(t > 0) && !(t < 0)) { /* NaN */
            rgb[0] = 255;
            rgb[1] = 0;
            rgb[2] = 255;
            return;
        }
        t = t > 0 ? 1.0 : 0.0;
    }
    if (t < 0.0) t = 0.0;
    if (t > 1.0) t = 1.0;
    x = t * 51.0; /* 51 intervals between the 52 control points */
    i = (int)x;
    if (i > 50) i = 50;
    f = x - i;
    for (c = 0; c < 3; ++c) {
        double a = impinn__viridis[i][c], b = impinn__viridis[i + 1][c];
        rgb[c] = (unsigned char)(a + (b - a) * f + 0.5);
    }
}

IMPINN_DEF size_t impinn_field_range(const double *f, size_t n, double *lo, double *hi)
{
    double a = 0.0, b = 0.0;
    size_t i, count = 0;
    for (i = 0; i < n; ++i) {
        double x = f[i];
        if (!impinn__finite(x)) continue;
        if (count++ == 0) {
            a = b = x;
        } else {
            if (x < a) a = x;
            if (x > b) b = x;
        }
    }
    if (lo) *lo = a;
    if (hi) *hi = b;
    return count;
}

/* ---- A 5x7 bitmap font for labels: glyph k of impinn__font_chars is 7 rows of 5 bits, top row
   in bits 34..30, leftmost pixel the highest bit of its row. */
static const char impinn__font_chars[] =
    " 0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ+-.,:=()[]/_%'!?<>*^|abcdefghijklmnopqrstuvwxyz";
static const uint64_t impinn__font_bits[84] = {
    0x000000000ULL, 0x3A33AE62EULL, 0x11842108EULL, 0x3A211111FULL, 0x7C441062EULL,
    0x08CA97C42ULL, 0x7E1E0862EULL, 0x1910F462EULL, 0x7C2222108ULL, 0x3A317462EULL,
    0x3A317844CULL, 0x3A31FC631ULL, 0x7A31F463EULL, 0x3A308422EULL, 0x72518C65CULL,
    0x7E10F421FULL, 0x7E10F4210ULL, 0x3A30BC62FULL, 0x4631FC631ULL, 0x38842108EULL,
    0x1C4210A4CULL, 0x4654C5251ULL, 0x42108421FULL, 0x4775AC631ULL, 0x4639ACE31ULL,
    0x3A318C62EULL, 0x7A31F4210ULL, 0x3A318D64DULL, 0x7A31F5251ULL, 0x3E107043EULL,
    0x7C8421084ULL, 0x46318C62EULL, 0x46318C544ULL, 0x4631AD6AAULL, 0x462A22A31ULL,
    0x462A21084ULL, 0x7C222221FULL, 0x0084F9080ULL, 0x0000F8000ULL, 0x00000018CULL,
    0x000003088ULL, 0x018C03180ULL, 0x001F07C00ULL, 0x088842082ULL, 0x208210888ULL,
    0x39084210EULL, 0x38421084EULL, 0x002222200ULL, 0x00000001FULL, 0x632222263ULL,
    0x108800000ULL, 0x108421004ULL, 0x3A2111004ULL, 0x088882082ULL, 0x208208888ULL,
    0x009575480ULL, 0x115100000ULL, 0x108421084ULL,
    /* a-z: x-height 5 rows; g, j, p, q, y sit one row higher to fit their descenders */
    0x000E0BE2FULL, 0x4216CC63EULL, 0x000E8422EULL, 0x042D9C62FULL, 0x000E8FE0EULL,
    0x1928E2108ULL, 0x01F18BC2EULL, 0x4216CC631ULL, 0x100C2108EULL, 0x080610A4CULL,
    0x4212A6292ULL, 0x30842108EULL, 0x001AAD631ULL, 0x0016CC631ULL, 0x000E8C62EULL,
    0x03D18FA10ULL, 0x01F18BC21ULL, 0x0016CC210ULL, 0x000E8383EULL, 0x211C42126ULL,
    0x00118C66DULL, 0x00118C544ULL, 0x00118D6AAULL, 0x001151151ULL, 0x02318BC2EULL,
    0x001F1111FULL};

static uint64_t impinn__glyph(char ch)
{
    const char *p = ch ? strchr(impinn__font_chars, ch) : NULL;
    if (!p) p = strchr(impinn__font_chars, '?');
    return impinn__font_bits[p - impinn__font_chars];
}

/* Glyphs advance 6 pixels (5 and a gap) times the scale. */
static int impinn__text_width(const char *s, int scale)
{
    int n = (int)strlen(s);
    return n > 0 ? (6 * n - 1) * scale : 0;
}

/* Draw s with its top-left corner at (x, y) into a W x H RGB image, clipped to it. */
static void impinn__draw_text(unsigned char *img, int W, int H, int x, int y, int scale,
                              const char *s, const unsigned char color[3])
{
    for (; *s; ++s, x += 6 * scale) {
        uint64_t g = impinn__glyph(*s);
        int r, c, dy, dx;
        for (r = 0; r < 7; ++r)
            for (c = 0; c < 5; ++c) {
                if (!((g >> (34 - 5 * r - c)) & 1u)) continue;
                for (dy = 0; dy < scale; ++dy)
                    for (dx = 0; dx < scale; ++dx) {
                        int px = x + c * scale + dx, py = y + r * scale + dy;
                        unsigned char *p;
                        if (px < 0 || py < 0 || px >= W || py >= H) continue;
                        p = img + 3 * ((size_t)py * W + px);
                        p[0] = color[0];
                        p[1] = color[1];
                        p[2] = color[2];
                    }
            }
    }
}

/* ---- Heat maps */

/* Where the parts of a heat map lie (pixels, origin top-left). */
typedef struct impinn__heat_layout {
    int sx, sy;         /* pixel repetition along u and v */
    int map_x, map_y;   /* top-left pixel of the field */
    int map_w, map_h;   /* nx sx, ny sy */
    int bar_x, bar_w;   /* colour bar: columns bar_x .. bar_x + bar_w - 1, the map's rows */
    int label_x;        /* left edge of the bar labels */
    int title_y;        /* top of the title line */
    int font;           /* font scale */
    int width, height;  /* the whole picture */
} impinn__heat_layout;

#define IMPINN__HEAT_MIN_SIDE 256
#define IMPINN__HEAT_MAX_SIDE 16384

/* Returns 0 when the picture would be larger than IMPINN__HEAT_MAX_SIDE on a side. */
IMPINN__PRIVATE int impinn__heat_layout_make(int nx, int ny, int has_title,
                                             impinn__heat_layout *L)
{
    const int margin = 10, label_chars = 10; /* "-1.234e-05" is the longest %.4g label */
    L->font = 2;
    L->sx = nx < IMPINN__HEAT_MIN_SIDE ? (IMPINN__HEAT_MIN_SIDE + nx - 1) / nx : 1;
    L->sy = ny < IMPINN__HEAT_MIN_SIDE ? (IMPINN__HEAT_MIN_SIDE + ny - 1) / ny : 1;
    if (nx > IMPINN__HEAT_MAX_SIDE || ny > IMPINN__HEAT_MAX_SIDE) return 0;
    L->map_w = nx * L->sx;
    L->map_h = ny * L->sy;
    L->title_y = margin;
    L->map_x = margin;
    /* Room above the map for the title and for half of the top bar label. */
    L->map_y = margin + (has_title ? 7 * L->font + margin : 0) + 4 * L->font;
    L->bar_x = L->map_x + L->map_w + 16;
    L->bar_w = 20;
    L->label_x = L->bar_x + L->bar_w + 6;
    L->width = L->label_x + label_chars * 6 * L->font + margin;
    L->height = L->map_y + L->map_h + 4 * L->font + margin;
    return 1;
}

/* Position of value x in [lo, hi] as a colormap parameter; halving first keeps hi - lo finite
   for any finite lo, hi. A degenerate range gives the middle colour; NaN stays NaN. */
static double impinn__heat_t(double x, double lo, double hi)
{
    double span = 0.5 * hi - 0.5 * lo;
    if (!(span > 0.0)) return impinn__finite(x) ? 0.5 : x;
    return (0.5 * x - 0.5 * lo) / span;
}

static void impinn__fill_rect(unsigned char *img, int W, int x0, int y0, int w, int h,
                              const unsigned char c[3])
{
    int x, y;
    for (y = y0; y < y0 + h; ++y)
        for (x = x0; x < x0 + w; ++x) {
            unsigned char *p = img + 3 * ((size_t)y * W + x);
            p[0] = c[0];
            p[1] = c[1];
            p[2] = c[2];
        }
}

/* A one-pixel frame just outside the rectangle (x0, y0, w, h). */
static void impinn__frame_rect(unsigned char *img, int W, int x0, int y0, int w, int h,
                               const unsigned char c[3])
{
    impinn__fill_rect(img, W, x0 - 1, y0 - 1, w + 2, 1, c);
    impinn__fill_rect(img, W, x0 - 1, y0 + h, w + 2, 1, c);
    impinn__fill_rect(img, W, x0 - 1, y0, 1, h, c);
    impinn__fill_rect(img, W, x0 + w, y0, 1, h, c);
}

/* Arguments of the heat-map writers; fills the layout. */
static impinn_result impinn__heat_check(const char *path, const void *field, int nx, int ny,
                                        double lo, double hi, int has_title,
                                        impinn__heat_layout *L, impinn_error *err)
{
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_heatmap_write: path is NULL");
    if (!field) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: field is NULL", path);
    if (nx < 1 || ny < 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: grid %d x %d (need >= 1)", path, nx,
                            ny);
    if (!impinn__finite(lo) || !impinn__finite(hi) || lo > hi)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "%s: colour range [%g, %g] (need finite lo <= hi)", path, lo, hi);
    if (!impinn__heat_layout_make(nx, ny, has_title, L))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: grid %d x %d is larger than %d", path,
                            nx, ny, IMPINN__HEAT_MAX_SIDE);
    return IMPINN_OK;
}

/* The picture of a field on [lo, hi] into img (L->width x L->height RGB); cells: 3 nx bytes
   of scratch. */
static void impinn__heat_draw(unsigned char *img, unsigned char *cells,
                              const impinn__heat_layout *L, const double *field, int nx, int ny,
                              double lo, double hi, const char *title)
{
    static const unsigned char ink[3] = {32, 32, 32};
    const int W = L->width, H = L->height;
    int i, j, k;
    memset(img, 255, (size_t)W * (size_t)H * 3);
    /* The field: picture row y shows v-row j = ny - 1 - y / sy (v upwards). */
    for (j = 0; j < ny; ++j) {
        int y0 = L->map_y + (ny - 1 - j) * L->sy;
        for (i = 0; i < nx; ++i)
            impinn_colormap(impinn__heat_t(field[(size_t)j * nx + i], lo, hi), cells + 3 * i);
        for (k = 0; k < L->sy; ++k) {
            unsigned char *p = img + 3 * ((size_t)(y0 + k) * W + L->map_x);
            for (i = 0; i < L->map_w; ++i) memcpy(p + 3 * i, cells + 3 * (i / L->sx), 3);
        }
    }
    /* The bar: t = 1 on the top row, 0 on the bottom row. */
    for (k = 0; k < L->map_h; ++k) {
        unsigned char c[3];
        impinn_colormap(L->map_h > 1 ? 1.0 - (double)k / (L->map_h - 1) : 0.5, c);
        impinn__fill_rect(img, W, L->bar_x, L->map_y + k, L->bar_w, 1, c);
    }
    impinn__frame_rect(img, W, L->map_x, L->map_y, L->map_w, L->map_h, ink);
    impinn__frame_rect(img, W, L->bar_x, L->map_y, L->bar_w, L->map_h, ink);
    /* Labels hi, middle, lo centred on the bar's top, middle and bottom rows (no tick marks:
       beside a number they read as a minus sign). */
    for (k = 0; k < 3; ++k) {
        char label[32];
        double v = k == 0 ? hi : k == 1 ? 0.5 * lo + 0.5 * hi : lo;
        int row = L->map_y + (k == 0 ? 0 : k == 1 ? (L->map_h - 1) / 2 : L->map_h - 1);
        snprintf(label, sizeof label, "%.4g", v);
        impinn__c_point(label, sizeof label, impinn__locale_point());
        impinn__draw_text(img, W, H, L->label_x, row - (7 * L->font) / 2, L->font, label, ink);
    }
    if (title) {
        /* Shrink the font when the title is too wide; what still does not fit is clipped. */
        int font = impinn__text_width(title, L->font) <= W - 2 * L->map_x ? L->font : 1;
        impinn__draw_text(img, W, H, L->map_x, L->title_y, font, title, ink);
    }
}

IMPINN_DEF impinn_result impinn_heatmap_write(const char *path, const double *field, int nx,
                                              int ny, double lo, double hi, const char *title,
                                              impinn_error *err)
{
    impinn__heat_layout L;
    unsigned char *img, *cells;
    impinn_result r = impinn__heat_check(path, field, nx, ny, lo, hi, title != NULL, &L, err);
    if (r != IMPINN_OK) return r;
    if (lo == hi) impinn_field_range(field, (size_t)nx * (size_t)ny, &lo, &hi);
    img = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)L.width * (size_t)L.height * 3));
    cells = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)nx * 3));
    if (!img || !cells) {
        IMPINN_FREE(img);
        IMPINN_FREE(cells);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: no memory for a %d x %d picture", path,
                            L.width, L.height);
    }
    impinn__heat_draw(img, cells, &L, field, nx, ny, lo, hi, title);
    r = impinn_png_write_rgb(path, L.width, L.height, img, err);
    IMPINN_FREE(img);
    IMPINN_FREE(cells);
    return r;
}

/* The frames of a heat-map movie, drawn one at a time into one picture. */
typedef struct impinn__heat_movie {
    const impinn__heat_layout *L;
    const double *const *fields;
    const char *const *titles;
    int nx, ny;
    double lo, hi;
    unsigned char *img, *cells;
} impinn__heat_movie;

static const unsigned char *impinn__heat_movie_frame(void *user, int k)
{
    const impinn__heat_movie *m = (const impinn__heat_movie *)user;
    impinn__heat_draw(m->img, m->cells, m->L, m->fields[k], m->nx, m->ny, m->lo, m->hi,
                      m->titles ? m->titles[k] : NULL);
    return m->img;
}

IMPINN_DEF impinn_result impinn_heatmap_movie_write(const char *path, const double *const *fields,
                                                    int frames, int nx, int ny, double lo,
                                                    double hi, const char *const *titles,
                                                    int delay_ms, impinn_error *err)
{
    impinn__heat_layout L;
    impinn__heat_movie m;
    impinn_result r;
    int k, has_title = 0;
    for (k = 0; titles && k < frames; ++k) has_title |= titles[k] != NULL;
    if ((r = impinn__heat_check(path, fields, nx, ny, lo, hi, has_title, &L, err)) != IMPINN_OK)
        return r;
    for (k = 0; k < frames; ++k)
        if (!fields[k])
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: field of frame %d is NULL", path,
                                k);
    if ((r = impinn__apng_check(path, L.width, L.height, frames, fields, delay_ms, err)))
        return r;
    if (lo == hi) { /* the range over every frame */
        int any = 0;
        for (k = 0; k < frames; ++k) {
            double a, b;
            if (!impinn_field_range(fields[k], (size_t)nx * (size_t)ny, &a, &b)) continue;
            lo = any && lo < a ? lo : a;
            hi = any && hi > b ? hi : b;
            any = 1;
        }
    }
    m.L = &L;
    m.fields = fields;
    m.titles = titles;
    m.nx = nx;
    m.ny = ny;
    m.lo = lo;
    m.hi = hi;
    m.img = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)L.width * (size_t)L.height * 3));
    m.cells = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)nx * 3));
    if (!m.img || !m.cells)
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "%s: no memory for a %d x %d picture", path,
                         L.width, L.height);
    else
        r = impinn__apng_write(path, L.width, L.height, frames, delay_ms,
                               impinn__heat_movie_frame, &m, err);
    IMPINN_FREE(m.img);
    IMPINN_FREE(m.cells);
    return r;
}

/* ---- SVG plots */

IMPINN_DEF void impinn_plot_init(impinn_plot *plot, const char *title, const char *xlabel,
                                 const char *ylabel)
{
    memset(plot, 0, sizeof *plot);
    plot->width = 640;
    plot->height = 400;
    plot->title = title;
    plot->xlabel = xlabel;
    plot->ylabel = ylabel;
}

IMPINN_DEF int impinn_plot_add(impinn_plot *plot, const char *name, int n, const double *x,
                               const double *y)
{
    impinn_plot_series *s;
    if (!plot || n < 0 || plot->n_series < 0 || plot->n_series >= IMPINN_PLOT_MAX_SERIES)
        return -1;
    s = &plot->series[plot->n_series];
    memset(s, 0, sizeof *s);
    s->name = name;
    s->n = n;
    s->x = x;
    s->y = y;
    return plot->n_series++;
}

/* tab10 (matplotlib's default cycle), then black and six lighter tab20 shades. */
static const char *const impinn__palette[IMPINN_PLOT_MAX_SERIES] = {
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#000000", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5"};

/* One plot axis: the data range in plotting coordinates (log10 of the value on a log axis) and
   the pixel interval it maps to. */
typedef struct impinn__axis {
    int log;
    double a, b;     /* plotting-coordinate range, a < b */
    double p0, p1;   /* pixels of a and b */
} impinn__axis;

static double impinn__axis_px(const impinn__axis *ax, double c)
{
    return ax->p0 + (c - ax->a) / (ax->b - ax->a) * (ax->p1 - ax->p0);
}

/* Plotting coordinate of a value, or 0 with *ok = 0 when the point must be skipped. */
static double impinn__axis_coord(int log_axis, double v, int *ok)
{
    if (!impinn__finite(v) || (log_axis && !(v > 0.0))) {
        *ok = 0;
        return 0.0;
    }
    return log_axis ? log10(v) : v;
}

static void impinn__xml_text(impinn__sink *s, const char *t)
{
    for (; t && *t; ++t) {
        unsigned char ch = (unsigned char)*t;
        if (ch == '&') impinn__sink_printf(s, "&amp;");
        else if (ch == '<') impinn__sink_printf(s, "&lt;");
        else if (ch == '>') impinn__sink_printf(s, "&gt;");
        else if (ch == '"') impinn__sink_printf(s, "&quot;");
        else if (ch == '\'') impinn__sink_printf(s, "&apos;");
        else if (ch < 0x20) impinn__sink_printf(s, "?"); /* XML 1.0 forbids control characters */
        else impinn__sink_put(s, &ch, 1);
    }
}

/* A linear tick label: fixed point with as many decimals as the tick step needs, or
   exponential with as many digits as tell the ticks apart when values are huge or tiny. */
static void impinn__tick_label(char *buf, size_t cap, double v, double step, double vmax)
{
    int dec = (int)ceil(-log10(step) - 1e-9);
    if (fabs(v) < 0.5 * step) v = 0.0; /* no "-0" or 1e-17 at zero */
    if (vmax >= 1e6 || vmax < 1e-4) {
        int digits = (int)floor(log10(vmax) + 1e-9) - (int)floor(log10(step) + 1e-9);
        if (digits < 0) digits = 0;
        if (digits > 15) digits = 15;
        if (v == 0.0) snprintf(buf, cap, "0");
        else snprintf(buf, cap, "%.*e", digits, v);
    } else {
        snprintf(buf, cap, "%.*f", dec > 0 ? (dec < 15 ? dec : 15) : 0, v);
    }
    impinn__c_point(buf, cap, impinn__locale_point());
}

/* 1, 2 or 5 times a power of ten, near span / target. */
static double impinn__nice_step(double span, double target)
{
    double raw = span / target, mag = pow(10.0, floor(log10(raw))), norm = raw / mag;
    return (norm < 1.5 ? 1.0 : norm < 3.5 ? 2.0 : norm < 7.5 ? 5.0 : 10.0) * mag;
}

#define IMPINN__MAX_TICKS 64

typedef struct impinn__ticks {
    int n;
    double at[IMPINN__MAX_TICKS];    /* plotting coordinates */
    int decade[IMPINN__MAX_TICKS];   /* 1: label as 10^e */
    int exponent[IMPINN__MAX_TICKS];
    char label[IMPINN__MAX_TICKS][32];
    int n_minor;
    double minor[IMPINN__MAX_TICKS];
} impinn__ticks;

static void impinn__linear_ticks(impinn__ticks *t, double a, double b, int log_axis)
{
    /* On a log axis with less than a decade these are ticks in the value 10^c, placed at c. */
    double lo = log_axis ? pow(10.0, a) : a, hi = log_axis ? pow(10.0, b) : b;
    double step = impinn__nice_step(hi - lo, 5.0), vmax = fmax(fabs(lo), fabs(hi));
    double k0 = ceil(lo / step - 1e-9), k1 = floor(hi / step + 1e-9), k;
    t->n = 0;
    for (k = k0; k <= k1 && t->n < IMPINN__MAX_TICKS; k += 1.0) {
        double v = k * step;
        if (log_axis && !(v > 0.0)) continue;
        t->at[t->n] = log_axis ? log10(v) : v;
        t->decade[t->n] = 0;
        impinn__tick_label(t->label[t->n], sizeof t->label[0], v, step, vmax);
        t->n++;
    }
}

static void impinn__make_ticks(impinn__ticks *t, const impinn__axis *ax)
{
    double e0 = ceil(ax->a - 1e-9), e1 = floor(ax->b + 1e-9), e;
    t->n = t->n_minor = 0;
    if (!ax->log || e1 - e0 < 1.0) {
        impinn__linear_ticks(t, ax->a, ax->b, ax->log);
        return;
    }
    {
        /* At most ~8 labelled decades; unlabelled 2..9 x 10^k between them when each is. */
        double every = ceil((e1 - e0 + 1.0) / 8.0);
        for (e = e0; e <= e1 && t->n < IMPINN__MAX_TICKS; e += every) {
            t->at[t->n] = e;
            t->decade[t->n] = 1;
            t->exponent[t->n] = (int)e;
            t->label[t->n][0] = '\0';
            t->n++;
        }
        if (every == 1.0 && ax->b - ax->a <= 7.0) {
            for (e = floor(ax->a); e <= ax->b; e += 1.0) {
                int m;
                for (m = 2; m <= 9 && t->n_minor < IMPINN__MAX_TICKS; ++m) {
                    double c = e + log10((double)m);
                    if (c > ax->a && c < ax->b) t->minor[t->n_minor++] = c;
                }
            }
        }
    }
}

/* Plotting-coordinate range of one axis: the given one, or the data's with 4% padding. */
static void impinn__axis_range(const impinn_plot *p, int is_y, impinn__axis *ax)
{
    double given_lo = is_y ? p->y_min : p->x_min, given_hi = is_y ? p->y_max : p->x_max;
    double lo = 0.0, hi = 0.0;
    int have = 0, s, i;
    ax->log = is_y ? p->log_y : p->log_x;
    if (given_lo != given_hi) {
        ax->a = ax->log ? log10(given_lo) : given_lo;
        ax->b = ax->log ? log10(given_hi) : given_hi;
        return;
    }
    for (s = 0; s < p->n_series; ++s) {
        const impinn_plot_series *ser = &p->series[s];
        for (i = 0; i < ser->n; ++i) {
            int ok = 1;
            double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
            double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok), c = is_y ? cy : cx;
            (void)cx;
            if (!ok) continue;
            if (!have || c < lo) lo = c;
            if (!have || c > hi) hi = c;
            have = 1;
        }
    }
    /* Data beyond +-4e307 is clipped, so that padding and b - a stay finite. */
    lo = lo > -4e307 ? (lo < 4e307 ? lo : 4e307) : -4e307;
    hi = hi > -4e307 ? (hi < 4e307 ? hi : 4e307) : -4e307;
    if (!have) {
        lo = 0.0;
        hi = 1.0;
    } else if (hi - lo <= 1e-12 * fmax(fabs(lo), fabs(hi)) || hi == lo) {
        double pad = ax->log ? 0.5 : (lo != 0.0 ? 0.1 * fabs(lo) : 1.0);
        lo -= pad;
        hi += pad;
    } else {
        double pad = 0.04 * (hi - lo);
        lo -= pad;
        hi += pad;
    }
    ax->a = lo;
    ax->b = hi;
}

static impinn_result impinn__plot_check(const char *path, const impinn_plot *p,
                                        impinn_error *err)
{
    int s, k;
    if (p->n_series < 0 || p->n_series > IMPINN_PLOT_MAX_SERIES)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d series (0..%d allowed)", path,
                            p->n_series, IMPINN_PLOT_MAX_SERIES);
    for (s = 0; s < p->n_series; ++s) {
        const impinn_plot_series *ser = &p->series[s];
        if (ser->n < 0 || (ser->n > 0 && !ser->y))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: series %d has n = %d and y = %s",
                                path, s, ser->n, ser->y ? "data" : "NULL");
    }
    if (p->width < 160 || p->width > 16384 || p->height < 160 || p->height > 16384)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "%s: plot size %d x %d (need 160..16384 each; impinn_plot_init sets "
                            "640 x 400)", path, p->width, p->height);
    if (p->legend < -1 || p->legend > 3)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: legend = %d (-1..3)", path,
                            p->legend);
    for (k = 0; k < 2; ++k) {
        double lo = k ? p->y_min : p->x_min, hi = k ? p->y_max : p->x_max;
        int lg = k ? p->log_y : p->log_x;
        if (lo == hi) continue;
        if (!impinn__finite(lo) || !impinn__finite(hi) || lo > hi || (lg && !(lo > 0.0)))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %c range [%g, %g] is invalid%s",
                                path, k ? 'y' : 'x', lo, hi, lg ? " for a log axis" : "");
    }
    return IMPINN_OK;
}

/* A tick label as SVG text content: "10" with a superscript exponent for decades. */
static void impinn__svg_tick_text(impinn__sink *s, const impinn__ticks *t, int k)
{
    if (t->decade[k])
        impinn__sink_printf(s, "10<tspan dy=\"-5\" font-size=\"9\">%d</tspan>", t->exponent[k]);
    else
        impinn__xml_text(s, t->label[k]);
}

/* Approximate width of a label in pixels at 12 px sans-serif (digits are ~0.55 em). */
static double impinn__tick_text_px(const impinn__ticks *t, int k)
{
    if (t->decade[k]) {
        char e[16];
        snprintf(e, sizeof e, "%d", t->exponent[k]);
        return 14.0 + 5.0 * (double)strlen(e);
    }
    return 7.0 * (double)strlen(t->label[k]);
}

/* Where everything of an SVG plot goes, in SVG pixels (y grows downwards). */
typedef struct impinn__svg_layout {
    double width, height;             /* the picture */
    double left, right, top, bottom;  /* the plot area's edges */
    double tick_major, tick_minor;    /* tick lengths, outside the area */
    double xtick_dy, ytick_dx, ytick_dy; /* tick label offsets from their tick */
    double title_y, xlabel_y, ylabel_x; /* baselines of the title and x label, x of the y label */
    double marker_r;                  /* marker radius */
    double legend_row, legend_char;   /* legend: height of a row, width of a character */
    double legend_pad;                /* legend: its distance from the area's corner */
} impinn__svg_layout;

/* The layout for a plot whose y tick labels are at most `widest` pixels wide. */
static void impinn__svg_layout_make(const impinn_plot *p, double widest, impinn__svg_layout *L)
{
    L->width = p->width;
    L->height = p->height;
    L->left = 16.0 + widest + (p->ylabel ? 22.0 : 0.0);
    L->right = L->width - 16.0;
    L->top = p->title ? 36.0 : 14.0;
    L->bottom = L->height - (p->xlabel ? 50.0 : 30.0);
    L->tick_major = 5.0;
    L->tick_minor = 3.0;
    L->xtick_dy = 19.0;
    L->ytick_dx = 8.0;
    L->ytick_dy = 4.0;
    L->title_y = 22.0;
    L->xlabel_y = L->height - 10.0;
    L->ylabel_x = 16.0;
    L->marker_r = 2.5;
    L->legend_row = 18.0;
    L->legend_char = 7.0;
    L->legend_pad = 8.0;
}

static void impinn__svg_line(impinn__sink *s, double x1, double y1, double x2, double y2)
{
    impinn__sink_printf(s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n", x1, y1,
                        x2, y2);
}

/* The SVG header, background, clip path, grid lines and ticks. */
static void impinn__svg_frame(impinn__sink *s, const impinn__svg_layout *L,
                              const impinn__axis *ax, const impinn__axis *ay,
                              const impinn__ticks *tx, const impinn__ticks *ty)
{
    int k;
    impinn__sink_printf(s,
                        "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"%g\" "
                        "height=\"%g\" viewBox=\"0 0 %g %g\"\n     font-family=\"Helvetica, "
                        "Arial, sans-serif\" font-size=\"12\">\n",
                        L->width, L->height, L->width, L->height);
    impinn__sink_printf(s, "<rect width=\"%g\" height=\"%g\" fill=\"white\"/>\n", L->width,
                        L->height);
    impinn__sink_printf(s,
                        "<defs><clipPath id=\"impinn-plot-area\"><rect x=\"%.2f\" y=\"%.2f\" "
                        "width=\"%.2f\" height=\"%.2f\"/></clipPath></defs>\n",
                        L->left, L->top, L->right - L->left, L->bottom - L->top);
    impinn__sink_printf(s, "<g stroke=\"#e6e6e6\" stroke-width=\"1\">\n");
    for (k = 0; k < tx->n; ++k) {
        double x = impinn__axis_px(ax, tx->at[k]);
        impinn__svg_line(s, x, L->top, x, L->bottom);
    }
    for (k = 0; k < ty->n; ++k) {
        double y = impinn__axis_px(ay, ty->at[k]);
        impinn__svg_line(s, L->left, y, L->right, y);
    }
    impinn__sink_printf(s, "</g>\n<g stroke=\"black\" stroke-width=\"1\">\n");
    for (k = 0; k < tx->n + tx->n_minor; ++k) {
        int major = k < tx->n;
        double x = impinn__axis_px(ax, major ? tx->at[k] : tx->minor[k - tx->n]);
        impinn__svg_line(s, x, L->bottom, x, L->bottom + (major ? L->tick_major : L->tick_minor));
    }
    for (k = 0; k < ty->n + ty->n_minor; ++k) {
        int major = k < ty->n;
        double y = impinn__axis_px(ay, major ? ty->at[k] : ty->minor[k - ty->n]);
        impinn__svg_line(s, L->left - (major ? L->tick_major : L->tick_minor), y, L->left, y);
    }
    impinn__sink_printf(s, "</g>\n");
}

/* Tick labels, title and axis labels. */
static void impinn__svg_labels(impinn__sink *s, const impinn_plot *p, const impinn__svg_layout *L,
                               const impinn__axis *ax, const impinn__axis *ay,
                               const impinn__ticks *tx, const impinn__ticks *ty)
{
    int k;
    impinn__sink_printf(s, "<g fill=\"black\">\n");
    for (k = 0; k < tx->n; ++k) {
        impinn__sink_printf(s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">",
                            impinn__axis_px(ax, tx->at[k]), L->bottom + L->xtick_dy);
        impinn__svg_tick_text(s, tx, k);
        impinn__sink_printf(s, "</text>\n");
    }
    for (k = 0; k < ty->n; ++k) {
        impinn__sink_printf(s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"end\">",
                            L->left - L->ytick_dx, impinn__axis_px(ay, ty->at[k]) + L->ytick_dy);
        impinn__svg_tick_text(s, ty, k);
        impinn__sink_printf(s, "</text>\n");
    }
    if (p->title) {
        impinn__sink_printf(s,
                            "<text x=\"%.2f\" y=\"%g\" text-anchor=\"middle\" font-size=\"15\">",
                            0.5 * (L->left + L->right), L->title_y);
        impinn__xml_text(s, p->title);
        impinn__sink_printf(s, "</text>\n");
    }
    if (p->xlabel) {
        impinn__sink_printf(s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">",
                            0.5 * (L->left + L->right), L->xlabel_y);
        impinn__xml_text(s, p->xlabel);
        impinn__sink_printf(s, "</text>\n");
    }
    if (p->ylabel) {
        double cy = 0.5 * (L->top + L->bottom);
        impinn__sink_printf(s,
                            "<text x=\"%g\" y=\"%.2f\" text-anchor=\"middle\" "
                            "transform=\"rotate(-90 %g %.2f)\">",
                            L->ylabel_x, cy, L->ylabel_x, cy);
        impinn__xml_text(s, p->ylabel);
        impinn__sink_printf(s, "</text>\n");
    }
    impinn__sink_printf(s, "</g>\n");
}

/* Series k: its line (a path that restarts (M) after every skipped point; a run of one point
   is a zero-length segment that round caps draw as a dot) and its markers. */
static void impinn__svg_series(impinn__sink *s, const impinn_plot *p, int k,
                               const impinn__svg_layout *L, const impinn__axis *ax,
                               const impinn__axis *ay)
{
    const impinn_plot_series *ser = &p->series[k];
    const char *color = ser->color ? ser->color : impinn__palette[k];
    int i, drawable = 0, run = 0, on_line = 0;
    for (i = 0; i < ser->n; ++i) {
        int ok = 1;
        impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
        impinn__axis_coord(p->log_y, ser->y[i], &ok);
        drawable += ok;
    }
    if (!drawable) return;
    if (!ser->no_line) {
        impinn__sink_printf(s, "<path stroke=\"");
        impinn__xml_text(s, color);
        impinn__sink_printf(s, "\" d=\"");
        for (i = 0; i < ser->n; ++i) {
            int ok = 1;
            double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
            double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok);
            if (!ok) {
                if (run == 1) impinn__sink_printf(s, "h0");
                run = 0;
                continue;
            }
            impinn__sink_printf(s, "%s%c%.2f %.2f", on_line >= 8 ? "\n" : "", run ? 'L' : 'M',
                                impinn__axis_px(ax, cx), impinn__axis_px(ay, cy));
            on_line = on_line >= 8 ? 1 : on_line + 1;
            run++;
        }
        if (run == 1) impinn__sink_printf(s, "h0");
        impinn__sink_printf(s, "\"/>\n");
    }
    if (ser->markers) {
        impinn__sink_printf(s, "<g stroke=\"none\" fill=\"");
        impinn__xml_text(s, color);
        impinn__sink_printf(s, "\">\n");
        for (i = 0; i < ser->n; ++i) {
            int ok = 1;
            double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
            double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok);
            if (ok)
                impinn__sink_printf(s, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%g\"/>\n",
                                    impinn__axis_px(ax, cx), impinn__axis_px(ay, cy),
                                    L->marker_r);
        }
        impinn__sink_printf(s, "</g>\n");
    }
}

/* Legend: a sample of each named series' line and marker, then its name, in the corner
   p->legend names (0 top right, 1 top left, 2 bottom left, 3 bottom right). */
static void impinn__svg_legend(impinn__sink *s, const impinn_plot *p, const impinn__svg_layout *L)
{
    int k, n_legend = 0, name_chars = 0;
    double bw, bh, bx, by, y;
    for (k = 0; k < p->n_series; ++k) {
        const char *name = p->series[k].name;
        if (name && name[0]) {
            int len = (int)strlen(name);
            n_legend++;
            if (len > name_chars) name_chars = len;
        }
    }
    if (n_legend == 0 || p->legend < 0) return;
    bw = 44.0 + L->legend_char * name_chars;
    bh = L->legend_pad + L->legend_row * n_legend;
    bx = (p->legend == 1 || p->legend == 2) ? L->left + L->legend_pad
                                            : L->right - L->legend_pad - bw;
    by = p->legend <= 1 ? L->top + L->legend_pad : L->bottom - L->legend_pad - bh;
    y = by + 13.0;
    impinn__sink_printf(s,
                        "<g><rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
                        "fill=\"white\" fill-opacity=\"0.85\" stroke=\"#999999\"/>\n",
                        bx, by, bw, bh);
    for (k = 0; k < p->n_series; ++k) {
        const impinn_plot_series *ser = &p->series[k];
        const char *color = ser->color ? ser->color : impinn__palette[k];
        if (!ser->name || !ser->name[0]) continue;
        if (!ser->no_line) {
            impinn__sink_printf(s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" "
                                   "stroke-width=\"2\" stroke=\"",
                                bx + 8.0, y - 4.0, bx + 30.0, y - 4.0);
            impinn__xml_text(s, color);
            impinn__sink_printf(s, "\"/>\n");
        }
        if (ser->markers) {
            impinn__sink_printf(s, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%g\" fill=\"",
                                bx + 19.0, y - 4.0, L->marker_r);
            impinn__xml_text(s, color);
            impinn__sink_printf(s, "\"/>\n");
        }
        impinn__sink_printf(s, "<text x=\"%.2f\" y=\"%.2f\">", bx + 36.0, y);
        impinn__xml_text(s, ser->name);
        impinn__sink_printf(s, "</text>\n");
        y += L->legend_row;
    }
    impinn__sink_printf(s, "</g>\n");
}

IMPINN_DEF impinn_result impinn_plot_write_svg(const char *path, const impinn_plot *p,
                                               impinn_error *err)
{
    impinn__sink s;
    impinn__axis ax, ay;
    impinn__ticks tx, ty;
    impinn__svg_layout L;
    impinn_result r;
    double widest = 0.0;
    int k;
    if (!path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_plot_write_svg: path is NULL");
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: plot is NULL", path);
    if ((r = impinn__plot_check(path, p, err)) != IMPINN_OK) return r;
    impinn__axis_range(p, 0, &ax);
    impinn__axis_range(p, 1, &ay);
    impinn__make_ticks(&tx, &ax);
    impinn__make_ticks(&ty, &ay);
    for (k = 0; k < ty.n; ++k) widest = fmax(widest, impinn__tick_text_px(&ty, k));
    impinn__svg_layout_make(p, widest, &L);
    ax.p0 = L.left;
    ax.p1 = L.right;
    ay.p0 = L.bottom; /* y grows downwards in SVG */
    ay.p1 = L.top;
    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) return r;
    impinn__svg_frame(&s, &L, &ax, &ay, &tx, &ty);
    impinn__svg_labels(&s, p, &L, &ax, &ay, &tx, &ty);
    impinn__sink_printf(&s, "<g clip-path=\"url(#impinn-plot-area)\" fill=\"none\" "
                            "stroke-width=\"1.5\" stroke-linejoin=\"round\" "
                            "stroke-linecap=\"round\">\n");
    for (k = 0; k < p->n_series; ++k) impinn__svg_series(&s, p, k, &L, &ax, &ay);
    impinn__sink_printf(&s, "</g>\n");
    impinn__sink_printf(&s, "<rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
                            "fill=\"none\" stroke=\"black\"/>\n",
                        L.left, L.top, L.right - L.left, L.bottom - L.top);
    impinn__svg_legend(&s, p, &L);
    impinn__sink_printf(&s, "</svg>\n");
    return impinn__sink_close(&s, err);
}

/* ---- VTK legacy polydata */

/* Shortest of %.15g and %.17g that reads back to x exactly. */
static void impinn__fmt_exact(char *buf, size_t cap, double x, char point)
{
    snprintf(buf, cap, "%.15g", x);
    impinn__c_point(buf, cap, point);
    if (impinn__strtod_c(buf, NULL, point) != x) {
        snprintf(buf, cap, "%.17g", x);
        impinn__c_point(buf, cap, point);
    }
}

IMPINN_DEF impinn_result impinn_vtk_write(const char *path, int n_vertices, const double *xyz,
                                          int n_triangles, const int *tri, int n_fields,
                                          const char *const *field_names,
                                          const double *const *fields, impinn_error *err)
{
    impinn__sink s;
    impinn_result r;
    char a[32], b[32], c[32];
    int v, t, f;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_vtk_write: path is NULL");
    if (n_vertices < 1 || !xyz)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d vertices, xyz %s (need >= 1)",
                            path, n_vertices, xyz ? "given" : "NULL");
    if (n_triangles < 0 || n_triangles > 0x7FFFFFFF / 4 || (n_triangles > 0 && !tri))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d triangles, tri %s", path,
                            n_triangles, tri ? "given" : "NULL");
    if (n_fields < 0 || (n_fields > 0 && (!field_names || !fields)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d fields without names or data",
                            path, n_fields);
    for (v = 0; v < 3 * n_vertices; ++v)
        if (!impinn__finite(xyz[v]))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "%s: vertex %d has a non-finite coordinate", path, v / 3);
    for (t = 0; t < 3 * n_triangles; ++t)
        if (tri[t] < 0 || tri[t] >= n_vertices)
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "%s: triangle %d has vertex index %d outside [0, %d)", path,
                                t / 3, tri[t], n_vertices);
    for (f = 0; f < n_fields; ++f) {
        if (!field_names[f] || !field_names[f][0] || !fields[f])
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: field %d has no name or no data",
                                path, f);
        for (v = 0; v < n_vertices; ++v)
            if (!impinn__finite(fields[f][v]))
                return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                    "%s: field '%s' is not finite at vertex %d", path,
                                    field_names[f], v);
    }

    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) return r;
    impinn__sink_printf(&s, "# vtk DataFile Version 3.0\nimpinn %s surface mesh\nASCII\n"
                            "DATASET POLYDATA\nPOINTS %d double\n",
                        IMPINN_VERSION_STRING, n_vertices);
    for (v = 0; v < n_vertices && !s.failed; ++v) {
        impinn__fmt_exact(a, sizeof a, xyz[3 * v], s.point);
        impinn__fmt_exact(b, sizeof b, xyz[3 * v + 1], s.point);
        impinn__fmt_exact(c, sizeof c, xyz[3 * v + 2], s.point);
        impinn__sink_printf(&s, "%s %s %s\n", a, b, c);
    }
    if (n_triangles > 0) {
        /* POLYGONS n size: size counts every integer, i.e. 4 per triangle ("3 i j k"). */
        impinn__sink_printf(&s, "POLYGONS %d %d\n", n_triangles, 4 * n_triangles);
        for (t = 0; t < n_triangles && !s.failed; ++t)
            impinn__sink_printf(&s, "3 %d %d %d\n", tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]);
    }
    if (n_fields > 0) impinn__sink_printf(&s, "POINT_DATA %d\n", n_vertices);
    for (f = 0; f < n_fields; ++f) {
        const char *nm;
        impinn__sink_printf(&s, "SCALARS ");
        for (nm = field_names[f]; *nm; ++nm) {
            char ch = (*nm == ' ' || *nm == '\t' || *nm == '\n' || *nm == '\r') ? '_' : *nm;
            impinn__sink_put(&s, &ch, 1);
        }
        impinn__sink_printf(&s, " double 1\nLOOKUP_TABLE default\n");
        for (v = 0; v < n_vertices && !s.failed; ++v) {
            impinn__fmt_exact(a, sizeof a, fields[f][v], s.point);
            impinn__sink_printf(&s, "%s\n", a);
        }
    }
    return impinn__sink_close(&s, err);
}

IMPINN_DEF impinn_result impinn_sfem_write_vtk(const impinn_sfem *s, const char *path,
                                               impinn_error *err)
{
    static const char *names[2] = {"U", "V"};
    const double *fields[2];
    double *xyz;
    int *tri, i, j, c = 0, n, nt;
    impinn_result r;
    if (!s || !s->U || !path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_write_vtk: NULL argument");
    n = s->n;
    nt = 2 * (n - 1) * (n - 1);
    xyz = IMPINN__CAST(double *, impinn__calloc(3 * (size_t)s->nv, sizeof(double)));
    tri = IMPINN__CAST(int *, impinn__calloc(3 * (size_t)nt, sizeof(int)));
    if (!xyz || !tri) {
        IMPINN_FREE(xyz);
        IMPINN_FREE(tri);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_write_vtk: out of memory");
    }
    for (j = 0; j < n - 1; ++j)
        for (i = 0; i < n - 1; ++i, c += 6) {
            const int a = j * n + i;
            tri[c] = a, tri[c + 1] = a + 1, tri[c + 2] = a + n + 1;
            tri[c + 3] = a, tri[c + 4] = a + n + 1, tri[c + 5] = a + n;
        }
    for (i = 0; i < s->nv; ++i) {
        xyz[3 * i] = (i % n) / (n - 1.0);
        xyz[3 * i + 1] = (i / n) / (n - 1.0);
        xyz[3 * i + 2] = s->z[i];
    }
    fields[0] = s->U;
    fields[1] = s->V;
    r = impinn_vtk_write(path, s->nv, xyz, nt, tri, 2, names, fields, err);
    IMPINN_FREE(xyz);
    IMPINN_FREE(tri);
    return r;
}

#ifdef __cplusplus
}
#endif

#endif /* IMPINN_IMPLEMENTATION_DONE */
#endif /* IMPINN_IMPLEMENTATION */

/*
   VERSION HISTORY
     0.17.0 (2026-12-18) neumann_relax_from (new, 0 by default; checkpoint v12, v11 files load
           with 0): the Neumann relaxation starts in the first window that starts at or after
           it, so the short first windows keep their flux. With neumann_relax 30 from t = 50
           the 30-minute t <= 2000 runs of three seeds beat the default recipe from t = 250
           on (V at t = 2000 0.39 / 0.42 / 0.47 against 0.40 / 0.44 / 0.52), every seed below
           the best constant field (bench/README "Starting the relaxation later"); off by
           default until the other commands are measured with it. impinn_pinn_rewind (new): back to
           the start of an earlier window, to train the windows from there again with changed
           training fields (bench/late_window.c, the fast loop for late windows).
     0.16.0 (2026-12-18) neumann_relax (new, off by default; checkpoint v11, v10 files load
           with 0): the marching Neumann residual is the flux of the increment N, so U kept
           the boundary flux of the initial condition for good (on the default cloth an RMS
           of 1.46, where the SFEM's is 0); with tau_b > 0 that flux decays as exp(-t / tau_b).
           At equal work tau_b = 30 gives V 0.080 against 0.122 at t = 300, 0.087 against
           0.038 at t = 25 (bench/README "The boundary flux the march keeps").
     0.15.0 (2026-12-18) impinn_pinn_fit_config.callback: called after every training
           iteration of the fit's marches; non-zero stops the fit with IMPINN_ERR_INTERRUPTED
           and the last accepted estimate and its model in the report (a spread not yet
           measured is NaN). build/infer stops so on Ctrl-C / SIGTERM, writes its files for the
           estimates so far and exits 130. Before a later stage the fit's model marches on with
           its new windows at the recipe's schedule, as the first march's (they had the
           warm-started marches' constant tune_lr): at 1000 / 150 iterations a window the
           misfit at the estimate is 10% (t <= 300) and 16% (t <= 500) smaller.
     0.14.0 (2026-12-18) impinn_pinn_fit (new; build/infer's default method): the inverse
           problem by Gauss-Newton with marching PINNs as the forward model. Each trial march
           starts every window from the current model's same window (warm-started, a constant
           small learning rate), so trials 1-3% apart differ by the state's response to the
           coefficients, and the horizon grows through the observation times (time
           continuation). The PINN method of v0.6 (coefficients trained beside the network)
           stays, but build/infer no longer runs it: its data windows jump to the observation
           and the estimates explain the jump. On an independent solver's observations (V at
           t = 100-500, 1000 points each, 1% noise) `build/infer OBS --minutes 30` gives
           F0 +0.5 / -1.7 / +0.1%, k -0.1 / -0.3 / -0.4%, Du -1.6 / -3.8 / -6.6%, Dv -3.5 /
           -3.3 / -7.7% in three runs, against F0 27% and Du 95% off before. The spread is a
           cluster-robust sandwich (the residual is mostly the forward model's smooth error),
           the change since the first stage and the distance from the start. bench/inverse_bias: how strongly each coefficient
           shows in V and the coefficient error a fit through a model would get from the
           model's own error (bench/README "The PINN fit").
     0.13.0 (2026-12-18) decay_budget (new, off by default): impinn_pinn_march can stretch
           decay_steps by B / decay_budget for a window of B > decay_budget iterations (its
           iteration budget, or its wall share at the rate of its first iterations), so that
           a fast machine's extra iterations train instead of running at a learning rate
           below 1e-6. At 11,000 iterations a window, decay_steps 2000 against 500 (about
           decay_budget 3000's stretch) lowers V's error at t = 25 / 100 / 250 from 0.036 /
           0.076 / 0.118 to 0.029 / 0.070 / 0.113 and the area where V undershoots below 0 to
           a third; in the 30-minute t <= 500 command decay_budget 3000 gives V 0.071 / 0.113
           / 0.154 at t = 100 / 250 / 500 against 0.082 / 0.123 / 0.146, better early, worse
           at t = 500 (bench/README "The learning rate over a window's budget").
           march_diagnose table 4: the coefficients a model's own rates ask for (and, for a
           learned model, the estimates each window ended with). Checkpoint v10 (adds
           decay_budget; v9 files load with it 0, as they were trained).
     0.12.0 (2026-12-18) The marching pool is 16 times larger (march_pool 262144): a pool of
           16384 points was overfitted at the 30-minute runs' work (the chained windows fit
           its points and grow rough between them, the rate the state asks 3x the truth's
           at t = 500), and at 3000 iterations a window to t = 500 V's error at t = 500 falls
           from 0.30 to 0.16 (bench/README "The collocation pool"). Checkpoint v9 stores the
           window scales, so loading replays nothing until training goes on (53 windows,
           one core: 0.79 s to load and predict once, against v0.11's 33.5 s to load).
     0.11.0 (2026-12-17) The recipe trains with SOAP (soap_every 10) and a pseudo-time term
           (pseudo_tau 0.3, new): the training gradient of each PDE residual also pushes the
           network straight against it, at no cost, the losses unchanged. At equal work (400
           iterations a window to t = 300) V's error at t = 300 falls from 0.64 (Adam) to
           0.32 (SOAP) and 0.19 (both) on the flat square, from 0.66 to 0.43 and 0.29 on the
           cloth; in the 30-minute t <= 500 command on a 2-core AVX-512 machine SOAP alone
           gives 0.30 at t = 500 against Adam's 0.40 (bench/README "Pseudo-time term",
           "SOAP"). Checkpoint v8 (adds pseudo_tau; v7 files load without the term, as they
           were trained). infer takes --set like train.
     0.10.0 (2026-12-17) SOAP: soap_every = N > 0 trains with Adam in the eigenbases of
           each weight matrix's gradient factors (refreshed every N iterations), for 13%
           more time an iteration (N = 10, one thread). On the flat square at equal work
           (400 iterations a window to t = 300) V's error falls from 0.56 to 0.29 at
           t = 300, and one window's loss falls as far in 4,000 iterations as Adam's in
           ~10,000 (bench/README "SOAP"). Off by default: the 30-minute commands with it are
           not yet measured at full speed. Checkpoint v7 (adds soap_every, soap_beta and
           SOAP's state; v6 files load with Adam). Numerics of the defaults unchanged.
     0.9.1 (2026-12-17) impinn_pinn_step writes the progress and rollback lines (log_every),
           so a host that steps the model itself reads impinn_pinn_train's lines (which add
           the target and the ETA). Inside: the marching ansatz and the reaction's adjoint
           written once, U_k's jets in one layout for pools, predict and observations; one
           deflate scratch per APNG movie. Numerics, checkpoints (v6) and speed unchanged
           (bench/bitwise/same.sh).
     0.9.0 (2026-12-17) State inputs: each marching window's network can also read its
           initial state U_k, V_k (march_state = 1, state_scale 16), so one smooth map of the
           local state serves every front. At equal work to t = 300 V's error falls from
           0.675 to 0.50; in the 30-minute runs it gains at t = 100 only (to t = 2000: the same
           from t = 500 on; to t = 500: V 0.40 against 0.37), so the recipe keeps it off
           (bench/README "State inputs"). Numerics of the defaults unchanged. Checkpoint v6 (adds march_state and state_scale; v5 files
           load without state inputs, as they were trained).
     0.8.0 (2026-12-17) One shape, one rule. impinn_pinn_losses and impinn_sfem_state_at are
           the names of impinn_pinn_evaluate and impinn_sfem_eval (kept as macros until 1.0);
           a failed impinn_sfem_create leaves *s zeroed, and every destroy accepts an empty
           object; impinn_plot_init sets 640 x 400 and a zeroed plot is refused; the field
           tables share one shape, the recipe's defaults being a column; impinn_pinn_pool
           (the marching model's collocation points) and impinn_pde_rates (the PDE's
           right-hand side at a state), for diagnostics such as bench/march_diagnose.
           Numerics and the checkpoint format (v5) unchanged.
     0.7.0 (2026-12-17) House in order. impinn_sfem_config_set and impinn_sfem_scheme_name;
           PNG and APNG deflated (LZ77, fixed Huffman codes; stored when that is smaller);
           impinn_seconds is wall time, saves fsync and folders are made under strict
           -std=c99 on POSIX systems; the checkpoint layout documented beside
           impinn_pinn_save; range messages name fields as users write them. Numerics and the
           checkpoint format (v5) unchanged.
     0.6.0 (2026-12-17) Inverse problems (section 7): observations (impinn_observations_load,
           file:line:column errors), the learnable coefficients F0, k, Du, Dv, eps
           (impinn_learn_parse, impinn_scene_set_coef), impinn_sfem_fit (Levenberg-Marquardt
           through the SFEM, spreads from the curvature and from a coarse level), and the PINN
           method: impinn_pinn_config.learn, w_data, coef_lr, impinn_pinn_set_observations,
           impinn_pinn_coefficients. impinn_losses.data. Checkpoint v5 (the learned
           coefficients' state; v1-v4 still load).
     0.5.0 (2026-12-16) The long horizon, every core, marching over ranks. The recipe's batch
           is 512 PDE / 128 boundary points (2048 / 512 before: at equal wall time smaller
           batches won, bench/README "The long horizon"). march_focus: PDE draws that follow
           the rate at a window's start, importance-weighted (default 0). impinn_pinn_march
           over data-parallel ranks with a wall budget ends each window on rank 0's clock.
           Checkpoint v4 (adds march_focus; v1-v3 still load). The Makefile builds with
           -fopenmp by default (OMP=0: one thread).
     0.4.0 (2026-12-15) One way to do each thing, and a second-order SFEM.
           Renamed (old -> new): impinn_scene_defaults -> impinn_scene_init_flat,
           impinn_scene_default -> impinn_scene_init_cloth, impinn_scene_default_text ->
           impinn_scene_cloth_text, impinn_pinn_config_default -> impinn_pinn_config_init,
           impinn_pinn_config_paper -> impinn_pinn_config_init_paper, impinn_metric_grid_init /
           _free -> impinn_metric_grid_create / _destroy, impinn_sample -> impinn_prediction,
           impinn_sfem_options -> impinn_sfem_config, impinn_sfem_options_defaults ->
           impinn_sfem_config_init, impinn_sfem_init / _free -> impinn_sfem_create / _destroy
           (a config is now required), impinn_sfem_sample -> impinn_sfem_eval_grid, the
           solver's s->opt -> s->cfg; inject_nan_at left the public config.
           New: SBDF2 and CNAB2 schemes, adaptive steps (tol, dt_min, dt_max), OpenMP threads
           and a source term in the SFEM; impinn_pinn_eval_grid; cfg.log_fn; APNG movies
           (impinn_apng_write_rgb, impinn_heatmap_movie_write). Checkpoints unchanged (v3).
     0.3.0 (2026-12-15) The time-marching PINN recipe (impinn_pinn_march); checkpoint v3.
     0.2.0 (2026-12-14) Data parallelism, max_total_rollbacks; checkpoint v2.
     0.1.0 (2026-12-13) First release.
*/

/*
------------------------------------------------------------------------------
This software is available under 2 licenses -- choose whichever you prefer.
------------------------------------------------------------------------------
ALTERNATIVE A - MIT License
Copyright (c) 2026 the impinn authors
Permission is hereby granted, free of charge, to any person obtaining a copy of
this software and associated documentation files (the "Software"), to deal in
the Software without restriction, including without limitation the rights to
use, copy, modify, merge, publish, distribute, sublicense, and/or sell copies
of the Software, and to permit persons to whom the Software is furnished to do
so, subject to the following conditions:
The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.
THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
------------------------------------------------------------------------------
ALTERNATIVE B - Public Domain (www.unlicense.org)
This is free and unencumbered software released into the public domain.
Anyone is free to copy, modify, publish, use, compile, sell, or distribute this
software, either in source code form or as a compiled binary, for any purpose,
commercial or non-commercial, and by any means.
In jurisdictions that recognize copyright laws, the author or authors of this
software dedicate any and all copyright interest in the software to the public
domain. We make this dedication in favor of the public at large and to the
detriment of our heirs and successors. We intend this dedication to be an
overt act of relinquishment of this software under copyright law.
------------------------------------------------------------------------------
*/
