/* libFuzzer harness for the scene parser (make fuzz; clang -fsanitize=fuzzer,address,undefined).
   Each input is given to impinn_scene_parse as text (the bytes up to the first NUL) and, one
   input in eight (by CRC: impinn_scene_load allocates 1 MiB, slow under ASan), to
   impinn_scene_load as a file under /tmp (every byte, NUL included). Besides crashes, leaks and
   undefined behaviour, it stops (abort) on a broken contract:
     - a failure must leave *scene unchanged and name the source in a non-empty message;
     - a NUL byte must make impinn_scene_load fail; without one, parse and load must agree;
     - what parses must write back as text that parses to the same text (round trip);
     - its geometry and initial condition must be finite at a few points.
   Seeds: tests/fuzz/corpus_scene/ (the scenes of tests/scenes and a few edge cases). */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"
#define FUZZ_NAME "fuzz_scene"
#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);


static void fuzz_check_error(impinn_result r, const impinn_error *e, const char *source)
{
    if (r == IMPINN_OK) return;
    if (e->code != r) fuzz_fail("err.code differs from the result", e->message);
    if (!e->message[0]) fuzz_fail("empty error message", NULL);
    if (strncmp(e->message, source, strlen(source)) != 0)
        fuzz_fail("error message does not name the source", e->message);
}

static void fuzz_check_scene(const impinn_scene *s)
{
    static const double pts[5][2] = {{0, 0}, {1, 1}, {0.5, 0.5}, {0.3, 0.7}, {1, 0}};
    char *text = fuzz_text(s), *again;
    impinn_scene *t = (impinn_scene *)malloc(sizeof *t);
    impinn_error e;
    int i;
    if (!t) abort();
    impinn_scene_init_flat(t);
    if (impinn_scene_parse(t, text, "<round trip>", &e) != IMPINN_OK)
        fuzz_fail("impinn_scene_to_text output does not parse", e.message);
    again = fuzz_text(t);
    if (strcmp(text, again) != 0) fuzz_fail("round trip changed the scene", again);
    for (i = 0; i < 5; ++i) {
        impinn_geom g;
        double U, V;
        impinn_geometry(s, pts[i][0], pts[i][1], &g);
        impinn_initial_condition(s, pts[i][0], pts[i][1], &U, &V);
        if (!impinn__finite(g.z) || !impinn__finite(g.det_g) || !impinn__finite(g.K) ||
            !impinn__finite(g.H) || !impinn__finite(g.lb_c) || !impinn__finite(g.gi11) ||
            !impinn__finite(U) || !impinn__finite(V) ||
            !impinn__finite(impinn_feed_rate(s, pts[i][0], pts[i][1])))
            fuzz_fail("non-finite geometry or initial condition of a valid scene", text);
    }
    free(again);
    free(text);
    free(t);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static impinn_scene *a, *keep, *b;
    static char path[64];
    impinn_error e1, e2;
    impinn_result r1, r2;
    char *text;
    FILE *f;
    int has_nul = memchr(data, 0, size) != NULL;
    if (!a) {
        a = (impinn_scene *)malloc(sizeof *a);
        keep = (impinn_scene *)malloc(sizeof *keep);
        b = (impinn_scene *)malloc(sizeof *b);
        if (!a || !keep || !b) abort();
        snprintf(path, sizeof path, "/tmp/impinn_fuzz_scene_%ld.txt", (long)getpid());
    }
    text = (char *)malloc(size + 1);
    if (!text) abort();
    memcpy(text, data, size);
    text[size] = '\0';

    /* parse: on failure *scene is untouched */
    impinn_scene_init_flat(a);
    a->wrinkle[3].phase = 42.0; /* a mark that the defaults do not set */
    memcpy(keep, a, sizeof *a);
    r1 = impinn_scene_parse(a, text, "fuzz", &e1);
    fuzz_check_error(r1, &e1, "fuzz");
    if (r1 != IMPINN_OK && memcmp(a, keep, sizeof *a) != 0)
        fuzz_fail("failed parse changed the scene", e1.message);
    if (r1 == IMPINN_OK) fuzz_check_scene(a);

    /* load: the same bytes as a file */
    if (impinn_crc32(data, size) % 8 != 0) {
        free(text);
        return 0;
    }
    f = fopen(path, "wb");
    if (!f || fwrite(data, 1, size, f) != size || fclose(f) != 0) abort();
    impinn_scene_init_flat(b);
    r2 = impinn_scene_load(b, path, &e2);
    fuzz_check_error(r2, &e2, path);
    if (has_nul && r2 == IMPINN_OK) fuzz_fail("a NUL byte was accepted by impinn_scene_load", NULL);
    if (!has_nul) {
        if (r1 != r2) fuzz_fail("impinn_scene_parse and impinn_scene_load disagree", e2.message);
        if (r1 == IMPINN_OK) {
            char *ta = fuzz_text(a), *tb = fuzz_text(b);
            if (strcmp(ta, tb) != 0) fuzz_fail("parse and load give different scenes", tb);
            free(ta);
            free(tb);
        }
    }
    remove(path);
    free(text);
    return 0;
}
