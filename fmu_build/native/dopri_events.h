/* dopri_events.h -- Dormand-Prince 5(4) with dense output and event location, in C.
 *
 * A port of shimmy_fmu/runtime/integrator.py (DormandPrince.step/_locate_events/dense/_initial_step,
 * locate_root) for the native rigid-wheel component: the same tableau, error norm, step-size controller,
 * clipping rule, starting step, Shampine's dense output, event test and Illinois root finder.
 *
 * Arithmetic: the Python integrator computes its stage sums with numpy (np.dot of a coefficient vector
 * with the stage matrix, K.T @ P, Q @ theta).  Where the order numpy uses on this platform is known it is
 * mirrored (measured against numpy 2.x with its bundled OpenBLAS on x86-64: see dp_vecdot; K.T @ P
 * is a fused multiply-add chain; Q @ theta is (p0 + p2) + (p1 + p3)); elsewhere sums run left to right.  So results agree with the Python
 * integrator to rounding, usually bit for bit, not guaranteed bit for bit on every platform.
 *
 * Header-only (static functions); no allocation: the integrator's whole state is the dp_state struct
 * (plain numbers), the right-hand side and the event functions are called through a context pointer.
 */
#ifndef SHIMMY_DOPRI_EVENTS_H
#define SHIMMY_DOPRI_EVENTS_H

#include <math.h>
#include <string.h>

#ifndef DP_NXMAX
#define DP_NXMAX 8
#endif
#define DP_NEVMAX 2

/* rhs(ctx, t, x, out): 0 ok; nonzero = evaluation error.  event(ctx, i, t, x): g_i(t, x). */
typedef int (*dp_rhs_fn)(void *ctx, double t, const double *x, double *out);
typedef double (*dp_event_fn)(void *ctx, int i, double t, const double *x);

typedef struct dp_state {
  long nx, nev;
  double rtol, atol, h_max, event_tol;
  double t, h, t_old, h_last;
  double x[DP_NXMAX], k[DP_NXMAX], x_old[DP_NXMAX];
  double K[7][DP_NXMAX];
  double g[DP_NEVMAX], g_new[DP_NEVMAX];
  int ev_dir[DP_NEVMAX];
  long n_steps, n_rejected, n_fevals;
} dp_state;

typedef struct dp_hit {
  int found, index, direction;
  double t;
  double x[DP_NXMAX];
} dp_hit;

static const double DP_C[6] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0};
static const double DP_A[6][5] = {{0, 0, 0, 0, 0},
                                  {1.0 / 5, 0, 0, 0, 0},
                                  {3.0 / 40, 9.0 / 40, 0, 0, 0},
                                  {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0},
                                  {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0},
                                  {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656}};
static const double DP_B[6] = {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84};
static const double DP_E[7] = {-71.0 / 57600, 0.0, 71.0 / 16695, -71.0 / 1920, 17253.0 / 339200, -22.0 / 525, 1.0 / 40};
static const double DP_P[7][4] = {
    {1.0, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0.0, 0.0, 0.0, 0.0},
    {0.0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933, 87487479700.0 / 32700410799},
    {0.0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0.0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408, 701980252875.0 / 199316789632},
    {0.0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0.0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423}};

/* numpy's np.dot(coefficients[m], K[:m]) for column `col` of an nx-column stage matrix (measured, see
   the header comment): with fewer than 4 columns, m < 4 terms left to right and m >= 4 as
   ((p0 + p1) + (p2 + p3)) + p4 + ...; with 4 or more columns (a BLAS gemv kernel), rows in blocks of 4,
   in the columns of the 4-wide vector part y += fma(a2, k2, p0) + fma(a3, k3, p1) per block,
   y += (p0 + p1) for a remaining pair and y += p for a last row; in the tail columns
   y += ((p0 + p1) + p2) + p3 per block, (y + p0) + p1 for a pair, y + p for a last row. */
