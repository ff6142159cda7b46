/* ------------------------------------------------------------------------------------------
   5. Output
   ------------------------------------------------------------------------------------------ */

/* CRC-32 four bits at a time: entry k is the CRC register after shifting the 4-bit value k
   through the reflected polynomial 0xEDB88320. 16 constants, nothing to build at run time. */
static const uint32_t impinn__crc_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

IMPINN_DEF uint32_t impinn_crc32_update(uint32_t crc, const void *data, size_t n)
{
    const unsigned char *p = IMPINN__CAST(const unsigned char *, data);
    size_t i;
    crc = ~crc; /* the register holds the complement between calls (zlib convention) */
    for (i = 0; i < n; ++i) {
        crc ^= p[i];
        crc = (crc >> 4) ^ impinn__crc_nibble[crc & 15u];
        crc = (crc >> 4) ^ impinn__crc_nibble[crc & 15u];
    }
    return ~crc;
}

IMPINN_DEF uint32_t impinn_crc32(const void *data, size_t n)
{
    return impinn_crc32_update(0, data, n);
}

/* Adler-32 (RFC 1950 section 8): a = 1 + sum of bytes, b = sum of the successive a, both mod
   65521; value b * 65536 + a. Start from adler = 1. The sums are reduced every 5552 bytes, the
   longest run that cannot overflow 32 bits. */
IMPINN__PRIVATE uint32_t impinn__adler32(uint32_t adler, const void *data, size_t n)
{
    const unsigned char *p = IMPINN__CAST(const unsigned char *, data);
    uint32_t a = adler & 0xFFFFu, b = adler >> 16;
    while (n > 0) {
        size_t k = n < 5552 ? n : 5552, i;
        for (i = 0; i < k; ++i) {
            a += p[i];
            b += a;
        }
        a %= 65521u;
        b %= 65521u;
        p += k;
        n -= k;
    }
    return (b << 16) | a;
}

/* Output file with a running CRC and an error flag, so writers can emit without checking each
   call. budget simulates a write failure after that many bytes (tests); (size_t)-1: none. */
typedef struct impinn__sink {
    impinn__outfile o;
    size_t budget;
    uint32_t crc; /* CRC-32 of the bytes passed to impinn__sink_put since it was set to 0 */
    int failed;
} impinn__sink;

#define IMPINN__NO_BUDGET ((size_t)-1)

static impinn_result impinn__sink_open(impinn__sink *s, const char *path, size_t budget,
                                       impinn_error *err)
{
    s->budget = budget;
    s->crc = 0;
    s->failed = 0;
    return impinn__outfile_open(&s->o, path, err);
}

/* Takes n bytes off the budget; returns how many of them may still be written. */
static size_t impinn__sink_spend(impinn__sink *s, size_t n)
{
    if (s->budget == IMPINN__NO_BUDGET) return n;
    if (n > s->budget) {
        n = s->budget;
        s->failed = 1;
    }
    s->budget -= n;
    return n;
}

static void impinn__sink_put(impinn__sink *s, const void *data, size_t n)
{
    size_t k;
    if (s->failed || n == 0) return;
    k = impinn__sink_spend(s, n);
    if (fwrite(data, 1, k, s->o.f) != k) s->failed = 1;
    s->crc = impinn_crc32_update(s->crc, data, k);
}

#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 2, 3)))
#endif
static void impinn__sink_printf(impinn__sink *s, const char *fmt, ...)
{
    va_list ap;
    int n;
    if (s->failed) return;
    va_start(ap, fmt);
    n = vfprintf(s->o.f, fmt, ap);
    va_end(ap);
    if (n < 0) s->failed = 1;
    else impinn__sink_spend(s, (size_t)n); /* a simulated failure after the fact is enough */
}

/* Commit when everything was written, else remove the temporary and report. */
static impinn_result impinn__sink_close(impinn__sink *s, impinn_error *err)
{
    if (s->failed || ferror(s->o.f)) {
        impinn__outfile_abort(&s->o);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: write failed (disk full?)", s->o.path);
    }
    if (impinn__outfile_commit(&s->o, err) != IMPINN_OK) return IMPINN_ERR_IO;
    impinn__ok(err);
    return IMPINN_OK;
}

/* ---- PNG (ISO/IEC 15948) with a zlib stream (RFC 1950) of stored deflate blocks (RFC 1951) */

static void impinn__be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* A chunk is: data length (big-endian), 4-byte type, data, CRC-32 of type and data. */
static void impinn__png_chunk_begin(impinn__sink *s, const char *type, uint32_t len)
{
    unsigned char b[4];
    impinn__be32(b, len);
    impinn__sink_put(s, b, 4);
    s->crc = 0;
    impinn__sink_put(s, type, 4);
}

static void impinn__png_chunk_end(impinn__sink *s)
{
    unsigned char b[4];
    impinn__be32(b, s->crc);
    impinn__sink_put(s, b, 4);
}

/* Stored deflate blocks: each is a header byte (BFINAL in bit 0, BTYPE = 00, rest padding), LEN
   and NLEN = ~LEN (16-bit little-endian), then LEN <= 65535 raw bytes. */
typedef struct impinn__zstored {
    impinn__sink *s;
    uint32_t adler;    /* Adler-32 of the raw bytes so far */
    size_t left;       /* raw bytes still to come, in all blocks */
    size_t block_left; /* raw bytes still to come in the current block */
} impinn__zstored;

static void impinn__zstored_put(impinn__zstored *z, const unsigned char *p, size_t n)
{
    while (n > 0) {
        size_t k;
        if (z->block_left == 0) {
            size_t len = z->left < 65535 ? z->left : 65535;
            unsigned char h[5];
            h[0] = (unsigned char)(z->left <= 65535 ? 1 : 0);
            h[1] = (unsigned char)(len & 255u);
            h[2] = (unsigned char)(len >> 8);
            h[3] = (unsigned char)(~len & 255u);
            h[4] = (unsigned char)((~len >> 8) & 255u);
            impinn__sink_put(z->s, h, 5);
            z->block_left = len;
        }
        k = n < z->block_left ? n : z->block_left;
        impinn__sink_put(z->s, p, k);
        z->adler = impinn__adler32(z->adler, p, k);
        z->block_left -= k;
        z->left -= k;
        p += k;
        n -= k;
    }
}

