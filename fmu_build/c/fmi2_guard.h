/* fmi2_guard.h -- the FMI 2.0 co-simulation call/state guard of shimmy-fmu (header only, C99).

   Shared by both runtimes: the pythonfmu status shim (fmu_build/shim.py generates a C file that
   includes this) and the native C runtime (fmu_build/native/fmi2_native.c).  No Python, no globals,
   no allocation: two pure functions over static tables.

   sg_call_refused(call, state): is `call` allowed in `state` by the state machine of FMI 2.0 for
   co-simulation (FMI 2.0.4 specification, sec. 4.2.4, the table "calling sequence of functions",
   columns instantiated / initializationMode / stepComplete / stepFailed / terminated / error /
   fatal; stepInProgress and stepCanceled do not occur because our fmi2DoStep is synchronous).
   sg_set_refused(var, type, state): may this variable be set with fmi2Set<type> in `state`
   (footnotes of the same table and sec. 2.2.7):
     * the call's type must be the variable's type (fmi2SetInteger on a Real is refused);
     * constants, outputs, calculated parameters and the independent variable are never set;
     * Instantiated: variables with initial = exact or approx, and inputs;
     * InitializationMode: variables with initial = exact, and inputs;
     * StepComplete: inputs and tunable parameters (a fixed parameter is frozen after
       fmi2ExitInitializationMode);
     * other states: no set at all.
   Both return NULL when allowed, else a message naming the call and the state (and, for a set,
   the variable with its causality, variability and type).
   sg_after_status(state, status): the state after a call answered with `status` (FMI 2.0.4 sec.
   2.1.3 and the state machine of sec. 4.2.4): fmi2Error (3) -> Error, fmi2Fatal (4) -> Fatal, from
   any state (Fatal stays Fatal); otherwise `state` (the caller applies the call's own transition).
   A refused call changes no variable, no time and no model state: only the FMI state moves to
   Error, from which fmi2SetFMUstate (a state saved before), fmi2Reset or fmi2FreeInstance go on.
   sg_stop_tolerance(stop, h) / sg_step_end(t, h, has_stop, stop, &end): a step that ends within
   the tolerance past stopTime (a host accumulating t += h ends a few ulps past it) ends at stopTime;
   one that ends further past is refused (FMI 2.0.4 sec. 4.2.1, fmi2SetupExperiment: computing past
   stopTime is fmi2Error).  The pythonfmu slave (shimmy_fmu/runtime/fmu_slave.py, stop_tolerance)
   uses the same formula. */
#ifndef SHIMMY_FMI2_GUARD_H
#define SHIMMY_FMI2_GUARD_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>

typedef enum { SG_INSTANTIATED, SG_INIT_MODE, SG_STEP_COMPLETE, SG_STEP_FAILED,
               SG_TERMINATED, SG_ERROR, SG_FATAL } sg_state;
typedef enum { SG_CALL_setupExperiment, SG_CALL_enterInitializationMode,
               SG_CALL_exitInitializationMode, SG_CALL_terminate, SG_CALL_reset,
               SG_CALL_getReal, SG_CALL_getInteger, SG_CALL_getBoolean, SG_CALL_getString,
               SG_CALL_setReal, SG_CALL_setInteger, SG_CALL_setBoolean, SG_CALL_setString,
               SG_CALL_getFMUstate, SG_CALL_setFMUstate, SG_CALL_freeFMUstate,
               SG_CALL_serializedFMUstateSize, SG_CALL_serializeFMUstate,
               SG_CALL_deSerializeFMUstate, SG_CALL_getDirectionalDerivative,
               SG_CALL_setRealInputDerivatives, SG_CALL_getRealOutputDerivatives,
               SG_CALL_doStep, SG_CALL_cancelStep, SG_CALL_getStatus, SG_CALL_getRealStatus,
               SG_CALL_getIntegerStatus, SG_CALL_getBooleanStatus, SG_CALL_getStringStatus,
               SG_CALL_COUNT } sg_call;

/* Variable metadata, one row per value reference (generated from the declaration at build). */
typedef struct { unsigned vr; char type; /* 'R','I','B','S' */
                 char causality; /* 'p' parameter, 'c' calculatedParameter, 'i' input, 'o' output, 'l' local, 'n' independent */
                 char variability; /* 'c' constant, 'f' fixed, 't' tunable, 'd' discrete, 'C' continuous */
                 char initial; /* 'e' exact, 'a' approx, 'c' calculated, '-' none */
                 const char *name; } sg_var;

