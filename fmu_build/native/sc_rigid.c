/* sc_rigid.c -- native component of the rigid-wheel towed-wheel FMU (engine "rolling-sliding").
 *
 * A port of the pythonfmu engine: shimmy_fmu/runtime/fmu_engine.py OdeEngine (communication points
 * that do not disturb the integration, pending terminal events, the towing-speed jump x += (dx/dv) dv),
 * fmu_contact.py RollingSlidingEngine (events stick_margin / cos_psi / slip_speed, the switch, the
 * chattering guard) and hybrid_rules.py SlidingContact (project_no_slip, slip_start, refine_slip,
 * slip_zero, slip_event), on dopri_events.h (integrator.py's Dormand-Prince with events).  The model
 * functions are the build's CasADi-generated C (SC_FN_<mode>_rhs/_aux/_ports/_dv, SC_FN_sliding_vP,
 * SC_FN_sliding_JvP), the same the pythonfmu FMU calls.
 *
 * Differences from the Python code, all at the level of rounding: np.linalg.norm(B, 2) of the 2x2
 * slip-start matrix is the closed-form largest singular value (LAPACK's SVD in Python); numpy's
 * summation orders are mirrored where measured (dopri_events.h, rw_matvec), which holds for numpy 2.x
 * with its bundled OpenBLAS on x86-64 and may differ in the last bit elsewhere.  Bounded work: at most max_internal_steps
 * integrator steps per sc_do_step (the Python engine has no such cap), SC_MAX_EVENTS_PER_STEP switches.
 */
#include "component.h"
#include "sc_model.h"

#define DP_NXMAX SC_NX_sliding
#include "dopri_events.h"
#include <stdio.h>

#define NXR SC_NX_rolling
#define NXS SC_NX_sliding
#define RW_CHATTER_MAX 64
#define RW_ARGS 8

