/* Files stay C-formatted in a decimal-comma locale (run by tests/locale.sh with
   LC_ALL=de_DE.UTF-8): an application that calls setlocale(LC_ALL, "") must still read and
   write scene text, checkpoints, SVG and VTK with '.' as the decimal point, and files written
   there must read back in the "C" locale. Ends with "N passed, M failed". */
#define IMPINN_IMPLEMENTATION
#include "../impinn.h"
#include "harness.h"

#include <locale.h>
#include <stdlib.h>

static char *read_all(const char *path)
{
    unsigned char *b = NULL;
    size_t n = 0;
    return impinn__read_file(path, 1u << 26, &b, &n, NULL) == IMPINN_OK ? (char *)b : NULL;
}

/* No number in the file was written with a comma: a digit, ',' and a digit never meet. */
static int no_decimal_comma(const char *text)
{
    const char *c;
    for (c = text; c && *c; ++c)
        if (*c == ',' && c > text && c[-1] >= '0' && c[-1] <= '9' && c[1] >= '0' && c[1] <= '9')
            return 0;
    return text != NULL;
}

static void locale_scene_text_reads_and_writes_c_numbers(void)
{
    impinn_scene a, b;
    impinn_error e;
    char *text;
    size_t n;
    CHECK(impinn_scene_init_cloth(&a, &e) == IMPINN_OK); /* the embedded text has "F0 = 0.04" */
    CHECK(a.F0 == 0.04 && a.Du == 2e-5);
    n = impinn_scene_to_text(&a, NULL, 0);
    text = (char *)malloc(n + 1);
    if (!text) return;
    impinn_scene_to_text(&a, text, n + 1);
    CHECK(no_decimal_comma(text) && strstr(text, "F0 = 0.04") != NULL);
    impinn_scene_init_flat(&b);
    CHECK(impinn_scene_parse(&b, text, "to_text", &e) == IMPINN_OK);
    CHECK(b.F0 == a.F0 && b.k == a.k && b.wrinkle[0].amplitude == a.wrinkle[0].amplitude);
    free(text);
    impinn_scene_init_flat(&b);
    CHECK(impinn_scene_parse(&b, "F0 = 0,05\n", "comma", &e) == IMPINN_ERR_PARSE);
    CHECK(strstr(e.message, "'0,05' is not a number") != NULL);
}

static void locale_svg_and_vtk_numbers_use_a_point(void)
{
    const char *svg = "build/tests/locale.svg", *vtk = "build/tests/locale.vtk";
    double x[3] = {0.25, 0.5, 0.75}, y[3] = {1.5, 2.25, 3.125};
    double xyz[9] = {0.1, 0.2, 0.3, 1.5, 0.25, 0.125, 0.5, 1.25, 2.5}, f[3] = {0.5, 1.5, 2.5};
    const double *fields[1] = {f};
    const char *names[1] = {"V"};
    int tri[3] = {0, 1, 2};
    impinn_plot plot;
    char *text;
    impinn_plot_init(&plot, "LOCALE", "x", "y");
    impinn_plot_add(&plot, "series", 3, x, y);
    CHECK(impinn_plot_write_svg(svg, &plot, NULL) == IMPINN_OK);
    text = read_all(svg);
    CHECK(no_decimal_comma(text) && strstr(text, ".") != NULL);
    free(text);
    CHECK(impinn_vtk_write(vtk, 3, xyz, 1, tri, 1, names, fields, NULL) == IMPINN_OK);
    text = read_all(vtk);
    CHECK(no_decimal_comma(text) && strstr(text, "0.1 0.2 0.3\n") != NULL);
    free(text);
    remove(svg);
    remove(vtk);
}

/* A checkpoint saved here loads in the C locale (its scene text is C text). */
static void locale_checkpoint_saved_here_loads_in_c(void)
{
    const char *path = "build/tests/locale.ckpt";
    impinn_scene s;
    impinn_pinn_config c;
    impinn_pinn *p = NULL, *q = NULL;
    impinn_error e;
    impinn_scene_init_cloth(&s, NULL);
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 4;
    c.depth = 1;
    c.width = 6;
    c.n_pde = 32;
    c.n_bc = c.n_ic = 8;
    c.mass_slices = 4;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_save(p, path, &e) == IMPINN_OK);
    setlocale(LC_ALL, "C");
    CHECK(impinn_pinn_load(&q, path, &e) == IMPINN_OK);
    if (q) CHECK(impinn_pinn_scene(q)->F0 == 0.04);
    setlocale(LC_ALL, "");
    impinn_pinn_destroy(q);
    impinn_pinn_destroy(p);
    remove(path);
}

int main(void)
{
    char t[8];
    setlocale(LC_ALL, "");
    snprintf(t, sizeof t, "%.1f", 0.5);
    if (strcmp(t, "0,5") != 0) {
        printf("skip locale tests: the locale prints 0.5 as '%s', not '0,5' (LC_ALL=%s)\n", t,
               getenv("LC_ALL") ? getenv("LC_ALL") : "");
        printf("0 passed, 0 failed\n");
        return 0;
    }
    printf("impinn %s locale tests in %s\n", impinn_version(), setlocale(LC_NUMERIC, NULL));
    RUN(locale_scene_text_reads_and_writes_c_numbers);
    RUN(locale_svg_and_vtk_numbers_use_a_point);
    RUN(locale_checkpoint_saved_here_loads_in_c);
    printf("%d passed, %d failed\n", harness_passed, harness_failed);
    return harness_failed ? 1 : 0;
}
