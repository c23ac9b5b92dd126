/* contact_memory_c.h -- the exact contact-line memory of the delay tyre (Stepan 1998, Sec. 5) in C.
 *
 * A line-by-line port of shimmy_fmu/runtime/contact_memory.py (ContactMemory, TowedCaster.step): the
 * same representation (points laid by rolled distance, prefix sums of the segments' ground-frame
 * moments, a local origin), the same branches and the same floating-point operations in the same
 * order, so that with -ffp-contract=off the native FMU computes the numbers of the pythonfmu FMU
 * (bit for bit; see tests/test_native_components.py).  The physics and the representation are
 * documented in the Python module; comments here say only where C differs and why.
 *
 * Header-only (static functions) so that each component including it is one translation unit.
 * No allocation, no globals, no pointers stored: the memory is a cm_mem header followed (anywhere in
 * the same instance block) by its arrays, addressed through byte offsets from the header, so that
 * memcpy of the block is a complete copy of the state.
 *
 * Differences from the Python code (deliberate):
 *  - errors are return codes with a message (no exceptions);
 *  - the moments cache of ContactMemory._moments is not kept: it only avoids recomputing the same
 *    12 differences, which give the same values;
 *  - the Python code's IndexError (issue 10 sec. 6) is fixed in both the same way (helper v10's
 *    fix, commits 6e6f741 and 26bb135, mirrored here line for line: stop/resume points budgeted to two per ds (corners kept), a
 *    full window thinned, backward rolling turning the memory round, heading changes modulo 2 pi,
 *    rolling resumes after 1e-3 ds forward); the window never outgrows the arrays;
 *  - Python's x ** 2 is pow(x, 2.0) here, numpy elementwise expressions are the same scalar formulas;
 *  - cm_commit returns 0 or -1 (error), not the number of points added (nothing uses it), and refuses a
 *    single commit that would roll more than 4e18 spacings (a pose jump Python would try to lay).
 */
#ifndef SHIMMY_CONTACT_MEMORY_C_H
#define SHIMMY_CONTACT_MEMORY_C_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#define CM_NMOM 12
#define CM_BEHIND 4
#define CM_MAX_N 65536L /* largest resolution: the buffers are 14 (4n + 64) doubles (29 MB at the maximum) */

typedef struct cm_mem {
  double a, ds;
  long n, capacity;
  long o, h;          /* oldest kept point, one past the newest committed point */
  double ox, oy;      /* local origin (ground coordinates) */
  double s_live;      /* rolled distance of the leading edge beyond the newest point */
  double lx, ly;      /* leading edge at the last commit (local coordinates) */
  double lpsi;        /* heading at the last commit */
  long standing;      /* the last commit rolled no distance */
  long khint;
  long flip;          /* rolling backwards: the internal heading is psi + pi (cm_reverse) */
  long run_n;         /* stop/resume points laid since the last regular point (cm_append_kink) */
  double run_s;       /* rolled distance since the first point of that run [m] */
  double back;        /* backward rolled distance since the wheel last rolled forwards [m] */
  double fwd;         /* forward rolled distance since the wheel stopped [m] */
  long n_thinned;     /* times a full window was thinned (cm_thin); the engines report increases */
  long n_reversals;   /* times the rolling direction reversed (cm_reverse) */
  long off_px, off_py, off_cum; /* byte offsets of the arrays from this header */
} cm_mem;

#define CM_PX(m) ((double *)((char *)(m) + (m)->off_px))
#define CM_PY(m) ((double *)((char *)(m) + (m)->off_py))
#define CM_CUM(m) ((double *)((char *)(m) + (m)->off_cum))
#define CM_CPX(m) ((const double *)((const char *)(m) + (m)->off_px))
#define CM_CPY(m) ((const double *)((const char *)(m) + (m)->off_py))
#define CM_CCUM(m) ((const double *)((const char *)(m) + (m)->off_cum))

/* default capacity of ContactMemory: 4n + 64 */
static inline long cm_capacity_for(long n) { return 4 * n + 64; }

/* bytes of the header plus its arrays */
static inline size_t cm_bytes(long capacity) {
  return sizeof(cm_mem) + (size_t)capacity * (2 + CM_NMOM) * sizeof(double);
}

/* Python's float floor division a // b for finite a, b > 0 (CPython float_floor_div). */
static inline double cm_floordiv(double vx, double wx) {
  double mod = fmod(vx, wx), div = (vx - mod) / wx, floordiv;
  if (mod) {
    if ((wx < 0) != (mod < 0)) {
      mod += wx;
      div -= 1.0;
    }
  }
  if (div) {
    floordiv = floor(div);
    if (div - floordiv > 0.5) floordiv += 1.0;
  } else {
    floordiv = copysign(0.0, vx / wx);
  }
  return floordiv;
}

