/* flux: the conormal flux of the marching state U_k, V_k on the boundary against the state's
   gradient in the interior, window by window (does the boundary flux error accumulate?) */
#define IMPINN_IMPLEMENTATION
#include "impinn.h" /* 26f8939 + late_window.diff */
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv)
{
    impinn_pinn *p; impinn_error err; int j, i, sp, last;
    impinn_pinn_load(&p, argv[1], &err);
    last = p->win;
    p->pool_stale = 0; /* base holds U_0 */
    for (j = 0; j <= last; ++j) {
        if (j % 10 == 0 || j == last) {
            impinn__chain b = impinn__pool_chain(p, 1), q = impinn__pool_chain(p, 0);
            impinn__pointset *bp = &p->bpool, *pp = &p->pool;
            double fl[2] = {0, 0}, gr[2] = {0, 0}, bgr[2] = {0, 0};
            for (sp = 0; sp < 2; ++sp) {
                for (i = 0; i < bp->n; ++i) {
                    double x = bp->u[i], y = bp->v[i], Uu = impinn__chain_get(&b, sp, 1, i), Uv = impinn__chain_get(&b, sp, 2, i);
                    int us = x < 1e-9 || x > 1 - 1e-9;
                    double a = bp->a[i], c = bp->b[i];
                    double nn = 1; (void)us;
                    double f = (a * Uu + c * Uv) / sqrt(nn);
                    fl[sp] += f * f;
                    bgr[sp] += bp->gi11[i] * Uu * Uu + 2 * bp->gi12[i] * Uu * Uv + bp->gi22[i] * Uv * Uv;
                    (void)y;
                }
                for (i = 0; i < pp->n; ++i) {
                    double Uu = impinn__chain_get(&q, sp, 1, i), Uv = impinn__chain_get(&q, sp, 2, i);
                    gr[sp] += pp->gi11[i] * Uu * Uu + 2 * pp->gi12[i] * Uu * Uv + pp->gi22[i] * Uv * Uv;
                }
                fl[sp] = sqrt(fl[sp] / bp->n); bgr[sp] = sqrt(bgr[sp] / bp->n); gr[sp] = sqrt(gr[sp] / pp->n);
            }
            printf("t %7.2f | U: flux %.4f  |grad| edge %.4f interior %.4f | V: flux %.4f  |grad| edge %.4f interior %.4f\n",
                   p->wins[j].e, fl[0], bgr[0], gr[0], fl[1], bgr[1], gr[1]);
            fflush(stdout);
        }
        if (j < last) impinn__march_advance_base(p, j, p->wstore + (size_t)j * p->n_params);
    }
    return 0;
}