/* one call of a generated function */
#define RW_DEF(NAME)                                                                                            \
  static int rw_##NAME(const double *x, const double *u, const double *p, double *out) {                       \
    const double *arg[RW_ARGS];                                                                                 \
    double *res[RW_ARGS];                                                                                       \
    long long iw[SC_FN_##NAME##_SZ_IW + 1];                                                                     \
    double w[SC_FN_##NAME##_SZ_W + 1];                                                                          \
    arg[0] = x;                                                                                                 \
    arg[1] = u;                                                                                                 \
    arg[2] = p;                                                                                                 \
    res[0] = out;                                                                                               \
    return SC_FN_##NAME(arg, res, iw, w, 0);                                                                    \
  }
RW_DEF(rolling_rhs)
RW_DEF(rolling_aux)
RW_DEF(rolling_ports)
RW_DEF(rolling_dv)
RW_DEF(sliding_rhs)
RW_DEF(sliding_aux)
RW_DEF(sliding_ports)
RW_DEF(sliding_dv)
RW_DEF(sliding_vP)
RW_DEF(sliding_JvP)

typedef struct rw_inst {
  double t, t_stop;
  long mode; /* SC_MODE_rolling / SC_MODE_sliding */
  long n_events;
  double x[NXS];
  double p[SC_NP], u[SC_NU];
  double u_in[SC_N_INPUTS];
  long in_new;
  double rtol, atol, slip_tol, singular_tol, chatter_dt;
  long chatter_count;
  double switch_times[RW_CHATTER_MAX];
  long n_switch;
  long has_pending, pend_index;
  double pend_t, pend_x[NXS];
  dp_state integ;
} rw_inst;

typedef struct rw_ctx {
  rw_inst *d;
  long mode;
  int refine;      /* the refine_slip sub-integration: one event, slip_speed - lim */
  double lim;
  int err;
} rw_ctx;

static long rw_nx(long mode) { return mode == SC_MODE_rolling ? NXR : NXS; }

static int rw_rhs_of(const rw_inst *d, long mode, const double *x, double *out) {
  return mode == SC_MODE_rolling ? rw_rolling_rhs(x, d->u, d->p, out) : rw_sliding_rhs(x, d->u, d->p, out);
}

static double rw_sw(const rw_inst *d, long mode, int index, const double *x) {
  double aux[SC_NAUX_rolling > SC_NAUX_sliding ? SC_NAUX_rolling : SC_NAUX_sliding];
  if (mode == SC_MODE_rolling)
    rw_rolling_aux(x, d->u, d->p, aux);
  else
    rw_sliding_aux(x, d->u, d->p, aux);
  return aux[index];
}

/* the integrator's callbacks */
static int rw_cb_rhs(void *vc, double t, const double *x, double *out) {
  rw_ctx *c = (rw_ctx *)vc;
  (void)t;
  return rw_rhs_of(c->d, c->mode, x, out);
}

static double rw_cb_event(void *vc, int i, double t, const double *x) {
  rw_ctx *c = (rw_ctx *)vc;
  (void)t;
  if (c->refine) return rw_sw(c->d, SC_MODE_sliding, SC_AUX_sliding_slip_speed, x) - c->lim;
  if (c->mode == SC_MODE_rolling) {
    if (i == 0) return rw_sw(c->d, SC_MODE_rolling, SC_AUX_rolling_stick_margin, x);
    return fabs(rw_sw(c->d, SC_MODE_rolling, SC_AUX_rolling_cos_psi, x)) - c->d->singular_tol;
  }
  return rw_sw(c->d, SC_MODE_sliding, SC_AUX_sliding_slip_speed, x) - c->d->slip_tol;
}

static const char *rw_mode_name(long mode) { return mode == SC_MODE_rolling ? "rolling" : "sliding"; }

/* OdeEngine._start: restart the integrator at (t, x) of the current mode; h0 <= 0: starting step */
static int rw_start(rw_inst *d, double h0, char *msg, size_t msglen) {
  static const int dirs[2] = {-1, -1};
  rw_ctx c;
  double f[NXS];
  long i, n = rw_nx(d->mode);
  c.d = d;
  c.mode = d->mode;
  c.refine = 0;
  c.lim = 0.0;
  c.err = 0;
  if (rw_rhs_of(d, d->mode, d->x, f) || !dp_finite(f, n)) {
    snprintf(msg, msglen, "non-finite derivative at t=%g in mode '%s' (state", d->t, rw_mode_name(d->mode));
    for (i = 0; i < n; i++) {
      size_t l = strlen(msg);
      snprintf(msg + l, msglen > l ? msglen - l : 0, " %g", d->x[i]);
    }
    {
      size_t l = strlen(msg);
      snprintf(msg + l, msglen > l ? msglen - l : 0, "); check parameters and initial state");
    }
    return 1;
  }
  if (dp_init(&d->integ, rw_cb_rhs, rw_cb_event, &c, d->t, d->x, n, d->rtol, d->atol, h0,
              d->mode == SC_MODE_rolling ? 2 : 1, dirs)) {
    snprintf(msg, msglen, "non-finite initial state or derivative at t=%g", d->t);
    return 1;
  }
  d->has_pending = 0;
  return 0;
}

/* state_by_name: the rolling state of a sliding state (psi, Omega, p) */
static void rw_sliding_to_rolling(const double *xs, double *xr) {
  xr[SC_X_rolling_psi] = xs[SC_X_sliding_psi];
  xr[SC_X_rolling_Omega] = xs[SC_X_sliding_Omega];
  xr[SC_X_rolling_p] = xs[SC_X_sliding_p];
}

/* the sliding state of a rolling state: its states plus the rolling aux p_dot, phi_dot */
static void rw_rolling_to_sliding(const rw_inst *d, const double *xr, double *xs) {
  double aux[SC_NAUX_rolling];
  rw_rolling_aux(xr, d->u, d->p, aux);
  xs[SC_X_sliding_psi] = xr[SC_X_rolling_psi];
  xs[SC_X_sliding_Omega] = xr[SC_X_rolling_Omega];
  xs[SC_X_sliding_p] = xr[SC_X_rolling_p];
  xs[SC_X_sliding_p_dot] = aux[SC_AUX_rolling_p_dot];
  xs[SC_X_sliding_phi_dot] = aux[SC_AUX_rolling_phi_dot];
}

/* ---- the sliding-contact rules (hybrid_rules.SlidingContact) ------------------------------------ */
#define SI SC_X_sliding_p_dot
#define SJ SC_X_sliding_phi_dot

static void rw_JvP(const rw_inst *d, const double *x, double J[2][NXS]) {
  double out[2 * NXS];
  int r, c;
  rw_sliding_JvP(x, d->u, d->p, out);
  for (r = 0; r < 2; r++)
    for (c = 0; c < NXS; c++) J[r][c] = out[c * 2 + r]; /* .reshape(n, 2).T */
}

/* np.linalg.solve of a 2x2 system (LAPACK dgesv: partial pivoting, the multiplier by the reciprocal) */
static int rw_solve2(double a00, double a01, double a10, double a11, double b0, double b1, double *x0, double *x1) {
  double l, u11, y1;
  if (fabs(a10) > fabs(a00)) {
    double t;
    t = a00; a00 = a10; a10 = t;
    t = a01; a01 = a11; a11 = t;
    t = b0; b0 = b1; b1 = t;
  }
  if (a00 == 0.0) return 1;
  l = a10 * (1.0 / a00);
  u11 = a11 - l * a01;
  if (u11 == 0.0) return 1;
  y1 = b1 - l * b0;
  *x1 = y1 / u11;
  *x0 = (b0 - a01 * *x1) / a00;
  return 0;
}

static double rw_norm2(double a, double b) { return sqrt(a * a + b * b); }

/* J (2 x n) @ v (n), in numpy's order for n = 5 (measured: a BLAS gemv kernel, ((p0 + p2) + (p1 + p3))
   then fused multiply-adds of the remaining terms); left to right for n < 4 */
static void rw_matvec(double J[2][NXS], const double *v, double *out) {
  int r, c;
  for (r = 0; r < 2; r++) {
    double acc = 0.0;
    if (NXS >= 4) {
      acc = (J[r][0] * v[0] + J[r][2] * v[2]) + (J[r][1] * v[1] + J[r][3] * v[3]);
      for (c = 4; c < NXS; c++) acc = fma(J[r][c], v[c], acc);
    } else {
      for (c = 0; c < NXS; c++) acc += J[r][c] * v[c];
    }
    out[r] = acc;
  }
}

static int rw_project_no_slip(const rw_inst *d, const double *xs, double *out) {
  double J[2][NXS], v[2], s0, s1;
  int i;
  rw_JvP(d, xs, J);
  rw_sliding_vP(xs, d->u, d->p, v);
  if (rw_solve2(J[0][SI], J[0][SJ], J[1][SI], J[1][SJ], v[0], v[1], &s0, &s1)) return 1;
  for (i = 0; i < NXS; i++) out[i] = xs[i];
  out[SI] -= s0;
  out[SJ] -= s1;
  return 0;
}

static int rw_rhs_wsd(const rw_inst *d, const double *x, const double *e, double *out) {
  double J[2][NXS], v[2], s0, s1, xe[NXS];
  int i;
  rw_JvP(d, x, J);
  rw_sliding_vP(x, d->u, d->p, v);
  if (rw_solve2(J[0][SI], J[0][SJ], J[1][SI], J[1][SJ], 1e-9 * e[0] - v[0], 1e-9 * e[1] - v[1], &s0, &s1)) return 1;
  for (i = 0; i < NXS; i++) xe[i] = x[i];
  xe[SI] += s0;
  xe[SJ] += s1;
  return rw_sliding_rhs(xe, d->u, d->p, out);
}

typedef struct rw_gctx {
  double B00, B01, B10, B11, a0x, a0y;
} rw_gctx;

static double rw_slip_g(const rw_gctx *g, double s) {
  double x0, x1;
  if (rw_solve2(1.0 - g->B00 / s, 0.0 - g->B01 / s, 0.0 - g->B10 / s, 1.0 - g->B11 / s, g->a0x, g->a0y, &x0, &x1))
    return NAN;
  return rw_norm2(x0, x1) - s;
}

/* locate_root on g(s) (the same routine as the integrator's, on a scalar function) */
static double rw_root_g(const rw_gctx *gc, double a, double b, double fa, double fb, double tol) {
  int n = 0, side = 0, stall = 0;
  double width;
  if (fb == 0.0) return b;
  width = fabs(b - a);
  while (fabs(b - a) > tol && n < 200) {
    double c, fc, nw;
    if (stall >= 2) {
      c = 0.5 * (a + b);
      stall = 0;
    } else {
      double lo = a < b ? a : b, hi = a > b ? a : b;
      c = b - fb * (b - a) / (fb - fa);
      if (!(lo < c && c < hi)) c = 0.5 * (a + b);
    }
    fc = rw_slip_g(gc, c);
    n += 1;
    if (fc == 0.0) return c;
    if ((fc > 0) == (fb > 0)) {
      b = c; fb = fc;
      if (side == 1) fa *= 0.5;
      side = 1;
    } else {
      a = c; fa = fc;
      if (side == -1) fb *= 0.5;
      side = -1;
    }
    nw = fabs(b - a);
    stall = nw > 0.5 * width ? stall + 1 : 0;
    if (stall == 0) width = nw;
  }
  return b;
}

/* SlidingContact.slip_start: 1 = a slip starts (t_out, x_out), 0 = no slip develops, -1 = error */
static int rw_slip_start(const rw_inst *d, double t, const double *xs_in, double slip_tol, double *t_out,
                         double *x_out) {
  double xs[NXS], J[2][NXS], f[NXS], ap[2], am[2], a2[2], e[2], s_hi, s_lo, g_lo, g_hi, s, ax, ay, na, tau;
  double fe[NXS], x1[NXS], f1[NXS], nB, tr, det, sq;
  rw_gctx gc;
  int i;
  if (rw_project_no_slip(d, xs_in, xs)) return -1;
  rw_JvP(d, xs, J);
  e[0] = 1.0; e[1] = 0.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, ap);
  e[0] = -1.0; e[1] = 0.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, am);
  e[0] = 0.0; e[1] = 1.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, a2);
  gc.a0x = 0.5 * (ap[0] + am[0]);
  gc.a0y = 0.5 * (ap[1] + am[1]);
  gc.B00 = 0.5 * (ap[0] - am[0]);
  gc.B10 = 0.5 * (ap[1] - am[1]);
  gc.B01 = a2[0] - gc.a0x;
  gc.B11 = a2[1] - gc.a0y;
  /* ||B||_2: the largest singular value, sqrt of the largest eigenvalue of B^T B */
  tr = gc.B00 * gc.B00 + gc.B01 * gc.B01 + gc.B10 * gc.B10 + gc.B11 * gc.B11;
  det = gc.B00 * gc.B11 - gc.B01 * gc.B10;
  sq = 0.25 * tr * tr - det * det;
  nB = sqrt(0.5 * tr + sqrt(sq > 0 ? sq : 0.0));
  s_hi = (rw_norm2(gc.a0x, gc.a0y) + nB) * 1.01 + 1e-300;
  s_lo = s_hi * 1e-12;
  g_lo = rw_slip_g(&gc, s_lo);
  g_hi = rw_slip_g(&gc, s_hi);
  if (!(g_lo > 0 && 0 > g_hi)) return 0;
  s = rw_root_g(&gc, s_hi, s_lo, g_hi, g_lo, 1e-13 * s_hi);
  if (rw_solve2(1.0 - gc.B00 / s, 0.0 - gc.B01 / s, 0.0 - gc.B10 / s, 1.0 - gc.B11 / s, gc.a0x, gc.a0y, &ax, &ay))
    return -1;
  na = rw_norm2(ax, ay);
  e[0] = ax / na;
  e[1] = ay / na;
  if (rw_rhs_wsd(d, xs, e, fe)) return -1;
  tau = dp_min(4 * slip_tol / s, 1e-4);
  for (i = 0; i < NXS; i++) x1[i] = xs[i] + tau * fe[i];
  if (rw_sliding_rhs(x1, d->u, d->p, f1)) return -1;
  *t_out = t + tau;
  for (i = 0; i < NXS; i++) x_out[i] = xs[i] + 0.5 * tau * (fe[i] + f1[i]);
  for (i = 0; i < NXS; i++)
    if (!isfinite(x_out[i])) return -1;
  return 1;
}

