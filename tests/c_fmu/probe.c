/* A small FMI 2.0 co-simulation FMU in C for the harness tests (not a model of the project).

   x' = (u - x) / tau, stepped exactly:  x(t+h) = u + (x - u) exp(-h/tau)   (u held over the step)
   outputs: y = x (state only: no direct feedthrough), z = gain * u (direct feedthrough),
            count = number of steps done (Integer).
   parameters: tau, gain, x0, warn_at, fail_at (a doStep reaching t >= warn_at logs a printf-style
   warning with its arguments and returns fmi2Warning; t >= fail_at logs an error and returns
   fmi2Error; negative values disable them).  Value references: 0 u, 1 y, 2 z, 3 tau, 4 gain,
   5 x0, 6 warn_at, 7 fail_at, 8 count (Integer), 9 discard_at (Real; stored in r[8]: a doStep
   reaching it logs and returns fmi2Discard).  get/setFMUstate copy the instance struct. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
  double r[9];
  int count;
  int warned;
} data_t;

typedef struct {
  data_t d;
  fmi2CallbackFunctions cb;
  char name[64];
  int logging;
} inst_t;

#define LOG(i, st, cat, ...) do { if ((i)->cb.logger) (i)->cb.logger((i)->cb.componentEnvironment, (i)->name, st, cat, __VA_ARGS__); } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
  ((inst_t *)c)->logging = on; return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String loc,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean logOn) {
  inst_t *i = calloc(1, sizeof(inst_t));
  if (!i) return NULL;
  i->cb = *cb;
  strncpy(i->name, name ? name : "probe", sizeof(i->name) - 1);
  i->d.r[3] = 0.1; i->d.r[4] = 1.0; i->d.r[5] = 0.0; i->d.r[6] = -1.0; i->d.r[7] = -1.0; i->d.r[8] = -1.0;
  return i;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0, fmi2Boolean d, fmi2Real e) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  inst_t *i = c;
  if (!(i->d.r[3] > 0)) { LOG(i, fmi2Error, "logStatusError", "tau = %g must be > 0", i->d.r[3]); return fmi2Error; }
  i->d.r[1] = i->d.r[5];
  i->d.r[2] = i->d.r[4] * i->d.r[0];
  return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
  inst_t *i = c;
  for (size_t k = 0; k < n; k++) {
    if (vr[k] == 8 || vr[k] > 9) { LOG(i, fmi2Error, "logStatusError", "fmi2GetReal: no Real with value reference %u", vr[k]); return fmi2Error; }
    v[k] = i->d.r[vr[k] == 9 ? 8 : vr[k]];
  }
  return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
  inst_t *i = c;
  for (size_t k = 0; k < n; k++) {
    if (vr[k] != 8) { LOG(i, fmi2Error, "logStatusError", "fmi2GetInteger: no Integer with value reference %u", vr[k]); return fmi2Error; }
    v[k] = i->d.count;
  }
  return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
  inst_t *i = c;
  for (size_t k = 0; k < n; k++) {
    if (vr[k] == 1 || vr[k] == 2 || vr[k] == 8 || vr[k] > 9) { LOG(i, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u is not settable", vr[k]); return fmi2Error; }
    i->d.r[vr[k] == 9 ? 8 : vr[k]] = v[k];
  }
  i->d.r[2] = i->d.r[4] * i->d.r[0];
  return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
  inst_t *i = c;
  if (!*s) *s = malloc(sizeof(data_t));
  if (!*s) return fmi2Error;
  memcpy(*s, &i->d, sizeof(data_t));
  return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { memcpy(&((inst_t *)c)->d, s, sizeof(data_t)); return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { free(*s); *s = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nsp) {
  inst_t *i = c;
  double *r = i->d.r;
  if (r[7] >= 0 && t + h >= r[7]) {
    LOG(i, fmi2Error, "logStatusError", "step %d from t = %.4f: state x = %.6g passed the limit set by fail_at = %g", i->d.count + 1, t, r[1], r[7]);
    return fmi2Error;
  }
  if (r[8] >= 0 && t + h >= r[8]) {
    LOG(i, fmi2Discard, "logStatusDiscard", "step %d from t = %.4f discarded (discard_at = %g)", i->d.count + 1, t, r[8]);
    return fmi2Discard;
  }
  r[1] = r[0] + (r[1] - r[0]) * exp(-h / r[3]);
  r[2] = r[4] * r[0];
  i->d.count++;
  if (r[6] >= 0 && t + h >= r[6] && !i->d.warned) {
    i->d.warned = 1;
    LOG(i, fmi2Warning, "logStatusWarning", "step %d: t = %.4f reached warn_at = %g (x = %.6g)", i->d.count, t + h, r[6], r[1]);
    return fmi2Warning;
  }
  return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Error; }
