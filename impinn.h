/* impinn.h - v0.1.0 - Intrinsic-Metric PINN and Surface FEM for reaction-diffusion on cloth.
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

     A PINN on the default cloth, then the SFEM reference and one shared error metric:

         impinn_scene scene; impinn_error err; impinn_pinn_config cfg; impinn_pinn *pinn;
         impinn_scene_default(&scene, &err);             // embedded cloth (section 3)
         impinn_pinn_config_default(&cfg);               // the paper's network (section 5)
         cfg.log_every = 100;                            // progress on stderr
         if (impinn_pinn_create(&pinn, &scene, &cfg, &err)) { puts(err.message); return 1; }
         impinn_pinn_train(pinn, 2000, NULL, NULL, &err);
         impinn_pinn_save(pinn, "cloth.ckpt", &err);     // atomic write

         impinn_sfem sfem; impinn_sfem_options opt;      // section 6
         impinn_sfem_options_defaults(&opt);             // n = 200, dt = 1, Delaunay flips
         impinn_sfem_init(&sfem, &scene, &opt, &err);
         impinn_sfem_advance_to(&sfem, 500.0, &err);
         // impinn_metric_grid_init + impinn_sfem_sample + impinn_pinn_predict + impinn_rel_l2
         // compare the two at t = 500 on one quadrature (section 7).
         impinn_sfem_free(&sfem); impinn_pinn_destroy(pinn);

     Every public function is documented where it is declared: what it does, units, who owns
     what, thread safety, and the errors it returns.

   COMPILE-TIME OPTIONS (define before the #include that has IMPINN_IMPLEMENTATION)
     IMPINN_STATIC          all functions static (private to one translation unit)
     IMPINN_DOUBLE          impinn_real is double instead of float (checking, tests)
     IMPINN_USE_CBLAS       route every matrix product to cblas_sgemm / cblas_dgemm
     IMPINN_GEMM(...)       your own GEMM (a GPU BLAS); contract in section 2
     IMPINN_MALLOC(sz) / IMPINN_FREE(p)   your allocator (define both or neither)
     IMPINN_ASSERT(x)       your assert (default: assert from <assert.h>)
     IMPINN_PINN_CHUNK      points per network chunk (default 256; sliced PDE sets: whole slices)
     IMPINN_PINN_GROUPS     chunk groups with their own gradient; at most this many threads (8)
     -fopenmp               threads over chunk groups and GEMM row blocks (bit-identical results
                            for the built-in GEMM at any thread count)

   CONVENTIONS
     Errors are values: every fallible function returns impinn_result and fills an optional
     impinn_error (message names what and where). On error the caller's objects are unchanged.
     No global mutable state: everything lives in structs you own. A function is thread safe
     when different threads pass different objects, unless its documentation says otherwise.
     Units: u, v are dimensionless parametric coordinates in [0,1]; t is in the scene's time
     units (t in [0, T]); Du, Dv in (parametric length)^2 per time unit; F, k per time unit.

   CONTENTS (the file reads in the order data flows)
     1. Basics: version, reals, results and errors, RNG, clock
     2. Linear algebra: the IMPINN_GEMM contract and the built-in kernel
     3. Scene: the struct, the text format, the default cloth, effects
     4. Geometry: height, metric, Laplace-Beltrami coefficients, curvature, statistics
     5. IM-PINN: Fourier-feature MLP, second-order jets, losses, Adam, trainer, checkpoints
     6. SFEM reference: mesh, cotangent stiffness, lumped mass, semi-implicit Euler
     7. Metrics: manifold-weighted relative L2, mass balance
     8. Output: PNG heat maps, colormap, SVG plots, VTK
*/
#ifndef IMPINN_H
#define IMPINN_H

#define IMPINN_VERSION_MAJOR 0
#define IMPINN_VERSION_MINOR 1
#define IMPINN_VERSION_PATCH 0
#define IMPINN_VERSION_STRING "0.1.0"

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