static inline void cm_recompute_cum(cm_mem *m) {
  double *px = CM_PX(m), *py = CM_PY(m), *cum = CM_CUM(m);
  long o = m->o, h = m->h, i, k;
  for (k = 0; k < CM_NMOM; k++) cum[o * CM_NMOM + k] = 0.0;
  /* np.cumsum(_seg_moments(...)): the first row is the first segment's moments themselves */
  for (i = o + 1; i < h; i++) {
    double x0 = px[i - 1], y0 = py[i - 1], x1 = px[i], y1 = py[i];
    double dx = x1 - x0, dy = y1 - y0;
    double mx = 0.5 * (x0 + x1), my = 0.5 * (y0 + y1);
    double g00 = (x0 * x0 + x1 * x1 + x0 * x1) / 3;
    double g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6;
    double g11 = (y0 * y0 + y1 * y1 + y0 * y1) / 3;
    double row[CM_NMOM];
    double *c = cum + i * CM_NMOM, *p = c - CM_NMOM;
    row[0] = dx; row[1] = dy; row[2] = mx * dx; row[3] = mx * dy; row[4] = my * dx; row[5] = my * dy;
    row[6] = g00 * dx; row[7] = g00 * dy; row[8] = g01 * dx; row[9] = g01 * dy; row[10] = g11 * dx;
    row[11] = g11 * dy;
    if (i == o + 1)
      for (k = 0; k < CM_NMOM; k++) c[k] = row[k];
    else
      for (k = 0; k < CM_NMOM; k++) c[k] = p[k] + row[k];
  }
}

static inline void cm_append(cm_mem *m, double x1, double y1) {
  double *px = CM_PX(m), *py = CM_PY(m), *cum = CM_CUM(m);
  long h = m->h;
  double x0 = px[h - 1], y0 = py[h - 1];
  double dx, dy, mx, my, g00, g01, g11;
  double *ci, *cj;
  px[h] = x1;
  py[h] = y1;
  dx = x1 - x0; dy = y1 - y0;
  mx = 0.5 * (x0 + x1); my = 0.5 * (y0 + y1);
  g00 = (x0 * x0 + x1 * x1 + x0 * x1) / 3;
  g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6;
  g11 = (y0 * y0 + y1 * y1 + y0 * y1) / 3;
  ci = cum + h * CM_NMOM;
  cj = ci - CM_NMOM;
  ci[0] = cj[0] + dx;
  ci[1] = cj[1] + dy;
  ci[2] = cj[2] + mx * dx;
  ci[3] = cj[3] + mx * dy;
  ci[4] = cj[4] + my * dx;
  ci[5] = cj[5] + my * dy;
  ci[6] = cj[6] + g00 * dx;
  ci[7] = cj[7] + g00 * dy;
  ci[8] = cj[8] + g01 * dx;
  ci[9] = cj[9] + g01 * dy;
  ci[10] = cj[10] + g11 * dx;
  ci[11] = cj[11] + g11 * dy;
  m->h = h + 1;
}

static inline void cm_drop_behind(cm_mem *m, double cx, double cy, double c, double s) {
  const double *px = CM_PX(m), *py = CM_PY(m);
  double a = m->a;
  long o = m->o, h = m->h;
  while (h - o > CM_BEHIND + 1 && (px[o + CM_BEHIND] - cx) * c + (py[o + CM_BEHIND] - cy) * s <= -a) o += 1;
  m->o = o;
}

static inline void cm_compact(cm_mem *m) {
  double *px = CM_PX(m), *py = CM_PY(m), *cum = CM_CUM(m);
  long o = m->o, h = m->h, w = h - o, i, K = m->capacity;
  double nx = px[h - 1], ny = py[h - 1];
  for (i = 0; i < w; i++) {
    px[i] = px[o + i] - nx;
    py[i] = py[o + i] - ny;
  }
  for (i = w; i < K; i++) px[i] = py[i] = 0.0;
  memset(cum, 0, (size_t)K * CM_NMOM * sizeof(double));
  m->ox += nx;
  m->oy += ny;
  m->lx -= nx;
  m->ly -= ny;
  m->o = 0;
  m->h = w;
  m->khint = m->khint - o > 0 ? m->khint - o : 0;
  cm_recompute_cum(m);
}

/* Lay out a memory in `m` (arrays right after the header) for half length a and resolution n.
   Returns 0, or 1 with a message for a bad a or n (the Python constructor's checks). */
static inline int cm_init(cm_mem *m, double a, double n_real, char *msg, size_t msglen) {
  long n, K;
  if (!(isfinite(a) && a > 0)) {
    snprintf(msg, msglen, "contact memory: 'a' = %.17g is outside (0, inf); give a positive number", a);
    return 1;
  }
  if (!(isfinite(n_real) && n_real == floor(n_real) && n_real >= 4 && n_real <= (double)CM_MAX_N)) {
    snprintf(msg, msglen, "contact memory: resolution n_points = %.17g is not an integer in [4, %ld]; give e.g. "
             "n_points=128", n_real, CM_MAX_N);
    return 1;
  }
  n = (long)n_real;
  K = cm_capacity_for(n);
  memset(m, 0, cm_bytes(K));
  m->a = a;
  m->n = n;
  m->ds = 2.0 * a / (double)n;
  m->capacity = K;
  m->off_px = (long)sizeof(cm_mem);
  m->off_py = m->off_px + (long)(K * sizeof(double));
  m->off_cum = m->off_py + (long)(K * sizeof(double));
  return 0;
}

