/* Steps mca_sfun.c as Simulink's engine calls a Level-2 S-function, against the stand-in
 * simstruc.h: sizes, sample times, start, then at every sample hit the outputs and the update,
 * and terminate. Runs multi-event and prints the RMSE per channel (compared with `mca run`'s by
 * check.sh), then parks through the request input.
 *
 *   cc -Icrates/capi/hosts/standin -Icrates/capi/include crates/capi/hosts/simulink/simulink_host.c \
 *      -Ltarget/release -lmca -lm -o simulink_host && ./simulink_host [CONFIG.toml]
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mca_sfun.c"

char *mxArrayToString(const mxArray *a) {
    if (a == NULL || a->text == NULL) return NULL;
    char *s = malloc(strlen(a->text) + 1);
    if (s != NULL) strcpy(s, a->text);
    return s;
}

void mxFree(void *p) { free(p); }

int main(int argc, char **argv) {
    mxArray path = {argc > 1 ? argv[1] : ""}, kind = {"nmpc"};
    SimStruct s;
    memset(&s, 0, sizeof s);
    s.n_params_given = 2;
    s.params[0] = &path;
    s.params[1] = &kind;
    mdlInitializeSizes(&s);
    if (s.n_in != 2 || s.n_out != 4 || s.in_width[0] != MCA_NY || s.out_width[1] != 6 ||
        s.in_feedthrough[0] != 0) {
        fprintf(stderr, "unexpected sizes\n");
        return 1;
    }
    mdlInitializeSampleTimes(&s);
    if (s.error != NULL) {
        fprintf(stderr, "%s\n", s.error);
        return 1;
    }
    mdlStart(&s);
    if (s.error != NULL) {
        fprintf(stderr, "%s\n", s.error);
        return 1;
    }
    /* the signals the engine wires to the ports */
    real_T ref[MCA_NY] = {0}, request = 0, pose[6], legs[6], felt[MCA_NY], state;
    InputRealPtr ref_ptrs[MCA_NY], req_ptrs[1] = {&request};
    for (int i = 0; i < MCA_NY; i++) ref_ptrs[i] = &ref[i];
    s.in[0] = ref_ptrs;
    s.in[1] = req_ptrs;
    s.out[0] = pose;
    s.out[1] = legs;
    s.out[2] = felt;
    s.out[3] = &state;

    McaReference *r = NULL;
    McaBlock *b = (McaBlock *)s.pwork[0];
    if (mca_reference_new(b->cfg, "multi-event", &r) != MCA_OK) {
        fprintf(stderr, "%s\n", mca_last_error());
        return 1;
    }
    size_t len = 0;
    double ts = 0;
    const double *data = mca_reference_data(r, &len, &ts);
    double sq[2] = {0, 0};
    for (size_t k = 0; k < len; k++) {
        memcpy(ref, data + MCA_NY * k, sizeof ref);
        mdlOutputs(&s, 0);
        for (int c = 0; c < 2; c++) sq[c] += (felt[c] - ref[c]) * (felt[c] - ref[c]);
        mdlUpdate(&s, 0);
        if (s.error != NULL) {
            fprintf(stderr, "step %zu: %s\n", k, s.error);
            return 1;
        }
    }
    printf("sample_time %g\n", s.sample_time);
    printf("steps %zu\nrmse_long %.17g\nrmse_lat %.17g\n", len, sqrt(sq[0] / len), sqrt(sq[1] / len));
    /* park through the request input, and hold the legs inside their stroke */
    request = MCA_REQUEST_PARK;
    size_t k = 0;
    for (; k < 3000 && state != MCA_SUPERVISOR_PARKED; k++) {
        mdlOutputs(&s, 0);
        mdlUpdate(&s, 0);
    }
    mdlOutputs(&s, 0);
    printf("parked_after_steps %zu\n", k);
    printf("pose %.6f %.6f %.6f %.6f %.6f %.6f\n", pose[0], pose[1], pose[2], pose[3], pose[4],
           pose[5]);
    mca_reference_free(r);
    mdlTerminate(&s);
    return state == MCA_SUPERVISOR_PARKED ? 0 : 1;
}
