/* fmi3_native.c -- the fmi3 functions of a shimmy-fmu native FMU (FMI 3.0 co-simulation).
 *
 * A thin layer over the FMI 2 layer of the same library: fmi2_native.c is compiled into an FMI 3.0
 * FMU with SHIMMY_FMI2_CORE (fmi2_core_names.h: its functions are shimmy_core_fmi2DoStep, ... and no
 * fmi2 symbol is exported), and every fmi3 function below maps onto those.  Hence one C runtime:
 * the same component, the same checks, the same FMU-state format (STATE_FORMAT.md), the same
 * numbers (an FMI 3 CS run equals the FMI 2 CS run of the same steps bit for bit).
 *
 * The mapping:
 *  - the FMI 3.0 CS states without event mode (Instantiated, InitializationMode, StepMode,
 *    Terminated, Error, Fatal) are the FMI 2 states Instantiated, InitializationMode, StepComplete,
 *    Terminated, Error, Fatal; the allowed calls per state are the same for every call this FMU
 *    supports (FMI 3.0 sec. 4.3 for CS with hasEventMode="false");
 *  - fmi3EnterInitializationMode(tolerance, startTime, stopTime) = fmi2SetupExperiment +
 *    fmi2EnterInitializationMode; Float64 = Real, Int32 = Integer, Boolean = Boolean (converted);
 *  - fmi3DoStep = fmi2DoStep, with eventHandlingNeeded, terminateSimulation and earlyReturn false
 *    and lastSuccessfulTime the FMU's time after the call (the start of the step when it failed);
 *  - every call this FMU does not support (the other types, clocks, Model Exchange, scheduled
 *    execution, derivatives, event mode) is fmi3Error with a message naming the call and the state,
 *    and puts the instance in state Error, as a refused fmi2 call does;
 *  - the core's messages are passed to the host's logMessage callback with the fmi2 names and
 *    terms replaced by the fmi3 ones (fmi2DoStep -> fmi3DoStep, StepComplete -> StepMode, ...), so a
 *    message names the call the host made.
 * Model Exchange (compiled with SHIMMY_FMI2_ME as well: the core is then the FMI 2 ME layer,
 * fmi2_me.h): fmi3InstantiateModelExchange instantiates the core for fmi2ModelExchange (and
 * fmi3InstantiateCoSimulation gives no instance); the states Instantiated, InitializationMode,
 * EventMode, ContinuousTimeMode, Terminated, Error, Fatal are the core's; fmi3EnterEventMode,
 * fmi3UpdateDiscreteStates (= fmi2NewDiscreteStates), fmi3EnterContinuousTimeMode,
 * fmi3CompletedIntegratorStep, fmi3SetTime, fmi3Set/GetContinuousStates,
 * fmi3GetContinuousStateDerivatives (= fmi2GetDerivatives), fmi3GetEventIndicators,
 * fmi3GetNominalsOfContinuousStates map onto the core's; fmi3GetNumberOf* answer the build's
 * numbers.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_core_names.h" /* shimmy_core_fmi2* (compiled with -DSHIMMY_FMI2_CORE) */
#include "fmi3Functions.h"
#include "sc_layer.h" /* SC_NV, SC_ME_NX, SC_ME_NZ (not sc_model.h: this object is the same for every model) */

/* FMI 3.0 requires exactly one independent variable: "time", value reference SC_NV (after the spec's
   variables, 0..SC_NV-1), read-only, the FMU's current time */
#define TIME_VR ((fmi3ValueReference)SC_NV)

/* the core's FMI-independent helpers (fmi2_native.c) */
int shimmy_native_state(fmi2Component comp);
double shimmy_native_time(fmi2Component comp);
fmi2Status shimmy_native_error(fmi2Component comp, const char *msg);

#define W_MAGIC 0x53484d5946334931ULL /* "SHMYF3I1" */
#define W_MSG 4096

