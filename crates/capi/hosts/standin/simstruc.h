/* A minimal stand-in for Simulink's simstruc.h: only what mca_sfun.c uses, so that CI compiles
 * the S-function and steps it the way Simulink's engine calls a Level-2 S-function
 * (simulink_host.c). Not MathWorks' header: the real one comes with MATLAB, where the
 * S-function is built with `mex`. */
#ifndef MCA_STANDIN_SIMSTRUC_H
#define MCA_STANDIN_SIMSTRUC_H

#include <stdlib.h>

typedef double real_T;
typedef double time_T;
typedef int int_T;
typedef const real_T *InputRealPtr;
typedef InputRealPtr *InputRealPtrsType;

/* an mxArray holding a string parameter */
typedef struct {
    const char *text;
} mxArray;

#define SS_OPTION_EXCEPTION_FREE_CODE 1

#define STANDIN_PORTS 8

typedef struct SimStruct {
    int_T n_params_expected, n_params_given;
    const mxArray *params[4];
    int_T n_in, n_out, in_width[STANDIN_PORTS], out_width[STANDIN_PORTS];
    int_T in_feedthrough[STANDIN_PORTS];
    InputRealPtrsType in[STANDIN_PORTS];
    real_T *out[STANDIN_PORTS];
    int_T n_sample_times, n_pwork, options;
    time_T sample_time, offset_time;
    void *pwork[4];
    const char *error;
} SimStruct;

#define ssSetNumSFcnParams(S, n) ((S)->n_params_expected = (n))
#define ssGetNumSFcnParams(S) ((S)->n_params_expected)
#define ssGetSFcnParamsCount(S) ((S)->n_params_given)
#define ssGetSFcnParam(S, i) ((S)->params[(i)])
#define ssSetNumContStates(S, n) ((void)(n))
#define ssSetNumDiscStates(S, n) ((void)(n))
#define ssSetNumInputPorts(S, n) ((S)->n_in = (n), (n) <= STANDIN_PORTS)
#define ssSetNumOutputPorts(S, n) ((S)->n_out = (n), (n) <= STANDIN_PORTS)
#define ssSetInputPortWidth(S, p, w) ((S)->in_width[(p)] = (w))
#define ssSetOutputPortWidth(S, p, w) ((S)->out_width[(p)] = (w))
#define ssSetInputPortDirectFeedThrough(S, p, d) ((S)->in_feedthrough[(p)] = (d))
#define ssSetNumSampleTimes(S, n) ((S)->n_sample_times = (n))
#define ssSetNumPWork(S, n) ((S)->n_pwork = (n))
#define ssSetOptions(S, o) ((S)->options = (o))
#define ssSetSampleTime(S, i, t) ((S)->sample_time = (t))
#define ssSetOffsetTime(S, i, t) ((S)->offset_time = (t))
#define ssGetPWork(S) ((S)->pwork)
#define ssGetInputPortRealSignalPtrs(S, p) ((S)->in[(p)])
#define ssGetOutputPortRealSignal(S, p) ((S)->out[(p)])
#define ssSetErrorStatus(S, msg) ((S)->error = (msg))

/* the MEX API's string functions */
char *mxArrayToString(const mxArray *a);
void mxFree(void *p);

#endif
