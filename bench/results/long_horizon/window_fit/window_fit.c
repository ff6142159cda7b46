/* A diagnostic, not built by the Makefile: how far one marching window's loss falls when it
   trains much longer than a run gives it. It loads a checkpoint, sets the loaded model's
   schedule to a constant step (no warm-up, no decay, no automatic window change: private
   fields, hence the implementation include), and prints the mean of r_U^2 and r_V^2 over
   each 250 iterations of the current window.
     cc -O2 -march=native -I. -o window_fit bench/results/long_horizon/window_fit/window_fit.c -lm
     OMP_NUM_THREADS=1 build/train bench/results/long_horizon/flat/flat_scene.txt \
         --until 100 --iters 400 --out DIR
     OMP_NUM_THREADS=1 ./window_fit DIR/model.ckpt ITERATIONS LR */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
    impinn_pinn *p = NULL;
    impinn_error e;
    long n, it;
    double su = 0.0, sv = 0.0;
    int count = 0;
    if (argc != 4) {
        fprintf(stderr, "usage: window_fit CKPT ITERATIONS LR\n");
        return 2;
    }
    n = atol(argv[2]);
    if (impinn_pinn_load(&p, argv[1], &e) != IMPINN_OK) {
        fprintf(stderr, "window_fit: %s\n", e.message);
        return 1;
    }
    p->cfg.march_iters = 0; /* stay in this window */
    p->cfg.decay_rate = 1.0;
    p->cfg.warmup_iters = 0;
    p->cfg.lr = atof(argv[3]);
    p->cfg.log_every = 0;
    p->win_iter = 0;
    printf("# %s: window [%g, %g], constant lr %s\n", argv[1], p->wins[p->win].e,
           p->wins[p->win].e + p->wins[p->win].D, argv[3]);
    for (it = 0; it < n; ++it) {
        impinn_losses L;
        if (impinn_pinn_step(p, &L, &e) != IMPINN_OK) {
            fprintf(stderr, "window_fit: %s\n", e.message);
            impinn_pinn_destroy(p);
            return 1;
        }
        su += L.pde_u;
        sv += L.pde_v;
        if (++count == 250) {
            printf("%6ld  r_U^2 %.3f  r_V^2 %.3f\n", it + 1, su / count, sv / count);
            su = sv = 0.0;
            count = 0;
        }
    }
    impinn_pinn_destroy(p);
    return 0;
}