/* impinn_png_write_rgb with a simulated failure after `budget` bytes (tests). */
static impinn_result impinn__png_write(const char *path, int w, int h, const unsigned char *rgb,
                                       size_t budget, impinn_error *err)
{
    static const unsigned char signature[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    unsigned char ihdr[13], b[4];
    uint64_t raw, zlen;
    size_t row;
    impinn__sink s;
    impinn__zstored z;
    impinn_result r;
    int y;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_png_write_rgb: path is NULL");
    if (!rgb) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: pixel data is NULL", path);
    if (w < 1 || h < 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: image size %d x %d (need >= 1)", path,
                            w, h);
    /* Each row is a filter-type byte (0: none) and 3 w bytes. The zlib stream is a 2-byte
       header, 5 bytes per stored block, the raw bytes and the 4-byte Adler-32, and must fit
       one IDAT chunk (length < 2^31). */
    raw = (uint64_t)h * (1u + 3u * (uint64_t)w);
    zlen = 2 + 5 * ((raw + 65534) / 65535) + raw + 4;
    if (zlen > 0x7FFFFFFFu)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "%s: image %d x %d is too large for one PNG chunk", path, w, h);
    row = 3 * (size_t)w;
    if ((r = impinn__sink_open(&s, path, budget, err)) != IMPINN_OK) return r;
    impinn__sink_put(&s, signature, 8);

    /* IHDR: width, height, bit depth 8, colour type 2 (RGB), compression 0, filter 0,
       interlace 0. */
    impinn__be32(ihdr, (uint32_t)w);
    impinn__be32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8;
    ihdr[9] = 2;
    ihdr[10] = ihdr[11] = ihdr[12] = 0;
    impinn__png_chunk_begin(&s, "IHDR", 13);
    impinn__sink_put(&s, ihdr, 13);
    impinn__png_chunk_end(&s);

    /* IDAT: zlib header 0x78 0x01 (deflate, 32 KiB window, no dictionary; 0x7801 % 31 == 0). */
    impinn__png_chunk_begin(&s, "IDAT", (uint32_t)zlen);
    b[0] = 0x78;
    b[1] = 0x01;
    impinn__sink_put(&s, b, 2);
    z.s = &s;
    z.adler = 1;
    z.left = (size_t)raw;
    z.block_left = 0;
    for (y = 0; y < h && !s.failed; ++y) {
        static const unsigned char filter_none = 0;
        impinn__zstored_put(&z, &filter_none, 1);
        impinn__zstored_put(&z, rgb + (size_t)y * row, row);
    }
    impinn__be32(b, z.adler);
    impinn__sink_put(&s, b, 4);
    impinn__png_chunk_end(&s);

    impinn__png_chunk_begin(&s, "IEND", 0);
    impinn__png_chunk_end(&s);
    return impinn__sink_close(&s, err);
}

IMPINN_DEF impinn_result impinn_png_write_rgb(const char *path, int width, int height,
                                              const unsigned char *rgb, impinn_error *err)
{
    return impinn__png_write(path, width, height, rgb, IMPINN__NO_BUDGET, err);
}

/* ---- Colour map */

/* matplotlib's viridis (van der Walt and Smith, CC0), entries 0, 5, 10, ..., 255 of its 256,
   rounded to 8 bits. Linear interpolation stays within 0.92/255 of the full table. */
static const unsigned char impinn__viridis[52][3] = {
    {68, 1, 84},    {70, 8, 92},    {71, 16, 99},   {72, 23, 105},  {72, 29, 111},
    {72, 36, 117},  {71, 42, 122},  {70, 48, 126},  {69, 55, 129},  {67, 61, 132},
    {65, 66, 135},  {63, 72, 137},  {61, 78, 138},  {58, 83, 139},  {56, 89, 140},
    {53, 94, 141},  {51, 99, 141},  {49, 104, 142}, {46, 109, 142}, {44, 113, 142},
    {42, 118, 142}, {41, 123, 142}, {39, 128, 142}, {37, 132, 142}, {35, 137, 142},
    {33, 142, 141}, {32, 146, 140}, {31, 151, 139}, {30, 156, 137}, {31, 161, 136},
    {33, 165, 133}, {36, 170, 131}, {40, 174, 128}, {46, 179, 124}, {53, 183, 121},
    {61, 188, 116}, {70, 192, 111}, {80, 196, 106}, {90, 200, 100}, {101, 203, 94},
    {112, 207, 87}, {124, 210, 80}, {137, 213, 72}, {149, 216, 64}, {162, 218, 55},
    {176, 221, 47}, {189, 223, 38}, {202, 225, 31}, {216, 226, 25}, {229, 228, 25},
    {241, 229, 29}, {253, 231, 37}};

IMPINN_DEF void impinn_colormap(double t, unsigned char rgb[3])
{
    double x, f;
    int i, c;
    if (!impinn__finite(t)) {
        if (!(t > 0) && !(t < 0)) { /* NaN */
            rgb[0] = 255;
            rgb[1] = 0;
            rgb[2] = 255;
            return;
        }
        t = t > 0 ? 1.0 : 0.0;
    }
    if (t < 0.0) t = 0.0;
    if (t > 1.0) t = 1.0;
    x = t * 51.0; /* 51 intervals between the 52 control points */
    i = (int)x;
    if (i > 50) i = 50;
    f = x - i;
    for (c = 0; c < 3; ++c) {
        double a = impinn__viridis[i][c], b = impinn__viridis[i + 1][c];
        rgb[c] = (unsigned char)(a + (b - a) * f + 0.5);
    }
}