/* ContactMemory.reset_straight; path_angle NAN = None (the wheel's own heading) */
static inline int cm_reset_straight(cm_mem *m, double X, double Y, double psi, double path_angle, char *msg,
                             size_t msglen) {
  double beta, cb, c, s, Lx, Ly, step, cbeta, sbeta;
  double *px = CM_PX(m), *py = CM_PY(m);
  long mm, i, K = m->capacity;
  int has_pa = !isnan(path_angle);
  if (!(isfinite(X) && isfinite(Y) && isfinite(psi) && (!has_pa || isfinite(path_angle)))) {
    snprintf(msg, msglen, "contact memory: reset_straight got a non-finite pose (%g, %g, %g); give finite numbers",
             X, Y, psi);
    return 1;
  }
  beta = has_pa ? path_angle : psi;
  cb = cos(beta - psi);
  if (cb <= 1e-3) {
    snprintf(msg, msglen, "contact memory: path_angle - psi = %g rad leaves no contact line behind the leading "
             "edge; give |path_angle - psi| < pi/2", beta - psi);
    return 1;
  }
  c = cos(psi);
  s = sin(psi);
  Lx = X + m->a * c;
  Ly = Y + m->a * s;
  m->ox = Lx;
  m->oy = Ly;
  mm = m->n + 4;
  step = m->ds / cb;
  cbeta = cos(beta);
  sbeta = sin(beta);
  for (i = 0; i < K; i++) px[i] = py[i] = 0.0;
  for (i = 0; i <= mm; i++) {
    double j = (double)(mm - i) * step;
    px[i] = -j * cbeta;
    py[i] = -j * sbeta;
  }
  m->o = 0;
  m->h = mm + 1;
  m->khint = 0;
  m->lx = 0.0;
  m->ly = 0.0;
  m->lpsi = psi;
  m->s_live = 0.0;
  m->standing = 0;
  m->flip = 0;
  m->run_n = 0;
  m->run_s = 0.0;
  m->back = 0.0;
  m->fwd = 0.0;
  cm_recompute_cum(m);
  cm_drop_behind(m, X - m->ox, Y - m->oy, c, s);
  return 0;
}

/* _segment_integrals */
static inline void cm_seg(double x0, double q0, double x1, double q1, double *F, double *M) {
  double dx = x1 - x0, dq = q1 - q0;
  *F = dx * (q0 + q1) * 0.5;
  *M = dx * (x0 * q0 + 0.5 * (x0 * dq + dx * q0) + dx * dq / 3.0);
}

/* _trailing_index */
static inline long cm_trailing_index(cm_mem *m, double cx, double cy, double c, double s) {
  const double *px = CM_CPX(m), *py = CM_CPY(m);
  double a = m->a, xk, xk1;
  long o = m->o, nl = m->h - 1;
  long k = m->khint > o ? m->khint : o;
  if (k > nl - 1) k = nl - 1;
  xk = (px[k] - cx) * c + (py[k] - cy) * s;
  while (xk > -a && k > o) {
    k -= 1;
    xk = (px[k] - cx) * c + (py[k] - cy) * s;
  }
  xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s;
  while (xk1 <= -a && k + 1 < nl) {
    k += 1;
    xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s;
  }
  m->khint = k;
  return k;
}

static inline void cm_moments(const cm_mem *m, long i0, long i1, double *out) {
  const double *cum = CM_CCUM(m);
  long k;
  for (k = 0; k < CM_NMOM; k++) out[k] = cum[i1 * CM_NMOM + k] - cum[i0 * CM_NMOM + k];
}

