/* Steps mca_user.c as a CarMaker application would, against the stand-in CarMaker.h: init,
 * the quantities declared, a test run of multi-event at CarMaker's 1 ms cycle (each reference
 * sample held for the controller's step), the end. Prints the RMSE per channel (compared with
 * `mca run`'s by check.sh), then parks through MCA.Request as an operator would.
 *
 *   cc -Icrates/capi/hosts/standin -Icrates/capi/include crates/capi/hosts/carmaker/mca_user.c \
 *      crates/capi/hosts/carmaker/carmaker_host.c -Ltarget/release -lmca -lm -o carmaker_host
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "CarMaker.h"
#include "mca.h"

int McaCM_Init(const char *config_path);
void McaCM_DeclQuants(void);
int McaCM_TestRun_Start(void);
int McaCM_Calc(double dt);
void McaCM_TestRun_End(void);
void McaCM_End(void);

struct tVehicle Vehicle;

/* the data dictionary: the quantities declared, by name */
static struct {
    char name[64];
    double *var;
} quants[64];
static int n_quants;

void *DDefDouble4(tDDefault *df, const char *name, const char *unit, double *var,
                  tDVAPermission dva) {
    (void)df, (void)unit, (void)dva;
    if (n_quants < 64) {
        snprintf(quants[n_quants].name, sizeof quants[n_quants].name, "%s", name);
        quants[n_quants++].var = var;
    }
    return NULL;
}

static double *quant(const char *name) {
    for (int i = 0; i < n_quants; i++)
        if (strcmp(quants[i].name, name) == 0) return quants[i].var;
    fprintf(stderr, "no quantity %s\n", name);
    exit(1);
}

void Log(const char *format, ...) {
    va_list a;
    va_start(a, format);
    vfprintf(stderr, format, a);
    va_end(a);
}

void LogErrF(int ec, const char *format, ...) {
    va_list a;
    (void)ec;
    va_start(a, format);
    vfprintf(stderr, format, a);
    va_end(a);
    fputc('\n', stderr);
}

int main(int argc, char **argv) {
    if (McaCM_Init(argc > 1 ? argv[1] : NULL) != 0) return 1;
    McaCM_DeclQuants();
    if (McaCM_TestRun_Start() != 0) return 1;
    double *felt_long = quant("MCA.Felt.f_long"), *felt_lat = quant("MCA.Felt.f_lat");
    double *steps = quant("MCA.Steps"), *state = quant("MCA.State");
    double *request = quant("MCA.Request"), *leg1 = quant("MCA.Leg1");

    McaConfig *cfg = NULL;
    McaReference *r = NULL;
    if ((argc > 1 ? mca_config_load(argv[1], &cfg) : mca_config_from_toml("", &cfg)) != MCA_OK ||
        mca_reference_new(cfg, "multi-event", &r) != MCA_OK) {
        fprintf(stderr, "%s\n", mca_last_error());
        return 1;
    }
    size_t len = 0;
    double ts = 0;
    const double *data = mca_reference_data(r, &len, &ts);
    int per = (int)lround(ts / 0.001);
    double sq[2] = {0, 0};
    for (size_t cycle = 0; cycle < len * (size_t)per; cycle++) {
        size_t k = cycle / per;
        if (cycle % per == 0) {
            /* what the driver feels at the state step k starts from, against sample k */
            sq[0] += (*felt_long - data[MCA_NY * k]) * (*felt_long - data[MCA_NY * k]);
            sq[1] += (*felt_lat - data[MCA_NY * k + 1]) * (*felt_lat - data[MCA_NY * k + 1]);
        }
        Vehicle.PoI_Acc_1[0] = data[MCA_NY * k];
        Vehicle.PoI_Acc_1[1] = data[MCA_NY * k + 1];
        Vehicle.PoI_Acc_1[2] = data[MCA_NY * k + 2];
        Vehicle.YawRate = data[MCA_NY * k + 3];
        if (McaCM_Calc(0.001) != 0) return 1;
    }
    size_t controller_steps = (size_t)*steps;
    printf("controller_steps %zu\n", controller_steps);
    printf("steps %zu\nrmse_long %.17g\nrmse_lat %.17g\n", len, sqrt(sq[0] / len), sqrt(sq[1] / len));
    /* the operator parks through the quantity */
    *request = MCA_REQUEST_PARK;
    int cycles = 0;
    for (; cycles < 30000 && *state != MCA_SUPERVISOR_PARKED; cycles++) McaCM_Calc(0.001);
    printf("parked_after_cycles %d\nleg1 %.6f\n", cycles, *leg1);
    McaCM_TestRun_End();
    McaCM_End();
    mca_reference_free(r);
    mca_config_free(cfg);
    return *state == MCA_SUPERVISOR_PARKED && controller_steps == len ? 0 : 1;
}