IMPINN_DEF size_t impinn_field_range(const double *f, size_t n, double *lo, double *hi)
{
    double a = 0.0, b = 0.0;
    size_t i, count = 0;
    for (i = 0; i < n; ++i) {
        double x = f[i];
        if (!impinn__finite(x)) continue;
        if (count++ == 0) {
            a = b = x;
        } else {
            if (x < a) a = x;
            if (x > b) b = x;
        }
    }
    if (lo) *lo = a;
    if (hi) *hi = b;
    return count;
}

/* ---- A 5x7 bitmap font for labels: glyph k of impinn__font_chars is 7 rows of 5 bits, top row
   in bits 34..30, leftmost pixel the highest bit of its row. */
static const char impinn__font_chars[] =
    " 0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ+-.,:=()[]/_%'!?<>*^|";
static const uint64_t impinn__font_bits[58] = {
    0x000000000ULL, 0x3A33AE62EULL, 0x11842108EULL, 0x3A211111FULL, 0x7C441062EULL,
    0x08CA97C42ULL, 0x7E1E0862EULL, 0x1910F462EULL, 0x7C2222108ULL, 0x3A317462EULL,
    0x3A317844CULL, 0x3A31FC631ULL, 0x7A31F463EULL, 0x3A308422EULL, 0x72518C65CULL,
    0x7E10F421FULL, 0x7E10F4210ULL, 0x3A30BC62FULL, 0x4631FC631ULL, 0x38842108EULL,
    0x1C4210A4CULL, 0x4654C5251ULL, 0x42108421FULL, 0x4775AC631ULL, 0x4639ACE31ULL,
    0x3A318C62EULL, 0x7A31F4210ULL, 0x3A318D64DULL, 0x7A31F5251ULL, 0x3E107043EULL,
    0x7C8421084ULL, 0x46318C62EULL, 0x46318C544ULL, 0x4631AD6AAULL, 0x462A22A31ULL,
    0x462A21084ULL, 0x7C222221FULL, 0x0084F9080ULL, 0x0000F8000ULL, 0x00000018CULL,
    0x000003088ULL, 0x018C03180ULL, 0x001F07C00ULL, 0x088842082ULL, 0x208210888ULL,
    0x39084210EULL, 0x38421084EULL, 0x002222200ULL, 0x00000001FULL, 0x632222263ULL,
    0x108800000ULL, 0x108421004ULL, 0x3A2111004ULL, 0x088882082ULL, 0x208208888ULL,
    0x009575480ULL, 0x115100000ULL, 0x108421084ULL};

static uint64_t impinn__glyph(char ch)
{
    const char *p;
    if (ch >= 'a' && ch <= 'z') ch = (char)(ch - 'a' + 'A');
    p = ch ? strchr(impinn__font_chars, ch) : NULL;
    if (!p) p = strchr(impinn__font_chars, '?');
    return impinn__font_bits[p - impinn__font_chars];
}

/* Glyphs advance 6 pixels (5 and a gap) times the scale. */
static int impinn__text_width(const char *s, int scale)
{
    int n = (int)strlen(s);
    return n > 0 ? (6 * n - 1) * scale : 0;
}

/* Draw s with its top-left corner at (x, y) into a W x H RGB image, clipped to it. */
static void impinn__draw_text(unsigned char *img, int W, int H, int x, int y, int scale,
                              const char *s, const unsigned char color[3])
{
    for (; *s; ++s, x += 6 * scale) {
        uint64_t g = impinn__glyph(*s);
        int r, c, dy, dx;
        for (r = 0; r < 7; ++r)
            for (c = 0; c < 5; ++c) {
                if (!((g >> (34 - 5 * r - c)) & 1u)) continue;
                for (dy = 0; dy < scale; ++dy)
                    for (dx = 0; dx < scale; ++dx) {
                        int px = x + c * scale + dx, py = y + r * scale + dy;
                        unsigned char *p;
                        if (px < 0 || py < 0 || px >= W || py >= H) continue;
                        p = img + 3 * ((size_t)py * W + px);
                        p[0] = color[0];
                        p[1] = color[1];
                        p[2] = color[2];
                    }
            }
    }
}

/* ---- Heat maps */

/* Where the parts of a heat map lie (pixels, origin top-left). */
typedef struct impinn__heat_layout {
    int sx, sy;         /* pixel repetition along u and v */
    int map_x, map_y;   /* top-left pixel of the field */
    int map_w, map_h;   /* nx sx, ny sy */
    int bar_x, bar_w;   /* colour bar: columns bar_x .. bar_x + bar_w - 1, the map's rows */
    int label_x;        /* left edge of the bar labels */
    int title_y;        /* top of the title line */
    int font;           /* font scale */
    int width, height;  /* the whole picture */
} impinn__heat_layout;

#define IMPINN__HEAT_MIN_SIDE 256
#define IMPINN__HEAT_MAX_SIDE 16384

/* Returns 0 when the picture would be larger than IMPINN__HEAT_MAX_SIDE on a side. */
IMPINN__PRIVATE int impinn__heat_layout_make(int nx, int ny, int has_title,
                                             impinn__heat_layout *L)
{
    const int margin = 10, label_chars = 10; /* "-1.234e-05" is the longest %.4g label */
    L->font = 2;
    L->sx = nx < IMPINN__HEAT_MIN_SIDE ? (IMPINN__HEAT_MIN_SIDE + nx - 1) / nx : 1;
    L->sy = ny < IMPINN__HEAT_MIN_SIDE ? (IMPINN__HEAT_MIN_SIDE + ny - 1) / ny : 1;
    if (nx > IMPINN__HEAT_MAX_SIDE || ny > IMPINN__HEAT_MAX_SIDE) return 0;
    L->map_w = nx * L->sx;
    L->map_h = ny * L->sy;
    L->title_y = margin;
    L->map_x = margin;
    /* Room above the map for the title and for half of the top bar label. */
    L->map_y = margin + (has_title ? 7 * L->font + margin : 0) + 4 * L->font;
    L->bar_x = L->map_x + L->map_w + 16;
    L->bar_w = 20;
    L->label_x = L->bar_x + L->bar_w + 6;
    L->width = L->label_x + label_chars * 6 * L->font + margin;
    L->height = L->map_y + L->map_h + 4 * L->font + margin;
    return 1;
}