static inline double dp_vecdot(const double *a, double K[][DP_NXMAX], int m, int col, long nx) {
  double acc;
  int j;
  if (nx < 4) {
    if (m < 4) {
      acc = 0.0;
      for (j = 0; j < m; j++) acc += a[j] * K[j][col];
      return acc;
    }
    acc = (a[0] * K[0][col] + a[1] * K[1][col]) + (a[2] * K[2][col] + a[3] * K[3][col]);
    for (j = 4; j < m; j++) acc += a[j] * K[j][col];
    return acc;
  }
  acc = 0.0;
  j = 0;
  if (col < 4 * (nx / 4)) {
    for (; m - j >= 4; j += 4)
      acc = acc + (fma(a[j + 2], K[j + 2][col], a[j] * K[j][col]) + fma(a[j + 3], K[j + 3][col], a[j + 1] * K[j + 1][col]));
    if (m - j >= 2) {
      acc = acc + (a[j] * K[j][col] + a[j + 1] * K[j + 1][col]);
      j += 2;
    }
  } else {
    for (; m - j >= 4; j += 4)
      acc = acc + (((a[j] * K[j][col] + a[j + 1] * K[j + 1][col]) + a[j + 2] * K[j + 2][col]) + a[j + 3] * K[j + 3][col]);
    if (m - j >= 2) {
      acc = (acc + a[j] * K[j][col]) + a[j + 1] * K[j + 1][col];
      j += 2;
    }
  }
  if (m - j >= 1) acc = acc + a[j] * K[j][col];
  return acc;
}

/* np.spacing(x) for x > 0 */
static inline double dp_spacing(double x) { return nextafter(x, INFINITY) - x; }

static inline double dp_max(double a, double b) { return b > a ? b : a; }  /* Python max(a, b) */
static inline double dp_min(double a, double b) { return b < a ? b : a; }  /* Python min(a, b) */

/* the sum of n terms as np.sum/np.mean for n < 8 (left to right from 0.0) */
static inline double dp_norm_sq_mean(const double *v, long n) {
  double acc = 0.0;
  long i;
  for (i = 0; i < n; i++) acc += v[i] * v[i];
  return acc / (double)n;
}

static inline int dp_eval(dp_state *s, dp_rhs_fn f, void *ctx, double t, const double *x, double *out) {
  s->n_fevals += 1;
  return f(ctx, t, x, out);
}

