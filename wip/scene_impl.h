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

/* Every key, in the order impinn_scene_to_text writes them. */
static const impinn__scene_key impinn__scene_keys[] = {
    {"wrinkle", IMPINN__SK_WRINKLE, 0},
    {"grf_sigma", IMPINN__SK_REAL, offsetof(impinn_scene, grf_sigma)},
    {"grf_length", IMPINN__SK_REAL, offsetof(impinn_scene, grf_length)},
    {"grf_modes", IMPINN__SK_INT, offsetof(impinn_scene, grf_modes)},
    {"grf_seed", IMPINN__SK_SEED, offsetof(impinn_scene, grf_seed)},
    {"sag", IMPINN__SK_REAL, offsetof(impinn_scene, sag)},
    {"Du", IMPINN__SK_REAL, offsetof(impinn_scene, Du)},
    {"Dv", IMPINN__SK_REAL, offsetof(impinn_scene, Dv)},
    {"F0", IMPINN__SK_REAL, offsetof(impinn_scene, F0)},
    {"k", IMPINN__SK_REAL, offsetof(impinn_scene, k)},
    {"T", IMPINN__SK_REAL, offsetof(impinn_scene, T)},
    {"potential_eps", IMPINN__SK_REAL, offsetof(impinn_scene, potential_eps)},
    {"potential_freq", IMPINN__SK_FREQ, 0},
    {"ic", IMPINN__SK_IC, 0},
    {"ic_amplitude", IMPINN__SK_REAL, offsetof(impinn_scene, ic_amplitude)},
    {"ic_count", IMPINN__SK_INT, offsetof(impinn_scene, ic_count)},
    {"ic_radius", IMPINN__SK_REAL, offsetof(impinn_scene, ic_radius)},
    {"ic_seed", IMPINN__SK_SEED, offsetof(impinn_scene, ic_seed)},
    {"mass_weight", IMPINN__SK_REAL, offsetof(impinn_scene, mass_weight)},
    {"mass_warmup", IMPINN__SK_INT, offsetof(impinn_scene, mass_warmup)},
};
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
    double v = strtod(tok, &end);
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
static impinn_result impinn__scene_line(impinn__scene_parser *ps, impinn__scene_where *at,
                                        const char *raw, size_t n)
{
    char buf[IMPINN__SCENE_LINE_MAX + 1], peek[64], *p, *key, *val, *eq, *hash, *end;
    char *tok[5] = {NULL, NULL, NULL, NULL, NULL};
    int ntok = 0, want, ki, i;
    const impinn__scene_key *sk;
    impinn_scene *s = ps->s;
    impinn_result r;

    at->key = NULL;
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
    if (*p == '\0') return IMPINN_OK; /* blank or comment */

    eq = strchr(p, '=');
    if (!eq) {
        impinn__scene_peek_key(p, strlen(p), peek, sizeof peek);
        at->key = peek;
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "missing '=' (expected 'key = value')");
    }
    *eq = '\0';
    key = p;
    for (end = eq; end > key && impinn__scene_space(end[-1]); --end) {}
    *end = '\0';
    if (*key == '\0') return impinn__scene_fail(at, IMPINN_ERR_PARSE, "missing key before '='");
    ki = impinn__scene_key_index(key);
    if (ki < 0) {
        at->key = key;
        for (i = 0; i < IMPINN__SCENE_NKEYS; ++i)
            if (impinn__scene_same_letters(impinn__scene_keys[i].name, key))
                return impinn__scene_fail(at, IMPINN_ERR_PARSE,
                                          "unknown key (did you mean '%s'? case matters)",
                                          impinn__scene_keys[i].name);
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "unknown key");
    }
    sk = &impinn__scene_keys[ki];
    at->key = sk->name;
    if (sk->kind != IMPINN__SK_WRINKLE && ps->key_line[ki])
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "duplicate key (first set on line %d)",
                                  ps->key_line[ki]);

    for (val = eq + 1; impinn__scene_space(*val); ++val) {}
    if (*val == '\0') return impinn__scene_fail(at, IMPINN_ERR_PARSE, "empty value");
    /* Split on whitespace; count every token, keep the first five. */
    for (p = val; *p;) {
        if (ntok < 5) tok[ntok] = p;
        ++ntok;
        while (*p && !impinn__scene_space(*p)) ++p;
        if (*p) *p++ = '\0';
        while (impinn__scene_space(*p)) ++p;
    }
    want = sk->kind == IMPINN__SK_WRINKLE ? 4 : sk->kind == IMPINN__SK_FREQ ? 2 : 1;
    if (ntok != want) {
        if (sk->kind == IMPINN__SK_WRINKLE)
            return impinn__scene_fail(at, IMPINN_ERR_PARSE,
                                      "expected 4 values (A wu wv phase), got %d", ntok);
        if (sk->kind == IMPINN__SK_FREQ)
            return impinn__scene_fail(at, IMPINN_ERR_PARSE, "expected 2 integers (p q), got %d",
                                      ntok);
        return impinn__scene_fail(at, IMPINN_ERR_PARSE, "expected 1 value, got %d", ntok);
    }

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
        if (impinn_scene_prepare(s, &e) != IMPINN_OK && impinn__scene_message_key(e.message) == ki)
            line = ps->wrinkle_line[i];
    }
    s->n_wrinkles = keep;
    return line;
}

