/* sc_delay_tyre.c -- native component of the delay-tyre *tyre* FMU (engine "delay-tyre").
 *
 * Port of shimmy_fmu/runtime/fmu_delay.py DelayTyreEngine on the C contact memory
 * (contact_memory_c.h): a wheel carrier in general planar motion; over a communication step the pose
 * moves with the given (constant) velocities and the memory is committed at sub-steps that roll at most
 * one point spacing.  No CasADi function is needed (the memory is the whole model).
 *
 * sc_model.h macros used: SC_N_PARAMS, SC_N_INPUTS, SC_N_OUTPUTS, SC_PAR_a, SC_PAR_c, SC_PAR_n_points,
 * SC_IN_vx, SC_IN_y, SC_IN_vy, SC_IN_yaw, SC_IN_yaw_rate, SC_OUT_Fy, SC_OUT_Mz, SC_OUT_q_trailing.
 *
 * Inputs: sc_set_inputs stores them; every sc_do_step takes the stored values (the engine's advance:
 * an input pose (y, yaw) that differs from the extrapolated one is committed first), so the result is
 * a function of the input values, not of when they were set (issue 18).
 */
#include "component.h"
#include "sc_model.h"
#include "contact_memory_c.h"
#include "tyre_kind_c.h"

typedef struct dty_inst {
  double t;
  double a, c;
  double u[5];     /* inputs the engine took: vx, y, vy, yaw, yaw_rate */
  double u_in[5];  /* inputs stored by sc_set_inputs */
  long in_new;
  double pose[3];  /* X, Y, yaw at t (the committed pose) */
  long n_warned;
  double pad_;
  cm_mem mem;      /* followed by its arrays */
} dty_inst;

size_t sc_instance_size(const double *params) {
  return offsetof(dty_inst, mem) + cm_bytes(cm_capacity_for(tk_n_of(params)));
}

void sc_get_info(sc_info *info) {
  info->n_params = SC_N_PARAMS;
  info->n_inputs = SC_N_INPUTS;
  info->n_outputs = SC_N_OUTPUTS;
}

void sc_set_stop_time(void *inst, double t_stop) {
  (void)inst;
  (void)t_stop;
}

static void dty_outputs(dty_inst *d, double *out);

int sc_configure(void *vinst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  dty_inst *d = (dty_inst *)vinst;
  double a = params[SC_PAR_a], c = params[SC_PAR_c], n = params[SC_PAR_n_points];
  msg[0] = '\0';
  if (!(isfinite(c))) {
    snprintf(msg, msglen, "parameter 'c' = %g is not finite; give a finite tread stiffness", c);
    return 1;
  }
  if (tk_configure(params, inputs, d->u, d->u_in, msg, msglen)) return 1;
  if (cm_init(&d->mem, a, n, msg, msglen)) return 1;
  d->a = a;
  d->c = c;
  d->in_new = 0;
  d->t = t0;
  /* history: the wheel came straight along its heading (undeformed tyre, q = 0) */
  if (cm_reset_straight(&d->mem, 0.0, d->u[1], d->u[3], NAN, msg, msglen)) return 1;
  d->pose[0] = 0.0;
  d->pose[1] = d->u[1];
  d->pose[2] = d->u[3];
  d->n_warned = 0;
  {
    double out[SC_N_OUTPUTS];
    long kh = d->mem.khint;
    dty_outputs(d, out);
    d->mem.khint = kh;
    if (sc_outputs_finite(out, SC_N_OUTPUTS, msg, msglen)) return 1;
  }
  return 0;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const dty_inst *d = (const dty_inst *)vinst;
  int i, ok = isfinite(d->t) && isfinite(d->pose[0]) && isfinite(d->pose[1]) && isfinite(d->pose[2]) &&
              (d->in_new == 0 || d->in_new == 1) && d->a == params[SC_PAR_a] && d->c == params[SC_PAR_c];
  for (i = 0; i < 5; i++) ok = ok && isfinite(d->u[i]) && isfinite(d->u_in[i]);
  if (!ok) {
    snprintf(msg, msglen, "delay tyre state: time, pose or inputs not finite, or a, c not those of the parameters");
    return 1;
  }
  return cm_validate(&d->mem, params[SC_PAR_a], params[SC_PAR_n_points], msg, msglen);
}