/* SlidingContact.refine_slip: a tight sub-integration to slip_tol/1000 (falls back to (tA, xA)) */
static void rw_refine_slip(rw_inst *d, double tA, const double *xA, double slip_tol, double *t_out, double *x_out) {
  static const int dirs[1] = {-1};
  double J[2][NXS], f[NXS], a[2], horizon, t_target;
  dp_state sub;
  dp_hit hit;
  rw_ctx c;
  long i, nsteps = 0;
  *t_out = tA;
  for (i = 0; i < NXS; i++) x_out[i] = xA[i];
  rw_JvP(d, xA, J);
  if (rw_sliding_rhs(xA, d->u, d->p, f)) return;
  rw_matvec(J, f, a);
  horizon = 20 * slip_tol / dp_max(rw_norm2(a[0], a[1]), 1e-300);
  c.d = d;
  c.mode = SC_MODE_sliding;
  c.refine = 1;
  c.lim = 1e-3 * slip_tol;
  c.err = 0;
  if (dp_init(&sub, rw_cb_rhs, rw_cb_event, &c, tA, xA, NXS, 1e-12, 1e-14, 0.0, 1, dirs)) return;
  t_target = tA + horizon;
  while (sub.t < t_target) {
    if (nsteps >= 5000) return;
    nsteps++;
    if (dp_step(&sub, rw_cb_rhs, rw_cb_event, &c, t_target, &hit)) return;
    if (hit.found) {
      *t_out = hit.t;
      for (i = 0; i < NXS; i++) x_out[i] = hit.x[i];
      return;
    }
  }
}

