/* me_ode.c -- the Model Exchange component of single-mode ODE models (creep-tyre towed-wheel and tyre,
 * delay-tyre-mol, generic declarations): the host integrates, this evaluates the build's
 * CasADi-generated right-hand side and ports (the functions the co-simulation component sc_ode.c
 * integrates) at the host's (t, x) and the stored inputs.
 *
 *   states:      the mode's states (SC_ME_NX = SC_DEFAULT_NX), start values from the "<x>_0" parameters;
 *   derivatives: rhs(x, u, p), u and p from the defaults, the parameters and the inputs;
 *   outputs:     ports(x, u, p); a Boolean output is discrete: its value is held between events (the
 *                latch below, set at initialisation and at each fmi2NewDiscreteStates);
 *   event indicators: one per Boolean output, +0.5 where the port expression is true, -0.5 where it is
 *                false (SC_ME_NZ of them): the host locates where the output switches and calls event
 *                mode there, where the latch takes the new value.  The continuous equations do not
 *                depend on the latch, so an event changes no state.
 * The block has no pointers; all of it is the FMU state.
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
#define NOA (SC_N_OUTPUTS > 0 ? SC_N_OUTPUTS : 1)
#define NZA (SC_ME_NZ > 0 ? SC_ME_NZ : 1)

#if SC_ME_NX != SC_DEFAULT_NX
#error "me_ode.c: the ME state vector is the default mode's"
#endif

typedef struct {
  double t;
  double x[NXA];
  double u[NUA], p[NPA]; /* defaults and parameters (inputs are applied on top at each evaluation) */
  double in[NIA];        /* the inputs */
  double latch[NZA];     /* the Boolean outputs' values held since the last event (0 / 1) */
} me_ode_t;

void sc_get_info(sc_info *info) {
  info->n_params = SC_N_PARAMS;
  info->n_inputs = SC_N_INPUTS;
  info->n_outputs = SC_N_OUTPUTS;
}

size_t sc_instance_size(const double *params) {
  (void)params;
  return sizeof(me_ode_t);
}

static void up(const me_ode_t *o, double *u, double *p) {
  int i;
  memcpy(u, o->u, sizeof o->u);
  memcpy(p, o->p, sizeof o->p);
  for (i = 0; i < SC_N_INPUTS; i++) {
    if (SC_INPUT_KIND[i] == 'u') u[SC_INPUT_INDEX[i]] = o->in[i];
    else p[SC_INPUT_INDEX[i]] = o->in[i];
  }
}

static int rhs(const me_ode_t *o, double *dx) {
  double u[NUA], p[NPA];
  const double *arg[3];
  double *res[1];
  long long iw[SC_DEFAULT_RHS_SZ_IW + 1];
  double w[SC_DEFAULT_RHS_SZ_W + 1];
  int i;
  up(o, u, p);
  arg[0] = o->x;
  arg[1] = u;
  arg[2] = p;
  res[0] = dx;
  if (SC_DEFAULT_RHS(arg, res, iw, w, 0)) return 1;
  for (i = 0; i < NX; i++)
    if (!isfinite(dx[i])) return 1;
  return 0;
}

/* the port expressions at the current (x, inputs), Boolean ones as computed (not latched) */
static int ports(const me_ode_t *o, double *out) {
#if SC_HAS_DEFAULT_PORTS
  double u[NUA], p[NPA];
  const double *arg[3];
  double *res[1];
  long long iw[SC_DEFAULT_PORTS_SZ_IW + 1];
  double w[SC_DEFAULT_PORTS_SZ_W + 1];
  up(o, u, p);
  arg[0] = o->x;
  arg[1] = u;
  arg[2] = p;
  res[0] = out;
  return SC_DEFAULT_PORTS(arg, res, iw, w, 0) != 0;
#else
  int i;
  (void)o;
  for (i = 0; i < SC_N_OUTPUTS; i++) out[i] = 0.0;
  return 0;
#endif
}

/* the Boolean outputs as the ports compute them now */
static void booleans(const me_ode_t *o, double *b) {
  double out[NOA];
  int i, k = 0;
  int bad = ports(o, out);
  for (i = 0; i < SC_N_OUTPUTS && k < SC_ME_NZ; i++)
    if (SC_OUTPUT_TYPE[i] == 'B') b[k++] = bad ? NAN : (out[i] > 0.5 ? 1.0 : 0.0);
}

