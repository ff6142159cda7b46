/* libFuzzer harness for the scene text parser alone (make fuzz): no file, no geometry, so it
   runs at over 10k inputs a second where tests/fuzz/fuzz_scene.c (load, random draws,
   geometry and initial condition of every scene that parses) runs at about 1k. Each input (a
   NUL in it is an error) goes to the parser behind impinn_scene_parse, with the range checks of
   impinn_scene_prepare but not its random draws (the GRF modes: 3/4 of a parse). Besides crashes, leaks and undefined behaviour, it stops
   (abort) on a broken contract:
     - a failure must leave *scene unchanged and name the source in a non-empty message;
     - what parses must write back as text that parses to the same text (round trip).
   Seeds: tests/fuzz/corpus_scene/ (shared with fuzz_scene). */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"
#define FUZZ_NAME "fuzz_scene_text"
#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);


int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static impinn_scene *flat, *a, *keep, *b;
    impinn_error e;
    impinn_result r;
    char *text;
    if (!a) { /* one flat scene, copied for each input */
        flat = (impinn_scene *)malloc(sizeof *flat);
        a = (impinn_scene *)malloc(sizeof *a);
        keep = (impinn_scene *)malloc(sizeof *keep);
        b = (impinn_scene *)malloc(sizeof *b);
        if (!flat || !a || !keep || !b) abort();
        impinn_scene_init_flat(flat);
        flat->wrinkle[3].phase = 42.0; /* a mark that the defaults do not set */
    }
    text = (char *)malloc(size + 1);
    if (!text) abort();
    memcpy(text, data, size);
    text[size] = '\0';
    memcpy(a, flat, sizeof *a);
    memcpy(keep, flat, sizeof *a);
    r = impinn__scene_parse_n(a, text, size, "fuzz", 1, 0, &e);
    if (r != IMPINN_OK) {
        if (e.code != r || !e.message[0]) fuzz_fail("bad error record", e.message);
        if (strncmp(e.message, "fuzz", 4) != 0)
            fuzz_fail("error message does not name the source", e.message);
        if (memcmp(a, keep, sizeof *a) != 0) fuzz_fail("failed parse changed the scene", e.message);
    } else {
        char *once = fuzz_text(a), *twice;
        memcpy(b, flat, sizeof *b);
        if (impinn__scene_parse_n(b, once, strlen(once), "<round trip>", 1, 0, &e) != IMPINN_OK)
            fuzz_fail("impinn_scene_to_text output does not parse", e.message);
        twice = fuzz_text(b);
        if (strcmp(once, twice) != 0) fuzz_fail("round trip changed the scene", twice);
        free(once);
        free(twice);
    }
    free(text);
    return 0;
}
