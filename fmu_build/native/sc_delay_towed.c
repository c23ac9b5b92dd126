/* sc_delay_towed.c -- native component of the delay-tyre *towed-wheel* FMU (engine "delay-towed").
 *
 * Port of shimmy_fmu/runtime/fmu_delay.py DelayTowedEngine and contact_memory.py TowedCaster.step:
 * classical RK4 with sub-steps of at most dt_max, the contact torque at every stage from the memory at
 * the stage pose, the memory committed at the end of every sub-step; the caster's Omega' is the
 * declaration's right-hand side, the CasADi-generated C function of the build (the same function the
 * pythonfmu FMU calls through ctypes), so the two FMUs compute the same numbers.
 *
 * sc_model.h macros used: SC_N_PARAMS, SC_N_INPUTS, SC_N_OUTPUTS; SC_PAR_a, _l, _c, _I_A, _psi_0,
 * _Omega_0, _n_points, _dt_max; SC_IN_v, SC_IN_y_A_dot; SC_OUT_F_y, _M_z, _psi, _psi_dot, _M_contact,
 * _F_tyre, _q_trailing; SC_NP, SC_P_DEFAULT, SC_P_a, SC_P_l, SC_P_c, SC_P_I_A, SC_P_v; SC_NU,
 * SC_U_M_contact; SC_PARAM_ROLE, SC_PARAM_INDEX; the default mode's right-hand side
 * SC_FN_sticking_rhs (+ _SZ_IW, _SZ_W, _N_IN; _SZ_ARG/_SZ_RES if defined) and its prototype.
 * (Another name for the right-hand side: define SC_DT_RHS and SC_DT_RHS_SZ_IW/_SZ_W/_N_IN.)
 */
#include "component.h"
#include "sc_model.h"
#include "contact_memory_c.h"

#ifndef SC_DT_RHS
#define SC_DT_RHS SC_FN_sticking_rhs
#define SC_DT_RHS_SZ_IW SC_FN_sticking_rhs_SZ_IW
#define SC_DT_RHS_SZ_W SC_FN_sticking_rhs_SZ_W
#define SC_DT_RHS_N_IN SC_FN_sticking_rhs_N_IN
#ifdef SC_FN_sticking_rhs_SZ_ARG
#define SC_DT_RHS_SZ_ARG SC_FN_sticking_rhs_SZ_ARG
#endif
#ifdef SC_FN_sticking_rhs_SZ_RES
#define SC_DT_RHS_SZ_RES SC_FN_sticking_rhs_SZ_RES
#endif
#endif
#ifndef SC_DT_RHS_SZ_ARG
#define SC_DT_RHS_SZ_ARG SC_DT_RHS_N_IN
#endif
#ifndef SC_DT_RHS_SZ_RES
#define SC_DT_RHS_SZ_RES 1
#endif

#define DTW_PI 3.141592653589793 /* math.pi */

typedef struct dtw_inst {
  double t, v, w, dt_max;
  double p[SC_NP];          /* the CasADi parameter vector (spec p_names) */
  double u_in[SC_N_INPUTS]; /* inputs stored by sc_set_inputs */
  double y[4];              /* psi, Omega, xi_A, eta_A */
  double a, l, c;
  long rhs_error;
  cm_mem mem;               /* followed by its arrays */
} dtw_inst;

/* the declaration's Omega'(psi, Omega, M_contact, v) (DelayTowedEngine._omega_dot, compiled branch) */
static double dtw_omega_dot(const dtw_inst *d, double psi, double Omega, double M, double v, int *err) {
  double xb[2], ub[SC_NU > 0 ? SC_NU : 1], pb[SC_NP], out[2];
  const double *arg[SC_DT_RHS_SZ_ARG + 1];
  double *res[SC_DT_RHS_SZ_RES + 1];
  long long iw[SC_DT_RHS_SZ_IW + 1];
  double wk[SC_DT_RHS_SZ_W + 1];
  int i;
  for (i = 0; i < SC_NP; i++) pb[i] = d->p[i];
  for (i = 0; i < SC_NU; i++) ub[i] = 0.0;
  if (d->w != 0.0) {
    xb[0] = psi - atan2(d->w, v);
    pb[SC_P_v] = hypot(v, d->w);
  } else {
    xb[0] = psi;
    pb[SC_P_v] = v;
  }
  xb[1] = Omega;
  ub[SC_U_M_contact] = M;
  arg[0] = xb;
  arg[1] = ub;
  arg[2] = pb;
  res[0] = out;
  if (SC_DT_RHS(arg, res, iw, wk, 0)) *err = 1;
  return out[1];
}

