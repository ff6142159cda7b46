/* Scene text format: parsing, errors, round trip, files, effects, counters, default cloth.
   File tests read tests/scenes/ and write temporaries into build/tests/: run from the
   repository root (make test does). */

/* A temporary file name per build variant, so variants may run side by side. */
#if defined(__cplusplus)
#define SCENE_TMP_TAG "cxx"
#elif defined(__SANITIZE_ADDRESS__)
#define SCENE_TMP_TAG "asan"
#elif defined(IMPINN_STATIC)
#define SCENE_TMP_TAG "static"
#elif defined(IMPINN_DOUBLE)
#define SCENE_TMP_TAG "double"
#else
#define SCENE_TMP_TAG "float"
#endif
#define SCENE_TMP "build/tests/test_scene_" SCENE_TMP_TAG ".tmp"

static int scene_write_file(const char *path, const char *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    size_t put;
    if (!f) return 0;
    put = fwrite(data, 1, len, f);
    return fclose(f) == 0 && put == len;
}

/* Same user-facing fields (and so, after prepare, the same derived ones). */
static int scene_same_fields(const impinn_scene *a, const impinn_scene *b)
{
    int i, same = a->n_wrinkles == b->n_wrinkles;
    for (i = 0; same && i < a->n_wrinkles; ++i)
        same = memcmp(&a->wrinkle[i], &b->wrinkle[i], sizeof a->wrinkle[i]) == 0;
#define SAME_(f) (memcmp(&a->f, &b->f, sizeof a->f) == 0)
    return same && SAME_(grf_sigma) && SAME_(grf_length) && SAME_(grf_modes) &&
           SAME_(grf_seed) && SAME_(sag) && SAME_(Du) && SAME_(Dv) && SAME_(F0) && SAME_(k) &&
           SAME_(T) && SAME_(potential_eps) && SAME_(potential_p) && SAME_(potential_q) &&
           SAME_(ic) && SAME_(ic_amplitude) && SAME_(ic_count) && SAME_(ic_radius) &&
           SAME_(ic_seed) && SAME_(mass_weight) && SAME_(mass_warmup);
#undef SAME_
}

static void scene_parse_reads_keys_comments_whitespace_and_wrinkles(void)
{
    static impinn_scene s;
    impinn_error err;
    const char *text = "# a comment line\n"
                       "\n"
                       "   \t\n"
                       "wrinkle = 0.05 4 3 0.5   # first mode\n"
                       "\twrinkle=-0.02\t7.5  -2 3.25\r\n"
                       "wrinkle = 1e-2 1 1 0#no space before the comment\n"
                       "grf_sigma = 0.015\n"
                       "grf_length = 0.08\n"
                       "grf_modes = 64\n"
                       "grf_seed = 18446744073709551615\n"
                       "  sag   =   0.03   \n"
                       "Du = 3e-5\nDv = 1.5e-5\nF0 = 0.035\nk = 0.065\nT = 1500\n"
                       "potential_eps = -0.25\n"
                       "potential_freq = 3 -1\n"
                       "ic = noise\n"
                       "ic_amplitude = 0.02\nic_count = 12\nic_radius = 0.05\nic_seed = +42\n"
                       "mass_weight = 2.5\n"
                       "mass_warmup = 1e3"; /* no final newline; an integer may be 1e3 */
    CHECK(impinn_scene_parse(&s, text, "good.txt", &err) == IMPINN_OK);
    CHECK(err.code == IMPINN_OK && err.message[0] == '\0');
    CHECK(s.n_wrinkles == 3);
    CHECK(s.wrinkle[0].amplitude == 0.05 && s.wrinkle[0].freq_u == 4.0 &&
          s.wrinkle[0].freq_v == 3.0 && s.wrinkle[0].phase == 0.5);
    CHECK(s.wrinkle[1].amplitude == -0.02 && s.wrinkle[1].freq_u == 7.5 &&
          s.wrinkle[1].freq_v == -2.0 && s.wrinkle[1].phase == 3.25);
    CHECK(s.wrinkle[2].amplitude == 0.01 && s.wrinkle[2].phase == 0.0);
    CHECK(s.grf_sigma == 0.015 && s.grf_length == 0.08 && s.grf_modes == 64);
    CHECK(s.grf_seed == UINT64_MAX);
    CHECK(s.sag == 0.03);
    CHECK(s.Du == 3e-5 && s.Dv == 1.5e-5 && s.F0 == 0.035 && s.k == 0.065 && s.T == 1500.0);
    CHECK(s.potential_eps == -0.25 && s.potential_p == 3 && s.potential_q == -1);
    CHECK(s.ic == IMPINN_IC_NOISE && s.ic_amplitude == 0.02 && s.ic_count == 12);
    CHECK(s.ic_radius == 0.05 && s.ic_seed == 42);
    CHECK(s.mass_weight == 2.5 && s.mass_warmup == 1000);
    CHECK(s.effects == (IMPINN_EFFECT_WRINKLES | IMPINN_EFFECT_GRF | IMPINN_EFFECT_SAG |
                        IMPINN_EFFECT_POTENTIAL | IMPINN_EFFECT_REACTION |
                        IMPINN_EFFECT_DIFFUSION | IMPINN_EFFECT_MASS));
}

