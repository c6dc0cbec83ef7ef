/*
 * nanompc's out-of-tree app in the host library: the app's own C file with the firmware's real
 * parameter and log macros, the firmware's controller dispatcher, its parameter and log code, and
 * the stabilizer's controller selection.
 *
 * This file is nanompc's own. It is compiled with the other sources of the host library (see
 * crates/cfsil/src/build.rs), but without UNIT_TEST_MODE, so that the PARAM_* and LOG_* macros
 * build the tables the Crazyflie has (UNIT_TEST_MODE stubs them out):
 *
 * - firmware/cf-oot/app/src/nmpc_app.c, the app flashed on the Crazyflie, is included as it is.
 *   Its parameter group nmpc stores into nmpc_params (here) and its callback calls
 *   nmpc_set_params / nmpc_get_params, which this file forwards to the out-of-tree controller
 *   (the Rust library linked into the host program; nsil_oot_bind). Its log group nmpc points at
 *   nmpc_log; on the Crazyflie that is the controller's own variable, so the table's entries are
 *   moved onto the controller's variable when the tables are built, as the firmware's linker
 *   resolves them.
 * - The parameter group stabilizer with stabilizer.c's PARAM_ADD_CORE(PARAM_UINT8, controller,
 *   &controllerType), and stabilizer.c's selection at every tick: when the parameter differs from
 *   the controller in use, controllerInit(parameter) (controller.c), then the parameter is set to
 *   what controllerInit chose.
 * - The firmware's param_logic.c (compiled in UNIT_TEST_MODE, which takes its table from the
 *   pointers _param_start/_param_stop, as the firmware's own unit tests set them) and log.c
 *   (which takes its table from the symbols _log_start/_log_stop, as the Crazyflie's linker
 *   script defines them). The group arrays of the macros are copied into one contiguous table
 *   each: on the Crazyflie the linker packs the sections; on a 64-bit host the compiler aligns each
 *   array to 32 bytes, which would leave gaps between groups.
 * - CRTP packets for the parameter port are dispatched as param_task.c dispatches them, so the
 *   host can speak to the parameters as cflib does (the TOC, read, write by id).
 *
 * FreeRTOS, CRTP, storage and the console are not on the host: the functions of theirs that
 * param_logic.c, log.c and the app call are defined below. None of them schedules anything.
 */
#undef UNIT_TEST_MODE
#define CONFIG_CONTROLLER_OOT 1

#include <stddef.h>
#include <stdint.h>
#include <stdbool.h>
#include <string.h>
#include <stdio.h>
#include <stdarg.h>
#include <setjmp.h>

#include "FreeRTOS.h"
#include "task.h"
#include "timers.h"
#include "semphr.h"
#include "crtp.h"
#include "storage.h"
#include "worker.h"
#include "console.h"
#include "param.h"
#include "log.h"
#include "stabilizer_types.h"
#include "controller.h"
#include "crtp_commander_high_level.h"
#include "pptraj.h"
#include "mem.h"
#include "usec_time.h"

/* The app's C file, as flashed (written next to this file by the host build). */
#include "nmpc_app.c"

/* ---- The out-of-tree controller, as the host program registers it ---- */

typedef struct {
  void (*init)(void);
  bool (*test)(void);
  void (*update)(control_t *, const setpoint_t *, const sensorData_t *, const state_t *,
                 uint32_t);
  int32_t (*task_init)(void);
  int32_t (*task_step)(void);
  int32_t (*set_params)(const nmpc_params_t *);
  void (*get_params)(nmpc_params_t *);
  void *log;         /* the controller's nmpc_log */
  uint32_t log_size; /* its size, checked against nmpc_log_t */
  uint32_t params_size;
  int32_t (*set_obstacles)(const nmpc_obstacles_t *);
  void (*get_obstacles)(nmpc_obstacles_t *);
  void *obs_log;         /* the controller's nmpc_obs_log */
  uint32_t obs_log_size; /* checked against nmpc_obs_log_t */
  uint32_t obstacles_size;
} nsil_oot_t;

static nsil_oot_t oot;

