/* sc_string_tyre.c -- native component of the string-tyre *tyre* FMU (engine "string-tyre").
 *
 * Port of shimmy_fmu/runtime/fmu_string_tyre.py StringTyreEngine (read its docstring; the derivation is
 * fmu_build/ports.py _string_tyre): the delay tyre's tyre component (sc_delay_tyre.c) with the string's
 * leading-edge deflection q1.  The C contact memory (contact_memory_c.h) is committed at the shifted pose
 * (C + q1 e_y, yaw), whose leading edge is the string's leading contact point; q1 takes one classical RK4
 * step per sub-step on the build's generated function sticking_rhs (the declaration's (9') under the creep
 * tyre's substitution, the function the pythonfmu FMU calls through ctypes).  The same operations in the
 * same order as the Python engine, scalar only, so the two runtimes agree bit for bit under the same call
 * sequence (tested).
 *
 * sc_model.h macros used: SC_N_PARAMS, SC_N_INPUTS, SC_N_OUTPUTS, SC_PAR_n_points, SC_IN_vx, SC_IN_y,
 * SC_IN_vy, SC_IN_yaw, SC_IN_yaw_rate, SC_OUT_Fy, SC_OUT_Mz, SC_OUT_q_trailing, SC_OUT_q1; SC_NP,
 * SC_P_DEFAULT, SC_P_a, SC_P_sigma, SC_P_c; SC_NU, SC_U_vx, SC_U_vy, SC_U_yaw, SC_U_yaw_rate;
 * SC_PARAM_ROLE, SC_PARAM_INDEX; SC_FN_sticking_rhs.
 */
#include "component.h"
#include "sc_model.h"
#include "contact_memory_c.h"
#include "tyre_kind_c.h"

#ifndef SC_FN_sticking_rhs_SZ_ARG
#define SC_FN_sticking_rhs_SZ_ARG SC_FN_sticking_rhs_N_IN
#endif
#ifndef SC_FN_sticking_rhs_SZ_RES
#define SC_FN_sticking_rhs_SZ_RES 1
#endif

typedef struct sty_inst {
  double t;
  double a, c, sigma;
  double q1;       /* leading-edge deflection (the tyre's state) */
  double p[SC_NP]; /* the CasADi parameter vector (spec p_names) */
  double u[5];     /* inputs the engine took: vx, y, vy, yaw, yaw_rate */
  double u_in[5];  /* inputs stored by sc_set_inputs */
  long in_new;
  double pose[3];  /* X, Y, yaw at t (the committed pose of the wheel centre, unshifted) */
  double pad_;
  cm_mem mem;      /* followed by its arrays */
} sty_inst;