static inline void cm_integrals_general(cm_mem *m, double cx, double cy, double c, double s, double *Fo, double *Mo) {
  double a = m->a;
  const double *px = CM_CPX(m), *py = CM_CPY(m);
  long h = m->h, nl = h - 1, k, end;
  double xk, xk1, xn, qn, qk, qk1, F1, M1, F2, M2, F, M, f;
  k = cm_trailing_index(m, cx, cy, c, s);
  xk = (px[k] - cx) * c + (py[k] - cy) * s;
  xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s;
  xn = (px[nl] - cx) * c + (py[nl] - cy) * s;
  qn = -(px[nl] - cx) * s + (py[nl] - cy) * c;
  if (xn <= -a) {
    f = (-a - xn) / (a - xn);
    cm_seg(-a, qn * (1 - f), a, 0.0, Fo, Mo);
    return;
  }
  qk = -(px[k] - cx) * s + (py[k] - cy) * c;
  qk1 = -(px[k + 1] - cx) * s + (py[k + 1] - cy) * c;
  if (xk < -a) {
    f = (-a - xk) / (xk1 - xk);
    cm_seg(-a, qk + f * (qk1 - qk), xk1, qk1, &F1, &M1);
  } else {
    cm_seg(xk, qk, xk1, qk1, &F1, &M1);
  }
  end = nl;
  if (xn <= a) {
    cm_seg(xn, qn, a, 0.0, &F2, &M2);
  } else {
    double xj1 = xn, qj1, xj;
    F2 = M2 = 0.0;
    end -= 1;
    xj = (px[end] - cx) * c + (py[end] - cy) * s;
    while (xj > a && end > k + 1) {
      xj1 = xj;
      end -= 1;
      xj = (px[end] - cx) * c + (py[end] - cy) * s;
    }
    qj1 = -(px[end + 1] - cx) * s + (py[end + 1] - cy) * c;
    if (xj < a) {
      double qj = -(px[end] - cx) * s + (py[end] - cy) * c;
      f = (a - xj) / (xj1 - xj);
      cm_seg(xj, qj, a, qj + f * (qj1 - qj), &F2, &M2);
    }
  }
  F = F1 + F2;
  M = M1 + M2;
  if (k + 1 < end) {
    double mo[CM_NMOM];
    double Dx, Dy, S00, S01, S10, S11, T00x, T00y, T01x, T01y, T11x, T11y;
    double ex0 = c, ex1 = s, ey0 = -s, ey1 = c, Cx, Cy, Dex, Sx0, Sx1, eySex, exSex, Tx00, Tx01, Tx11, Texy;
    cm_moments(m, k + 1, end, mo);
    Dx = mo[0]; Dy = mo[1]; S00 = mo[2]; S01 = mo[3]; S10 = mo[4]; S11 = mo[5];
    T00x = mo[6]; T00y = mo[7]; T01x = mo[8]; T01y = mo[9]; T11x = mo[10]; T11y = mo[11];
    Cx = cx * ex0 + cy * ex1;
    Cy = cx * ey0 + cy * ey1;
    Dex = Dx * ex0 + Dy * ex1;
    Sx0 = S00 * ex0 + S01 * ex1;
    Sx1 = S10 * ex0 + S11 * ex1;
    eySex = ey0 * Sx0 + ey1 * Sx1;
    exSex = ex0 * Sx0 + ex1 * Sx1;
    Tx00 = T00x * ex0 + T00y * ex1;
    Tx01 = T01x * ex0 + T01y * ex1;
    Tx11 = T11x * ex0 + T11y * ex1;
    Texy = ex0 * ey0 * Tx00 + (ex0 * ey1 + ex1 * ey0) * Tx01 + ex1 * ey1 * Tx11;
    F += eySex - Cy * Dex;
    M += Texy - Cx * eySex - Cy * exSex + Cx * Cy * Dex;
  }
  *Fo = F;
  *Mo = M;
}

/* ContactMemory._integrals (local wheel-centre coordinates cx, cy; c = cos psi, s = sin psi) */
static inline void cm_integrals_int(cm_mem *m, double cx, double cy, double c, double s, double *Fo, double *Mo) {
  double a = m->a;
  const double *px = CM_CPX(m), *py = CM_CPY(m);
  long nl = m->h - 1, k = m->khint;
  double dxk, dyk, xk, dx1, dy1, xk1, dxn, dyn, xn, qn, qk, qk1, q0, d, dq, F, M;
  if (k < m->o || k >= nl) {
    cm_integrals_general(m, cx, cy, c, s, Fo, Mo);
    return;
  }
  dxk = px[k] - cx;
  dyk = py[k] - cy;
  xk = dxk * c + dyk * s;
  if (xk > -a) {
    cm_integrals_general(m, cx, cy, c, s, Fo, Mo);
    return;
  }
  dx1 = px[k + 1] - cx;
  dy1 = py[k + 1] - cy;
  xk1 = dx1 * c + dy1 * s;
  while (xk1 <= -a && k + 1 < nl) {
    k += 1;
    dxk = dx1; dyk = dy1; xk = xk1;
    dx1 = px[k + 1] - cx;
    dy1 = py[k + 1] - cy;
    xk1 = dx1 * c + dy1 * s;
  }
  m->khint = k;
  dxn = px[nl] - cx;
  dyn = py[nl] - cy;
  xn = dxn * c + dyn * s;
  if (xn <= -a || xn > a || xk1 <= -a) {
    cm_integrals_general(m, cx, cy, c, s, Fo, Mo);
    return;
  }
  qn = dyn * c - dxn * s;
  qk = dyk * c - dxk * s;
  qk1 = dy1 * c - dx1 * s;
  q0 = qk + (-a - xk) / (xk1 - xk) * (qk1 - qk);
  d = xk1 + a;
  dq = qk1 - q0;
  F = d * (q0 + qk1) * 0.5;
  M = d * (-a * q0 + 0.5 * (d * q0 - a * dq) + d * dq / 3.0);
  d = a - xn;
  F += d * qn * 0.5;
  M += d * (xn * qn + 0.5 * (d * qn - xn * qn) - d * qn / 3.0);
  if (k + 1 < nl) {
    double mo[CM_NMOM];
    double Dx, Dy, S00, S01, S10, S11, T00x, T00y, T01x, T01y, T11x, T11y;
    double Cx, Cy, Dex, Sx0, Sx1, eySex, exSex, Texy;
    cm_moments(m, k + 1, nl, mo);
    Dx = mo[0]; Dy = mo[1]; S00 = mo[2]; S01 = mo[3]; S10 = mo[4]; S11 = mo[5];
    T00x = mo[6]; T00y = mo[7]; T01x = mo[8]; T01y = mo[9]; T11x = mo[10]; T11y = mo[11];
    Cx = cx * c + cy * s;
    Cy = cy * c - cx * s;
    Dex = Dx * c + Dy * s;
    Sx0 = S00 * c + S01 * s;
    Sx1 = S10 * c + S11 * s;
    eySex = c * Sx1 - s * Sx0;
    exSex = c * Sx0 + s * Sx1;
    Texy = c * s * ((T11x - T00x) * c + (T11y - T00y) * s) + (c * c - s * s) * (T01x * c + T01y * s);
    F += eySex - Cy * Dex;
    M += Texy - Cx * eySex - Cy * exSex + Cx * Cy * Dex;
  }
  *Fo = F;
  *Mo = M;
}

