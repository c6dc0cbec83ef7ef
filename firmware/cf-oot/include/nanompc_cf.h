/*
 * nanompc_cf.h - the nanompc NMPC as a Crazyflie out-of-tree controller.
 *
 * Link the relocatable object built from the Rust static library (see app/Kbuild and
 * docs/firmware.md); it exports exactly the functions below and the three out-of-tree
 * controller entry points, and nothing else (no memcpy, no libm).
 *
 * The out-of-tree controller entry points are declared by the firmware's controller.h
 * (CONFIG_CONTROLLER_OOT=y) and implemented by this library:
 *   void controllerOutOfTreeInit(void);
 *   bool controllerOutOfTreeTest(void);
 *   void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
 *                            const sensorData_t *sensors, const state_t *state,
 *                            const stabilizerStep_t stabilizerStep);
 * They run in the stabilizer task (1 kHz). controllerOutOfTree publishes the state estimate and
 * the setpoint's reference, takes the newest NMPC solution [T, wx, wy, wz] and hands it to the
 * firmware's PID controller (controllerPid) as body-rate setpoints: roll/pitch/yaw in
 * modeVelocity, attitudeRate in deg/s with the legacy pitch inversion (pitch = -deg(wy)), x/y/z
 * disabled, thrust = T * 65535 / (4 * 0.12) clamped to 0..65535.
 *
 * Fallback (in this order):
 *   - setpoint not a position setpoint (mode.x, .y, .z not all modeAbs): the setpoint goes to the
 *     PID unchanged (manual flight, and the supervisor's level-out and null setpoints, keep
 *     their meaning);
 *   - newest solution successful and at most NMPC_STALE_LEVEL_MS old: flown;
 *   - last successful solution at most NMPC_STALE_OFF_MS old (solver error, or the task late):
 *     level (roll = pitch = 0, yaw rate 0) at hover thrust;
 *   - otherwise (never solved, or no success for NMPC_STALE_OFF_MS): thrust 0, motors off.
 *
 * Threading: controllerOutOfTree* from the stabilizer task only; nmpc_task_init and
 * nmpc_task_step from one app task only; nmpc_get_stats from any task.
 * Nothing blocks: the two tasks exchange data through sequence locks.
 */
#ifndef NANOMPC_CF_H
#define NANOMPC_CF_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes of nmpc_task_init / nmpc_task_step. */
#define NMPC_OK 0                   /* a solution was published */
#define NMPC_IDLE 1                 /* not a position setpoint: nothing to solve */
#define NMPC_NO_STATE 2             /* the stabilizer has not published a state yet */
#define NMPC_BUSY 3                 /* state snapshot being written: try next period */
#define NMPC_ERR_NOT_INITIALIZED -1 /* nmpc_task_init has not succeeded */
#define NMPC_ERR_SOLVER -2          /* solver error: the callback falls back */
#define NMPC_ERR_ARGS -3            /* invalid arguments */

/* The NMPC's default period (50 Hz; see docs/firmware.md for the instruction budget). */
#define NMPC_PERIOD_MS 20
/* Staleness limits of the fallback, in stabilizer steps (ms). */
#define NMPC_STALE_LEVEL_MS 100
#define NMPC_STALE_OFF_MS 2000
/* Horizon of the flashed controller (shooting intervals over 1 s). */
#define NMPC_HORIZON 10

/* Statistics of the NMPC task. */
typedef struct {
  uint32_t solves;        /* RTI steps run */
  uint32_t failures;      /* of which ended in a solver error */
  int32_t last_status;    /* NMPC_* of the last nmpc_task_step */
  uint32_t last_qp_iters; /* interior-point iterations of the last solve */
  uint32_t decisions[4];  /* callback decisions: pass-through, nmpc, level, off */
} nmpc_stats_t;

/* Builds the controller in its static memory (about 18 KB of .bss). App task, once. */
int32_t nmpc_task_init(void);

/* One RTI step: reads the newest state and reference, prepares, reads the newest state again,
 * feeds back and publishes [T, w]. App task, every NMPC_PERIOD_MS. */
int32_t nmpc_task_step(void);

/* Copies the task's statistics. */
void nmpc_get_stats(nmpc_stats_t *out);

#ifdef __cplusplus
}
#endif

#endif /* NANOMPC_CF_H */