size_t sc_instance_size(const double *params) {
  return offsetof(sty_inst, mem) + cm_bytes(cm_capacity_for(tk_n_of(params)));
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

/* q1' (StringTyreEngine._make_rhs): the generated function at x = q1, u = (vx, 0, vy, yaw, r), p */
static int sty_rhs(const sty_inst *d, double q1, double vx, double vy, double yaw, double r, double *dq1) {
  double xb[1], ub[SC_NU > 0 ? SC_NU : 1], pb[SC_NP], out[1];
  const double *arg[SC_FN_sticking_rhs_SZ_ARG + 1];
  double *res[SC_FN_sticking_rhs_SZ_RES + 1];
  long long iw[SC_FN_sticking_rhs_SZ_IW + 1];
  double wk[SC_FN_sticking_rhs_SZ_W + 1];
  int i;
  for (i = 0; i < SC_NP; i++) pb[i] = d->p[i];
  for (i = 0; i < SC_NU; i++) ub[i] = 0.0;
  xb[0] = q1;
  ub[SC_U_vx] = vx;
  ub[SC_U_vy] = vy;
  ub[SC_U_yaw] = yaw;
  ub[SC_U_yaw_rate] = r;
  arg[0] = xb;
  arg[1] = ub;
  arg[2] = pb;
  res[0] = out;
  if (SC_FN_sticking_rhs(arg, res, iw, wk, 0)) return 1;
  *dq1 = out[0];
  return 0;
}

/* the centre C + q1 e_y whose leading edge is the string's leading contact point */
static int sty_commit(sty_inst *d, double X, double Y, double th, char *msg, size_t msglen) {
  double Xs = X - d->q1 * sin(th), Ys = Y + d->q1 * cos(th);
  return cm_commit(&d->mem, Xs, Ys, th, msg, msglen) < 0;
}

/* the outputs at the pose (pose X, input y, input yaw); khint moves as in the Python engine's outputs() */
static void sty_outputs(sty_inst *d, double *out) {
  double q1 = d->q1, a = d->a, sig = d->sigma, c = d->c, yaw = d->u_in[3], I0, I1, q2;
  double Xs = d->pose[0] - q1 * sin(yaw), Ys = d->u_in[1] + q1 * cos(yaw);
  cm_integrals(&d->mem, Xs, Ys, yaw, &I0, &I1);
  q2 = cm_trailing_deflection(&d->mem, Xs, Ys, yaw) + q1;
  out[SC_OUT_Fy] = c * (I0 + 2.0 * a * q1 + sig * (q1 + q2));
  out[SC_OUT_Mz] = c * (I1 + sig * (a + sig) * (q1 - q2));
  out[SC_OUT_q_trailing] = q2;
  out[SC_OUT_q1] = q1;
}

void sc_outputs(const void *vinst, double *out) { sty_outputs((sty_inst *)vinst, out); }

static int sty_positive(const char *name, double x, char *msg, size_t msglen) {
  if (isfinite(x) && x > 0) return 0;
  snprintf(msg, msglen, "parameter '%s' = %.17g is outside (0, inf); give a positive number", name, x);
  return 1;
}

int sc_configure(void *vinst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  sty_inst *d = (sty_inst *)vinst;
  int i;
  msg[0] = '\0';
  for (i = 0; i < SC_NP; i++) d->p[i] = SC_P_DEFAULT[i];
  for (i = 0; i < SC_N_PARAMS; i++)
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0) d->p[SC_PARAM_INDEX[i]] = params[i];
  d->a = d->p[SC_P_a];
  d->c = d->p[SC_P_c];
  d->sigma = d->p[SC_P_sigma];
  if (sty_positive("sigma", d->sigma, msg, msglen) || sty_positive("c", d->c, msg, msglen)) return 1;
  if (tk_configure(params, inputs, d->u, d->u_in, msg, msglen)) return 1;
  if (cm_init(&d->mem, d->a, params[SC_PAR_n_points], msg, msglen)) return 1;
  d->in_new = 0;
  d->t = t0;
  d->q1 = 0.0;
  /* history: the wheel came straight along its heading (undeformed string, q = 0, q1 = 0) */
  if (cm_reset_straight(&d->mem, 0.0, d->u[1], d->u[3], NAN, msg, msglen)) return 1;
  d->pose[0] = 0.0;
  d->pose[1] = d->u[1];
  d->pose[2] = d->u[3];
  {
    double out[SC_N_OUTPUTS];
    long kh = d->mem.khint;
    sty_outputs(d, out);
    d->mem.khint = kh;
    if (sc_outputs_finite(out, SC_N_OUTPUTS, msg, msglen)) return 1;
  }
  return 0;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const sty_inst *d = (const sty_inst *)vinst;
  int i, ok = isfinite(d->t) && isfinite(d->pose[0]) && isfinite(d->pose[1]) && isfinite(d->pose[2]) &&
              isfinite(d->q1) && (d->in_new == 0 || d->in_new == 1) && d->a == d->p[SC_P_a] &&
              d->c == d->p[SC_P_c] && d->sigma == d->p[SC_P_sigma] && d->sigma > 0;
  for (i = 0; i < 5; i++) ok = ok && isfinite(d->u[i]) && isfinite(d->u_in[i]);
  for (i = 0; i < SC_NP; i++) ok = ok && isfinite(d->p[i]);
  for (i = 0; i < SC_N_PARAMS; i++)
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0) ok = ok && d->p[SC_PARAM_INDEX[i]] == params[i];
  if (!ok) {
    snprintf(msg, msglen, "string tyre state: time, pose, q1 or inputs not finite, or a, sigma, c not those of the "
             "parameters");
    return 1;
  }
  return cm_validate(&d->mem, d->a, params[SC_PAR_n_points], msg, msglen);
}

