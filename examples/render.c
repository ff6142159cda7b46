/* render: a 3D picture of the lifted cloth r(u,v) = (u, v, z(u,v)) coloured by V (viridis) with
   Lambert shading, drawn by a small software rasterizer (perspective camera, z-buffer, Gouraud,
   2x2 supersampling) into a PNG. V comes from a checkpoint (the PINN at time t) or, without one,
   from an SFEM run of the default cloth (or a scene file) to time t.
     build/render [CKPT | --scene FILE] [--t T] [--n N] [--out PNG] [--size W] [--az DEG]
                  [--el DEG] [--zscale S] [--range LO HI] */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <sys/stat.h>

#define M 256 /* render mesh: M x M vertices over the parametric square */

/* Per vertex of the render mesh: (u, v), V, the pixel (sx, sy) and depth sd, the shade. */
static double mu[M * M], mv[M * M], V[M * M], sx[M * M], sy[M * M], sd[M * M], shade[M * M];

static double num(const char *flag, const char *v, double lo, double hi)
{
    double x = 0;
    if (!ex_number("render", flag, v, lo, hi, &x)) exit(2);
    return x;
}

static void usage(void)
{
    printf("usage: render [CKPT | --scene FILE] [options]\n"
           "  CKPT          colour by the PINN's V from this checkpoint (its scene)\n"
           "  --scene FILE  without CKPT: SFEM on this scene (default: the embedded cloth)\n"
           "  --t T         time to show (default: the scene's T)\n"
           "  --n N         SFEM vertices per side, 8..800 (default 200)\n"
           "  --out PNG     output file (default out/render.png)\n"
           "  --size W      image width in pixels, 64..4096 (default 900; height 3/4 of it)\n"
           "  --az DEG      camera azimuth (default -60), --el DEG elevation 5..90 (default 35)\n"
           "  --zscale S    vertical exaggeration, 0..20 (default 1: true shape)\n"
           "  --range LO HI colour scale of V (default: the data's range)\n");
}

