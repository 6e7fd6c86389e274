/* A CarMaker user-code sketch: the supervised motion cueing controller of libmca inside
 * CarMaker's cycle, fed by the vehicle's point of interest (put it at the driver's head) and
 * publishing the platform's pose, leg lengths, what the driver feels and the supervisor's
 * state as user quantities for the motion system's interface (and IPGControl).
 *
 * Call these from the project's src/User.c:
 *   User_Init()                 McaCM_Init("Data/Config/mca.toml");   (NULL: the defaults)
 *   User_DeclQuants()           McaCM_DeclQuants();
 *   User_TestRun_Start_atEnd()  McaCM_TestRun_Start();
 *   User_Calc(dt)               McaCM_Calc(dt);
 *   User_TestRun_End()          McaCM_TestRun_End();
 *   User_End()                  McaCM_End();
 * and link libmca (crates/capi/install.sh; in the project's Makefile: LD_LIBS += -lmca, with
 * its include and lib folders). The names of CarMaker's quantities used here (Vehicle.PoI_Acc_1,
 * Vehicle.YawRate, DDefDouble4, LogErrF) are those of CarMaker's Vehicle.h, DataDict.h and
 * Log.h: check them against the headers of the CarMaker version in use. CI compiles this file
 * against a stand-in (hosts/standin/CarMaker.h) and steps it (carmaker_host.c).
 *
 * The reference is the point of interest's acceleration in the vehicle frame (Fr1) and the yaw
 * rate: the specific force on a level road. Where the vehicle model gives the specific force at
 * the head (a sensor), use that instead. The controller steps at its own step (10 ms) within
 * CarMaker's 1 ms cycle, the reference held between; its own platform model is the plant.
 */
#include <stdio.h>
#include <string.h>

#include "CarMaker.h"
#include "mca.h"

static struct {
    McaConfig *cfg;
    McaController *ctl;
    double x[MCA_NX];
    double ts, t, t_next;
    /* published */
    double pose[6], legs[6], felt[MCA_NY], state, steps;
    /* written by the operator (IPGControl, a direct variable access): 0 none, 1 engage,
     * 2 wash out, 3 park */
    double request;
    int request_taken;
} Mca;

static void McaCM_Publish(void) {
    double next[MCA_NX], zero[MCA_NU] = {0};
    mca_platform_pose(Mca.cfg, Mca.x, Mca.pose, Mca.legs);
    mca_model_step(Mca.cfg, Mca.x, zero, next, Mca.felt);
    Mca.state = mca_controller_state(Mca.ctl);
}

int McaCM_Init(const char *config_path) {
    int code = config_path != NULL ? mca_config_load(config_path, &Mca.cfg)
                                   : mca_config_from_toml("", &Mca.cfg);
    if (code == MCA_OK) {
        code = mca_controller_new(Mca.cfg, "nmpc", NULL, NULL, NULL, NULL, &Mca.ctl);
    }
    if (code != MCA_OK) {
        LogErrF(EC_General, "mca: %s", mca_last_error());
        return -1;
    }
    Mca.ts = mca_config_ts(Mca.cfg);
    Log("mca %s: motion cueing at %g s\n", mca_version(), Mca.ts);
    return 0;
}

void McaCM_DeclQuants(void) {
    static const char *pose[6] = {"x", "y", "z", "roll", "pitch", "yaw"};
    static const char *unit[6] = {"m", "m", "m", "rad", "rad", "rad"};
    static const char *felt[MCA_NY] = {"f_long", "f_lat", "f_vert", "omega_yaw"};
    static const char *felt_unit[MCA_NY] = {"m/s^2", "m/s^2", "m/s^2", "rad/s"};
    char name[64];
    for (int i = 0; i < 6; i++) {
        snprintf(name, sizeof name, "MCA.Pose.%s", pose[i]);
        DDefDouble4(NULL, name, unit[i], &Mca.pose[i], DVA_None);
        snprintf(name, sizeof name, "MCA.Leg%d", i + 1);
        DDefDouble4(NULL, name, "m", &Mca.legs[i], DVA_None);
    }
    for (int i = 0; i < MCA_NY; i++) {
        snprintf(name, sizeof name, "MCA.Felt.%s", felt[i]);
        DDefDouble4(NULL, name, felt_unit[i], &Mca.felt[i], DVA_None);
    }
    DDefDouble4(NULL, "MCA.State", "", &Mca.state, DVA_None);
    DDefDouble4(NULL, "MCA.Steps", "", &Mca.steps, DVA_None);
    DDefDouble4(NULL, "MCA.Request", "", &Mca.request, DVA_IO_In);
}

int McaCM_TestRun_Start(void) {
    if (Mca.ctl == NULL || mca_controller_reset(Mca.ctl) != MCA_OK) return -1;
    memset(Mca.x, 0, sizeof Mca.x);
    Mca.t = 0;
    Mca.t_next = 0;
    Mca.steps = 0;
    Mca.request = 0;
    Mca.request_taken = 0;
    McaCM_Publish();
    return 0;
}

int McaCM_Calc(double dt) {
    if (Mca.ctl == NULL) return -1;
    int code = MCA_OK;
    if (Mca.t >= Mca.t_next - 1e-9) {
        Mca.t_next += Mca.ts;
        int request = (int)Mca.request;
        if (request != Mca.request_taken) {
            Mca.request_taken = request;
            code = mca_controller_request(Mca.ctl, request);
        }
        double r[MCA_NY] = {Vehicle.PoI_Acc_1[0], Vehicle.PoI_Acc_1[1], Vehicle.PoI_Acc_1[2],
                            Vehicle.YawRate};
        double u[MCA_NU], next[MCA_NX];
        if (code == MCA_OK) code = mca_controller_step(Mca.ctl, Mca.x, r, 1, u, NULL);
        if (code == MCA_OK) code = mca_model_step(Mca.cfg, Mca.x, u, next, NULL);
        if (code != MCA_OK) {
            LogErrF(EC_General, "mca: %s", mca_last_error());
            return -1;
        }
        memcpy(Mca.x, next, sizeof next);
        Mca.steps += 1;
        McaCM_Publish();
    }
    Mca.t += dt;
    return 0;
}

void McaCM_TestRun_End(void) {
    /* the motion system parks once MCA.State is MCA_SUPERVISOR_PARKED */
    if (Mca.ctl != NULL) mca_controller_request(Mca.ctl, MCA_REQUEST_PARK);
}

void McaCM_End(void) {
    mca_controller_free(Mca.ctl);
    mca_config_free(Mca.cfg);
    Mca.ctl = NULL;
    Mca.cfg = NULL;
}
