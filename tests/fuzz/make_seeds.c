/* Writes the checkpoint seeds of tests/fuzz/corpus_checkpoint/: small valid checkpoints made
   with the library (a flat and a curved scene, fresh and trained, float weights, one with two
   sample blocks and two data-parallel ranks, two time-marching ones with frozen windows). The
   v1_*.ckpt and v2_*.ckpt seeds were written by v0.1.0 and v0.2.0 (format versions 1 and 2)
   and stay to fuzz the reader of old files.
     cc -O2 -std=c99 -D_POSIX_C_SOURCE=200809L -I. -o build/make_seeds tests/fuzz/make_seeds.c
     -lm && build/make_seeds tests/fuzz/corpus_checkpoint */
#define IMPINN_IMPLEMENTATION
#include "../../impinn.h"

#include <stdio.h>

static int seed(const char *dir, const char *name, const char *scene_text, int depth, int iters,
                int blocks, int march)
{
    impinn_scene s;
    impinn_pinn_config c;
    impinn_pinn *p = NULL;
    impinn_error e;
    char path[1024];
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 3;
    c.depth = depth;
    c.width = 4;
    c.n_pde = 8;
    c.n_bc = 4;
    c.n_ic = 4;
    c.mass_slices = 2;
    c.sample_blocks = c.data_ranks = blocks; /* data_ranks > 1 cannot train without a hook */
    if (march) { /* windows [0, 2], [2, 5], ...: `iters` = 5 ends in window 2 */
        c.march = 1;
        c.march_pool = 32;
        c.march_iters = 2;
        c.gradnorm_every = 2;
        c.n_ic = march > 1 ? 4 : 0;
        c.hard_ic = march == 1;
    }
    snprintf(path, sizeof path, "%s/%s", dir, name);
    if ((scene_text ? impinn_scene_parse(&s, scene_text, name, &e)
                    : impinn_scene_init_cloth(&s, &e)) != IMPINN_OK ||
        impinn_pinn_create(&p, &s, &c, &e) != IMPINN_OK ||
        impinn_pinn_train(p, iters, NULL, NULL, &e) != IMPINN_OK ||
        impinn_pinn_save(p, path, &e) != IMPINN_OK) {
        fprintf(stderr, "make_seeds: %s\n", e.message);
        impinn_pinn_destroy(p);
        return 1;
    }
    impinn_pinn_destroy(p);
    printf("make_seeds: wrote %s\n", path);
    return 0;
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "tests/fuzz/corpus_checkpoint";
    int bad = 0;
    bad |= seed(dir, "flat_fresh.ckpt", "T = 10\n", 1, 0, 1, 0);
    bad |= seed(dir, "flat_trained.ckpt", "T = 10\nmass_weight = 1\nmass_warmup = 2\n", 2, 3, 1, 0);
    bad |= seed(dir, "cloth_trained.ckpt", NULL, 1, 2, 1, 0);
    bad |= seed(dir, "cloth_two_blocks_two_ranks.ckpt", NULL, 1, 0, 2, 0);
    bad |= seed(dir, "march_flat_hard.ckpt", "T = 10\n", 1, 5, 1, 1);
    bad |= seed(dir, "march_flat_soft.ckpt", "T = 10\nmass_weight = 1\n", 2, 5, 1, 2);
    return bad;
}