static inline int dp_finite(const double *v, long n) {
  long i;
  for (i = 0; i < n; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* DormandPrince._initial_step (Hairer's heuristic) */
static inline double dp_initial_step(dp_state *s, dp_rhs_fn f, void *ctx) {
  long n = s->nx, i;
  double sc[DP_NXMAX], v[DP_NXMAX], x1[DP_NXMAX], f1[DP_NXMAX], d0, d1, d2, h0, h1;
  for (i = 0; i < n; i++) sc[i] = s->atol + s->rtol * dp_max(fabs(s->x[i]), fabs(s->x[i]));
  for (i = 0; i < n; i++) v[i] = s->x[i] / sc[i];
  d0 = sqrt(dp_norm_sq_mean(v, n));
  for (i = 0; i < n; i++) v[i] = s->k[i] / sc[i];
  d1 = sqrt(dp_norm_sq_mean(v, n));
  h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  h0 = dp_min(h0, s->h_max);
  for (i = 0; i < n; i++) x1[i] = s->x[i] + h0 * s->k[i];
  if (dp_eval(s, f, ctx, s->t + h0, x1, f1) || !dp_finite(f1, n)) return dp_min(1e-6, h0);
  for (i = 0; i < n; i++) v[i] = (f1[i] - s->k[i]) / sc[i];
  d2 = sqrt(dp_norm_sq_mean(v, n)) / h0;
  if (dp_max(d1, d2) <= 1e-15)
    h1 = dp_max(1e-6, h0 * 1e-3);
  else
    h1 = pow(0.01 / dp_max(d1, d2), 1.0 / 5);
  return dp_min(dp_min(100 * h0, h1), s->h_max);
}

static inline void dp_set_events(dp_state *s, dp_event_fn ev, void *ctx) {
  long i;
  for (i = 0; i < s->nev; i++) s->g[i] = ev(ctx, (int)i, s->t, s->x);
}

/* DormandPrince.__init__: 0 ok, 1 non-finite initial state or derivative (Python: ValueError).
   h0 <= 0 or NAN: the starting-step heuristic. */
static inline int dp_init(dp_state *s, dp_rhs_fn f, dp_event_fn ev, void *ctx, double t0, const double *x0, long nx,
                          double rtol, double atol, double h0, long nev, const int *dirs) {
  long i;
  memset(s, 0, sizeof(*s));
  s->nx = nx;
  s->nev = nev;
  s->rtol = rtol;
  s->atol = atol;
  s->h_max = 1.0; /* the Python integrator's H_MAX (shimmy_fmu/runtime/integrator.py): the same steps
                     at rest and over long communication steps (found by the cross-runtime fuzz) */
  s->event_tol = 1e-12;
  s->t = t0;
  for (i = 0; i < nx; i++) s->x[i] = s->x_old[i] = x0[i];
  s->t_old = t0;
  s->h_last = 0.0;
  for (i = 0; i < nev; i++) s->ev_dir[i] = dirs[i];
  if (dp_eval(s, f, ctx, s->t, s->x, s->k) || !dp_finite(s->k, nx) || !dp_finite(s->x, nx)) return 1;
  s->h = h0 > 0 ? h0 : dp_initial_step(s, f, ctx);
  dp_set_events(s, ev, ctx);
  return 0;
}

/* DormandPrince.dense on [t_old, t] */
static inline void dp_dense(const dp_state *s, double t, double *out) {
  long i, n = s->nx;
  double th, v[4];
  int j, c;
  if (s->h_last == 0.0) {
    for (i = 0; i < n; i++) out[i] = s->x[i];
    return;
  }
  th = (t - s->t_old) / s->h_last;
  v[0] = th;
  v[1] = th * th;
  v[2] = pow(th, 3.0);
  v[3] = pow(th, 4.0);
  for (i = 0; i < n; i++) {
    double q[4], r;
    for (c = 0; c < 4; c++) { /* (K.T @ P)[i, c]: a fused multiply-add chain over the stages */
      double acc = 0.0;
      for (j = 0; j < 7; j++) acc = fma(s->K[j][i], DP_P[j][c], acc);
      q[c] = acc;
    }
    r = (q[0] * v[0] + q[2] * v[2]) + (q[1] * v[1] + q[3] * v[3]);
    out[i] = s->x_old[i] + s->h_last * r;
  }
}

/* locate_root (Illinois regula falsi with a bisection safeguard); the event function on the dense output */
static inline double dp_locate_root(const dp_state *s, dp_event_fn ev, void *ctx, int idx, double a, double b,
                                    double fa, double fb, double tol, int max_iter) {
  int n = 0, side = 0, stall = 0;
  double width, xs[DP_NXMAX];
  if (fb == 0.0) return b;
  width = fabs(b - a);
  while (fabs(b - a) > tol && n < max_iter) {
    double c, fc, new_width;
    if (stall >= 2) {
      c = 0.5 * (a + b);
      stall = 0;
    } else {
      double lo = a < b ? a : b, hi = a > b ? a : b;
      c = b - fb * (b - a) / (fb - fa);
      if (!(lo < c && c < hi)) c = 0.5 * (a + b);
    }
    dp_dense(s, c, xs);
    fc = ev(ctx, idx, c, xs);
    n += 1;
    if (fc == 0.0) return c;
    if ((fc > 0) == (fb > 0)) {
      b = c;
      fb = fc;
      if (side == 1) fa *= 0.5;
      side = 1;
    } else {
      a = c;
      fa = fc;
      if (side == -1) fb *= 0.5;
      side = -1;
    }
    new_width = fabs(b - a);
    stall = new_width > 0.5 * width ? stall + 1 : 0;
    if (stall == 0) width = new_width;
  }
  return b;
}

/* DormandPrince.step: one accepted step ending at t_limit at the latest.  Returns 0 ok (hit->found: a
   terminal event truncated the step there; every event here is terminal), 2 step-size underflow,
   3 evaluation error of the right-hand side that no step reduction cures (reported as underflow too). */
static inline int dp_step(dp_state *s, dp_rhs_fn f, dp_event_fn ev, void *ctx, double t_limit, dp_hit *hit) {
  long n = s->nx, i;
  double t = s->t, *x = s->x, h_prop = dp_min(s->h, s->h_max), h = h_prop, h_min, t_new = t, h_next = 0.0;
  double xn[DP_NXMAX], y[DP_NXMAX], r[DP_NXMAX];
  int clipped = 0, rejected = 0, e;
  hit->found = 0;
  if (!(t_limit > t)) return 2;
  if (t + 1.01 * h >= t_limit) {
    h = t_limit - t;
    clipped = 1;
  }
  h_min = 16 * dp_spacing(dp_max(dp_max(fabs(t), isfinite(t_limit) ? fabs(t_limit) : fabs(t)), 1e-300));
  for (;;) {
    int bad = 0, st;
    double en, acc;
    if (h <= h_min) return 2;
    for (i = 0; i < n; i++) s->K[0][i] = s->k[i];
    for (st = 1; st < 6 && !bad; st++) {
      for (i = 0; i < n; i++) y[i] = x[i] + h * dp_vecdot(DP_A[st], s->K, st, (int)i, n);
      bad = dp_eval(s, f, ctx, t + DP_C[st] * h, y, s->K[st]);
    }
    if (!bad) {
      for (i = 0; i < n; i++) xn[i] = x[i] + h * dp_vecdot(DP_B, s->K, 6, (int)i, n);
      t_new = clipped ? t_limit : t + h;
      bad = dp_eval(s, f, ctx, t_new, xn, s->K[6]);
    }
    en = NAN;
    if (!bad) {
      for (i = 0; i < n; i++) {
        r[i] = h * dp_vecdot(DP_E, s->K, 7, (int)i, n);
        r[i] /= s->atol + s->rtol * dp_max(fabs(x[i]), fabs(xn[i]));
      }
      acc = 0.0;
      for (i = 0; i < n; i++) acc += r[i] * r[i];
      en = n ? sqrt(acc / (double)n) : 0.0;
    }
    if (bad || !isfinite(en) || !dp_finite(xn, n)) {
      s->n_rejected += 1;
      rejected = 1;
      clipped = 0;
      h *= 0.25;
      continue;
    }
    if (en <= 1.0) {
      double fac = en == 0.0 ? 10.0 : dp_min(10.0, dp_max(0.2, 0.9 * pow(en, -1.0 / 5)));
      if (rejected) fac = dp_min(1.0, fac);
      h_next = h * fac;
      if (clipped && !rejected) h_next = dp_max(h_next, h_prop);
      break;
    }
    s->n_rejected += 1;
    rejected = 1;
    clipped = 0;
    h *= dp_max(0.2, 0.9 * pow(en, -1.0 / 5));
  }
  s->n_steps += 1;
  for (i = 0; i < n; i++) s->x_old[i] = x[i];
  s->t_old = t;
  s->h_last = t_new - t;
  s->h = dp_min(h_next, s->h_max);
  /* _locate_events (all events terminal: the earliest hit truncates the step) */
  for (e = 0; e < s->nev; e++) s->g_new[e] = ev(ctx, e, t_new, xn);
  {
    double best_t = INFINITY;
    int best = -1, best_d = 0;
    for (e = 0; e < s->nev; e++) {
      double g0 = s->g[e], g1 = s->g_new[e], te;
      int d;
      if (g0 == 0.0 || !isfinite(g0) || !isfinite(g1)) continue;
      if ((g0 > 0) == (g1 > 0) && g1 != 0.0) continue;
      d = g1 > g0 ? 1 : -1;
      if (s->ev_dir[e] && d != s->ev_dir[e]) continue;
      if (g1 == 0.0) {
        te = t_new;
      } else {
        double tol = dp_max(s->event_tol, 4 * dp_spacing(dp_max(fabs(t), fabs(t_new))));
        te = dp_locate_root(s, ev, ctx, e, t, t_new, g0, g1, tol, 200);
      }
      if (te < best_t) { /* hits.sort(key=t) is stable: the first of equal times wins */
        best_t = te;
        best = e;
        best_d = d;
      }
    }
    if (best >= 0) {
      hit->found = 1;
      hit->index = best;
      hit->direction = best_d;
      hit->t = best_t;
      if (best_t == t_new)
        for (i = 0; i < n; i++) hit->x[i] = xn[i];
      else
        dp_dense(s, best_t, hit->x);
      s->t = best_t;
      for (i = 0; i < n; i++) s->x[i] = hit->x[i];
      if (dp_eval(s, f, ctx, best_t, s->x, s->k)) return 3;
      for (e = 0; e < s->nev; e++) s->g[e] = ev(ctx, e, best_t, s->x);
      return 0;
    }
  }
  s->t = t_new;
  for (i = 0; i < n; i++) {
    s->x[i] = xn[i];
    s->k[i] = s->K[6][i];
  }
  for (e = 0; e < s->nev; e++) s->g[e] = s->g_new[e];
  return 0;
}

#endif