/* Position of value x in [lo, hi] as a colormap parameter; halving first keeps hi - lo finite
   for any finite lo, hi. A degenerate range gives the middle colour; NaN stays NaN. */
static double impinn__heat_t(double x, double lo, double hi)
{
    double span = 0.5 * hi - 0.5 * lo;
    if (!(span > 0.0)) return impinn__finite(x) ? 0.5 : x;
    return (0.5 * x - 0.5 * lo) / span;
}

static void impinn__fill_rect(unsigned char *img, int W, int x0, int y0, int w, int h,
                              const unsigned char c[3])
{
    int x, y;
    for (y = y0; y < y0 + h; ++y)
        for (x = x0; x < x0 + w; ++x) {
            unsigned char *p = img + 3 * ((size_t)y * W + x);
            p[0] = c[0];
            p[1] = c[1];
            p[2] = c[2];
        }
}

/* A one-pixel frame just outside the rectangle (x0, y0, w, h). */
static void impinn__frame_rect(unsigned char *img, int W, int x0, int y0, int w, int h,
                               const unsigned char c[3])
{
    impinn__fill_rect(img, W, x0 - 1, y0 - 1, w + 2, 1, c);
    impinn__fill_rect(img, W, x0 - 1, y0 + h, w + 2, 1, c);
    impinn__fill_rect(img, W, x0 - 1, y0, 1, h, c);
    impinn__fill_rect(img, W, x0 + w, y0, 1, h, c);
}

IMPINN_DEF impinn_result impinn_heatmap_write(const char *path, const double *field, int nx,
                                              int ny, double lo, double hi, const char *title,
                                              impinn_error *err)
{
    static const unsigned char ink[3] = {32, 32, 32};
    impinn__heat_layout L;
    unsigned char *img, *cells;
    impinn_result r;
    int i, j, k, W, H;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_heatmap_write: path is NULL");
    if (!field) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: field is NULL", path);
    if (nx < 1 || ny < 1)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: grid %d x %d (need >= 1)", path, nx,
                            ny);
    if (!impinn__finite(lo) || !impinn__finite(hi) || lo > hi)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "%s: colour range [%g, %g] (need finite lo <= hi)", path, lo, hi);
    if (!impinn__heat_layout_make(nx, ny, title != NULL, &L))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: grid %d x %d is larger than %d", path,
                            nx, ny, IMPINN__HEAT_MAX_SIDE);
    if (lo == hi) impinn_field_range(field, (size_t)nx * (size_t)ny, &lo, &hi);
    W = L.width;
    H = L.height;
    img = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)W * (size_t)H * 3));
    cells = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)nx * 3));
    if (!img || !cells) {
        IMPINN_FREE(img);
        IMPINN_FREE(cells);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: no memory for a %d x %d picture", path,
                            W, H);
    }
    memset(img, 255, (size_t)W * (size_t)H * 3);

    /* The field: picture row y shows v-row j = ny - 1 - y / sy (v upwards). */
    for (j = 0; j < ny; ++j) {
        int y0 = L.map_y + (ny - 1 - j) * L.sy;
        for (i = 0; i < nx; ++i)
            impinn_colormap(impinn__heat_t(field[(size_t)j * nx + i], lo, hi), cells + 3 * i);
        for (k = 0; k < L.sy; ++k) {
            unsigned char *p = img + 3 * ((size_t)(y0 + k) * W + L.map_x);
            for (i = 0; i < L.map_w; ++i) memcpy(p + 3 * i, cells + 3 * (i / L.sx), 3);
        }
    }
    /* The bar: t = 1 on the top row, 0 on the bottom row. */
    for (k = 0; k < L.map_h; ++k) {
        unsigned char c[3];
        impinn_colormap(L.map_h > 1 ? 1.0 - (double)k / (L.map_h - 1) : 0.5, c);
        impinn__fill_rect(img, W, L.bar_x, L.map_y + k, L.bar_w, 1, c);
    }
    impinn__frame_rect(img, W, L.map_x, L.map_y, L.map_w, L.map_h, ink);
    impinn__frame_rect(img, W, L.bar_x, L.map_y, L.bar_w, L.map_h, ink);
    /* Labels hi, middle, lo centred on the bar's top, middle and bottom rows (no tick marks:
       beside a number they read as a minus sign). */
    for (k = 0; k < 3; ++k) {
        char label[32];
        double v = k == 0 ? hi : k == 1 ? 0.5 * lo + 0.5 * hi : lo;
        int row = L.map_y + (k == 0 ? 0 : k == 1 ? (L.map_h - 1) / 2 : L.map_h - 1);
        snprintf(label, sizeof label, "%.4g", v);
        impinn__draw_text(img, W, H, L.label_x, row - (7 * L.font) / 2, L.font, label, ink);
    }
    if (title) {
        /* Shrink the font when the title is too wide; what still does not fit is clipped. */
        int font = impinn__text_width(title, L.font) <= W - 2 * L.map_x ? L.font : 1;
        impinn__draw_text(img, W, H, L.map_x, L.title_y, font, title, ink);
    }
    r = impinn_png_write_rgb(path, W, H, img, err);
    IMPINN_FREE(img);
    IMPINN_FREE(cells);
    return r;
}

/* ---- SVG plots */

IMPINN_DEF void impinn_plot_init(impinn_plot *plot, const char *title, const char *xlabel,
                                 const char *ylabel)
{
    memset(plot, 0, sizeof *plot);
    plot->title = title;
    plot->xlabel = xlabel;
    plot->ylabel = ylabel;
}

IMPINN_DEF int impinn_plot_add(impinn_plot *plot, const char *name, int n, const double *x,
                               const double *y)
{
    impinn_plot_series *s;
    if (!plot || n < 0 || plot->n_series < 0 || plot->n_series >= IMPINN_PLOT_MAX_SERIES)
        return -1;
    s = &plot->series[plot->n_series];
    memset(s, 0, sizeof *s);
    s->name = name;
    s->n = n;
    s->x = x;
    s->y = y;
    return plot->n_series++;
}

