/* fmi2_native.c -- the fmi2 functions of a shimmy-fmu native FMU (no Python anywhere).
 *
 * One file for every model, and one object: what differs between models is in sc_model.h (generated
 * at build time from the same spec.json as the pythonfmu FMU: variables, value references, start values,
 * bounds) and in the component (component.h) that integrates the model.  This file does not include
 * sc_model.h: it reads the model's data through the fixed header sc_layer.h (extern objects, defined by
 * sc_tables.c and the generated sc_build.c), and sizes its arrays at run time, so the object cache
 * compiles it once per configuration (FMI version, co-simulation or Model Exchange, platform), not once
 * per model.  This layer does everything the FMI standard asks of an FMU around the model:
 *
 *  - the FMI 2.0 co-simulation state machine (fmu_build/c/fmi2_guard.h): every call not allowed in
 *    the current state is fmi2Error with a logged message naming the call and the state, and
 *    changes nothing but the FMI state: every fmi2Error puts the instance in state Error (FMI 2.0.4
 *    sec. 2.1.3), where only gets (for diagnosis), the FMU-state functions, fmi2Reset and
 *    fmi2FreeInstance are allowed;
 *  - per-variable set rules (outputs, calculated parameters, fixed parameters after
 *    initialisation, another type: fmi2Error), non-existent value references, non-finite values:
 *    fmi2Error, and no value of that call is taken (each call is checked whole before it acts);
 *  - parameter bounds of the declaration, checked at fmi2ExitInitializationMode (every problem
 *    logged, naming parameter, value and bounds; the instance is then in the Error state, from which
 *    fmi2Reset or fmi2SetFMUstate recover);
 *  - fmi2DoStep: the communication point must be the FMU's time (to 1e-12 relative, the pythonfmu
 *    runtime's rule), the step finite and > 0, ending at stopTime at the latest (a step ending within
 *    sg_stop_tolerance past it ends at stopTime), inputs that drive bounded parameters inside their
 *    bounds; the component's work is bounded (SC_MAX_STEPS_PER_STEP internal steps and a step-size
 *    floor); a failed step restores the instance block as it was before the call, so the instance
 *    is usable at the start of the step; outputs are checked finite before fmi2OK is returned;
 *  - FMU states: get/set/free are copies of the instance (memcpy of the component block), the
 *    serialised form is the format of fmu_build/c/STATE_FORMAT.md (header with magic, version,
 *    runtime, model identifier, build tag, payload length, FNV-1a checksum); garbage, truncated or
 *    foreign bytes are fmi2Error with the field named and nothing changed;
 *  - logging through the host's callback, messages formatted here (a '%' in them is doubled, so a
 *    host that formats the message as printf does prints it unchanged).
 *
 * Memory: calloc/free (canNotUseMemoryManagementFunctions="true"); no globals; instances are
 * independent (several per process).  The arrays sized by the model (values, parameters, inputs,
 * outputs, scratch) are one block per instance, allocated at fmi2Instantiate; an FMU state holds its
 * own copy of the values (after the component block, in the state's allocation).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_core_names.h" /* the FMI 3.0 build: these functions are the fmi3 layer's core */
#include "fmi2_guard.h"
#ifdef SHIMMY_FMI2_ME /* the Model Exchange build: its state machine and call table (fmi2_me.h) */
#include "fmi2_me_guard.h"
#endif
#include "component.h"
#include "sc_layer.h" /* the model's data (never sc_model.h: this object is the same for every model) */

#define MSG_LEN 2048
/* after a failed fmi2ExitInitializationMode the FMU is in the Error state (FMI 2.0.4 sec. 2.1.3 and the
   state machine of sec. 4.2.4, as the pythonfmu runtime) */
#define ERR_INIT "the FMU is now in the Error state: fmi2Reset and set admissible start values, or restore a state " \
                 "saved before (fmi2SetFMUstate)"
#define INSTANCE_MAGIC 0x53484d594e415431ULL /* "SHMYNAT1" */
#define FMUSTATE_MAGIC 0x53484d5953544131ULL /* "SHMYSTA1" */
#define HEADER_SIZE 128
#define FORMAT_VERSION 1u
#define RUNTIME_NATIVE 1u

/* log categories: the pythonfmu runtime's (shimmy_fmu/runtime/fmu_slave.py LOG_CATEGORIES) */
enum { CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_EVENTS, CAT_ALL, N_CAT };
static const char *const CAT_NAMES[N_CAT] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                             "logStatusFatal", "logEvents", "logAll"};

/* what an FMU state holds besides the component block (also the payload's fixed part) */
typedef struct {
  uint32_t st;            /* sg_state */
  uint32_t has_stop;      /* fmi2SetupExperiment gave a stop time */
  uint32_t configured;    /* the block is valid (after a successful fmi2ExitInitializationMode) */
  uint32_t n_vars;        /* SC_NV (checked at deserialise) */
  double t0, t_stop, t;   /* start time, stop time, current time */
  double *vals;           /* [SC_NV] value of every variable by value reference (parameters, inputs; outputs
                             unused): the array of the instance or of the FMU state that holds this saved_t,
                             never shared (copy with copy_saved) */
} saved_t;

typedef struct {
  uint64_t magic;
  saved_t s;
  size_t block_size;
  void *block;
  void *scratch;          /* the block before a step (restored when the step fails) */
  /* the arrays sized by the model, in one block (`arrays`, allocated at fmi2Instantiate: alloc_arrays) */
  double *arrays;
  double *out;            /* [SC_N_OUTPUTS] */
  double *params;         /* [SC_N_PARAMS] */
  double *inputs;         /* [SC_N_INPUTS] */
  double *tmp_out, *tmp_params, *tmp_inputs, *tmp_vals; /* scratch of one call (fmi2DoStep, deserialisation) */
  int out_dirty, inputs_dirty;
  char *name;
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  int logging_on;
  int cat_on[N_CAT];
  char msg[MSG_LEN];
#ifdef SHIMMY_FMI2_ME
  double *me_locals;      /* [2 SC_ME_NX + SC_ME_NZV + 1] states, derivatives (and FMI 3 event indicators)
                             for GetReal */
  double *me_dx;          /* [SC_ME_NX] scratch (fmi2NewDiscreteStates) */
  double *me_buf;         /* [max(SC_ME_NX, SC_ME_NZ) + 1] scratch (me_get) */
#endif
} inst_t;

