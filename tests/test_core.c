/* Basics: version, error strings, RNG streams. */

static void rng_same_seed_gives_same_stream_and_known_first_values(void)
{
    impinn_rng a, b;
    int i, same = 1;
    impinn_rng_seed(&a, 42);
    impinn_rng_seed(&b, 42);
    for (i = 0; i < 1000; ++i) same &= impinn_rng_next(&a) == impinn_rng_next(&b);
    CHECK(same);
    /* splitmix64(0) first output is a published constant; pins the seeding across platforms */
    {
        uint64_t x = 0;
        CHECK(impinn__splitmix64(&x) == 0xE220A8397B1DCDAFull);
    }
}

static void rng_uniform_and_normal_have_right_moments(void)
{
    impinn_rng r;
    double s = 0, s2 = 0, n = 200000, m = 0, m2 = 0, m4 = 0;
    int i;
    impinn_rng_seed(&r, 3);
    for (i = 0; i < (int)n; ++i) {
        double u = impinn_rng_uniform(&r), g = impinn_rng_normal(&r);
        CHECK(u >= 0.0 && u < 1.0);
        s += u; s2 += u * u;
        m += g; m2 += g * g; m4 += g * g * g * g;
    }
    CHECK_NEAR(s / n, 0.5, 0.005);
    CHECK_NEAR(s2 / n - (s / n) * (s / n), 1.0 / 12.0, 0.002);
    CHECK_NEAR(m / n, 0.0, 0.01);
    CHECK_NEAR(m2 / n, 1.0, 0.02);
    CHECK_NEAR(m4 / n, 3.0, 0.1);
}

static void rng_streams_differ(void)
{
    impinn_rng a, b;
    impinn_rng_stream(&a, 5, 0);
    impinn_rng_stream(&b, 5, 1);
    CHECK(impinn_rng_next(&a) != impinn_rng_next(&b));
}

static void error_strings_are_distinct_and_version_matches(void)
{
    CHECK(strcmp(impinn_error_string(IMPINN_OK), "ok") == 0);
    CHECK(strcmp(impinn_error_string(IMPINN_ERR_NOMEM), impinn_error_string(IMPINN_ERR_IO)) != 0);
    CHECK(strcmp(impinn_version(), IMPINN_VERSION_STRING) == 0);
}

/* The version is one fact: the string is made of the three numbers, and the header's first
   line and the newest entry of its history name it. */
static void version_string_top_line_and_history_agree(void)
{
    char want[32], line[96];
    unsigned char *text = NULL;
    size_t len;
    impinn_error e;
    snprintf(want, sizeof want, "%d.%d.%d", IMPINN_VERSION_MAJOR, IMPINN_VERSION_MINOR,
             IMPINN_VERSION_PATCH);
    CHECK(strcmp(want, IMPINN_VERSION_STRING) == 0);
    CHECK(impinn__read_file("impinn.h", (size_t)1 << 24, &text, &len, &e) == IMPINN_OK);
    if (!text) return;
    snprintf(line, sizeof line, "/* impinn.h - v%s - ", want);
    CHECK(strncmp((const char *)text, line, strlen(line)) == 0);
    snprintf(line, sizeof line, "VERSION HISTORY\n     %s (", want);
    CHECK(strstr((const char *)text, line) != NULL);
    free(text);
}

/* The checkpoint layout in the manual (impinn.h, beside impinn_pinn_save) names the
   configuration fields in the order the file holds them: the field table's slots. */
static const char *core_layout_list(const char *text, const char *start, const char *end,
                                    char *out, size_t cap)
{
    const char *a = strstr(text, start), *b = a ? strstr(a, end) : NULL;
    size_t n = 0;
    if (!a || !b) return NULL;
    for (a += strlen(start); a < b && n + 1 < cap; ++a) { /* lines joined by single spaces */
        const int blank = *a == ' ' || *a == '\n';
        if (blank && (n == 0 || out[n - 1] == ' ')) continue;
        out[n++] = blank ? ' ' : *a;
    }
    while (n > 0 && out[n - 1] == ' ') --n;
    out[n] = '\0';
    return out;
}

static void checkpoint_layout_in_the_manual_lists_the_fields_in_file_order(void)
{
    const char *ints[IMPINN__PINN_INTS] = {0}, *reals[IMPINN__PINN_REALS] = {0};
    char want[2048], got[2048];
    size_t len, i, n;
    unsigned char *text = NULL;
    impinn_error e;
    CHECK(impinn__read_file("impinn.h", (size_t)1 << 24, &text, &len, &e) == IMPINN_OK);
    if (!text) return;
#define CORE_I(f, slot) ints[slot] = #f;
#define CORE_E(f, slot) ints[slot] = #f;
#define CORE_D(f, slot) reals[slot] = #f;
#define CORE_FIELD(kind, f, def, paper, lo, hi, slot, since) CORE_##kind(f, slot)
    IMPINN__PINN_FIELDS(CORE_FIELD)
#undef CORE_FIELD
#undef CORE_I
#undef CORE_E
#undef CORE_D
    for (n = 0, i = 0; i < IMPINN__PINN_INTS; ++i)
        n += (size_t)snprintf(want + n, sizeof want - n, "%s%s", i ? ", " : "", ints[i]);
    CHECK(core_layout_list((const char *)text, "24 x i32: ", "\n     208", got, sizeof got));
    CHECK(IMPINN__PINN_INTS == 24 && strcmp(got, want) == 0);
    for (n = 0, i = 0; i < IMPINN__PINN_REALS; ++i)
        n += (size_t)snprintf(want + n, sizeof want - n, "%s%s", i ? ", " : "", reals[i]);
    CHECK(core_layout_list((const char *)text, "26 x f64: ", "\n     8       u64 seed", got,
                           sizeof got));
    CHECK(IMPINN__PINN_REALS == 26 && strcmp(got, want) == 0);
    free(text);
}

static void make_dirs_creates_nested_folders_and_reports_failures(void)
{
    impinn_error e;
    FILE *f;
    CHECK(impinn_make_dirs("build/tests/dirs_a/b/c", &e) == IMPINN_OK);
    f = fopen("build/tests/dirs_a/b/c/x.txt", "w");
    CHECK(f != NULL);
    if (f) fclose(f);
    CHECK(impinn_make_dirs("build/tests/dirs_a/b/c", &e) == IMPINN_OK); /* exists: fine */
    CHECK(impinn_make_dirs("", &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_make_dirs("build/tests/dirs_a/b/c/x.txt/d", &e) == IMPINN_ERR_IO);
    CHECK(strstr(e.message, "x.txt/d") != NULL);
    remove("build/tests/dirs_a/b/c/x.txt");
}

static void suite_core(void)
{
    RUN(make_dirs_creates_nested_folders_and_reports_failures);
    RUN(checkpoint_layout_in_the_manual_lists_the_fields_in_file_order);
    RUN(version_string_top_line_and_history_agree);
    RUN(rng_same_seed_gives_same_stream_and_known_first_values);
    RUN(rng_uniform_and_normal_have_right_moments);
    RUN(rng_streams_differ);
    RUN(error_strings_are_distinct_and_version_matches);
}