#define SG_NSTATES 7

/* FMI names of the states (the spec's terms) */
static const char *const sg_state_names_[SG_NSTATES] = {
  "Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated", "Error", "Fatal"};

static inline const char *sg_state_name(sg_state st) {
  return ((unsigned)st < SG_NSTATES) ? sg_state_names_[st] : "(invalid state)";
}

static const char *const sg_call_names_[SG_CALL_COUNT] = {
  "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
  "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
  "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
  "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
  "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
  "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
  "fmi2GetBooleanStatus", "fmi2GetStringStatus"};

static inline const char *sg_call_name(sg_call call) {
  return ((unsigned)call < SG_CALL_COUNT) ? sg_call_names_[call] : "(invalid call)";
}

/* Allowed states per call, bit (1 << state).  From the FMI 2.0.4 table of sec. 4.2.4. */
#define SG_B(s) (1u << (s))
#define SG_I SG_B(SG_INSTANTIATED)
#define SG_N SG_B(SG_INIT_MODE)
#define SG_C SG_B(SG_STEP_COMPLETE)
#define SG_F SG_B(SG_STEP_FAILED)
#define SG_T SG_B(SG_TERMINATED)
#define SG_E SG_B(SG_ERROR)
static const unsigned sg_allowed_[SG_CALL_COUNT] = {
  /* setupExperiment */            SG_I,
  /* enterInitializationMode */    SG_I,
  /* exitInitializationMode */     SG_N,
  /* terminate */                  SG_C | SG_F,
  /* reset */                      SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* getReal (error: for diagnosis, footnote 7) */ SG_N | SG_C | SG_F | SG_T | SG_E,
  /* getInteger */                 SG_N | SG_C | SG_F | SG_T | SG_E,
  /* getBoolean */                 SG_N | SG_C | SG_F | SG_T | SG_E,
  /* getString */                  SG_N | SG_C | SG_F | SG_T | SG_E,
  /* setReal (per variable: sg_set_refused) */ SG_I | SG_N | SG_C,
  /* setInteger */                 SG_I | SG_N | SG_C,
  /* setBoolean */                 SG_I | SG_N | SG_C,
  /* setString */                  SG_I | SG_N | SG_C,
  /* getFMUstate */                SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* setFMUstate */                SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* freeFMUstate */               SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* serializedFMUstateSize */     SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* serializeFMUstate */          SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* deSerializeFMUstate */        SG_I | SG_N | SG_C | SG_F | SG_T | SG_E,
  /* getDirectionalDerivative */   SG_N | SG_C | SG_F | SG_T | SG_E,
  /* setRealInputDerivatives */    SG_I | SG_N | SG_C,
  /* getRealOutputDerivatives */   SG_C | SG_F | SG_T | SG_E,
  /* doStep */                     SG_C,
  /* cancelStep (only in stepInProgress, which a synchronous doStep never leaves) */ 0u,
  /* getStatus */                  SG_C | SG_F | SG_T,
  /* getRealStatus */              SG_C | SG_F | SG_T,
  /* getIntegerStatus */           SG_C | SG_F | SG_T,
  /* getBooleanStatus */           SG_C | SG_F | SG_T,
  /* getStringStatus */            SG_C | SG_F | SG_T,
};
#undef SG_I
#undef SG_N
#undef SG_C
#undef SG_F
#undef SG_T
#undef SG_E

/* The remedy printed after a refusal in each state. */
static const char *const sg_state_hint_[SG_NSTATES] = {
  "call fmi2EnterInitializationMode first",
  "call fmi2ExitInitializationMode first",
  "the FMU is initialised",
  "the last step failed (fmi2Discard): restore a saved state, fmi2Reset or fmi2Terminate",
  "the instance is terminated: fmi2Reset or fmi2FreeInstance",
  "an earlier call failed with fmi2Error: restore a saved state (fmi2SetFMUstate), fmi2Reset or "
  "fmi2FreeInstance",
  "the instance had a fatal error: only fmi2FreeInstance is allowed"};