/* The parameter storage of the group nmpc (the Crazyflie has it in the controller's object; it
 * is only ever read and written through the parameter code and the two calls below). */
nmpc_params_t nmpc_params;
/* Where the log table's entries point before they are moved onto the controller's variables. */
nmpc_log_t nmpc_log;
/* The parameter storage of the group nmpcObs, and the obstacles' log placeholder (as above). */
nmpc_obstacles_t nmpc_obstacles;
nmpc_obs_log_t nmpc_obs_log;

int32_t nmpc_set_obstacles(const nmpc_obstacles_t *o)
{
  return oot.set_obstacles ? oot.set_obstacles(o) : NMPC_ERR_NOT_INITIALIZED;
}
void nmpc_get_obstacles(nmpc_obstacles_t *out)
{
  if (oot.get_obstacles) {
    oot.get_obstacles(out);
  }
}

int32_t nmpc_task_init(void) { return oot.task_init ? oot.task_init() : NMPC_ERR_NOT_INITIALIZED; }
int32_t nmpc_task_step(void) { return oot.task_step ? oot.task_step() : NMPC_ERR_NOT_INITIALIZED; }
int32_t nmpc_set_params(const nmpc_params_t *p) { return oot.set_params ? oot.set_params(p) : NMPC_ERR_NOT_INITIALIZED; }
void nmpc_get_params(nmpc_params_t *out)
{
  if (oot.get_params) {
    oot.get_params(out);
  }
}

void controllerOutOfTreeInit(void)
{
  if (oot.init) {
    oot.init();
  }
}

bool controllerOutOfTreeTest(void) { return oot.test ? oot.test() : false; }

void controllerOutOfTree(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                         const state_t *state, const stabilizerStep_t stabilizerStep)
{
  if (oot.update) {
    oot.update(control, setpoint, sensors, state, stabilizerStep);
  } else {
    memset(control, 0, sizeof(*control));
  }
}

/* ---- The stabilizer's controller selection (stabilizer.c) ---- */

static uint8_t controllerType;

PARAM_GROUP_START(stabilizer)
PARAM_ADD_CORE(PARAM_UINT8, controller, &controllerType)
PARAM_GROUP_STOP(stabilizer)

/* ---- The tables ---- */

#define NSIL_PARAM_GROUPS(X) X(nmpc) X(nmpcObs) X(stabilizer)
#define NSIL_LOG_GROUPS(X) X(nmpc) X(nmpcObs)

#define NSIL_COUNT_PARAMS(G) + sizeof(__params_##G) / sizeof(struct param_s)
#define NSIL_COUNT_LOGS(G) + sizeof(__logs_##G) / sizeof(struct log_s)

static struct param_s param_table[0 NSIL_PARAM_GROUPS(NSIL_COUNT_PARAMS)];
struct param_s *_param_start;
struct param_s *_param_stop;
/* The data and text section bounds param_logic.c reads for default values: empty here (the
 * defaults read as 0, as for any variable outside them). */
int _sdata, _edata, _sidata, _stext, _etext;

/* log.c's table: exactly this array (the linker's __start_/__stop_ symbols of its section are
 * log.c's _log_start/_log_stop, see build.rs). */
static struct log_s log_table[0 NSIL_LOG_GROUPS(NSIL_COUNT_LOGS)]
    __attribute__((section("nsil_log_table"), used));

static bool tables_built;

/* Registers the out-of-tree controller and builds the tables: 0, or -1 if the controller's
 * nmpc_log_t or nmpc_params_t is not this header's, or -2 if the tables were built already. */
