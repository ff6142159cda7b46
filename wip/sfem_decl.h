/* ==========================================================================================
   5. SFEM reference: P1 surface finite elements for Gray-Scott on the lifted grid.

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
   Time stepping (semi-implicit Euler, Neumann natural; R_U = -U V^2 + F (1 - U),
     R_V = U V^2 - (F + k) V, F = impinn_feed_rate at the vertices). The reaction always uses
     the lumped mass m (diagonal), the time derivative M (lumped m or consistent):
       IMEX        (M + dt Du K) U' = M U + dt m R_U(U, V)        (reaction explicit)
                   (M + dt Dv K) V' = M V + dt m R_V(U, V)
       LINEARIZED  (M + dt Du K + dt m (V^2 + F)) U' = M U + dt m F
                   (M + dt Dv K + dt m (F + k))   V' = M V + dt m U V^2
                   the loss terms -(V^2 + F) U and -(F + k) V implicit on the diagonal, the
                   sources F and U V^2 explicit: with lumped mass and all weights >= 0 the
                   matrices are M-matrices and U', V' >= 0 for every dt > 0.
     The two systems are solved together by Jacobi-preconditioned CG (SPD, mass-dominated:
     condition about 1 + 8 dt D / h^2), started from the Lagrange extrapolation of the last
     opt.extrapolate + 1 solutions to t + dt (error O(dt^(p+1)): at the paper's parameters
     3 to 6 iterations a solve instead of 15 from X^n). The matrix is applied as a symmetric
     4-offset stencil (offsets 1, n-1, n, n+1 of the vertex index, which hold every lifted
     edge and most flipped ones) plus a short list of longer intrinsic edges.
   Mass balance (discrete, exact). Since 1^T K = 0 and 1^T M = m^T:
       m^T U^(n+1) - m^T U^n = dt m^T R_U^n        (R_U^n the reaction the step used)
     so int U dM(t) - int U dM(0) - sum_n dt_n int R_U^n dM is zero up to the solver's
     residual 1^T r. With mass_fix (default) each solution is shifted by the constant
     c = 1^T r / 1^T A 1 (a direction K does not see; |c| ~ cg_tol), which makes it zero to
     round-off. IMEX keeps U, V >= 0 (all weights >= 0, lumped mass) while
     dt (V^2 + F) <= 1 and dt (F + k) <= 1; LINEARIZED for any dt.
   ========================================================================================== */

typedef enum impinn_sfem_scheme {
    IMPINN_SFEM_IMEX = 0,      /* diffusion implicit, reaction explicit */
    IMPINN_SFEM_LINEARIZED = 1 /* also the linear loss terms implicit (positivity for any dt) */
} impinn_sfem_scheme;

/* Options for impinn_sfem_init. Start from impinn_sfem_options_defaults and edit. */
typedef struct impinn_sfem_options {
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
} impinn_sfem_options;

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

/* Solver state. Allocated by impinn_sfem_init, released by impinn_sfem_free. Fields are
   read-only for users except U and V (see impinn_sfem_set_state). Not thread safe: one
   thread per object (different objects in different threads are fine). */
typedef struct impinn_sfem {
    impinn_sfem_options opt;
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
    double last_step_seconds, total_step_seconds;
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
   cg_tol = 1e-10, cg_max_iter = 1000, mass_fix = 1, extrapolate = 4. */
IMPINN_DEF void impinn_sfem_options_defaults(impinn_sfem_options *opt);

/* Build the mesh, its quality report, K and M, F at the vertices and the scene's initial
   condition (impinn_initial_condition) at the vertices; t = 0. `opt` NULL means defaults.
   Errors (*s is then untouched): ARGUMENT for NULL pointers; RANGE for n outside 2..4096,
   dt <= 0 or not finite, NaN or out-of-range options, a scene with negative or non-finite
   Du, Dv, F0, k or T <= 0; NUMERIC when a height is not finite or a triangle is degenerate
   with mollification off; NOMEM. The scene is read, not kept. Cost: O(n^2) time plus n^2
   height evaluations; memory about 50 n^2 doubles kept, 85 n^2 at the peak of the build
   (n = 1000: 0.7 GB). Release with impinn_sfem_free. */
IMPINN_DEF impinn_result impinn_sfem_init(impinn_sfem *s, const impinn_scene *scene,
                                          const impinn_sfem_options *opt, impinn_error *err);
/* Release everything; *s is zeroed. NULL or a zeroed struct is fine. */
IMPINN_DEF void impinn_sfem_free(impinn_sfem *s);

/* Take `steps` time steps of opt.dt. No allocation. Errors: ARGUMENT (steps < 0),
   NUMERIC when a field turns NaN/Inf (the state is then restored to before the failing
   step). CG stopping at cg_max_iter is reported in last_resid, not as an error. */
IMPINN_DEF impinn_result impinn_sfem_step(impinn_sfem *s, int steps, impinn_error *err);
/* Advance to time t_end exactly: steps of dt, the last one shortened to land on t_end.
   t_end < s->t (or NaN) is an ARGUMENT error; t_end == s->t does nothing. */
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
IMPINN_DEF void impinn_sfem_eval(const impinn_sfem *s, double u, double v, double *U, double *V);
/* The same for any nodal field f[nv]. */
IMPINN_DEF double impinn_sfem_interpolate(const impinn_sfem *s, const double *f, double u,
                                          double v);

/* y = (a M + b K) x for the mesh's M (lumped, or consistent when enabled) and K. */
IMPINN_DEF void impinn_sfem_apply(const impinn_sfem *s, double a, double b, const double *x,
                                  double *y);
/* Solve (a M + b K) x = rhs by Jacobi-PCG with x as the initial guess (a > 0, b >= 0), to
   opt.cg_tol within opt.cg_max_iter. Uses s's workspace (not during a step). Errors:
   ARGUMENT (a <= 0, b < 0, NaN, NULL), NUMERIC (breakdown). */
IMPINN_DEF impinn_result impinn_sfem_solve(impinn_sfem *s, double a, double b, const double *rhs,
                                           double *x, impinn_cg_info *info, impinn_error *err);

/* ==========================================================================================
   6. Metrics: one quadrature for every solver (the SFEM, the PINN, anything).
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
IMPINN_DEF impinn_result impinn_metric_grid_init(impinn_metric_grid *g, const impinn_scene *scene,
                                                 int n, impinn_error *err);
IMPINN_DEF void impinn_metric_grid_free(impinn_metric_grid *g);
/* The manifold-weighted relative L2 of a against the reference b (n*n values each, on the
   grid). Returns 0 when a == b everywhere, +Inf when b is zero but a is not; NaN inputs give
   NaN. Pure function. */
IMPINN_DEF double impinn_rel_l2(const double *a, const double *b, const impinn_metric_grid *g);
/* sum w f: the integral of f dM. */
IMPINN_DEF double impinn_metric_integral(const double *f, const impinn_metric_grid *g);
/* Sample the SFEM fields onto the grid (barycentric interpolation). U or V may be NULL. */
IMPINN_DEF void impinn_sfem_sample(const impinn_sfem *s, const impinn_metric_grid *g, double *U,
                                   double *V);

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