/* SlidingContact.slip_zero */
static int rw_slip_zero(rw_inst *d, double t0, const double *x0, double slip_tol, double *t_out, double *x_out) {
  double tA, xA[NXS], v[2], e[2], nv, f[NXS], t, x[NXS], J[2][NXS], a[2];
  int k;
  long i;
  rw_refine_slip(d, t0, x0, slip_tol, &tA, xA);
  rw_sliding_vP(xA, d->u, d->p, v);
  nv = dp_max(rw_norm2(v[0], v[1]), 1e-300);
  e[0] = v[0] / nv;
  e[1] = v[1] / nv;
  if (rw_sliding_rhs(xA, d->u, d->p, f)) return 1;
  t = tA;
  for (i = 0; i < NXS; i++) x[i] = xA[i];
  for (k = 0; k < 2; k++) {
    double aa, dt, t_new, xp[NXS], fp[NXS];
    rw_sliding_vP(x, d->u, d->p, v);
    rw_JvP(d, x, J);
    rw_matvec(J, f, a);
    aa = a[0] * a[0] + a[1] * a[1];
    if (aa == 0.0) break;
    dt = -(v[0] * a[0] + v[1] * a[1]) / aa;
    dt = dp_max(-fabs(t - tA), dp_min(dt, 8 * slip_tol / sqrt(aa)));
    t_new = t + dt;
    for (i = 0; i < NXS; i++) xp[i] = x[i] + dt * f[i];
    if (rw_rhs_wsd(d, xp, e, fp)) return 1;
    for (i = 0; i < NXS; i++) x[i] = x[i] + 0.5 * dt * (f[i] + fp[i]);
    t = t_new;
    if (rw_rhs_wsd(d, x, e, f)) return 1;
  }
  *t_out = t;
  for (i = 0; i < NXS; i++) x_out[i] = x[i];
  return 0;
}