typedef struct {
  uint64_t magic;
  char build_tag[40];
  saved_t s;              /* s.vals: the values after the block, in this state's allocation (new_state) */
  size_t block_size;
  unsigned char block[1]; /* block_size bytes */
} fmustate_t;

/* at least one element: an array of a model without parameters, inputs or outputs is never empty */
static size_t n_alloc(int n) { return n > 0 ? (size_t)n : 1; }

/* the model-sized arrays of an instance, one zeroed block: 0 ok, 1 out of memory */
static int alloc_arrays(inst_t *c) {
  size_t nv = n_alloc(SC_NV), no = n_alloc(SC_N_OUTPUTS), np = n_alloc(SC_N_PARAMS), ni = n_alloc(SC_N_INPUTS);
  size_t total = 2 * (nv + no + np + ni);
  double *p;
#ifdef SHIMMY_FMI2_ME
  size_t nl = (size_t)(2 * SC_ME_NX + SC_ME_NZV + 1), nx = n_alloc(SC_ME_NX);
  size_t nb = (size_t)(SC_ME_NX > SC_ME_NZ ? SC_ME_NX : SC_ME_NZ) + 1;
  total += nl + nx + nb;
#endif
  p = (double *)calloc(total, sizeof(double));
  if (!p) return 1;
  c->arrays = p;
  c->s.vals = p; p += nv;
  c->out = p; p += no;
  c->params = p; p += np;
  c->inputs = p; p += ni;
  c->tmp_vals = p; p += nv;
  c->tmp_out = p; p += no;
  c->tmp_params = p; p += np;
  c->tmp_inputs = p; p += ni;
#ifdef SHIMMY_FMI2_ME
  c->me_locals = p; p += nl;
  c->me_dx = p; p += nx;
  c->me_buf = p; p += nb;
#endif
  return 0;
}

/* *dst = *src, but the values copied into dst's own array (a saved_t never shares its values) */
static void copy_saved(saved_t *dst, const saved_t *src) {
  double *vals = dst->vals;
  if (dst == src) return;
  *dst = *src;
  dst->vals = vals;
  memcpy(vals, src->vals, sizeof(double) * n_alloc(SC_NV));
}

/* ------------------------------------------------------------------------------------------------ */
/* logging */

static void log_msg(inst_t *c, fmi2Status status, int cat, const char *fmt, ...) {
  char buf[MSG_LEN], esc[2 * MSG_LEN];
  va_list ap;
  size_t i, j;
  if (!c || !c->logger) return;
  /* errors and warnings always reach the host (FMI 2.0 leaves it open; hosts rely on them);
     other messages only with logging on and their category enabled */
  if (status == fmi2OK && !(c->logging_on && (c->cat_on[cat] || c->cat_on[CAT_ALL]))) return;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  for (i = 0, j = 0; buf[i] && j < sizeof esc - 2; i++) {
    if (buf[i] == '%') esc[j++] = '%';
    esc[j++] = buf[i];
  }
  esc[j] = 0;
  c->logger(c->env, c->name ? c->name : "", status, CAT_NAMES[cat], esc);
}

/* every fmi2Error puts the instance in state Error (FMI 2.0.4 sec. 2.1.3; fmi2_guard.h sg_after_status):
   nothing else of it changes, and fmi2SetFMUstate, fmi2Reset or fmi2FreeInstance go on from there */
static fmi2Status fail(inst_t *c) {
  if (c) c->s.st = (uint32_t)sg_after_status((sg_state)c->s.st, fmi2Error);
  return fmi2Error;
}

#define ERR(c, ...) (log_msg((c), fmi2Error, CAT_ERROR, __VA_ARGS__), fail(c))

/* the shortest %g that reads back to x (Python's repr, as the pythonfmu runtime's messages) */
static const char *num(double x, char *buf) {
  int p;
  if (isnan(x)) return "nan";
  if (isinf(x)) return x > 0 ? "inf" : "-inf";
  for (p = 1; p <= 17; p++) {
    snprintf(buf, 32, "%.*g", p, x);
    if (strtod(buf, NULL) == x) break;
  }
  if (!strchr(buf, '.') && !strchr(buf, 'e') && !strchr(buf, 'n') && strlen(buf) < 28) strcat(buf, ".0");
  return buf;
}

static int refused(inst_t *c, sg_call call) {
  const char *m = sg_call_refused(call, (sg_state)c->s.st);
  if (!m) return 0;
  log_msg(c, fmi2Error, CAT_ERROR, "%s", m);
  fail(c);
  return 1;
}

static inst_t *as_inst(fmi2Component comp) {
  inst_t *c = (inst_t *)comp;
  if (!c || c->magic != INSTANCE_MAGIC) return NULL;
  return c;
}

/* ------------------------------------------------------------------------------------------------ */
/* variables */

static void gather(inst_t *c) {
  int vr;
  for (vr = 0; vr < SC_NV; vr++) {
    int k = SC_VAR_SLOT[vr];
    if (SC_VARS[vr].causality == 'p') c->params[k] = c->s.vals[vr];
    else if (SC_VARS[vr].causality == 'i') c->inputs[k] = c->s.vals[vr];
  }
}

static int in_bounds(double v, double lo, double hi, int lo_incl, int hi_incl) {
  if (!isfinite(v)) return 0;
  if (isfinite(lo) && !(lo_incl ? v >= lo : v > lo)) return 0;
  if (isfinite(hi) && !(hi_incl ? v <= hi : v < hi)) return 0;
  return 1;
}

/* "parameter 'a' = 2.0 is outside (0, 1]" -- the wording of the pythonfmu runtime (check_parameter) */
static void bounds_text(char *buf, size_t n, const char *what, const char *name, double v, double lo, double hi,
                        int lo_incl, int hi_incl) {
  char b1[32], b2[32], b3[32];
  snprintf(buf, n, "%s '%s' = %s is outside %s%s, %s%s", what, name, num(v, b1),
           (lo_incl && isfinite(lo)) ? "[" : "(", isfinite(lo) ? (snprintf(b2, 32, "%g", lo), b2) : "-inf",
           isfinite(hi) ? (snprintf(b3, 32, "%g", hi), b3) : "inf", (hi_incl && isfinite(hi)) ? "]" : ")");
}