static double dot(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
static void normalize(double *a)
{
    double l = sqrt(dot(a, a));
    a[0] /= l, a[1] /= l, a[2] /= l;
}

/* V at time *t on the render mesh, of the PINN or the SFEM, and its scene; 1 on failure. */
static int compute_v(const char *ckpt, const char *scene, int n, double *t, impinn_scene *sc)
{
    impinn_error err;
    int i;
    for (i = 0; i < M * M; ++i) mu[i] = (i % M) / (M - 1.0), mv[i] = (i / M) / (M - 1.0);
    if (ckpt) { /* the PINN's V on the render mesh */
        impinn_pinn *p;
        impinn_metric_grid mesh = {.n = M, .u = mu, .v = mv}; /* the render mesh's vertices */
        impinn_window_info w;
        double tmax;
        if (impinn_pinn_load(&p, ckpt, &err) != IMPINN_OK) return ex_fail("render", &err);
        *sc = *impinn_pinn_scene(p);
        tmax = impinn_pinn_window(p, &w, NULL) == IMPINN_OK ? w.horizon : sc->T; /* marching */
        if (*t < 0 || *t > tmax) *t = tmax;
        if (impinn_pinn_eval_grid(p, &mesh, *t, NULL, V, &err)) return ex_fail("render", &err);
        impinn_pinn_destroy(p);
    } else { /* the SFEM's V, interpolated onto the render mesh */
        impinn_sfem s;
        impinn_sfem_config o;
        if ((i = ex_scene("render", scene, NULL, 0, sc)) != 0) return i;
        if (*t < 0) *t = sc->T;
        impinn_sfem_config_init(&o);
        o.n = n;
        if (impinn_sfem_create(&s, sc, &o, &err) || impinn_sfem_advance_to(&s, *t, &err))
            return ex_fail("render", &err);
        for (i = 0; i < M * M; ++i) V[i] = impinn_sfem_interpolate(&s, s.V, mu[i], mv[i]);
        impinn_sfem_destroy(&s);
    }
    return 0;
}

/* The cloth seen by the camera onto the white SW x SH canvas big, z-buffered in zb, coloured
   by V on [lo, hi] and shaded. */
static void draw(const impinn_scene *sc, double az, double el, double zs, double lo, double hi,
                 int SW, int SH, double *zb, unsigned char *big)
{
    double cam[3], fw[3], rt[3], up[3], light[3], focal;
    int i, j, k;
    /* Camera on a sphere around the cloth's centre, looking at it; light from above-left. */
    az *= IMPINN__PI / 180, el *= IMPINN__PI / 180;
    cam[0] = 0.5 + 2.3 * cos(el) * cos(az), cam[1] = 0.5 + 2.3 * cos(el) * sin(az);
    cam[2] = 2.3 * sin(el);
    fw[0] = 0.5 - cam[0], fw[1] = 0.5 - cam[1], fw[2] = -cam[2], normalize(fw);
    rt[0] = fw[1], rt[1] = -fw[0], rt[2] = 0, normalize(rt); /* fw x (0, 0, 1) */
    up[0] = rt[1] * fw[2] - rt[2] * fw[1], up[1] = rt[2] * fw[0] - rt[0] * fw[2];
    up[2] = rt[0] * fw[1] - rt[1] * fw[0];
    for (k = 0; k < 3; ++k) light[k] = 0.5 * up[k] - 0.6 * rt[k] - 0.6 * fw[k];
    normalize(light);
    focal = 0.5 * SW / tan(20.0 * IMPINN__PI / 180); /* 40 degrees across */
    for (i = 0; i < M * M; ++i) { /* project every vertex; Lambert shade from the true normal */
        impinn_geom g;
        double p[3], nr[3];
        impinn_geometry(sc, mu[i], mv[i], &g);
        p[0] = mu[i] - cam[0], p[1] = mv[i] - cam[1], p[2] = zs * g.z - cam[2];
        nr[0] = -zs * g.zu, nr[1] = -zs * g.zv, nr[2] = 1, normalize(nr);
        sd[i] = dot(p, fw);
        sx[i] = 0.5 * SW + focal * dot(p, rt) / sd[i];
        sy[i] = 0.5 * SH - focal * dot(p, up) / sd[i];
        shade[i] = 0.3 + 0.7 * fabs(dot(nr, light)); /* two-sided */
    }
    for (i = 0; i < SW * SH; ++i) zb[i] = 1e300;
    memset(big, 255, (size_t)SW * SH * 3);
    for (j = 0; j < M - 1; ++j)
        for (i = 0; i < M - 1; ++i)
            for (k = 0; k < 2; ++k) { /* two triangles a cell, scanned over their bounding box */
                const int a = j * M + i, t3[3] = {a, k ? a + M + 1 : a + 1, k ? a + M : a + M + 1};
                const double area = (sx[t3[1]] - sx[t3[0]]) * (sy[t3[2]] - sy[t3[0]]) -
                                    (sx[t3[2]] - sx[t3[0]]) * (sy[t3[1]] - sy[t3[0]]);
                int x, y, x0, x1, y0, y1;
                if (fabs(area) < 1e-12) continue;
                x0 = (int)floor(fmin(sx[t3[0]], fmin(sx[t3[1]], sx[t3[2]])));
                y0 = (int)floor(fmin(sy[t3[0]], fmin(sy[t3[1]], sy[t3[2]])));
                x1 = (int)ceil(fmax(sx[t3[0]], fmax(sx[t3[1]], sx[t3[2]])));
                y1 = (int)ceil(fmax(sy[t3[0]], fmax(sy[t3[1]], sy[t3[2]])));
                for (y = y0 < 0 ? 0 : y0; y <= y1 && y < SH; ++y)
                    for (x = x0 < 0 ? 0 : x0; x <= x1 && x < SW; ++x) {
                        double px = x + 0.5, py = y + 0.5, b[3], d, val, sh;
                        unsigned char rgb[3];
                        int q;
                        for (q = 0; q < 3; ++q) { /* barycentric weight of corner q */
                            int e1 = t3[(q + 1) % 3], e2 = t3[(q + 2) % 3];
                            b[q] = ((sx[e2] - sx[e1]) * (py - sy[e1]) -
                                    (px - sx[e1]) * (sy[e2] - sy[e1])) / area;
                        }
                        if (b[0] < 0 || b[1] < 0 || b[2] < 0) continue;
                        d = b[0] * sd[t3[0]] + b[1] * sd[t3[1]] + b[2] * sd[t3[2]];
                        if (d >= zb[y * SW + x]) continue;
                        zb[y * SW + x] = d;
                        val = b[0] * V[t3[0]] + b[1] * V[t3[1]] + b[2] * V[t3[2]];
                        sh = b[0] * shade[t3[0]] + b[1] * shade[t3[1]] + b[2] * shade[t3[2]];
                        impinn_colormap((val - lo) / (hi - lo), rgb);
                        for (q = 0; q < 3; ++q)
                            big[3 * (y * SW + x) + q] = (unsigned char)(rgb[q] * sh);
                    }
            }
}

int main(int argc, char **argv)
{
    const char *ckpt = NULL, *scene_path = NULL, *out = "out/render.png";
    double t = -1, az = -60, el = 35, zs = 1, lo, hi, rlo = 0, rhi = 0, *zb;
    int n = 200, W = 900, H, SW, SH, i, j, k;
    unsigned char *img, *big;
    impinn_scene sc;
    impinn_error err;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        else if (!strcmp(a, "--t")) t = num(a, v, 0, 1e9), ++i;
        else if (!strcmp(a, "--n")) n = (int)num(a, v, 8, 800), ++i;
        else if (!strcmp(a, "--size")) W = (int)num(a, v, 64, 4096), ++i;
        else if (!strcmp(a, "--az")) az = num(a, v, -360, 360), ++i;
        else if (!strcmp(a, "--el")) el = num(a, v, 5, 90), ++i;
        else if (!strcmp(a, "--zscale")) zs = num(a, v, 0, 20), ++i;
        else if (!strcmp(a, "--range") && i + 2 < argc)
            rlo = num(a, argv[i + 1], -1e9, 1e9), rhi = num(a, argv[i + 2], rlo, 1e9), i += 2;
        else if ((!strcmp(a, "--out") || !strcmp(a, "--scene")) && v && *v)
            *(a[2] == 'o' ? &out : &scene_path) = v, ++i;
        else if (a[0] == '-' || ckpt) return fprintf(stderr, "render: bad argument '%s'\n", a), 2;
        else ckpt = a;
    }
    if (!strcmp(out, "out/render.png")) mkdir("out", 0777);
    if (ckpt && scene_path) return fprintf(stderr, "render: give a checkpoint or --scene\n"), 2;
    if (compute_v(ckpt, scene_path, n, &t, &sc)) return 1;
    impinn_field_range(V, M * M, &lo, &hi);
    printf("render: V at t = %g in [%.4g, %.4g]\n", t, lo, hi);
    if (rhi > rlo) lo = rlo, hi = rhi;
    if (hi <= lo) hi = lo + 1;
    H = W * 3 / 4, SW = 2 * W, SH = 2 * H; /* drawn at twice the size, then filtered */
    zb = (double *)malloc(sizeof(double) * SW * SH);
    big = (unsigned char *)malloc((size_t)SW * SH * 3);
    img = (unsigned char *)malloc((size_t)W * H * 3);
    if (!zb || !big || !img) return fprintf(stderr, "render: out of memory\n"), 1;
    draw(&sc, az, el, zs, lo, hi, SW, SH, zb, big);
    for (j = 0; j < H; ++j) /* 2 x 2 box filter */
        for (i = 0; i < W; ++i)
            for (k = 0; k < 3; ++k) {
                const unsigned char *s0 = big + 3 * ((2 * j) * SW + 2 * i) + k;
                img[3 * (j * W + i) + k] =
                    (unsigned char)((s0[0] + s0[3] + s0[3 * SW] + s0[3 * SW + 3] + 2) / 4);
            }
    if (impinn_png_write_rgb(out, W, H, img, &err) != IMPINN_OK) return ex_fail("render", &err);
    printf("render: %s (%s), colours [%.4g, %.4g], zscale %g -> %s (%d x %d)\n",
           ckpt ? ckpt : scene_path ? scene_path : "default cloth", ckpt ? "PINN" : "SFEM", lo,
           hi, zs, out, W, H);
    free(zb), free(big), free(img);
    return 0;
}