void sc_set_inputs(void *vinst, const double *inputs) {
  dty_inst *d = (dty_inst *)vinst;
  tk_read_inputs(inputs, d->u_in);
  d->in_new = 1;
}

/* the outputs at the pose (pose X, input y, input yaw); the memory's search hint (khint) is updated as
   by the Python engine's outputs() -- it selects between two roundings of the same integrals, so the
   native and pythonfmu FMUs stay bit for bit equal under the same call sequence */
static void dty_outputs(dty_inst *d, double *out) {
  double X = d->pose[0], y = d->u_in[1], yaw = d->u_in[3], F, M;
  cm_integrals(&d->mem, X, y, yaw, &F, &M);
  out[SC_OUT_Fy] = d->c * F;
  out[SC_OUT_Mz] = d->c * M;
  out[SC_OUT_q_trailing] = cm_trailing_deflection(&d->mem, X, y, yaw);
}

void sc_outputs(const void *vinst, double *out) { dty_outputs((dty_inst *)vinst, out); }

int sc_do_step(void *vinst, double t, double hstep, long max_internal_steps, char *msg, size_t msglen) {
  dty_inst *d = (dty_inst *)vinst;
  cm_mem *mem = &d->mem;
  double t_end = t + hstep, h, vx, vy, r, X0, Y0, th0, nd, out[SC_N_OUTPUTS];
  long n, i, k, n_thin0 = mem->n_thinned;
  msg[0] = '\0';
  /* DelayTyreEngine.advance: every step starts from the input pose (y, yaw) */
  if (tk_take_inputs(d->u, d->u_in, d->pose)) {
    if (cm_commit(mem, d->pose[0], d->u[1], d->u[3], msg, msglen) < 0) return 1;
    d->pose[1] = d->u[1];
    d->pose[2] = d->u[3];
  }
  d->in_new = 0;
  h = t_end - d->t;
  vx = d->u[0];
  vy = d->u[2];
  r = d->u[4];
  X0 = d->pose[0];
  Y0 = d->pose[1];
  th0 = d->pose[2];
  /* rolled distance of the leading edge is at most (|v| + a|r|) h; sub-steps roll <= ds */
  nd = ceil((hypot(vx, vy) + mem->a * fabs(r)) * h / mem->ds);
  if (!(nd <= (double)max_internal_steps)) {
    snprintf(msg, msglen, "delay tyre: the step h = %g s at speed %g m/s and yaw rate %g rad/s rolls %g point "
             "spacings (ds = %g m), more than the %ld sub-steps allowed per step; reduce the step or the inputs, or "
             "lower n_points", h, hypot(vx, vy), r, nd, mem->ds, max_internal_steps);
    return 1;
  }
  n = nd > 1 ? (long)nd : 1;
  for (i = 1; i <= n; i++) {
    double s = h * (double)i / (double)n;
    if (cm_commit(mem, X0 + vx * s, Y0 + vy * s, th0 + r * s, msg, msglen) < 0) return 1;
  }
  d->pose[0] = X0 + vx * h;
  d->pose[1] = Y0 + vy * h;
  d->pose[2] = th0 + r * h;
  d->t = t_end;
  k = mem->khint; /* the check must not move the search hint (the Python engine computes no outputs here) */
  dty_outputs(d, out);
  mem->khint = k;
  for (k = 0; k < SC_N_OUTPUTS; k++)
    if (!isfinite(out[k])) {
      snprintf(msg, msglen, "delay tyre: non-finite output %ld (%g) at t = %.17g; the pose or the parameters are "
               "outside what double precision can hold", k, out[k], t_end);
      return 1;
    }
  tk_report_thinning(mem, n_thin0, t_end, msg, msglen);
  return 0;
}