/* inputs that drive a bounded model parameter (e.g. the towing speed v): checked before a step */
static int check_inputs(inst_t *c, const char *when) {
  int i;
  char b[512];
  for (i = 0; i < SC_N_INPUTS; i++) {
    if (SC_INPUT_KIND[i] == 'p' &&
        !in_bounds(c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i], SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i])) {
      bounds_text(b, sizeof b, "input", SC_INPUT_NAME[i], c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i],
                  SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i]);
      log_msg(c, fmi2Error, CAT_ERROR, "%s: %s; the step is refused", when, b);
      return 1;
    }
  }
  return 0;
}

static int outputs_finite(inst_t *c, const double *out, const char *when) {
  int i;
  char b[32], b2[32];
  for (i = 0; i < SC_N_OUTPUTS; i++) {
    if (!isfinite(out[i])) {
      log_msg(c, fmi2Error, CAT_ERROR, "%s: output '%s' would be %s (not a finite number); refused, the FMU "
              "stays at t=%s", when, SC_OUTPUT_NAME[i], num(out[i], b), num(c->s.t, b2));
      return 0;
    }
  }
  return 1;
}

/* outputs for the current values: the component's (after exitInitializationMode), else those of a
   provisional instance configured from the start values (zeros if these are not admissible), as
   the pythonfmu runtime answers in initialization mode */
static void refresh_outputs(inst_t *c) {
  if (!c->out_dirty) return;
  gather(c);
  if (c->s.configured) {
    if (c->inputs_dirty) sc_set_inputs(c->block, c->inputs);
    sc_outputs(c->block, c->out);
    c->out_dirty = 0;
    return;
  }
  {
    size_t n = sc_instance_size(c->params);
    void *tmp = n ? calloc(1, n) : NULL;
    char m[MSG_LEN];
    int i, ok = tmp != NULL;
    for (i = 0; ok && i < SC_N_PARAMS; i++)
      ok = in_bounds(c->params[i], SC_PARAM_LO[i], SC_PARAM_HI[i], SC_PARAM_LO_INCL[i], SC_PARAM_HI_INCL[i]);
    for (i = 0; ok && i < SC_N_INPUTS; i++)
      ok = SC_INPUT_KIND[i] != 'p' ||
           in_bounds(c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i], SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i]);
    if (ok) ok = sc_configure(tmp, c->params, c->inputs, c->s.t0, m, sizeof m) == 0;
    if (ok) {
      sc_set_stop_time(tmp, c->s.has_stop ? c->s.t_stop : INFINITY);
      sc_set_inputs(tmp, c->inputs);
      sc_outputs(tmp, c->out);
    } else {
      for (i = 0; i < SC_N_OUTPUTS; i++) c->out[i] = 0.0;
    }
    free(tmp);
    /* stays dirty: provisional (the start values may still change) */
  }
}

typedef enum { GET_R, GET_I, GET_B } get_kind;

#ifdef SHIMMY_FMI2_ME
static int me_refresh_locals(inst_t *c, const char *fname); /* fmi2_me.h */
#endif

static fmi2Status get_values(inst_t *c, const fmi2ValueReference vr[], size_t nvr, get_kind kind, void *value,
                             sg_call call, const char *fname) {
  size_t k;
  char type = kind == GET_R ? 'R' : kind == GET_I ? 'I' : 'B';
  if (refused(c, call)) return fmi2Error;
  if (nvr && (!vr || !value)) return ERR(c, "%s: NULL array for %u values", fname, (unsigned)nvr);
  for (k = 0; k < nvr; k++) {
    if (vr[k] >= (fmi2ValueReference)SC_NV)
      return ERR(c, "%s: value reference %u does not exist (this FMU's value references are 0..%d)", fname,
                 (unsigned)vr[k], SC_NV - 1);
    if (SC_VARS[vr[k]].type != type)
      return ERR(c, "%s: variable '%s' (value reference %u) is of type %s", fname, SC_VARS[vr[k]].name,
                 (unsigned)vr[k], sg_type_name(SC_VARS[vr[k]].type));
  }
  for (k = 0; k < nvr; k++) {
    if (SC_VARS[vr[k]].causality == 'o') {
      char b1[32], b2[32];
      refresh_outputs(c);
      if (!isfinite(c->out[SC_VAR_SLOT[vr[k]]]))
        /* inputs set since the last step can make a direct-feedthrough output overflow: never a
           non-finite value with fmi2OK */
        return ERR(c, "%s: output '%s' is %s for the inputs set at t=%s (not a finite number); set other inputs",
                   fname, SC_VARS[vr[k]].name, num(c->out[SC_VAR_SLOT[vr[k]]], b1), num(c->s.t, b2));
    }
  }
#ifdef SHIMMY_FMI2_ME
  for (k = 0; k < nvr; k++)
    if (SC_VARS[vr[k]].causality == 'l' && me_refresh_locals(c, fname)) return fmi2Error;
#endif
  for (k = 0; k < nvr; k++) {
    double v;
    if (SC_VARS[vr[k]].causality == 'o') {
      v = c->out[SC_VAR_SLOT[vr[k]]];
#ifdef SHIMMY_FMI2_ME
    } else if (SC_VARS[vr[k]].causality == 'l') {
      v = c->me_locals[vr[k] - SC_ME_X_VR0];
#endif
    } else {
      v = c->s.vals[vr[k]];
    }
    if (kind == GET_R) ((fmi2Real *)value)[k] = v;
    else if (kind == GET_I) ((fmi2Integer *)value)[k] = (fmi2Integer)v;
    else ((fmi2Boolean *)value)[k] = (SC_VARS[vr[k]].causality == 'o') ? (v > 0.5) : (v != 0.0);
  }
  return fmi2OK;
}