typedef struct {
  uint64_t magic;
  fmi2Component core;
  fmi3InstanceEnvironment env;
  fmi3LogMessageCallback log;
} w_inst;

#ifdef SHIMMY_FMI2_ME
/* the Model Exchange build (fmi2_me_guard.h: EventMode and ContinuousTimeMode take the slots 2 and 3) */
static const char *const STATE3[] = {"Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode",
                                     "Terminated", "Error", "Fatal"};
#else
static const char *const STATE3[] = {"Instantiated", "InitializationMode", "StepMode", "StepFailed",
                                     "Terminated", "Error", "Fatal"};
#endif

static w_inst *as_w(fmi3Instance inst) {
  w_inst *w = (w_inst *)inst;
  if (!w || w->magic != W_MAGIC || !w->core) return NULL;
  return w;
}

/* fmi2 names in the core's messages and their fmi3 counterparts */
static const char *const NAMES[][2] = {
  {"fmi2SetupExperiment", "fmi3EnterInitializationMode"}, {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
  {"fmi2GetReal", "fmi3GetFloat64"}, {"fmi2SetReal", "fmi3SetFloat64"}, {"fmi2GetInteger", "fmi3GetInt32"},
  {"fmi2SetInteger", "fmi3SetInt32"}, {"fmi2GetFMUstate", "fmi3GetFMUState"}, {"fmi2SetFMUstate", "fmi3SetFMUState"},
  {"fmi2FreeFMUstate", "fmi3FreeFMUState"}, {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
  {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"}, {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
  {"fmi2GetRealStatus", "fmi3DoStep"}
#ifdef SHIMMY_FMI2_ME
  , {"fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"}, {"fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"},
  {"fmi2EventInfo", "the event-update results"}
#endif
};

/* FMI 2 terms in the core's messages and their FMI 3 counterparts (state and type names) */
static const char *const TERMS[][2] = {
#ifdef SHIMMY_FMI2_ME
  {"FMI 2.0 sec. 3.2.3, Model Exchange", "FMI 3.0 Model Exchange state machine"},
  {"--interface cs", "--interface cs"},
#endif
  {"StepComplete", "StepMode"}, {"FMI 2.0 sec. 4.2.4", "FMI 3.0 co-simulation state machine"},
  {"type Real", "type Float64"}, {"type Integer", "type Int32"}, {"with a Real ", "with a Float64 "},
  {"with an Integer ", "with an Int32 "}};

static int term(const char *in) {
  int i;
  for (i = 0; i < (int)(sizeof TERMS / sizeof TERMS[0]); i++)
    if (!strncmp(in, TERMS[i][0], strlen(TERMS[i][0]))) return i;
  return -1;
}

/* the core's message, in FMI 3 terms; the core doubles '%' for printf-like FMI 2 loggers, FMI 3's
   logMessage takes the text as it is */
static void translate(const char *in, char *out, size_t n) {
  size_t j = 0;
  int t;
  while (*in && j + 1 < n) {
    if (!strncmp(in, "fmi2", 4) && ((in[4] >= 'A' && in[4] <= 'Z'))) {
      char id[64];
      size_t k = 0, i;
      const char *rep = NULL;
      while (k < sizeof id - 1 && ((in[k] >= 'A' && in[k] <= 'Z') || (in[k] >= 'a' && in[k] <= 'z') ||
                                   (in[k] >= '0' && in[k] <= '9'))) {
        id[k] = in[k];
        k++;
      }
      id[k] = 0;
      for (i = 0; i < sizeof NAMES / sizeof NAMES[0]; i++)
        if (!strcmp(id, NAMES[i][0])) rep = NAMES[i][1];
      if (rep) {
        size_t r = strlen(rep);
        if (j + r >= n) break;
        memcpy(out + j, rep, r);
        j += r;
      } else { /* fmi2DoStep -> fmi3DoStep, fmi2Error -> fmi3Error, ... */
        if (j + k >= n) break;
        memcpy(out + j, id, k);
        out[j + 3] = '3';
        j += k;
      }
      in += k;
    } else if ((t = term(in)) >= 0) {
      size_t a = strlen(TERMS[t][0]), r = strlen(TERMS[t][1]);
      if (j + r >= n) break;
      memcpy(out + j, TERMS[t][1], r);
      j += r;
      in += a;
    } else if (in[0] == '%' && in[1] == '%') {
      out[j++] = '%';
      in += 2;
    } else {
      out[j++] = *in++;
    }
  }
  out[j] = 0;
}

static void core_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...) {
  w_inst *w = (w_inst *)env;
  char buf[W_MSG];
  (void)name;
  if (!w || !w->log) return;
  translate(message ? message : "", buf, sizeof buf);
  w->log(w->env, (fmi3Status)status, category, buf);
}

static const char *state_name(w_inst *w) {
  int st = shimmy_native_state(w->core);
  return (st >= 0 && st < 7) ? STATE3[st] : "(invalid state)";
}

/* a call this FMU refuses itself: fmi3Error, logged, the instance in state Error */
static fmi3Status refuse(w_inst *w, const char *call, const char *why) {
  char buf[W_MSG];
  snprintf(buf, sizeof buf, "%s (in state %s): %s", call, state_name(w), why);
  return (fmi3Status)shimmy_native_error(w->core, buf);
}

#define GET_W(inst) \
  w_inst *w = as_w(inst); \
  if (!w) return fmi3Error

/* ------------------------------------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
  GET_W(instance);
  return (fmi3Status)fmi2SetDebugLogging(w->core, loggingOn ? fmi2True : fmi2False, nCategories, categories);
}

/* an instance over a core instance of type `type` (the core checks the name, the token (the GUID of the
   build) and the sizes, and logs why it fails) */
static fmi3Instance w_new(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                          fmi3LogMessageCallback logMessage, fmi2Type type) {
  w_inst *w;
  fmi2CallbackFunctions cb;
  w = (w_inst *)calloc(1, sizeof *w);
  if (!w) return NULL;
  w->magic = W_MAGIC;
  w->env = instanceEnvironment;
  w->log = logMessage;
  memset(&cb, 0, sizeof cb);
  cb.logger = core_logger;
  cb.allocateMemory = calloc;
  cb.freeMemory = free;
  cb.componentEnvironment = w;
  w->core = fmi2Instantiate(instanceName, type, instantiationToken, resourcePath, &cb, visible ? fmi2True : fmi2False,
                            loggingOn ? fmi2True : fmi2False);
  if (!w->core) {
    w->magic = 0;
    free(w);
    return NULL;
  }
  return w;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
#ifdef SHIMMY_FMI2_ME
  return w_new(instanceName, instantiationToken, resourcePath, visible, loggingOn, instanceEnvironment, logMessage,
               fmi2ModelExchange);
#else
  (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateModelExchange: this FMU is for co-simulation only (fmi3InstantiateCoSimulation)");
  return NULL;
#endif
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
  (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
  (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateScheduledExecution: this FMU is for co-simulation only (fmi3InstantiateCoSimulation)");
  return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
#ifdef SHIMMY_FMI2_ME
  (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
  (void)eventModeUsed; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
  (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
  if (logMessage)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "fmi3InstantiateCoSimulation: this FMU is for model exchange only (fmi3InstantiateModelExchange; "
               "build it with interface cs for co-simulation)");
  return NULL;
#else
  (void)earlyReturnAllowed; /* the FMU never returns early */
  if (eventModeUsed) {
    /* FMI 3.0 sec. 2.3.1 (eventModeUsed): "The flag may only be fmi3True, if hasEventMode == true,
       otherwise the FMU must raise an error" -- this FMU has hasEventMode="false" */
    if (logMessage)
      logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                 "fmi3InstantiateCoSimulation: eventModeUsed = fmi3True, but this FMU has no event mode "
                 "(hasEventMode=\"false\"); instantiate it with eventModeUsed = fmi3False");
    return NULL;
  }
  (void)requiredIntermediateVariables;
  (void)intermediateUpdate; /* providesIntermediateUpdate="false" */
  if (nRequiredIntermediateVariables) {
    if (logMessage)
      logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                 "fmi3InstantiateCoSimulation: requiredIntermediateVariables given, but this FMU provides no "
                 "intermediate update (providesIntermediateUpdate=\"false\")");
    return NULL;
  }
  return w_new(instanceName, instantiationToken, resourcePath, visible, loggingOn, instanceEnvironment, logMessage,
               fmi2CoSimulation);
#endif
}

void fmi3FreeInstance(fmi3Instance instance) {
  w_inst *w = as_w(instance);
  if (!w) return;
  fmi2FreeInstance(w->core);
  w->core = NULL;
  w->magic = 0;
  free(w);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  fmi2Status s;
  GET_W(instance);
  s = fmi2SetupExperiment(w->core, toleranceDefined ? fmi2True : fmi2False, tolerance, startTime,
                          stopTimeDefined ? fmi2True : fmi2False, stopTime);
  if (s > fmi2Warning) return (fmi3Status)s;
  return (fmi3Status)fmi2EnterInitializationMode(w->core);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  GET_W(instance);
  return (fmi3Status)fmi2ExitInitializationMode(w->core);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
  GET_W(instance);
  return (fmi3Status)fmi2Terminate(w->core);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
  GET_W(instance);
  return (fmi3Status)fmi2Reset(w->core);
}

#ifdef SHIMMY_FMI2_ME
fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
  GET_W(instance);
  return (fmi3Status)fmi2EnterEventMode(w->core);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
  GET_W(instance);
  return refuse(w, "fmi3EnterStepMode", "this FMU is for model exchange only (no step mode)");
}
#else
fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
  GET_W(instance);
  return refuse(w, "fmi3EnterEventMode", "this FMU has no event mode (hasEventMode=\"false\")");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
  GET_W(instance);
  return refuse(w, "fmi3EnterStepMode", "this FMU has no event mode (hasEventMode=\"false\"): it is in step mode "
                "right after fmi3ExitInitializationMode");
}
#endif

/* ------------------------------------------------------------------------------------------------ */
/* variables */

static int n_mismatch(w_inst *w, const char *call, size_t nvr, size_t nValues) {
  char buf[256];
  if (nvr == nValues) return 0;
  snprintf(buf, sizeof buf, "nValues = %u but nValueReferences = %u (every variable of this FMU is a scalar); "
           "no value of this call was taken", (unsigned)nValues, (unsigned)nvr);
  refuse(w, call, buf);
  return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
  size_t k, j, n_time = 0;
  fmi2ValueReference *rest;
  fmi2Real *rv;
  fmi2Status s;
  GET_W(instance);
  if (n_mismatch(w, "fmi3GetFloat64", nvr, nValues)) return fmi3Error;
  for (k = 0; vr && k < nvr; k++) n_time += vr[k] == TIME_VR;
  if (!n_time || !values) return (fmi3Status)fmi2GetReal(w->core, vr, nvr, values);
  /* with "time" among them: the state check and the other variables by the core, then the time */
  rest = (fmi2ValueReference *)malloc((nvr - n_time + 1) * sizeof *rest);
  rv = (fmi2Real *)malloc((nvr - n_time + 1) * sizeof *rv);
  if (!rest || !rv) {
    free(rest);
    free(rv);
    return refuse(w, "fmi3GetFloat64", "out of memory");
  }
  for (k = 0, j = 0; k < nvr; k++)
    if (vr[k] != TIME_VR) rest[j++] = vr[k];
  s = fmi2GetReal(w->core, rest, j, rv);
  if (s <= fmi2Warning)
    for (k = 0, j = 0; k < nvr; k++) values[k] = vr[k] == TIME_VR ? shimmy_native_time(w->core) : rv[j++];
  free(rest);
  free(rv);
  return (fmi3Status)s;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
  size_t k;
  GET_W(instance);
  if (n_mismatch(w, "fmi3SetFloat64", nvr, nValues)) return fmi3Error;
  for (k = 0; vr && k < nvr; k++)
    if (vr[k] == TIME_VR) {
      fmi2Status s = fmi2SetReal(w->core, NULL, 0, NULL); /* the state check first, as for any variable */
      if (s > fmi2Warning) return (fmi3Status)s;
      return refuse(w, "fmi3SetFloat64", "variable 'time' (the independent variable) is never set; no value of "
                    "this call was taken");
    }
  return (fmi3Status)fmi2SetReal(w->core, vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
  GET_W(instance);
  if (n_mismatch(w, "fmi3GetInt32", nvr, nValues)) return fmi3Error;
  return (fmi3Status)fmi2GetInteger(w->core, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
  GET_W(instance);
  if (n_mismatch(w, "fmi3SetInt32", nvr, nValues)) return fmi3Error;
  return (fmi3Status)fmi2SetInteger(w->core, vr, nvr, (const fmi2Integer *)values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
  fmi2Boolean small[64], *tmp = small;
  fmi2Status s;
  size_t k;
  GET_W(instance);
  if (n_mismatch(w, "fmi3GetBoolean", nvr, nValues)) return fmi3Error;
  if (nvr && !values) return (fmi3Status)fmi2GetBoolean(w->core, vr, nvr, NULL); /* the core names the NULL */
  if (nvr > 64 && !(tmp = (fmi2Boolean *)malloc(nvr * sizeof *tmp)))
    return refuse(w, "fmi3GetBoolean", "out of memory");
  s = fmi2GetBoolean(w->core, vr, nvr, nvr ? tmp : NULL);
  if (s <= fmi2Warning)
    for (k = 0; k < nvr; k++) values[k] = tmp[k] != 0;
  if (tmp != small) free(tmp);
  return (fmi3Status)s;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
  fmi2Boolean small[64], *tmp = small;
  fmi2Status s;
  size_t k;
  GET_W(instance);
  if (n_mismatch(w, "fmi3SetBoolean", nvr, nValues)) return fmi3Error;
  if (nvr && !values) return (fmi3Status)fmi2SetBoolean(w->core, vr, nvr, NULL);
  if (nvr > 64 && !(tmp = (fmi2Boolean *)malloc(nvr * sizeof *tmp)))
    return refuse(w, "fmi3SetBoolean", "out of memory");
  for (k = 0; k < nvr; k++) tmp[k] = values[k] ? fmi2True : fmi2False;
  s = fmi2SetBoolean(w->core, vr, nvr, nvr ? tmp : NULL);
  if (tmp != small) free(tmp);
  return (fmi3Status)s;
}

/* the types this FMU has no variable of: the state is checked as for a supported type (the core's
   get/set with no values), then any value reference is refused */
#define NO_TYPE_GET(NAME, CTYPE, CORE) \
  fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CTYPE values[], size_t nValues) { \
    fmi2Status s; \
    GET_W(instance); \
    (void)values; (void)nValues; \
    s = CORE(w->core, NULL, 0, NULL); \
    if (s > fmi2Warning || !nvr) return (fmi3Status)s; \
    { char b[160]; snprintf(b, sizeof b, "value reference %u is not a variable of this type (this FMU has " \
                            "Float64, Int32 and Boolean variables only)", vr ? (unsigned)vr[0] : 0u); \
      return refuse(w, #NAME, b); } \
  }
#define NO_TYPE_SET(NAME, CTYPE, CORE) \
  fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[], size_t nValues) { \
    fmi2Status s; \
    GET_W(instance); \
    (void)values; (void)nValues; \
    s = CORE(w->core, NULL, 0, NULL); \
    if (s > fmi2Warning || !nvr) return (fmi3Status)s; \
    { char b[160]; snprintf(b, sizeof b, "value reference %u is not a variable of this type (this FMU has " \
                            "Float64, Int32 and Boolean variables only); no value of this call was taken", \
                            vr ? (unsigned)vr[0] : 0u); \
      return refuse(w, #NAME, b); } \
  }
NO_TYPE_GET(fmi3GetFloat32, fmi3Float32, fmi2GetReal)
NO_TYPE_GET(fmi3GetInt8, fmi3Int8, fmi2GetInteger)
NO_TYPE_GET(fmi3GetUInt8, fmi3UInt8, fmi2GetInteger)
NO_TYPE_GET(fmi3GetInt16, fmi3Int16, fmi2GetInteger)
NO_TYPE_GET(fmi3GetUInt16, fmi3UInt16, fmi2GetInteger)
NO_TYPE_GET(fmi3GetUInt32, fmi3UInt32, fmi2GetInteger)
NO_TYPE_GET(fmi3GetInt64, fmi3Int64, fmi2GetInteger)
NO_TYPE_GET(fmi3GetUInt64, fmi3UInt64, fmi2GetInteger)
NO_TYPE_GET(fmi3GetString, fmi3String, fmi2GetString)
NO_TYPE_SET(fmi3SetFloat32, fmi3Float32, fmi2SetReal)
NO_TYPE_SET(fmi3SetInt8, fmi3Int8, fmi2SetInteger)
NO_TYPE_SET(fmi3SetUInt8, fmi3UInt8, fmi2SetInteger)
NO_TYPE_SET(fmi3SetInt16, fmi3Int16, fmi2SetInteger)
NO_TYPE_SET(fmi3SetUInt16, fmi3UInt16, fmi2SetInteger)
NO_TYPE_SET(fmi3SetUInt32, fmi3UInt32, fmi2SetInteger)
NO_TYPE_SET(fmi3SetInt64, fmi3Int64, fmi2SetInteger)
NO_TYPE_SET(fmi3SetUInt64, fmi3UInt64, fmi2SetInteger)
NO_TYPE_SET(fmi3SetString, fmi3String, fmi2SetString)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)valueSizes; (void)values; (void)nValues;
  return refuse(w, "fmi3GetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)valueSizes; (void)values; (void)nValues;
  return refuse(w, "fmi3SetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)values;
  return refuse(w, "fmi3GetClock", "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)values;
  return refuse(w, "fmi3SetClock", "this FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
  GET_W(instance);
  (void)valueReference; (void)nDependencies;
  return refuse(w, "fmi3GetNumberOfVariableDependencies", "not provided by this FMU (the dependencies are in "
                "modelDescription.xml, ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
  GET_W(instance);
  (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
  (void)dependencyKinds; (void)nDependencies;
  return refuse(w, "fmi3GetVariableDependencies", "not provided by this FMU (the dependencies are in "
                "modelDescription.xml, ModelStructure)");
}

/* ------------------------------------------------------------------------------------------------ */
/* FMU states: the core's (the same format, STATE_FORMAT.md) */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
  GET_W(instance);
  return (fmi3Status)fmi2GetFMUstate(w->core, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
  GET_W(instance);
  return (fmi3Status)fmi2SetFMUstate(w->core, (fmi2FMUstate)FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
  GET_W(instance);
  return (fmi3Status)fmi2FreeFMUstate(w->core, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
  GET_W(instance);
  return (fmi3Status)fmi2SerializedFMUstateSize(w->core, (fmi2FMUstate)FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
  GET_W(instance);
  return (fmi3Status)fmi2SerializeFMUstate(w->core, (fmi2FMUstate)FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
  GET_W(instance);
  /* FMI 3.0: *FMUState is always a new state (the core also accepts one of its own to overwrite) */
  return (fmi3Status)fmi2DeSerializeFMUstate(w->core, (const fmi2Byte *)serializedState, size, (fmi2FMUstate *)FMUState);
}

/* ------------------------------------------------------------------------------------------------ */
/* not provided */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
  GET_W(instance);
  (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
  (void)nSensitivity;
  return refuse(w, "fmi3GetDirectionalDerivative", "not provided by this FMU (providesDirectionalDerivatives=false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
  GET_W(instance);
  (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
  (void)nSensitivity;
  return refuse(w, "fmi3GetAdjointDerivative", "not provided by this FMU (providesAdjointDerivatives=false)");
}

#define NOT_PROVIDED0(NAME, WHY) \
  fmi3Status NAME(fmi3Instance instance) { \
    GET_W(instance); \
    return refuse(w, #NAME, WHY); \
  }
NOT_PROVIDED0(fmi3EnterConfigurationMode, "this FMU has no structural parameters")
NOT_PROVIDED0(fmi3ExitConfigurationMode, "this FMU has no structural parameters")
#ifdef SHIMMY_FMI2_ME
NOT_PROVIDED0(fmi3EvaluateDiscreteStates, "not provided by this FMU (providesEvaluateDiscreteStates=false)")
#else
NOT_PROVIDED0(fmi3EvaluateDiscreteStates, "this FMU is for co-simulation without event mode")
NOT_PROVIDED0(fmi3EnterContinuousTimeMode, "this FMU is for co-simulation only (no Model Exchange)")
#endif

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
  return refuse(w, "fmi3GetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
  return refuse(w, "fmi3GetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)shifts;
  return refuse(w, "fmi3GetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)counters; (void)resolutions;
  return refuse(w, "fmi3GetShiftFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)intervals;
  return refuse(w, "fmi3SetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)counters; (void)resolutions;
  return refuse(w, "fmi3SetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)shifts;
  return refuse(w, "fmi3SetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)counters; (void)resolutions;
  return refuse(w, "fmi3SetShiftFraction", "this FMU has no clocks");
}

#ifdef SHIMMY_FMI2_ME
/* Model Exchange: the core's ME functions (fmi2_me.h) */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
  fmi2EventInfo ei;
  fmi2Status s;
  GET_W(instance);
  if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
      !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
    return refuse(w, "fmi3UpdateDiscreteStates", "an output argument is NULL; nothing changed");
  s = fmi2NewDiscreteStates(w->core, &ei);
  if (s > fmi2Warning) return (fmi3Status)s;
  *discreteStatesNeedUpdate = ei.newDiscreteStatesNeeded ? fmi3True : fmi3False;
  *terminateSimulation = ei.terminateSimulation ? fmi3True : fmi3False;
  *nominalsOfContinuousStatesChanged = ei.nominalsOfContinuousStatesChanged ? fmi3True : fmi3False;
  *valuesOfContinuousStatesChanged = ei.valuesOfContinuousStatesChanged ? fmi3True : fmi3False;
  *nextEventTimeDefined = ei.nextEventTimeDefined ? fmi3True : fmi3False;
  *nextEventTime = ei.nextEventTime;
  return (fmi3Status)s;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
  GET_W(instance);
  return (fmi3Status)fmi2EnterContinuousTimeMode(w->core);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
  fmi2Boolean e = fmi2False, t = fmi2False;
  fmi2Status s;
  GET_W(instance);
  s = fmi2CompletedIntegratorStep(w->core, noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False,
                                  enterEventMode ? &e : NULL, terminateSimulation ? &t : NULL);
  if (s > fmi2Warning) return (fmi3Status)s;
  *enterEventMode = e ? fmi3True : fmi3False;
  *terminateSimulation = t ? fmi3True : fmi3False;
  return (fmi3Status)s;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
  GET_W(instance);
  return (fmi3Status)fmi2SetTime(w->core, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
  GET_W(instance);
  return (fmi3Status)fmi2SetContinuousStates(w->core, x, n);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 x[], size_t n) {
  GET_W(instance);
  return (fmi3Status)fmi2GetDerivatives(w->core, x, n);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 x[], size_t n) {
  GET_W(instance);
  return (fmi3Status)fmi2GetEventIndicators(w->core, x, n);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
  GET_W(instance);
  return (fmi3Status)fmi2GetContinuousStates(w->core, x, n);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
  GET_W(instance);
  return (fmi3Status)fmi2GetNominalsOfContinuousStates(w->core, x, n);
}

/* FMI 3.0: allowed in every state but Fatal (the numbers are the modelDescription's) */
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
  GET_W(instance);
  if (shimmy_native_state(w->core) == 6 || !nEventIndicators)
    return refuse(w, "fmi3GetNumberOfEventIndicators", nEventIndicators ? "not allowed in state Fatal" :
                  "nEventIndicators is NULL");
  *nEventIndicators = (size_t)SC_ME_NZ;
  return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
  GET_W(instance);
  if (shimmy_native_state(w->core) == 6 || !nContinuousStates)
    return refuse(w, "fmi3GetNumberOfContinuousStates", nContinuousStates ? "not allowed in state Fatal" :
                  "nContinuousStates is NULL");
  *nContinuousStates = (size_t)SC_ME_NX;
  return fmi3OK;
}

#else
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
  GET_W(instance);
  (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
  (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
  return refuse(w, "fmi3UpdateDiscreteStates", "this FMU is for co-simulation without event mode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
  GET_W(instance);
  (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
  return refuse(w, "fmi3CompletedIntegratorStep", "this FMU is for co-simulation only (no Model Exchange)");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
  GET_W(instance);
  (void)time;
  return refuse(w, "fmi3SetTime", "this FMU is for co-simulation only (no Model Exchange)");
}

#define ME_ARRAY(NAME, CONSTQ) \
  fmi3Status NAME(fmi3Instance instance, CONSTQ fmi3Float64 x[], size_t n) { \
    GET_W(instance); \
    (void)x; (void)n; \
    return refuse(w, #NAME, "this FMU is for co-simulation only (no Model Exchange)"); \
  }
ME_ARRAY(fmi3SetContinuousStates, const)
ME_ARRAY(fmi3GetContinuousStateDerivatives, )
ME_ARRAY(fmi3GetEventIndicators, )
ME_ARRAY(fmi3GetContinuousStates, )
ME_ARRAY(fmi3GetNominalsOfContinuousStates, )

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
  GET_W(instance);
  (void)nEventIndicators;
  return refuse(w, "fmi3GetNumberOfEventIndicators", "this FMU is for co-simulation only (no Model Exchange)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
  GET_W(instance);
  (void)nContinuousStates;
  return refuse(w, "fmi3GetNumberOfContinuousStates", "this FMU is for co-simulation only (no Model Exchange)");
}

#endif

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
  GET_W(instance);
  (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
  return refuse(w, "fmi3GetOutputDerivatives", "not provided by this FMU (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
  GET_W(instance);
  (void)clockReference; (void)activationTime;
  return refuse(w, "fmi3ActivateModelPartition", "this FMU is for co-simulation only (no scheduled execution)");
}

/* ------------------------------------------------------------------------------------------------ */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
  fmi2Status s;
  GET_W(instance);
  s = fmi2DoStep(w->core, currentCommunicationPoint, communicationStepSize,
                 noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
  /* no event mode, no early return, never asks to stop; the FMU's time is the end of the step after
     fmi3OK and the start of the step after an error (a failed step changes nothing) */
  if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
  if (terminateSimulation) *terminateSimulation = fmi3False;
  if (earlyReturn) *earlyReturn = fmi3False;
  if (lastSuccessfulTime) *lastSuccessfulTime = shimmy_native_time(w->core);
  return (fmi3Status)s;
}