/* ContactMemory._eval: in the user's frame whatever the internal rolling direction (flipped: internal
   heading psi + pi, x' = -x, q' = -q) */
static inline void cm_integrals_local(cm_mem *m, double cx, double cy, double c, double s, double *F, double *M) {
  if (m->flip) {
    cm_integrals_int(m, cx, cy, -c, -s, F, M);
    *F = -*F;
  } else {
    cm_integrals_int(m, cx, cy, c, s, F, M);
  }
}

/* ContactMemory.integrals at a ground pose */
static inline void cm_integrals(cm_mem *m, double X, double Y, double psi, double *F, double *M) {
  cm_integrals_local(m, X - m->ox, Y - m->oy, cos(psi), sin(psi), F, M);
}

/* ContactMemory._trailing */
static inline double cm_trailing_int(cm_mem *m, double X, double Y, double psi) {
  double c = cos(psi), s = sin(psi), cx = X - m->ox, cy = Y - m->oy, a = m->a;
  const double *px = CM_CPX(m), *py = CM_CPY(m);
  long nl = m->h - 1, k = cm_trailing_index(m, cx, cy, c, s);
  double xk = (px[k] - cx) * c + (py[k] - cy) * s;
  double qk = -(px[k] - cx) * s + (py[k] - cy) * c;
  double xk1, qk1, f;
  if (k + 1 > nl) {
    xk1 = a;
    qk1 = 0.0;
  } else {
    xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s;
    qk1 = -(px[k + 1] - cx) * s + (py[k + 1] - cy) * c;
  }
  if (xk1 <= -a && k + 1 == nl) {
    xk = xk1;
    qk = qk1;
    xk1 = a;
    qk1 = 0.0;
  }
  if (xk1 == xk) return qk1;
  f = (-a - xk) / (xk1 - xk);
  return qk + f * (qk1 - qk);
}

/* ContactMemory._leading */
static inline double cm_leading_int(cm_mem *m, double X, double Y, double psi) {
  double c = cos(psi), s = sin(psi), cx = X - m->ox, cy = Y - m->oy, a = m->a, xj, xi;
  const double *px = CM_CPX(m), *py = CM_CPY(m);
  long j = m->h - 1;
  xj = (px[j] - cx) * c + (py[j] - cy) * s;
  if (xj <= a) return 0.0;
  while (j > m->o) {
    xi = (px[j - 1] - cx) * c + (py[j - 1] - cy) * s;
    if (xi <= a) {
      double qi = -(px[j - 1] - cx) * s + (py[j - 1] - cy) * c;
      double qj = -(px[j] - cx) * s + (py[j] - cy) * c;
      return qi + (a - xi) / (xj - xi) * (qj - qi);
    }
    j = j - 1;
    xj = xi;
  }
  return 0.0;
}

/* ContactMemory.trailing_deflection */
static inline double cm_trailing_deflection(cm_mem *m, double X, double Y, double psi) {
  if (m->flip) return -cm_leading_int(m, X, Y, psi + 3.141592653589793);
  return cm_trailing_int(m, X, Y, psi);
}

/* ---- commit: ContactMemory.commit and its helpers (the fixed memory of helper v10, issue 10 sec. 6:
   stop/resume points budgeted, a full window thinned instead of overflowing, backward rolling turns
   the memory round, heading changes modulo 2 pi).  Python's x ** 2 is pow(x, 2.0) here. ---------- */

/* _thin: make room in a full window: drop interior points closer than ds/2 to the point kept before
   them; if more than 3/4 of the capacity remain, drop every second interior point of those kept.  The
   oldest point and the newest two are kept.  Called after cm_compact (o = 0). */
