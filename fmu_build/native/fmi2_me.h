/* fmi2_me.h -- the FMI 2.0 Model Exchange functions of a native FMU: a thin layer over fmi2_native.c.
 *
 * Included at the end of fmi2_native.c when it is compiled with SHIMMY_FMI2_ME (the ME build of
 * native_build.build_native_fmu(..., interface="me")), so it uses that file's instance, logging,
 * checks and FMU-state code as they are: everything but these functions is the co-simulation FMU's.
 * Like that file it is model-independent: the ME numbers (SC_ME_NX, SC_ME_NZ, ...) are sc_layer.h's
 * extern objects, and its arrays the instance's (fmi2_native.c alloc_arrays).
 * The state machine is fmi2_me_guard.h's (FMI 2.0.4 sec. 3.2.3).  The model is the component's
 * ME part (component.h, "Model Exchange"): the host owns time and the continuous states
 * (fmi2SetTime, fmi2SetContinuousStates), the component evaluates derivatives, event indicators and
 * outputs at them, and changes its discrete mode (and, at a switch, the states) in
 * fmi2NewDiscreteStates.
 *
 * Rules kept from the co-simulation layer: a call not allowed in the current state, a NULL array, a
 * wrong array length or a non-finite value is fmi2Error with a logged message, and changes nothing
 * but the FMI state (-> Error); a derivative, event indicator or output that would not be finite is
 * never returned with fmi2OK: fmi2GetDerivatives / fmi2GetEventIndicators answer fmi2Discard (FMI 2.0
 * sec. 2.1.3: "the function cannot be evaluated here": the host reduces its step) with a message;
 * an event update that fails restores the instance block as it was before the call.
 */

/* the component block to evaluate the ME functions on: the instance's after initialisation (with the
   inputs set since last time), else (InitializationMode) a provisional block configured from the
   current start values into *tmp (NULL and a message when they are not admissible) */
static void *me_block(inst_t *c, void **tmp, char *why, size_t n) {
  size_t sz;
  int i;
  *tmp = NULL;
  why[0] = 0;
  gather(c);
  for (i = 0; i < SC_N_INPUTS; i++) /* an input that drives a bounded parameter (the towing speed v > 0) */
    if (SC_INPUT_KIND[i] == 'p' &&
        !in_bounds(c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i], SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i])) {
      bounds_text(why, n, "input", SC_INPUT_NAME[i], c->inputs[i], SC_INPUT_LO[i], SC_INPUT_HI[i],
                  SC_INPUT_LO_INCL[i], SC_INPUT_HI_INCL[i]);
      return NULL;
    }
  if (c->s.configured) {
    if (c->inputs_dirty) sc_set_inputs(c->block, c->inputs);
    c->inputs_dirty = 0;
    return c->block;
  }
  for (i = 0; i < SC_N_PARAMS; i++)
    if (!in_bounds(c->params[i], SC_PARAM_LO[i], SC_PARAM_HI[i], SC_PARAM_LO_INCL[i], SC_PARAM_HI_INCL[i])) {
      bounds_text(why, n, "parameter", SC_PARAM_NAME[i], c->params[i], SC_PARAM_LO[i], SC_PARAM_HI[i],
                  SC_PARAM_LO_INCL[i], SC_PARAM_HI_INCL[i]);
      return NULL;
    }
  sz = sc_instance_size(c->params);
  *tmp = calloc(1, sz ? sz : 1);
  if (!*tmp) {
    snprintf(why, n, "out of memory");
    return NULL;
  }
  if (sc_configure(*tmp, c->params, c->inputs, c->s.t0, why, n)) {
    free(*tmp);
    *tmp = NULL;
    return NULL;
  }
  sc_set_stop_time(*tmp, c->s.has_stop ? c->s.t_stop : INFINITY); /* as fmi2ExitInitializationMode does */
  sc_set_inputs(*tmp, c->inputs);
  return *tmp;
}

/* the array length `n` (named `what`) must be the modelDescription's numberOf`label` */
static int me_check_n(inst_t *c, const void *arr, size_t n, size_t want, const char *fname, const char *what,
                      const char *label) {
  if (n != want) {
    ERR(c, "%s: %s = %u, but this FMU has %u (numberOf%s in the modelDescription); nothing changed", fname, what,
        (unsigned)n, (unsigned)want, label);
    return 1;
  }
  if (n && !arr) {
    ERR(c, "%s: NULL array for %u values", fname, (unsigned)n);
    return 1;
  }
  return 0;
}

