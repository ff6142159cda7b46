/* Inverse problems (section 7): the observation reader (round trip, order, every kind of bad
   file refused with its line and column, the caller's set untouched), the coefficient names
   and ranges, and the SFEM fit: shifted coefficients recovered from the solver's own
   observations, a noise spread that covers the error, and a mesh spread that covers the
   error against a finer solver. The PINN method: coefficient and data gradients against
   finite differences, nothing learned (bit for bit) without observations, a resume with
   learned coefficients bit for bit, and the checks on attaching observations. */

static const char *inv_text =
    "# observed by hand\r\n"
    "u,v,t,V\r\n"
    "0.5,0.25,20,0.125\n"
    "\n"
    "0, 1 ,10, -0.5\n"
    "0.75,0.5,20,1e-3\n"
    "1,0,10,0.25";

static void inverse_observations_parse_sorts_by_time_and_saves_what_it_read(void)
{
    impinn_observations o, back;
    impinn_error e;
    size_t i;
    memset(&o, 0, sizeof o);
    CHECK(impinn_observations_parse(&o, inv_text, strlen(inv_text), "hand", 20, &e) == IMPINN_OK);
    CHECK(o.n == 4 && !o.has_U && o.n_times == 2);
    if (o.n != 4 || o.n_times != 2) return;
    CHECK(o.times[0] == 10 && o.times[1] == 20 && o.first[0] == 0 && o.first[1] == 2 &&
          o.first[2] == 4);
    /* time 10 keeps the file's order: (0, 1) before (1, 0); likewise time 20 */
    CHECK(o.rows[0].u == 0 && o.rows[0].v == 1 && o.rows[0].V == -0.5 && isnan(o.rows[0].U));
    CHECK(o.rows[1].u == 1 && o.rows[1].V == 0.25);
    CHECK(o.rows[2].u == 0.5 && o.rows[2].V == 0.125 && o.rows[3].V == 1e-3);
    CHECK(impinn_observations_save(&o, "build/tests/inv_obs.csv", &e) == IMPINN_OK);
    memset(&back, 0, sizeof back);
    CHECK(impinn_observations_load(&back, "build/tests/inv_obs.csv", 20, &e) == IMPINN_OK);
    CHECK(back.n == o.n && back.n_times == 2);
    for (i = 0; i < back.n && i < o.n; ++i)
        CHECK(memcmp(&back.rows[i].u, &o.rows[i].u, 3 * sizeof(double)) == 0 &&
              back.rows[i].V == o.rows[i].V);
    impinn_observations_destroy(&back);
    impinn_observations_destroy(&o);
    CHECK(o.rows == NULL && o.n == 0);
    impinn_observations_destroy(NULL);
}

static void inverse_observations_with_U_read_both_species(void)
{
    const char *t = "u,v,t,U,V\n0.1,0.2,0,0.9,0.05\n";
    impinn_observations o;
    memset(&o, 0, sizeof o);
    CHECK(impinn_observations_parse(&o, t, strlen(t), "uv", INFINITY, NULL) == IMPINN_OK);
    CHECK(o.n == 1 && o.has_U && o.rows[0].U == 0.9 && o.rows[0].V == 0.05);
    impinn_observations_destroy(&o);
}

static void inverse_every_bad_observation_file_is_refused_naming_line_and_column(void)
{
    static const struct {
        const char *text, *where;
        impinn_result code;
    } bad[] = {
        {"", "bad.csv: no observations (empty)", IMPINN_ERR_PARSE},
        {"u,v,t,V\n", "bad.csv: no observations (only a header)", IMPINN_ERR_PARSE},
        {"# c\n\nu,v,V\n0,0,1\n", "bad.csv:3: the header", IMPINN_ERR_PARSE},
        {"x,y,t,V\n", "bad.csv:1: the header", IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,0.5,1,nan\n", "bad.csv:2: column 4 (V): 'nan' is not finite",
         IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,0.5,inf,0\n", "bad.csv:2: column 3 (t): 'inf' is not finite",
         IMPINN_ERR_PARSE},
        {"u,v,t,U,V\n0.5,0.5,1,NaN,0\n", "bad.csv:2: column 4 (U)", IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,0.5,1,0\n1.5,0.5,1,0\n", "bad.csv:3: column 1 (u): 1.5 is outside [0, 1]",
         IMPINN_ERR_RANGE},
        {"u,v,t,V\n0.5,-0.1,1,0\n", "bad.csv:2: column 2 (v): -0.1 is outside", IMPINN_ERR_RANGE},
        {"u,v,t,V\n0.5,0.5,-1,0\n", "bad.csv:2: column 3 (t): -1 is negative", IMPINN_ERR_RANGE},
        {"u,v,t,V\n0.5,0.5,600,0\n", "bad.csv:2: column 3 (t): 600 is beyond the horizon",
         IMPINN_ERR_RANGE},
        {"u,v,t,V\n0.5,0.5,1\n", "bad.csv:2: fewer fields, the header has 4", IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,0.5,1,0,0\n", "bad.csv:2: more fields", IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,abc,1,0\n", "bad.csv:2: column 2 (v): 'abc' is not a number",
         IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,0.5,1e,0\n", "bad.csv:2: column 3 (t): '1e' is not a number",
         IMPINN_ERR_PARSE},
        {"u,v,t,V\n0.5,,1,0\n", "bad.csv:2: column 2 (v): '' is not a number", IMPINN_ERR_PARSE},
    };
    size_t i;
    for (i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        impinn_observations o;
        impinn_error e;
        impinn_result r;
        memset(&o, 0xab, sizeof o); /* a set the caller holds: it must not change */
        r = impinn_observations_parse(&o, bad[i].text, strlen(bad[i].text), "bad.csv", 500, &e);
        CHECK(r == bad[i].code);
        if (!strstr(e.message, bad[i].where)) {
            printf("    case %zu: '%s'\n", i, e.message);
            CHECK(strstr(e.message, bad[i].where) != NULL);
        }
        {
            unsigned char want[sizeof o];
            memset(want, 0xab, sizeof want);
            CHECK(memcmp(&o, want, sizeof o) == 0);
        }
    }
    {
        impinn_observations o;
        impinn_error e;
        memset(&o, 0, sizeof o);
        CHECK(impinn_observations_load(&o, "build/tests/no_such_obs.csv", 1, &e) == IMPINN_ERR_IO);
        CHECK(strstr(e.message, "no_such_obs.csv") != NULL);
        CHECK(impinn_observations_parse(NULL, "", 0, "x", 1, &e) == IMPINN_ERR_ARGUMENT);
    }
}