static fmi2Status set_values(inst_t *c, const fmi2ValueReference vr[], size_t nvr, get_kind kind,
                             const void *value, sg_call call, const char *fname) {
  size_t k;
  char type = kind == GET_R ? 'R' : kind == GET_I ? 'I' : 'B', buf[MSG_LEN], b[32];
  if (refused(c, call)) return fmi2Error;
  if (nvr && (!vr || !value)) return ERR(c, "%s: NULL array for %u values", fname, (unsigned)nvr);
  /* the whole call is checked first: a refused call takes none of its values */
  for (k = 0; k < nvr; k++) {
    const char *why;
    double v;
    if (vr[k] >= (fmi2ValueReference)SC_NV)
      return ERR(c, "%s: value reference %u does not exist (this FMU's value references are 0..%d); no value "
                 "of this call was taken", fname, (unsigned)vr[k], SC_NV - 1);
    why = sg_set_refused(&SC_VARS[vr[k]], type, (sg_state)c->s.st, buf, sizeof buf);
    if (why) return ERR(c, "%s; no value of this call was taken", why);
    v = kind == GET_R ? ((const fmi2Real *)value)[k] : kind == GET_I ? (double)((const fmi2Integer *)value)[k]
                                                                      : (double)(((const fmi2Boolean *)value)[k] != 0);
    if (!isfinite(v))
      return ERR(c, "%s: variable '%s' = %s is not a finite number; no value of this call was taken", fname,
                 SC_VARS[vr[k]].name, num(v, b));
  }
  for (k = 0; k < nvr; k++) {
    double v = kind == GET_R ? ((const fmi2Real *)value)[k] : kind == GET_I ? (double)((const fmi2Integer *)value)[k]
                                                                             : (double)(((const fmi2Boolean *)value)[k] != 0);
    c->s.vals[vr[k]] = v;
    if (SC_VARS[vr[k]].causality == 'i') c->inputs_dirty = 1;
  }
  if (nvr) c->out_dirty = 1;
  return fmi2OK;
}

/* ------------------------------------------------------------------------------------------------ */
/* FMI functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
  inst_t *c = as_inst(comp);
  size_t i;
  int k, on[N_CAT];
  if (!c) return fmi2Error;
  if (c->s.st == SG_FATAL) return ERR(c, "fmi2SetDebugLogging is not allowed in state Fatal");
  for (k = 0; k < N_CAT; k++) on[k] = nCategories == 0;
  for (i = 0; i < nCategories; i++) {
    if (!categories || !categories[i]) return ERR(c, "fmi2SetDebugLogging: category %u is NULL", (unsigned)i);
    for (k = 0; k < N_CAT; k++)
      if (!strcmp(categories[i], CAT_NAMES[k])) break;
    if (k == N_CAT)
      return ERR(c, "fmi2SetDebugLogging: unknown log category '%s' (this FMU has logStatusWarning, "
                 "logStatusDiscard, logStatusError, logStatusFatal, logEvents, logAll)", categories[i]);
    on[k] = 1;
  }
  c->logging_on = loggingOn != 0;
  memcpy(c->cat_on, on, sizeof on);
  return fmi2OK;
}

static void set_start_values(inst_t *c) {
  int vr;
  double *vals = c->s.vals;
  memset(&c->s, 0, sizeof c->s);
  c->s.vals = vals;
  c->s.st = SG_INSTANTIATED;
  c->s.n_vars = SC_NV;
  for (vr = 0; vr < SC_NV; vr++) c->s.vals[vr] = SC_START[vr];
  c->out_dirty = 1;
  c->inputs_dirty = 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
  inst_t *c;
  sc_info info;
  (void)fmuResourceLocation;
  (void)visible;
  if (!functions || !functions->logger) return NULL; /* FMI 2.0: the logger is mandatory */
  if (!instanceName || !*instanceName) {
    functions->logger(functions->componentEnvironment, "", fmi2Error, "logStatusError",
                      "fmi2Instantiate: instanceName must be a non-empty string");
    return NULL;
  }
#ifdef SHIMMY_FMI2_ME
  if (fmuType != fmi2ModelExchange) {
    functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                      "fmi2Instantiate: this FMU is for model exchange only (fmi2ModelExchange), not co-simulation "
                      "(build it with interface cs for co-simulation)");
    return NULL;
  }
#else
  if (fmuType != fmi2CoSimulation) {
    functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                      "fmi2Instantiate: this FMU is for co-simulation only (fmi2CoSimulation), not model exchange");
    return NULL;
  }
#endif
  if (!fmuGUID || strcmp(fmuGUID, SC_GUID)) {
    functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                      "fmi2Instantiate: the GUID given does not match this FMU's binary (%s"
                      "): the modelDescription.xml and the binary are of different builds", SC_GUID);
    return NULL;
  }
  sc_get_info(&info);
  if (info.n_params != SC_N_PARAMS || info.n_inputs != SC_N_INPUTS || info.n_outputs != SC_N_OUTPUTS) {
    functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal",
                      "fmi2Instantiate: internal: the model component was compiled for another variable list");
    return NULL;
  }
  c = (inst_t *)calloc(1, sizeof *c);
  if (!c) return NULL;
  c->name = (char *)malloc(strlen(instanceName) + 1);
  if (!c->name) { free(c); return NULL; }
  strcpy(c->name, instanceName);
  if (alloc_arrays(c)) { free(c->name); free(c); return NULL; }
  c->magic = INSTANCE_MAGIC;
  c->logger = functions->logger;
  c->env = functions->componentEnvironment;
  c->logging_on = loggingOn != 0;
  {
    int k;
    for (k = 0; k < N_CAT; k++) c->cat_on[k] = 1;
  }
  set_start_values(c);
  return c;
}

static void drop_block(inst_t *c) {
  free(c->block);
  free(c->scratch);
  c->block = c->scratch = NULL;
  c->block_size = 0;
  c->s.configured = 0;
}

