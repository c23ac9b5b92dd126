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
 *  - capacity overflow (the Python code's IndexError, issue 10 sec. 6): see cm_commit; the policy
 *    follows the fixed Python code (shared semantics agreed with helper v10).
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
  long n_resampled;   /* how often the window had to be thinned to fit (overflow policy) */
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
static inline void cm_integrals_local(cm_mem *m, double cx, double cy, double c, double s, double *Fo, double *Mo) {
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

/* ContactMemory.integrals at a ground pose */
static inline void cm_integrals(cm_mem *m, double X, double Y, double psi, double *F, double *M) {
  cm_integrals_local(m, X - m->ox, Y - m->oy, cos(psi), sin(psi), F, M);
}

/* ContactMemory.trailing_deflection */
static inline double cm_trailing_deflection(cm_mem *m, double X, double Y, double psi) {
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

/* Overflow policy (issue 10 sec. 6; semantics agreed with the Python memory, notes n13b-to-v10.md).
   Called right after cm_compact where the Python code overflowed: while `need` more points do not fit,
   thin the window [o, h) in place, always keeping the oldest point and the newest two (the newest chord
   and the live segment stay as they are):
     pass 1 (decimate to about the nominal resolution): drop every point closer than ds/2 (ground
       distance) to the last point kept that is not a corner (within ds/1000 of the chord from the last
       kept point to its successor) -- dense points come from a host that corrects the pose every step
       (each correction lays a stop and a restart point) or from back-and-forth motion; rolling forward,
       the window then holds about 2n + 16 points plus its corners, which fits 4n + 64;
     pass 2, only if that is not enough (a window that really is longer than the capacity, e.g. a path
       that curled up while turning): keep every second interior point, until it fits.
   The prefix sums are recomputed; n_resampled counts the thinnings (the engines report them).  The
   resolution is reduced where points were dropped; nothing fails or is corrupted. */
static inline long cm_thin_pass(cm_mem *m, int halve) {
  double *px = CM_PX(m), *py = CM_PY(m);
  long o = m->o, h = m->h, i, j = o + 1;
  double half = 0.5 * m->ds, eps = 1e-3 * m->ds;
  for (i = o + 1; i < h - 2; i++) {
    int keep;
    if (!halve) {
      /* drop a point closer than ds/2 to the last kept one that lies within ds/1000 of the chord from
         the last kept one to its successor (a corner -- e.g. where the wheel stopped, turned on the spot
         and went on -- is kept) */
      double dx = px[i] - px[j - 1], dy = py[i] - py[j - 1];
      double ex = px[i + 1] - px[j - 1], ey = py[i + 1] - py[j - 1];
      double cr = dx * ey - dy * ex;
      keep = dx * dx + dy * dy >= half * half || cr * cr > eps * eps * (ex * ex + ey * ey);
    } else {
      keep = (i - o) % 2 == 0;
    }
    if (keep) {
      px[j] = px[i];
      py[j] = py[i];
      j++;
    }
  }
  for (i = h - 2; i < h; i++) {
    px[j] = px[i];
    py[j] = py[i];
    j++;
  }
  return j;
}

static inline void cm_make_room(cm_mem *m, long need) {
  int pass = 1;
  while (m->h + need > m->capacity && m->h - m->o > 5) {
    double *px = CM_PX(m), *py = CM_PY(m);
    long j, i, K = m->capacity, h0 = m->h;
    j = cm_thin_pass(m, pass != 1);
    pass = 2;
    if (j == h0) continue; /* pass 1 found nothing to drop: halve */
    for (i = j; i < K; i++) px[i] = py[i] = 0.0;
    memset(CM_CUM(m) + j * CM_NMOM, 0, (size_t)(K - j) * CM_NMOM * sizeof(double));
    m->h = j;
    m->khint = m->o;
    cm_recompute_cum(m);
    m->n_resampled += 1;
  }
}

/* ContactMemory.commit.  Returns the number of points committed (>= 0), or -1 with a message (a
   non-finite pose; a jump of more than 4e18 point spacings).  Where the Python code overflowed its arrays
   (IndexError, or ContactMemoryError), cm_make_room thins the window instead. */
static inline long cm_commit(cm_mem *m, double X, double Y, double psi, char *msg, size_t msglen) {
  double c, s, cx, cy, Lx, Ly, pm, dLx, dLy, rolled, s1;
  long added = 0;
  int moving;
  if (!(isfinite(X) && isfinite(Y) && isfinite(psi))) {
    snprintf(msg, msglen, "contact memory: commit got a non-finite pose (%g, %g, %g); give finite numbers", X, Y,
             psi);
    return -1;
  }
  c = cos(psi);
  s = sin(psi);
  cx = X - m->ox;
  cy = Y - m->oy;
  Lx = cx + m->a * c;
  Ly = cy + m->a * s;
  pm = 0.5 * (psi + m->lpsi);
  dLx = Lx - m->lx;
  dLy = Ly - m->ly;
  rolled = dLx * cos(pm) + dLy * sin(pm);
  s1 = m->s_live + rolled;
  moving = rolled > 1e-12 * m->a;
  if (moving == (int)m->standing) {
    const double *px = CM_CPX(m), *py = CM_CPY(m);
    double gx = m->lx - px[m->h - 1], gy = m->ly - py[m->h - 1];
    double gap2 = gx * gx + gy * gy, e = 1e-9 * m->a;
    if (gap2 > e * e) {
      if (m->h + 1 > m->capacity - 1) {
        cm_compact(m);
        cx = X - m->ox;
        cy = Y - m->oy;
        Lx = cx + m->a * c;
        Ly = cy + m->a * s;
      }
      cm_make_room(m, 1); /* the Python code's IndexError was here */
      cm_append(m, m->lx, m->ly);
      added += 1;
      s1 = rolled;
      m->s_live = 0.0;
    }
  }
  m->standing = !moving;
  if (rolled > 0.0 && s1 >= m->ds) {
    double md = cm_floordiv(s1, m->ds), s0, lx, ly;
    long first = 1, mcount, j, skip;
    if (!(md < 4.0e18)) {
      snprintf(msg, msglen, "contact memory: one commit rolls %g point spacings; the pose jumped too far", md);
      return -1;
    }
    mcount = (long)md;
    skip = mcount - (m->n + 8);
    if (skip > 0) first = skip + 1;
    if (m->h + (mcount - first + 1) > m->capacity) {
      cm_compact(m);
      cx = X - m->ox;
      cy = Y - m->oy;
      Lx = cx + m->a * c;
      Ly = cy + m->a * s;
    }
    cm_make_room(m, mcount - first + 1);
    s0 = m->s_live;
    lx = m->lx;
    ly = m->ly;
    for (j = first; j <= mcount; j++) {
      double f = ((double)j * m->ds - s0) / rolled;
      cm_append(m, lx + f * dLx, ly + f * dLy);
    }
    added += mcount - first + 1;
    s1 -= (double)mcount * m->ds;
  }
  m->s_live = s1;
  m->lx = Lx;
  m->ly = Ly;
  m->lpsi = psi;
  cm_drop_behind(m, cx, cy, c, s);
  if (m->h >= m->capacity - 1 || fabs(Lx) + fabs(Ly) > 16.0 * m->a) cm_compact(m);
  return added;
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
        (m->standing == 0 || m->standing == 1) && m->n_resampled >= 0)) {
    snprintf(msg, msglen, "contact memory state: indices (oldest %ld, end %ld, hint %ld, standing %ld) are out of "
             "range for capacity %ld", m->o, m->h, m->khint, m->standing, K);
    return 1;
  }
  if (!(isfinite(m->ox) && isfinite(m->oy) && isfinite(m->s_live) && isfinite(m->lx) && isfinite(m->ly) &&
        isfinite(m->lpsi))) {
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
