#define IMPINN_IMPLEMENTATION
#include "impinn.h" /* 26f8939 + late_window.diff */
#include <stdio.h>
#include <math.h>
int main(int argc, char **argv)
{
    impinn_pinn *p; impinn_error err; int i; double sn = 0, st = 0, mx = 0; int imx = 0;
    impinn_pinn_load(&p, argv[1], &err);
    p->pool_stale = 0;
    { impinn__chain b = impinn__pool_chain(p, 1); impinn__pointset *bp = &p->bpool;
      for (i = 0; i < bp->n; ++i) { int us = bp->u[i] == 0.0 || bp->u[i] == 1.0;
        double Uu = impinn__chain_get(&b,0,1,i), Uv = impinn__chain_get(&b,0,2,i);
        double nrm = us ? Uu : Uv, tan = us ? Uv : Uu; double f = bp->a[i]*Uu + bp->b[i]*Uv;
        sn += nrm*nrm; st += tan*tan; if (fabs(f) > mx) mx = fabs(f), imx = i; }
      printf("param normal deriv rms %.4f tangential rms %.4f; max flux %.3f at u %.4f v %.4f (Uu %.3f Uv %.3f a %.3f b %.3f)\n", sqrt(sn/bp->n), sqrt(st/bp->n), mx, bp->u[imx], bp->v[imx], impinn__chain_get(&b,0,1,imx), impinn__chain_get(&b,0,2,imx), bp->a[imx], bp->b[imx]); }
    { double U, V; impinn_initial_condition(&p->scene, 0.0, 0.5, &U, &V); printf("IC(0,0.5) U %.4f V %.4f\n", U, V); }
    return 0;
}
