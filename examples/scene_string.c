/* scene_string: a scene built from text held in the program, not read from a file.
   impinn_scene_parse reads the lines of a scene file ("key = value", impinn.h section 3) from
   a string: keys the text leaves out keep their defaults, so a host can keep its scenes in its
   own code or configuration. A bad line is refused with a message naming the source, the line
   and the key, and the scene is left as it was. Prints what the parsed scene holds, then the
   message a line with a typo gets.
   usage: build/scene_string [TEXT]   (parse TEXT, scene lines, instead of the built-in ones)
   Siblings: geometry.c (a scene file's statistics and maps), own_surface.c (a surface of your
   own), hello.c (the embedded default cloth). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"

#include <stdio.h>
#include <string.h>

/* A gentle fold with a sag, its own feed rate and a short horizon; the rest are defaults. */
static const char scene_text[] = "# a fold across the cloth, sagging in the middle\n"
                                 "wrinkle = 0.04 2 1 0   # amplitude, cycles in u and v, phase\n"
                                 "sag = 0.1\n"
                                 "F0 = 0.037\n"
                                 "T = 200\n";

/* The same lines with a typo on line 3: "kill" for "k". */
static const char typo_text[] = "wrinkle = 0.04 2 1 0\n"
                                "sag = 0.1\n"
                                "kill = 0.06\n";

int main(int argc, char **argv)
{
    const char *text = argc > 1 ? argv[1] : scene_text;
    const char *source = argc > 1 ? "<argument>" : "<built-in>"; /* names the text in errors */
    impinn_scene scene;
    impinn_geometry_stats st;
    impinn_error err;
    char effects[160];
    if (argc > 2 || (argc > 1 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")))) {
        fprintf(argc > 2 ? stderr : stdout, "usage: scene_string [TEXT]\n"
                "  TEXT  scene lines (\"key = value\") to parse instead of the built-in ones\n");
        return argc > 2 ? 2 : 0;
    }
    impinn_scene_init_flat(&scene); /* parse needs an initialised scene: it keeps its counters */
    if (impinn_scene_parse(&scene, text, source, &err) != IMPINN_OK)
        return fprintf(stderr, "scene_string: %s\n", err.message), 1;
    printf("scene_string: parsed %s: effects %s\n", source,
           impinn_scene_effects_string(&scene, effects, sizeof effects));
    printf("  physics   Du %g  Dv %g  F0 %g  k %g  T %g\n", scene.Du, scene.Dv, scene.F0, scene.k,
           scene.T);
    printf("  geometry  %d wrinkle(s), sag %g, GRF sigma %g\n", scene.n_wrinkles, scene.sag,
           scene.grf_sigma);
    printf("  initial   %s, %d seeds of radius %g\n",
           scene.ic == IMPINN_IC_SEEDS ? "seeds" : "noise", scene.ic_count, scene.ic_radius);
    if (impinn_geometry_statistics(&scene, 64, &st, &err) != IMPINN_OK)
        return fprintf(stderr, "scene_string: %s\n", err.message), 1;
    printf("  surface   z in [%.4f, %.4f], K in [%.3f, %.3f], area %.5f\n", st.z.min, st.z.max,
           st.K.min, st.K.max, st.area);
    if (argc > 1) return 0;

    /* A bad line: the parse fails, names source, line and key, and leaves scene unchanged. */
    if (impinn_scene_parse(&scene, typo_text, "<typo>", &err) == IMPINN_OK)
        return fprintf(stderr, "scene_string: the typo was accepted\n"), 1;
    printf("scene_string: a bad line is refused: %s (%s)\n", err.message,
           impinn_error_string(err.code));
    printf("scene_string: the scene is unchanged: F0 %g, T %g\n", scene.F0, scene.T);
    return 0;
}
