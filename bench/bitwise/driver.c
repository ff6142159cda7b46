/* driver.c: one marching run to t = 12 (30 iterations a window), its checkpoint and its
   predictions with and without derivatives at 64 points over [0, 12], printed to %.17g, for
   bench/bitwise/same.sh. usage: driver CKPT OBS.csv|- STATE HARD_IC FOCUS (OBS: learn F0, k,
   Du, Dv from those observations). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include <string.h>
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv)
{
    static impinn_scene scene;
    impinn_pinn_config cfg;
    impinn_observations obs;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_prediction pr[64];
    double uvt[3 * 64];
    int i, use_obs;
    if (argc < 6) return fprintf(stderr, "usage: driver CKPT OBS.csv|- STATE HARD_IC FOCUS\n"), 2;
    use_obs = strcmp(argv[2], "-") != 0;
    impinn_scene_init_cloth(&scene, &err);
    impinn_pinn_config_init(&cfg);
    cfg.march_iters = 30;
    cfg.march_state = atoi(argv[3]);
    cfg.state_scale = 4;
    cfg.hard_ic = atoi(argv[4]);
    cfg.march_focus = atof(argv[5]);
    if (!cfg.hard_ic) cfg.n_ic = 512;
    if (use_obs) cfg.learn = IMPINN_LEARN(IMPINN_COEF_F0) | IMPINN_LEARN(IMPINN_COEF_K) |
                             IMPINN_LEARN(IMPINN_COEF_DU) | IMPINN_LEARN(IMPINN_COEF_DV);
    if (impinn_pinn_create(&p, &scene, &cfg, &err) != IMPINN_OK) { printf("%s\n", err.message); return 1; }
    if (use_obs) {
        if (impinn_observations_load(&obs, argv[2], scene.T, &err) != IMPINN_OK ||
            impinn_pinn_set_observations(p, &obs, &err) != IMPINN_OK) { printf("%s\n", err.message); return 1; }
    }
    if (impinn_pinn_march(p, 12, 0, 30, NULL, NULL, &err) != IMPINN_OK) { printf("%s\n", err.message); return 1; }
    if (impinn_pinn_save(p, argv[1], &err) != IMPINN_OK) { printf("%s\n", err.message); return 1; }
    for (i = 0; i < 64; ++i) {
        uvt[3 * i] = (i * 37 % 64) / 64.0;
        uvt[3 * i + 1] = (i * 11 % 64) / 64.0;
        uvt[3 * i + 2] = 12.0 * i / 63.0;
    }
    for (int d = 0; d < 2; ++d) {
        if (impinn_pinn_predict(p, 64, uvt, d, pr, &err) != IMPINN_OK) { printf("%s\n", err.message); return 1; }
        for (i = 0; i < 64; ++i)
            printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", pr[i].U, pr[i].V, pr[i].U_t, pr[i].V_t, pr[i].lap_U, pr[i].lap_V);
    }
    if (use_obs) {
        impinn_fit_report rep;
        impinn_pinn_coefficients(p, &rep);
        for (i = 0; i < IMPINN_COEF_COUNT; ++i) printf("coef %.17g %.17g\n", rep.estimate[i], rep.spread[i]);
        impinn_observations_destroy(&obs);
    }
    impinn_pinn_destroy(p);
    return 0;
}
