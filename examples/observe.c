/* observe: synthetic observations of a pattern, for trying out an inverse problem when the
   answer is known. Runs the SFEM on the scene with the coefficients you set and writes V (and
   U with --with-U) at random points at each time, with relative noise, as the CSV that
   build/infer reads (impinn_observations_add_sfem, impinn_observations_save).
     build/observe OUT.csv [scene] [--set NAME=VALUE]... [--times T1,T2,...] [--points N]
                   [--noise X] [--with-U] [--n N] [--dt DT] [--seed S]
   Siblings: infer.c fits the coefficients back; sfem.c runs the solver alone. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#define PROG "observe"
enum { MAX_TIMES = 64 };

static void usage(void)
{
    printf("usage: observe OUT.csv [scene] [--set NAME=VALUE]... [--times T1,T2,...]\n"
           "               [--points N] [--noise X] [--with-U] [--n N] [--dt DT] [--seed S]\n"
           "  scene        scene file (default: the embedded cloth)\n"
           "  --set K=V    a coefficient the pattern is made with: F0, k, Du, Dv or eps\n"
           "  --times L    observation times (default 100,200,300,400,500)\n"
           "  --points N   random points per time (default 1000)\n"
           "  --noise X    relative noise, 0.01 = 1%% (default 0)\n"
           "  --with-U     observe U too (default: V only, as an image shows it)\n"
           "  --n N        SFEM vertices per side (default 200)\n"
           "  --dt DT      SFEM time step (SBDF2; default 0.25)\n"
           "  --seed S     seed of the points and the noise (default 1)\n");
}

int main(int argc, char **argv)
{
    const char *out = NULL, *scene_path = NULL, *sets[8], *tlist = "100,200,300,400,500";
    long points = 1000, n = 200, seed = 1;
    double times[MAX_TIMES], noise = 0.0, dt = 0.25;
    int i, j, nt, nsets = 0, with_U = 0, rc;
    static impinn_scene scene;
    impinn_sfem_config opt;
    impinn_sfem s;
    impinn_observations obs;
    impinn_rng rng;
    impinn_error err;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, takes = a[0] == '-' && strcmp(a, "--with-U") != 0;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (!strcmp(a, "--with-U")) with_U = 1;
        else if (!takes && !out) out = a;
        else if (!takes && !scene_path) scene_path = a;
        else if (!takes) return fprintf(stderr, PROG ": unexpected argument '%s'\n", a), 2;
        else if (!strcmp(a, "--set") && v && nsets < 8) sets[nsets++] = v;
        else if (!strcmp(a, "--times")) ok = ex_text(PROG, a, v, &tlist);
        else if (!strcmp(a, "--points")) ok = ex_integer(PROG, a, v, 1, 10000000L, &points);
        else if (!strcmp(a, "--noise")) ok = ex_number(PROG, a, v, 0, 1, &noise);
        else if (!strcmp(a, "--n")) ok = ex_integer(PROG, a, v, 2, 4096, &n);
        else if (!strcmp(a, "--dt")) ok = ex_number(PROG, a, v, 1e-6, 100, &dt);
        else if (!strcmp(a, "--seed")) ok = ex_integer(PROG, a, v, 0, 2147483647L, &seed);
        else return fprintf(stderr, PROG ": unknown option '%s' (see --help)\n", a), 2;
        if (!ok) return 2;
        i += takes;
    }
    if (!out) return usage(), 2;
    if (!(nt = ex_times(PROG, "--times", tlist, times, MAX_TIMES))) return 2;
    if ((rc = ex_scene(PROG, scene_path, sets, nsets, &scene)) != 0) return rc;
    impinn_sfem_config_init(&opt);
    opt.n = (int)n;
    opt.dt = dt;
    opt.scheme = IMPINN_SFEM_SBDF2;
    memset(&obs, 0, sizeof obs);
    impinn_rng_seed(&rng, (uint64_t)seed);
    if (impinn_sfem_create(&s, &scene, &opt, &err) != IMPINN_OK) return ex_fail(PROG, &err);
    for (j = 0; j < nt; ++j)
        if (impinn_sfem_advance_to(&s, times[j], &err) != IMPINN_OK ||
            impinn_observations_add_sfem(&obs, &s, (size_t)points, with_U, noise, &rng, &err) !=
                IMPINN_OK ||
            (j == nt - 1 && impinn_observations_save(&obs, out, &err) != IMPINN_OK))
            return impinn_sfem_destroy(&s), impinn_observations_destroy(&obs), ex_fail(PROG, &err);
    printf(PROG ": %zu observations of %s at %d times (t = %g..%g), noise %g%%, F0 %g, k %g, "
           "Du %g, Dv %g, eps %g -> %s\n", obs.n, with_U ? "U and V" : "V", nt, times[0],
           times[nt - 1], 100 * noise, scene.F0, scene.k, scene.Du, scene.Dv, scene.potential_eps,
           out);
    impinn_sfem_destroy(&s);
    impinn_observations_destroy(&obs);
    return 0;
}