static void inverse_learn_list_and_coefficients_by_name_and_range(void)
{
    impinn_scene sc;
    impinn_error e;
    int mask = 77;
    double lo, hi;
    CHECK(impinn_learn_parse("F0,k, Du ,Dv", &mask, &e) == IMPINN_OK);
    CHECK(mask == (IMPINN_LEARN(IMPINN_COEF_F0) | IMPINN_LEARN(IMPINN_COEF_K) |
                   IMPINN_LEARN(IMPINN_COEF_DU) | IMPINN_LEARN(IMPINN_COEF_DV)));
    CHECK(impinn_learn_parse("potential_eps", &mask, &e) == IMPINN_OK &&
          mask == IMPINN_LEARN(IMPINN_COEF_EPS));
    CHECK(impinn_learn_parse("F0,kk", &mask, &e) == IMPINN_ERR_PARSE);
    CHECK(strstr(e.message, "'kk'") != NULL && mask == IMPINN_LEARN(IMPINN_COEF_EPS));
    CHECK(impinn_learn_parse("", &mask, &e) == IMPINN_ERR_PARSE);
    CHECK(strcmp(impinn_coef_name(IMPINN_COEF_DV), "Dv") == 0 && impinn_coef_name(5) == NULL);
    impinn_coef_range(IMPINN_COEF_EPS, &lo, &hi);
    CHECK(lo == -1 && hi == 1);
    CHECK(impinn_scene_init_cloth(&sc, &e) == IMPINN_OK);
    CHECK(impinn_scene_coef(&sc, IMPINN_COEF_DU) == sc.Du && isnan(impinn_scene_coef(&sc, 9)));
    {
        impinn_scene flat;
        impinn_scene_init_flat(&flat);
        CHECK(impinn_scene_prepare(&flat, NULL) == IMPINN_OK);
        CHECK(!(flat.effects & IMPINN_EFFECT_POTENTIAL));
        CHECK(impinn_scene_set_coef(&flat, IMPINN_COEF_EPS, 0.25, &e) == IMPINN_OK);
        CHECK(flat.potential_eps == 0.25 && (flat.effects & IMPINN_EFFECT_POTENTIAL));
    }
    CHECK(impinn_scene_set_coef(&sc, IMPINN_COEF_K, 0.9, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "k = 0.9") != NULL && sc.k == 0.06);
    CHECK(impinn_scene_set_coef(&sc, IMPINN_COEF_F0, NAN, &e) == IMPINN_ERR_RANGE);
}

/* Observations of the cloth at `truth` with the small solver (n, dt) at the given times. */
static void inv_observe(const impinn_scene *truth, int n, double dt, const double *times, int nt,
                        size_t count, int with_U, double noise, impinn_observations *o)
{
    impinn_sfem s;
    impinn_sfem_config c;
    impinn_rng rng;
    int j;
    impinn_sfem_config_init(&c);
    c.n = n;
    c.dt = dt;
    memset(o, 0, sizeof *o);
    impinn_rng_seed(&rng, 11);
    CHECK(impinn_sfem_create(&s, truth, &c, NULL) == IMPINN_OK);
    for (j = 0; j < nt; ++j) {
        CHECK(impinn_sfem_advance_to(&s, times[j], NULL) == IMPINN_OK);
        CHECK(impinn_observations_add_sfem(o, &s, count, with_U, noise, &rng, NULL) == IMPINN_OK);
    }
    impinn_sfem_destroy(&s);
}