/* TowedCaster.step: one RK4 step of dt and the commit of the accepted pose */
static int dtw_step(dtw_inst *d, double dt, double v0, double v1, double w, char *msg, size_t msglen) {
  cm_mem *mem = &d->mem;
  double vm = 0.5 * (v0 + v1);
  double psi = d->y[0], Om = d->y[1], xi = d->y[2], eta = d->y[3];
  double l = d->l, c = d->c, ox = mem->ox, oy = mem->oy, h2 = 0.5 * dt;
  double cp, sp, F, M, k1p, k1o, k2p, k2o, k3p, k3o, k4o, p2, o2, x2, e2, p3, o3, x3, p4, o4, x4s, e4;
  double psi_n, Om_n, xi_n, X, Y;
  int err = 0;
  cp = cos(psi); sp = sin(psi);
  cm_integrals_local(mem, xi - l * cp - ox, eta - l * sp - oy, cp, sp, &F, &M);
  k1p = Om;
  k1o = dtw_omega_dot(d, psi, Om, c * (M - l * F), v0, &err);
  p2 = psi + h2 * k1p; o2 = Om + h2 * k1o; x2 = xi + h2 * v0; e2 = eta + h2 * w;
  cp = cos(p2); sp = sin(p2);
  cm_integrals_local(mem, x2 - l * cp - ox, e2 - l * sp - oy, cp, sp, &F, &M);
  k2p = o2;
  k2o = dtw_omega_dot(d, p2, o2, c * (M - l * F), vm, &err);
  p3 = psi + h2 * k2p; o3 = Om + h2 * k2o; x3 = xi + h2 * vm;
  cp = cos(p3); sp = sin(p3);
  cm_integrals_local(mem, x3 - l * cp - ox, e2 - l * sp - oy, cp, sp, &F, &M);
  k3p = o3;
  k3o = dtw_omega_dot(d, p3, o3, c * (M - l * F), vm, &err);
  p4 = psi + dt * k3p; o4 = Om + dt * k3o; x4s = xi + dt * vm; e4 = eta + dt * w;
  cp = cos(p4); sp = sin(p4);
  cm_integrals_local(mem, x4s - l * cp - ox, e4 - l * sp - oy, cp, sp, &F, &M);
  k4o = dtw_omega_dot(d, p4, o4, c * (M - l * F), v1, &err);
  if (err) {
    snprintf(msg, msglen, "delay towed wheel: the compiled right-hand side reported an evaluation error at "
             "t = %.17g", d->t);
    return 1;
  }
  psi_n = psi + dt / 6.0 * (k1p + 2 * k2p + 2 * k3p + o4);
  Om_n = Om + dt / 6.0 * (k1o + 2 * k2o + 2 * k3o + k4o);
  xi_n = xi + dt * (v0 + 4 * vm + v1) / 6.0;
  d->y[0] = psi_n; d->y[1] = Om_n; d->y[2] = xi_n; d->y[3] = e4;
  d->t += dt;
  if (!(isfinite(psi_n) && isfinite(Om_n))) return 2; /* the caller names it (as the Python engine) */
  cm_wheel_centre(xi_n, e4, psi_n, l, &X, &Y);
  if (cm_commit(mem, X, Y, psi_n, msg, msglen) < 0) return 1;
  return 0;
}

static long dtw_n_of(const double *params) {
  double n = params[SC_PAR_n_points];
  if (!(isfinite(n) && n >= 4 && n <= (double)CM_MAX_N)) return 4; /* sc_configure refuses it */
  return (long)n;
}