static inline void cm_thin(cm_mem *m) {
  double *px = CM_PX(m), *py = CM_PY(m), *cum = CM_CUM(m);
  long o = m->o, h = m->h, w = h - o, i, last = 0, nkeep, j, K = m->capacity;
  double lim2 = pow(0.5 * m->ds, 2.0);
  /* keep flags in the moment rows (scratch: they are recomputed below) */
  double *keep = cum;
  for (i = 0; i < w; i++) keep[i] = 1.0;
  for (i = 1; i < w - 2; i++) {
    if (pow(px[o + i] - px[o + last], 2.0) + pow(py[o + i] - py[o + last], 2.0) < lim2)
      keep[i] = 0.0;
    else
      last = i;
  }
  nkeep = 0;
  for (i = 0; i < w; i++) nkeep += keep[i] != 0.0;
  if ((double)nkeep > 0.75 * (double)K) {
    /* idx = kept indices; inner = idx[1:-2]; drop inner[1::2] */
    long rank = 0;
    for (i = 0; i < w; i++)
      if (keep[i] != 0.0) {
        /* rank r of this kept index: inner position p = r - 1 for 1 <= r <= nkeep - 3 */
        if (rank >= 1 && rank <= nkeep - 3 && (rank - 1) % 2 == 1) keep[i] = 0.0;
        rank++;
      }
  }
  j = 0;
  for (i = 0; i < w; i++)
    if (keep[i] != 0.0) {
      px[j] = px[o + i];
      py[j] = py[o + i];
      j++;
    }
  for (i = j; i < K; i++) px[i] = py[i] = 0.0;
  memset(cum, 0, (size_t)K * CM_NMOM * sizeof(double));
  m->o = 0;
  m->h = j;
  m->khint = 0;
  m->run_n = 0;
  m->run_s = 0.0;
  cm_recompute_cum(m);
  m->n_thinned += 1;
}

/* _append_safe: append a point (local coordinates of the current origin), making room first */
static inline void cm_append_safe(cm_mem *m, double x1, double y1) {
  if (m->h >= m->capacity) {
    double ox = m->ox, oy = m->oy;
    cm_compact(m);
    x1 = x1 + ox - m->ox;
    y1 = y1 + oy - m->oy;
    if (m->h >= m->capacity - 2) cm_thin(m);
  }
  cm_append(m, x1, y1);
}

/* _append_kink: a stop/resume point, at most two per ds of rolled distance (corners kept) */
static inline void cm_append_kink(cm_mem *m, double x1, double y1) {
  long h = m->h;
  int replace = 0;
  if (m->run_n >= 2 && m->run_s < m->ds && h - m->o > 2) {
    /* ... unless the run's newest point is a corner (off the chord from the point before it to the new
       one by more than 1e-3 ds): a turn on the spot sits there */
    const double *px = CM_CPX(m), *py = CM_CPY(m);
    double dx = px[h - 1] - px[h - 2], dy = py[h - 1] - py[h - 2];
    double ex = x1 - px[h - 2], ey = y1 - py[h - 2];
    double cr = dx * ey - dy * ex;
    replace = cr * cr <= pow(1e-3 * m->ds, 2.0) * (ex * ex + ey * ey);
  }
  if (replace) {
    m->h -= 1; /* replace the run's newest point (its prefix-sum row is rewritten) */
    if (m->h - 2 < m->khint) m->khint = m->h - 2;
  } else if (m->run_n == 0 || m->run_s >= m->ds) {
    m->run_n = 1;
    m->run_s = 0.0;
    cm_append_safe(m, x1, y1);
    return;
  } else {
    m->run_n += 1;
  }
  cm_append_safe(m, x1, y1);
}

/* _reverse: turn the memory round at the last accepted pose (the wheel starts rolling backwards; the
   edge in the rolling direction lays the tread).  Returns the number of points added. */