static void inv_shifted(impinn_scene *sc, impinn_scene *truth)
{
    CHECK(impinn_scene_init_cloth(sc, NULL) == IMPINN_OK);
    *truth = *sc;
    truth->F0 *= 1.05;
    truth->k *= 0.97;
    truth->Du *= 0.9;
    truth->Dv *= 1.1;
    CHECK(impinn_scene_prepare(truth, NULL) == IMPINN_OK);
}

static void inverse_observations_from_the_sfem_are_its_interpolated_fields(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config c;
    impinn_observations o;
    impinn_rng rng;
    impinn_error e;
    size_t i;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    impinn_sfem_config_init(&c);
    c.n = 16;
    CHECK(impinn_sfem_create(&s, &sc, &c, NULL) == IMPINN_OK);
    memset(&o, 0, sizeof o);
    impinn_rng_seed(&rng, 2);
    CHECK(impinn_sfem_advance_to(&s, 3, NULL) == IMPINN_OK);
    CHECK(impinn_observations_add_sfem(&o, &s, 50, 1, 0.0, &rng, &e) == IMPINN_OK);
    CHECK(o.n == 50 && o.n_times == 1 && o.times[0] == 3 && o.has_U);
    for (i = 0; i < o.n; ++i) {
        double U, V;
        impinn_sfem_state_at(&s, o.rows[i].u, o.rows[i].v, &U, &V);
        CHECK(U == o.rows[i].U && V == o.rows[i].V);
    }
    CHECK(impinn_observations_add_sfem(&o, &s, 5, 0, 0.0, &rng, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(o.n == 50);
    impinn_sfem_destroy(&s);
    impinn_observations_destroy(&o);
}

/* The fit (n, mesh_check, tol) of the shifted coefficients from observations at t = 20, 40,
   60 made by the solver (truth_n, truth_dt): count points a time, with U, relative noise. */
static void inv_fit(int truth_n, double truth_dt, size_t count, int with_U, double noise,
                    int n, int mesh_check, double tol, impinn_scene *sc, impinn_scene *truth,
                    impinn_fit_report *rep)
{
    static const double times[3] = {20, 40, 60};
    impinn_observations o;
    impinn_fit_config fc;
    impinn_error e;
    inv_shifted(sc, truth);
    inv_observe(truth, truth_n, truth_dt, times, 3, count, with_U, noise, &o);
    impinn_fit_config_init(&fc);
    fc.sfem.n = n;
    fc.mesh_check = mesh_check;
    if (tol > 0) fc.tol = tol;
    CHECK(impinn_sfem_fit(sc, &o, &fc, rep, &e) == IMPINN_OK);
    impinn_observations_destroy(&o);
}

static void inverse_sfem_fit_recovers_shifted_coefficients_from_its_own_observations(void)
{
    impinn_scene sc, truth;
    impinn_fit_report rep;
    int c;
    inv_fit(24, 1.0, 400, 0, 0.0, 24, 0, 1e-10, &sc, &truth, &rep);
    for (c = 0; c < 4; ++c) { /* the same solver made the data: the minimum is the truth */
        CHECK_REL(rep.estimate[c], impinn_scene_coef(&truth, c), 1e-3, 0);
        CHECK(rep.start[c] == impinn_scene_coef(&sc, c));
    }
    CHECK(rep.estimate[IMPINN_COEF_EPS] == sc.potential_eps && rep.spread[IMPINN_COEF_EPS] == 0);
    CHECK(rep.rms < 1e-5 && rep.iterations >= 1 && rep.n_history == rep.iterations + 1);
    CHECK(rep.solves >= rep.iterations * 5);
}

static void inverse_sfem_fit_noise_spread_covers_the_error_of_noisy_observations(void)
{
    impinn_scene sc, truth;
    impinn_fit_report rep;
    int c;
    inv_fit(24, 1.0, 300, 1, 0.02, 24, 0, 0.0, &sc, &truth, &rep);
    for (c = 0; c < 4; ++c) {
        double err = fabs(rep.estimate[c] - impinn_scene_coef(&truth, c));
        CHECK(rep.spread_noise[c] > 0 && rep.spread[c] == rep.spread_noise[c]);
        CHECK(err <= 3.0 * rep.spread[c]);
        CHECK(rep.spread[c] < 0.05 * rep.estimate[c]); /* and it is not vacuous */
    }
}

static void inverse_sfem_fit_mesh_spread_covers_the_error_against_a_finer_solver(void)
{
    impinn_scene sc, truth;
    impinn_fit_report rep;
    int c;
    inv_fit(64, 0.25, 400, 0, 0.0, 32, 1, 0.0, &sc, &truth, &rep);
    for (c = 0; c < 4; ++c) {
        double err = fabs(rep.estimate[c] - impinn_scene_coef(&truth, c));
        CHECK(rep.spread_mesh[c] > rep.spread_noise[c]);
        CHECK(err <= 3.0 * rep.spread[c]);
    }
}

static void inverse_sfem_fit_refuses_what_it_cannot_fit(void)
{
    impinn_scene sc;
    impinn_observations o;
    impinn_fit_config fc;
    impinn_fit_report rep;
    impinn_error e;
    const char *t = "u,v,t,V\n0.5,0.5,1,0.1\n";
    memset(&o, 0, sizeof o);
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    CHECK(impinn_observations_parse(&o, t, strlen(t), "one", 10, NULL) == IMPINN_OK);
    impinn_fit_config_init(&fc);
    fc.sfem.n = 8;
    CHECK(impinn_sfem_fit(&sc, &o, &fc, &rep, &e) == IMPINN_ERR_ARGUMENT); /* 1 < 4 */
    CHECK(strstr(e.message, "fewer observations") != NULL);
    fc.learn = 0;
    CHECK(impinn_sfem_fit(&sc, &o, &fc, &rep, &e) == IMPINN_ERR_ARGUMENT);
    fc.learn = IMPINN_LEARN(IMPINN_COEF_DU);
    sc.Du = 0;
    CHECK(impinn_sfem_fit(&sc, &o, &fc, &rep, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "cannot learn Du") != NULL);
    impinn_observations_destroy(&o);
}


/* A small marching model that learns `learn`, with V observations of the cloth at t = 1, 2,
   3 (its first windows are [0, 2], [2, 5]) from a coarse SFEM at shifted coefficients. */
static impinn_pinn *inv_pinn(int learn, int attach, impinn_observations *o)
{
    static const double times[3] = {1, 2, 3};
    impinn_scene sc, truth;
    impinn_pinn_config c;
    impinn_pinn *p = NULL;
    inv_shifted(&sc, &truth);
    inv_observe(&truth, 16, 0.5, times, 3, 40, 0, 0.0, o);
    march_small_config(&c); /* test_march.c */
    c.learn = learn;
    CHECK(impinn_pinn_create(&p, &sc, &c, NULL) == IMPINN_OK);
    if (p && attach) CHECK(impinn_pinn_set_observations(p, o, NULL) == IMPINN_OK);
    return p;
}

static void inverse_pinn_coefficient_and_data_gradients_match_finite_differences(void)
{
#ifdef IMPINN_DOUBLE
    impinn_observations o;
    impinn_pinn *p = inv_pinn(IMPINN_LEARN_ALL, 1, &o);
    impinn_losses L;
    size_t n, i;
    impinn_real *w;
    double gmax = 0.0, gap = 0.0, g0[IMPINN_COEF_COUNT];
    int c;
    if (!p) return;
    w = impinn_pinn_params(p, &n);
    for (i = 0; i < n; ++i) w[i] += (impinn_real)(0.05 * sin(1.0 + (double)i)); /* a live head */
    impinn_pinn_sample(p);
    impinn_pinn_losses(p, 1, &L);
    CHECK(p->dat.n == 80 && L.data > 0); /* window 0, [0, 2], holds t = 1 and 2 */
    memcpy(g0, p->coef_g, sizeof g0);
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) { /* dL/dx, x = log c (eps: c), network fixed */
        const double keep = p->coef_x[c], g = g0[c], h = 1e-6;
        double lp = 0.0, lm = 0.0;
        int k;
        for (k = 0; k < 2; ++k) {
            p->coef_x[c] = keep + (k ? -h : h);
            impinn__coef_apply(p);
            for (i = 0; i < (size_t)p->pde.n; ++i) p->pde.F[i] = p->pool.F[p->pidx[i]];
            impinn_pinn_losses(p, 0, &L);
            if (k) lm = L.total;
            else lp = L.total;
        }
        p->coef_x[c] = keep;
        impinn__coef_apply(p);
        for (i = 0; i < (size_t)p->pde.n; ++i) p->pde.F[i] = p->pool.F[p->pidx[i]];
        CHECK_NEAR((lp - lm) / (2 * h), g, 1e-6 * (fabs(g) + 1e-3));
        CHECK(g != 0.0);
    }
    /* the weights' gradient, data term included */
    impinn_pinn_losses(p, 1, &L);
    for (i = 0; i < n; i += 7) {
        const impinn_real keep = w[i];
        const double gi = impinn_pinn_grad(p, NULL)[i], h = 1e-6;
        double lp, lm;
        w[i] = keep + (impinn_real)h;
        impinn_pinn_losses(p, 0, &L);
        lp = L.total;
        w[i] = keep - (impinn_real)h;
        impinn_pinn_losses(p, 0, &L);
        lm = L.total;
        w[i] = keep;
        impinn_pinn_losses(p, 1, &L);
        if (fabs((lp - lm) / (2 * h) - gi) > gap) gap = fabs((lp - lm) / (2 * h) - gi);
        if (fabs(gi) > gmax) gmax = fabs(gi);
    }
    CHECK(gmax > 0 && gap / gmax < 1e-5);
    impinn_pinn_destroy(p);
    impinn_observations_destroy(&o);
#endif
}

static void inverse_pinn_without_observations_learns_nothing_bit_for_bit(void)
{
    impinn_observations o1, o2;
    impinn_pinn *a = inv_pinn(0, 0, &o1), *b = inv_pinn(IMPINN_LEARN_ALL, 0, &o2);
    impinn_fit_report rep;
    size_t n, i;
    int c, same = 1;
    if (!a || !b) return;
    CHECK(impinn_pinn_train(a, 8, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_train(b, 8, NULL, NULL, NULL) == IMPINN_OK);
    for (i = 0; i < impinn_pinn_param_count(impinn_pinn_get_config(a)); ++i)
        same &= impinn_pinn_params(a, &n)[i] == impinn_pinn_params(b, &n)[i];
    CHECK(same);
    impinn_pinn_coefficients(b, &rep);
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        CHECK(rep.estimate[c] == rep.start[c]);
        CHECK(isnan(rep.spread[c])); /* no window held data */
    }
    CHECK(rep.n_history == 4); /* windows 0, 1, 2 started, and now */
    impinn_pinn_destroy(a);
    impinn_pinn_destroy(b);
    impinn_observations_destroy(&o1);
    impinn_observations_destroy(&o2);
}

static void inverse_pinn_learns_in_data_windows_and_resumes_bit_for_bit(void)
{
    const char *path = "build/tests/inv_learn.ckpt";
    impinn_observations o, other;
    impinn_pinn *a = inv_pinn(IMPINN_LEARN_ALL, 1, &o), *b = NULL;
    impinn_fit_report ra, rb;
    impinn_error e;
    size_t n, i;
    int c, same = 1;
    if (!a) return;
    CHECK(impinn_pinn_train(a, 4, NULL, NULL, NULL) == IMPINN_OK); /* into window 1 */
    CHECK(impinn_pinn_save(a, path, &e) == IMPINN_OK);
    CHECK(impinn_pinn_load(&b, path, &e) == IMPINN_OK);
    if (!b) return;
    CHECK(impinn_pinn_step(b, NULL, &e) == IMPINN_ERR_ARGUMENT); /* observations first */
    CHECK(strstr(e.message, "impinn_pinn_set_observations") != NULL);
    memset(&other, 0, sizeof other);
    CHECK(impinn_observations_parse(&other, "u,v,t,V\n0.5,0.5,1,0.2\n", 22, "x", 10, NULL) ==
          IMPINN_OK);
    CHECK(impinn_pinn_set_observations(b, &other, &e) == IMPINN_ERR_MISMATCH);
    CHECK(impinn_pinn_set_observations(b, &o, &e) == IMPINN_OK);
    CHECK(impinn_pinn_train(a, 9, NULL, NULL, NULL) == IMPINN_OK); /* across the next edge */
    CHECK(impinn_pinn_train(b, 9, NULL, NULL, NULL) == IMPINN_OK);
    impinn_pinn_coefficients(a, &ra);
    impinn_pinn_coefficients(b, &rb);
    for (i = 0; i < impinn_pinn_param_count(impinn_pinn_get_config(a)); ++i)
        same &= impinn_pinn_params(a, &n)[i] == impinn_pinn_params(b, &n)[i];
    CHECK(same);
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        CHECK(ra.estimate[c] == rb.estimate[c] && ra.start[c] == rb.start[c]);
        CHECK(ra.estimate[c] != ra.start[c]); /* the data windows moved every one */
        CHECK(ra.spread[c] == rb.spread[c] && ra.spread[c] > 0);
    }
    CHECK(impinn_scene_coef(impinn_pinn_scene(b), IMPINN_COEF_K) == ra.estimate[IMPINN_COEF_K]);
    impinn_pinn_destroy(a);
    impinn_pinn_destroy(b);
    impinn_observations_destroy(&o);
    impinn_observations_destroy(&other);
    remove(path);
}

