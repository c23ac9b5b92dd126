/* fmi2_me_guard.h -- the FMI 2.0 Model Exchange state machine of a native FMU (header only, C99).
 *
 * Included by fmi2_native.c only when it is compiled with SHIMMY_FMI2_ME (the Model Exchange build,
 * native_build.build_native_fmu(..., interface="me")); the co-simulation build never sees it.
 *
 * The ME states reuse the numbers of fmu_build/c/fmi2_guard.h's sg_state, so that everything
 * fmi2_native.c does with a state (the FMU-state payload, the checks at deserialisation, the
 * transitions of fmi2ExitInitializationMode / fmi2Terminate / fmi2Reset, fmi2Error -> Error) holds
 * unchanged:
 *     0 Instantiated, 1 InitializationMode, 2 EventMode (the slot of StepComplete: where
 *     fmi2ExitInitializationMode leads), 3 ContinuousTimeMode (the slot of StepFailed),
 *     4 Terminated, 5 Error, 6 Fatal.
 * The allowed calls per state are the table of FMI 2.0.4 sec. 3.2.3 (calling sequence for Model
 * Exchange); the co-simulation-only calls (fmi2DoStep, fmi2CancelStep, fmi2Get*Status,
 * fmi2SetRealInputDerivatives, fmi2GetRealOutputDerivatives) are refused in every state.
 * The set rules are the footnotes of that table: Instantiated: initial exact/approx and inputs;
 * InitializationMode: initial exact and inputs; EventMode: inputs and tunable parameters;
 * ContinuousTimeMode: continuous-time inputs only.
 *
 * fmi2_native.c's calls of sg_call_refused / sg_set_refused / sg_state_name are redirected here by
 * the macros at the end.
 */
#ifndef SHIMMY_FMI2_ME_GUARD_H
#define SHIMMY_FMI2_ME_GUARD_H

#include "fmi2_guard.h"

#define SGM_EVENT_MODE SG_STEP_COMPLETE
#define SGM_CT_MODE SG_STEP_FAILED

/* the ME calls, numbered after the co-simulation guard's */
enum { SGM_CALL_enterEventMode = SG_CALL_COUNT, SGM_CALL_newDiscreteStates, SGM_CALL_enterContinuousTimeMode,
       SGM_CALL_completedIntegratorStep, SGM_CALL_setTime, SGM_CALL_setContinuousStates,
       SGM_CALL_getEventIndicators, SGM_CALL_getContinuousStates, SGM_CALL_getDerivatives,
       SGM_CALL_getNominalsOfContinuousStates, SGM_CALL_COUNT };

static const char *const sgm_state_names_[SG_NSTATES] = {
  "Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated", "Error", "Fatal"};

static inline const char *sgm_state_name(sg_state st) {
  return ((unsigned)st < SG_NSTATES) ? sgm_state_names_[st] : "(invalid state)";
}

#define SGM_B(s) (1u << (s))
#define SGM_I SGM_B(SG_INSTANTIATED)
#define SGM_N SGM_B(SG_INIT_MODE)
#define SGM_V SGM_B(SGM_EVENT_MODE)
#define SGM_C SGM_B(SGM_CT_MODE)
#define SGM_T SGM_B(SG_TERMINATED)
#define SGM_E SGM_B(SG_ERROR)
static const unsigned sgm_allowed_[SGM_CALL_COUNT] = {
  /* setupExperiment */            SGM_I,
  /* enterInitializationMode */    SGM_I,
  /* exitInitializationMode */     SGM_N,
  /* terminate */                  SGM_V | SGM_C,
  /* reset */                      SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getReal (Error: for diagnosis) */ SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getInteger */                 SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getBoolean */                 SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getString */                  SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* setReal (per variable: sgm_set_refused) */ SGM_I | SGM_N | SGM_V | SGM_C,
  /* setInteger */                 SGM_I | SGM_N | SGM_V | SGM_C,
  /* setBoolean */                 SGM_I | SGM_N | SGM_V | SGM_C,
  /* setString */                  SGM_I | SGM_N | SGM_V | SGM_C,
  /* getFMUstate */                SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* setFMUstate */                SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* freeFMUstate */               SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* serializedFMUstateSize */     SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* serializeFMUstate */          SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* deSerializeFMUstate */        SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getDirectionalDerivative */   SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* setRealInputDerivatives (CS only) */ 0u,
  /* getRealOutputDerivatives (CS only) */ 0u,
  /* doStep (CS only) */           0u,
  /* cancelStep (CS only) */       0u,
  /* getStatus (CS only) */        0u,
  /* getRealStatus (CS only) */    0u,
  /* getIntegerStatus (CS only) */ 0u,
  /* getBooleanStatus (CS only) */ 0u,
  /* getStringStatus (CS only) */  0u,
  /* enterEventMode */             SGM_V | SGM_C,
  /* newDiscreteStates */          SGM_V,
  /* enterContinuousTimeMode */    SGM_V,
  /* completedIntegratorStep */    SGM_C,
  /* setTime */                    SGM_V | SGM_C,
  /* setContinuousStates */        SGM_C,
  /* getEventIndicators */         SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getContinuousStates */        SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getDerivatives */             SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
  /* getNominalsOfContinuousStates */ SGM_I | SGM_N | SGM_V | SGM_C | SGM_T | SGM_E,
};