size_t sc_instance_size(const double *params) {
  return offsetof(dtw_inst, mem) + cm_bytes(cm_capacity_for(dtw_n_of(params)));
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

static int dtw_positive(const char *name, double x, char *msg, size_t msglen) {
  if (isfinite(x) && x > 0) return 0;
  snprintf(msg, msglen, "parameter '%s' = %.17g is outside (0, inf); give a positive number", name, x);
  return 1;
}

static void dtw_outputs(dtw_inst *d, double *out);

int sc_configure(void *vinst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  dtw_inst *d = (dtw_inst *)vinst;
  double a, l, c, I_A, n = params[SC_PAR_n_points], dt, X, Y, psi0, Om0;
  int i;
  msg[0] = '\0';
  for (i = 0; i < SC_NP; i++) d->p[i] = SC_P_DEFAULT[i];
  for (i = 0; i < SC_N_PARAMS; i++)
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0) d->p[SC_PARAM_INDEX[i]] = params[i];
  for (i = 0; i < SC_N_INPUTS; i++) d->u_in[i] = inputs[i];
  d->v = inputs[SC_IN_v];
  d->p[SC_P_v] = d->v;
  d->w = inputs[SC_IN_y_A_dot];
  a = d->p[SC_P_a];
  l = d->p[SC_P_l];
  c = d->p[SC_P_c];
  I_A = d->p[SC_P_I_A];
  if (dtw_positive("a", a, msg, msglen) || dtw_positive("c", c, msg, msglen) ||
      dtw_positive("I_A", I_A, msg, msglen))
    return 1;
  if (!(isfinite(l) && l >= 0)) {
    snprintf(msg, msglen, "parameter 'l' = %.17g is outside [0, inf); give a non-negative length", l);
    return 1;
  }
  if (!(isfinite(d->v) && d->v >= 0)) {
    snprintf(msg, msglen, "input 'v' = %.17g is outside [0, inf); give a non-negative speed", d->v);
    return 1;
  }
  if (!isfinite(d->w)) {
    snprintf(msg, msglen, "input 'y_A_dot' = %.17g is not finite; inputs must be finite numbers", d->w);
    return 1;
  }
  if (n != floor(n) || n < 4 || n > (double)CM_MAX_N || (long)n != dtw_n_of(params)) {
    snprintf(msg, msglen, "parameter 'n_points' = %.17g is not an integer in [4, %ld]", n, CM_MAX_N);
    return 1;
  }
  dt = params[SC_PAR_dt_max];
  if (!(dt > 0)) { /* the in-process simulation's rule (contact_memory.default_step) */
    double vv = d->v > 0.0 ? d->v : 0.0;
    double alpha = sqrt(2 * a * c * (l * l + a * a / 3) / I_A);
    double natural = 2 * DTW_PI / alpha, dv;
    if (vv > 0) {
      dv = 2 * a / vv;
      dt = (natural < dv ? natural : dv) / 100;
    } else {
      dt = natural / 100;
    }
  }
  if (!(isfinite(dt) && dt > 0)) {
    snprintf(msg, msglen, "delay towed wheel: the RK4 sub-step dt_max = %g s is not a positive number (from a = %g, "
             "c = %g, I_A = %g, l = %g); give dt_max > 0", dt, a, c, I_A, l);
    return 1;
  }
  d->dt_max = dt;
  d->t = t0;
  d->a = a;
  d->l = l;
  d->c = c;
  d->rhs_error = 0;
  if (cm_init(&d->mem, a, n, msg, msglen)) return 1;
  psi0 = params[SC_PAR_psi_0];
  Om0 = params[SC_PAR_Omega_0];
  if (!(isfinite(psi0) && isfinite(Om0))) {
    snprintf(msg, msglen, "initial state psi_0 = %g, Omega_0 = %g is not finite", psi0, Om0);
    return 1;
  }
  d->y[0] = psi0;
  d->y[1] = Om0;
  d->y[2] = 0.0;
  d->y[3] = 0.0;
  cm_wheel_centre(0.0, 0.0, psi0, l, &X, &Y);
  /* history "constant": towed along xi at the constant angle psi_0 */
  if (cm_reset_straight(&d->mem, X, Y, psi0, 0.0, msg, msglen)) return 1;
  {
    double out[SC_N_OUTPUTS];
    long kh = d->mem.khint;
    dtw_outputs(d, out);
    d->mem.khint = kh;
    if (sc_outputs_finite(out, SC_N_OUTPUTS, msg, msglen)) return 1;
  }
  return 0;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const dtw_inst *d = (const dtw_inst *)vinst;
  int i, ok = isfinite(d->t) && isfinite(d->v) && isfinite(d->w) && isfinite(d->dt_max) && d->dt_max > 0 &&
              d->a == d->p[SC_P_a] && d->l == d->p[SC_P_l] && d->c == d->p[SC_P_c] && d->rhs_error == 0;
  for (i = 0; i < SC_NP; i++) ok = ok && isfinite(d->p[i]);
  for (i = 0; i < SC_N_INPUTS; i++) ok = ok && isfinite(d->u_in[i]);
  for (i = 0; i < 4; i++) ok = ok && isfinite(d->y[i]);
  for (i = 0; i < SC_N_PARAMS; i++)
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0 && SC_PARAM_INDEX[i] != SC_P_v)
      ok = ok && d->p[SC_PARAM_INDEX[i]] == params[i];
  if (!ok) {
    snprintf(msg, msglen, "delay towed wheel state: non-finite numbers, or parameters not those of the FMU");
    return 1;
  }
  return cm_validate(&d->mem, d->a, params[SC_PAR_n_points], msg, msglen);
}