int sc_configure(void *inst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  me_ode_t *o = (me_ode_t *)inst;
  double dx[NXA];
  int i;
  memset(o, 0, sizeof *o);
  for (i = 0; i < SC_NP; i++) o->p[i] = SC_P_DEFAULT[i];
  for (i = 0; i < SC_NU; i++) o->u[i] = SC_U_DEFAULT[i];
  for (i = 0; i < SC_N_PARAMS; i++) {
    if (SC_PARAM_ROLE[i] == 'p') o->p[SC_PARAM_INDEX[i]] = params[i];
    else if (SC_PARAM_ROLE[i] == 'x') o->x[SC_PARAM_INDEX[i]] = params[i];
  }
  for (i = 0; i < SC_N_INPUTS; i++) o->in[i] = inputs[i];
  o->t = t0;
  if (rhs(o, dx)) {
    snprintf(msg, msglen, "non-finite derivative at t=%g (the initial state); check parameters and initial state", t0);
    return 1;
  }
  booleans(o, o->latch);
  for (i = 0; i < SC_ME_NZ; i++)
    if (!isfinite(o->latch[i])) {
      snprintf(msg, msglen, "the outputs cannot be evaluated at the initial state");
      return 1;
    }
  return 0;
}

void sc_set_stop_time(void *inst, double t_stop) {
  (void)inst;
  (void)t_stop;
}

void sc_set_inputs(void *inst, const double *inputs) {
  me_ode_t *o = (me_ode_t *)inst;
  int i;
  for (i = 0; i < SC_N_INPUTS; i++) o->in[i] = inputs[i];
}

int sc_do_step(void *inst, double t, double h, long max_internal_steps, char *msg, size_t msglen) {
  (void)inst; (void)t; (void)h; (void)max_internal_steps;
  snprintf(msg, msglen, "a Model Exchange FMU has no fmi2DoStep");
  return 1;
}

void sc_outputs(const void *inst, double *out) {
  const me_ode_t *o = (const me_ode_t *)inst;
  int i, k = 0;
  if (ports(o, out)) {
    for (i = 0; i < SC_N_OUTPUTS; i++) out[i] = NAN; /* refused by the fmi2 layer's finite check */
    return;
  }
  for (i = 0; i < SC_N_OUTPUTS && k < SC_ME_NZ; i++)
    if (SC_OUTPUT_TYPE[i] == 'B') out[i] = o->latch[k++];
}

int sc_validate(const void *inst, const double *params, char *msg, size_t msglen) {
  const me_ode_t *o = (const me_ode_t *)inst;
  const double *d = (const double *)inst;
  size_t i, n = sizeof *o / sizeof(double);
  (void)params;
  for (i = 0; i < n; i++)
    if (!isfinite(d[i])) {
      snprintf(msg, msglen, "number %u of the model state is not finite", (unsigned)i);
      return 1;
    }
  for (i = 0; (int)i < SC_ME_NZ; i++)
    if (o->latch[i] != 0.0 && o->latch[i] != 1.0) {
      snprintf(msg, msglen, "a held Boolean output is neither 0 nor 1");
      return 1;
    }
  return 0;
}

/* ---- Model Exchange ---------------------------------------------------------------------------- */
void sc_me_set_time(void *inst, double t) { ((me_ode_t *)inst)->t = t; }

void sc_me_set_x(void *inst, const double *x) { memcpy(((me_ode_t *)inst)->x, x, NX * sizeof(double)); }

void sc_me_get_x(const void *inst, double *x) { memcpy(x, ((const me_ode_t *)inst)->x, NX * sizeof(double)); }

int sc_me_derivatives(const void *inst, double *dx) { return rhs((const me_ode_t *)inst, dx); }

int sc_me_indicators(const void *inst, double *z) {
  double b[NZA];
  int i;
  booleans((const me_ode_t *)inst, b);
  for (i = 0; i < SC_ME_NZ; i++) {
    if (!isfinite(b[i])) return 1;
    z[i] = b[i] - 0.5;
  }
  return 0;
}

int sc_me_event_update(void *inst, int *x_changed, char *note, size_t notelen, char *msg, size_t msglen) {
  me_ode_t *o = (me_ode_t *)inst;
  double b[NZA];
  int i, k = 0;
  size_t l;
  *x_changed = 0;
  booleans(o, b);
  for (i = 0; i < SC_ME_NZ; i++)
    if (!isfinite(b[i])) {
      snprintf(msg, msglen, "the outputs cannot be evaluated at t=%g", o->t);
      return 1;
    }
  for (i = 0; i < SC_N_OUTPUTS && k < SC_ME_NZ; i++) {
    if (SC_OUTPUT_TYPE[i] != 'B') continue;
    if (b[k] != o->latch[k]) {
      l = strlen(note);
      if (l + 1 < notelen)
        snprintf(note + l, notelen - l, "%st=%.12g: output '%s' -> %s", l ? "\n" : "", o->t, SC_OUTPUT_NAME[i],
                 b[k] > 0.5 ? "true" : "false");
      o->latch[k] = b[k];
    }
    k++;
  }
  return 0;
}

int sc_me_next_event(const void *inst, double *t_next) {
  (void)inst;
  (void)t_next;
  return 0; /* no time events */
}
