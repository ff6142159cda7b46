/* ref: how far two SFEM resolutions drift apart from the same (model's) state at t0 */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include <stdio.h>
#include <stdlib.h>
enum { G = 128 };
static void mk(impinn_pinn *p, impinn_sfem *s, int n, double dt, double t0)
{
    impinn_sfem_config sc; impinn_error err; int i;
    double *uvt, *UV; impinn_prediction *pred;
    impinn_sfem_config_init(&sc); sc.n = n; sc.dt = dt; sc.scheme = IMPINN_SFEM_SBDF2;
    impinn_sfem_create(s, impinn_pinn_scene(p), &sc, &err);
    uvt = malloc(3 * (size_t)s->nv * sizeof *uvt); UV = malloc(2 * (size_t)s->nv * sizeof *UV);
    pred = malloc((size_t)s->nv * sizeof *pred);
    for (i = 0; i < s->nv; ++i) { uvt[3*i] = (i % s->n) / (s->n - 1.0); uvt[3*i+1] = (i / s->n) / (s->n - 1.0); uvt[3*i+2] = t0; }
    impinn_pinn_predict(p, (size_t)s->nv, uvt, 0, pred, &err);
    for (i = 0; i < s->nv; ++i) UV[i] = pred[i].U, UV[s->nv + i] = pred[i].V;
    impinn_sfem_set_state(s, t0, UV, UV + s->nv, &err);
}
int main(int argc, char **argv)
{
    impinn_pinn *p; impinn_error err; impinn_sfem a, b; impinn_metric_grid g;
    double t0 = atof(argv[2]), t; size_t G2 = (size_t)G * G;
    double *A = malloc(2 * G2 * sizeof *A), *B = malloc(2 * G2 * sizeof *B);
    impinn_pinn_load(&p, argv[1], &err);
    impinn_metric_grid_create(&g, impinn_pinn_scene(p), G, &err);
    mk(p, &a, atoi(argv[3]), atof(argv[4]), t0); mk(p, &b, atoi(argv[5]), atof(argv[6]), t0);
    for (t = t0 + 25; t <= t0 + 100.5; t += 25) {
        impinn_sfem_advance_to(&a, t, &err); impinn_sfem_advance_to(&b, t, &err);
        impinn_sfem_eval_grid(&a, &g, A, A + G2); impinn_sfem_eval_grid(&b, &g, B, B + G2);
        printf("%g: U %.4f V %.4f\n", t, impinn_rel_l2(A, B, &g), impinn_rel_l2(A + G2, B + G2, &g));
    }
    return 0;
}
