/* sc_ode.c -- the native component of single-mode ODE models without events or speed jumps
 * (creep-tyre towed-wheel and tyre, generic declarations): the C port of the pythonfmu runtime's
 * CStepEngine (shimmy_fmu/runtime/fmu_cstep.py), calling the same compiled Dormand-Prince 5(4)
 * (shimmy_fmu/runtime/dopri_c.py, compiled into this FMU from the same source) on the same
 * CasADi-generated right-hand side, in the same order, so the numbers are the pythonfmu FMU's:
 *
 *   configure:  p = defaults, then the FMU parameters and the inputs that drive parameters; u from the
 *               inputs; x0 from the "<x>_0" parameters; shimmy_start(.., h0 = 0: Hairer's step)
 *   a step:     if the stored inputs differ from the integration's (u bytes, or a driven parameter),
 *               restart at the communication point with the step size reached (h0 = S[S_H]);
 *               then shimmy_advance(t_end = t + h, steps limited by the stop time if beyond t_end)
 *   outputs:    the ports function at (x, stored u, p with the stored inputs) -- direct feedthrough.
 *
 * The block (ode_t) has no pointers; all of it is the FMU state.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "component.h"
#include "sc_model.h"

#define NX SC_DEFAULT_NX
#define NXA (NX > 0 ? NX : 1)
#define NUA (SC_NU > 0 ? SC_NU : 1)
#define NPA (SC_NP > 0 ? SC_NP : 1)
#define NIA (SC_N_INPUTS > 0 ? SC_N_INPUTS : 1)
#define S_SIZE (8 + 10 * NX)
#define S_H 1

/* the compiled integrator (dopri_c.C_TEMPLATE, same translation unit set) */
int shimmy_start(const double *u, const double *p, double *S, double t, const double *x0, double rtol, double atol,
                 double h0);
int shimmy_advance(const double *u, const double *p, double *S, double t_end, double t_limit, double *x_out,
                   int max_steps);
int shimmy_state_size(void);

typedef struct {
  double t, t_stop, rtol, atol;
  double x[NXA];         /* the state at t */
  double u[NUA], p[NPA]; /* the integration's inputs and parameters */
  double in[NIA];        /* the inputs last stored by sc_set_inputs */
  double S[S_SIZE];      /* the integrator's whole state */
} ode_t;

void sc_get_info(sc_info *info) {
  info->n_params = SC_N_PARAMS;
  info->n_inputs = SC_N_INPUTS;
  info->n_outputs = SC_N_OUTPUTS;
}

size_t sc_instance_size(const double *params) {
  (void)params;
  return sizeof(ode_t);
}

/* u and p as the stored inputs make them (p starts from the integration's own) */
static void inputs_to(const ode_t *o, const double *in, double *u, double *p) {
  int i;
  memcpy(u, o->u, sizeof o->u);
  memcpy(p, o->p, sizeof o->p);
  for (i = 0; i < SC_N_INPUTS; i++) {
    if (SC_INPUT_KIND[i] == 'u') u[SC_INPUT_INDEX[i]] = in[i];
    else p[SC_INPUT_INDEX[i]] = in[i];
  }
}

int sc_configure(void *inst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  ode_t *o = (ode_t *)inst;
  int i;
  double x0[NXA];
  memset(o, 0, sizeof *o);
  for (i = 0; i < SC_NP; i++) o->p[i] = SC_P_DEFAULT[i];
  for (i = 0; i < SC_NU; i++) o->u[i] = SC_U_DEFAULT[i];
  for (i = 0; i < NX; i++) x0[i] = 0.0;
  o->rtol = SC_RTOL;
  o->atol = SC_ATOL;
  for (i = 0; i < SC_N_PARAMS; i++) {
    if (SC_PARAM_ROLE[i] == 'p') o->p[SC_PARAM_INDEX[i]] = params[i];
    else if (SC_PARAM_ROLE[i] == 'x') x0[SC_PARAM_INDEX[i]] = params[i];
  }
#ifdef SC_PAR_rtol
  o->rtol = params[SC_PAR_rtol];
#endif
#ifdef SC_PAR_atol
  o->atol = params[SC_PAR_atol];
#endif
  for (i = 0; i < SC_N_INPUTS; i++) o->in[i] = inputs[i];
  inputs_to(o, inputs, o->u, o->p);
  o->t = t0;
  o->t_stop = INFINITY;
  memcpy(o->x, x0, sizeof x0);
  if (shimmy_state_size() != S_SIZE) {
    snprintf(msg, msglen, "internal: the integrator was compiled for another state size");
    return 1;
  }
  if (shimmy_start(o->u, o->p, o->S, o->t, o->x, o->rtol, o->atol, 0.0)) {
    snprintf(msg, msglen, "non-finite derivative at t=%g (the initial state); check parameters and initial state",
             o->t);
    return 1;
  }
  return 0;
}