#define SGM_MSG_ROW(CALL) { \
  CALL " is not allowed in state Instantiated (FMI 2.0 sec. 3.2.3, Model Exchange; call fmi2EnterInitializationMode first)", \
  CALL " is not allowed in state InitializationMode (FMI 2.0 sec. 3.2.3, Model Exchange; call fmi2ExitInitializationMode first)", \
  CALL " is not allowed in state EventMode (FMI 2.0 sec. 3.2.3, Model Exchange; fmi2EnterContinuousTimeMode leads to ContinuousTimeMode)", \
  CALL " is not allowed in state ContinuousTimeMode (FMI 2.0 sec. 3.2.3, Model Exchange; fmi2EnterEventMode leads to EventMode)", \
  CALL " is not allowed in state Terminated (FMI 2.0 sec. 3.2.3, Model Exchange; fmi2Reset or fmi2FreeInstance)", \
  CALL " is not allowed in state Error (FMI 2.0 sec. 3.2.3, Model Exchange; an earlier call failed: restore a saved " \
       "state with fmi2SetFMUstate, fmi2Reset or fmi2FreeInstance)", \
  CALL " is not allowed in state Fatal (FMI 2.0 sec. 3.2.3, Model Exchange; only fmi2FreeInstance is allowed)"}
#define SGM_CS_ROW(CALL) { \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)", \
  CALL " is a co-simulation function: this FMU is Model Exchange only (build it with --interface cs for co-simulation)"}
static const char *const sgm_msgs_[SGM_CALL_COUNT][SG_NSTATES] = {
  SGM_MSG_ROW("fmi2SetupExperiment"), SGM_MSG_ROW("fmi2EnterInitializationMode"),
  SGM_MSG_ROW("fmi2ExitInitializationMode"), SGM_MSG_ROW("fmi2Terminate"), SGM_MSG_ROW("fmi2Reset"),
  SGM_MSG_ROW("fmi2GetReal"), SGM_MSG_ROW("fmi2GetInteger"), SGM_MSG_ROW("fmi2GetBoolean"),
  SGM_MSG_ROW("fmi2GetString"), SGM_MSG_ROW("fmi2SetReal"), SGM_MSG_ROW("fmi2SetInteger"),
  SGM_MSG_ROW("fmi2SetBoolean"), SGM_MSG_ROW("fmi2SetString"), SGM_MSG_ROW("fmi2GetFMUstate"),
  SGM_MSG_ROW("fmi2SetFMUstate"), SGM_MSG_ROW("fmi2FreeFMUstate"), SGM_MSG_ROW("fmi2SerializedFMUstateSize"),
  SGM_MSG_ROW("fmi2SerializeFMUstate"), SGM_MSG_ROW("fmi2DeSerializeFMUstate"),
  SGM_MSG_ROW("fmi2GetDirectionalDerivative"), SGM_CS_ROW("fmi2SetRealInputDerivatives"),
  SGM_CS_ROW("fmi2GetRealOutputDerivatives"), SGM_CS_ROW("fmi2DoStep"), SGM_CS_ROW("fmi2CancelStep"),
  SGM_CS_ROW("fmi2GetStatus"), SGM_CS_ROW("fmi2GetRealStatus"), SGM_CS_ROW("fmi2GetIntegerStatus"),
  SGM_CS_ROW("fmi2GetBooleanStatus"), SGM_CS_ROW("fmi2GetStringStatus"),
  SGM_MSG_ROW("fmi2EnterEventMode"), SGM_MSG_ROW("fmi2NewDiscreteStates"),
  SGM_MSG_ROW("fmi2EnterContinuousTimeMode"), SGM_MSG_ROW("fmi2CompletedIntegratorStep"),
  SGM_MSG_ROW("fmi2SetTime"), SGM_MSG_ROW("fmi2SetContinuousStates"), SGM_MSG_ROW("fmi2GetEventIndicators"),
  SGM_MSG_ROW("fmi2GetContinuousStates"), SGM_MSG_ROW("fmi2GetDerivatives"),
  SGM_MSG_ROW("fmi2GetNominalsOfContinuousStates")};