/* tab10 (matplotlib's default cycle), then black and six lighter tab20 shades. */
static const char *const impinn__palette[IMPINN_PLOT_MAX_SERIES] = {
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#000000", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5"};

/* One plot axis: the data range in plotting coordinates (log10 of the value on a log axis) and
   the pixel interval it maps to. */
typedef struct impinn__axis {
    int log;
    double a, b;     /* plotting-coordinate range, a < b */
    double p0, p1;   /* pixels of a and b */
} impinn__axis;

static double impinn__axis_px(const impinn__axis *ax, double c)
{
    return ax->p0 + (c - ax->a) / (ax->b - ax->a) * (ax->p1 - ax->p0);
}

/* Plotting coordinate of a value, or 0 with *ok = 0 when the point must be skipped. */
static double impinn__axis_coord(int log_axis, double v, int *ok)
{
    if (!impinn__finite(v) || (log_axis && !(v > 0.0))) {
        *ok = 0;
        return 0.0;
    }
    return log_axis ? log10(v) : v;
}

static void impinn__xml_text(impinn__sink *s, const char *t)
{
    for (; t && *t; ++t) {
        unsigned char ch = (unsigned char)*t;
        if (ch == '&') impinn__sink_printf(s, "&amp;");
        else if (ch == '<') impinn__sink_printf(s, "&lt;");
        else if (ch == '>') impinn__sink_printf(s, "&gt;");
        else if (ch == '"') impinn__sink_printf(s, "&quot;");
        else if (ch == '\'') impinn__sink_printf(s, "&apos;");
        else if (ch < 0x20) impinn__sink_printf(s, "?"); /* XML 1.0 forbids control characters */
        else impinn__sink_put(s, &ch, 1);
    }
}

/* A linear tick label: fixed point with as many decimals as the tick step needs, or
   exponential with as many digits as tell the ticks apart when values are huge or tiny. */
static void impinn__tick_label(char *buf, size_t cap, double v, double step, double vmax)
{
    int dec = (int)ceil(-log10(step) - 1e-9);
    if (fabs(v) < 0.5 * step) v = 0.0; /* no "-0" or 1e-17 at zero */
    if (vmax >= 1e6 || vmax < 1e-4) {
        int digits = (int)floor(log10(vmax) + 1e-9) - (int)floor(log10(step) + 1e-9);
        if (digits < 0) digits = 0;
        if (digits > 15) digits = 15;
        if (v == 0.0) snprintf(buf, cap, "0");
        else snprintf(buf, cap, "%.*e", digits, v);
    } else {
        snprintf(buf, cap, "%.*f", dec > 0 ? (dec < 15 ? dec : 15) : 0, v);
    }
}

/* 1, 2 or 5 times a power of ten, near span / target. */
static double impinn__nice_step(double span, double target)
{
    double raw = span / target, mag = pow(10.0, floor(log10(raw))), norm = raw / mag;
    return (norm < 1.5 ? 1.0 : norm < 3.5 ? 2.0 : norm < 7.5 ? 5.0 : 10.0) * mag;
}

#define IMPINN__MAX_TICKS 64

typedef struct impinn__ticks {
    int n;
    double at[IMPINN__MAX_TICKS];    /* plotting coordinates */
    int decade[IMPINN__MAX_TICKS];   /* 1: label as 10^e */
    int exponent[IMPINN__MAX_TICKS];
    char label[IMPINN__MAX_TICKS][32];
    int n_minor;
    double minor[IMPINN__MAX_TICKS];
} impinn__ticks;

static void impinn__linear_ticks(impinn__ticks *t, double a, double b, int log_axis)
{
    /* On a log axis with less than a decade these are ticks in the value 10^c, placed at c. */
    double lo = log_axis ? pow(10.0, a) : a, hi = log_axis ? pow(10.0, b) : b;
    double step = impinn__nice_step(hi - lo, 5.0), vmax = fmax(fabs(lo), fabs(hi));
    double k0 = ceil(lo / step - 1e-9), k1 = floor(hi / step + 1e-9), k;
    t->n = 0;
    for (k = k0; k <= k1 && t->n < IMPINN__MAX_TICKS; k += 1.0) {
        double v = k * step;
        if (log_axis && !(v > 0.0)) continue;
        t->at[t->n] = log_axis ? log10(v) : v;
        t->decade[t->n] = 0;
        impinn__tick_label(t->label[t->n], sizeof t->label[0], v, step, vmax);
        t->n++;
    }
}

static void impinn__make_ticks(impinn__ticks *t, const impinn__axis *ax)
{
    double e0 = ceil(ax->a - 1e-9), e1 = floor(ax->b + 1e-9), e;
    t->n = t->n_minor = 0;
    if (!ax->log || e1 - e0 < 1.0) {
        impinn__linear_ticks(t, ax->a, ax->b, ax->log);
        return;
    }
    {
        /* At most ~8 labelled decades; unlabelled 2..9 x 10^k between them when each is. */
        double every = ceil((e1 - e0 + 1.0) / 8.0);
        for (e = e0; e <= e1 && t->n < IMPINN__MAX_TICKS; e += every) {
            t->at[t->n] = e;
            t->decade[t->n] = 1;
            t->exponent[t->n] = (int)e;
            t->label[t->n][0] = '\0';
            t->n++;
        }
        if (every == 1.0 && ax->b - ax->a <= 7.0) {
            for (e = floor(ax->a); e <= ax->b; e += 1.0) {
                int m;
                for (m = 2; m <= 9 && t->n_minor < IMPINN__MAX_TICKS; ++m) {
                    double c = e + log10((double)m);
                    if (c > ax->a && c < ax->b) t->minor[t->n_minor++] = c;
                }
            }
        }
    }
}

/* Plotting-coordinate range of one axis: the given one, or the data's with 4% padding. */
static void impinn__axis_range(const impinn_plot *p, int is_y, impinn__axis *ax)
{
    double given_lo = is_y ? p->y_min : p->x_min, given_hi = is_y ? p->y_max : p->x_max;
    double lo = 0.0, hi = 0.0;
    int have = 0, s, i;
    ax->log = is_y ? p->log_y : p->log_x;
    if (given_lo != given_hi) {
        ax->a = ax->log ? log10(given_lo) : given_lo;
        ax->b = ax->log ? log10(given_hi) : given_hi;
        return;
    }
    for (s = 0; s < p->n_series; ++s) {
        const impinn_plot_series *ser = &p->series[s];
        for (i = 0; i < ser->n; ++i) {
            int ok = 1;
            double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
            double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok), c = is_y ? cy : cx;
            (void)cx;
            if (!ok) continue;
            if (!have || c < lo) lo = c;
            if (!have || c > hi) hi = c;
            have = 1;
        }
    }
    /* Data beyond +-4e307 is clipped, so that padding and b - a stay finite. */
    lo = lo > -4e307 ? (lo < 4e307 ? lo : 4e307) : -4e307;
    hi = hi > -4e307 ? (hi < 4e307 ? hi : 4e307) : -4e307;
    if (!have) {
        lo = 0.0;
        hi = 1.0;
    } else if (hi - lo <= 1e-12 * fmax(fabs(lo), fabs(hi)) || hi == lo) {
        double pad = ax->log ? 0.5 : (lo != 0.0 ? 0.1 * fabs(lo) : 1.0);
        lo -= pad;
        hi += pad;
    } else {
        double pad = 0.04 * (hi - lo);
        lo -= pad;
        hi += pad;
    }
    ax->a = lo;
    ax->b = hi;
}