static int rw_can_roll(const rw_inst *d, const double *xr) {
  return fabs(rw_sw(d, SC_MODE_rolling, SC_AUX_rolling_cos_psi, xr)) > d->singular_tol &&
         rw_sw(d, SC_MODE_rolling, SC_AUX_rolling_stick_margin, xr) >= 0;
}

static int rw_is_chattering(const rw_inst *d) {
  long n = d->chatter_count, m = d->n_switch, i;
  const double *st = d->switch_times;
  if (m < n) return 0;
  if (!(st[m - 1] - st[m - n] < (double)(n - 1) * d->chatter_dt)) return 0;
  for (i = m - n; i < m - 1; i++)
    if (!(st[i + 1] - st[i] < d->chatter_dt)) return 0;
  return 1;
}

static void rw_note(char *msg, size_t msglen, double te, const char *name, long a, long b) {
  size_t l = strlen(msg);
  if (l + 1 >= msglen) return;
  snprintf(msg + l, msglen - l, "%st=%.12g: event '%s': mode %s -> %s", l ? "\n" : "", te, name, rw_mode_name(a),
           rw_mode_name(b));
}

/* RollingSlidingEngine._switch at the pending hit */
static int rw_switch(rw_inst *d, char *note, size_t notelen, char *msg, size_t msglen) {
  double te = d->pend_t, xe[NXS], h_prev = d->integ.h, t_new = te, x_new[NXS], t_ev = te;
  long idx = d->pend_index, new_mode, i;
  const char *name;
  for (i = 0; i < NXS; i++) xe[i] = d->pend_x[i];
  if (d->mode == SC_MODE_rolling && idx == 1) {
    snprintf(msg, msglen, "the caster reached the singular surface cos(psi) = 0 at t=%.10g (psi = %+.6f rad, |cos psi| "
             "<= %g) of the rolling equations (Eq. 2); the FMU cannot continue", te, xe[0], d->singular_tol);
    return 1;
  }
  if (d->mode == SC_MODE_rolling) {
    double xs[NXS];
    int r;
    rw_rolling_to_sliding(d, xe, xs);
    r = rw_slip_start(d, te, xs, d->slip_tol, &t_new, x_new);
    if (r <= 0) {
      snprintf(msg, msglen, "at t=%.10g rolling is no longer admissible but no slip develops (mu_d >= mu_s?)", te);
      return 1;
    }
    new_mode = SC_MODE_sliding;
    name = "stick_margin";
    t_ev = te;
  } else {
    double tz, xz[NXS], v[2], xr[NXR];
    if (rw_slip_zero(d, te, xe, d->slip_tol, &tz, xz)) {
      snprintf(msg, msglen, "at t=%.10g the slip-zero extrapolation failed (singular contact Jacobian)", te);
      return 1;
    }
    rw_sliding_vP(xz, d->u, d->p, v);
    if (rw_norm2(v[0], v[1]) > 0.1 * d->slip_tol) { /* near miss: sliding goes on from the event point */
      d->mode = SC_MODE_sliding;
      d->t = te;
      for (i = 0; i < NXS; i++) d->x[i] = xe[i];
      return rw_start(d, h_prev, msg, msglen);
    }
    rw_sliding_to_rolling(xz, xr);
    if (rw_can_roll(d, xr)) {
      new_mode = SC_MODE_rolling;
      t_new = tz;
      for (i = 0; i < NXR; i++) x_new[i] = xr[i];
      name = "slip_speed";
      t_ev = tz;
    } else {
      int r = rw_slip_start(d, tz, xz, d->slip_tol, &t_new, x_new);
      if (r <= 0) {
        snprintf(msg, msglen, "at t=%.10g the slip vanished, rolling needs more than mu_s N, yet no slip develops "
                 "(inconsistent friction data)", tz);
        return 1;
      }
      new_mode = SC_MODE_sliding;
      name = "slip_reversal";
      t_ev = tz;
    }
  }
  if (d->n_switch >= d->chatter_count || d->n_switch >= RW_CHATTER_MAX) {
    long drop = d->n_switch - (d->chatter_count - 1);
    for (i = 0; i + drop < d->n_switch; i++) d->switch_times[i] = d->switch_times[i + drop];
    d->n_switch -= drop;
  }
  d->switch_times[d->n_switch++] = t_ev;
  if (rw_is_chattering(d)) {
    snprintf(msg, msglen, "stick-slip chattering at t=%.10g: %ld consecutive switches each within %g s (the "
             "trajectory grazes the boundary of condition (4))", d->switch_times[d->n_switch - 1], d->chatter_count,
             d->chatter_dt);
    return 1;
  }
  rw_note(note, notelen, t_ev, name, d->mode, new_mode);
  d->n_events += 1;
  d->mode = new_mode;
  d->t = t_new;
  for (i = 0; i < rw_nx(new_mode); i++) d->x[i] = x_new[i];
  return rw_start(d, h_prev, msg, msglen);
}

