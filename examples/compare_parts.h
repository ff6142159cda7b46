/* examples/compare_parts.h: the bookkeeping of compare.c's table, so that compare.c reads as
   the comparison itself: the rows of the paper's Tables 3 and 4 with the paper's numbers,
   put to fill our two columns, write_table to print the table and write it as markdown, and
   logged_seconds to read the training time that train logged; fill_table puts what compare.c
   measured (a `measured`) into our columns, and step_seconds times a training step. Included
   by compare.c only, after impinn.h. */
#ifndef IMPINN_EXAMPLES_COMPARE_PARTS_H
#define IMPINN_EXAMPLES_COMPARE_PARTS_H

#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

static char tab[12][2][96];
static const char *metric[12] = {
    "Initial rel. L2 of U (t < T/4)", "rel. L2 of U / V at t = T",
    "Mass: balance residual at T (rel.)", "Mass: drift of int U dM at T (physics)",
    "Pattern at T: mean V, area V>0.1, wavelength", "Training / solver time",
    "Time per iteration / step", "Parameter count / DoF", "Model size",
    "Inference time (per point)", "Scheme's own mass balance", "Batch (PDE points)"};
static const char *paper[12] = {
    "2.31e-2 / -", "not given", "not given", "E_mass 0.157 / 0.258 (definition not given)",
    "anisotropic spots (both)", "773 s / 0.54 s per step", "0.077 s / 0.54 s",
    "82,690 / ~40,000 DoF", "~0.33 MB / > 5.0 MB", "< 1 ms / N/A (re-solve)", "-", "8192"};

/* Cell (r, c) of the table: c = 0 our PINN, 1 our SFEM. */
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static void put(int r, int c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(tab[r][c], sizeof tab[r][c], fmt, ap);
    va_end(ap);
}

/* The training time of the checkpoint CKPT: the last "seconds" of the loss.csv beside it
   (train writes it), or -1 when there is none. */
static double logged_seconds(const char *ckpt)
{
    char path[1100], line[512];
    double s = -1, x;
    const char *slash = strrchr(ckpt, '/');
    FILE *f;
    snprintf(path, sizeof path, "%.*sloss.csv", slash ? (int)(slash - ckpt + 1) : 0, ckpt);
    if (!(f = fopen(path, "r"))) return -1;
    while (fgets(line, sizeof line, f)) {
        const char *c = strrchr(line, ',');
        if (c && sscanf(c + 1, "%lf", &x) == 1) s = x;
    }
    fclose(f);
    return s;
}

/* The table as markdown on stdout and into `path`; 0 when the file cannot be written. */
static int write_table(const char *path)
{
    FILE *f = fopen(path, "w"), *o;
    int i, k;
    for (k = 0; k < 2; ++k) {
        if (!(o = k ? f : stdout)) break;
        fprintf(o, "| metric | our IM-PINN | our SFEM | paper (PINN / SFEM) |\n"
                   "| --- | --- | --- | --- |\n");
        for (i = 0; i < 12; ++i)
            fprintf(o, "| %s | %s | %s | %s |\n", metric[i], tab[i][0], tab[i][1], paper[i]);
    }
    return f && fclose(f) == 0;
}

/* What compare.c measures for the table: mass balances and V's patterns (PINN, SFEM), the
   early window's sums for the relative L2, errors at T, times in seconds, the iterations. */
typedef struct measured {
    impinn_mass_balance mp, ms;
    impinn_pattern_stats stp, sts;
    double num2, den2, eU, eV, solve, tinf, tint, it;
} measured;

/* The median time of 5 training steps of p, which changes the model: time it last. */
static double step_seconds(impinn_pinn *p)
{
    double steps[5], t0;
    impinn_losses L;
    int i, k;
    for (i = 0; i < 5; ++i) {
        t0 = impinn_seconds();
        impinn_pinn_step(p, &L, NULL);
        steps[i] = impinn_seconds() - t0;
        for (k = i; k > 0 && steps[k - 1] > steps[k]; --k)
            t0 = steps[k], steps[k] = steps[k - 1], steps[k - 1] = t0;
    }
    return steps[2];
}

/* Our two columns from m, the SFEM s, the model's config c, its checkpoint file and per_it,
   the seconds a training step takes. */
static void fill_table(const measured *m, const impinn_sfem *s, const impinn_pinn_config *c,
                       const char *ckpt, double per_it)
{
    double mb_sfem = impinn_sfem_mass_balance(s).residual_rel;
    double sfem_bytes = 8.0 * s->nv * 7 + 4.0 * (s->nv + 1) + 12.0 * s->nnz + 12.0 * s->ntri;
    double logged = logged_seconds(ckpt);
    struct stat st;
    stat(ckpt, &st);
    put(0, 0, "%.3g", sqrt(m->num2 / m->den2)), put(0, 1, "(reference)");
    put(1, 0, "%.3g / %.3g", m->eU, m->eV), put(1, 1, "(reference)");
    put(2, 0, "%+.3g", m->mp.residual_rel), put(2, 1, "%+.3g", m->ms.residual_rel);
    put(3, 0, "%+.3g (%+.1f%%)", m->mp.drift, 100 * m->mp.drift / m->mp.mass0);
    put(3, 1, "%+.3g (%+.1f%%)", m->ms.drift, 100 * m->ms.drift / m->ms.mass0);
    put(4, 0, "%.3f, %.2f, %.3f", m->stp.mean, m->stp.area_fraction, m->stp.wavelength);
    put(4, 1, "%.3f, %.2f, %.3f", m->sts.mean, m->sts.area_fraction, m->sts.wavelength);
    if (logged >= 0) put(5, 0, "%.1f s (loss.csv)", logged);
    else put(5, 0, "~%.0f s (%.0f it x %.3f s)", per_it * m->it, m->it, per_it);
    put(5, 1, "%.2f s (%ld steps)", m->solve, s->steps);
    put(6, 0, "%.3f s", per_it), put(6, 1, "%.2f ms", 1e3 * s->total_step_seconds / s->steps);
    put(7, 0, "%zu", impinn_pinn_param_count(c));
    put(7, 1, "%d vertices (%d unknowns)", s->nv, 2 * s->nv);
    put(8, 0, "%.2f MB (float; file %.2f MB)", 4e-6 * (double)impinn_pinn_param_count(c),
        (double)st.st_size * 1e-6);
    put(8, 1, "%.2f MB (K, mass, mesh, fields)", sfem_bytes * 1e-6);
    put(9, 0, "%.3g us", 1e6 * m->tinf);
    put(9, 1, "%.3g us interpolation (after a solve)", 1e6 * m->tint);
    put(10, 0, "-"), put(10, 1, "%+.1e", mb_sfem);
    put(11, 0, "%d", c->n_pde), put(11, 1, "-");
}

#endif /* IMPINN_EXAMPLES_COMPARE_PARTS_H */
