/* ==========================================================================================
   5. Output: pictures where people would rather look than read.
     PNG      8-bit RGB, no dependency (stored deflate blocks: exact bytes, ~3 bytes a pixel)
     heat map a scalar field over the parametric square in viridis, with a labelled colour bar
     SVG      line plots (loss histories, accuracy vs time) with linear or log axes
     VTK      legacy ASCII polydata: a triangle mesh with per-vertex fields (ParaView, VisIt)
   Every writer replaces its file atomically: <path> keeps its old content or gets the complete
   new one, never a partial file (a "<path>.tmp" is written, then renamed). Each returns
   impinn_result and, on error, names the path in err. Thread safe when threads write different
   paths. Numbers are printed with printf: keep LC_NUMERIC at "C" (a decimal point, not a comma).
   ========================================================================================== */

/* CRC-32 of n bytes: the one of PNG, zlib, gzip and ZIP (reflected polynomial 0xEDB88320,
   initial value and final xor 0xFFFFFFFF). impinn_crc32("123456789", 9) == 0xCBF43926.
   data may be NULL when n == 0. Thread safe (constant tables only). */
IMPINN_DEF uint32_t impinn_crc32(const void *data, size_t n);
/* Continue a CRC-32 over more bytes, like zlib's crc32(crc, buf, len): start from crc = 0;
   impinn_crc32_update(impinn_crc32(a, na), b, nb) is the CRC-32 of a followed by b. */
IMPINN_DEF uint32_t impinn_crc32_update(uint32_t crc, const void *data, size_t n);

/* Write an 8-bit RGB PNG. rgb holds width * height * 3 bytes: row-major, top row first, R G B
   per pixel (sRGB). width, height >= 1 and the image must fit one IDAT chunk (3 w h + h < 2^31,
   about 700 megapixels). Uncompressed, so the file is ~3 w h bytes. Errors: IMPINN_ERR_ARGUMENT
   (NULL, sizes), IMPINN_ERR_IO (cannot create or write the file). */
IMPINN_DEF impinn_result impinn_png_write_rgb(const char *path, int width, int height,
                                              const unsigned char *rgb, impinn_error *err);

/* The viridis colour map (matplotlib's: perceptually uniform, lightness increasing, readable in
   grey and by colour-blind viewers). t in [0, 1] -> 8-bit sRGB in rgb[0..2]: t = 0 is #440154
   (dark purple), t = 1 is #FDE725 (yellow). t is clamped to [0, 1] (+Inf gives the t = 1 colour);
   NaN gives magenta #FF00FF, which viridis never uses. Piecewise linear through 52 of the 256
   table entries (within 1/255 of the full table). Thread safe. */
IMPINN_DEF void impinn_colormap(double t, unsigned char rgb[3]);

/* Smallest and largest finite value of f[0..n-1], NaN and +-Inf ignored. Returns how many values
   are finite; when none, *lo = *hi = 0. lo or hi may be NULL; f may be NULL when n == 0. */
IMPINN_DEF size_t impinn_field_range(const double *f, size_t n, double *lo, double *hi);

/* Heat map PNG of a field on an nx x ny grid over the parametric square: field[j * nx + i] is
   the value at (u_i, v_j); u runs left to right and v bottom to top (v = 1 is the top row).
   Colours: impinn_colormap((value - lo) / (hi - lo)); values outside [lo, hi] clamp to the end
   colours and NaN is magenta. lo == hi (e.g. both 0) means the data's range, exactly as
   impinn_field_range computes it (call that to print the range; a constant field shows the middle
   colour). Each axis with fewer than 256 cells is enlarged by pixel repetition (an integer
   factor per axis) to at least 256 pixels. A colour bar on the right is labelled with hi, the
   middle and lo (printf "%.4g") and title (NULL: none) is printed above the map, in a built-in
   5x7 pixel font: digits, A-Z, space and + - . , : = ( ) [ ] / _ % ' ! ? < > * ^ |; lower case
   prints as upper case, other characters as '?'. Errors: IMPINN_ERR_ARGUMENT (NULL, nx or ny < 1,
   nx or ny > 16384, non-finite lo or hi, lo > hi), IMPINN_ERR_NOMEM, IMPINN_ERR_IO. */
