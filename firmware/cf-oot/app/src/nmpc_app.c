/*
 * nmpc_app.c - the app task that runs the nanompc NMPC (see docs/firmware.md).
 *
 * The firmware starts appMain() in its own FreeRTOS task (CONFIG_APP_ENABLE=y, with
 * CONFIG_APP_STACKSIZE words of stack and CONFIG_APP_PRIORITY). This task runs one RTI step every
 * NMPC_PERIOD_MS; the out-of-tree controller callback (in the library) hands the newest solution
 * to the rate PID at 1 kHz.
 */
#include <stdint.h>
#include <stdbool.h>

#include "app.h"
#include "FreeRTOS.h"
#include "task.h"
#include "log.h"

#define DEBUG_MODULE "NMPC"
#include "debug.h"

#include "nanompc_cf.h"

static nmpc_stats_t stats;

void appMain(void)
{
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
    nmpc_get_stats(&stats);
  }
}

LOG_GROUP_START(nmpc)
LOG_ADD(LOG_UINT32, solves, &stats.solves)
LOG_ADD(LOG_UINT32, failures, &stats.failures)
LOG_ADD(LOG_INT32, status, &stats.last_status)
LOG_ADD(LOG_UINT32, qpIters, &stats.last_qp_iters)
LOG_ADD(LOG_UINT32, nLevel, &stats.decisions[2])
LOG_ADD(LOG_UINT32, nOff, &stats.decisions[3])
LOG_GROUP_STOP(nmpc)