#undef SGM_MSG_ROW
#undef SGM_CS_ROW

/* NULL if `call` is allowed in `st` by the FMI 2.0 ME state machine, else a static message */
static inline const char *sgm_call_refused(int call, sg_state st) {
  if (call < 0 || call >= SGM_CALL_COUNT) return "unknown FMI call (shimmy-fmu ME guard)";
  if ((unsigned)st >= SG_NSTATES) return "the instance is in an invalid state (shimmy-fmu ME guard)";
  if (sgm_allowed_[call] & SGM_B(st)) return NULL;
  return sgm_msgs_[call][st];
}

/* NULL if setting `v` with a call of type `type` is allowed in `st` (the footnotes of FMI 2.0.4
   sec. 3.2.3), else a message in buf naming the variable, its causality/variability/type and the state */
static inline const char *sgm_set_refused(const sg_var *v, char type, sg_state st, char *buf, size_t n) {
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
  else if (v->causality == 'n') why = "the independent variable is never set (use fmi2SetTime)";
  else if ((unsigned)st >= SG_NSTATES) why = "the instance is in an invalid state";
  else {
    switch (st) {
      case SG_INSTANTIATED:
        if (!(v->causality == 'i' || v->initial == 'e' || v->initial == 'a'))
          why = v->causality == 'l' ? "a continuous state or derivative is computed from the parameters (set the "
                                      "parameter <state>_0; the host sets states with fmi2SetContinuousStates)"
                                    : "only variables with initial=\"exact\" or \"approx\" and inputs can be set "
                                      "before initialisation";
        break;
      case SG_INIT_MODE:
        if (!(v->causality == 'i' || v->initial == 'e'))
          why = "only variables with initial=\"exact\" and inputs can be set in initialization mode";
        break;
      case SGM_EVENT_MODE:
        if (!(v->causality == 'i' || (v->causality == 'p' && v->variability == 't')))
          why = v->variability == 'f' ? "a fixed parameter cannot change after fmi2ExitInitializationMode "
                                        "(set it before, or instantiate again)"
                                      : v->causality == 'l' ? "continuous states are set with fmi2SetContinuousStates"
                                      : "only inputs and tunable parameters can be set in event mode";
        break;
      case SGM_CT_MODE:
        if (!(v->causality == 'i' && v->variability == 'C'))
          why = v->causality == 'l' ? "continuous states are set with fmi2SetContinuousStates"
                                    : "only continuous-time inputs can be set in continuous-time mode (parameters "
                                      "and discrete inputs in event mode)";
        break;
      case SG_TERMINATED:
        why = "the instance is terminated: fmi2Reset or fmi2FreeInstance";
        break;
      case SG_ERROR:
        why = "an earlier call failed with fmi2Error: restore a saved state (fmi2SetFMUstate), fmi2Reset or "
              "fmi2FreeInstance";
        break;
      default:
        why = "the instance had a fatal error: only fmi2FreeInstance is allowed";
        break;
    }
  }
  if (!why) return NULL;
  snprintf(buf, n, "%s: variable '%s' (value reference %u; causality %s, variability %s, type %s) cannot be "
           "set %sin state %s: %s", call, v->name ? v->name : "?", v->vr, sg_causality_name(v->causality),
           sg_variability_name(v->variability), sg_type_name(v->type),
           v->type != type ? (type == 'R' ? "with a Real " : type == 'I' ? "with an Integer " :
                              type == 'B' ? "with a Boolean " : "with a String ") : "",
           sgm_state_name(st), why);
  return buf;
}
#undef SGM_I
#undef SGM_N
#undef SGM_V
#undef SGM_C
#undef SGM_T
#undef SGM_E

/* fmi2_native.c, compiled for ME, asks these */
#define sg_call_refused(call, st) sgm_call_refused((int)(call), (st))
#define sg_set_refused sgm_set_refused
#define sg_state_name sgm_state_name

#endif /* SHIMMY_FMI2_ME_GUARD_H */