void sc_set_inputs(void *vinst, const double *inputs) {
  sty_inst *d = (sty_inst *)vinst;
  tk_read_inputs(inputs, d->u_in);
  d->in_new = 1;
}

int sc_do_step(void *vinst, double t, double hstep, long max_internal_steps, char *msg, size_t msglen) {
  sty_inst *d = (sty_inst *)vinst;
  cm_mem *mem = &d->mem;
  double t_end = t + hstep, h, vx, vy, r, X0, Y0, th0, nd, roll, relax, speed, q1, dt, out[SC_N_OUTPUTS];
  long n, i, k, n_thin0 = mem->n_thinned;
  msg[0] = '\0';
  /* StringTyreEngine.advance: every step starts from the input pose (y, yaw) */
  if (tk_take_inputs(d->u, d->u_in, d->pose)) {
    if (sty_commit(d, d->pose[0], d->u[1], d->u[3], msg, msglen)) return 1;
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
  speed = hypot(vx, vy);
  q1 = d->q1;
  roll = (speed + (mem->a + fabs(q1)) * fabs(r)) * h / mem->ds;
  relax = 2.0 * (speed + fabs(q1 * r)) * h / d->sigma;
  if (!(isfinite(roll) && isfinite(relax))) {
    snprintf(msg, msglen, "string tyre: the inputs vx = %g, vy = %g, yaw_rate = %g with q1 = %g move the string a "
             "non-finite distance in one step", vx, vy, r, q1);
    return 1;
  }
  nd = ceil(roll > relax ? roll : relax);
  if (!(nd <= (double)max_internal_steps)) {
    snprintf(msg, msglen, "string tyre: the step h = %g s needs %g sub-steps (each rolls the leading point at most one "
             "point spacing %g m and relaxes q1 over at most half the relaxation length sigma = %g m; vx = %g, vy = %g, "
             "yaw_rate = %g), more than the %ld allowed per communication step: use a smaller communication step or "
             "less extreme parameters/inputs", h, nd, mem->ds, d->sigma, vx, vy, r, max_internal_steps);
    return 1;
  }
  n = nd > 1 ? (long)nd : 1;
  dt = h / (double)n;
  for (i = 1; i <= n; i++) {
    double s0 = h * (double)(i - 1) / (double)n, s1 = h * (double)i / (double)n, tm = th0 + r * (s0 + 0.5 * dt);
    double k1, k2, k3, k4;
    if (sty_rhs(d, q1, vx, vy, th0 + r * s0, r, &k1) || sty_rhs(d, q1 + 0.5 * dt * k1, vx, vy, tm, r, &k2) ||
        sty_rhs(d, q1 + 0.5 * dt * k2, vx, vy, tm, r, &k3) || sty_rhs(d, q1 + dt * k3, vx, vy, th0 + r * s1, r, &k4)) {
      snprintf(msg, msglen, "string tyre: the compiled right-hand side reported an evaluation error");
      return 1;
    }
    q1 = q1 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    if (!isfinite(q1)) {
      snprintf(msg, msglen, "string tyre: non-finite leading-edge deflection q1 at t = %g", d->t + s1);
      return 1;
    }
    d->q1 = q1;
    if (sty_commit(d, X0 + vx * s1, Y0 + vy * s1, th0 + r * s1, msg, msglen)) return 1;
  }
  d->pose[0] = X0 + vx * h;
  d->pose[1] = Y0 + vy * h;
  d->pose[2] = th0 + r * h;
  d->t = t_end;
  k = mem->khint; /* the check must not move the search hint (the Python engine computes no outputs here) */
  sty_outputs(d, out);
  mem->khint = k;
  for (k = 0; k < SC_N_OUTPUTS; k++)
    if (!isfinite(out[k])) {
      snprintf(msg, msglen, "string tyre: non-finite output %ld (%g) at t = %.17g; the pose or the parameters are "
               "outside what double precision can hold", k, out[k], t_end);
      return 1;
    }
  tk_report_thinning(mem, n_thin0, t_end, msg, msglen);
  return 0;
}