/* OdeEngine.state_at */
static int rw_state_at(const rw_inst *d, double t, double *out) {
  const dp_state *s = &d->integ;
  long i;
  if (t == s->t || (t < s->t && s->t_old == s->t)) {
    for (i = 0; i < s->nx; i++) out[i] = s->x[i];
    return 0;
  }
  if (!(s->t_old <= t && t <= s->t)) return 1;
  dp_dense(s, t, out);
  return 0;
}

/* ---- the component interface ------------------------------------------------------------------- */
size_t sc_instance_size(const double *params) {
  (void)params;
  return sizeof(rw_inst);
}

void sc_get_info(sc_info *info) {
  info->n_params = SC_N_PARAMS;
  info->n_inputs = SC_N_INPUTS;
  info->n_outputs = SC_N_OUTPUTS;
}

void sc_set_stop_time(void *vinst, double t_stop) {
  rw_inst *d = (rw_inst *)vinst;
  d->t_stop = isnan(t_stop) ? INFINITY : t_stop;
}

static void rw_take_inputs(rw_inst *d, const double *inputs, double *u, double *v) {
  int i;
  for (i = 0; i < SC_NU; i++) u[i] = d->u[i];
  *v = d->p[SC_SPEED_P];
  for (i = 0; i < SC_N_INPUTS; i++) {
    if (SC_INPUT_KIND[i] == 'u')
      u[SC_INPUT_INDEX[i]] = inputs[i];
    else if (SC_INPUT_INDEX[i] == SC_SPEED_P)
      *v = inputs[i];
  }
}

int sc_configure(void *vinst, const double *params, const double *inputs, double t0, char *msg, size_t msglen) {
  rw_inst *d = (rw_inst *)vinst;
  double xr[NXR];
  int i;
  msg[0] = '\0';
  memset(d, 0, sizeof(*d));
  for (i = 0; i < SC_NP; i++) d->p[i] = SC_P_DEFAULT[i];
  for (i = 0; i < SC_NU; i++) d->u[i] = SC_U_DEFAULT[i];
  for (i = 0; i < SC_N_PARAMS; i++) {
    if (SC_PARAM_ROLE[i] == 'p' && SC_PARAM_INDEX[i] >= 0) d->p[SC_PARAM_INDEX[i]] = params[i];
    if (SC_PARAM_ROLE[i] == 'x' && SC_PARAM_INDEX[i] >= 0 && SC_PARAM_INDEX[i] < NXR) xr[SC_PARAM_INDEX[i]] = params[i];
  }
  for (i = 0; i < SC_N_INPUTS; i++) {
    d->u_in[i] = inputs[i];
    if (SC_INPUT_KIND[i] == 'u')
      d->u[SC_INPUT_INDEX[i]] = inputs[i];
    else
      d->p[SC_INPUT_INDEX[i]] = inputs[i];
  }
  d->rtol = params[SC_PAR_rtol];
  d->atol = params[SC_PAR_atol];
  if (!(d->rtol > 0 && d->atol > 0 && isfinite(d->rtol) && isfinite(d->atol))) {
    snprintf(msg, msglen, "tolerances rtol=%g, atol=%g must be finite and > 0", d->rtol, d->atol);
    return 1;
  }
  d->singular_tol = SC_CONTACT_singular_tol;
  d->chatter_count = (long)SC_CONTACT_chatter_count;
  d->chatter_dt = SC_CONTACT_chatter_dt;
  if (d->chatter_count < 2 || d->chatter_count > RW_CHATTER_MAX) d->chatter_count = 20;
#ifdef SC_CONTACT_slip_tol
  d->slip_tol = SC_CONTACT_slip_tol;
#else
  /* default_slip_tol(rtol, v) = min(1e3 rtol, 1e-4) max(v, 1e-3) (v: the towing speed at initialisation) */
  d->slip_tol = dp_min(1e3 * d->rtol, 1e-4) * dp_max(d->p[SC_SPEED_P], 1e-3);
#endif
  d->mode = SC_MODE_rolling;
  for (i = 0; i < NXR; i++) d->x[i] = xr[i];
  if (!dp_finite(d->x, NXR) || !dp_finite(d->p, SC_NP) || !dp_finite(d->u, SC_NU)) {
    snprintf(msg, msglen, "non-finite parameter, initial state or input");
    return 1;
  }
  d->t = t0;
  d->t_stop = INFINITY;
  d->has_pending = 0;
  d->n_events = 0;
  d->in_new = 0;
  if (rw_start(d, 0.0, msg, msglen)) return 1;
  if (d->p[SC_P_mu_d] > d->p[SC_P_mu_s]) {
    snprintf(msg, msglen, "mu_d = %g > mu_s = %g: dynamic friction above static friction makes stick/slip switching "
             "ill-posed; give mu_d <= mu_s", d->p[SC_P_mu_d], d->p[SC_P_mu_s]);
    return 1;
  }
  if (fabs(rw_sw(d, SC_MODE_rolling, SC_AUX_rolling_cos_psi, d->x)) <= d->singular_tol) {
    snprintf(msg, msglen, "initial psi = %g lies on the singular surface cos(psi) = 0 of the rolling equations; start "
             "with |psi| < pi/2", d->x[0]);
    return 1;
  }
  if (rw_sw(d, SC_MODE_rolling, SC_AUX_rolling_stick_margin, d->x) < 0) {
    double xs[NXS], ts, x1[NXS];
    int r;
    rw_rolling_to_sliding(d, d->x, xs);
    r = rw_slip_start(d, d->t, xs, d->slip_tol, &ts, x1);
    if (r < 0) {
      snprintf(msg, msglen, "the initial slip start failed (singular contact Jacobian)");
      return 1;
    }
    if (r == 1) {
      double tt0 = d->t;
      d->mode = SC_MODE_sliding;
      d->t = ts;
      for (i = 0; i < NXS; i++) d->x[i] = x1[i];
      d->n_events += 1;
      if (rw_start(d, 0.0, msg, msglen)) return 1;
      d->t = tt0; /* the FMU stays at the start time; the restart state holds until ts */
    }
  }
  {
    double out[SC_N_OUTPUTS];
    sc_outputs(d, out);
    for (i = 0; i < SC_N_OUTPUTS; i++)
      if (!isfinite(out[i])) {
        snprintf(msg, msglen, "the initial output %s = %g is not finite: the parameters or inputs are outside what "
                 "the model can evaluate in double precision", SC_OUTPUT_NAME[i], out[i]);
        return 1;
      }
  }
  return 0;
}