static void inverse_pinn_refuses_learning_without_marching_and_bad_starts(void)
{
    impinn_scene sc;
    impinn_pinn_config c;
    impinn_pinn *p = NULL;
    impinn_error e;
    impinn_observations o;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    impinn_pinn_config_init_paper(&c);
    c.n_pde = 64;
    c.n_bc = c.n_ic = 16;
    c.learn = IMPINN_LEARN(IMPINN_COEF_K);
    CHECK(impinn_pinn_create(&p, &sc, &c, &e) == IMPINN_ERR_RANGE && p == NULL);
    CHECK(strstr(e.message, "pinn.learn") != NULL);
    impinn_pinn_config_init(&c);
    c.n_pde = 64;
    c.n_bc = 16;
    c.mass_slices = 4;
    c.march_pool = 256;
    c.learn = IMPINN_LEARN(IMPINN_COEF_DU);
    sc.Du = 0.0; /* log space needs > 0 */
    CHECK(impinn_pinn_create(&p, &sc, &c, &e) == IMPINN_ERR_RANGE && p == NULL);
    CHECK(strstr(e.message, "starting Du = 0") != NULL);
    c.learn = 0;
    c.march = 0;
    CHECK(impinn_pinn_create(&p, &sc, &c, &e) == IMPINN_OK);
    memset(&o, 0, sizeof o);
    CHECK(impinn_pinn_set_observations(p, &o, &e) == IMPINN_ERR_ARGUMENT);
    impinn_pinn_destroy(p);
}

