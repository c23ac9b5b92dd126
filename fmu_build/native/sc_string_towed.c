/* sc_string_towed.c -- native component of the string-tyre *towed-wheel* FMU (engine "string-towed").
 *
 * Port of shimmy_fmu/runtime/fmu_string.py StringTowedEngine (read its docstring): classical RK4 with
 * sub-steps of at most dt_max on (psi, Omega, q1) and the king-pin position, the memory torque at every
 * stage from the leading point's ground path (Hermite interpolation of the stored points, the live
 * segment to the stage's own leading point, Newton on (14') per Gauss-Legendre node), the path
 * committed at the end of every sub-step; the declaration's right-hand side is the CasADi-generated C
 * function of the build (the one the pythonfmu FMU calls through ctypes).  Same operations in the same
 * order as the Python engine except the reductions of numpy (dot products, the quadrature sum), so the
 * two runtimes agree to round-off, not bit for bit.
 *
 * The path lives in the instance block (no pointers: the arrays are the tail of the block, addressed
 * by the capacity), bounded by the parameter history_points; the block is the FMU state.
 *
 * sc_model.h macros used: SC_N_PARAMS, SC_N_INPUTS, SC_N_OUTPUTS; SC_PAR_psi_0, _Omega_0, _q1_0,
 * _history_points, _dt_max; SC_IN_v, SC_IN_y_A_dot; SC_OUT_F_y, _M_z, _psi, _psi_dot, _q1, _q_trailing,
 * _M_memory, _M_kingpin, _F_tyre; SC_NP, SC_P_DEFAULT, SC_P_a, _sigma, _l, _c, _v; SC_NU, SC_U_M_memory;
 * SC_PARAM_ROLE, SC_PARAM_INDEX; SC_EXTRA_gauss_x, SC_EXTRA_gauss_w (+ _N); SC_FN_sticking_rhs.
 */
#include "component.h"
#include "sc_model.h"

#include <stdio.h>
#include <string.h>

#define STW_PI 3.141592653589793 /* math.pi */
#define STW_NG SC_EXTRA_gauss_x_N
#define STW_NQ (STW_NG + 1)      /* the Gauss nodes and the trailing edge */

#ifndef SC_FN_sticking_rhs_SZ_ARG
#define SC_FN_sticking_rhs_SZ_ARG SC_FN_sticking_rhs_N_IN
#endif
#ifndef SC_FN_sticking_rhs_SZ_RES
#define SC_FN_sticking_rhs_SZ_RES 1
#endif

typedef struct stw_inst {
  double t, v, w, dt_max, tau_max;
  double p[SC_NP];          /* the CasADi parameter vector (spec p_names) */
  double u_in[SC_N_INPUTS]; /* inputs stored by sc_set_inputs */
  double X[3];              /* psi, Omega, q1 */
  double A[2];              /* king pin (xi, eta) */
  double a, sigma, l, c;
  long cap, n;              /* capacity and count of the stored path */
  double buf[];             /* t[cap], Px[cap], Py[cap], dPx[cap], dPy[cap] */
} stw_inst;

#define STW_T(d) ((d)->buf)
#define STW_PX(d) ((d)->buf + (d)->cap)
#define STW_PY(d) ((d)->buf + 2 * (d)->cap)
#define STW_DX(d) ((d)->buf + 3 * (d)->cap)
#define STW_DY(d) ((d)->buf + 4 * (d)->cap)

static long stw_cap_of(const double *params) {
  double n = params[SC_PAR_history_points];
  if (!(isfinite(n) && n >= 64 && n <= 1e6)) return 64; /* sc_configure refuses it */
  return (long)n;
}