static const char *me_state_name(int i) { return (i >= 0 && i < SC_ME_NX) ? SC_ME_STATE_NAME[i] : "?"; }

/* the values of the local variables state.<x> and der(state.<x>) for fmi2GetReal */
static int me_refresh_locals(inst_t *c, const char *fname) {
  void *tmp, *blk;
  char why[MSG_LEN], b1[32], b2[32];
  int i;
  blk = me_block(c, &tmp, why, sizeof why);
  if (!blk) {
    ERR(c, "%s: the states cannot be computed: %s", fname, why);
    return 1;
  }
  sc_me_get_x(blk, c->me_locals);
  if (sc_me_derivatives(blk, c->me_locals + SC_ME_NX)) {
    for (i = 0; i < SC_ME_NX; i++) c->me_locals[SC_ME_NX + i] = NAN;
  }
  /* FMI 3.0: the event indicators are variables too (ModelStructure/EventIndicator) */
  if (SC_ME_NZV > 0 && sc_me_indicators(blk, c->me_locals + 2 * SC_ME_NX)) {
    for (i = 0; i < SC_ME_NZV; i++) c->me_locals[2 * SC_ME_NX + i] = NAN;
  }
  free(tmp);
  for (i = 0; i < 2 * SC_ME_NX + SC_ME_NZV; i++)
    if (!isfinite(c->me_locals[i])) {
      if (i >= 2 * SC_ME_NX)
        ERR(c, "%s: event indicator %d is %s at t=%s (not a finite number)", fname, i - 2 * SC_ME_NX,
            num(c->me_locals[i], b1), num(c->s.t, b2));
      else
        ERR(c, "%s: %s of state '%s' is %s at t=%s (not a finite number)", fname, i < SC_ME_NX ? "the value" :
            "the derivative", me_state_name(i % SC_ME_NX), num(c->me_locals[i], b1), num(c->s.t, b2));
      return 1;
    }
  return 0;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_enterEventMode)) return fmi2Error;
  c->s.st = SGM_EVENT_MODE;
  return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
  inst_t *c = as_inst(comp);
  char m[MSG_LEN], note[MSG_LEN], b1[32];
  double *dx, *out;
  void *tmp;
  int changed = 0, i;
  if (!c) return fmi2Error;
  dx = c->me_dx;
  out = c->tmp_out;
  if (refused(c, (sg_call)SGM_CALL_newDiscreteStates)) return fmi2Error;
  if (!info) return ERR(c, "fmi2NewDiscreteStates: fmi2EventInfo is NULL");
  if (!me_block(c, &tmp, m, sizeof m)) /* configured in EventMode: syncs the inputs */
    return ERR(c, "fmi2NewDiscreteStates at t=%s: %s; nothing changed", num(c->s.t, b1), m);
  memcpy(c->scratch, c->block, c->block_size);
  m[0] = note[0] = 0;
  if (sc_me_event_update(c->block, &changed, note, sizeof note, m, sizeof m)) {
    memcpy(c->block, c->scratch, c->block_size);
    return ERR(c, "fmi2NewDiscreteStates at t=%s failed: %s; nothing changed", num(c->s.t, b1),
               m[0] ? m : "(no reason given)");
  }
  if (sc_me_derivatives(c->block, dx)) dx[0] = NAN;
  sc_outputs(c->block, out);
  for (i = 0; i < SC_ME_NX; i++)
    if (!isfinite(dx[i])) {
      memcpy(c->block, c->scratch, c->block_size);
      return ERR(c, "fmi2NewDiscreteStates at t=%s: after the event the derivative of state '%s' would not be "
                 "finite; nothing changed", num(c->s.t, b1), me_state_name(i));
    }
  if (!outputs_finite(c, out, "fmi2NewDiscreteStates")) {
    memcpy(c->block, c->scratch, c->block_size);
    return fail(c);
  }
  c->out_dirty = 1;
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
  {
    double t_next = 0.0;
    int has = sc_me_next_event(c->block, &t_next) && isfinite(t_next);
    info->nextEventTimeDefined = has ? fmi2True : fmi2False;
    info->nextEventTime = has ? t_next : 0.0;
  }
  if (note[0]) log_msg(c, fmi2OK, CAT_EVENTS, "%s", note);
  return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_enterContinuousTimeMode)) return fmi2Error;
  c->s.st = SGM_CT_MODE;
  return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
  inst_t *c = as_inst(comp);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_completedIntegratorStep)) return fmi2Error;
  if (!enterEventMode || !terminateSimulation)
    return ERR(c, "fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL");
  *enterEventMode = fmi2False; /* no step events: every switch is a state event of an indicator */
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
  inst_t *c = as_inst(comp);
  char b[32];
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_setTime)) return fmi2Error;
  if (!isfinite(time)) return ERR(c, "fmi2SetTime: time = %s is not a finite number; nothing changed", num(time, b));
  c->s.t = time;
  sc_me_set_time(c->block, time);
  c->out_dirty = 1;
  return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
  inst_t *c = as_inst(comp);
  char b[32];
  size_t i;
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_setContinuousStates)) return fmi2Error;
  if (me_check_n(c, x, nx, SC_ME_NX, "fmi2SetContinuousStates", "nx", "ContinuousStates")) return fmi2Error;
  for (i = 0; i < nx; i++)
    if (!isfinite(x[i]))
      return ERR(c, "fmi2SetContinuousStates: state '%s' = %s is not a finite number; no value of this call was "
                 "taken", me_state_name((int)i), num(x[i], b));
  sc_me_set_x(c->block, x);
  c->out_dirty = 1;
  return fmi2OK;
}