static void scene_parse_starts_from_defaults_and_keeps_counters(void)
{
    static impinn_scene s, d;
    impinn_counters c;
    impinn_error err;
    impinn_scene_init_flat(&d);
    impinn_scene_init_flat(&s);
    s.counters = &c;
    /* empty text, only comments, a UTF-8 byte order mark: all give the key defaults */
    CHECK(impinn_scene_parse(&s, "", "empty", &err) == IMPINN_OK);
    CHECK(s.counters == &c);
    s.counters = NULL;
    CHECK(memcmp(&s, &d, sizeof s) == 0);
    CHECK(impinn_scene_parse(&s, "\xEF\xBB\xBF# only a comment\n\n", NULL, &err) == IMPINN_OK);
    CHECK(memcmp(&s, &d, sizeof s) == 0);
    /* one key changes one field; the rest stay at their defaults */
    s.counters = &c;
    CHECK(impinn_scene_parse(&s, "k = 0.07", "<string>", NULL) == IMPINN_OK);
    CHECK(s.k == 0.07 && s.counters == &c);
    s.k = d.k;
    s.counters = NULL;
    CHECK(scene_same_fields(&s, &d));
}

/* Lines of exactly 1023 characters and seeds at the uint64 limit are fine. */
static void scene_parse_accepts_limits(void)
{
    static impinn_scene s;
    static char text[1100];
    impinn_error err;
    size_t n;
    strcpy(text, "Du = 1e-5 #");
    n = strlen(text);
    memset(text + n, 'x', 1023 - n);
    strcpy(text + 1023, "\nic_seed = 18446744073709551615\n");
    CHECK(impinn_scene_parse(&s, text, "limits", &err) == IMPINN_OK);
    CHECK(s.Du == 1e-5 && s.ic_seed == UINT64_MAX);
    CHECK(impinn_scene_parse(&s, "wrinkle = 10 1000 -1000 -1e6\ngrf_modes = 2048\n", "limits",
                             &err) == IMPINN_OK);
    CHECK(s.n_wrinkles == 1 && s.wrinkle[0].amplitude == 10.0 && s.grf_modes == 2048);
}

typedef struct scene_bad_case {
    const char *text;
    impinn_result code;
    int line;
    const char *key;  /* must appear as "key 'KEY': "; NULL: no key to name */
    const char *what; /* fragment of the message that says what is wrong */
} scene_bad_case;

/* Parses a bad text over a prepared scene with counters: the expected code, a message naming
   "bad.txt:LINE:", the key and the fault, and a byte-identical scene afterwards. */