/* impinn_pinn_fit's small setting: a small network on the cloth with iteration budgets (so
   a run repeats), learning k, and observations of V at t = 20 and 40 (200 random points each)
   made by a march of the same recipe at k x 0.97: the forward model's own error is then out
   of the way, and what is tested is the fit through warm-started marches. */
static void inv_pinn_fit_setup(impinn_observations *o, impinn_scene *sc, double *k_true,
                               impinn_pinn_fit_config *c)
{
    static char csv[32 + 400 * 64];
    impinn_scene truth;
    impinn_pinn *p = NULL;
    impinn_rng rng;
    size_t len;
    int i;
    CHECK(impinn_scene_init_cloth(sc, NULL) == IMPINN_OK);
    impinn_pinn_fit_config_init(c);
    march_small_config(&c->pinn); /* test_march.c */
    c->pinn.width = 24;
    c->pinn.fourier_m = 16;
    c->pinn.march_pool = 4096;
    c->pinn.march_iters = 0;
    c->learn = IMPINN_LEARN(IMPINN_COEF_K);
    c->march_iters = 400;
    c->tune_iters = 150;
    truth = *sc;
    truth.k *= 0.97;
    *k_true = truth.k;
    CHECK(impinn_scene_prepare(&truth, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_create(&p, &truth, &c->pinn, NULL) == IMPINN_OK);
    CHECK(p && impinn_pinn_march(p, 40, 0, 400, NULL, NULL, NULL) == IMPINN_OK);
    len = (size_t)snprintf(csv, sizeof csv, "u,v,t,V\n");
    impinn_rng_seed(&rng, 5);
    for (i = 0; p && i < 400; ++i) {
        double uvt[3];
        impinn_prediction y;
        uvt[0] = impinn_rng_uniform(&rng);
        uvt[1] = impinn_rng_uniform(&rng);
        uvt[2] = i < 200 ? 20 : 40;
        CHECK(impinn_pinn_predict(p, 1, uvt, 0, &y, NULL) == IMPINN_OK);
        len += (size_t)snprintf(csv + len, sizeof csv - len, "%.9f,%.9f,%g,%.9g\n", uvt[0],
                                uvt[1], uvt[2], y.V);
    }
    impinn_pinn_destroy(p);
    memset(o, 0, sizeof *o);
    CHECK(impinn_observations_parse(o, csv, len, "pinn", sc->T, NULL) == IMPINN_OK);
}

static void inverse_pinn_fit_recovers_k_from_observations_of_its_own_recipe(void)
{
    impinn_observations o;
    impinn_scene sc;
    impinn_pinn_fit_config c;
    impinn_fit_report r, r2;
    impinn_pinn *m = NULL;
    impinn_window_info w;
    impinn_error e;
    double k_true;
    inv_pinn_fit_setup(&o, &sc, &k_true, &c);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_OK);
    if (!m) {
        impinn_observations_destroy(&o);
        return;
    }
    /* the start is 3% off; the fit halves that at least (measured: 0.4%, float) */
    CHECK(fabs(r.estimate[IMPINN_COEF_K] / k_true - 1) < 0.015);
    CHECK(r.estimate[IMPINN_COEF_F0] == sc.F0 && r.spread[IMPINN_COEF_F0] == 0);
    CHECK(r.spread[IMPINN_COEF_K] > 0 && impinn__finite(r.spread[IMPINN_COEF_K]));
    CHECK(r.iterations >= 1 && r.n_history == r.iterations + 1 && r.rms > 0);
    /* 2 stages, at most 2 + 1 steps (a rejected one ends its stage), 3 marches a step (the
       reference, one column, the trial) */
    CHECK(r.solves % 3 == 0 && r.solves >= 3 * r.iterations && r.solves <= 9);
    CHECK(impinn_scene_coef(impinn_pinn_scene(m), IMPINN_COEF_K) == r.estimate[IMPINN_COEF_K]);
    CHECK(impinn_pinn_window(m, &w, &e) == IMPINN_OK && w.horizon >= 40);
    impinn_pinn_destroy(m);
    /* iteration budgets repeat bit for bit */
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r2, NULL, &e) == IMPINN_OK);
    CHECK(r2.estimate[IMPINN_COEF_K] == r.estimate[IMPINN_COEF_K] && r2.rms == r.rms);
    impinn_observations_destroy(&o);
}