static impinn_result impinn__plot_check(const char *path, const impinn_plot *p,
                                        impinn_error *err)
{
    int s, k;
    if (p->n_series < 0 || p->n_series > IMPINN_PLOT_MAX_SERIES)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d series (0..%d allowed)", path,
                            p->n_series, IMPINN_PLOT_MAX_SERIES);
    for (s = 0; s < p->n_series; ++s) {
        const impinn_plot_series *ser = &p->series[s];
        if (ser->n < 0 || (ser->n > 0 && !ser->y))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: series %d has n = %d and y = %s",
                                path, s, ser->n, ser->y ? "data" : "NULL");
    }
    if ((p->width != 0 && (p->width < 160 || p->width > 16384)) ||
        (p->height != 0 && (p->height < 160 || p->height > 16384)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: size %d x %d (160..16384 or 0)", path,
                            p->width, p->height);
    if (p->legend < -1 || p->legend > 3)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: legend = %d (-1..3)", path,
                            p->legend);
    for (k = 0; k < 2; ++k) {
        double lo = k ? p->y_min : p->x_min, hi = k ? p->y_max : p->x_max;
        int lg = k ? p->log_y : p->log_x;
        if (lo == hi) continue;
        if (!impinn__finite(lo) || !impinn__finite(hi) || lo > hi || (lg && !(lo > 0.0)))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %c range [%g, %g] is invalid%s",
                                path, k ? 'y' : 'x', lo, hi, lg ? " for a log axis" : "");
    }
    return IMPINN_OK;
}

/* A tick label as SVG text content: "10" with a superscript exponent for decades. */
static void impinn__svg_tick_text(impinn__sink *s, const impinn__ticks *t, int k)
{
    if (t->decade[k])
        impinn__sink_printf(s, "10<tspan dy=\"-5\" font-size=\"9\">%d</tspan>", t->exponent[k]);
    else
        impinn__xml_text(s, t->label[k]);
}

/* Approximate width of a label in pixels at 12 px sans-serif (digits are ~0.55 em). */
static double impinn__tick_text_px(const impinn__ticks *t, int k)
{
    if (t->decade[k]) {
        char e[16];
        snprintf(e, sizeof e, "%d", t->exponent[k]);
        return 14.0 + 5.0 * (double)strlen(e);
    }
    return 7.0 * (double)strlen(t->label[k]);
}