void sc_set_inputs(void *vinst, const double *inputs) {
  rw_inst *d = (rw_inst *)vinst;
  int i;
  for (i = 0; i < SC_N_INPUTS; i++) d->u_in[i] = inputs[i];
  d->in_new = 1;
}

/* OdeEngine.set_inputs */
static int rw_apply_inputs(rw_inst *d, char *msg, size_t msglen) {
  double u[SC_NU], v, dv = 0.0, x[NXS];
  int i, changed = 0;
  long n = rw_nx(d->mode);
  rw_take_inputs(d, d->u_in, u, &v);
  for (i = 0; i < SC_NU; i++) changed |= u[i] != d->u[i];
  if (v != d->p[SC_SPEED_P]) {
    changed = 1;
    dv = v - d->p[SC_SPEED_P];
  }
  if (!changed) return 0;
  if (rw_state_at(d, d->t, x)) {
    snprintf(msg, msglen, "internal: state requested at t=%.17g outside the last step", d->t);
    return 1;
  }
  if (dv != 0.0) {
    double j[NXS];
    if (d->mode == SC_MODE_rolling)
      rw_rolling_dv(x, d->u, d->p, j);
    else
      rw_sliding_dv(x, d->u, d->p, j);
    for (i = 0; i < n; i++) x[i] = x[i] + j[i] * dv;
  }
  for (i = 0; i < SC_NU; i++) d->u[i] = u[i];
  d->p[SC_SPEED_P] = v;
  for (i = 0; i < n; i++) d->x[i] = x[i];
  return rw_start(d, d->integ.h, msg, msglen);
}