static inline long cm_reverse(cm_mem *m) {
  double a = m->a, lpsi = m->lpsi, c = cos(lpsi), s = sin(lpsi), Lx = m->lx, Ly = m->ly;
  double cx = Lx - a * c, cy = Ly - a * s, nLx, nLy, crx = 0.0, cry = 0.0, e2 = pow(1e-9 * a, 2.0);
  double *px = CM_PX(m), *py = CM_PY(m), *cum = CM_CUM(m);
  long o = m->o, h = m->h, w0 = h - o, K = m->capacity, k, i, nk = 0, w;
  int has_cross = 0;
  /* scratch for the new list in the moment rows (recomputed below): x at cum[0..], y at cum[K+3..] */
  double *kx = cum, *ky = cum + K + 3;
  k = w0;
  for (i = 0; i < w0; i++)
    if ((px[o + i] - cx) * c + (py[o + i] - cy) * s > -a) {
      k = i;
      break;
    }
  if (k > 0) {
    double x0 = (px[o + k - 1] - cx) * c + (py[o + k - 1] - cy) * s, x1, P1x, P1y, f;
    if (k < w0) {
      x1 = (px[o + k] - cx) * c + (py[o + k] - cy) * s;
      P1x = px[o + k];
      P1y = py[o + k];
    } else {
      x1 = a;
      P1x = Lx;
      P1y = Ly;
    }
    f = x1 != x0 ? (-a - x0) / (x1 - x0) : 1.0;
    crx = px[o + k - 1] + f * (P1x - px[o + k - 1]);
    cry = py[o + k - 1] + f * (P1y - py[o + k - 1]);
    has_cross = 1;
  }
  /* kept = points[k:] (+ L if apart from the last point), reversed */
  if (pow(Lx - px[h - 1], 2.0) + pow(Ly - py[h - 1], 2.0) > e2) {
    kx[nk] = Lx;
    ky[nk] = Ly;
    nk++;
  }
  for (i = w0 - 1; i >= k; i--) {
    kx[nk] = px[o + i];
    ky[nk] = py[o + i];
    nk++;
  }
  if (has_cross) {
    kx[nk] = crx;
    ky[nk] = cry;
    nk++;
  }
  nLx = cx - a * c;
  nLy = cy - a * s;
  if (pow(nLx - kx[nk - 1], 2.0) + pow(nLy - ky[nk - 1], 2.0) > e2) {
    kx[nk] = nLx;
    ky[nk] = nLy;
    nk++;
  }
  if (nk < 2) { /* keep a segment: duplicate the edge point */
    kx[1] = kx[0];
    ky[1] = ky[0];
    kx[0] = kx[1] + a * c;
    ky[0] = ky[1] + a * s;
    nk = 2;
  }
  w = nk;
  i = 0;
  if (w > K - 2) {
    i = w - K + 2;
    w = K - 2;
  }
  {
    long j;
    double tmpx, tmpy;
    for (j = 0; j < w; j++) {
      tmpx = kx[i + j];
      tmpy = ky[i + j];
      px[j] = tmpx;
      py[j] = tmpy;
    }
  }
  for (k = w; k < K; k++) px[k] = py[k] = 0.0;
  m->o = 0;
  m->h = w;
  cm_recompute_cum(m);
  m->flip = !m->flip;
  m->lx = nLx;
  m->ly = nLy;
  m->lpsi = lpsi + 3.141592653589793;
  m->s_live = 0.0;
  m->standing = 0;
  m->khint = 0;
  m->run_n = 0;
  m->run_s = 0.0;
  m->n_reversals += 1;
  return w - w0;
}

/* ContactMemory.commit.  Returns 0, or -1 with a message (a non-finite pose; a jump of more than 4e18
   point spacings: Python would try to lay them). */
static inline long cm_commit(cm_mem *m, double X, double Y, double psi, char *msg, size_t msglen) {
  const double PI = 3.141592653589793;
  double a = m->a, psi_i, c, s, cx, cy, Lx, Ly, dpsi, pm, dLx, dLy, rolled, s1;
  long added = 0;
  int moving, rebased = 0;
  if (!(isfinite(X) && isfinite(Y) && isfinite(psi))) {
    snprintf(msg, msglen, "contact memory: commit got a non-finite pose (%g, %g, %g); give finite numbers", X, Y,
             psi);
    return -1;
  }
  psi_i = m->flip ? psi + PI : psi;
  c = cos(psi_i);
  s = sin(psi_i);
  cx = X - m->ox;
  cy = Y - m->oy;
  Lx = cx + a * c;
  Ly = cy + a * s;
  dpsi = remainder(psi_i - m->lpsi, 2.0 * PI);
  pm = m->lpsi + 0.5 * dpsi;
  dLx = Lx - m->lx;
  dLy = Ly - m->ly;
  rolled = dLx * cos(pm) + dLy * sin(pm);
  if (rolled < 0.0)
    m->back += rolled;
  else if (rolled > 1e-12 * a)
    m->back = 0.0;
  if (m->back < -0.5 * m->ds) {
    m->back = 0.0;
    added += cm_reverse(m);
    psi_i += PI;
    c = -c;
    s = -s;
    Lx = cx + a * c;
    Ly = cy + a * s;
    pm += PI;
    dLx = Lx - m->lx;
    dLy = Ly - m->ly;
    rolled = dLx * cos(pm) + dLy * sin(pm);
  }
  s1 = m->s_live + rolled;
  if (m->standing) {
    double f = m->fwd + rolled;
    m->fwd = f > 0.0 ? f : 0.0; /* max(0.0, f) */
    moving = m->fwd > 1e-3 * m->ds;
  } else {
    moving = rolled > 1e-12 * a;
    m->fwd = 0.0;
  }
  if (moving) m->run_s += rolled;
  if (moving == (int)m->standing) {
    const double *px = CM_CPX(m), *py = CM_CPY(m);
    double gap2 = pow(m->lx - px[m->h - 1], 2.0) + pow(m->ly - py[m->h - 1], 2.0);
    if (gap2 > pow(1e-9 * a, 2.0)) {
      cm_append_kink(m, m->lx, m->ly);
      added += 1;
      s1 = rolled;
      m->s_live = 0.0;
    }
  }
  m->standing = !moving;
  if (rolled > 0.0 && s1 >= m->ds) {
    double md = cm_floordiv(s1, m->ds), s0, lx, ly, ox0;
    long first = 1, mcount, j, skip;
    if (!(md < 4.0e18)) {
      snprintf(msg, msglen, "contact memory: one commit rolls %g point spacings; the pose jumped too far", md);
      return -1;
    }
    mcount = (long)md;
    skip = mcount - (m->n + 8);
    if (skip > 0) first = skip + 1;
    s0 = m->s_live;
    lx = m->lx;
    ly = m->ly;
    ox0 = m->ox;
    for (j = first; j <= mcount; j++) {
      double f = ((double)j * m->ds - s0) / rolled;
      cm_append_safe(m, lx + f * dLx, ly + f * dLy);
      if (m->ox != ox0) { /* the window was re-based to make room: follow the origin */
        rebased = 1;
        ox0 = m->ox;
        cx = X - m->ox;
        cy = Y - m->oy;
        Lx = cx + a * c;
        Ly = cy + a * s;
        lx = Lx - dLx;
        ly = Ly - dLy;
      }
    }
    added += mcount - first + 1;
    s1 -= (double)mcount * m->ds;
    m->run_n = 0;
  }
  m->s_live = s1;
  m->lx = Lx;
  m->ly = Ly;
  m->lpsi = psi_i;
  cm_drop_behind(m, cx, cy, c, s);
  if (m->h >= m->capacity - 1 || fabs(Lx) + fabs(Ly) > 16.0 * a || rebased) cm_compact(m);
  (void)added; /* the Python method returns it (points added, negative after a reversal); unused here */
  return 0;
}