/* "0.1.0". Thread safe. */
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

/* Create a folder and its missing parents (mkdir -p), for output folders. POSIX builds only
   (compile with _POSIX_C_SOURCE >= 200112L, as `cc` does by default); elsewhere it returns
   IMPINN_ERR_IO unless the folder exists. Errors name the path. */
IMPINN_DEF impinn_result impinn_make_dirs(const char *path, impinn_error *err);

/* Wall-clock seconds from an arbitrary origin (monotonic where POSIX clocks exist, else
   processor time). For progress lines and benchmarks. Thread safe. */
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
   Keys and defaults (impinn_scene_defaults; the embedded default cloth is impinn_scene_default):
     geometry  wrinkle (none), grf_sigma 0, grf_length 0.1, grf_modes 256, grf_seed 1, sag 0
     physics   Du 2e-5, Dv 1e-5, F0 0.04, k 0.06, T 2000
     potential potential_eps 0, potential_freq 2 2
     initial   ic = seeds | noise, ic_amplitude 0.01, ic_count 8, ic_radius 0.06, ic_seed 7
     mass      mass_weight 0 (lambda_mass max), mass_warmup 5000 (iterations of the ramp)
   Formulas (see README "Scene formulas"):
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
IMPINN_DEF void impinn_scene_defaults(impinn_scene *scene);
/* The embedded default cloth: wrinkles + GRF + sag + potential, statistics near the paper's
   Table 2 (README "Scenes"). *scene may be uninitialised; its counters pointer is set to NULL.
   Returns IMPINN_OK (the embedded text is tested). */
IMPINN_DEF impinn_result impinn_scene_default(impinn_scene *scene, impinn_error *err);
/* The embedded default scene as text (static storage). */
IMPINN_DEF const char *impinn_scene_default_text(void);
/* Parse scene text on top of the key defaults (keys not in the text get their defaults).
   `source` names the text in messages (a file name; NULL means "<string>"). On error *scene is
   unchanged and err names source, line and key: "cloth.txt:12: key 'Du': ...". Unknown keys,
   duplicate keys (except wrinkle), malformed numbers, NaN/Inf, out-of-range values, NUL bytes
   and lines longer than 1023 characters are errors; NULL scene or text is IMPINN_ERR_ARGUMENT.
   scene->counters is kept, so *scene must be initialised (impinn_scene_defaults or = {0}). */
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

/* The initial condition, a C-infinity function of (u,v), the same for the PINN and the SFEM.
   Smooth noise n_c(u,v) = sum_j c_j cos(pi a_j u) cos(pi b_j v) (Neumann-compatible, random
   integer a_j, b_j in 1..16, c_j ~ N(0, 1/J)).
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

#include "wip/pinn_decl.h"

#include "wip/sfem_decl.h"

#include "wip/stats_decl.h"

#include "wip/output_decl.h"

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

#if defined(_POSIX_C_SOURCE) && _POSIX_C_SOURCE >= 199309L
#include <sys/stat.h>
#include <unistd.h>
#define IMPINN__POSIX 1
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
#else
    return (double)clock() / (double)CLOCKS_PER_SEC;
#endif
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

/* ------------------------------------------------------------------------------------------
   2. Linear algebra
   ------------------------------------------------------------------------------------------ */

#include "wip/gemm_impl.h"