int sc_do_step(void *vinst, double t, double hstep, long max_internal_steps, char *msg, size_t msglen) {
  rw_inst *d = (rw_inst *)vinst;
  double t_end = t + hstep, x[NXS];
  long n_ev = 0, steps = 0, i, n;
  char err[512];
  msg[0] = '\0';
  err[0] = '\0';
  if (d->in_new) {
    if (rw_apply_inputs(d, err, sizeof err)) {
      snprintf(msg, msglen, "%s", err);
      return 1;
    }
    d->in_new = 0;
  }
  for (;;) {
    if (d->has_pending && d->pend_t <= t_end) {
      d->has_pending = 0;
      if (rw_switch(d, msg, msglen, err, sizeof err)) {
        snprintf(msg, msglen, "%s", err);
        return 1;
      }
      n_ev += 1;
      if (n_ev > SC_MAX_EVENTS_PER_STEP) {
        snprintf(msg, msglen, "more than %d mode switches in one communication step at t=%g (chattering); use a "
                 "smaller step or check the parameters", SC_MAX_EVENTS_PER_STEP, d->t);
        return 1;
      }
      continue;
    }
    if (d->integ.t >= t_end) break;
    if (d->has_pending) break;
    {
      double limit = d->t_stop > t_end ? d->t_stop : t_end;
      dp_hit hit;
      rw_ctx c;
      int r;
      if (steps >= max_internal_steps) {
        snprintf(msg, msglen, "more than %ld integrator steps in one communication step (t=%.10g, step size %g "
                 "in mode '%s'): the equations are too stiff for the tolerances (a huge damping or stiffness?); "
                 "check the parameters", max_internal_steps, d->integ.t, d->integ.h, rw_mode_name(d->mode));
        return 1;
      }
      steps++;
      c.d = d;
      c.mode = d->mode;
      c.refine = 0;
      c.lim = 0.0;
      c.err = 0;
      r = dp_step(&d->integ, rw_cb_rhs, rw_cb_event, &c, limit, &hit);
      if (r) {
        snprintf(msg, msglen, "step size underflow at t=%.17g (h=%.3g) in mode '%s': the equations are singular or "
                 "extremely stiff here; check the model/state or loosen rtol/atol", d->integ.t, d->integ.h,
                 rw_mode_name(d->mode));
        return 1;
      }
      if (hit.found) {
        d->has_pending = 1;
        d->pend_index = hit.index;
        d->pend_t = hit.t;
        for (i = 0; i < NXS; i++) d->pend_x[i] = i < d->integ.nx ? hit.x[i] : 0.0;
      }
    }
  }
  d->t = t_end;
  if (rw_state_at(d, t_end, x)) {
    snprintf(msg, msglen, "internal: state requested at t=%.17g outside the last step", t_end);
    return 1;
  }
  n = rw_nx(d->mode);
  for (i = 0; i < n; i++) d->x[i] = x[i];
  if (!dp_finite(d->x, n)) {
    snprintf(msg, msglen, "non-finite state at t=%g in mode '%s'", t_end, rw_mode_name(d->mode));
    return 1;
  }
  {
    double out[SC_N_OUTPUTS];
    sc_outputs(d, out);
    for (i = 0; i < SC_N_OUTPUTS; i++)
      if (!isfinite(out[i])) {
        snprintf(msg, msglen, "non-finite output %s = %g at t=%g", SC_OUTPUT_NAME[i], out[i], t_end);
        return 1;
      }
  }
  return 0;
}

/* OdeEngine.outputs: the ports at the stored inputs (a new towing speed shows its velocity jump) */
void sc_outputs(const void *vinst, double *out) {
  const rw_inst *d = (const rw_inst *)vinst;
  double p[SC_NP], u[SC_NU], v, dv, x[NXS], ports[SC_FN_rolling_ports_NOUT > SC_FN_sliding_ports_NOUT
                                                         ? SC_FN_rolling_ports_NOUT : SC_FN_sliding_ports_NOUT];
  long i, n = rw_nx(d->mode);
  int k;
  for (i = 0; i < SC_NP; i++) p[i] = d->p[i];
  rw_take_inputs((rw_inst *)d, d->u_in, u, &v);
  dv = v - p[SC_SPEED_P];
  p[SC_SPEED_P] = v;
  for (i = 0; i < n; i++) x[i] = d->x[i];
  if (dv != 0.0) {
    double j[NXS];
    if (d->mode == SC_MODE_rolling)
      rw_rolling_dv(d->x, d->u, d->p, j);
    else
      rw_sliding_dv(d->x, d->u, d->p, j);
    for (i = 0; i < n; i++) x[i] = x[i] + j[i] * dv;
  }
  if (d->mode == SC_MODE_rolling)
    rw_rolling_ports(x, u, p, ports);
  else
    rw_sliding_ports(x, u, p, ports);
  for (k = 0; k < SC_N_OUTPUTS; k++) out[k] = 0.0;
  for (k = 0; k < SC_N_OUTPUTS && k < SC_FN_rolling_ports_NOUT; k++) out[k] = ports[k];
  out[SC_OUT_mode] = d->mode == SC_MODE_rolling ? SC_MODE_CODE_rolling : SC_MODE_CODE_sliding;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const rw_inst *d = (const rw_inst *)vinst;
  const dp_state *s = &d->integ;
  long n = rw_nx(d->mode);
  int ok = (d->mode == SC_MODE_rolling || d->mode == SC_MODE_sliding) && s->nx == n &&
           s->nev == (d->mode == SC_MODE_rolling ? 2 : 1) && d->n_switch >= 0 && d->n_switch <= RW_CHATTER_MAX &&
           d->chatter_count >= 2 && d->chatter_count <= RW_CHATTER_MAX && (d->has_pending == 0 || d->has_pending == 1) &&
           d->pend_index >= 0 && d->pend_index < s->nev && (d->in_new == 0 || d->in_new == 1);
  (void)params;
  ok = ok && isfinite(d->t) && dp_finite(d->x, n) && dp_finite(d->p, SC_NP) && dp_finite(d->u, SC_NU) &&
       dp_finite(s->x, n) && dp_finite(s->k, n) && isfinite(s->t) && isfinite(s->h) && s->h > 0 && d->rtol > 0 &&
       d->atol > 0 && s->rtol == d->rtol && s->atol == d->atol;
  if (!ok) {
    snprintf(msg, msglen, "rigid wheel state: mode, sizes, counters or numbers out of range");
    return 1;
  }
  return 0;
}
