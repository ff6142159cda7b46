/* Output: CRC-32, Adler-32, PNG, colormap, heat maps, SVG plots, VTK, atomic failures.
   Files go to build/tests/out_* (the Makefile creates build/tests). The PNG checks decode with
   their own chunk walker, bitwise CRC and an inflater written from RFC 1951, independent of the
   writer; tests/cli.sh also decodes a movie with Python's zlib where Python exists. */

/* ---- helpers */

static unsigned char *out_read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf;
    long n;
    *len = 0;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = (unsigned char *)malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) == (size_t)n) {
        buf[n] = 0;
        *len = (size_t)n;
    } else {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    return buf;
}

static int out_exists(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f) fclose(f);
    return f != NULL;
}

static int out_tmp_exists(const char *path)
{
    char tmp[1100];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    return out_exists(tmp);
}

/* CRC-32 one bit at a time, straight from the definition (reflected 0xEDB88320). */
static uint32_t out_crc_bitwise(const unsigned char *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    size_t i;
    int k;
    for (i = 0; i < n; ++i) {
        c ^= p[i];
        for (k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
    }
    return c ^ 0xFFFFFFFFu;
}

static uint32_t out_adler_naive(const unsigned char *p, size_t n)
{
    uint32_t a = 1, b = 0;
    size_t i;
    for (i = 0; i < n; ++i) {
        a = (a + p[i]) % 65521u;
        b = (b + a) % 65521u;
    }
    return (b << 16) | a;
}

static uint32_t out_be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

/* ---- An inflater written from RFC 1951 alone (stored, fixed and dynamic blocks), to check
   the writer's deflate independently of it. */

typedef struct out_bits {
    const unsigned char *p;
    size_t n, pos; /* pos counts bits */
    int bad;       /* read past the end */
} out_bits;

static unsigned out_getbits(out_bits *b, int k)
{
    unsigned v = 0;
    int i;
    for (i = 0; i < k; ++i, ++b->pos) {
        if (b->pos / 8 >= b->n) {
            b->bad = 1;
            return 0;
        }
        v |= (unsigned)((b->p[b->pos / 8] >> (b->pos % 8)) & 1u) << i;
    }
    return v;
}

/* A canonical Huffman code from code lengths (RFC 1951 3.2.2), decoded bit by bit. */
typedef struct out_huff {
    int count[16];   /* codes of each length */
    int symbol[320]; /* symbols in canonical order */
} out_huff;

static void out_huff_make(out_huff *h, const int *len, int n)
{
    int offs[16], i;
    memset(h->count, 0, sizeof h->count);
    for (i = 0; i < n; ++i) h->count[len[i]]++;
    h->count[0] = 0;
    offs[1] = 0;
    for (i = 1; i < 15; ++i) offs[i + 1] = offs[i] + h->count[i];
    for (i = 0; i < n; ++i)
        if (len[i]) h->symbol[offs[len[i]]++] = i;
}

static int out_huff_decode(out_bits *b, const out_huff *h)
{
    int code = 0, first = 0, index = 0, l;
    for (l = 1; l < 16; ++l) {
        code |= (int)out_getbits(b, 1);
        if (b->bad) return -1;
        if (code - first < h->count[l]) return h->symbol[index + code - first];
        index += h->count[l];
        first = (first + h->count[l]) << 1;
        code <<= 1;
    }
    return -1;
}

/* Inflate the zlib stream z[0..n) into raw (cap bytes), check its header and Adler-32; returns
   the bytes out, or (size_t)-1 when the stream is bad. blocks[BTYPE] counts the blocks. */
static size_t out_inflate_zlib(const unsigned char *z, size_t n, unsigned char *raw, size_t cap,
                               int blocks[4])
{
    static const int lbase[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                  31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
    static const int lext[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    static const int dbase[30] = {1,    2,    3,    4,    5,    7,     9,     13,    17,  25,
                                  33,   49,   65,   97,   129,  193,   257,   385,   513, 769,
                                  1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
    static const int dext[30] = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
    static const int order[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
    out_bits b;
    size_t got = 0;
    int last = 0;
    if (n < 6 || (z[0] & 15) != 8 || (z[0] >> 4) > 7 || ((unsigned)z[0] * 256u + z[1]) % 31u != 0 ||
        (z[1] & 32))
        return (size_t)-1;
    b.p = z + 2, b.n = n - 6, b.pos = 0, b.bad = 0;
    while (!last) {
        int type, lens[320], i;
        out_huff lit, dist;
        last = (int)out_getbits(&b, 1);
        type = (int)out_getbits(&b, 2);
        blocks[type]++;
        if (type == 0) {
            size_t at = (b.pos + 7) / 8, len;
            if (at + 4 > b.n) return (size_t)-1;
            len = b.p[at] | (size_t)b.p[at + 1] << 8;
            if ((b.p[at + 2] | (size_t)b.p[at + 3] << 8) != (~len & 0xFFFFu) ||
                at + 4 + len > b.n || got + len > cap)
                return (size_t)-1;
            memcpy(raw + got, b.p + at + 4, len);
            got += len;
            b.pos = 8 * (at + 4 + len);
            continue;
        }
        if (type == 1) {
            for (i = 0; i < 288; ++i) lens[i] = i < 144 ? 8 : i < 256 ? 9 : i < 280 ? 7 : 8;
            out_huff_make(&lit, lens, 288);
            for (i = 0; i < 30; ++i) lens[i] = 5;
            out_huff_make(&dist, lens, 30);
        } else if (type == 2) {
            int nlen = (int)out_getbits(&b, 5) + 257, ndist = (int)out_getbits(&b, 5) + 1;
            int ncode = (int)out_getbits(&b, 4) + 4, cl[19] = {0};
            out_huff clh;
            for (i = 0; i < ncode; ++i) cl[order[i]] = (int)out_getbits(&b, 3);
            out_huff_make(&clh, cl, 19);
            for (i = 0; i < nlen + ndist;) {
                int sym = out_huff_decode(&b, &clh), rep = 0, val = 0;
                if (sym < 0) return (size_t)-1;
                if (sym < 16) {
                    lens[i++] = sym;
                    continue;
                }
                if (sym == 16) {
                    if (i == 0) return (size_t)-1;
                    val = lens[i - 1], rep = 3 + (int)out_getbits(&b, 2);
                } else if (sym == 17) {
                    rep = 3 + (int)out_getbits(&b, 3);
                } else {
                    rep = 11 + (int)out_getbits(&b, 7);
                }
                if (i + rep > nlen + ndist) return (size_t)-1;
                while (rep-- > 0) lens[i++] = val;
            }
            out_huff_make(&lit, lens, nlen);
            out_huff_make(&dist, lens + nlen, ndist);
        } else {
            return (size_t)-1;
        }
        for (;;) {
            int sym = out_huff_decode(&b, &lit), len, d;
            size_t back;
            if (sym < 0 || b.bad) return (size_t)-1;
            if (sym < 256) {
                if (got >= cap) return (size_t)-1;
                raw[got++] = (unsigned char)sym;
                continue;
            }
            if (sym == 256) break;
            if (sym > 285) return (size_t)-1;
            len = lbase[sym - 257] + (int)out_getbits(&b, lext[sym - 257]);
            d = out_huff_decode(&b, &dist);
            if (d < 0 || d > 29) return (size_t)-1;
            back = (size_t)dbase[d] + out_getbits(&b, dext[d]);
            if (back > got || got + (size_t)len > cap) return (size_t)-1;
            for (; len > 0; --len, ++got) raw[got] = raw[got - back];
        }
    }
    if (b.bad || (b.pos + 7) / 8 != b.n) return (size_t)-1;
    return out_be32(z + n - 4) == out_adler_naive(raw, got) ? got : (size_t)-1;
}

/* What a PNG file decoded to; every flag must end up 1. */
typedef struct out_png {
    int w, h, signature_ok, crcs_ok, ihdr_ok, iend_ok, zlib_ok, adler_ok, filters_ok;
    int blocks[4];      /* deflate blocks of each BTYPE: 0 stored, 1 fixed, 2 dynamic codes */
    unsigned char *rgb; /* w * h * 3, malloc'ed */
} out_png;

static void out_png_decode(const char *path, out_png *png)
{
    static const unsigned char sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    size_t len, pos = 8, idat_len = 0, raw_len, row, i;
    unsigned char *file = out_read_file(path, &len), *idat = NULL, *raw = NULL;
    memset(png, 0, sizeof *png);
    if (!file || len < 8) goto done;
    png->signature_ok = memcmp(file, sig, 8) == 0;
    png->crcs_ok = 1;
    idat = (unsigned char *)malloc(len);
    while (pos + 12 <= len) {
        uint32_t n = out_be32(file + pos);
        const unsigned char *type = file + pos + 4, *data = file + pos + 8;
        if (pos + 12 + n > len) {
            png->crcs_ok = 0;
            break;
        }
        if (out_crc_bitwise(type, 4 + (size_t)n) != out_be32(data + n)) png->crcs_ok = 0;
        if (memcmp(type, "IHDR", 4) == 0 && n == 13) {
            png->w = (int)out_be32(data);
            png->h = (int)out_be32(data + 4);
            png->ihdr_ok = data[8] == 8 && data[9] == 2 && !data[10] && !data[11] && !data[12];
        } else if (memcmp(type, "IDAT", 4) == 0) {
            memcpy(idat + idat_len, data, n);
            idat_len += n;
        } else if (memcmp(type, "IEND", 4) == 0) {
            png->iend_ok = n == 0 && pos + 12 == len;
        }
        pos += 12 + n;
    }
    if (!png->ihdr_ok || png->w < 1 || png->h < 1 || idat_len < 6) goto done;
    /* zlib: CMF = deflate with window <= 32 KiB, (CMF * 256 + FLG) % 31 == 0, no dictionary. */
    row = 1 + 3 * (size_t)png->w;
    raw = (unsigned char *)malloc(row * (size_t)png->h + 1);
    raw_len = out_inflate_zlib(idat, idat_len, raw, row * (size_t)png->h, png->blocks);
    png->zlib_ok = png->adler_ok = raw_len == row * (size_t)png->h;
    if (!png->zlib_ok) goto done;
    png->rgb = (unsigned char *)malloc(3 * (size_t)png->w * png->h);
    png->filters_ok = 1;
    for (i = 0; i < (size_t)png->h; ++i) {
        if (raw[i * row] != 0) png->filters_ok = 0;
        memcpy(png->rgb + i * (row - 1), raw + i * row + 1, row - 1);
    }
done:
    free(file);
    free(idat);
    free(raw);
}

static int out_png_all_ok(const out_png *p)
{
    return p->signature_ok && p->crcs_ok && p->ihdr_ok && p->iend_ok && p->zlib_ok &&
           p->adler_ok && p->filters_ok && p->rgb;
}

static const unsigned char *out_pixel(const out_png *p, int x, int y)
{
    return p->rgb + 3 * ((size_t)y * p->w + x);
}

static int out_same_rgb(const unsigned char *a, const unsigned char *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

static int out_count(const char *hay, const char *needle)
{
    int n = 0;
    size_t k = strlen(needle);
    for (hay = strstr(hay, needle); hay; hay = strstr(hay + k, needle)) n++;
    return n;
}

/* sRGB relative luminance (Rec. 709 weights of the linearised channels). */
static double out_luminance(const unsigned char c[3])
{
    double y = 0.0, w[3] = {0.2126, 0.7152, 0.0722};
    int k;
    for (k = 0; k < 3; ++k) {
        double v = c[k] / 255.0;
        v = v <= 0.04045 ? v / 12.92 : pow((v + 0.055) / 1.055, 2.4);
        y += w[k] * v;
    }
    return y;
}

/* ---- checksums */

static void crc32_and_adler32_match_published_check_values(void)
{
    const char *fox = "The quick brown fox jumps over the lazy dog";
    static unsigned char buf[100000];
    uint32_t x = 12345, part;
    size_t i;
    CHECK(impinn_crc32("123456789", 9) == 0xCBF43926u);
    CHECK(impinn_crc32(fox, strlen(fox)) == 0x414FA339u);
    CHECK(impinn_crc32(NULL, 0) == 0u);
    CHECK(impinn__adler32(1, "Wikipedia", 9) == 0x11E60398u);
    CHECK(impinn__adler32(1, NULL, 0) == 1u);
    for (i = 0; i < sizeof buf; ++i) {
        x = x * 1103515245u + 12345u;
        buf[i] = (unsigned char)(x >> 16);
    }
    CHECK(impinn_crc32(buf, 10007) == out_crc_bitwise(buf, 10007));
    part = impinn_crc32(buf, 4321);
    CHECK(impinn_crc32_update(part, buf + 4321, 10007 - 4321) == impinn_crc32(buf, 10007));
    /* more than one 5552-byte reduction run, and all-0xFF bytes (largest sums) */
    CHECK(impinn__adler32(1, buf, sizeof buf) == out_adler_naive(buf, sizeof buf));
    memset(buf, 255, sizeof buf);
    CHECK(impinn__adler32(1, buf, sizeof buf) == out_adler_naive(buf, sizeof buf));
    CHECK(impinn__adler32(impinn__adler32(1, buf, 7000), buf + 7000, 3000) ==
          out_adler_naive(buf, 10000));
}

/* ---- PNG */

static void png_writes_valid_chunks_that_decode_to_the_exact_pixels(void)
{
    /* Random pixels do not compress, so they are stored: 37 x 23 fits one stored block,
       200 x 150 (90150 raw bytes) needs two. */
    static const int sizes[2][2] = {{37, 23}, {200, 150}};
    int s;
    for (s = 0; s < 2; ++s) {
        int w = sizes[s][0], h = sizes[s][1];
        size_t n = 3 * (size_t)w * h, i;
        unsigned char *rgb = (unsigned char *)malloc(n);
        impinn_error err;
        out_png png;
        const char *path = "build/tests/out_png_exact.png";
        uint32_t x = 99u + (uint32_t)s;
        for (i = 0; i < n; ++i) {
            x = x * 1664525u + 1013904223u;
            rgb[i] = (unsigned char)(x >> 24);
        }
        CHECK(impinn_png_write_rgb(path, w, h, rgb, &err) == IMPINN_OK);
        CHECK(err.code == IMPINN_OK && err.message[0] == '\0');
        CHECK(!out_tmp_exists(path));
        out_png_decode(path, &png);
        CHECK(out_png_all_ok(&png));
        CHECK(png.signature_ok && png.crcs_ok && png.adler_ok);
        CHECK(png.w == w && png.h == h);
        CHECK(png.blocks[0] == (s == 0 ? 1 : 2) && png.blocks[1] == 0);
        CHECK(png.rgb && memcmp(png.rgb, rgb, n) == 0);
        free(png.rgb);
        free(rgb);
    }
}

/* impinn__deflate against the independent inflater on inputs that reach every length and
   distance code: runs, repeats just inside the 32 KiB window, random bytes (9-bit literals). */
static void deflate_round_trips_every_length_and_distance_code(void)
{
    enum { N = 200000 };
    unsigned char *in = (unsigned char *)malloc(N), *z = (unsigned char *)malloc(N + 6);
    unsigned char *back = (unsigned char *)malloc(N);
    long *chains = (long *)malloc(sizeof(long) * (32768 + 32768));
    uint32_t x = 12345u;
    size_t i = 0, zn, got;
    int blocks[4] = {0, 0, 0, 0}, len = 3;
    while (i < N) { /* random stretches, then a copy of len bytes from d back, len = 3..300 */
        size_t k, d = (x >> 8) % (i < 32768 ? (i ? i : 1) : 32768) + 1;
        for (k = 0; k < 40 && i < N; ++k, ++i) {
            x = x * 1664525u + 1013904223u;
            in[i] = (unsigned char)(x >> 24);
        }
        for (k = 0; k < (size_t)len && i < N; ++k, ++i) in[i] = d <= i ? in[i - d] : 0;
        len = len == 300 ? 3 : len + 1;
    }
    memset(in + N - 70000, 7, 60000); /* a long run: 258-byte matches at distance 1 */
    z[0] = 0x78, z[1] = 0x01;
    zn = impinn__deflate(in, N, z + 2, N, chains, chains + 32768);
    CHECK(zn > 0 && zn < N / 2);
    if (zn > 0) {
        impinn__be32(z + 2 + zn, impinn__adler32(1, in, N));
        got = out_inflate_zlib(z, zn + 6, back, N, blocks);
        CHECK(got == N && memcmp(back, in, N) == 0);
        CHECK(blocks[1] == 1 && blocks[0] == 0 && blocks[2] == 0);
    }
    /* random bytes do not fit in as many bytes: 0, so the caller stores them */
    for (i = 0; i < 5000; ++i) {
        x = x * 1664525u + 1013904223u;
        in[i] = (unsigned char)(x >> 24);
    }
    CHECK(impinn__deflate(in, 5000, z, 5000, chains, chains + 32768) == 0);
    free(in), free(z), free(back), free(chains);
}

/* A picture of repeated cells, as heat maps are, is written with fixed-code deflate, decodes to
   the exact pixels and takes a small fraction of the stored size; a 1 x 1 image, which deflate
   cannot shrink, is stored. */
static void png_of_repeated_cells_is_deflated_and_decodes_to_the_exact_pixels(void)
{
    enum { W = 300, H = 200 };
    static unsigned char rgb[W * H * 3];
    const char *path = "build/tests/out_png_cells.png";
    uint32_t x = 7u;
    size_t len;
    unsigned char *file;
    out_png png;
    impinn_error err;
    int i, j, c;
    for (j = 0; j < H; ++j)
        for (i = 0; i < W; ++i)
            for (c = 0; c < 3; ++c) {
                uint32_t cell = (uint32_t)((j / 8) * 64 + (i / 8) * 3 + c) * 2654435761u;
                x = x * 1664525u + 1013904223u;
                rgb[3 * (j * W + i) + c] = (unsigned char)(j < 190 ? cell >> 24 : x >> 24);
            }
    CHECK(impinn_png_write_rgb(path, W, H, rgb, &err) == IMPINN_OK);
    out_png_decode(path, &png);
    CHECK(out_png_all_ok(&png));
    CHECK(png.blocks[1] == 1 && png.blocks[0] == 0);
    CHECK(png.rgb && memcmp(png.rgb, rgb, sizeof rgb) == 0);
    free(png.rgb);
    file = out_read_file(path, &len);
    CHECK(file && len < (size_t)(W * H * 3) / 5); /* 10 random rows bound it */
    free(file);
    CHECK(impinn_png_write_rgb(path, 1, 1, rgb, &err) == IMPINN_OK);
    out_png_decode(path, &png);
    CHECK(out_png_all_ok(&png) && png.blocks[0] == 1 && png.blocks[1] == 0);
    CHECK(png.rgb && memcmp(png.rgb, rgb, 3) == 0);
    free(png.rgb);
}

static void png_rejects_bad_arguments_without_leaving_a_file(void)
{
    unsigned char rgb[12] = {0};
    impinn_error err;
    const char *path = "build/tests/out_png_bad.png";
    remove(path);
    CHECK(impinn_png_write_rgb(path, 0, 2, rgb, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, path) != NULL);
    CHECK(impinn_png_write_rgb(path, 2, -1, rgb, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_png_write_rgb(path, 2, 2, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_png_write_rgb(path, 100000, 100000, rgb, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_png_write_rgb(NULL, 2, 2, rgb, NULL) == IMPINN_ERR_ARGUMENT);
    CHECK(!out_exists(path) && !out_tmp_exists(path));
}

/* ---- colour map */

static void colormap_is_viridis_with_increasing_luminance(void)
{
    /* Entries of matplotlib's 256-entry viridis table (x 255), t = index / 255. */
    static const double ref[5][4] = {{37, 69.90, 50.93, 127.22},
                                     {64, 58.58, 82.20, 139.16},
                                     {128, 32.53, 144.57, 140.39},
                                     {192, 94.15, 201.17, 97.64},
                                     {211, 139.11, 213.70, 70.28}};
    unsigned char c[3], d[3];
    double prev = -1.0, worst_drop = 0.0;
    int k, strict = 1;
    impinn_colormap(0.0, c);
    CHECK(c[0] == 0x44 && c[1] == 0x01 && c[2] == 0x54);
    impinn_colormap(1.0, c);
    CHECK(c[0] == 0xFD && c[1] == 0xE7 && c[2] == 0x25);
    for (k = 0; k < 5; ++k) {
        impinn_colormap(ref[k][0] / 255.0, c);
        CHECK_NEAR(c[0], ref[k][1], 1.5);
        CHECK_NEAR(c[1], ref[k][2], 1.5);
        CHECK_NEAR(c[2], ref[k][3], 1.5);
    }
    impinn_colormap(-3.0, c);
    impinn_colormap(0.0, d);
    CHECK(out_same_rgb(c, d));
    impinn_colormap(7.0, c);
    impinn_colormap(1.0, d);
    CHECK(out_same_rgb(c, d));
    impinn_colormap(HUGE_VAL, c);
    CHECK(out_same_rgb(c, d));
    impinn_colormap(-HUGE_VAL, c);
    impinn_colormap(0.0, d);
    CHECK(out_same_rgb(c, d));
    impinn_colormap(NAN, c);
    CHECK(c[0] == 255 && c[1] == 0 && c[2] == 255);
    /* Luminance rises strictly over 64 steps; at 1001 steps 8-bit rounding may dip a hair. */
    for (k = 0; k < 64; ++k) {
        double y;
        impinn_colormap(k / 63.0, c);
        y = out_luminance(c);
        if (!(y > prev)) strict = 0;
        prev = y;
    }
    CHECK(strict);
    prev = 0.0;
    for (k = 0; k <= 1000; ++k) {
        double y;
        impinn_colormap(k / 1000.0, c);
        y = out_luminance(c);
        if (k > 0 && prev - y > worst_drop) worst_drop = prev - y;
        prev = y;
    }
    CHECK(worst_drop < 1e-3);
}

static void field_range_ignores_nan_and_inf(void)
{
    double f[6] = {2.0, NAN, -HUGE_VAL, -1.5, HUGE_VAL, 7.25}, lo = 9, hi = 9;
    CHECK(impinn_field_range(f, 6, &lo, &hi) == 3);
    CHECK(lo == -1.5 && hi == 7.25);
    CHECK(impinn_field_range(f + 1, 2, &lo, &hi) == 0);
    CHECK(lo == 0.0 && hi == 0.0);
    CHECK(impinn_field_range(NULL, 0, NULL, NULL) == 0);
}

/* ---- heat maps */

static void heatmap_of_a_ramp_puts_the_end_colours_at_the_right_corners(void)
{
    enum { NX = 8, NY = 4 };
    double f[NX * NY];
    unsigned char c0[3], c1[3], c2[3], c3[3], ink = 0;
    const char *path = "build/tests/out_heat.png";
    impinn__heat_layout L;
    impinn_error err;
    out_png png;
    int i, j, x, y, dark = 0;
    /* f = u + 2 v with u = i / 7, v = j / 3: corners 0 (u=0,v=0), 1, 2, 3 (u=1,v=1). */
    for (j = 0; j < NY; ++j)
        for (i = 0; i < NX; ++i) f[j * NX + i] = i / (double)(NX - 1) + 2.0 * j / (NY - 1);
    CHECK(impinn_heatmap_write(path, f, NX, NY, 0.0, 0.0, "ramp u+2v", &err) == IMPINN_OK);
    out_png_decode(path, &png);
    CHECK(out_png_all_ok(&png));
    CHECK(impinn__heat_layout_make(NX, NY, 1, &L));
    CHECK(L.sx == 32 && L.sy == 64 && L.map_w == 256 && L.map_h == 256);
    CHECK(png.w == L.width && png.h == L.height);
    if (!out_png_all_ok(&png) || png.w != L.width || png.h != L.height) {
        free(png.rgb);
        return;
    }
    impinn_colormap(0.0, c0);
    impinn_colormap(1.0 / 3.0, c1);
    impinn_colormap(2.0 / 3.0, c2);
    impinn_colormap(1.0, c3);
    CHECK(out_same_rgb(out_pixel(&png, L.map_x, L.map_y + L.map_h - 1), c0)); /* bottom-left */
    CHECK(out_same_rgb(out_pixel(&png, L.map_x + L.map_w - 1, L.map_y + L.map_h - 1), c1));
    CHECK(out_same_rgb(out_pixel(&png, L.map_x, L.map_y), c2)); /* top-left: v = 1 */
    CHECK(out_same_rgb(out_pixel(&png, L.map_x + L.map_w - 1, L.map_y), c3));
    /* Pixel repetition: a cell is a constant sx x sy block, its neighbour differs. */
    CHECK(out_same_rgb(out_pixel(&png, L.map_x + L.sx - 1, L.map_y + L.sy - 1), c2));
    CHECK(!out_same_rgb(out_pixel(&png, L.map_x + L.sx, L.map_y), c2));
    CHECK(!out_same_rgb(out_pixel(&png, L.map_x, L.map_y + L.sy), c2));
    /* The bar runs from the t = 1 colour at the top to t = 0 at the bottom. */
    CHECK(out_same_rgb(out_pixel(&png, L.bar_x + L.bar_w / 2, L.map_y), c3));
    CHECK(out_same_rgb(out_pixel(&png, L.bar_x + L.bar_w / 2, L.map_y + L.map_h - 1), c0));
    /* Labels and title are drawn in dark ink. */
    for (y = L.map_y - 8; y < L.map_y + 8; ++y)
        for (x = L.label_x; x < L.label_x + 20; ++x) dark += out_pixel(&png, x, y)[0] < 64;
    CHECK(dark > 10);
    for (y = L.title_y; y < L.title_y + 14; ++y)
        for (x = L.map_x; x < L.map_x + 60; ++x) ink |= out_pixel(&png, x, y)[0] < 64;
    CHECK(ink);
    free(png.rgb);

    /* Explicit range: NaN is magenta, values above hi clamp to the top colour. */
    f[0] = NAN;
    f[NX - 1] = 100.0;
    CHECK(impinn_heatmap_write(path, f, NX, NY, 0.0, 3.0, NULL, &err) == IMPINN_OK);
    out_png_decode(path, &png);
    CHECK(out_png_all_ok(&png));
    CHECK(impinn__heat_layout_make(NX, NY, 0, &L));
    if (out_png_all_ok(&png) && png.w == L.width && png.h == L.height) {
        const unsigned char *p = out_pixel(&png, L.map_x, L.map_y + L.map_h - 1);
        CHECK(p[0] == 255 && p[1] == 0 && p[2] == 255);
        CHECK(out_same_rgb(out_pixel(&png, L.map_x + L.map_w - 1, L.map_y + L.map_h - 1), c3));
    }
    free(png.rgb);
}

static void heatmap_rejects_bad_arguments(void)
{
    double f[4] = {0, 1, 2, 3};
    impinn_error err;
    const char *path = "build/tests/out_heat_bad.png";
    remove(path);
    CHECK(impinn_heatmap_write(path, f, 0, 2, 0, 0, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, path) != NULL);
    CHECK(impinn_heatmap_write(path, NULL, 2, 2, 0, 0, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_heatmap_write(path, f, 2, 2, 1, 0, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_heatmap_write(path, f, 2, 2, 0, HUGE_VAL, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(!out_exists(path));
}

/* ---- SVG */

/* The d attribute of the k-th <path, and its M and L command counts. */
static int out_path_commands(const char *svg, int k, int *m, int *l, int *dots)
{
    const char *p = svg, *d, *end;
    int i;
    *m = *l = *dots = 0;
    for (i = 0; i <= k; ++i) {
        p = strstr(p, "<path");
        if (!p) return 0;
        p += 5;
    }
    d = strstr(p, " d=\"");
    if (!d) return 0;
    end = strchr(d + 4, '"');
    for (p = d + 4; p < end; ++p) {
        *m += *p == 'M';
        *l += *p == 'L';
        *dots += *p == 'h';
    }
    return 1;
}

/* "nan" or "inf" in any case anywhere in the text. */
static int out_mentions_nonfinite(const unsigned char *text, size_t len)
{
    char *low = (char *)malloc(len + 1);
    size_t i;
    int found;
    for (i = 0; i <= len; ++i)
        low[i] = (char)(text[i] >= 'A' && text[i] <= 'Z' ? text[i] + 32 : text[i]);
    found = strstr(low, "nan") != NULL || strstr(low, "inf") != NULL;
    free(low);
    return found;
}

static void svg_plot_draws_one_path_per_series_and_skips_bad_points(void)
{
    const char *path = "build/tests/out_plot.svg";
    double loss[10], xb[5] = {0, 2, 4, 6, 8}, yb[5] = {1e-3, 1e-2, HUGE_VAL, 1e-2, 3e-3};
    double yc[3] = {0.5, 0.25, 0.125};
    impinn_plot plot;
    impinn_error err;
    unsigned char *svg;
    size_t len;
    int k, m, l, dots;
    for (k = 0; k < 10; ++k) loss[k] = pow(10.0, -0.4 * k);
    loss[3] = NAN; /* NaN */
    loss[5] = -1.0;       /* not drawable on a log axis */
    impinn_plot_init(&plot, "Training loss", "iteration", "loss");
    plot.log_y = 1;
    CHECK(impinn_plot_add(&plot, "total", 10, NULL, loss) == 0);
    CHECK(impinn_plot_add(&plot, "pde", 5, xb, yb) == 1);
    CHECK(impinn_plot_add(&plot, "a<b & c>", 3, xb, yc) == 2);
    plot.series[2].markers = 1;
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_OK);
    svg = out_read_file(path, &len);
    CHECK(svg != NULL);
    if (!svg) return;
    CHECK(strncmp((const char *)svg, "<svg", 4) == 0);
    CHECK(len > 7 && strcmp((const char *)svg + len - 7, "</svg>\n") == 0);
    CHECK(out_count((const char *)svg, "<svg") == 1 && out_count((const char *)svg, "</svg>") == 1);
    CHECK(out_count((const char *)svg, "<path") == 3);
    CHECK(out_count((const char *)svg, "<circle") == 3 + 1); /* 3 points and the legend */
    /* total: 8 drawable points in runs 0-2, 4, 6-9 -> 3 moves, 2 + 3 lines, one lone dot */
    CHECK(out_path_commands((const char *)svg, 0, &m, &l, &dots));
    CHECK(m == 3 && l == 5 && dots == 1);
    CHECK(out_path_commands((const char *)svg, 1, &m, &l, &dots));
    CHECK(m == 2 && l == 2 && dots == 0);
    CHECK(out_path_commands((const char *)svg, 2, &m, &l, &dots));
    CHECK(m == 1 && l == 2);
    /* No non-finite number leaks into the file; text is escaped. */
    CHECK(!out_mentions_nonfinite(svg, len));
    CHECK(strstr((const char *)svg, "a&lt;b &amp; c&gt;") != NULL);
    CHECK(strstr((const char *)svg, "a<b") == NULL);
    CHECK(strstr((const char *)svg, ">Training loss</text>") != NULL);
    /* Log y from 1e-3.6 to 1: decade labels 10^-3 .. 10^0; linear x labels 0, 2, ..., 8. */
    CHECK(strstr((const char *)svg, "10<tspan dy=\"-5\" font-size=\"9\">-3</tspan>") != NULL);
    CHECK(strstr((const char *)svg, "10<tspan dy=\"-5\" font-size=\"9\">0</tspan>") != NULL);
    CHECK(strstr((const char *)svg, "text-anchor=\"middle\">8</text>") != NULL);
    CHECK(strstr((const char *)svg, "text-anchor=\"middle\">0</text>") != NULL);
    free(svg);
}

static void svg_log_log_plot_labels_decades_on_both_axes(void)
{
    const char *path = "build/tests/out_plot_loglog.svg";
    double t[4] = {0.1, 1.0, 10.0, 100.0}, e[4] = {1e-1, 3e-2, 5e-3, 1e-3};
    impinn_plot plot;
    impinn_error err;
    unsigned char *svg;
    size_t len;
    impinn_plot_init(&plot, "accuracy vs time", "seconds", "relative L2 error");
    plot.log_x = plot.log_y = 1;
    plot.legend = 2;
    impinn_plot_add(&plot, "IM-PINN", 4, t, e);
    plot.series[0].markers = 1;
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_OK);
    svg = out_read_file(path, &len);
    CHECK(svg != NULL);
    if (!svg) return;
    CHECK(strstr((const char *)svg, "\">10<tspan dy=\"-5\" font-size=\"9\">-1</tspan>") != NULL);
    CHECK(strstr((const char *)svg, "\">10<tspan dy=\"-5\" font-size=\"9\">2</tspan>") != NULL);
    CHECK(strstr((const char *)svg, "\">10<tspan dy=\"-5\" font-size=\"9\">-3</tspan>") != NULL);
    CHECK(out_count((const char *)svg, "<path") == 1);
    free(svg);
}

static void svg_plot_of_extreme_or_constant_data_stays_finite(void)
{
    const char *path = "build/tests/out_plot_extreme.svg";
    double x[3] = {1, 2, 3}, huge[3] = {-1e308, 1e308, 0}, flat[3] = {5, 5, 5};
    double tiny[3] = {1e-300, 1e-300, 1e-300};
    impinn_plot plot;
    impinn_error err;
    unsigned char *svg;
    size_t len;
    int pass;
    for (pass = 0; pass < 3; ++pass) {
        impinn_plot_init(&plot, "extreme", NULL, NULL);
        plot.log_y = pass == 2;
        impinn_plot_add(&plot, "y", 3, x, pass == 0 ? huge : pass == 1 ? flat : tiny);
        CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_OK);
        svg = out_read_file(path, &len);
        CHECK(svg && !out_mentions_nonfinite(svg, len));
        CHECK(svg && out_count((const char *)svg, "<path") == 1);
        free(svg);
    }
}

static void svg_plot_rejects_bad_arguments(void)
{
    const char *path = "build/tests/out_plot_bad.svg";
    double y[2] = {1, 2};
    impinn_plot plot;
    impinn_error err;
    remove(path);
    impinn_plot_init(&plot, NULL, NULL, NULL);
    plot.n_series = IMPINN_PLOT_MAX_SERIES + 1;
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, path) != NULL);
    impinn_plot_init(&plot, NULL, NULL, NULL);
    impinn_plot_add(&plot, "a", 2, NULL, NULL);
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_ERR_ARGUMENT);
    plot.series[0].y = y;
    plot.log_y = 1;
    plot.y_min = -1;
    plot.y_max = 10;
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_plot_write_svg(path, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(!out_exists(path));
    /* A zero-filled plot is not one (init it): the message says what init sets. */
    memset(&plot, 0, sizeof plot);
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, "plot size 0 x 0") && strstr(err.message, "640 x 400"));
    CHECK(!out_exists(path));
    /* An empty initialised plot is valid, 640 x 400. */
    impinn_plot_init(&plot, NULL, NULL, NULL);
    CHECK(plot.width == 640 && plot.height == 400);
    CHECK(impinn_plot_write_svg(path, &plot, &err) == IMPINN_OK);
    CHECK(out_exists(path));
    while (plot.n_series < IMPINN_PLOT_MAX_SERIES) impinn_plot_add(&plot, "s", 2, NULL, y);
    CHECK(impinn_plot_add(&plot, "one too many", 2, NULL, y) == -1);
}

/* ---- VTK */

/* Checks that *p starts with s and moves past it; 0 (and *p unchanged) when not. */
static int out_expect(const char **p, const char *s)
{
    size_t n = strlen(s);
    if (strncmp(*p, s, n) != 0) return 0;
    *p += n;
    return 1;
}

/* Reads n numbers separated by white space from *p and compares them with want exactly. */
static int out_expect_numbers(const char **p, const double *want, int n)
{
    int k, ok = 1;
    for (k = 0; k < n; ++k) {
        char *next;
        double v = strtod(*p, &next);
        ok &= next != *p && v == want[k];
        *p = next;
    }
    return ok;
}

static void vtk_file_has_the_right_counts_and_round_trips_numbers(void)
{
    const char *path = "build/tests/out_mesh.vtk";
    double xyz[12] = {0, 0, 0.1, 1, 0, 1.0 / 3.0, 1, 1, -2.5e-7, 0, 1, 1e300};
    int tri[6] = {0, 1, 2, 0, 2, 3};
    double U[4] = {1.0, 0.5, 2.0 / 3.0, -1e-300}, V[4] = {0.1, 0.2, 0.3, 4.0};
    const double *fields[2];
    const char *names[2] = {"U", "V field"};
    impinn_error err;
    unsigned char *txt;
    const char *p;
    size_t len;
    fields[0] = U;
    fields[1] = V;
    CHECK(impinn_vtk_write(path, 4, xyz, 2, tri, 2, names, fields, &err) == IMPINN_OK);
    txt = out_read_file(path, &len);
    CHECK(txt != NULL);
    if (!txt) return;
    p = (const char *)txt;
    CHECK(out_expect(&p, "# vtk DataFile Version 3.0\n"));
    p = strchr(p, '\n'); /* the free-text title line */
    CHECK(p && out_expect(&p, "\nASCII\nDATASET POLYDATA\nPOINTS 4 double\n"));
    CHECK(p && out_expect_numbers(&p, xyz, 12));
    CHECK(p && out_expect(&p, "\nPOLYGONS 2 8\n3 0 1 2\n3 0 2 3\nPOINT_DATA 4\n"));
    CHECK(p && out_expect(&p, "SCALARS U double 1\nLOOKUP_TABLE default\n"));
    CHECK(p && out_expect_numbers(&p, U, 4));
    CHECK(p && out_expect(&p, "\nSCALARS V_field double 1\nLOOKUP_TABLE default\n"));
    CHECK(p && out_expect_numbers(&p, V, 4));
    CHECK(p && strcmp(p, "\n") == 0);
    CHECK(strstr((const char *)txt, "\n0 0 0.1\n") != NULL); /* shortest exact form */
    free(txt);
}

static void vtk_rejects_bad_indices_and_values_without_a_file(void)
{
    const char *path = "build/tests/out_mesh_bad.vtk";
    double xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, U[3] = {1, 2, 3};
    int tri[3] = {0, 1, 3};
    const double *fields[1];
    const char *names[1] = {"U"};
    impinn_error err;
    fields[0] = U;
    remove(path);
    CHECK(impinn_vtk_write(path, 3, xyz, 1, tri, 1, names, fields, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, path) != NULL && strstr(err.message, "index 3") != NULL);
    tri[2] = -1;
    CHECK(impinn_vtk_write(path, 3, xyz, 1, tri, 0, NULL, NULL, &err) == IMPINN_ERR_ARGUMENT);
    tri[2] = 2;
    U[1] = NAN;
    CHECK(impinn_vtk_write(path, 3, xyz, 1, tri, 1, names, fields, &err) == IMPINN_ERR_ARGUMENT);
    U[1] = 2;
    names[0] = "";
    CHECK(impinn_vtk_write(path, 3, xyz, 1, tri, 1, names, fields, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_vtk_write(path, 0, xyz, 0, NULL, 0, NULL, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(!out_exists(path) && !out_tmp_exists(path));
    CHECK(impinn_vtk_write(path, 3, xyz, 1, tri, 0, NULL, NULL, &err) == IMPINN_OK);
    CHECK(out_exists(path));
}

/* ---- atomic writes */

static void writers_in_a_missing_directory_fail_with_io_naming_the_path(void)
{
    const char *png = "build/tests/no_such_dir/out.png", *heat = "build/tests/no_such_dir/h.png";
    const char *svg = "build/tests/no_such_dir/out.svg", *vtk = "build/tests/no_such_dir/m.vtk";
    unsigned char rgb[3] = {1, 2, 3};
    double f[1] = {0.5}, xyz[3] = {0, 0, 0};
    impinn_plot plot;
    impinn_error err;
    CHECK(impinn_png_write_rgb(png, 1, 1, rgb, &err) == IMPINN_ERR_IO);
    CHECK(err.code == IMPINN_ERR_IO && strstr(err.message, png) != NULL);
    CHECK(!out_exists(png) && !out_tmp_exists(png));
    CHECK(impinn_heatmap_write(heat, f, 1, 1, 0, 0, NULL, &err) == IMPINN_ERR_IO);
    CHECK(strstr(err.message, heat) != NULL && !out_exists(heat));
    impinn_plot_init(&plot, NULL, NULL, NULL);
    CHECK(impinn_plot_write_svg(svg, &plot, &err) == IMPINN_ERR_IO);
    CHECK(strstr(err.message, svg) != NULL && !out_exists(svg));
    CHECK(impinn_vtk_write(vtk, 1, xyz, 0, NULL, 0, NULL, NULL, &err) == IMPINN_ERR_IO);
    CHECK(strstr(err.message, vtk) != NULL && !out_exists(vtk));
}

static void failed_write_leaves_an_existing_file_untouched(void)
{
    const char *path = "build/tests/out_keep.png";
    const char *old = "old content\n";
    unsigned char rgb[64 * 64 * 3];
    double xyz[3] = {0, 0, 0};
    int tri[3] = {0, 0, 5};
    unsigned char *back;
    size_t len, budget;
    uint32_t x = 5u;
    impinn_error err;
    out_png png;
    FILE *f = fopen(path, "wb");
    CHECK(f != NULL);
    if (!f) return;
    fputs(old, f);
    fclose(f);
    for (len = 0; len < sizeof rgb; ++len) { /* random: stored, so the file passes 12 KB */
        x = x * 1664525u + 1013904223u;
        rgb[len] = (unsigned char)(x >> 24);
    }
    /* The disk "fills" part-way (a simulated write error after `budget` bytes): the partial
       temporary is removed and the old file stays. */
    for (budget = 0; budget < 12000; budget += 997) {
        CHECK(impinn__png_write(path, 64, 64, rgb, budget, &err) == IMPINN_ERR_IO);
        CHECK(strstr(err.message, path) != NULL);
    }
    CHECK(impinn_vtk_write(path, 1, xyz, 1, tri, 0, NULL, NULL, &err) == IMPINN_ERR_ARGUMENT);
    back = out_read_file(path, &len);
    CHECK(back && len == strlen(old) && memcmp(back, old, len) == 0);
    free(back);
    CHECK(!out_tmp_exists(path));
    /* A successful write replaces it whole. */
    CHECK(impinn_png_write_rgb(path, 64, 64, rgb, &err) == IMPINN_OK);
    out_png_decode(path, &png);
    CHECK(out_png_all_ok(&png) && png.w == 64 && memcmp(png.rgb, rgb, sizeof rgb) == 0);
    free(png.rgb);
}

/* Every glyph of the label font is drawn (not '?') and distinct, lower case has its own
   shapes, anything else is '?'; spot check: 'o' is a ring in the lower five rows. */
static void font_has_distinct_glyphs_for_upper_and_lower_case(void)
{
    const char *chars = impinn__font_chars;
    size_t i, j, n = strlen(chars);
    const uint64_t question = impinn__glyph('?');
    CHECK(n == sizeof impinn__font_bits / sizeof impinn__font_bits[0]);
    for (i = 0; i < n; ++i) {
        CHECK(impinn__glyph(chars[i]) == impinn__font_bits[i]);
        CHECK(chars[i] == ' ' || impinn__font_bits[i] != 0);
        CHECK(chars[i] == '?' || impinn__font_bits[i] != question);
        for (j = 0; j < i; ++j) CHECK(impinn__font_bits[i] != impinn__font_bits[j]);
    }
    for (i = 0; i < 26; ++i) CHECK(impinn__glyph((char)('a' + i)) != impinn__glyph((char)('A' + i)));
    CHECK(impinn__glyph('~') == question && impinn__glyph('\x80') == question);
    /* rows of 'o': . . | .###. | #...# | #...# | #...# | .###. */
    CHECK(impinn__glyph('o') == ((uint64_t)0x0E << 20 | (uint64_t)0x11 << 15 |
                                 (uint64_t)0x11 << 10 | (uint64_t)0x11 << 5 | 0x0E));
}

/* An APNG decoded chunk by chunk: every CRC, acTL's frame count, fcTL/fdAT sequence numbers
   0, 1, 2, ... in file order, and each frame's zlib stream (inflated, Adler-32) with its
   pixels. */
typedef struct out_apng {
    int w, h, frames, plays, seq_ok, crcs_ok, fctl_ok, zlib_ok, iend_ok, n_fctl, n_data;
    int delay_num, delay_den, blocks[4];
    unsigned char *rgb; /* n_data frames of w * h * 3, malloc'ed */
} out_apng;

static void out_apng_decode(const char *path, out_apng *a)
{
    size_t len, pos = 8, row = 0, i;
    unsigned char *file = out_read_file(path, &len), *raw = NULL;
    uint32_t seq = 0;
    memset(a, 0, sizeof *a);
    a->frames = -1;
    if (!file || len < 8) goto done;
    a->crcs_ok = a->seq_ok = a->fctl_ok = a->zlib_ok = 1;
    while (pos + 12 <= len) {
        uint32_t n = out_be32(file + pos);
        const unsigned char *type = file + pos + 4, *data = file + pos + 8;
        if (pos + 12 + n > len) {
            a->crcs_ok = 0;
            break;
        }
        if (out_crc_bitwise(type, 4 + (size_t)n) != out_be32(data + n)) a->crcs_ok = 0;
        if (memcmp(type, "IHDR", 4) == 0 && n == 13) {
            a->w = (int)out_be32(data);
            a->h = (int)out_be32(data + 4);
            row = 1 + 3 * (size_t)a->w;
            raw = (unsigned char *)malloc(row * (size_t)a->h);
        } else if (memcmp(type, "acTL", 4) == 0 && n == 8) {
            a->frames = (int)out_be32(data);
            a->plays = (int)out_be32(data + 4);
            a->rgb = (unsigned char *)malloc(3 * (size_t)a->w * a->h * (size_t)a->frames + 1);
        } else if (memcmp(type, "fcTL", 4) == 0 && n == 26) {
            a->seq_ok &= out_be32(data) == seq++;
            a->fctl_ok &= (int)out_be32(data + 4) == a->w && (int)out_be32(data + 8) == a->h &&
                          out_be32(data + 12) == 0 && out_be32(data + 16) == 0 &&
                          data[24] == 0 && data[25] == 0;
            a->delay_num = data[20] << 8 | data[21];
            a->delay_den = data[22] << 8 | data[23];
            a->n_fctl++;
        } else if ((memcmp(type, "IDAT", 4) == 0 || memcmp(type, "fdAT", 4) == 0) && raw &&
                   a->rgb && a->n_data < a->frames) {
            int fd = type[0] == 'f';
            if (fd) a->seq_ok &= n >= 4 && out_be32(data) == seq++;
            a->seq_ok &= a->n_data == (fd ? a->n_fctl - 1 : 0) && a->n_fctl == a->n_data + 1;
            if (out_inflate_zlib(data + 4 * fd, n - 4 * fd, raw, row * (size_t)a->h,
                                 a->blocks) != row * (size_t)a->h)
                a->zlib_ok = 0;
            else
                for (i = 0; i < (size_t)a->h; ++i)
                    memcpy(a->rgb + 3 * (size_t)a->w * a->h * a->n_data + i * (row - 1),
                           raw + i * row + 1, row - 1);
            a->n_data++;
        } else if (memcmp(type, "IEND", 4) == 0) {
            a->iend_ok = n == 0 && pos + 12 == len;
        }
        pos += 12 + n;
    }
done:
    free(file);
    free(raw);
}

static void apng_frames_decode_with_count_sequence_and_pixels(void)
{
    enum { W = 5, H = 4, F = 3 };
    const char *path = "build/tests/out_movie.png";
    static unsigned char rgb[F * W * H * 3];
    const double *fields[2];
    const char *titles[2] = {"T = 0", NULL};
    double f0[64], f1[64];
    out_apng a;
    impinn_error e;
    int k, i;
    for (k = 0; k < F; ++k)
        for (i = 0; i < W * H; ++i) {
            unsigned char *p = rgb + 3 * ((size_t)k * W * H + i);
            p[0] = (unsigned char)(80 * k), p[1] = (unsigned char)(40 * (i % W));
            p[2] = (unsigned char)(50 * (i / W));
        }
    CHECK(impinn_apng_write_rgb(path, W, H, F, rgb, 250, &e) == IMPINN_OK);
    out_apng_decode(path, &a);
    CHECK(a.w == W && a.h == H && a.frames == F && a.plays == 0);
    CHECK(a.crcs_ok && a.seq_ok && a.fctl_ok && a.zlib_ok && a.iend_ok);
    CHECK(a.n_fctl == F && a.n_data == F);
    CHECK(a.delay_num == 250 && a.delay_den == 1000);
    CHECK(a.rgb && memcmp(a.rgb, rgb, sizeof rgb) == 0);
    free(a.rgb);
    /* one frame is a valid APNG too (and a plain PNG to other viewers) */
    CHECK(impinn_apng_write_rgb(path, W, H, 1, rgb, 0, &e) == IMPINN_OK);
    out_apng_decode(path, &a);
    CHECK(a.frames == 1 && a.n_data == 1 && a.crcs_ok && a.seq_ok && a.zlib_ok && a.iend_ok);
    free(a.rgb);
    CHECK(impinn_apng_write_rgb(path, W, H, 0, rgb, 0, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "0 frames") != NULL);
    CHECK(impinn_apng_write_rgb(path, W, H, 1, rgb, 70000, &e) == IMPINN_ERR_ARGUMENT);
    /* a heat-map movie: frame k is impinn_heatmap_write's picture, on one colour scale */
    for (i = 0; i < 64; ++i) f0[i] = i, f1[i] = 2 * i;
    fields[0] = f0, fields[1] = f1;
    CHECK(impinn_heatmap_movie_write(path, fields, 2, 8, 8, 0, 0, titles, 100, &e) == IMPINN_OK);
    out_apng_decode(path, &a);
    CHECK(a.frames == 2 && a.n_data == 2 && a.crcs_ok && a.seq_ok && a.fctl_ok && a.zlib_ok);
    if (a.rgb && a.frames == 2) {
        out_png still;
        const size_t bytes = 3 * (size_t)a.w * a.h;
        /* frame 1 holds 2i on [0, 126]: the same picture as the PNG of f1 on that range,
           titled NULL (the layout keeps the title line of frame 0) */
        CHECK(impinn_heatmap_write("build/tests/out_movie_still.png", f1, 8, 8, 0, 126, "x",
                                   &e) == IMPINN_OK);
        out_png_decode("build/tests/out_movie_still.png", &still);
        CHECK(still.w == a.w && still.h == a.h);
        if (still.rgb && still.w == a.w && still.h == a.h) {
            impinn__heat_layout L; /* identical from the map's top row down */
            size_t off;
            impinn__heat_layout_make(8, 8, 1, &L);
            off = 3 * (size_t)a.w * (size_t)L.map_y;
            CHECK(memcmp(a.rgb + bytes + off, still.rgb + off, bytes - off) == 0);
        }
        free(still.rgb);
        CHECK(memcmp(a.rgb, a.rgb + bytes, bytes) != 0);
    }
    free(a.rgb);
    fields[1] = NULL;
    CHECK(impinn_heatmap_movie_write(path, fields, 2, 8, 8, 0, 0, NULL, 100, &e) ==
          IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "frame 1") != NULL);
}

static void suite_output(void)
{
    RUN(crc32_and_adler32_match_published_check_values);
    RUN(png_writes_valid_chunks_that_decode_to_the_exact_pixels);
    RUN(deflate_round_trips_every_length_and_distance_code);
    RUN(png_of_repeated_cells_is_deflated_and_decodes_to_the_exact_pixels);
    RUN(png_rejects_bad_arguments_without_leaving_a_file);
    RUN(apng_frames_decode_with_count_sequence_and_pixels);
    RUN(colormap_is_viridis_with_increasing_luminance);
    RUN(field_range_ignores_nan_and_inf);
    RUN(heatmap_of_a_ramp_puts_the_end_colours_at_the_right_corners);
    RUN(heatmap_rejects_bad_arguments);
    RUN(font_has_distinct_glyphs_for_upper_and_lower_case);
    RUN(svg_plot_draws_one_path_per_series_and_skips_bad_points);
    RUN(svg_log_log_plot_labels_decades_on_both_axes);
    RUN(svg_plot_of_extreme_or_constant_data_stays_finite);
    RUN(svg_plot_rejects_bad_arguments);
    RUN(vtk_file_has_the_right_counts_and_round_trips_numbers);
    RUN(vtk_rejects_bad_indices_and_values_without_a_file);
    RUN(writers_in_a_missing_directory_fail_with_io_naming_the_path);
    RUN(failed_write_leaves_an_existing_file_untouched);
}
