/*
 * nmpc_app.c - the app task that runs the nanompc NMPC, its parameters and log variables (see
 * docs/firmware.md).
 *
 * The firmware starts appMain() in its own FreeRTOS task (CONFIG_APP_ENABLE=y, with
 * CONFIG_APP_STACKSIZE words of stack and CONFIG_APP_PRIORITY). This task runs one RTI step every
 * NMPC_PERIOD_MS; the out-of-tree controller callback (in the library) hands the newest solution
 * to the rate PID at 1 kHz.
 *
 * Parameter group nmpc: the values live in the library's nmpc_params; after a write the
 * firmware's parameter task calls paramsChanged(), which passes them to nmpc_set_params. A
 * refused value is put back to the one in force, and the clients (cfclient, cflib, Crazyswarm2)
 * are told so, as for any value the firmware changes itself. The weights, bounds and mass are
 * persistent (cflib's persistent_store); what the firmware loads from storage at boot is checked
 * as a set before the controller starts (checkStoredParams).
 *
 * Log group nmpc: the library's nmpc_log, written by the controller.
 *
 * Parameter and log groups nmpcObs: obstacles streamed from a PC. The fields are stored as they
 * are written; a new value of seq commits the set (nmpc_set_obstacles checks it as a whole). A
 * refused set is put back to the one in force and announced.
 */
#include <stdint.h>
#include <stdbool.h>
#include <string.h>

#include "app.h"
#include "FreeRTOS.h"
#include "task.h"
#include "log.h"
#include "param.h"

#define DEBUG_MODULE "NMPC"
#include "debug.h"

#include "nanompc_cf.h"

static bool checkStoredParams(void);

void appMain(void)
{
  if (!checkStoredParams()) {
    DEBUG_PRINT("NMPC: the stored parameters were refused as a set; the defaults are in force\n");
  }
  if (nmpc_task_init() != NMPC_OK) {
    DEBUG_PRINT("NMPC init failed: the controller will only pass setpoints to the PID\n");
    while (1) {
      vTaskDelay(M2T(1000));
    }
  }
  DEBUG_PRINT("NMPC ready (N = %d, every %d ms)\n", NMPC_HORIZON, NMPC_PERIOD_MS);

  TickType_t last = xTaskGetTickCount();
  while (1) {
    vTaskDelayUntil(&last, M2T(NMPC_PERIOD_MS));
    nmpc_task_step();
  }
}

/* The parameters: type, name in the group, field of nmpc_params_t, flags (one list for the
 * table and for putting back a refused value). The weights, bounds and mass are persistent: cflib's
 * persistent_store keeps them in the Crazyflie's storage, and the firmware loads them at boot
 * (without the callback: appMain checks them as a set, checkStoredParams). `enable` is not: a
 * Crazyflie boots with the NMPC enabled. */
#define NMPC_PARAMS(X)                                          \
  X(PARAM_UINT8, enable, enable, 0)                             \
  X(PARAM_FLOAT, wPosXY, w_pos_xy, PARAM_PERSISTENT)            \
  X(PARAM_FLOAT, wPosZ, w_pos_z, PARAM_PERSISTENT)              \
  X(PARAM_FLOAT, wAtt, w_att, PARAM_PERSISTENT)                 \
  X(PARAM_FLOAT, wVelXY, w_vel_xy, PARAM_PERSISTENT)            \
  X(PARAM_FLOAT, wVelZ, w_vel_z, PARAM_PERSISTENT)              \
  X(PARAM_FLOAT, wThrust, w_thrust, PARAM_PERSISTENT)           \
  X(PARAM_FLOAT, wRateRP, w_rate_rp, PARAM_PERSISTENT)          \
  X(PARAM_FLOAT, wRateYaw, w_rate_yaw, PARAM_PERSISTENT)        \
  X(PARAM_FLOAT, thrustMin, thrust_min_n, PARAM_PERSISTENT)     \
  X(PARAM_FLOAT, thrustMax, thrust_max_n, PARAM_PERSISTENT)     \
  X(PARAM_FLOAT, rateMax, rate_max_dps, PARAM_PERSISTENT)       \
  X(PARAM_FLOAT, mass, mass_kg, PARAM_PERSISTENT)

/* Tells the clients the value of a parameter the callback put back (paramSet* sends the update;
 * it calls the group's callback again, with values in force, which are taken). */
static void announce(const char *group, const char *name, bool isFloat)
{
  paramVarId_t id = paramGetVarId(group, name);
  if (!PARAM_VARID_IS_VALID(id)) {
    return;
  }
  if (isFloat) {
    paramSetFloat(id, paramGetFloat(id));
  } else {
    paramSetInt(id, paramGetInt(id));
  }
}