void fmi2FreeInstance(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return;
  drop_block(c);
  c->magic = 0;
  free(c->name);
  free(c->arrays);
  free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  inst_t *c = as_inst(comp);
  char b1[32], b2[32];
  (void)toleranceDefined;
  (void)tolerance; /* the integrator tolerances are the parameters rtol/atol (as in the pythonfmu FMU) */
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_setupExperiment)) return fmi2Error;
  if (!isfinite(startTime)) return ERR(c, "fmi2SetupExperiment: startTime = %s must be a finite number", num(startTime, b1));
  if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
    return ERR(c, "fmi2SetupExperiment: stopTime = %s must be a finite number >= startTime = %s",
               num(stopTime, b1), num(startTime, b2));
  c->s.t0 = startTime;
  c->s.t = startTime;
  c->s.has_stop = stopTimeDefined != 0;
  c->s.t_stop = stopTimeDefined ? stopTime : 0.0;
  c->out_dirty = 1;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_enterInitializationMode)) return fmi2Error;
  c->s.st = SG_INIT_MODE;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  int i, bad = 0;
  char b[512], m[MSG_LEN];
  size_t n;
  void *blk, *scr;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_exitInitializationMode)) return fmi2Error;
  gather(c);
  for (i = 0; i < SC_N_PARAMS; i++) {
    if (!in_bounds(c->params[i], SC_PARAM_LO[i], SC_PARAM_HI[i], SC_PARAM_LO_INCL[i], SC_PARAM_HI_INCL[i])) {
      bounds_text(b, sizeof b, "parameter", SC_PARAM_NAME[i], c->params[i], SC_PARAM_LO[i], SC_PARAM_HI[i],
                  SC_PARAM_LO_INCL[i], SC_PARAM_HI_INCL[i]);
      log_msg(c, fmi2Error, CAT_ERROR, "fmi2ExitInitializationMode: %s (model %s): set a value inside the bounds",
              b, SC_MODEL_NAME);
      bad = 1;
    }
  }
  for (i = 0; i < SC_N_INPUTS; i++) {
    if (SC_INPUT_KIND[i] == 'p' &&
        !in_bounds(c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i], SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i])) {
      bounds_text(b, sizeof b, "input", SC_INPUT_NAME[i], c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i],
                  SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i]);
      log_msg(c, fmi2Error, CAT_ERROR, "fmi2ExitInitializationMode: %s (model %s)", b, SC_MODEL_NAME);
      bad = 1;
    }
  }
  if (bad) {
    c->s.st = SG_ERROR;
    return ERR(c, "fmi2ExitInitializationMode: the FMU cannot be initialised (see the messages above); %s", ERR_INIT);
  }
  n = sc_instance_size(c->params);
  blk = calloc(1, n ? n : 1);
  scr = calloc(1, n ? n : 1);
  if (!blk || !scr) {
    free(blk);
    free(scr);
    c->s.st = SG_ERROR;
    return ERR(c, "fmi2ExitInitializationMode: out of memory (%u bytes for the instance); %s", (unsigned)n, ERR_INIT);
  }
  m[0] = 0;
  if (sc_configure(blk, c->params, c->inputs, c->s.t0, m, sizeof m)) {
    free(blk);
    free(scr);
    c->s.st = SG_ERROR;
    return ERR(c, "fmi2ExitInitializationMode: the FMU cannot be initialised: %s (model %s); %s", m, SC_MODEL_NAME,
               ERR_INIT);
  }
  sc_set_stop_time(blk, c->s.has_stop ? c->s.t_stop : INFINITY);
  sc_set_inputs(blk, c->inputs);
  sc_outputs(blk, c->out);
  if (!outputs_finite(c, c->out, "fmi2ExitInitializationMode")) {
    free(blk);
    free(scr);
    c->out_dirty = 1;
    c->s.st = SG_ERROR;
    return ERR(c, "fmi2ExitInitializationMode: %s", ERR_INIT);
  }
  drop_block(c);
  c->block = blk;
  c->scratch = scr;
  c->block_size = n;
  c->s.configured = 1;
  c->s.t = c->s.t0;
  c->s.st = SG_STEP_COMPLETE;
  c->out_dirty = 0;
  c->inputs_dirty = 0;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_terminate)) return fmi2Error;
  c->s.st = SG_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_reset)) return fmi2Error;
  drop_block(c);
  set_start_values(c);
  return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return get_values(c, vr, nvr, GET_R, value, SG_CALL_getReal, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return get_values(c, vr, nvr, GET_I, value, SG_CALL_getInteger, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return get_values(c, vr, nvr, GET_B, value, SG_CALL_getBoolean, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
  inst_t *c = as_inst(comp);
  (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getString)) return fmi2Error;
  if (nvr) return ERR(c, "fmi2GetString: value reference %u is not a String variable (this FMU has none)",
                      vr ? (unsigned)vr[0] : 0u);
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return set_values(c, vr, nvr, GET_R, value, SG_CALL_setReal, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return set_values(c, vr, nvr, GET_I, value, SG_CALL_setInteger, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return set_values(c, vr, nvr, GET_B, value, SG_CALL_setBoolean, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
  inst_t *c = as_inst(comp);
  (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_setString)) return fmi2Error;
  if (nvr) return ERR(c, "fmi2SetString: value reference %u is not a String variable (this FMU has none)",
                      vr ? (unsigned)vr[0] : 0u);
  return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  inst_t *c = as_inst(comp);
  char b1[32], b2[32], b3[32], b4[32], b5[32], b6[32], m[MSG_LEN];
  double *out, end;
  int rc;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!c) return fmi2Error;
  out = c->tmp_out;
  if (refused(c, SG_CALL_doStep)) return fmi2Error;
  if (!(isfinite(h) && h > 0))
    return ERR(c, "fmi2DoStep: communication step size %s must be a finite number > 0", num(h, b1));
  if (!isfinite(t) || fabs(t - c->s.t) > 1e-12 * fmax(1.0, fabs(c->s.t)))
    return ERR(c, "fmi2DoStep at t=%s, but the FMU is at t=%s; restore the FMU state of that time first "
               "(fmi2SetFMUstate)", num(t, b1), num(c->s.t, b2));
  if (!isfinite(t + h))
    return ERR(c, "fmi2DoStep: t + h = %s is not finite", num(t + h, b1));
  if (sg_step_end(t, h, (int)c->s.has_stop, c->s.t_stop, &end))
    return ERR(c, "fmi2DoStep from t=%s with h=%s ends at %s, past stopTime = %s of fmi2SetupExperiment (a step may "
               "end at most %s past it); the FMU stays at t=%s", num(t, b1), num(h, b2), num(t + h, b3),
               num(c->s.t_stop, b4), num(sg_stop_tolerance(c->s.t_stop, h), b5), num(c->s.t, b6));
  /* a step ending within the tolerance past stopTime is the step to stopTime */
  if (end != t + h) h = end - t;
  gather(c);
  if (check_inputs(c, "fmi2DoStep")) return fail(c);
  memcpy(c->scratch, c->block, c->block_size);
  /* only when an input was set since the last step (the pythonfmu slave's _in_new): the delay tyre
     commits the host's pose then, even if it equals the one set before */
  if (c->inputs_dirty) sc_set_inputs(c->block, c->inputs);
  m[0] = 0;
  rc = sc_do_step(c->block, t, h, (long)SC_MAX_STEPS_PER_STEP, m, sizeof m);
  if (rc) {
    memcpy(c->block, c->scratch, c->block_size);
    return ERR(c, "fmi2DoStep from t=%s with h=%s failed: %s; the FMU stays at t=%s (restore a saved state, or "
               "change the inputs or the step)", num(t, b1), num(h, b2), m[0] ? m : "(no reason given)",
               num(c->s.t, b3));
  }
  sc_outputs(c->block, out);
  if (!outputs_finite(c, out, "fmi2DoStep")) {
    memcpy(c->block, c->scratch, c->block_size);
    return fail(c);
  }
  memcpy(c->out, out, sizeof(double) * n_alloc(SC_N_OUTPUTS));
  c->out_dirty = 0;
  c->inputs_dirty = 0;
  c->s.t = end;
  if (m[0]) log_msg(c, fmi2OK, CAT_EVENTS, "%s", m);
  return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_cancelStep)) return fmi2Error;
  return fail(c);
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
  inst_t *c = as_inst(comp);
  (void)s;
  (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getStatus)) return fmi2Error;
  return fmi2Discard; /* fmi2DoStep is synchronous: there is no pending status (FMI 2.0 sec. 4.2.3) */
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getRealStatus)) return fmi2Error;
  if (s == fmi2LastSuccessfulTime && value) {
    *value = c->s.t;
    return fmi2OK;
  }
  return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
  inst_t *c = as_inst(comp);
  (void)s;
  (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getIntegerStatus)) return fmi2Error;
  return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getBooleanStatus)) return fmi2Error;
  if (s == fmi2Terminated && value) {
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
  }
  return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
  inst_t *c = as_inst(comp);
  (void)s;
  (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getStringStatus)) return fmi2Error;
  return fmi2Discard;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  inst_t *c = as_inst(comp);
  (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getDirectionalDerivative)) return fmi2Error;
  return ERR(c, "fmi2GetDirectionalDerivative: not provided by this FMU (providesDirectionalDerivative=false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  inst_t *c = as_inst(comp);
  (void)vr; (void)nvr; (void)order; (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_setRealInputDerivatives)) return fmi2Error;
  return ERR(c, "fmi2SetRealInputDerivatives: inputs are held constant over a step (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
  inst_t *c = as_inst(comp);
  (void)vr; (void)nvr; (void)order; (void)value;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getRealOutputDerivatives)) return fmi2Error;
  return ERR(c, "fmi2GetRealOutputDerivatives: not provided by this FMU (maxOutputDerivativeOrder=0)");
}