size_t sc_instance_size(const double *params) {
  return offsetof(stw_inst, buf) + sizeof(double) * 5 * (size_t)stw_cap_of(params);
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

/* the declaration's (Omega', q1') at the equivalent straight towing (StringTowedEngine._make_rhs) */
static int stw_rhs(const stw_inst *d, const double *X, double M, double v, double w, double *dom, double *dq1) {
  double xb[3], ub[SC_NU > 0 ? SC_NU : 1], pb[SC_NP], out[3];
  const double *arg[SC_FN_sticking_rhs_SZ_ARG + 1];
  double *res[SC_FN_sticking_rhs_SZ_RES + 1];
  long long iw[SC_FN_sticking_rhs_SZ_IW + 1];
  double wk[SC_FN_sticking_rhs_SZ_W + 1];
  int i;
  for (i = 0; i < SC_NP; i++) pb[i] = d->p[i];
  for (i = 0; i < SC_NU; i++) ub[i] = 0.0;
  if (w != 0.0) {
    xb[0] = X[0] - atan2(w, v);
    pb[SC_P_v] = hypot(v, w);
  } else {
    xb[0] = X[0];
    pb[SC_P_v] = v;
  }
  xb[1] = X[1];
  xb[2] = X[2];
  ub[SC_U_M_memory] = M;
  arg[0] = xb;
  arg[1] = ub;
  arg[2] = pb;
  res[0] = out;
  if (SC_FN_sticking_rhs(arg, res, iw, wk, 0)) return 1;
  *dom = out[1];
  *dq1 = out[2];
  return 0;
}

static void stw_leading(const stw_inst *d, const double *X, const double *A, double dq1, double v, double w,
                        double *P, double *dP) {
  double a = d->a, l = d->l, psi = X[0], om = X[1], q1 = X[2], cp = cos(psi), sp = sin(psi);
  P[0] = A[0] - (l - a) * cp - q1 * sp;
  P[1] = A[1] - (l - a) * sp + q1 * cp;
  dP[0] = v + (l - a) * om * sp - q1 * om * cp - dq1 * sp;
  dP[1] = w - (l - a) * om * cp - q1 * om * sp + dq1 * cp;
}

/* LeadingPath.eval at one time tq; live = (t1, P1[2], dP1[2]) */
static void stw_eval(const stw_inst *d, double tq, const double *live, double *P, double *dP) {
  const double *T = STW_T(d), *PX = STW_PX(d), *PY = STW_PY(d), *DX = STW_DX(d), *DY = STW_DY(d);
  long last = d->n - 1, lo = 0, hi = d->n, i;
  double t0, t1, p0x, p0y, p1x, p1y, d0x, d0y, d1x, d1y, hh, s, H, h00, h10, h01, h11, e00, e10, e01, e11;
  /* searchsorted(side="right") - 1, clipped to [0, last - 1] */
  while (lo < hi) {
    long mid = lo + (hi - lo) / 2;
    if (T[mid] <= tq) lo = mid + 1; else hi = mid;
  }
  i = lo - 1;
  if (i < 0) i = 0;
  if (i > last - 1) i = last - 1;
  if (tq > T[last]) {
    t0 = T[last]; t1 = live[0];
    p0x = PX[last]; p0y = PY[last]; d0x = DX[last]; d0y = DY[last];
    p1x = live[1]; p1y = live[2]; d1x = live[3]; d1y = live[4];
  } else {
    t0 = T[i]; t1 = T[i + 1];
    p0x = PX[i]; p0y = PY[i]; d0x = DX[i]; d0y = DY[i];
    p1x = PX[i + 1]; p1y = PY[i + 1]; d1x = DX[i + 1]; d1y = DY[i + 1];
  }
  hh = t1 - t0;
  if (!(hh > 0)) hh = 1.0;
  s = (tq - t0) / hh;
  H = hh;
  h00 = 2 * (s * s * s) - 3 * (s * s) + 1;
  h10 = s * s * s - 2 * (s * s) + s;
  h01 = -2 * (s * s * s) + 3 * (s * s);
  h11 = s * s * s - s * s;
  P[0] = h00 * p0x + h10 * H * d0x + h01 * p1x + h11 * H * d1x;
  P[1] = h00 * p0y + h10 * H * d0y + h01 * p1y + h11 * H * d1y;
  e00 = (6 * (s * s) - 6 * s) / H;
  e10 = 3 * (s * s) - 4 * s + 1;
  e01 = (-6 * (s * s) + 6 * s) / H;
  e11 = 3 * (s * s) - 2 * s;
  dP[0] = e00 * p0x + e10 * d0x + e01 * p1x + e11 * d1x;
  dP[1] = e00 * p0y + e10 * d0y + e01 * p1y + e11 * d1y;
}

/* StringTowedEngine._memory: M_memory, the contact integral of q, q2; 0 ok, 1 error (msg) */
static int stw_memory(const stw_inst *d, double t, const double *X, const double *A, const double *live, double v,
                      double *M, double *Iq, double *q2, double *tau_trail, char *msg, size_t msglen) {
  double a = d->a, s = d->sigma, l = d->l, c = d->c, cp = cos(X[0]), sp = sin(X[0]);
  double x[STW_NQ], tau[STW_NQ], q[STW_NQ], P[2], dP[2], sm, sq;
  int j, it;
  for (j = 0; j < STW_NG; j++) x[j] = a * SC_EXTRA_gauss_x[j];
  x[STW_NG] = -a;
  for (j = 0; j < STW_NQ; j++) tau[j] = (a - x[j]) / v;
  for (it = 0; it < 30; it++) {
    double big = 0.0;
    for (j = 0; j < STW_NQ; j++) {
      double f, df, step;
      stw_eval(d, t - tau[j], live, P, dP);
      f = ((P[0] - A[0]) * cp + (P[1] - A[1]) * sp) + (l - x[j]);
      df = -(dP[0] * cp + dP[1] * sp);
      if (!(fabs(df) > 0)) {
        snprintf(msg, msglen, "string memory: the contact line is not laid forward at t = %g (the leading point "
                 "stands still along the caster); the model needs v > 0", t);
        return 1;
      }
      step = f / df;
      tau[j] = tau[j] - step;
      if (tau[j] < 0.0) tau[j] = 0.0; /* np.maximum(tau - step, 0): NaN stays NaN */
      if (step != step) big = NAN;
      else if (big == big && fabs(step) > big) big = fabs(step);
    }
    if (big * v < 1e-13) break;
  }
  if (!(t - tau[STW_NG] >= STW_T(d)[0])) {
    snprintf(msg, msglen, "string memory: the contact line at t = %g reaches back %.3g s, before the stored history "
             "(%ld of %ld points): raise the parameter history_points", t, tau[STW_NG], d->n, d->cap);
    return 1;
  }
  for (j = 0; j < STW_NQ; j++) {
    stw_eval(d, t - tau[j], live, P, dP);
    q[j] = (P[0] - A[0]) * -sp + (P[1] - A[1]) * cp;
  }
  *tau_trail = tau[STW_NG];
  sm = 0.0;
  sq = 0.0;
  for (j = 0; j < STW_NG; j++) {
    sm += SC_EXTRA_gauss_w[j] * (l - x[j]) * q[j];
    sq += SC_EXTRA_gauss_w[j] * q[j];
  }
  *M = -c * (a * sm + s * (l + a + s) * q[STW_NG]);
  *Iq = a * sq;
  *q2 = q[STW_NG];
  return 0;
}

/* StringTowedEngine._f: the derivatives at a stage */
static int stw_f(stw_inst *d, double t, const double *X, const double *A, double v, double w, double *k,
                 char *msg, size_t msglen) {
  double dom, dq1, live[5], M, Iq, q2;
  if (stw_rhs(d, X, 0.0, v, w, &dom, &dq1)) goto rhs_error;
  live[0] = t;
  stw_leading(d, X, A, dq1, v, w, live + 1, live + 3);
  if (stw_memory(d, t, X, A, live, v, &M, &Iq, &q2, &d->tau_max, msg, msglen)) return 1;
  if (stw_rhs(d, X, M, v, w, &dom, &dq1)) goto rhs_error;
  k[0] = X[1];
  k[1] = dom;
  k[2] = dq1;
  return 0;
rhs_error:
  snprintf(msg, msglen, "string towed wheel: the compiled right-hand side reported an evaluation error at t = %.17g",
           t);
  return 1;
}

static void stw_push(stw_inst *d, double t, const double *P, const double *dP) {
  long n = d->n;
  STW_T(d)[n] = t;
  STW_PX(d)[n] = P[0];
  STW_PY(d)[n] = P[1];
  STW_DX(d)[n] = dP[0];
  STW_DY(d)[n] = dP[1];
  d->n = n + 1;
}

/* LeadingPath.drop_before */
static void stw_drop_before(stw_inst *d, double t_keep) {
  double *T = STW_T(d);
  long lo = 0, hi = d->n, j, m;
  while (lo < hi) {
    long mid = lo + (hi - lo) / 2;
    if (T[mid] <= t_keep) lo = mid + 1; else hi = mid;
  }
  j = lo - 1 - 1;
  if (j > 0) {
    m = d->n - j;
    memmove(STW_T(d), STW_T(d) + j, sizeof(double) * (size_t)m);
    memmove(STW_PX(d), STW_PX(d) + j, sizeof(double) * (size_t)m);
    memmove(STW_PY(d), STW_PY(d) + j, sizeof(double) * (size_t)m);
    memmove(STW_DX(d), STW_DX(d) + j, sizeof(double) * (size_t)m);
    memmove(STW_DY(d), STW_DY(d) + j, sizeof(double) * (size_t)m);
    d->n = m;
  }
}

/* StringTowedEngine._step */
static int stw_step(stw_inst *d, double dt, double v, double w, char *msg, size_t msglen) {
  double t = d->t, X[3], A[2], k1[3], k2[3], k3[3], k4[3], Xs[3], As[2], Xn[3], P[2], dP[2], dom, dq1;
  int i;
  for (i = 0; i < 3; i++) X[i] = d->X[i];
  A[0] = d->A[0];
  A[1] = d->A[1];
  if (stw_f(d, t, X, A, v, w, k1, msg, msglen)) return 1;
  for (i = 0; i < 3; i++) Xs[i] = X[i] + dt / 2 * k1[i];
  As[0] = A[0] + dt / 2 * v;
  As[1] = A[1] + dt / 2 * w;
  if (stw_f(d, t + dt / 2, Xs, As, v, w, k2, msg, msglen)) return 1;
  for (i = 0; i < 3; i++) Xs[i] = X[i] + dt / 2 * k2[i];
  if (stw_f(d, t + dt / 2, Xs, As, v, w, k3, msg, msglen)) return 1;
  for (i = 0; i < 3; i++) Xs[i] = X[i] + dt * k3[i];
  As[0] = A[0] + dt * v;
  As[1] = A[1] + dt * w;
  if (stw_f(d, t + dt, Xs, As, v, w, k4, msg, msglen)) return 1;
  for (i = 0; i < 3; i++) Xn[i] = X[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  if (!(isfinite(Xn[0]) && isfinite(Xn[1]) && isfinite(Xn[2]))) {
    snprintf(msg, msglen, "string towed wheel: non-finite state at t=%g; give a smaller dt_max (now %g s)", t + dt,
             d->dt_max);
    return 1;
  }
  if (fabs(Xn[0]) >= 0.5 * STW_PI) {
    snprintf(msg, msglen, "string towed wheel: |psi| reached pi/2 at t=%g (the wheel is across the towing direction, "
             "outside the model)", t + dt);
    return 1;
  }
  for (i = 0; i < 3; i++) d->X[i] = Xn[i];
  d->A[0] = A[0] + dt * v;
  d->A[1] = A[1] + dt * w;
  d->t = t + dt;
  if (stw_rhs(d, Xn, 0.0, v, w, &dom, &dq1)) {
    snprintf(msg, msglen, "string towed wheel: the compiled right-hand side reported an evaluation error");
    return 1;
  }
  stw_leading(d, Xn, d->A, dq1, v, w, P, dP);
  if (d->n >= d->cap) {
    double shift;
    long j;
    stw_drop_before(d, d->t - 2 * d->tau_max - 4 * dt);
    shift = floor(STW_PX(d)[0]);
    if (shift != 0.0) {
      for (j = 0; j < d->n; j++) STW_PX(d)[j] -= shift;
      d->A[0] -= shift;
      P[0] -= shift;
    }
    if (d->n >= d->cap - 1) {
      snprintf(msg, msglen, "string memory: the %ld points of history_points do not hold the contact's delay %.3g s "
               "at the sub-step %.3g s (the towing speed fell): raise history_points", d->cap, d->tau_max, dt);
      return 1;
    }
  }
  stw_push(d, d->t, P, dP);
  return 0;
}

static int stw_outputs(const stw_inst *d, double *out, char *msg, size_t msglen) {
  double live[5], M, Iq, q2, q1 = d->X[2], F, a = d->a, s = d->sigma, l = d->l, c = d->c, psi = d->X[0], tau;
  long last = d->n - 1;
  live[0] = STW_T(d)[last];
  live[1] = STW_PX(d)[last];
  live[2] = STW_PY(d)[last];
  live[3] = STW_DX(d)[last];
  live[4] = STW_DY(d)[last];
  if (stw_memory(d, d->t, d->X, d->A, live, d->v, &M, &Iq, &q2, &tau, msg, msglen)) return 1;
  /* (the outputs change nothing: the state does not depend on when the host reads them) */
  F = c * (Iq + s * q1 + s * q2);
  out[SC_OUT_F_y] = F * cos(psi);
  out[SC_OUT_M_z] = 0.0;
  out[SC_OUT_psi] = psi;
  out[SC_OUT_psi_dot] = d->X[1];
  out[SC_OUT_q1] = q1;
  out[SC_OUT_q_trailing] = q2;
  out[SC_OUT_M_memory] = M;
  out[SC_OUT_M_kingpin] = M + -c * s * (l - a - s) * q1;
  out[SC_OUT_F_tyre] = F;
  return 0;
}

void sc_outputs(const void *vinst, double *out) {
  char msg[512];
  int k;
  if (stw_outputs((const stw_inst *)vinst, out, msg, sizeof msg))
    for (k = 0; k < SC_N_OUTPUTS; k++) out[k] = NAN; /* cannot happen after a successful step (checked there) */
}

static int stw_positive(const char *name, double x, char *msg, size_t msglen) {
  if (isfinite(x) && x > 0) return 0;
  snprintf(msg, msglen, "parameter '%s' = %.17g is outside (0, inf); give a positive number", name, x);
  return 1;
}

int sc_configure(void *vinst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  stw_inst *d = (stw_inst *)vinst;
  double a, s, l, c, dt, hp = params[SC_PAR_history_points], T, P[2], dP[2], dom, dq1, out[SC_N_OUTPUTS];
  long k, cap;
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
  s = d->p[SC_P_sigma];
  l = d->p[SC_P_l];
  c = d->p[SC_P_c];
  if (stw_positive("a", a, msg, msglen) || stw_positive("sigma", s, msg, msglen) ||
      stw_positive("l", l, msg, msglen) || stw_positive("c", c, msg, msglen))
    return 1;
  if (!(isfinite(d->v) && d->v > 0)) {
    snprintf(msg, msglen, "input 'v' = %.17g is outside (0, inf); give a positive speed", d->v);
    return 1;
  }
  if (!isfinite(d->w)) {
    snprintf(msg, msglen, "input 'y_A_dot' = %.17g is not finite; inputs must be finite numbers", d->w);
    return 1;
  }
  if (hp != floor(hp) || hp < 64 || hp > 1e6 || (long)hp != stw_cap_of(params)) {
    snprintf(msg, msglen, "parameter 'history_points' = %.17g is not an integer in [64, 1000000]", hp);
    return 1;
  }
  cap = (long)hp;
  dt = params[SC_PAR_dt_max];
  if (!(dt > 0)) { /* fmu_string.default_step */
    double d1 = 2 * a / d->v / 200, d2 = s / (2 * d->v);
    dt = d1 < d2 ? d1 : d2;
  }
  if (!(isfinite(dt) && dt > 0)) {
    snprintf(msg, msglen, "string towed wheel: the RK4 sub-step dt_max = %g s is not a positive number", dt);
    return 1;
  }
  d->dt_max = dt;
  d->a = a;
  d->sigma = s;
  d->l = l;
  d->c = c;
  d->t = t0;
  d->X[0] = params[SC_PAR_psi_0];
  d->X[1] = params[SC_PAR_Omega_0];
  d->X[2] = params[SC_PAR_q1_0];
  if (!(isfinite(d->X[0]) && isfinite(d->X[1]) && isfinite(d->X[2]))) {
    snprintf(msg, msglen, "initial state psi_0 = %g, Omega_0 = %g, q1_0 = %g is not finite", d->X[0], d->X[1],
             d->X[2]);
    return 1;
  }
  d->A[0] = 0.0;
  d->A[1] = 0.0;
  T = 2 * a / d->v;
  d->cap = cap;
  d->n = 0;
  /* the straight history in three points (StringTowedEngine.configure: Hermite is exact on it) */
  for (k = 0; k < 3; k++) {
    double tk = k == 0 ? -(3 * T + 2 * dt) : k == 1 ? -dt : 0.0;
    P[0] = d->v * tk - (l - a);
    P[1] = 0.0;
    dP[0] = d->v;
    dP[1] = 0.0;
    stw_push(d, d->t + tk, P, dP);
  }
  if (stw_rhs(d, d->X, 0.0, d->v, d->w, &dom, &dq1)) {
    snprintf(msg, msglen, "string towed wheel: the compiled right-hand side reported an evaluation error");
    return 1;
  }
  stw_leading(d, d->X, d->A, dq1, d->v, d->w, P, dP);
  STW_PX(d)[d->n - 1] = P[0];
  STW_PY(d)[d->n - 1] = P[1];
  STW_DX(d)[d->n - 1] = dP[0];
  STW_DY(d)[d->n - 1] = dP[1];
  d->tau_max = T;
  if (stw_outputs(d, out, msg, msglen)) return 1;
  if (sc_outputs_finite(out, SC_N_OUTPUTS, msg, msglen)) return 1;
  return 0;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const stw_inst *d = (const stw_inst *)vinst;
  long j;
  int i, ok = isfinite(d->t) && isfinite(d->v) && d->v > 0 && isfinite(d->w) && isfinite(d->dt_max) &&
              d->dt_max > 0 && isfinite(d->tau_max) && d->tau_max >= 0 && d->cap == stw_cap_of(params) &&
              d->cap == (long)params[SC_PAR_history_points] && d->n >= 2 && d->n <= d->cap &&
              d->a == d->p[SC_P_a] && d->sigma == d->p[SC_P_sigma] && d->l == d->p[SC_P_l] && d->c == d->p[SC_P_c];
  for (i = 0; i < SC_NP; i++) ok = ok && isfinite(d->p[i]);
  for (i = 0; i < SC_N_INPUTS; i++) ok = ok && isfinite(d->u_in[i]);
  for (i = 0; i < 3; i++) ok = ok && isfinite(d->X[i]);
  ok = ok && isfinite(d->A[0]) && isfinite(d->A[1]);
  for (i = 0; i < SC_N_PARAMS; i++)
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0 && SC_PARAM_INDEX[i] != SC_P_v)
      ok = ok && d->p[SC_PARAM_INDEX[i]] == params[i];
  if (!ok) {
    snprintf(msg, msglen, "string towed wheel state: non-finite numbers, counts out of range, or parameters not "
             "those of the FMU");
    return 1;
  }
  for (j = 0; j < d->n; j++) {
    if (!(isfinite(STW_T(d)[j]) && isfinite(STW_PX(d)[j]) && isfinite(STW_PY(d)[j]) && isfinite(STW_DX(d)[j]) &&
          isfinite(STW_DY(d)[j])) || (j > 0 && !(STW_T(d)[j] > STW_T(d)[j - 1]))) {
      snprintf(msg, msglen, "string towed wheel state: path point %ld is not finite or not after the previous one", j);
      return 1;
    }
  }
  return 0;
}

void sc_set_inputs(void *vinst, const double *inputs) {
  stw_inst *d = (stw_inst *)vinst;
  int i;
  for (i = 0; i < SC_N_INPUTS; i++) d->u_in[i] = inputs[i];
}

int sc_do_step(void *vinst, double t, double hstep, long max_internal_steps, char *msg, size_t msglen) {
  stw_inst *d = (stw_inst *)vinst;
  double t_end = t + hstep, h, nd, dt, out[SC_N_OUTPUTS];
  long n, i, k;
  msg[0] = '\0';
  d->v = d->u_in[SC_IN_v]; /* StringTowedEngine.set_inputs */
  d->w = d->u_in[SC_IN_y_A_dot];
  h = t_end - d->t;
  nd = ceil(h / d->dt_max - 1e-9);
  if (!(nd <= (double)max_internal_steps)) {
    snprintf(msg, msglen, "string towed wheel: the step h = %g s needs %g RK4 sub-steps of at most dt_max = %g s, more "
             "than the %ld allowed per step; use a smaller communication step", h, nd, d->dt_max, max_internal_steps);
    return 1;
  }
  if (!(isfinite(d->v) && d->v > 0 && isfinite(d->w))) {
    snprintf(msg, msglen, "inputs v = %g, y_A_dot = %g: v must be a positive finite speed", d->v, d->w);
    return 1;
  }
  n = nd > 1 ? (long)nd : 1;
  dt = h / (double)n;
  for (i = 0; i < n; i++)
    if (stw_step(d, dt, d->v, d->w, msg, msglen)) return 1;
  d->t = t_end;
  if (stw_outputs(d, out, msg, msglen)) return 1;
  for (k = 0; k < SC_N_OUTPUTS; k++)
    if (!isfinite(out[k])) {
      snprintf(msg, msglen, "string towed wheel: non-finite output %ld (%g) at t = %.17g", k, out[k], t_end);
      return 1;
    }
  return 0;
}