/* After any write to a parameter of the group (parameter task). */
static void paramsChanged(void)
{
  const nmpc_params_t written = nmpc_params;
  if (nmpc_set_params(&written) == NMPC_OK) {
    return;
  }
  nmpc_get_params(&nmpc_params);
#define NMPC_PUT_BACK(TYPE, NAME, FIELD, FLAGS)                                         \
  if (memcmp(&written.FIELD, &nmpc_params.FIELD, sizeof(written.FIELD)) != 0) { \
    announce("nmpc", #NAME, (TYPE) == PARAM_FLOAT);                                      \
  }
  NMPC_PARAMS(NMPC_PUT_BACK)
#undef NMPC_PUT_BACK
}

/* The persistent values the firmware loaded from storage at boot (it sets them without calling
 * the callback), checked as a set as any write is: true if they are in force (or none differ
 * from the defaults); false if refused, and then the values in force are put back into the
 * table (the stored ones stay in storage until the user stores or clears them). */
static bool checkStoredParams(void)
{
  nmpc_params_t inForce;
  nmpc_get_params(&inForce);
  if (memcmp(&inForce, &nmpc_params, sizeof(inForce)) == 0) {
    return true;
  }
  const nmpc_params_t stored = nmpc_params;
  if (nmpc_set_params(&stored) == NMPC_OK) {
    return true;
  }
  nmpc_params = inForce;
  return false;
}

#define NMPC_PARAM_ENTRY(TYPE, NAME, FIELD, FLAGS) \
  PARAM_ADD_WITH_CALLBACK(TYPE | FLAGS, NAME, &nmpc_params.FIELD, &paramsChanged)
PARAM_GROUP_START(nmpc)
NMPC_PARAMS(NMPC_PARAM_ENTRY)
PARAM_GROUP_STOP(nmpc)

/* The obstacle parameters: name, index into nmpc_obstacles.obs. */
#define NMPC_OBSTACLE_PARAMS(X)                                                     \
  X(x0, 0) X(y0, 1) X(z0, 2) X(r0, 3) X(x1, 4) X(y1, 5) X(z1, 6) X(r1, 7)            \
  X(x2, 8) X(y2, 9) X(z2, 10) X(r2, 11) X(x3, 12) X(y3, 13) X(z3, 14) X(r3, 15)

static uint32_t obstaclesSeq;

/* After any write to a parameter of nmpcObs: a new seq commits the set. */
static void obstaclesChanged(void)
{
  if (nmpc_obstacles.seq == obstaclesSeq) {
    return;
  }
  const nmpc_obstacles_t written = nmpc_obstacles;
  if (nmpc_set_obstacles(&written) == NMPC_OK) {
    obstaclesSeq = written.seq;
    return;
  }
  nmpc_get_obstacles(&nmpc_obstacles);
  obstaclesSeq = nmpc_obstacles.seq;
#define NMPC_OBS_PUT_BACK(NAME, I)                  \
  if (written.obs[I] != nmpc_obstacles.obs[I]) {    \
    announce("nmpcObs", #NAME, true);              \
  }
  NMPC_OBSTACLE_PARAMS(NMPC_OBS_PUT_BACK)
#undef NMPC_OBS_PUT_BACK
  if (written.n != nmpc_obstacles.n) {
    announce("nmpcObs", "n", false);
  }
  announce("nmpcObs", "seq", false);
}

#define NMPC_OBS_ENTRY(NAME, I) \
  PARAM_ADD_WITH_CALLBACK(PARAM_FLOAT, NAME, &nmpc_obstacles.obs[I], &obstaclesChanged)
PARAM_GROUP_START(nmpcObs)
NMPC_OBSTACLE_PARAMS(NMPC_OBS_ENTRY)
PARAM_ADD_WITH_CALLBACK(PARAM_UINT8, n, &nmpc_obstacles.n, &obstaclesChanged)
PARAM_ADD_WITH_CALLBACK(PARAM_UINT32, seq, &nmpc_obstacles.seq, &obstaclesChanged)
PARAM_GROUP_STOP(nmpcObs)

#define NMPC_OBS_LOG(NAME, I) LOG_ADD(LOG_FLOAT, NAME, &nmpc_obs_log.obs[I])
LOG_GROUP_START(nmpcObs)
NMPC_OBSTACLE_PARAMS(NMPC_OBS_LOG)
LOG_ADD(LOG_UINT8, n, &nmpc_obs_log.n)
LOG_ADD(LOG_UINT32, seq, &nmpc_obs_log.seq)
LOG_ADD(LOG_UINT32, refused, &nmpc_obs_log.refused)
LOG_GROUP_STOP(nmpcObs)

LOG_GROUP_START(nmpc)
LOG_ADD(LOG_UINT32, stepUs, &nmpc_log.step_us)
LOG_ADD(LOG_UINT32, stepUsMax, &nmpc_log.step_us_max)
LOG_ADD(LOG_UINT32, feedbackUs, &nmpc_log.feedback_us)
LOG_ADD(LOG_INT32, status, &nmpc_log.status)
LOG_ADD(LOG_UINT32, qpIters, &nmpc_log.qp_iters)
LOG_ADD(LOG_UINT8, mode, &nmpc_log.mode)
LOG_ADD(LOG_UINT8, traj, &nmpc_log.traj)
LOG_ADD(LOG_FLOAT, thrust, &nmpc_log.thrust)
LOG_ADD(LOG_FLOAT, rateRoll, &nmpc_log.rate_roll)
LOG_ADD(LOG_FLOAT, ratePitch, &nmpc_log.rate_pitch)
LOG_ADD(LOG_FLOAT, rateYaw, &nmpc_log.rate_yaw)
LOG_ADD(LOG_UINT32, solves, &nmpc_log.solves)
LOG_ADD(LOG_UINT32, failures, &nmpc_log.failures)
LOG_ADD(LOG_UINT32, nPass, &nmpc_log.decisions[0])
LOG_ADD(LOG_UINT32, nNmpc, &nmpc_log.decisions[1])
LOG_ADD(LOG_UINT32, nLevel, &nmpc_log.decisions[2])
LOG_ADD(LOG_UINT32, nOff, &nmpc_log.decisions[3])
LOG_GROUP_STOP(nmpc)