/* ------------------------------------------------------------------------------------------------ */
/* shared with the FMI 3.0 layer (fmi3_native.c, compiled into the same library with
   SHIMMY_FMI2_CORE so that the fmi2 functions above are its core): not FMI functions, hidden */

/* the FMI state of the instance (sg_state), -1 for something that is not an instance */
int shimmy_native_state(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  return c ? (int)c->s.st : -1;
}

/* the FMU's current time (the last successful communication point) */
double shimmy_native_time(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  return c ? c->s.t : NAN;
}

/* log `msg` as an error and put the instance in state Error (a call the FMI 3 layer refuses itself) */
fmi2Status shimmy_native_error(fmi2Component comp, const char *msg) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return ERR(c, "%s", msg);
}

/* ------------------------------------------------------------------------------------------------ */
/* FMU states */

static fmustate_t *as_state(fmi2FMUstate p) {
  fmustate_t *s = (fmustate_t *)p;
  if (!s || s->magic != FMUSTATE_MAGIC || strcmp(s->build_tag, SC_BUILD_TAG)) return NULL;
  return s;
}

/* where a state's values start in its allocation: after the block, aligned for double */
static size_t vals_offset(size_t block_size) {
  size_t off = offsetof(fmustate_t, block) + (block_size ? block_size : 1);
  return (off + sizeof(double) - 1) / sizeof(double) * sizeof(double);
}

static fmustate_t *new_state(size_t block_size) {
  fmustate_t *s = (fmustate_t *)calloc(1, vals_offset(block_size) + sizeof(double) * n_alloc(SC_NV));
  if (!s) return NULL;
  s->s.vals = (double *)((unsigned char *)s + vals_offset(block_size));
  s->magic = FMUSTATE_MAGIC;
  strcpy(s->build_tag, SC_BUILD_TAG);
  s->block_size = block_size;
  return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
  inst_t *c = as_inst(comp);
  fmustate_t *s;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_getFMUstate)) return fmi2Error;
  if (!FMUstate) return ERR(c, "fmi2GetFMUstate: FMUstate is NULL");
  s = (fmustate_t *)*FMUstate;
  if (s && !as_state(s)) return ERR(c, "fmi2GetFMUstate: *FMUstate is not NULL and not a state of this FMU");
  if (s && s->block_size != c->block_size) {
    free(s);
    *FMUstate = NULL;
    s = NULL;
  }
  if (!s) s = new_state(c->block_size);
  if (!s) return ERR(c, "fmi2GetFMUstate: out of memory");
  copy_saved(&s->s, &c->s);
  if (c->block_size) memcpy(s->block, c->block, c->block_size);
  *FMUstate = s;
  return fmi2OK;
}