int nsil_oot_bind(const nsil_oot_t *o)
{
  if (o->log_size != sizeof(nmpc_log_t) || o->params_size != sizeof(nmpc_params_t) ||
      o->obs_log_size != sizeof(nmpc_obs_log_t) || o->obstacles_size != sizeof(nmpc_obstacles_t)) {
    return -1;
  }
  if (tables_built) {
    return -2;
  }
  oot = *o;
  size_t n = 0;
#define NSIL_COPY_PARAMS(G)                                   \
  memcpy(&param_table[n], __params_##G, sizeof(__params_##G)); \
  n += sizeof(__params_##G) / sizeof(struct param_s);
  NSIL_PARAM_GROUPS(NSIL_COPY_PARAMS)
#undef NSIL_COPY_PARAMS
  _param_start = param_table;
  _param_stop = param_table + n;

  n = 0;
  char *placeholder = (char *)&nmpc_log;
  char *obs_placeholder = (char *)&nmpc_obs_log;
#define NSIL_COPY_LOGS(G)                                                           \
  for (size_t i = 0; i < sizeof(__logs_##G) / sizeof(struct log_s); i++, n++) {       \
    log_table[n] = __logs_##G[i];                                                   \
    char *a = (char *)log_table[n].address;                                         \
    if (a >= placeholder && a < placeholder + sizeof(nmpc_log)) {                   \
      log_table[n].address = (char *)oot.log + (a - placeholder);                   \
    } else if (a >= obs_placeholder && a < obs_placeholder + sizeof(nmpc_obs_log)) { \
      log_table[n].address = (char *)oot.obs_log + (a - obs_placeholder);           \
    }                                                                               \
  }
  NSIL_LOG_GROUPS(NSIL_COPY_LOGS)
#undef NSIL_COPY_LOGS

  /* The parameters in force become the storage's values, as the controller's statics start. */
  nmpc_get_params(&nmpc_params);
  nmpc_get_obstacles(&nmpc_obstacles);
  paramLogicInit();
  logInit();
  tables_built = true;
  return 0;
}

/* stabilizer.c's start: controllerInit(ControllerTypeAutoSelect), and the parameter takes the
 * type chosen. */
void nsil_stabilizer_init(void)
{
  controllerInit(ControllerTypeAutoSelect);
  controllerType = controllerGetType();
}

/* One tick of stabilizer.c's controller path: the selection check, then controller(). */
void nsil_stabilizer_controller(control_t *control, const setpoint_t *setpoint,
                                const sensorData_t *sensors, const state_t *state, uint32_t tick)
{
  if (controllerGetType() != controllerType) {
    controllerInit(controllerType);
    controllerType = controllerGetType();
  }
  controller(control, setpoint, sensors, state, tick);
}

/* The controller in use: its ControllerType and name; and ControllerTypeOot. */
int nsil_controller_type(const char **name)
{
  if (name) {
    *name = controllerGetName();
  }
  return (int)controllerGetType();
}

int nsil_controller_type_oot(void) { return (int)ControllerTypeOot; }

/* ---- The high-level commander (crtp_commander_high_level.c, planner.c, pptraj.c) ---- */

/* The firmware's microsecond clock, which the high-level commander reads: the simulated time. */
static uint64_t now_us;

uint64_t usecTimestamp(void) { return now_us; }

void nsil_set_time_us(uint64_t t_us) { now_us = t_us; }

/* The memory subsystem is not on the host: cflib's trajectory upload ends in
 * crtpCommanderHighLevelWriteTrajectory, which nsil_hlc_upload calls. */
void memoryRegisterHandler(const MemoryHandlerDef_t *handlerDef) { (void)handlerDef; }

void nsil_hlc_init(void) { crtpCommanderHighLevelInit(); }

/* What cflib's upload_trajectory and define_trajectory do: `n` poly4d pieces written to the
 * trajectory memory at offset 0, defined as trajectory `id`. 0, or -1 if they do not fit, -2 if
 * the commander refuses the definition. */
int nsil_hlc_upload(uint8_t id, const struct poly4d *pieces, uint8_t n)
{
  uint32_t bytes = (uint32_t)n * sizeof(struct poly4d);
  if (!crtpCommanderHighLevelWriteTrajectory(0, bytes, (const uint8_t *)pieces)) {
    return -1;
  }
  return crtpCommanderHighLevelDefineTrajectory(id, CRTP_CHL_TRAJECTORY_TYPE_POLY4D, 0, n) == 0
             ? 0
             : -2;
}

/* start_trajectory(id, time_scale, relative, reversed) (relative_yaw false): the commander's
 * return code. */
int nsil_hlc_start(uint8_t id, float time_scale, int relative, int reversed)
{
  return crtpCommanderHighLevelStartTrajectory(id, time_scale, relative != 0, false,
                                               reversed != 0);
}

int nsil_hlc_land(float height_m, float duration_s)
{
  return crtpCommanderHighLevelLand(height_m, duration_s);
}

int nsil_hlc_takeoff(float height_m, float duration_s)
{
  return crtpCommanderHighLevelTakeoff(height_m, duration_s);
}

int nsil_hlc_go_to(float x, float y, float z, float yaw_rad, float duration_s, int relative)
{
  return crtpCommanderHighLevelGoTo(x, y, z, yaw_rad, duration_s, relative != 0);
}

/* stabilizer.c's call at every tick: 1 and the new setpoint when the commander gives one (at
 * RATE_HL_COMMANDER), else 0 and `setpoint` unchanged. */
int nsil_hlc_setpoint(setpoint_t *setpoint, const state_t *state, uint32_t tick)
{
  return crtpCommanderHighLevelGetSetpoint(setpoint, state, tick) ? 1 : 0;
}

size_t nsil_poly4d_size(void) { return sizeof(struct poly4d); }

/* ---- CRTP on the parameter port, as param_task.c dispatches it ---- */

static CRTPPacket reply;
static bool replied;
static CRTPPacket updates[8];
static uint32_t update_count;

/* One packet to the parameter port on `channel` with `size` bytes of `data`: the reply (up to
 * CRTP_MAX_DATA_SIZE bytes; returns its size, or -1 for no reply). */
int nsil_param_crtp(uint8_t channel, const uint8_t *data, uint8_t size, uint8_t *out)
{
  CRTPPacket p;
  memset(&p, 0, sizeof(p));
  if (size > CRTP_MAX_DATA_SIZE) {
    return -1;
  }
  p.header = CRTP_HEADER(CRTP_PORT_PARAM, channel);
  p.size = size;
  memcpy(p.data, data, size);
  replied = false;
  switch (channel) {
  case TOC_CH: paramTOCProcess(&p, p.data[0]); break;
  case READ_CH: paramReadProcess(&p); break;
  case WRITE_CH: paramWriteProcess(&p); break;
  case MISC_CH:
    switch (p.data[0]) {
    case MISC_SETBYNAME: paramSetByName(&p); break;
    case MISC_PERSISTENT_STORE: paramPersistentStore(&p); break;
    case MISC_PERSISTENT_GET_STATE: paramPersistentGetState(&p); break;
    case MISC_PERSISTENT_CLEAR: paramPersistentClear(&p); break;
    default: break;
    }
    break;
  default: return -1;
  }
  if (!replied) {
    return -1;
  }
  memcpy(out, reply.data, reply.size);
  return reply.size;
}

/* The value updates the firmware sent on its own (MISC_VALUE_UPDATED): how many so far, and the
 * id and 4 value bytes of the last one. */
uint32_t nsil_param_updates(uint16_t *last_id, uint8_t last_value[4])
{
  if (update_count > 0) {
    const CRTPPacket *u = &updates[(update_count - 1) % 8];
    *last_id = (uint16_t)(u->data[1] | (u->data[2] << 8));
    memcpy(last_value, &u->data[3], 4);
  }
  return update_count;
}

/* A log variable by group and name, as the firmware's modules read one (logGetVarId and
 * logGetFloat / logGetUint of log.c): 0 and the value, or -1 if there is no such variable. */
int nsil_log_get(const char *group, const char *name, int *type, double *value)
{
  logVarId_t id = logGetVarId(group, name);
  if (!logVarIdIsValid(id)) {
    return -1;
  }
  *type = logGetType(id);
  if (*type == LOG_FLOAT) {
    *value = logGetFloat(id);
  } else if (*type == LOG_UINT32) {
    *value = (double)logGetUint(id);
  } else {
    *value = (double)logGetInt(id);
  }
  return 0;
}

/* ---- CRTP on the log port, as log.c's own task takes it ---- */

/* log.c's task (logTask, static in log.c), as logInit hands it to xTaskCreateStatic. */
static TaskFunction_t log_task;
/* The packet for the log task and where its next wait for a packet returns to. */
static CRTPPacket log_pending;
static bool log_has_pending, log_in_task;
static jmp_buf log_return;
/* The log data packets log.c sent (its blocks' timers), oldest first. */
#define NSIL_LOG_DATA 256
static CRTPPacket log_data[NSIL_LOG_DATA];
static uint32_t log_data_head, log_data_count;

/* One packet to the log port on `channel`, run through log.c's own task loop: the task takes
 * it, processes it (the TOC, or creating, starting, stopping a block) and replies, and its next
 * wait for a packet returns here. The reply's size and bytes, or -1 for no reply. */
int nsil_log_crtp(uint8_t channel, const uint8_t *data, uint8_t size, uint8_t *out)
{
  if (log_task == NULL || size > CRTP_MAX_DATA_SIZE) {
    return -1;
  }
  memset(&log_pending, 0, sizeof(log_pending));
  log_pending.header = CRTP_HEADER(CRTP_PORT_LOG, channel);
  log_pending.size = size;
  memcpy(log_pending.data, data, size);
  log_has_pending = true;
  replied = false;
  if (setjmp(log_return) == 0) {
    log_in_task = true;
    log_task(NULL);
  }
  log_in_task = false;
  log_has_pending = false;
  if (!replied) {
    return -1;
  }
  memcpy(out, reply.data, reply.size);
  return reply.size;
}

/* The oldest log data packet not read yet: its size and bytes (block id, 3-byte timestamp,
 * values), or -1 if there is none. */
int nsil_log_data(uint8_t *out)
{
  if (log_data_count == 0) {
    return -1;
  }
  const CRTPPacket *pk = &log_data[log_data_head];
  log_data_head = (log_data_head + 1) % NSIL_LOG_DATA;
  log_data_count--;
  memcpy(out, pk->data, pk->size);
  return pk->size;
}

/* The OS timers log.c creates for its blocks: period and state as its commands set them, fired
 * by nsil_log_tick on the simulated clock. */
#define NSIL_TIMERS 20
static struct {
  TimerHandle_t handle;
  void *id;
  TimerCallbackFunction_t callback;
  uint32_t period_ms;
  bool running;
  uint64_t next_ms;
} timers[NSIL_TIMERS];
static uint32_t timer_count;

static uint64_t now_ms(void) { return now_us / 1000; }

/* Fires every running timer that is due at the simulated time (the firmware's timer task). */
void nsil_log_tick(void)
{
  for (uint32_t i = 0; i < timer_count; i++) {
    if (timers[i].running && timers[i].callback != NULL && now_ms() >= timers[i].next_ms) {
      timers[i].next_ms = now_ms() + timers[i].period_ms;
      timers[i].callback(timers[i].handle);
    }
  }
}

/* ---- What param_logic.c, log.c and the app call of the Crazyflie's system ---- */

int crtpSendPacketBlock(CRTPPacket *p)
{
  reply = *p;
  replied = true;
  return 0;
}

int crtpSendPacket(CRTPPacket *p)
{
  if (p->port == CRTP_PORT_PARAM && p->channel == MISC_CH && p->data[0] == MISC_VALUE_UPDATED) {
    updates[update_count % 8] = *p;
    update_count++;
  }
  if (p->port == CRTP_PORT_LOG && p->channel == 2) {
    if (log_data_count == NSIL_LOG_DATA) {
      return pdFALSE; /* the radio's queue is full: log.c counts a dropped packet */
    }
    log_data[(log_data_head + log_data_count) % NSIL_LOG_DATA] = *p;
    log_data_count++;
  }
  return pdTRUE;
}

bool crtpIsConnected(void) { return true; }
void crtpInitTaskQueue(CRTPPort taskId) { (void)taskId; }
int crtpReceivePacketBlock(CRTPPort taskId, CRTPPacket *p)
{
  if (taskId == CRTP_PORT_LOG && log_in_task) {
    if (!log_has_pending) {
      longjmp(log_return, 1); /* the log task waits for its next packet: back to the caller */
    }
    *p = log_pending;
    log_has_pending = false;
    return 0;
  }
  (void)p;
  return -1;
}
int crtpReset(void) { return 0; }

/* The Crazyflie's storage (the EEPROM's key-value store, storage.c), in memory: what cflib's
 * persistent_store writes through param_logic.c, and what it reads back at a boot
 * (nsil_param_boot). */
#define NSIL_STORE 32
static struct {
  char key[40];
  uint8_t value[8];
  size_t length;
  bool used;
} store[NSIL_STORE];

static int store_find(const char *key)
{
  for (int i = 0; i < NSIL_STORE; i++) {
    if (store[i].used && strcmp(store[i].key, key) == 0) {
      return i;
    }
  }
  return -1;
}

bool storageStore(const char *key, const void *buffer, size_t length)
{
  int i = store_find(key);
  for (int k = 0; i < 0 && k < NSIL_STORE; k++) {
    if (!store[k].used) {
      i = k;
    }
  }
  if (i < 0 || length > sizeof(store[i].value) || strlen(key) >= sizeof(store[i].key)) {
    return false;
  }
  strcpy(store[i].key, key);
  memcpy(store[i].value, buffer, length);
  store[i].length = length;
  store[i].used = true;
  return true;
}
size_t storageFetch(const char *key, void *buffer, size_t length)
{
  int i = store_find(key);
  if (i < 0) {
    return 0;
  }
  size_t n = store[i].length < length ? store[i].length : length;
  if (buffer != NULL) {
    memcpy(buffer, store[i].value, n);
  }
  return n;
}
bool storageDelete(const char *key)
{
  int i = store_find(key);
  if (i >= 0) {
    store[i].used = false;
  }
  return i >= 0;
}
bool storageForeach(const char *prefix, storageFunc_t func)
{
  for (int i = 0; i < NSIL_STORE; i++) {
    if (store[i].used && strncmp(store[i].key, prefix, strlen(prefix)) == 0) {
      if (!func(store[i].key, store[i].value, store[i].length)) {
        break;
      }
    }
  }
  return true;
}

/* A boot as far as the parameters go: the persistent values loaded from the storage
 * (param_task.c's paramLogicStorageInit, no callbacks), then the app's check of them before the
 * controller starts (nmpc_app.c's checkStoredParams, as appMain runs it): 1 if they are in
 * force, 0 if refused. */
int nsil_param_boot(void)
{
  paramLogicStorageInit();
  return checkStoredParams() ? 1 : 0;
}

/* The worker task's job, run at once (only log.c schedules work here: a block's run). */
int workerSchedule(void (*function)(void *), void *arg)
{
  function(arg);
  return 0;
}

int consolePutchar(int ch) { return ch; }

/* The firmware's debug prints (DEBUG_PRINT is printf in UNIT_TEST_MODE, as in controller.c's
 * "Using OutOfTree (6) controller"): kept in a line buffer of this library, not written to the
 * host program's output, which may be a table or JSON. */
static char console_line[128];
static uint32_t console_lines;

int printf(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  int n = vsnprintf(console_line, sizeof(console_line), fmt, ap);
  va_end(ap);
  console_lines++;
  return n;
}

int puts(const char *s)
{
  snprintf(console_line, sizeof(console_line), "%s\n", s);
  console_lines++;
  return 0;
}

/* How many lines the firmware printed, and the last one. */
uint32_t nsil_console(const char **last)
{
  *last = console_line;
  return console_lines;
}

/* The app's DEBUG_PRINT: the console is not on the host. */
int eprintf(putc_t putcf, const char *fmt, ...)
{
  (void)putcf;
  (void)fmt;
  return 0;
}

/* The OS objects log.c creates at its start: handles that are never waited on. */
static StaticQueue_t dummy_queue;
static StaticTimer_t dummy_timer;
static StaticTask_t dummy_task;

QueueHandle_t xQueueCreateMutexStatic(const uint8_t ucQueueType, StaticQueue_t *pxStaticQueue)
{
  (void)ucQueueType;
  return (QueueHandle_t)(pxStaticQueue ? pxStaticQueue : &dummy_queue);
}
BaseType_t xQueueGenericSend(QueueHandle_t xQueue, const void *const pvItemToQueue,
                             TickType_t xTicksToWait, const BaseType_t xCopyPosition)
{
  (void)xQueue;
  (void)pvItemToQueue;
  (void)xTicksToWait;
  (void)xCopyPosition;
  return pdTRUE;
}
BaseType_t xQueueSemaphoreTake(QueueHandle_t xQueue, TickType_t xTicksToWait)
{
  (void)xQueue;
  (void)xTicksToWait;
  return pdTRUE;
}
TaskHandle_t xTaskCreateStatic(TaskFunction_t pxTaskCode, const char *const pcName,
                               const uint32_t ulStackDepth, void *const pvParameters,
                               UBaseType_t uxPriority, StackType_t *const puxStackBuffer,
                               StaticTask_t *const pxTaskBuffer)
{
  (void)ulStackDepth;
  (void)pvParameters;
  (void)uxPriority;
  (void)puxStackBuffer;
  if (pcName != NULL && strcmp(pcName, LOG_TASK_NAME) == 0) {
    log_task = pxTaskCode;
  }
  return (TaskHandle_t)(pxTaskBuffer ? pxTaskBuffer : &dummy_task);
}
TimerHandle_t xTimerCreateStatic(const char *const pcTimerName, const TickType_t xTimerPeriodInTicks,
                                 const UBaseType_t uxAutoReload, void *const pvTimerID,
                                 TimerCallbackFunction_t pxCallbackFunction,
                                 StaticTimer_t *pxTimerBuffer)
{
  (void)pcTimerName;
  (void)uxAutoReload;
  TimerHandle_t h = (TimerHandle_t)(pxTimerBuffer ? pxTimerBuffer : &dummy_timer);
  for (uint32_t i = 0; i < timer_count; i++) {
    if (timers[i].handle == h) {
      timers[i].id = pvTimerID;
      timers[i].callback = pxCallbackFunction;
      timers[i].period_ms = xTimerPeriodInTicks;
      timers[i].running = false;
      return h;
    }
  }
  if (timer_count < NSIL_TIMERS) {
    timers[timer_count].handle = h;
    timers[timer_count].id = pvTimerID;
    timers[timer_count].callback = pxCallbackFunction;
    timers[timer_count].period_ms = xTimerPeriodInTicks;
    timers[timer_count].running = false;
    timer_count++;
  }
  return h;
}
BaseType_t xTimerGenericCommand(TimerHandle_t xTimer, const BaseType_t xCommandID,
                                const TickType_t xOptionalValue,
                                BaseType_t *const pxHigherPriorityTaskWoken,
                                const TickType_t xTicksToWait)
{
  (void)pxHigherPriorityTaskWoken;
  (void)xTicksToWait;
  for (uint32_t i = 0; i < timer_count; i++) {
    if (timers[i].handle != xTimer) {
      continue;
    }
    switch (xCommandID) {
    case tmrCOMMAND_CHANGE_PERIOD: /* changing the period starts the timer, as in FreeRTOS */
      timers[i].period_ms = xOptionalValue;
      timers[i].running = true;
      timers[i].next_ms = now_ms() + timers[i].period_ms;
      break;
    case tmrCOMMAND_START:
    case tmrCOMMAND_RESET:
      timers[i].running = true;
      timers[i].next_ms = now_ms() + timers[i].period_ms;
      break;
    case tmrCOMMAND_STOP:
    case tmrCOMMAND_DELETE:
      timers[i].running = false;
      break;
    default:
      break;
    }
  }
  return pdTRUE;
}
void *pvTimerGetTimerID(const TimerHandle_t xTimer)
{
  for (uint32_t i = 0; i < timer_count; i++) {
    if (timers[i].handle == xTimer) {
      return timers[i].id;
    }
  }
  return NULL;
}
/* The firmware's tick (1 ms): the simulated clock (log.c stamps its data packets with it). */
TickType_t xTaskGetTickCount(void) { return (TickType_t)(now_us / 1000); }
void vTaskDelay(const TickType_t xTicksToDelay) { (void)xTicksToDelay; }
void vTaskDelayUntil(TickType_t *const pxPreviousWakeTime, const TickType_t xTimeIncrement)
{
  (void)pxPreviousWakeTime;
  (void)xTimeIncrement;
}
