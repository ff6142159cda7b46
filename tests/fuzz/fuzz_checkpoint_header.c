/* libFuzzer harness for the checkpoint header reader alone (make fuzz): magic, CRC, version,
   configuration, counters, scene text and payload size, from memory, with no model made, so it
   runs at 10k inputs a second where tests/fuzz/fuzz_checkpoint.c (file, model, predictions,
   save and load again) runs at hundreds. Each input is read with its last 4 bytes replaced by
   the CRC-32 of the rest, so that the checks behind the CRC are reached, and, when its CRC is
   right or one time in eight, as is. Besides crashes, leaks and undefined behaviour, it stops
   (abort) on a broken contract:
     - a failure must name the source in a non-empty message and hand back no scene;
     - a success must give a configuration that passes the library's check, as many parameters
       as that configuration has, a payload inside the file, and a scene that round-trips.
   Seeds: tests/fuzz/corpus_checkpoint/ (shared with fuzz_checkpoint). */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"
#define FUZZ_NAME "fuzz_checkpoint_header"
#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);


static void fuzz_head(const uint8_t *data, size_t size)
{
    impinn__bytes b;
    impinn__ckpt_head h;
    impinn_error e;
    impinn_result r;
    b.p = (unsigned char *)malloc(size ? size : 1);
    if (!b.p) abort();
    memcpy(b.p, data, size);
    b.n = size, b.pos = 0, b.bad = 0;
    r = impinn__ckpt_head_read(&b, "fuzz", &h, &e);
    if (r != IMPINN_OK) {
        if (e.code != r || strncmp(e.message, "fuzz", 4) != 0)
            fuzz_fail("bad error record", e.message);
        if (h.scene) fuzz_fail("a failed read handed back a scene", e.message);
    } else {
        size_t n = impinn_scene_to_text(h.scene, NULL, 0);
        char *text = (char *)malloc(n + 1);
        impinn_scene *again = (impinn_scene *)malloc(sizeof *again);
        if (!text || !again) abort();
        if (impinn__check_config(&h.cfg, &e) != IMPINN_OK) fuzz_fail("configuration", e.message);
        if (h.nparams != impinn_pinn_param_count(&h.cfg) || b.pos > b.n || b.bad)
            fuzz_fail("sizes", NULL);
        impinn_scene_to_text(h.scene, text, n + 1);
        impinn_scene_init_flat(again);
        if (impinn_scene_parse(again, text, "<round trip>", &e) != IMPINN_OK)
            fuzz_fail("the scene does not round-trip", e.message);
        free(text);
        free(again);
        free(h.scene);
    }
    free(b.p);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uint8_t *fixed;
    uint32_t crc;
    if (size < 16) {
        fuzz_head(data, size);
        return 0;
    }
    fixed = fuzz_with_crc(data, size);
    crc = (uint32_t)fixed[size - 4] | (uint32_t)fixed[size - 3] << 8; /* its low bits */
    /* The input as is only when its CRC is right, or one time in eight (the CRC check itself):
       a wrong CRC stops the reader at once, and the CRC passes are most of the cost. */
    if (memcmp(fixed, data, size) == 0 || (crc & 7u) == 0) fuzz_head(data, size);
    if (memcmp(fixed, data, size) != 0) fuzz_head(fixed, size);
    free(fixed);
    return 0;
}