static fmi2Status apply_state(inst_t *c, const fmustate_t *s) {
  if (s->block_size != c->block_size) {
    void *blk = s->block_size ? malloc(s->block_size) : NULL, *scr = s->block_size ? malloc(s->block_size) : NULL;
    if (s->block_size && (!blk || !scr)) {
      free(blk);
      free(scr);
      return ERR(c, "fmi2SetFMUstate: out of memory");
    }
    drop_block(c);
    c->block = blk;
    c->scratch = scr;
    c->block_size = s->block_size;
  }
  copy_saved(&c->s, &s->s);
  if (s->block_size) memcpy(c->block, s->block, s->block_size);
  c->out_dirty = 1;
  c->inputs_dirty = 1;
  return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
  inst_t *c = as_inst(comp);
  const fmustate_t *s;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_setFMUstate)) return fmi2Error;
  s = as_state(FMUstate);
  if (!s) return ERR(c, "fmi2SetFMUstate: the state is NULL or not a state of this FMU (build %s); nothing changed",
                     SC_BUILD_TAG);
  return apply_state(c, s);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_freeFMUstate)) return fmi2Error;
  if (!FMUstate || !*FMUstate) return fmi2OK;
  if (!as_state(*FMUstate)) return ERR(c, "fmi2FreeFMUstate: not a state of this FMU; not freed");
  ((fmustate_t *)*FMUstate)->magic = 0;
  free(*FMUstate);
  *FMUstate = NULL;
  return fmi2OK;
}

/* payload: u32 st, has_stop, configured, n_vars; f64 t0, t_stop, t; f64 vals[n_vars]; u64 block size; block */
#define PAYLOAD_FIXED (16 + 24 + 8 * (size_t)SC_NV + 8)

static int little_endian(void) {
  const uint16_t one = 1;
  return *(const unsigned char *)&one == 1;
}

static uint64_t fnv1a(const unsigned char *p, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i;
  for (i = 0; i < n; i++) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
  inst_t *c = as_inst(comp);
  const fmustate_t *s;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_serializedFMUstateSize)) return fmi2Error;
  s = as_state(FMUstate);
  if (!s) return ERR(c, "fmi2SerializedFMUstateSize: the state is NULL or not a state of this FMU");
  if (!size) return ERR(c, "fmi2SerializedFMUstateSize: size is NULL");
  *size = HEADER_SIZE + PAYLOAD_FIXED + s->block_size;
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
  inst_t *c = as_inst(comp);
  const fmustate_t *s;
  unsigned char *p;
  size_t need;
  uint32_t u32;
  uint64_t u64;
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_serializeFMUstate)) return fmi2Error;
  s = as_state(FMUstate);
  if (!s) return ERR(c, "fmi2SerializeFMUstate: the state is NULL or not a state of this FMU");
  if (!little_endian()) return ERR(c, "fmi2SerializeFMUstate: big-endian machines are not supported");
  need = HEADER_SIZE + PAYLOAD_FIXED + s->block_size;
  if (!serializedState || size < need)
    return ERR(c, "fmi2SerializeFMUstate: the buffer has %u bytes, the state needs %u (fmi2SerializedFMUstateSize)",
               (unsigned)size, (unsigned)need);
  p = (unsigned char *)serializedState;
  memset(p, 0, need);
  memcpy(p, "SHIMMYS1", 8);
  u32 = FORMAT_VERSION; memcpy(p + 8, &u32, 4);
  u32 = RUNTIME_NATIVE; memcpy(p + 12, &u32, 4);
  memcpy(p + 16, SC_MODEL_IDENTIFIER, strlen(SC_MODEL_IDENTIFIER) < 64 ? strlen(SC_MODEL_IDENTIFIER) : 64);
  memcpy(p + 80, SC_BUILD_TAG, strlen(SC_BUILD_TAG) < 32 ? strlen(SC_BUILD_TAG) : 32);
  u64 = (uint64_t)(need - HEADER_SIZE); memcpy(p + 112, &u64, 8);
  {
    unsigned char *q = p + HEADER_SIZE;
    memcpy(q, &s->s.st, 4); memcpy(q + 4, &s->s.has_stop, 4); memcpy(q + 8, &s->s.configured, 4);
    u32 = SC_NV; memcpy(q + 12, &u32, 4);
    memcpy(q + 16, &s->s.t0, 8); memcpy(q + 24, &s->s.t_stop, 8); memcpy(q + 32, &s->s.t, 8);
    memcpy(q + 40, s->s.vals, 8 * (size_t)SC_NV);
    u64 = (uint64_t)s->block_size; memcpy(q + 40 + 8 * (size_t)SC_NV, &u64, 8);
    if (s->block_size) memcpy(q + PAYLOAD_FIXED, s->block, s->block_size);
  }
  u64 = fnv1a(p + HEADER_SIZE, need - HEADER_SIZE);
  memcpy(p + 120, &u64, 8);
  return fmi2OK;
}

