/* The supervised motion cueing controller as a Simulink Level-2 C MEX S-function over libmca.
 *
 * Parameters: 1. the configuration file ('' for the built-in defaults, those of
 *                config/paper.toml), 2. the controller ('nmpc' or 'washout').
 * Inputs:     1. the reference, 4 wide: [f_long, f_lat, f_vert - g, omega_yaw] (m/s^2, rad/s; a
 *                4-DoF configuration reads the first two), 2. the request, 1 wide (0 none,
 *                1 engage, 2 wash out, 3 park; taken when it changes).
 * Outputs:    1. the pose, 6 wide (x, y, z m; roll, pitch, yaw rad), 2. the leg lengths, 6 wide
 *                (m), 3. what the driver feels, 4 wide, 4. the supervisor's state (MCA_SUPERVISOR_*).
 *
 * One discrete sample time, the configuration's step. The block's own platform model is the
 * plant (as in `mca run`): the outputs at a sample hit are those of the state the block is in,
 * and the update steps the supervised controller with the reference of that hit.
 *
 * Build in MATLAB (libmca installed by crates/capi/install.sh into PREFIX):
 *   mex -IPREFIX/include -LPREFIX/lib -lmca mca_sfun.c
 */
#define S_FUNCTION_NAME mca_sfun
#define S_FUNCTION_LEVEL 2

#include <stdlib.h>
#include <string.h>

#include "simstruc.h"
#include "mca.h"

/* what the block keeps between calls (PWork 0) */
typedef struct {
    McaConfig *cfg;
    McaController *ctl;
    double x[MCA_NX];
    int request;
} McaBlock;

/* ssSetErrorStatus keeps the pointer: the message must outlive the call */
static char mca_sfun_error[512];

static void mca_sfun_fail(SimStruct *S, const char *what) {
    strncpy(mca_sfun_error, what, sizeof mca_sfun_error - 1);
    strncat(mca_sfun_error, ": ", sizeof mca_sfun_error - strlen(mca_sfun_error) - 1);
    strncat(mca_sfun_error, mca_last_error(), sizeof mca_sfun_error - strlen(mca_sfun_error) - 1);
    ssSetErrorStatus(S, mca_sfun_error);
}

static void mdlInitializeSizes(SimStruct *S) {
    ssSetNumSFcnParams(S, 2);
    if (ssGetNumSFcnParams(S) != ssGetSFcnParamsCount(S)) {
        return; /* Simulink reports the count */
    }
    ssSetNumContStates(S, 0);
    ssSetNumDiscStates(S, 0);
    if (!ssSetNumInputPorts(S, 2)) return;
    ssSetInputPortWidth(S, 0, MCA_NY);
    ssSetInputPortWidth(S, 1, 1);
    /* the outputs are the state's, not the inputs' */
    ssSetInputPortDirectFeedThrough(S, 0, 0);
    ssSetInputPortDirectFeedThrough(S, 1, 0);
    if (!ssSetNumOutputPorts(S, 4)) return;
    ssSetOutputPortWidth(S, 0, 6);
    ssSetOutputPortWidth(S, 1, 6);
    ssSetOutputPortWidth(S, 2, MCA_NY);
    ssSetOutputPortWidth(S, 3, 1);
    ssSetNumSampleTimes(S, 1);
    ssSetNumPWork(S, 1);
    ssSetOptions(S, SS_OPTION_EXCEPTION_FREE_CODE);
}

/* the configuration named by parameter 1 (the built-in defaults for ''), or null */
static McaConfig *mca_sfun_config(SimStruct *S) {
    McaConfig *cfg = NULL;
    char *path = mxArrayToString(ssGetSFcnParam(S, 0));
    int code = (path == NULL || path[0] == '\0') ? mca_config_from_toml("", &cfg)
                                                 : mca_config_load(path, &cfg);
    if (path != NULL) mxFree(path);
    if (code != MCA_OK) {
        mca_sfun_fail(S, "mca_sfun: the configuration (parameter 1)");
        return NULL;
    }
    return cfg;
}

static void mdlInitializeSampleTimes(SimStruct *S) {
    McaConfig *cfg = mca_sfun_config(S);
    if (cfg == NULL) return;
    ssSetSampleTime(S, 0, mca_config_ts(cfg));
    ssSetOffsetTime(S, 0, 0.0);
    mca_config_free(cfg);
}

#define MDL_START
static void mdlStart(SimStruct *S) {
    McaBlock *b = (McaBlock *)calloc(1, sizeof *b);
    ssGetPWork(S)[0] = b;
    if (b == NULL) {
        ssSetErrorStatus(S, "mca_sfun: out of memory");
        return;
    }
    b->cfg = mca_sfun_config(S);
    if (b->cfg == NULL) return;
    char *kind = mxArrayToString(ssGetSFcnParam(S, 1));
    int code = mca_controller_new(b->cfg, kind != NULL ? kind : "nmpc", NULL, NULL, NULL, NULL,
                                  &b->ctl);
    if (kind != NULL) mxFree(kind);
    if (code != MCA_OK) mca_sfun_fail(S, "mca_sfun: the controller (parameter 2)");
}

static void mdlOutputs(SimStruct *S, int_T tid) {
    McaBlock *b = (McaBlock *)ssGetPWork(S)[0];
    (void)tid;
    if (b == NULL || b->ctl == NULL) return;
    double f[MCA_NY], next[MCA_NX], zero[MCA_NU] = {0};
    if (mca_platform_pose(b->cfg, b->x, ssGetOutputPortRealSignal(S, 0),
                          ssGetOutputPortRealSignal(S, 1)) != MCA_OK ||
        mca_model_step(b->cfg, b->x, zero, next, f) != MCA_OK) {
        mca_sfun_fail(S, "mca_sfun: the outputs");
        return;
    }
    memcpy(ssGetOutputPortRealSignal(S, 2), f, sizeof f);
    ssGetOutputPortRealSignal(S, 3)[0] = mca_controller_state(b->ctl);
}

#define MDL_UPDATE
static void mdlUpdate(SimStruct *S, int_T tid) {
    McaBlock *b = (McaBlock *)ssGetPWork(S)[0];
    (void)tid;
    if (b == NULL || b->ctl == NULL) return;
    InputRealPtrsType in = ssGetInputPortRealSignalPtrs(S, 0);
    InputRealPtrsType req = ssGetInputPortRealSignalPtrs(S, 1);
    double r[MCA_NY], u[MCA_NU], next[MCA_NX];
    for (int i = 0; i < MCA_NY; i++) r[i] = *in[i];
    int request = (int)*req[0];
    if (request != b->request) {
        b->request = request;
        if (mca_controller_request(b->ctl, request) != MCA_OK) {
            mca_sfun_fail(S, "mca_sfun: the request (input 2)");
            return;
        }
    }
    if (mca_controller_step(b->ctl, b->x, r, 1, u, NULL) != MCA_OK ||
        mca_model_step(b->cfg, b->x, u, next, NULL) != MCA_OK) {
        mca_sfun_fail(S, "mca_sfun: the step");
        return;
    }
    memcpy(b->x, next, sizeof next);
}

static void mdlTerminate(SimStruct *S) {
    McaBlock *b = (McaBlock *)ssGetPWork(S)[0];
    if (b == NULL) return;
    mca_controller_free(b->ctl);
    mca_config_free(b->cfg);
    free(b);
    ssGetPWork(S)[0] = NULL;
}

#ifdef MATLAB_MEX_FILE
#include "simulink.c"
#else
#include "cg_sfun.h"
#endif