/* A stop request: after `after` callback calls (after >= 0), at the first iteration after the
   first step's log line (-1), or never (-2: only counting). The log notes whether that step
   was accepted and the calls made by then; after it, iterations at a rate other than tune_lr
   are counted (the later stages' new windows, at the recipe's schedule). */
typedef struct inv_stop {
    long calls, after, calls_at_log, recipe_iters;
    int logged, accepted;
    double tune_lr, max_lr;
} inv_stop;

static int inv_stop_callback(const impinn_progress *pr, void *user)
{
    inv_stop *s = (inv_stop *)user;
    ++s->calls;
    if (s->logged && pr->losses.lr != s->tune_lr) s->recipe_iters++;
    if (s->logged && pr->losses.lr > s->max_lr) s->max_lr = pr->losses.lr;
    return s->after >= 0 ? s->calls > s->after : s->after == -1 && s->logged;
}

static void inv_stop_log(void *user, const char *line)
{
    inv_stop *s = (inv_stop *)user;
    if (!s->logged) s->accepted = strstr(line, "(rejected)") == NULL, s->calls_at_log = s->calls;
    s->logged = 1;
}

static void inv_stop_at(inv_stop *s, long after)
{
    memset(s, 0, sizeof *s);
    s->after = after;
}

static void inverse_pinn_fit_new_windows_at_the_recipe_rate_and_a_stop_returns_the_estimate_so_far(void)
{
    impinn_observations o;
    impinn_scene sc;
    impinn_pinn_fit_config c;
    impinn_fit_report r, full;
    impinn_pinn *m = NULL;
    impinn_window_info w;
    impinn_prediction y;
    impinn_error e;
    inv_stop st;
    double k_true, uvt[3] = {0.5, 0.5, 0};
    const int K = IMPINN_COEF_K;
    long W;
    memset(&w, 0, sizeof w);
    inv_pinn_fit_setup(&o, &sc, &k_true, &c);
    c.callback = inv_stop_callback, c.callback_user = &st;
    c.log_fn = inv_stop_log, c.log_user = &st;
    /* the uninterrupted fit, counting: the first step's log comes after the first march (W
       windows of 400 iterations) and three marches of W windows of 150 (reference, column,
       trial) */
    inv_stop_at(&st, -2);
    st.tune_lr = c.tune_lr;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &full, NULL, &e) == IMPINN_OK && st.logged);
    W = st.calls_at_log / 850;
    CHECK(W >= 1 && st.calls_at_log == 850 * W);
    /* the second stage's new windows train at the recipe's schedule (warm-up and decay from
       3e-3), whole windows of march_iters, not at the warm-started marches' tune_lr */
    CHECK(st.recipe_iters > 0 && st.recipe_iters % c.march_iters == 0);
    CHECK(st.max_lr > 2 * c.tune_lr);
    /* stopped in the first march: the start, no spread measured (NaN, not 0), a model */
    inv_stop_at(&st, 10);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_INTERRUPTED);
    CHECK(strstr(e.message, "stopped by the callback in stage 1") != NULL);
    CHECK(m != NULL && r.iterations == 0 && r.n_history == 1 && r.solves == 0);
    CHECK(r.estimate[K] == sc.k && r.spread[K] != r.spread[K] && r.spread[IMPINN_COEF_F0] == 0);
    CHECK(m && impinn_pinn_iteration(m) == 11); /* the 11th call stops after its iteration */
    CHECK(m && impinn_pinn_window(m, &w, &e) == IMPINN_OK && w.index == 0 && w.horizon > 0);
    uvt[2] = 0.5 * w.horizon;
    CHECK(m && impinn_pinn_predict(m, 1, uvt, 0, &y, NULL) == IMPINN_OK && impinn__finite(y.V));
    impinn_pinn_destroy(m);
    m = NULL;
    /* stopped in the Jacobian's column march, then in the trial march: the start and the first
       march's model (the step's marches are dropped); the spread is measured only once the
       column is */
    inv_stop_at(&st, 550 * W + 5);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_INTERRUPTED && m != NULL);
    CHECK(r.iterations == 0 && r.solves == 2 && r.estimate[K] == sc.k);
    CHECK(r.spread[K] != r.spread[K] && m && impinn_pinn_iteration(m) == 400 * W);
    impinn_pinn_destroy(m);
    m = NULL;
    inv_stop_at(&st, 700 * W + 5);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_INTERRUPTED && m != NULL);
    CHECK(r.iterations == 0 && r.solves == 3 && r.estimate[K] == sc.k && !st.logged);
    CHECK(r.spread[K] > 0 && impinn__finite(r.spread[K]));
    CHECK(m && impinn_pinn_iteration(m) == 400 * W);
    impinn_pinn_destroy(m);
    m = NULL;
    /* stopped after the first step: that step's estimate, bit for bit the uninterrupted
       fit's, with a measured spread */
    inv_stop_at(&st, -1);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_INTERRUPTED && m != NULL);
    CHECK(r.iterations == st.accepted && r.n_history == 1 + st.accepted);
    CHECK(r.estimate[K] == full.history[st.accepted][K]);
    CHECK(st.accepted ? r.spread[K] > 0 && impinn__finite(r.spread[K]) : 1);
    CHECK(m && impinn_pinn_window(m, &w, &e) == IMPINN_OK && w.horizon >= 20);
    CHECK(m && impinn_scene_coef(impinn_pinn_scene(m), K) == r.estimate[K]);
    impinn_pinn_destroy(m);
    impinn_observations_destroy(&o);
}

