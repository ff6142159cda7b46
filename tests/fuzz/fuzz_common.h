/* What the fuzz harnesses share: a contract failure that stops the fuzzer, a scene written as
   text, and an input with its last 4 bytes set to the CRC-32 of the rest (so that the checks
   behind a checkpoint's CRC are reached). Include after the implementation of impinn.h (for
   IMPINN__PRIVATE: a harness may leave a helper unused); define FUZZ_NAME first. */
#ifndef IMPINN_FUZZ_COMMON_H
#define IMPINN_FUZZ_COMMON_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

IMPINN__PRIVATE void fuzz_fail(const char *what, const char *detail)
{
    fprintf(stderr, FUZZ_NAME ": contract broken: %s (%s)\n", what, detail ? detail : "");
    abort();
}

/* The scene as text in a fresh heap buffer (the caller frees it). */
IMPINN__PRIVATE char *fuzz_text(const impinn_scene *s)
{
    size_t n = impinn_scene_to_text(s, NULL, 0);
    char *buf = (char *)malloc(n + 1);
    if (!buf) abort();
    if (impinn_scene_to_text(s, buf, n + 1) != n || strlen(buf) != n)
        fuzz_fail("impinn_scene_to_text length", NULL);
    return buf;
}

/* A heap copy of data (size >= 4) whose last 4 bytes are the CRC-32 of the rest, little-endian
   as checkpoints store it (the caller frees it). */
IMPINN__PRIVATE uint8_t *fuzz_with_crc(const uint8_t *data, size_t size)
{
    uint8_t *fixed = (uint8_t *)malloc(size);
    uint32_t crc;
    if (!fixed) abort();
    memcpy(fixed, data, size);
    crc = impinn_crc32(fixed, size - 4);
    fixed[size - 4] = (uint8_t)crc;
    fixed[size - 3] = (uint8_t)(crc >> 8);
    fixed[size - 2] = (uint8_t)(crc >> 16);
    fixed[size - 1] = (uint8_t)(crc >> 24);
    return fixed;
}

#endif