static void scene_expect_failure(const char *text, size_t len, impinn_result code, int line,
                                 const char *key, const char *what)
{
    static impinn_scene s, before;
    impinn_counters c;
    impinn_error err;
    char where[64], quoted[80];
    impinn_result r;
    impinn_scene_init_cloth(&s, NULL);
    s.counters = &c;
    memcpy(&before, &s, sizeof s);
    if (len == (size_t)-1) {
        r = impinn_scene_parse(&s, text, "bad.txt", &err);
    } else { /* through a file: the text may hold NUL bytes */
        CHECK(scene_write_file(SCENE_TMP, text, len));
        r = impinn_scene_load(&s, SCENE_TMP, &err);
    }
    snprintf(where, sizeof where, "%s:%d: ", len == (size_t)-1 ? "bad.txt" : SCENE_TMP, line);
    snprintf(quoted, sizeof quoted, "key '%s': ", key ? key : "");
    if (r != code || err.code != code || !strstr(err.message, where) ||
        (key && !strstr(err.message, quoted)) || !strstr(err.message, what)) {
        char m[1400];
        snprintf(m, sizeof m, "input \"%.60s\": got %d \"%s\", want %d \"%s...%s...%s\"", text,
                 (int)r, err.message, (int)code, where, quoted, what);
        harness_report(__FILE__, __LINE__, m);
    }
    CHECK(memcmp(&s, &before, sizeof s) == 0);
    if (len != (size_t)-1) remove(SCENE_TMP);
}

static void scene_parse_errors_name_source_line_and_key(void)
{
    static const scene_bad_case cases[] = {
        {"Du = 1e-5\nfoo = 3\n", IMPINN_ERR_PARSE, 2, "foo", "unknown key"},
        {"du = 1e-5\n", IMPINN_ERR_PARSE, 1, "du", "unknown key"},
        {"\nDu 2e-5\n", IMPINN_ERR_PARSE, 2, "Du", "missing '='"},
        {"   = 5\n", IMPINN_ERR_PARSE, 1, NULL, "missing key"},
        {"k =    # nothing\n", IMPINN_ERR_PARSE, 1, "k", "empty value"},
        {"F0 = 0.04x\n", IMPINN_ERR_PARSE, 1, "F0", "'0.04x' is not a number"},
        {"T = abc\n", IMPINN_ERR_PARSE, 1, "T", "'abc' is not a number"},
        {"wrinkle = 0.1 2 3\n", IMPINN_ERR_PARSE, 1, "wrinkle", "expected 4 values"},
        {"wrinkle = 0.1 2 3 0 5\n", IMPINN_ERR_PARSE, 1, "wrinkle", "got 5"},
        {"wrinkle = 0.1 2 3 0,5\n", IMPINN_ERR_PARSE, 1, "wrinkle", "'0,5' is not a number"},
        {"potential_freq = 2\n", IMPINN_ERR_PARSE, 1, "potential_freq", "expected 2 integers"},
        {"Du = 1e-5 2e-5\n", IMPINN_ERR_PARSE, 1, "Du", "expected 1 value, got 2"},
        {"Du = nan\n", IMPINN_ERR_RANGE, 1, "Du", "not a finite number"},
        {"\n\nT = inf\n", IMPINN_ERR_RANGE, 3, "T", "not a finite number"},
        {"sag = 1e999\n", IMPINN_ERR_RANGE, 1, "sag", "not a finite number"},
        {"wrinkle = 0.1 -INF 1 0\n", IMPINN_ERR_RANGE, 1, "wrinkle", "not a finite number"},
        {"Dv = 1e-5\nDu = -1\n", IMPINN_ERR_RANGE, 2, "Du", "out of range"},
        {"grf_modes = 4096\n", IMPINN_ERR_RANGE, 1, "grf_modes", "out of range"},
        {"grf_length = 0\n", IMPINN_ERR_RANGE, 1, "grf_length", "out of range"},
        {"potential_eps = 1.5\n", IMPINN_ERR_RANGE, 1, "potential_eps", "out of range"},
        {"potential_freq = 2 5000\n", IMPINN_ERR_RANGE, 1, "potential_freq", "out of range"},
        {"ic_radius = 0.7\n", IMPINN_ERR_RANGE, 1, "ic_radius", "out of range"},
        {"ic_count = 0\n", IMPINN_ERR_RANGE, 1, "ic_count", "out of range"},
        {"T = 0\n", IMPINN_ERR_RANGE, 1, "T", "out of range"},
        {"mass_weight = -1\n", IMPINN_ERR_RANGE, 1, "mass_weight", "out of range"},
        /* the bad wrinkle is the second of three; a later bad key does not hide it */
        {"wrinkle = 0.1 2 3 0\nwrinkle = 20 1 1 0\nwrinkle = 0.1 1 1 0\nDu = -1\n",
         IMPINN_ERR_RANGE, 2, "wrinkle", "out of range"},
        {"grf_modes = 2.5\n", IMPINN_ERR_PARSE, 1, "grf_modes", "'2.5' is not an integer"},
        {"potential_freq = 2 1.5\n", IMPINN_ERR_PARSE, 1, "potential_freq", "not an integer"},
        {"mass_warmup = 1e12\n", IMPINN_ERR_RANGE, 1, "mass_warmup", "out of range"},
        {"grf_seed = -1\n", IMPINN_ERR_RANGE, 1, "grf_seed", "negative"},
        {"ic_seed = 18446744073709551616\n", IMPINN_ERR_RANGE, 1, "ic_seed", "64 bits"},
        {"grf_seed = 1.5\n", IMPINN_ERR_PARSE, 1, "grf_seed", "not a non-negative integer"},
        {"grf_seed = 0x10\n", IMPINN_ERR_PARSE, 1, "grf_seed", "not a non-negative integer"},
        {"ic = maybe\n", IMPINN_ERR_PARSE, 1, "ic", "'maybe' is not 'seeds' or 'noise'"},
        {"Du = 1e-5\n# x\nDu = 2e-5\n", IMPINN_ERR_PARSE, 3, "Du", "first set on line 1"},
        {"ic = seeds\nic = seeds\n", IMPINN_ERR_PARSE, 2, "ic", "duplicate key"},
    };
    size_t i;
    for (i = 0; i < sizeof cases / sizeof cases[0]; ++i)
        scene_expect_failure(cases[i].text, (size_t)-1, cases[i].code, cases[i].line,
                             cases[i].key, cases[i].what);
}