static int padded_equal(const unsigned char *field, size_t n, const char *want) {
  size_t k = strlen(want), i;
  if (k > n || memcmp(field, want, k)) return 0;
  for (i = k; i < n; i++)
    if (field[i]) return 0;
  return 1;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
  inst_t *c = as_inst(comp);
  const unsigned char *p = (const unsigned char *)serializedState, *q;
  uint32_t u32;
  uint64_t len, sum, bs;
  saved_t sv;
  fmustate_t *s;
  char m[MSG_LEN], b[32];
  int vr;
  const char *F = "fmi2DeSerializeFMUstate";
  if (!c) return fmi2Error;
  if (refused(c, SG_CALL_deSerializeFMUstate)) return fmi2Error;
  if (!FMUstate) return ERR(c, "%s: FMUstate is NULL", F);
  if (!little_endian()) return ERR(c, "%s: big-endian machines are not supported", F);
  if (!p || size < HEADER_SIZE)
    return ERR(c, "%s: %u bytes are too few for a shimmy-fmu state (header of %d bytes); nothing changed", F,
               (unsigned)size, HEADER_SIZE);
  if (memcmp(p, "SHIMMYS1", 8)) return ERR(c, "%s: field 'magic' mismatch: not a shimmy-fmu FMU state", F);
  memcpy(&u32, p + 8, 4);
  if (u32 != FORMAT_VERSION) return ERR(c, "%s: field 'format version' is %u, this FMU reads version %u", F, u32, FORMAT_VERSION);
  memcpy(&u32, p + 12, 4);
  if (u32 != RUNTIME_NATIVE)
    return ERR(c, "%s: field 'runtime' is %u (%s), this FMU is the native C runtime (1)", F, u32,
               u32 == 0 ? "a pythonfmu FMU's state" : "unknown");
  if (!padded_equal(p + 16, 64, SC_MODEL_IDENTIFIER))
    return ERR(c, "%s: field 'model identifier' mismatch: the state is of another FMU (this is %s)", F,
               SC_MODEL_IDENTIFIER);
  if (!padded_equal(p + 80, 32, SC_BUILD_TAG))
    return ERR(c, "%s: field 'build tag' mismatch: the state is of another build of %s (this build is %s)", F,
               SC_MODEL_IDENTIFIER, SC_BUILD_TAG);
  memcpy(&len, p + 112, 8);
  if (len != (uint64_t)(size - HEADER_SIZE))
    return ERR(c, "%s: field 'payload length' says %llu bytes, %llu were given (truncated or padded state)", F,
               (unsigned long long)len, (unsigned long long)(size - HEADER_SIZE));
  memcpy(&sum, p + 120, 8);
  if (sum != fnv1a(p + HEADER_SIZE, (size_t)len)) return ERR(c, "%s: field 'checksum' mismatch: the state is damaged", F);
  if (len < PAYLOAD_FIXED) return ERR(c, "%s: payload of %llu bytes is shorter than %u", F, (unsigned long long)len,
                                      (unsigned)PAYLOAD_FIXED);
  q = p + HEADER_SIZE;
  memset(&sv, 0, sizeof sv);
  sv.vals = c->tmp_vals;
  memcpy(&sv.st, q, 4); memcpy(&sv.has_stop, q + 4, 4); memcpy(&sv.configured, q + 8, 4); memcpy(&sv.n_vars, q + 12, 4);
  memcpy(&sv.t0, q + 16, 8); memcpy(&sv.t_stop, q + 24, 8); memcpy(&sv.t, q + 32, 8);
  if (sv.n_vars != (uint32_t)SC_NV) return ERR(c, "%s: payload holds %u variables, this FMU has %d", F, sv.n_vars, SC_NV);
  memcpy(sv.vals, q + 40, 8 * (size_t)SC_NV);
  memcpy(&bs, q + 40 + 8 * (size_t)SC_NV, 8);
  if (sv.st > SG_ERROR) return ERR(c, "%s: payload field 'state' = %u is not a state to restore", F, sv.st);
  if (sv.has_stop > 1 || sv.configured > 1) return ERR(c, "%s: payload flags are not 0/1", F);
  if (!isfinite(sv.t0) || !isfinite(sv.t) || (sv.has_stop && !isfinite(sv.t_stop)))
    return ERR(c, "%s: payload times are not finite", F);
  if ((sv.st == SG_STEP_COMPLETE || sv.st == SG_STEP_FAILED || sv.st == SG_TERMINATED) && !sv.configured)
    return ERR(c, "%s: payload says state %s without an initialised model", F, sg_state_name((sg_state)sv.st));
  for (vr = 0; vr < SC_NV; vr++)
    if (SC_VARS[vr].causality != 'o' && !isfinite(sv.vals[vr]))
      return ERR(c, "%s: payload value of '%s' = %s is not finite", F, SC_VARS[vr].name, num(sv.vals[vr], b));
  if (bs != (uint64_t)(len - PAYLOAD_FIXED))
    return ERR(c, "%s: payload block size %llu does not match the payload length", F, (unsigned long long)bs);
  {
    double *params = c->tmp_params;
    for (vr = 0; vr < SC_NV; vr++)
      if (SC_VARS[vr].causality == 'p') params[SC_VAR_SLOT[vr]] = sv.vals[vr];
    if (sv.configured) {
      if (bs != (uint64_t)sc_instance_size(params))
        return ERR(c, "%s: model block of %llu bytes, the parameters of the state need %u", F,
                   (unsigned long long)bs, (unsigned)sc_instance_size(params));
    } else if (bs != 0) {
      return ERR(c, "%s: a model block in a state before initialisation", F);
    }
    s = new_state((size_t)bs);
    if (!s) return ERR(c, "%s: out of memory", F);
    copy_saved(&s->s, &sv);
    if (bs) memcpy(s->block, q + PAYLOAD_FIXED, (size_t)bs);
    if (sv.configured) {
      double *out = c->tmp_out;
      m[0] = 0;
      if (sc_validate(s->block, params, m, sizeof m)) {
        free(s);
        return ERR(c, "%s: the model block is not valid: %s", F, m);
      }
      {
        /* the outputs of the restored state, on a copy (the state itself stays byte for byte) */
        double *inputs = c->tmp_inputs;
        void *tmp = malloc((size_t)bs);
        if (!tmp) {
          free(s);
          return ERR(c, "%s: out of memory", F);
        }
        memcpy(tmp, s->block, (size_t)bs);
        for (vr = 0; vr < SC_NV; vr++)
          if (SC_VARS[vr].causality == 'i') inputs[SC_VAR_SLOT[vr]] = sv.vals[vr];
        sc_set_inputs(tmp, inputs);
        sc_outputs(tmp, out);
        free(tmp);
      }
      for (vr = 0; vr < SC_N_OUTPUTS; vr++)
        if (!isfinite(out[vr])) {
          free(s);
          return ERR(c, "%s: the state gives output '%s' = %s (not finite)", F, SC_OUTPUT_NAME[vr], num(out[vr], b));
        }
    }
  }
  if (*FMUstate) {
    /* FMI 2.0: *FMUstate may be a state to overwrite; it must be ours */
    if (!as_state(*FMUstate)) {
      free(s);
      return ERR(c, "%s: *FMUstate is not NULL and not a state of this FMU", F);
    }
    ((fmustate_t *)*FMUstate)->magic = 0;
    free(*FMUstate);
  }
  *FMUstate = s;
  return fmi2OK;
}

#ifdef SHIMMY_FMI2_ME
#include "fmi2_me.h" /* the Model Exchange functions (a thin layer over the functions above) */
#endif