IMPINN_DEF impinn_result impinn_plot_write_svg(const char *path, const impinn_plot *p,
                                               impinn_error *err)
{
    impinn__sink s;
    impinn__axis ax, ay;
    impinn__ticks tx, ty;
    impinn_result r;
    double W, H, left, right = 16.0, top, bottom, widest = 0.0;
    int k, i, n_legend = 0, name_chars = 0;
    if (!path)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_plot_write_svg: path is NULL");
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: plot is NULL", path);
    if ((r = impinn__plot_check(path, p, err)) != IMPINN_OK) return r;

    W = p->width ? p->width : 640;
    H = p->height ? p->height : 400;
    impinn__axis_range(p, 0, &ax);
    impinn__axis_range(p, 1, &ay);
    impinn__make_ticks(&tx, &ax);
    impinn__make_ticks(&ty, &ay);
    for (k = 0; k < ty.n; ++k) widest = fmax(widest, impinn__tick_text_px(&ty, k));
    left = 16.0 + widest + (p->ylabel ? 22.0 : 0.0);
    top = p->title ? 36.0 : 14.0;
    bottom = p->xlabel ? 50.0 : 30.0;
    ax.p0 = left;
    ax.p1 = W - right;
    ay.p0 = H - bottom; /* y grows downwards in SVG */
    ay.p1 = top;

    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) return r;
    impinn__sink_printf(&s,
                        "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"%g\" "
                        "height=\"%g\" viewBox=\"0 0 %g %g\"\n     font-family=\"Helvetica, "
                        "Arial, sans-serif\" font-size=\"12\">\n",
                        W, H, W, H);
    impinn__sink_printf(&s, "<rect width=\"%g\" height=\"%g\" fill=\"white\"/>\n", W, H);
    impinn__sink_printf(&s,
                        "<defs><clipPath id=\"impinn-plot-area\"><rect x=\"%.2f\" y=\"%.2f\" "
                        "width=\"%.2f\" height=\"%.2f\"/></clipPath></defs>\n",
                        left, top, ax.p1 - left, ay.p0 - top);

    /* Grid lines and ticks. */
    impinn__sink_printf(&s, "<g stroke=\"#e6e6e6\" stroke-width=\"1\">\n");
    for (k = 0; k < tx.n; ++k) {
        double x = impinn__axis_px(&ax, tx.at[k]);
        impinn__sink_printf(&s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n", x,
                            top, x, ay.p0);
    }
    for (k = 0; k < ty.n; ++k) {
        double y = impinn__axis_px(&ay, ty.at[k]);
        impinn__sink_printf(&s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n",
                            left, y, ax.p1, y);
    }
    impinn__sink_printf(&s, "</g>\n<g stroke=\"black\" stroke-width=\"1\">\n");
    for (k = 0; k < tx.n + tx.n_minor; ++k) {
        int major = k < tx.n;
        double x = impinn__axis_px(&ax, major ? tx.at[k] : tx.minor[k - tx.n]);
        impinn__sink_printf(&s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n", x,
                            ay.p0, x, ay.p0 + (major ? 5.0 : 3.0));
    }
    for (k = 0; k < ty.n + ty.n_minor; ++k) {
        int major = k < ty.n;
        double y = impinn__axis_px(&ay, major ? ty.at[k] : ty.minor[k - ty.n]);
        impinn__sink_printf(&s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\"/>\n",
                            left - (major ? 5.0 : 3.0), y, left, y);
    }
    impinn__sink_printf(&s, "</g>\n");

    /* Tick labels, title and axis labels. */
    impinn__sink_printf(&s, "<g fill=\"black\">\n");
    for (k = 0; k < tx.n; ++k) {
        impinn__sink_printf(&s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">",
                            impinn__axis_px(&ax, tx.at[k]), ay.p0 + 19.0);
        impinn__svg_tick_text(&s, &tx, k);
        impinn__sink_printf(&s, "</text>\n");
    }
    for (k = 0; k < ty.n; ++k) {
        impinn__sink_printf(&s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"end\">", left - 8.0,
                            impinn__axis_px(&ay, ty.at[k]) + 4.0);
        impinn__svg_tick_text(&s, &ty, k);
        impinn__sink_printf(&s, "</text>\n");
    }
    if (p->title) {
        impinn__sink_printf(&s,
                            "<text x=\"%.2f\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">",
                            0.5 * (left + ax.p1));
        impinn__xml_text(&s, p->title);
        impinn__sink_printf(&s, "</text>\n");
    }
    if (p->xlabel) {
        impinn__sink_printf(&s, "<text x=\"%.2f\" y=\"%.2f\" text-anchor=\"middle\">",
                            0.5 * (left + ax.p1), H - 10.0);
        impinn__xml_text(&s, p->xlabel);
        impinn__sink_printf(&s, "</text>\n");
    }
    if (p->ylabel) {
        double cy = 0.5 * (top + ay.p0);
        impinn__sink_printf(&s,
                            "<text x=\"16\" y=\"%.2f\" text-anchor=\"middle\" "
                            "transform=\"rotate(-90 16 %.2f)\">",
                            cy, cy);
        impinn__xml_text(&s, p->ylabel);
        impinn__sink_printf(&s, "</text>\n");
    }
    impinn__sink_printf(&s, "</g>\n");

    /* The series, clipped to the plot area. A path restarts (M) after every skipped point; a
       run of one point is a zero-length segment that round caps draw as a dot. */
    impinn__sink_printf(&s, "<g clip-path=\"url(#impinn-plot-area)\" fill=\"none\" "
                            "stroke-width=\"1.5\" stroke-linejoin=\"round\" "
                            "stroke-linecap=\"round\">\n");
    for (k = 0; k < p->n_series; ++k) {
        const impinn_plot_series *ser = &p->series[k];
        const char *color = ser->color ? ser->color : impinn__palette[k];
        int drawable = 0, run = 0, on_line = 0;
        for (i = 0; i < ser->n; ++i) {
            int ok = 1;
            impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
            impinn__axis_coord(p->log_y, ser->y[i], &ok);
            drawable += ok;
        }
        if (ser->name && ser->name[0]) {
            int len = (int)strlen(ser->name);
            n_legend++;
            if (len > name_chars) name_chars = len;
        }
        if (!drawable) continue;
        if (!ser->no_line) {
            impinn__sink_printf(&s, "<path stroke=\"");
            impinn__xml_text(&s, color);
            impinn__sink_printf(&s, "\" d=\"");
            for (i = 0; i < ser->n; ++i) {
                int ok = 1;
                double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
                double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok);
                if (!ok) {
                    if (run == 1) impinn__sink_printf(&s, "h0");
                    run = 0;
                    continue;
                }
                impinn__sink_printf(&s, "%s%c%.2f %.2f", on_line >= 8 ? "\n" : "",
                                    run ? 'L' : 'M', impinn__axis_px(&ax, cx),
                                    impinn__axis_px(&ay, cy));
                on_line = on_line >= 8 ? 1 : on_line + 1;
                run++;
            }
            if (run == 1) impinn__sink_printf(&s, "h0");
            impinn__sink_printf(&s, "\"/>\n");
        }
        if (ser->markers) {
            impinn__sink_printf(&s, "<g stroke=\"none\" fill=\"");
            impinn__xml_text(&s, color);
            impinn__sink_printf(&s, "\">\n");
            for (i = 0; i < ser->n; ++i) {
                int ok = 1;
                double cx = impinn__axis_coord(p->log_x, ser->x ? ser->x[i] : (double)i, &ok);
                double cy = impinn__axis_coord(p->log_y, ser->y[i], &ok);
                if (ok)
                    impinn__sink_printf(&s, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"2.5\"/>\n",
                                        impinn__axis_px(&ax, cx), impinn__axis_px(&ay, cy));
            }
            impinn__sink_printf(&s, "</g>\n");
        }
    }
    impinn__sink_printf(&s, "</g>\n");
    impinn__sink_printf(&s, "<rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
                            "fill=\"none\" stroke=\"black\"/>\n",
                        left, top, ax.p1 - left, ay.p0 - top);

    /* Legend: a sample of each named series' line and marker, then its name. */
    if (n_legend > 0 && p->legend >= 0) {
        double bw = 44.0 + 7.0 * name_chars, bh = 8.0 + 18.0 * n_legend;
        double bx = (p->legend == 1 || p->legend == 2) ? left + 8.0 : ax.p1 - 8.0 - bw;
        double by = p->legend <= 1 ? top + 8.0 : ay.p0 - 8.0 - bh, y = by + 13.0;
        impinn__sink_printf(&s,
                            "<g><rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
                            "fill=\"white\" fill-opacity=\"0.85\" stroke=\"#999999\"/>\n",
                            bx, by, bw, bh);
        for (k = 0; k < p->n_series; ++k) {
            const impinn_plot_series *ser = &p->series[k];
            const char *color = ser->color ? ser->color : impinn__palette[k];
            if (!ser->name || !ser->name[0]) continue;
            if (!ser->no_line) {
                impinn__sink_printf(&s, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" "
                                        "stroke-width=\"2\" stroke=\"",
                                    bx + 8.0, y - 4.0, bx + 30.0, y - 4.0);
                impinn__xml_text(&s, color);
                impinn__sink_printf(&s, "\"/>\n");
            }
            if (ser->markers) {
                impinn__sink_printf(&s, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"2.5\" fill=\"",
                                    bx + 19.0, y - 4.0);
                impinn__xml_text(&s, color);
                impinn__sink_printf(&s, "\"/>\n");
            }
            impinn__sink_printf(&s, "<text x=\"%.2f\" y=\"%.2f\">", bx + 36.0, y);
            impinn__xml_text(&s, ser->name);
            impinn__sink_printf(&s, "</text>\n");
            y += 18.0;
        }
        impinn__sink_printf(&s, "</g>\n");
    }
    impinn__sink_printf(&s, "</svg>\n");
    return impinn__sink_close(&s, err);
}