static void scene_parse_rejects_too_many_wrinkles_and_long_lines(void)
{
    static char text[4096];
    int i;
    text[0] = '\0';
    for (i = 0; i < IMPINN_MAX_WRINKLES + 1; ++i) strcat(text, "wrinkle = 0.01 1 2 0\n");
    scene_expect_failure(text, (size_t)-1, IMPINN_ERR_RANGE, IMPINN_MAX_WRINKLES + 1, "wrinkle",
                         "too many wrinkle lines");
    strcpy(text, "T = 10\n  Du = 1e-5 #");
    memset(text + strlen(text), 'x', 1100);
    text[7 + 1100 + 13] = '\0';
    strcat(text, "\n");
    scene_expect_failure(text, (size_t)-1, IMPINN_ERR_PARSE, 2, "Du", "longer than 1023");
}

static void scene_load_rejects_nul_byte(void)
{
    static const char text[] = "T = 10\nDu = 1e-5\0 junk\n";
    scene_expect_failure(text, sizeof text - 1, IMPINN_ERR_PARSE, 2, "Du", "NUL byte");
}

static void scene_null_arguments_are_argument_errors(void)
{
    static impinn_scene s, before;
    impinn_error err;
    impinn_scene_init_flat(&s);
    memcpy(&before, &s, sizeof s);
    CHECK(impinn_scene_parse(NULL, "Du = 1", "x", &err) == IMPINN_ERR_ARGUMENT);
    CHECK(err.code == IMPINN_ERR_ARGUMENT && strstr(err.message, "scene is NULL"));
    CHECK(impinn_scene_parse(&s, NULL, "x", &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, "text is NULL") != NULL);
    CHECK(impinn_scene_load(&s, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_scene_load(NULL, "tests/scenes/flat.txt", NULL) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_scene_init_cloth(NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_scene_to_text(NULL, NULL, 0) == 0);
    CHECK(memcmp(&s, &before, sizeof s) == 0);
}

/* to_text -> parse gives the same bytes for awkward values (thirds, -0, a subnormal, every
   wrinkle slot, the largest seed, negative frequencies), and writing again gives the same text. */
static void scene_to_text_round_trips_bit_exactly(void)
{
    static impinn_scene a, b;
    static char text1[8192], text2[8192];
    impinn_counters c;
    impinn_error err;
    size_t n1, n2;
    int i;
    CHECK(impinn_scene_init_cloth(&a, &err) == IMPINN_OK);
    n1 = impinn_scene_to_text(&a, text1, sizeof text1);
    CHECK(n1 == strlen(text1) && n1 < sizeof text1);
    impinn_scene_init_flat(&b);
    CHECK(impinn_scene_parse(&b, text1, "round", &err) == IMPINN_OK);
    CHECK(memcmp(&a, &b, sizeof a) == 0); /* derived fields and padding too */

    impinn_scene_init_flat(&a);
    a.n_wrinkles = IMPINN_MAX_WRINKLES;
    for (i = 0; i < IMPINN_MAX_WRINKLES; ++i) {
        a.wrinkle[i].amplitude = (i % 2 ? -1.0 : 1.0) / (3.0 + i);
        a.wrinkle[i].freq_u = 0.1 + 0.2 * i;
        a.wrinkle[i].freq_v = -(double)i / 7.0;
        a.wrinkle[i].phase = i == 3 ? -0.0 : i == 4 ? 4.9406564584124654e-324 : IMPINN__PI * i;
    }
    a.grf_sigma = 1.0 / 3.0;
    a.grf_length = 0.1 + 0.2;
    a.grf_modes = 2048;
    a.grf_seed = UINT64_MAX;
    a.sag = -0.0;
    a.Du = 2.2250738585072014e-308;
    a.Dv = 1e6;
    a.F0 = 0.04;
    a.k = 0.06000000000000001;
    a.T = 1e-9;
    a.potential_eps = -1.0;
    a.potential_p = -1000;
    a.potential_q = 0;
    a.ic = IMPINN_IC_NOISE;
    a.ic_amplitude = 1.0 - 1e-16;
    a.ic_count = 64;
    a.ic_radius = 0.5;
    a.ic_seed = 0;
    a.mass_weight = 1e12;
    a.mass_warmup = 1000000000;
    CHECK(impinn_scene_prepare(&a, &err) == IMPINN_OK);
    n1 = impinn_scene_to_text(&a, text1, sizeof text1);
    b.counters = &c;
    CHECK(impinn_scene_parse(&b, text1, "round", &err) == IMPINN_OK);
    CHECK(b.counters == &c);
    CHECK(scene_same_fields(&a, &b));
    CHECK(signbit(b.sag) && signbit(b.wrinkle[3].phase) && b.wrinkle[4].phase > 0.0);
    b.counters = NULL;
    CHECK(memcmp(&a, &b, sizeof a) == 0);
    n2 = impinn_scene_to_text(&b, text2, sizeof text2);
    CHECK(n1 == n2 && strcmp(text1, text2) == 0);
}

static void scene_to_text_reports_needed_length_like_snprintf(void)
{
    static impinn_scene s;
    static char full[8192], small[40];
    size_t need, n;
    impinn_scene_init_cloth(&s, NULL);
    need = impinn_scene_to_text(&s, NULL, 0);
    CHECK(need > 500);
    CHECK(impinn_scene_to_text(&s, full, sizeof full) == need && strlen(full) == need);
    memset(small, '@', sizeof small);
    n = impinn_scene_to_text(&s, small, sizeof small);
    CHECK(n == need);
    CHECK(strlen(small) == sizeof small - 1 && memcmp(small, full, sizeof small - 1) == 0);
    CHECK(impinn_scene_to_text(&s, full, need) == need && strlen(full) == need - 1);
    small[0] = '@';
    CHECK(impinn_scene_to_text(&s, small, 1) == need && small[0] == '\0');
    /* every key appears */
    CHECK(impinn_scene_to_text(&s, full, sizeof full) == need);
    {
        int i;
        for (i = 0; i < IMPINN__SCENE_NKEYS; ++i) {
            char k[40];
            snprintf(k, sizeof k, "\n%s = ", impinn__scene_keys[i].name);
            CHECK(strstr(full, k) != NULL);
        }
    }
}

static void scene_default_is_the_embedded_text_and_has_every_effect(void)
{
    static impinn_scene a, b;
    impinn_error err;
    char eff[128];
    memset(&a, 0xA5, sizeof a); /* garbage, as in an uninitialised variable */
    CHECK(impinn_scene_init_cloth(&a, &err) == IMPINN_OK);
    CHECK(a.counters == NULL);
    impinn_scene_init_flat(&b);
    CHECK(impinn_scene_parse(&b, impinn_scene_cloth_text(), "<default>", &err) == IMPINN_OK);
    CHECK(memcmp(&a, &b, sizeof a) == 0);
    /* the paper's physics and the brief's choices */
    CHECK(a.Du == 2e-5 && a.Dv == 1e-5 && a.F0 == 0.04 && a.k == 0.06 && a.T == 2000.0);
    CHECK(a.potential_eps == 0.1 && a.potential_p == 2 && a.potential_q == 2);
    CHECK(a.ic == IMPINN_IC_SEEDS && a.mass_weight == 1.0 && a.mass_warmup == 5000);
    CHECK(a.n_wrinkles >= 2 && a.grf_sigma > 0.0 && a.sag != 0.0 && a.grf_modes <= 256);
    CHECK(strcmp(impinn_scene_effects_string(&a, eff, sizeof eff),
                 "wrinkles+grf+sag+potential+reaction+diffusion+mass") == 0);
}

/* The paper's Table 2 on a 1000 x 1000 grid. n = 400 gives the same means and stds to four
   digits and extremes within 6% of n = 1000 (measured), so the test uses n = 400. */
static void default_cloth_statistics_match_paper_table2(void)
{
    static impinn_scene s;
    impinn_geometry_stats st;
    impinn_error err;
    CHECK(impinn_scene_init_cloth(&s, &err) == IMPINN_OK);
    CHECK(impinn_geometry_statistics(&s, 400, &st, &err) == IMPINN_OK);
    /* Table 2: value within +-30%; K and H extremes within a factor of 2 */
    CHECK_REL(st.z.std, 0.038, 0.3, 0.0);
    CHECK_REL(st.z.min, -0.114, 0.3, 0.0);
    CHECK_REL(st.z.max, 0.117, 0.3, 0.0);
    CHECK_REL(st.K.std, 447.77, 0.3, 0.0);
    CHECK(st.K.min < -2489.06 / 2 && st.K.min > -2489.06 * 2);
    CHECK(st.K.max > 3580.99 / 2 && st.K.max < 3580.99 * 2);
    CHECK_REL(st.H.std, 14.45, 0.3, 0.0);
    CHECK(st.H.min < -59.93 / 2 && st.H.min > -59.93 * 2);
    CHECK(st.H.max > 58.20 / 2 && st.H.max < 58.20 * 2);
    CHECK_REL(st.det_g.mean, 2.62, 0.3, 0.0);
    CHECK_REL(st.det_g.std, 1.29, 0.3, 0.0);
    CHECK_REL(st.det_g.max, 8.50, 0.3, 0.0);
    CHECK(st.det_g.min >= 1.0 && st.det_g.min < 1.01);
    CHECK_REL(st.area, 1.62, 0.3, 0.0);
    /* mean W <= sqrt(mean W^2) (Jensen): the paper's area 1.62 is at that bound */
    CHECK(st.area <= sqrt(st.det_g.mean));
}

static void scene_load_reads_example_files(void)
{
    static impinn_scene s, d;
    impinn_counters c;
    impinn_error err;
    char eff[128];
    impinn_scene_init_cloth(&d, NULL);
    impinn_scene_init_flat(&s);
    s.counters = &c;
    CHECK(impinn_scene_load(&s, "tests/scenes/cloth.txt", &err) == IMPINN_OK);
    CHECK(s.counters == &c);
    s.counters = NULL;
    CHECK(memcmp(&s, &d, sizeof s) == 0); /* the file is the embedded default, as a file */

    CHECK(impinn_scene_load(&s, "tests/scenes/flat.txt", &err) == IMPINN_OK);
    CHECK(strcmp(impinn_scene_effects_string(&s, eff, sizeof eff), "reaction+diffusion") == 0);
    CHECK(s.ic == IMPINN_IC_SEEDS && s.potential_eps == 0.0);

    CHECK(impinn_scene_load(&s, "tests/scenes/wrinkles.txt", &err) == IMPINN_OK);
    CHECK(strcmp(impinn_scene_effects_string(&s, eff, sizeof eff),
                 "wrinkles+reaction+diffusion") == 0);
    CHECK(s.n_wrinkles == 2 && s.wrinkle[1].freq_v == 6.0);

    CHECK(impinn_scene_load(&s, "tests/scenes/paper_noise.txt", &err) == IMPINN_OK);
    CHECK(s.ic == IMPINN_IC_NOISE && s.potential_eps == 0.5);
    CHECK(strcmp(impinn_scene_effects_string(&s, eff, sizeof eff),
                 "wrinkles+grf+sag+potential+reaction+diffusion+mass") == 0);

    CHECK(impinn_scene_load(&s, "tests/scenes/potential.txt", &err) == IMPINN_OK);
    CHECK(strcmp(impinn_scene_effects_string(&s, eff, sizeof eff),
                 "potential+reaction+diffusion") == 0);
    CHECK(s.potential_p == 1 && s.potential_q == 3);
}

static void scene_load_file_errors(void)
{
    static impinn_scene s, before;
    static char big[(1 << 20) + 2];
    impinn_error err;
    size_t i;
    impinn_scene_init_cloth(&s, NULL);
    memcpy(&before, &s, sizeof s);
    CHECK(impinn_scene_load(&s, "tests/scenes/no_such_file.txt", &err) == IMPINN_ERR_IO);
    CHECK(err.code == IMPINN_ERR_IO);
    CHECK(strstr(err.message, "tests/scenes/no_such_file.txt: cannot open") == err.message);
    /* a directory opens on POSIX but does not read (elsewhere it does not open) */
    CHECK(impinn_scene_load(&s, "tests/scenes", &err) == IMPINN_ERR_IO);
    CHECK(strstr(err.message, "tests/scenes: ") == err.message);
    /* exactly 1 MiB of comments is a scene; one byte more is rejected */
    for (i = 0; i < sizeof big; ++i) big[i] = (i % 64 == 63) ? '\n' : (i % 64 == 0 ? '#' : 'x');
    CHECK(scene_write_file(SCENE_TMP, big, (size_t)1 << 20));
    CHECK(impinn_scene_load(&s, SCENE_TMP, &err) == IMPINN_OK);
    CHECK(memcmp(&s, &before, sizeof s) != 0); /* it did parse: the key defaults (flat) */
    memcpy(&s, &before, sizeof s);
    CHECK(scene_write_file(SCENE_TMP, big, ((size_t)1 << 20) + 1));
    CHECK(impinn_scene_load(&s, SCENE_TMP, &err) == IMPINN_ERR_IO);
    CHECK(strstr(err.message, SCENE_TMP ": larger than 1 MiB") == err.message);
    CHECK(memcmp(&s, &before, sizeof s) == 0);
    /* a parse error in a file names the path and the line */
    CHECK(scene_write_file(SCENE_TMP, "# x\n\nDu = -2\n", 13));
    CHECK(impinn_scene_load(&s, SCENE_TMP, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, SCENE_TMP ":3: key 'Du': ") == err.message);
    CHECK(memcmp(&s, &before, sizeof s) == 0);
    remove(SCENE_TMP);
}

static void scene_effects_bits_follow_the_keys(void)
{
    static impinn_scene s;
    const unsigned rd = IMPINN_EFFECT_REACTION | IMPINN_EFFECT_DIFFUSION;
    CHECK(impinn_scene_parse(&s, "", "flat", NULL) == IMPINN_OK);
    CHECK(s.effects == rd);
    CHECK(impinn_scene_parse(&s, "potential_eps = 0\nsag = 0.1\n", "x", NULL) == IMPINN_OK);
    CHECK(s.effects == (rd | IMPINN_EFFECT_SAG));
    CHECK(impinn_scene_parse(&s, "potential_eps = 0.2\nF0 = 0\n", "x", NULL) == IMPINN_OK);
    CHECK(s.effects == rd); /* F = 0 everywhere: phi is never needed */
    CHECK(impinn_scene_parse(&s, "potential_eps = 0.2\n", "x", NULL) == IMPINN_OK);
    CHECK(s.effects == (rd | IMPINN_EFFECT_POTENTIAL));
    CHECK(impinn_scene_parse(&s, "Du = 0\nDv = 0\n", "x", NULL) == IMPINN_OK);
    CHECK(s.effects == IMPINN_EFFECT_REACTION);
    CHECK(impinn_scene_parse(&s, "wrinkle = 0 3 3 0\ngrf_sigma = 0.01\n", "x", NULL) ==
          IMPINN_OK);
    CHECK(s.effects == (rd | IMPINN_EFFECT_GRF)); /* a zero-amplitude wrinkle is no wrinkle */
    CHECK(impinn_scene_parse(&s, "mass_weight = 0.5\n", "x", NULL) == IMPINN_OK);
    CHECK(s.effects == (rd | IMPINN_EFFECT_MASS));
}

/* Absent effects cost nothing: counted evaluations on flat, wrinkle-only and eps = 0 scenes. */
static void scene_absent_effects_are_never_evaluated(void)
{
    static impinn_scene s;
    impinn_counters c;
    double h[6];
    int i;
    memset(&c, 0, sizeof c);
    impinn_scene_init_flat(&s);
    s.counters = &c;
    CHECK(impinn_scene_parse(&s, "# flat\n", "flat", NULL) == IMPINN_OK);
    for (i = 0; i < 100; ++i) impinn_height(&s, 0.01 * i, 0.3, h);
    CHECK(c.geometry == 0 && c.wrinkles == 0 && c.grf == 0 && c.sag == 0 && c.potential == 0);
    CHECK(h[0] == 0.0 && h[3] == 0.0);

    CHECK(impinn_scene_parse(&s, "wrinkle = 0.05 3 2 0\nwrinkle = 0.01 5 1 1\n", "wr", NULL) ==
          IMPINN_OK);
    CHECK(s.counters == &c);
    for (i = 0; i < 100; ++i) impinn_height(&s, 0.01 * i, 0.3, h);
    CHECK(c.geometry == 100 && c.wrinkles == 200 && c.grf == 0 && c.sag == 0);
    /* one wrinkle's z at a point, by hand: A sin(2 pi wu u + phase) cos(2 pi wv v) */
    impinn_height(&s, 0.2, 0.7, h);
    CHECK_NEAR(h[0], 0.05 * sin(2 * IMPINN__PI * 3 * 0.2) * cos(2 * IMPINN__PI * 2 * 0.7) +
                         0.01 * sin(2 * IMPINN__PI * 5 * 0.2 + 1) * cos(2 * IMPINN__PI * 0.7),
               1e-15);

    memset(&c, 0, sizeof c);
    CHECK(impinn_scene_parse(&s, "potential_eps = 0\n", "eps0", NULL) == IMPINN_OK);
    for (i = 0; i < 100; ++i) CHECK(impinn_feed_rate(&s, 0.01 * i, 0.37) == s.F0);
    CHECK(c.potential == 0);
    CHECK(impinn_scene_parse(&s, "potential_eps = 0.5\n", "eps", NULL) == IMPINN_OK);
    CHECK_NEAR(impinn_feed_rate(&s, 0.1, 0.15),
               0.04 * (1 + 0.5 * cos(4 * IMPINN__PI * 0.1) * sin(4 * IMPINN__PI * 0.15)), 1e-16);
    CHECK(c.potential == 1);
}

static void suite_scene(void)
{
    RUN(scene_parse_reads_keys_comments_whitespace_and_wrinkles);
    RUN(scene_parse_starts_from_defaults_and_keeps_counters);
    RUN(scene_parse_accepts_limits);
    RUN(scene_parse_errors_name_source_line_and_key);
    RUN(scene_parse_rejects_too_many_wrinkles_and_long_lines);
    RUN(scene_load_rejects_nul_byte);
    RUN(scene_null_arguments_are_argument_errors);
    RUN(scene_to_text_round_trips_bit_exactly);
    RUN(scene_to_text_reports_needed_length_like_snprintf);
    RUN(scene_default_is_the_embedded_text_and_has_every_effect);
    RUN(default_cloth_statistics_match_paper_table2);
    RUN(scene_load_reads_example_files);
    RUN(scene_load_file_errors);
    RUN(scene_effects_bits_follow_the_keys);
    RUN(scene_absent_effects_are_never_evaluated);
}