/* Parses len bytes (a NUL among them is an error). keep_counters: keep scene->counters
   (impinn_scene_parse), or set it to NULL (impinn_scene_default: *scene may be garbage). */
static impinn_result impinn__scene_parse_n(impinn_scene *scene, const char *text, size_t len,
                                           const char *source, int keep_counters,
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
    impinn_scene_defaults(ps.s);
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
    if (r == IMPINN_OK && impinn_scene_prepare(ps.s, &perr) != IMPINN_OK) {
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

IMPINN_DEF const char *impinn_scene_default_text(void) { return impinn__default_scene_text; }

IMPINN_DEF impinn_result impinn_scene_default(impinn_scene *scene, impinn_error *err)
{
    return impinn__scene_parse_n(scene, impinn__default_scene_text,
                                 sizeof impinn__default_scene_text - 1, "<default>", 0, err);
}

IMPINN_DEF impinn_result impinn_scene_parse(impinn_scene *scene, const char *text,
                                            const char *source, impinn_error *err)
{
    return impinn__scene_parse_n(scene, text, text ? strlen(text) : 0, source, 1, err);
}

IMPINN_DEF impinn_result impinn_scene_load(impinn_scene *scene, const char *path,
                                           impinn_error *err)
{
    FILE *f;
    char *buf;
    size_t len = 0, cap = IMPINN__SCENE_FILE_MAX + 1; /* one byte more tells "too large" */
    int bad, errnum;
    impinn_result r;
    if (!scene || !path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_scene_load: %s is NULL",
                            scene ? "path" : "scene");
    f = fopen(path, "rb");
    if (!f)
        return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot open the scene file: %s", path,
                            strerror(errno));
    buf = IMPINN__CAST(char *, impinn__alloc(cap));
    if (!buf) {
        fclose(f);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
    }
    errno = 0;
    while (len < cap) {
        size_t got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (got == 0 || ferror(f) || feof(f)) break;
    }
    bad = ferror(f);
    errnum = errno;
    fclose(f);
    if (bad)
        r = impinn__fail(err, IMPINN_ERR_IO, "%s: read error: %s", path,
                         errnum ? strerror(errnum) : "unknown cause");
    else if (len > IMPINN__SCENE_FILE_MAX)
        r = impinn__fail(err, IMPINN_ERR_IO, "%s: larger than 1 MiB, not a scene file", path);
    else
        r = impinn__scene_parse_n(scene, buf, len, path, 1, err);
    IMPINN_FREE(buf);
    return r;
}

/* snprintf into a fixed buffer that keeps counting past its end. */
typedef struct impinn__textbuf {
    char *buf;
    size_t cap, len;
} impinn__textbuf;

#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 2, 3)))
#endif
static void impinn__textbuf_printf(impinn__textbuf *tb, const char *fmt, ...)
{
    va_list ap;
    int n;
    va_start(ap, fmt);
    if (tb->len < tb->cap)
        n = vsnprintf(tb->buf + tb->len, tb->cap - tb->len, fmt, ap);
    else
        n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n > 0) tb->len += (size_t)n;
}

IMPINN_DEF size_t impinn_scene_to_text(const impinn_scene *scene, char *buf, size_t cap)
{
    impinn__textbuf tb;
    const char *base = (const char *)scene;
    int i, j;
    tb.buf = buf;
    tb.cap = buf ? cap : 0;
    tb.len = 0;
    if (tb.cap) buf[0] = '\0';
    if (!scene) return 0;
    impinn__textbuf_printf(&tb, "# impinn scene (every key; 17 significant digits)\n");
    for (i = 0; i < IMPINN__SCENE_NKEYS; ++i) {
        const impinn__scene_key *sk = &impinn__scene_keys[i];
        double x;
        int n;
        uint64_t seed;
        switch (sk->kind) {
        case IMPINN__SK_REAL:
            memcpy(&x, base + sk->offset, sizeof x);
            impinn__textbuf_printf(&tb, "%s = %.17g\n", sk->name, x);
            break;
        case IMPINN__SK_INT:
            memcpy(&n, base + sk->offset, sizeof n);
            impinn__textbuf_printf(&tb, "%s = %d\n", sk->name, n);
            break;
        case IMPINN__SK_SEED:
            memcpy(&seed, base + sk->offset, sizeof seed);
            impinn__textbuf_printf(&tb, "%s = %llu\n", sk->name, (unsigned long long)seed);
            break;
        case IMPINN__SK_WRINKLE:
            for (j = 0; j < scene->n_wrinkles && j < IMPINN_MAX_WRINKLES; ++j) {
                const impinn_wrinkle *w = &scene->wrinkle[j];
                impinn__textbuf_printf(&tb, "wrinkle = %.17g %.17g %.17g %.17g\n", w->amplitude,
                                       w->freq_u, w->freq_v, w->phase);
            }
            break;
        case IMPINN__SK_FREQ:
            impinn__textbuf_printf(&tb, "potential_freq = %d %d\n", scene->potential_p,
                                   scene->potential_q);
            break;
        default:
            impinn__textbuf_printf(&tb, "ic = %s\n",
                                   scene->ic == IMPINN_IC_NOISE ? "noise" : "seeds");
            break;
        }
    }
    return tb.len;
}