/* Is `m` a memory cm_init(a, n) and later calls could have produced (for sc_validate: a block from a
   deserialised state may be crafted)?  Every index later used to address the arrays is checked here, so
   a block that passes never makes the code read or write outside it.  0 ok, else 1 and a message. */
static inline int cm_validate(const cm_mem *m, double a, double n_real, char *msg, size_t msglen) {
  long K, i;
  const double *px, *py, *cum;
  if (!(isfinite(n_real) && n_real == floor(n_real) && n_real >= 4 && n_real <= (double)CM_MAX_N)) {
    snprintf(msg, msglen, "contact memory state: n_points = %g is not an integer in [4, %ld]", n_real, CM_MAX_N);
    return 1;
  }
  K = cm_capacity_for((long)n_real);
  if (m->n != (long)n_real || m->capacity != K || m->a != a || m->ds != 2.0 * a / (double)m->n) {
    snprintf(msg, msglen, "contact memory state: (a, n, capacity) = (%g, %ld, %ld) does not belong to the parameters "
             "a = %g, n_points = %g", m->a, m->n, m->capacity, a, n_real);
    return 1;
  }
  if (m->off_px != (long)sizeof(cm_mem) || m->off_py != m->off_px + (long)(K * sizeof(double)) ||
      m->off_cum != m->off_py + (long)(K * sizeof(double))) {
    snprintf(msg, msglen, "contact memory state: the array offsets are not this build's layout");
    return 1;
  }
  if (!(m->o >= 0 && m->h <= K && m->h - m->o >= 2 && m->khint >= 0 && m->khint < K &&
        (m->standing == 0 || m->standing == 1) && (m->flip == 0 || m->flip == 1) && m->run_n >= 0 &&
        m->n_thinned >= 0 && m->n_reversals >= 0)) {
    snprintf(msg, msglen, "contact memory state: indices (oldest %ld, end %ld, hint %ld, standing %ld) are out of "
             "range for capacity %ld", m->o, m->h, m->khint, m->standing, K);
    return 1;
  }
  if (!(isfinite(m->ox) && isfinite(m->oy) && isfinite(m->s_live) && isfinite(m->lx) && isfinite(m->ly) &&
        isfinite(m->lpsi) && isfinite(m->run_s) && isfinite(m->back) && isfinite(m->fwd))) {
    snprintf(msg, msglen, "contact memory state: non-finite origin, leading edge or rolled distance");
    return 1;
  }
  px = CM_CPX(m);
  py = CM_CPY(m);
  cum = CM_CCUM(m);
  for (i = m->o; i < m->h; i++) {
    long k;
    int ok = isfinite(px[i]) && isfinite(py[i]);
    for (k = 0; k < CM_NMOM; k++) ok = ok && isfinite(cum[i * CM_NMOM + k]);
    if (!ok) {
      snprintf(msg, msglen, "contact memory state: point %ld or its moments are not finite", i);
      return 1;
    }
  }
  return 0;
}

/* wheel_centre: C = A - l e_x */
static inline void cm_wheel_centre(double xi_A, double eta_A, double psi, double l, double *X, double *Y) {
  *X = xi_A - l * cos(psi);
  *Y = eta_A - l * sin(psi);
}

#endif