/* The smallest of the log's "step S (N iterations a window)". */
static void inv_min_iters_log(void *user, const char *line)
{
    long *least = (long *)user, n;
    const char *at = strstr(line, "), step ");
    if (at && sscanf(at, "), step %*d (%ld iterations", &n) == 1 && (*least < 0 || n < *least))
        *least = n;
}

static void inverse_pinn_fit_under_a_wall_budget_scales_its_marches_and_reports_alike(void)
{
    impinn_observations o;
    impinn_scene sc;
    impinn_pinn_fit_config c;
    impinn_fit_report r;
    impinn_pinn *m = NULL;
    impinn_window_info w;
    impinn_error e;
    double k_true;
    long least = -1;
    inv_pinn_fit_setup(&o, &sc, &k_true, &c);
    memset(&w, 0, sizeof w);
    c.seconds = 2; /* the iteration counts are then scaled to the machine, at least 10: */
    c.march_iters = c.tune_iters = 100000; /* unscaled, hours */
    c.log_fn = inv_min_iters_log, c.log_user = &least;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_OK && m != NULL);
    CHECK(least >= 10 && least < c.tune_iters / 100); /* scaled down, at least 10 */
    CHECK(r.solves % 3 == 0 && r.solves >= 3 && r.n_history == r.iterations + 1);
    CHECK(impinn__finite(r.estimate[IMPINN_COEF_K]) && r.estimate[IMPINN_COEF_K] > 0);
    CHECK(r.spread[IMPINN_COEF_K] > 0 && impinn__finite(r.spread[IMPINN_COEF_K]));
    CHECK(r.seconds > 0 && impinn__finite(r.rms));
    CHECK(m && impinn_pinn_window(m, &w, &e) == IMPINN_OK && w.horizon >= 40);
    CHECK(m && impinn_scene_coef(impinn_pinn_scene(m), IMPINN_COEF_K) == r.estimate[IMPINN_COEF_K]);
    impinn_pinn_destroy(m);
    impinn_observations_destroy(&o);
}

