/* examples/compare_parts.h: the bookkeeping of compare.c's table, so that compare.c reads as
   the comparison itself: the rows of the paper's Tables 3 and 4 with the paper's numbers,
   put to fill our two columns, write_table to print the table and write it as markdown, and
   logged_seconds to read the training time that train logged. Included by compare.c only. */
#ifndef IMPINN_EXAMPLES_COMPARE_PARTS_H
#define IMPINN_EXAMPLES_COMPARE_PARTS_H

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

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

#endif /* IMPINN_EXAMPLES_COMPARE_PARTS_H */