/* fmi2GetDerivatives / fmi2GetEventIndicators / fmi2GetContinuousStates */
static fmi2Status me_get(inst_t *c, int call, fmi2Real out[], size_t n, size_t want, const char *fname,
                         const char *what) {
  void *tmp, *blk;
  char why[MSG_LEN], b1[32], b2[32];
  double *buf = c->me_buf;
  size_t i;
  int rc = 0;
  if (refused(c, (sg_call)call)) return fmi2Error;
  if (me_check_n(c, out, n, want, fname, what, call == SGM_CALL_getEventIndicators ? "EventIndicators" : "ContinuousStates")) return fmi2Error;
  if (n == 0) return fmi2OK;
  blk = me_block(c, &tmp, why, sizeof why);
  if (!blk) return ERR(c, "%s: the model cannot be evaluated: %s", fname, why);
  if (call == SGM_CALL_getDerivatives) rc = sc_me_derivatives(blk, buf);
  else if (call == SGM_CALL_getEventIndicators) rc = sc_me_indicators(blk, buf);
  else sc_me_get_x(blk, buf);
  free(tmp);
  for (i = 0; i < n; i++)
    if (rc || !isfinite(buf[i])) {
      log_msg(c, fmi2Discard, CAT_DISCARD, "%s at t=%s: %s %u%s%s%s is %s (not a finite number): the model cannot be "
              "evaluated at this state (fmi2Discard: reduce the step)", fname, num(c->s.t, b1),
              call == SGM_CALL_getEventIndicators ? "event indicator" : "entry", (unsigned)i,
              call == SGM_CALL_getEventIndicators ? "" : " (state '", call == SGM_CALL_getEventIndicators ? "" :
              me_state_name((int)i), call == SGM_CALL_getEventIndicators ? "" : "')", num(rc ? NAN : buf[i], b2));
      return fmi2Discard;
    }
  memcpy(out, buf, n * sizeof(double));
  return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return me_get(c, SGM_CALL_getDerivatives, derivatives, nx, SC_ME_NX, "fmi2GetDerivatives", "nx");
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return me_get(c, SGM_CALL_getEventIndicators, eventIndicators, ni, SC_ME_NZ, "fmi2GetEventIndicators", "ni");
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
  inst_t *c = as_inst(comp);
  if (!c) return fmi2Error;
  return me_get(c, SGM_CALL_getContinuousStates, x, nx, SC_ME_NX, "fmi2GetContinuousStates", "nx");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx) {
  inst_t *c = as_inst(comp);
  size_t i;
  if (!c) return fmi2Error;
  if (refused(c, (sg_call)SGM_CALL_getNominalsOfContinuousStates)) return fmi2Error;
  if (me_check_n(c, x_nominal, nx, SC_ME_NX, "fmi2GetNominalsOfContinuousStates", "nx", "ContinuousStates")) return fmi2Error;
  for (i = 0; i < nx; i++) x_nominal[i] = SC_ME_NOMINAL[i];
  return fmi2OK;
}