static void inverse_pinn_fit_refuses_what_it_cannot_fit(void)
{
    impinn_observations o;
    impinn_scene sc;
    impinn_pinn_fit_config c;
    impinn_fit_report r;
    impinn_pinn *m = NULL;
    impinn_error e;
    double k_true, T;
    inv_pinn_fit_setup(&o, &sc, &k_true, &c);
    T = sc.T;
    memset(&r, 0x5a, sizeof r);
    c.learn = 0;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_ARGUMENT && m == NULL);
    CHECK(strstr(e.message, "no coefficient to learn") != NULL);
    c.learn = IMPINN_LEARN(IMPINN_COEF_K);
    c.fd_step[IMPINN_COEF_K] = 0;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "fd_step[k]") != NULL);
    c.fd_step[IMPINN_COEF_K] = 0.01;
    c.tune_iters = 0;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_RANGE);
    c.tune_iters = 150;
    sc.T = 30; /* observations at t = 40 lie past it */
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "past the scene's T") != NULL);
    sc.T = T;
    sc.k = 0;
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "cannot learn k") != NULL);
    sc.k = 0.06;
    impinn_observations_destroy(&o);
    CHECK(impinn_observations_parse(&o, "u,v,t,V\n0.5,0.5,0,0.2\n0.2,0.5,0,0.1\n", 36, "t0",
                                    T, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "every observation is at t = 0") != NULL);
    CHECK(m == NULL && r.iterations == 0x5a5a5a5a); /* the report is untouched */
    impinn_observations_destroy(&o);
}

static void suite_inverse(void)
{
    RUN(inverse_observations_parse_sorts_by_time_and_saves_what_it_read);
    RUN(inverse_observations_with_U_read_both_species);
    RUN(inverse_every_bad_observation_file_is_refused_naming_line_and_column);
    RUN(inverse_learn_list_and_coefficients_by_name_and_range);
    RUN(inverse_observations_from_the_sfem_are_its_interpolated_fields);
    RUN(inverse_sfem_fit_recovers_shifted_coefficients_from_its_own_observations);
    RUN(inverse_sfem_fit_noise_spread_covers_the_error_of_noisy_observations);
    RUN(inverse_sfem_fit_mesh_spread_covers_the_error_against_a_finer_solver);
    RUN(inverse_sfem_fit_refuses_what_it_cannot_fit);
    RUN(inverse_pinn_coefficient_and_data_gradients_match_finite_differences);
    RUN(inverse_pinn_without_observations_learns_nothing_bit_for_bit);
    RUN(inverse_pinn_learns_in_data_windows_and_resumes_bit_for_bit);
    RUN(inverse_pinn_refuses_learning_without_marching_and_bad_starts);
    RUN(inverse_pinn_fit_recovers_k_from_observations_of_its_own_recipe);
    RUN(inverse_pinn_fit_refuses_what_it_cannot_fit);
    RUN(inverse_pinn_fit_new_windows_at_the_recipe_rate_and_a_stop_returns_the_estimate_so_far);
    RUN(inverse_pinn_fit_under_a_wall_budget_scales_its_marches_and_reports_alike);
}
