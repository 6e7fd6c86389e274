/* A minimal stand-in for the CarMaker headers mca_user.c uses (Global.h, Vehicle.h,
 * DataDict.h, Log.h): only those names, so that CI compiles the sketch and steps it in
 * carmaker_host.c. Not IPG's headers: a CarMaker project has the real ones. */
#ifndef MCA_STANDIN_CARMAKER_H
#define MCA_STANDIN_CARMAKER_H

#include <stdio.h>

struct tVehicle {
    double PoI_Acc_1[3]; /* the point of interest's acceleration, vehicle frame Fr1, m/s^2 */
    double YawRate;      /* rad/s */
};
extern struct tVehicle Vehicle;

typedef enum { DVA_None, DVA_IO_In } tDVAPermission;
typedef struct tDDefault tDDefault;
void *DDefDouble4(tDDefault *df, const char *name, const char *unit, double *var,
                  tDVAPermission dva);

enum { EC_General = 1 };
void Log(const char *format, ...);
void LogErrF(int ec, const char *format, ...);

#endif