void sc_set_inputs(void *vinst, const double *inputs) {
  dtw_inst *d = (dtw_inst *)vinst;
  int i;
  for (i = 0; i < SC_N_INPUTS; i++) d->u_in[i] = inputs[i];
}

static void dtw_outputs(dtw_inst *d, double *out) {
  double psi = d->y[0], Om = d->y[1], xi = d->y[2], eta = d->y[3], l = d->l, c = d->c, X, Y, F, Mz, F2, M2;
  double cp, sp;
  cm_wheel_centre(xi, eta, psi, l, &X, &Y);
  cm_integrals(&d->mem, X, Y, psi, &F, &Mz);
  cp = cos(psi);
  sp = sin(psi);
  cm_integrals_local(&d->mem, xi - l * cp - d->mem.ox, eta - l * sp - d->mem.oy, cp, sp, &F2, &M2);
  out[SC_OUT_F_y] = c * F * cos(psi);
  out[SC_OUT_M_z] = 0.0;
  out[SC_OUT_psi] = psi;
  out[SC_OUT_psi_dot] = Om;
  out[SC_OUT_M_contact] = c * (M2 - l * F2);
  out[SC_OUT_F_tyre] = c * F;
  out[SC_OUT_q_trailing] = cm_trailing_deflection(&d->mem, X, Y, psi);
}

/* the search hint of the memory moves as in the Python engine's outputs() (see sc_delay_tyre.c) */
void sc_outputs(const void *vinst, double *out) { dtw_outputs((dtw_inst *)vinst, out); }

int sc_do_step(void *vinst, double t, double hstep, long max_internal_steps, char *msg, size_t msglen) {
  dtw_inst *d = (dtw_inst *)vinst;
  double t_end = t + hstep, h, nd, dt, out[SC_N_OUTPUTS];
  long n, i, k, n_thin0 = d->mem.n_thinned;
  msg[0] = '\0';
  /* DelayTowedEngine.set_inputs (it only takes the values) */
  d->v = d->u_in[SC_IN_v];
  d->w = d->u_in[SC_IN_y_A_dot];
  h = t_end - d->t;
  nd = ceil(h / d->dt_max - 1e-9);
  if (!(nd <= (double)max_internal_steps)) {
    snprintf(msg, msglen, "delay towed wheel: the step h = %g s needs %g RK4 sub-steps of at most dt_max = %g s, "
             "more than the %ld allowed per step (dt_max follows from the parameters: a stiff tread c or a small "
             "I_A shortens it); give a smaller communication step or check the parameters", h, nd, d->dt_max,
             max_internal_steps);
    return 1;
  }
  n = nd > 1 ? (long)nd : 1;
  dt = h / (double)n;
  for (i = 0; i < n; i++) {
    int rc = dtw_step(d, dt, d->v, d->v, d->w, msg, msglen);
    if (rc == 2) {
      snprintf(msg, msglen, "delay towed wheel: non-finite state at t=%g; give a smaller dt_max (now %g s)", d->t,
               d->dt_max);
      return 1;
    }
    if (rc) return 1;
    if (fabs(d->y[0]) >= 0.5 * DTW_PI) {
      snprintf(msg, msglen, "delay towed wheel: |psi| reached pi/2 at t=%g (the wheel is across the towing "
               "direction, outside the model)", d->t);
      return 1;
    }
  }
  d->t = t_end;
  k = d->mem.khint; /* the check must not move the search hint (the Python engine computes no outputs here) */
  dtw_outputs(d, out);
  d->mem.khint = k;
  for (k = 0; k < SC_N_OUTPUTS; k++)
    if (!isfinite(out[k])) {
      snprintf(msg, msglen, "delay towed wheel: non-finite output %ld (%g) at t = %.17g", k, out[k], t_end);
      return 1;
    }
  if (d->mem.n_thinned != n_thin0) /* as fmu_delay._report_thinning */
    snprintf(msg, msglen, "t=%.12g: contact memory: the window filled its capacity %ld and was thinned (%ld times so "
             "far): the resolution there is about 2*ds; raise n_points (now %ld) or shorten the communication step",
             t_end, d->mem.capacity, d->mem.n_thinned, d->mem.n);
  return 0;
}
