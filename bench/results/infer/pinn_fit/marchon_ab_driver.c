/* A/B driver: impinn_pinn_fit at iteration budgets on fd_truth's observations. */
#define IMPINN_IMPLEMENTATION
#include IMPINN_HEADER /* -DIMPINN_HEADER=\"impinn.h\" */
#include <stdio.h>
static void log_line(void *u, const char *l) { (void)u; printf("%s\n", l); fflush(stdout); }
int main(int argc, char **argv)
{
    static impinn_scene sc; static impinn_fit_report r; impinn_observations o; impinn_error e;
    impinn_pinn_fit_config c; impinn_pinn *m = NULL; int i;
    const double truth[4] = {0.042, 0.0615, 2.3e-5, 0.9e-5};
    impinn_scene_init_cloth(&sc, NULL); impinn_scene_prepare(&sc, NULL);
    if (impinn_observations_load(&o, argv[1], sc.T, &e) != IMPINN_OK) return printf("%s\n", e.message), 1;
    impinn_pinn_fit_config_init(&c);
    c.march_iters = argc > 2 ? atoi(argv[2]) : 1000;
    c.tune_iters = argc > 3 ? atoi(argv[3]) : 150;
    c.log_fn = log_line;
    double t0 = impinn_seconds();
    if (impinn_pinn_fit(&sc, &o, &c, &r, &m, &e) != IMPINN_OK) return printf("%s\n", e.message), 1;
    for (i = 0; i < 4; ++i)
        printf("%-3s %.6g err %+.2f%% spread %.3g\n", impinn_coef_name(i), r.estimate[i],
               100 * (r.estimate[i] / truth[i] - 1), r.spread[i]);
    printf("rms %.5g, %d steps, %.0f s\n", r.rms, r.iterations, impinn_seconds() - t0);
    impinn_pinn_destroy(m); impinn_observations_destroy(&o); return 0;
}