void sc_set_stop_time(void *inst, double t_stop) { ((ode_t *)inst)->t_stop = t_stop; }

void sc_set_inputs(void *inst, const double *inputs) {
  ode_t *o = (ode_t *)inst;
  int i;
  for (i = 0; i < SC_N_INPUTS; i++) o->in[i] = inputs[i];
}

static const char *ERRORS[] = {"", "non-finite derivative at the start state",
                               "step size underflow (singular or extremely stiff equations)",
                               "too many steps", "non-finite state"};

int sc_do_step(void *inst, double t, double h, long max_internal_steps, char *msg, size_t msglen) {
  ode_t *o = (ode_t *)inst;
  double u[NUA], p[NPA], t_end = t + h, limit;
  int rc, i, changed = 0;
  inputs_to(o, o->in, u, p);
  if (memcmp(u, o->u, sizeof u)) changed = 1;
  for (i = 0; i < SC_N_INPUTS; i++)
    if (SC_INPUT_KIND[i] == 'p' && p[SC_INPUT_INDEX[i]] != o->p[SC_INPUT_INDEX[i]]) changed = 1;
  if (changed) {
    /* restart where the inputs changed, with the step size the error control had reached */
    memcpy(o->u, u, sizeof u);
    memcpy(o->p, p, sizeof p);
    if (shimmy_start(o->u, o->p, o->S, o->t, o->x, o->rtol, o->atol, o->S[S_H])) {
      snprintf(msg, msglen, "non-finite derivative at t=%g (state at the new inputs); check the inputs", o->t);
      return 1;
    }
  }
  limit = o->t_stop > t_end ? o->t_stop : t_end;
  rc = shimmy_advance(o->u, o->p, o->S, t_end, limit, o->x,
                      max_internal_steps > 2000000000L ? 2000000000 : (int)max_internal_steps);
  if (rc) {
    snprintf(msg, msglen, "compiled stepper failed between t=%g and %g: %s%s; check the model/state or loosen "
             "rtol/atol", o->t, t_end, (rc >= 1 && rc <= 4) ? ERRORS[rc] : "unknown error",
             rc == 3 ? " (the cap on internal steps per communication step)" : "");
    return 1;
  }
  o->t = t_end;
  for (i = 0; i < NX; i++)
    if (!isfinite(o->x[i])) {
      snprintf(msg, msglen, "non-finite state at t=%g", t_end);
      return 1;
    }
  return 0;
}

void sc_outputs(const void *inst, double *out) {
  const ode_t *o = (const ode_t *)inst;
#if SC_HAS_DEFAULT_PORTS
  double u[NUA], p[NPA];
  const double *arg[3];
  double *res[1];
  long long iw[SC_DEFAULT_PORTS_SZ_IW + 1];
  double w[SC_DEFAULT_PORTS_SZ_W + 1];
  int i;
  inputs_to(o, o->in, u, p);
  arg[0] = o->x;
  arg[1] = u;
  arg[2] = p;
  res[0] = out;
  if (SC_DEFAULT_PORTS(arg, res, iw, w, 0))
    for (i = 0; i < SC_N_OUTPUTS; i++) out[i] = NAN; /* refused by the fmi2 layer's finite check */
#else
  (void)o;
  (void)out;
#endif
}

int sc_validate(const void *inst, const double *params, char *msg, size_t msglen) {
  const ode_t *o = (const ode_t *)inst;
  const double *d = (const double *)inst;
  size_t i, n = sizeof *o / sizeof(double);
  (void)params;
  for (i = 0; i < n; i++)
    if (!isfinite(d[i]) && !(d + i == &o->t_stop && d[i] == INFINITY)) {
      snprintf(msg, msglen, "number %u of the integrator state is not finite", (unsigned)i);
      return 1;
    }
  if (!(o->rtol > 0 && o->atol > 0 && o->S[S_H] > 0)) {
    snprintf(msg, msglen, "tolerances and step size must be > 0");
    return 1;
  }
  return 0;
}
