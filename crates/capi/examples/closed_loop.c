/* The multi-event scenario in closed loop against libmca: the supervised NMPC (rti, shift) as
 * `mca run` steps it, the configuration's platform model as the plant. Prints the RMSE per
 * channel (to compare with `mca run`'s summary.json) and the step's wall time measured here
 * (through the C interface) against the step's own (inside the library).
 *
 *   cc -O2 -Icrates/capi/include crates/capi/examples/closed_loop.c -Ltarget/release -lmca -lm \
 *      -o closed_loop && LD_LIBRARY_PATH=target/release ./closed_loop [CONFIG.toml]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "mca.h"

static int check(int code, const char *what) {
    if (code != MCA_OK) {
        fprintf(stderr, "%s: error %d: %s\n", what, code, mca_last_error());
        exit(1);
    }
    return code;
}

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

int main(int argc, char **argv) {
    McaConfig *cfg = NULL;
    if (argc > 1) {
        check(mca_config_load(argv[1], &cfg), "mca_config_load");
    } else {
        check(mca_config_from_toml("", &cfg), "mca_config_from_toml");
    }
    McaController *ctl = NULL;
    check(mca_controller_new(cfg, "nmpc", NULL, "shift", NULL, NULL, &ctl), "mca_controller_new");
    McaReference *ref = NULL;
    check(mca_reference_new(cfg, "multi-event", &ref), "mca_reference_new");
    size_t len = 0;
    double ts = 0.0;
    const double *r = mca_reference_data(ref, &len, &ts);
    size_t window = mca_config_horizon(cfg) + 1;

    double x[MCA_NX] = {0}, next[MCA_NX], u[MCA_NU], f[MCA_NY];
    double sq[2] = {0, 0}, outside = 0, inside = 0;
    McaReport rep;
    for (size_t k = 0; k < len; k++) {
        size_t n = len - k < window ? len - k : window;
        double t0 = now_us();
        check(mca_controller_step(ctl, x, r + MCA_NY * k, n, u, &rep), "mca_controller_step");
        outside += now_us() - t0;
        inside += rep.solve_us;
        check(mca_model_step(cfg, x, u, next, f), "mca_model_step");
        for (int c = 0; c < 2; c++) {
            double e = f[c] - r[MCA_NY * k + c];
            sq[c] += e * e;
        }
        for (int i = 0; i < MCA_NX; i++) x[i] = next[i];
    }
    printf("steps %zu\n", len);
    printf("rmse_long %.17g\nrmse_lat %.17g\n", sqrt(sq[0] / len), sqrt(sq[1] / len));
    printf("step_us_outside %.3f\nstep_us_inside %.3f\n", outside / len, inside / len);

    /* what the motion system is sent of the last state: the pose and the six legs */
    double pose[6], legs[6];
    check(mca_platform_pose(cfg, x, pose, legs), "mca_platform_pose");
    printf("pose %.6f %.6f %.6f %.6f %.6f %.6f\n", pose[0], pose[1], pose[2], pose[3], pose[4],
           pose[5]);
    printf("legs %.6f %.6f %.6f %.6f %.6f %.6f\n", legs[0], legs[1], legs[2], legs[3], legs[4],
           legs[5]);

    /* the operator parks: a washout that holds, then the host parks its motion system */
    check(mca_controller_request(ctl, MCA_REQUEST_PARK), "mca_controller_request");
    const double *last = r + MCA_NY * (len - 1);
    size_t k = 0;
    for (; k < 3000 && mca_controller_state(ctl) != MCA_SUPERVISOR_PARKED; k++) {
        check(mca_controller_step(ctl, x, last, 1, u, &rep), "mca_controller_step");
        check(mca_model_step(cfg, x, u, next, NULL), "mca_model_step");
        for (int i = 0; i < MCA_NX; i++) x[i] = next[i];
    }
    printf("parked_after_steps %zu\n", k);
    printf("version %s\n", mca_version());

    mca_reference_free(ref);
    mca_controller_free(ctl);
    mca_config_free(cfg);
    return k == 3000 ? 1 : 0;
}