IMPINN_DEF impinn_result impinn_heatmap_write(const char *path, const double *field, int nx,
                                              int ny, double lo, double hi, const char *title,
                                              impinn_error *err);

/* SVG line plots. A zero-filled impinn_plot is a valid empty plot with every default; fill it
   directly or with impinn_plot_init and impinn_plot_add. The plot only points at the caller's
   strings and arrays (nothing is copied or freed): they must live until it is written. */
#define IMPINN_PLOT_MAX_SERIES 16

typedef struct impinn_plot_series {
    const char *name;  /* legend text; NULL or "": not in the legend */
    int n;             /* number of points, >= 0 */
    const double *x;   /* n abscissae; NULL: x_i = i (0, 1, 2, ...) */
    const double *y;   /* n ordinates; non-NULL when n > 0 */
    const char *color; /* any SVG colour ("#d62728", "black"); NULL: palette colour number k */
    int markers;       /* nonzero: a dot at every drawn point */
    int no_line;       /* nonzero: no connecting line (markers only, if markers is set) */
} impinn_plot_series;

typedef struct impinn_plot {
    const char *title, *xlabel, *ylabel; /* NULL: none */
    int log_x, log_y;     /* nonzero: logarithmic axis, ticks at decades */
    double x_min, x_max;  /* axis range; x_min == x_max (e.g. both 0): from the data */
    double y_min, y_max;  /* likewise; a given range clips what lies outside it */
    int width, height;    /* picture size in pixels, 160..16384; 0: 640 and 400 */
    int legend;           /* 0: upper right, 1: upper left, 2: lower left, 3: lower right,
                             -1: no legend */
    int n_series;         /* 0..IMPINN_PLOT_MAX_SERIES */
    impinn_plot_series series[IMPINN_PLOT_MAX_SERIES];
} impinn_plot;

/* Zero *plot (every default) and set its title and axis labels (each may be NULL). */
IMPINN_DEF void impinn_plot_init(impinn_plot *plot, const char *title, const char *xlabel,
                                 const char *ylabel);
/* Append a series of n points (x may be NULL: x_i = i); other fields of the series stay zero,
   set them through plot->series[index]. Returns the index, or -1 when the plot already has
   IMPINN_PLOT_MAX_SERIES series or n < 0. */
IMPINN_DEF int impinn_plot_add(impinn_plot *plot, const char *name, int n, const double *x,
                               const double *y);
/* Write the plot as SVG 1.1: a frame with ticks, numeric tick labels and light grid lines (on a
   log axis at decades, labelled 10^k, with unlabelled ticks at 2..9 x 10^k), title, axis labels,
   a legend and one <path> per series that has a drawable point (distinct palette colours; each
   path breaks where points are skipped). A point is skipped when x or y is NaN or +-Inf, or is
   <= 0 on a log axis. Text is XML-escaped. Errors: IMPINN_ERR_ARGUMENT (NULL plot, n_series,
   a series with n < 0 or a NULL y, size, legend, a range that is not finite, min > max or
   <= 0 on a log axis), IMPINN_ERR_IO. */
IMPINN_DEF impinn_result impinn_plot_write_svg(const char *path, const impinn_plot *plot,
                                               impinn_error *err);

/* Write a triangle mesh as legacy VTK (ASCII "# vtk DataFile Version 3.0", DATASET POLYDATA):
   POINTS from xyz (3 doubles per vertex), POLYGONS from tri (3 zero-based vertex indices per
   triangle, left out when n_triangles == 0) and, when n_fields > 0, POINT_DATA with one
   "SCALARS <name> double 1" / "LOOKUP_TABLE default" block per field (fields[f][v] is field f at
   vertex v; whitespace in names becomes '_'). Numbers use the shortest of %.15g and %.17g that
   reads back to the same double, so the file round-trips exactly. Errors: IMPINN_ERR_ARGUMENT
   (n_vertices < 1, NULL arrays, a triangle index outside [0, n_vertices), a non-finite
   coordinate or field value, an empty field name), IMPINN_ERR_IO. Nothing is written on error. */
IMPINN_DEF impinn_result impinn_vtk_write(const char *path, int n_vertices, const double *xyz,
                                          int n_triangles, const int *tri, int n_fields,
                                          const char *const *field_names,
                                          const double *const *fields, impinn_error *err);