/* One static message per (call, state), composed by the preprocessor from string literals (a
   static answer without globals or allocation). */
#define SG_MSG_ROW(CALL) { \
  CALL " is not allowed in state Instantiated (FMI 2.0 sec. 4.2.4; call fmi2EnterInitializationMode first)", \
  CALL " is not allowed in state InitializationMode (FMI 2.0 sec. 4.2.4; call fmi2ExitInitializationMode first)", \
  CALL " is not allowed in state StepComplete (FMI 2.0 sec. 4.2.4; the FMU is already initialised)", \
  CALL " is not allowed in state StepFailed (FMI 2.0 sec. 4.2.4; restore a saved state, fmi2Reset or fmi2Terminate)", \
  CALL " is not allowed in state Terminated (FMI 2.0 sec. 4.2.4; fmi2Reset or fmi2FreeInstance)", \
  CALL " is not allowed in state Error (FMI 2.0 sec. 4.2.4; an earlier call failed: restore a saved state " \
       "with fmi2SetFMUstate, fmi2Reset or fmi2FreeInstance)", \
  CALL " is not allowed in state Fatal (FMI 2.0 sec. 4.2.4; only fmi2FreeInstance is allowed)"}
static const char *const sg_msgs_[SG_CALL_COUNT][SG_NSTATES] = {
  SG_MSG_ROW("fmi2SetupExperiment"), SG_MSG_ROW("fmi2EnterInitializationMode"),
  SG_MSG_ROW("fmi2ExitInitializationMode"), SG_MSG_ROW("fmi2Terminate"), SG_MSG_ROW("fmi2Reset"),
  SG_MSG_ROW("fmi2GetReal"), SG_MSG_ROW("fmi2GetInteger"), SG_MSG_ROW("fmi2GetBoolean"),
  SG_MSG_ROW("fmi2GetString"), SG_MSG_ROW("fmi2SetReal"), SG_MSG_ROW("fmi2SetInteger"),
  SG_MSG_ROW("fmi2SetBoolean"), SG_MSG_ROW("fmi2SetString"), SG_MSG_ROW("fmi2GetFMUstate"),
  SG_MSG_ROW("fmi2SetFMUstate"), SG_MSG_ROW("fmi2FreeFMUstate"), SG_MSG_ROW("fmi2SerializedFMUstateSize"),
  SG_MSG_ROW("fmi2SerializeFMUstate"), SG_MSG_ROW("fmi2DeSerializeFMUstate"),
  SG_MSG_ROW("fmi2GetDirectionalDerivative"), SG_MSG_ROW("fmi2SetRealInputDerivatives"),
  SG_MSG_ROW("fmi2GetRealOutputDerivatives"), SG_MSG_ROW("fmi2DoStep"), SG_MSG_ROW("fmi2CancelStep"),
  SG_MSG_ROW("fmi2GetStatus"), SG_MSG_ROW("fmi2GetRealStatus"), SG_MSG_ROW("fmi2GetIntegerStatus"),
  SG_MSG_ROW("fmi2GetBooleanStatus"), SG_MSG_ROW("fmi2GetStringStatus")};
#undef SG_MSG_ROW

/* NULL if `call` is allowed in `st` by the FMI 2.0 CS state machine (FMI 2.0.4 spec, sec. 4.2.4),
   else a static message such as "fmi2DoStep is not allowed in state Instantiated ...". */
static inline const char *sg_call_refused(sg_call call, sg_state st) {
  if ((unsigned)call >= SG_CALL_COUNT) return "unknown FMI call (shimmy-fmu guard)";
  if ((unsigned)st >= SG_NSTATES) return "the instance is in an invalid state (shimmy-fmu guard)";
  if (sg_allowed_[call] & SG_B(st)) return NULL;
  return sg_msgs_[call][st];
}

static inline const char *sg_type_name(char t) {
  switch (t) {
    case 'R': return "Real";
    case 'I': return "Integer";
    case 'B': return "Boolean";
    case 'S': return "String";
    default: return "(unknown type)";
  }
}

static inline const char *sg_causality_name(char c) {
  switch (c) {
    case 'p': return "parameter";
    case 'c': return "calculatedParameter";
    case 'i': return "input";
    case 'o': return "output";
    case 'l': return "local";
    case 'n': return "independent";
    default: return "(unknown causality)";
  }
}

