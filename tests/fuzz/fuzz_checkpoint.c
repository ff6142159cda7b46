/* libFuzzer harness for the checkpoint loader (make fuzz; clang -fsanitize=fuzzer,address,
   undefined). Each input is written to a file under /tmp and loaded with impinn_pinn_load, as
   is and, when it is long enough, once more with its last 4 bytes replaced by the CRC-32 of the
   rest, so that the checks behind the CRC (version, configuration, sizes, scene text, payload)
   are reached too. Besides crashes, leaks and undefined behaviour, it stops (abort) on a broken
   contract: a failure must return NULL and name the file; a success must give a model whose
   predictions run, that saves and loads again with the same bytes.
   One limit: a checkpoint stores the batch sizes, and a model allocates its training workspace
   when it is created, so a few hundred bytes can ask for gigabytes. Inputs whose header asks
   for more than FUZZ_MAX_WORKSPACE bytes are skipped (tests/README.md, "Limits found").
   Seeds: tests/fuzz/corpus_checkpoint/ (made by tests/fuzz/make_seeds.c). */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"
#define FUZZ_NAME "fuzz_checkpoint"
#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define FUZZ_MAX_WORKSPACE (64.0 * 1024 * 1024)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);


static int32_t fuzz_i32(const uint8_t *p)
{
    return (int32_t)((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
                     (uint32_t)p[3] << 24);
}

/* Rough bytes impinn_pinn_create allocates for the header's sizes (0 when they are invalid,
   which the loader rejects before allocating). Header: magic 8, version 4, then int32
   fourier_m, depth, width, n_pde, n_bc, n_ic, ... and from version 3 march_pool (the 19th,
   ~300 bytes a point and its geometry computed at creation). */
static double fuzz_workspace(const uint8_t *d, size_t n)
{
    double m, depth, w, pde, bc, ic, rows, cols, params, pool = 0.0;
    if (n < 12 + 6 * 4) return 0.0;
    if (n >= 12 + 19 * 4 && fuzz_i32(d + 8) >= 3 && fuzz_i32(d + 12 + 18 * 4) > 0)
        pool = 400.0 * fuzz_i32(d + 12 + 18 * 4);
    m = fuzz_i32(d + 12);
    depth = fuzz_i32(d + 16);
    w = fuzz_i32(d + 20);
    pde = fuzz_i32(d + 24);
    bc = fuzz_i32(d + 28);
    ic = fuzz_i32(d + 32);
    if (m < 1 || depth < 1 || w < 1 || pde < 1 || bc < 0 || ic < 0) return 0.0;
    rows = 5 * pde + 3 * (bc > 0 ? bc : 1) + (ic > 0 ? ic : 1) + 5 * 512;
    cols = 2 * m > w ? 2 * m : w;
    params = 2 * m * w + w + (depth - 1) * (w * w + w) + 2 * w + 2;
    return rows * (2 * m + 2 * depth * w + 6) * sizeof(impinn_real) +
           2 * rows * cols * sizeof(impinn_real) + 13 * 8 * (pde + bc + ic + 512) +
           7 * params * sizeof(impinn_real) + 3 * pde * sizeof(int) + pool;
}

static unsigned char *fuzz_read(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf;
    long len;
    if (!f || fseek(f, 0, SEEK_END) != 0 || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0)
        abort();
    buf = (unsigned char *)malloc((size_t)len + 1);
    if (!buf || fread(buf, 1, (size_t)len, f) != (size_t)len) abort();
    fclose(f);
    *n = (size_t)len;
    return buf;
}

static void fuzz_write(const char *path, const uint8_t *data, size_t size)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, 1, size, f) != size || fclose(f) != 0) abort();
}

/* A loaded model: predictions run over [0, T] (a marching model: its trained span) and are
   finite where the weights are; save, load and save again gives the same bytes. */
static void fuzz_check_model(impinn_pinn *p, const char *path)
{
    static const double uvt[9] = {0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1};
    impinn_prediction out[3];
    impinn_error e;
    impinn_pinn *q = NULL;
    char again[80];
    unsigned char *a, *b;
    size_t na, nb;
    double pts[9], T = impinn_pinn_scene(p)->T;
    impinn_window_info w;
    int i;
    if (impinn_pinn_window(p, &w, NULL) == IMPINN_OK) T = w.horizon; /* marching: trained span */
    for (i = 0; i < 9; ++i) pts[i] = uvt[i] * (i % 3 == 2 ? T : 1.0);
    if (impinn_pinn_predict(p, 3, pts, 1, out, &e) != IMPINN_OK)
        fuzz_fail("predict failed on a loaded model", e.message);
    if (impinn_pinn_save(p, path, &e) != IMPINN_OK) fuzz_fail("save failed", e.message);
    if (impinn_pinn_load(&q, path, &e) != IMPINN_OK)
        fuzz_fail("a saved checkpoint does not load", e.message);
    snprintf(again, sizeof again, "%s.again", path);
    if (impinn_pinn_save(q, again, &e) != IMPINN_OK) fuzz_fail("second save failed", e.message);
    a = fuzz_read(path, &na);
    b = fuzz_read(again, &nb);
    if (na != nb || memcmp(a, b, na) != 0) fuzz_fail("save/load/save changed the bytes", NULL);
    free(a);
    free(b);
    remove(again);
    impinn_pinn_destroy(q);
}

static void fuzz_load(const char *path, const uint8_t *data, size_t size, const char *saved)
{
    impinn_pinn *p = (impinn_pinn *)&p; /* must come back NULL on failure */
    impinn_error e;
    impinn_result r;
    fuzz_write(path, data, size);
    r = impinn_pinn_load(&p, path, &e);
    if (r != IMPINN_OK) {
        if (p != NULL) fuzz_fail("failed load did not set *out = NULL", e.message);
        if (e.code != r || !e.message[0]) fuzz_fail("bad error record", e.message);
        if (!strstr(e.message, path)) fuzz_fail("error message does not name the file", e.message);
        return;
    }
    if (!p) fuzz_fail("load succeeded without a model", NULL);
    fuzz_check_model(p, saved);
    impinn_pinn_destroy(p);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char path[64], saved[64];
    uint8_t *fixed;
    if (!path[0]) {
        snprintf(path, sizeof path, "/tmp/impinn_fuzz_ckpt_%ld.bin", (long)getpid());
        snprintf(saved, sizeof saved, "/tmp/impinn_fuzz_ckpt_%ld.out", (long)getpid());
    }
    if (fuzz_workspace(data, size) > FUZZ_MAX_WORKSPACE) return 0;
    fuzz_load(path, data, size, saved);
    if (size >= 16) {
        fixed = fuzz_with_crc(data, size);
        if (memcmp(fixed, data, size) != 0) fuzz_load(path, fixed, size, saved);
        free(fixed);
    }
    remove(path);
    remove(saved);
    return 0;
}