/* ---- VTK legacy polydata */

/* Shortest of %.15g and %.17g that reads back to x exactly. */
static void impinn__fmt_exact(char *buf, size_t cap, double x)
{
    snprintf(buf, cap, "%.15g", x);
    if (strtod(buf, NULL) != x) snprintf(buf, cap, "%.17g", x);
}

IMPINN_DEF impinn_result impinn_vtk_write(const char *path, int n_vertices, const double *xyz,
                                          int n_triangles, const int *tri, int n_fields,
                                          const char *const *field_names,
                                          const double *const *fields, impinn_error *err)
{
    impinn__sink s;
    impinn_result r;
    char a[32], b[32], c[32];
    int v, t, f;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_vtk_write: path is NULL");
    if (n_vertices < 1 || !xyz)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d vertices, xyz %s (need >= 1)",
                            path, n_vertices, xyz ? "given" : "NULL");
    if (n_triangles < 0 || n_triangles > 0x7FFFFFFF / 4 || (n_triangles > 0 && !tri))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d triangles, tri %s", path,
                            n_triangles, tri ? "given" : "NULL");
    if (n_fields < 0 || (n_fields > 0 && (!field_names || !fields)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: %d fields without names or data",
                            path, n_fields);
    for (v = 0; v < 3 * n_vertices; ++v)
        if (!impinn__finite(xyz[v]))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "%s: vertex %d has a non-finite coordinate", path, v / 3);
    for (t = 0; t < 3 * n_triangles; ++t)
        if (tri[t] < 0 || tri[t] >= n_vertices)
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "%s: triangle %d has vertex index %d outside [0, %d)", path,
                                t / 3, tri[t], n_vertices);
    for (f = 0; f < n_fields; ++f) {
        if (!field_names[f] || !field_names[f][0] || !fields[f])
            return impinn__fail(err, IMPINN_ERR_ARGUMENT, "%s: field %d has no name or no data",
                                path, f);
        for (v = 0; v < n_vertices; ++v)
            if (!impinn__finite(fields[f][v]))
                return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                    "%s: field '%s' is not finite at vertex %d", path,
                                    field_names[f], v);
    }

    if ((r = impinn__sink_open(&s, path, IMPINN__NO_BUDGET, err)) != IMPINN_OK) return r;
    impinn__sink_printf(&s, "# vtk DataFile Version 3.0\nimpinn %s surface mesh\nASCII\n"
                            "DATASET POLYDATA\nPOINTS %d double\n",
                        IMPINN_VERSION_STRING, n_vertices);
    for (v = 0; v < n_vertices && !s.failed; ++v) {
        impinn__fmt_exact(a, sizeof a, xyz[3 * v]);
        impinn__fmt_exact(b, sizeof b, xyz[3 * v + 1]);
        impinn__fmt_exact(c, sizeof c, xyz[3 * v + 2]);
        impinn__sink_printf(&s, "%s %s %s\n", a, b, c);
    }
    if (n_triangles > 0) {
        /* POLYGONS n size: size counts every integer, i.e. 4 per triangle ("3 i j k"). */
        impinn__sink_printf(&s, "POLYGONS %d %d\n", n_triangles, 4 * n_triangles);
        for (t = 0; t < n_triangles && !s.failed; ++t)
            impinn__sink_printf(&s, "3 %d %d %d\n", tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]);
    }
    if (n_fields > 0) impinn__sink_printf(&s, "POINT_DATA %d\n", n_vertices);
    for (f = 0; f < n_fields; ++f) {
        const char *nm;
        impinn__sink_printf(&s, "SCALARS ");
        for (nm = field_names[f]; *nm; ++nm) {
            char ch = (*nm == ' ' || *nm == '\t' || *nm == '\n' || *nm == '\r') ? '_' : *nm;
            impinn__sink_put(&s, &ch, 1);
        }
        impinn__sink_printf(&s, " double 1\nLOOKUP_TABLE default\n");
        for (v = 0; v < n_vertices && !s.failed; ++v) {
            impinn__fmt_exact(a, sizeof a, fields[f][v]);
            impinn__sink_printf(&s, "%s\n", a);
        }
    }
    return impinn__sink_close(&s, err);
}