static inline const char *sg_variability_name(char v) {
  switch (v) {
    case 'c': return "constant";
    case 'f': return "fixed";
    case 't': return "tunable";
    case 'd': return "discrete";
    case 'C': return "continuous";
    default: return "(unknown variability)";
  }
}

/* NULL if setting `v` with a call of type `type` is allowed in `st`, else writes a message naming
   the variable, its causality/variability/type and the state into buf and returns buf. */
static inline const char *sg_set_refused(const sg_var *v, char type, sg_state st, char *buf, size_t n) {
  const char *why = NULL;
  const char *call = type == 'R' ? "fmi2SetReal" : type == 'I' ? "fmi2SetInteger" :
                     type == 'B' ? "fmi2SetBoolean" : type == 'S' ? "fmi2SetString" : "fmi2Set?";
  if (!v) {
    snprintf(buf, n, "%s: no such variable", call);
    return buf;
  }
  if (v->type != type) why = "it is of another type";
  else if (v->variability == 'c') why = "a constant is never set";
  else if (v->causality == 'o') why = "an output is computed by the FMU, never set";
  else if (v->causality == 'c') why = "a calculated parameter is computed by the FMU, never set";
  else if (v->causality == 'n') why = "the independent variable is never set";
  else if ((unsigned)st >= SG_NSTATES) why = "the instance is in an invalid state";
  else {
    switch (st) {
      case SG_INSTANTIATED:
        if (!(v->causality == 'i' || v->initial == 'e' || v->initial == 'a'))
          why = "only variables with initial=\"exact\" or \"approx\" and inputs can be set before initialisation";
        break;
      case SG_INIT_MODE:
        if (!(v->causality == 'i' || v->initial == 'e'))
          why = "only variables with initial=\"exact\" and inputs can be set in initialization mode";
        break;
      case SG_STEP_COMPLETE:
        if (!(v->causality == 'i' || (v->causality == 'p' && v->variability == 't')))
          why = v->variability == 'f' ? "a fixed parameter cannot change after fmi2ExitInitializationMode "
                                        "(set it before, or instantiate again)"
                                      : "only inputs and tunable parameters can be set after initialisation";
        break;
      default:
        why = sg_state_hint_[st];
        break;
    }
  }
  if (!why) return NULL;
  snprintf(buf, n, "%s: variable '%s' (value reference %u; causality %s, variability %s, type %s) cannot be "
           "set %sin state %s: %s", call, v->name ? v->name : "?", v->vr, sg_causality_name(v->causality),
           sg_variability_name(v->variability), sg_type_name(v->type),
           v->type != type ? (type == 'R' ? "with a Real " : type == 'I' ? "with an Integer " :
                              type == 'B' ? "with a Boolean " : "with a String ") : "",
           sg_state_name(st), why);
  return buf;
}

/* FMI 2.0.4 sec. 2.1.3: after fmi2Error the instance is in state Error, after fmi2Fatal in Fatal */
static inline sg_state sg_after_status(sg_state st, int status) {
  if (st == SG_FATAL || status == 4) return SG_FATAL;
  if (status == 3) return SG_ERROR;
  return st;
}

/* How far past stopTime a step may end and still be the step to stopTime: a relative 1e-9 of the
   larger of |stopTime| and h (a host summing n steps t += h is off by about n ulps of t, far below),
   and never more than h/2 (a step that starts at stopTime is refused). */
static inline double sg_stop_tolerance(double stop, double h) {
  double a = fabs(stop) > h ? fabs(stop) : h, tol = 1e-9 * a;
  return tol < 0.5 * h ? tol : 0.5 * h;
}

/* 0 and the end of the step in *end (t + h, or stopTime when t + h is within the tolerance past
   it), or 1 when the step ends past stopTime by more than the tolerance (refuse it). */
static inline int sg_step_end(double t, double h, int has_stop, double stop, double *end) {
  double e = t + h;
  *end = e;
  if (!has_stop || e <= stop) return 0;
  if (e - stop <= sg_stop_tolerance(stop, h)) {
    *end = stop;
    return 0;
  }
  return 1;
}
#undef SG_B

#endif /* SHIMMY_FMI2_GUARD_H */