/* ------------------------------------------------------------------------------------------
   3. Scene
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF void impinn_scene_defaults(impinn_scene *scene)
{
    memset(scene, 0, sizeof *scene);
    scene->grf_sigma = 0.0;
    scene->grf_length = 0.1;
    scene->grf_modes = 256;
    scene->grf_seed = 1;
    scene->sag = 0.0;
    scene->Du = 2e-5;
    scene->Dv = 1e-5;
    scene->F0 = 0.04;
    scene->k = 0.06;
    scene->T = 2000.0;
    scene->potential_eps = 0.0;
    scene->potential_p = 2;
    scene->potential_q = 2;
    scene->ic = IMPINN_IC_SEEDS;
    scene->ic_amplitude = 0.01;
    scene->ic_count = 8;
    scene->ic_radius = 0.06;
    scene->ic_seed = 7;
    scene->mass_weight = 0.0;
    scene->mass_warmup = 5000;
    impinn_scene_prepare(scene, NULL);
}

/* Checks one scalar: finite and inside [lo, hi]; names the key on failure. */
static impinn_result impinn__check_range(impinn_error *err, const char *key, double x, double lo,
                                         double hi, const char *why)
{
    if (!impinn__finite(x))
        return impinn__fail(err, IMPINN_ERR_RANGE, "key '%s': value is not finite", key);
    if (x < lo || x > hi)
        return impinn__fail(err, IMPINN_ERR_RANGE, "key '%s': %.17g is out of range (%s)", key, x,
                            why);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_scene_prepare(impinn_scene *s, impinn_error *err)
{
    impinn_rng rng;
    int i, j;
    impinn_result r = IMPINN_OK;
    unsigned effects = 0;
    if (!s) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_scene_prepare: scene is NULL");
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
    if ((r = impinn__check_range(err, "grf_sigma", s->grf_sigma, -10, 10, "|sigma| <= 10")) ||
        (r = impinn__check_range(err, "grf_length", s->grf_length, 1e-4, 1e3,
                                 "1e-4 <= l <= 1000")) ||
        (r = impinn__check_range(err, "grf_modes", s->grf_modes, 1, IMPINN_MAX_GRF_MODES,
                                 "1 <= modes <= 2048")) ||
        (r = impinn__check_range(err, "sag", s->sag, -10, 10, "|sag| <= 10")) ||
        (r = impinn__check_range(err, "Du", s->Du, 0, 1e6, "0 <= Du <= 1e6")) ||
        (r = impinn__check_range(err, "Dv", s->Dv, 0, 1e6, "0 <= Dv <= 1e6")) ||
        (r = impinn__check_range(err, "F0", s->F0, 0, 1e3, "0 <= F0 <= 1000")) ||
        (r = impinn__check_range(err, "k", s->k, 0, 1e3, "0 <= k <= 1000")) ||
        (r = impinn__check_range(err, "T", s->T, 1e-9, 1e9, "0 < T <= 1e9")) ||
        (r = impinn__check_range(err, "potential_eps", s->potential_eps, -1, 1,
                                 "|eps| <= 1 keeps F >= 0")) ||
        (r = impinn__check_range(err, "potential_freq", s->potential_p, -1000, 1000,
                                 "|p| <= 1000")) ||
        (r = impinn__check_range(err, "potential_freq", s->potential_q, -1000, 1000,
                                 "|q| <= 1000")) ||
        (r = impinn__check_range(err, "ic", s->ic, 0, 1, "seeds or noise")) ||
        (r = impinn__check_range(err, "ic_amplitude", s->ic_amplitude, 0, 1, "0 <= amp <= 1")) ||
        (r = impinn__check_range(err, "ic_count", s->ic_count, 1, IMPINN_MAX_SEEDS,
                                 "1 <= count <= 64")) ||
        (r = impinn__check_range(err, "ic_radius", s->ic_radius, 1e-3, 0.5,
                                 "0.001 <= r <= 0.5")) ||
        (r = impinn__check_range(err, "mass_weight", s->mass_weight, 0, 1e12, ">= 0")) ||
        (r = impinn__check_range(err, "mass_warmup", s->mass_warmup, 0, 1e9, ">= 0")))
        return r;

    /* GRF modes: kappa ~ N(0, (2 pi l)^-2 I), theta ~ U[0, 2 pi). */
    impinn_rng_seed(&rng, s->grf_seed);
    for (j = 0; j < s->grf_modes; ++j) {
        double sd = 1.0 / (2.0 * IMPINN__PI * s->grf_length);
        s->grf_kx[j] = sd * impinn_rng_normal(&rng);
        s->grf_ky[j] = sd * impinn_rng_normal(&rng);
        s->grf_theta[j] = 2.0 * IMPINN__PI * impinn_rng_uniform(&rng);
    }
    for (; j < IMPINN_MAX_GRF_MODES; ++j) s->grf_kx[j] = s->grf_ky[j] = s->grf_theta[j] = 0.0;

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

IMPINN_DEF double impinn_potential(const impinn_scene *s, double u, double v)
{
    if (s->counters) s->counters->potential++;
    return cos(2.0 * IMPINN__PI * s->potential_p * u) * sin(2.0 * IMPINN__PI * s->potential_q * v);
}

IMPINN_DEF double impinn_feed_rate(const impinn_scene *s, double u, double v)
{
    if (!(s->effects & IMPINN_EFFECT_POTENTIAL)) return s->F0;
    return s->F0 * (1.0 + s->potential_eps * impinn_potential(s, u, v));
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

#include "wip/scene_impl.h"

/* ------------------------------------------------------------------------------------------
   4. Geometry
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF void impinn_height(const impinn_scene *s, double u, double v, double h[6])
{
    const double tp = 2.0 * IMPINN__PI;
    int k;
    for (k = 0; k < 6; ++k) h[k] = 0.0;
    if (!(s->effects & IMPINN_EFFECT_CURVED)) return;
    if (s->counters) s->counters->geometry++;
    if (s->effects & IMPINN_EFFECT_WRINKLES) {
        for (k = 0; k < s->n_wrinkles; ++k) {
            const impinn_wrinkle *w = &s->wrinkle[k];
            double a = tp * w->freq_u, b = tp * w->freq_v;
            double su = sin(a * u + w->phase), cu = cos(a * u + w->phase);
            double sv = sin(b * v), cv = cos(b * v), A = w->amplitude;
            h[0] += A * su * cv;
            h[1] += A * a * cu * cv;
            h[2] -= A * b * su * sv;
            h[3] -= A * a * a * su * cv;
            h[4] -= A * a * b * cu * sv;
            h[5] -= A * b * b * su * cv;
        }
        if (s->counters) s->counters->wrinkles += (uint64_t)s->n_wrinkles;
    }
    if (s->effects & IMPINN_EFFECT_GRF) {
        double c = s->grf_sigma * sqrt(2.0 / s->grf_modes);
        for (k = 0; k < s->grf_modes; ++k) {
            double ku = tp * s->grf_kx[k], kv = tp * s->grf_ky[k];
            double ph = ku * u + kv * v + s->grf_theta[k];
            double cs = c * cos(ph), sn = c * sin(ph);
            h[0] += cs;
            h[1] -= ku * sn;
            h[2] -= kv * sn;
            h[3] -= ku * ku * cs;
            h[4] -= ku * kv * cs;
            h[5] -= kv * kv * cs;
        }
        if (s->counters) s->counters->grf += (uint64_t)s->grf_modes;
    }
    if (s->effects & IMPINN_EFFECT_SAG) {
        const double pi = IMPINN__PI;
        double su = sin(pi * u), cu = cos(pi * u), sv = sin(pi * v), cv = cos(pi * v);
        double d = -s->sag;
        h[0] += d * su * sv;
        h[1] += d * pi * cu * sv;
        h[2] += d * pi * su * cv;
        h[3] -= d * pi * pi * su * sv;
        h[4] += d * pi * pi * cu * cv;
        h[5] -= d * pi * pi * su * sv;
        if (s->counters) s->counters->sag++;
    }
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

#include "wip/pinn_impl.h"

#include "wip/sfem_impl.h"

#include "wip/stats_impl.h"

#include "wip/output_impl.h"

#ifdef __cplusplus
}
#endif

#endif /* IMPINN_IMPLEMENTATION_DONE */
#endif /* IMPINN_IMPLEMENTATION */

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
