"""Optional compiled stepper: a C port of the runtime's Dormand–Prince 5(4) for single-mode models.

``build_fmu(..., stepper="c")`` compiles this C next to the generated right-hand side.  It is a
line-by-line port of :class:`shimmy_fmu.runtime.integrator.DormandPrince` (same tableau, error
norm, step-size controller, clipping rule, starting-step heuristic and dense output), so it takes
the same steps up to rounding; the whole advance to a communication point is one C call.  It
exists for speed (the Python integrator costs tens of empty pythonfmu doSteps per step); the
default stepper remains the Python integrator, the same code as the in-process simulation.
Only for models with one mode and no events (creep-tyre, generic declarations).
"""

from __future__ import annotations

C_TEMPLATE = r"""
#include <math.h>
#include <string.h>

#define NX {nx}
#define NU {nu}
#define NP {np}
/* state block S: t, h, t_old, h_last, rtol, atol, n_steps, n_rejected, then x, k, x_old, K[7] */
#define S_T 0
#define S_H 1
#define S_TOLD 2
#define S_HLAST 3
#define S_RTOL 4
#define S_ATOL 5
#define S_NSTEPS 6
#define S_NREJ 7
#define S_X 8
#define S_K (8 + NX)
#define S_XOLD (8 + 2 * NX)
#define S_KK (8 + 3 * NX)
#define S_SIZE (8 + 10 * NX)

int {rhs}(const double** arg, double** res, long long* iw, double* w, int mem);

static const double C_[6] = {{0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0}};
static const double A_[6][5] = {{
  {{0, 0, 0, 0, 0}},
  {{1.0 / 5, 0, 0, 0, 0}},
  {{3.0 / 40, 9.0 / 40, 0, 0, 0}},
  {{44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0}},
  {{19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0}},
  {{9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656}}}};
static const double B_[6] = {{35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
static const double E_[7] = {{-71.0 / 57600, 0.0, 71.0 / 16695, -71.0 / 1920, 17253.0 / 339200, -22.0 / 525, 1.0 / 40}};
static const double P_[7][4] = {{
  {{1.0, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432}},
  {{0.0, 0.0, 0.0, 0.0}},
  {{0.0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933, 87487479700.0 / 32700410799}},
  {{0.0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072}},
  {{0.0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408, 701980252875.0 / 199316789632}},
  {{0.0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844}},
  {{0.0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423}}}};

static int f(const double* u, const double* p, const double* x, double* out) {{
  const double* arg[3];
  double* res[1];
  long long iw[{sz_iw} + 1];
  double w[{sz_w} + 1];
  int i;
  arg[0] = x; arg[1] = u; arg[2] = p; res[0] = out;
  if ({rhs}(arg, res, iw, w, 0)) return 1;
  for (i = 0; i < NX; i++) if (!isfinite(out[i])) return 1;
  return 0;
}}

static double scale(double atol, double rtol, double a, double b) {{
  return atol + rtol * fmax(fabs(a), fabs(b));
}}

/* Hairer's starting step, as DormandPrince._initial_step */
static double initial_step(const double* u, const double* p, double* S) {{
  double* x = S + S_X; double* k = S + S_K;
  double d0 = 0, d1 = 0, d2 = 0, h0, h1, x1[NX + 1], f1[NX + 1], sc;
  int i;
  for (i = 0; i < NX; i++) {{ sc = scale(S[S_ATOL], S[S_RTOL], x[i], x[i]);
    d0 += (x[i] / sc) * (x[i] / sc); d1 += (k[i] / sc) * (k[i] / sc); }}
  d0 = sqrt(d0 / NX); d1 = sqrt(d1 / NX);
  h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  for (i = 0; i < NX; i++) x1[i] = x[i] + h0 * k[i];
  if (f(u, p, x1, f1)) return fmin(1e-6, h0);
  for (i = 0; i < NX; i++) {{ sc = scale(S[S_ATOL], S[S_RTOL], x[i], x[i]);
    d2 += ((f1[i] - k[i]) / sc) * ((f1[i] - k[i]) / sc); }}
  d2 = sqrt(d2 / NX) / h0;
  if (fmax(d1, d2) <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3); else h1 = pow(0.01 / fmax(d1, d2), 1.0 / 5);
  return fmin(100 * h0, h1);
}}

/* start (or restart) at (t, x0); h0 <= 0: starting-step heuristic */
int shimmy_start(const double* u, const double* p, double* S, double t, const double* x0, double rtol,
                 double atol, double h0) {{
  S[S_T] = t; S[S_TOLD] = t; S[S_HLAST] = 0.0; S[S_RTOL] = rtol; S[S_ATOL] = atol;
  memcpy(S + S_X, x0, NX * sizeof(double));
  memcpy(S + S_XOLD, x0, NX * sizeof(double));
  if (f(u, p, S + S_X, S + S_K)) return 1;
  S[S_H] = h0 > 0 ? h0 : initial_step(u, p, S);
  return 0;
}}

/* one accepted step ending at t_limit at the latest, as DormandPrince.step */
static int step(const double* u, const double* p, double* S, double t_limit) {{
  double t = S[S_T], *x = S + S_X, *K = S + S_KK;
  double h_prop = S[S_H], h = h_prop, h_next = 0, t_new = 0, y[NX + 1], xn[NX + 1], err, en, fac, sc;
  int clipped = 0, rejected = 0, i, j, s, bad;
  double h_min = 16 * nextafter(fmax(fmax(fabs(t), isfinite(t_limit) ? fabs(t_limit) : fabs(t)), 1e-300), INFINITY)
                 - 16 * fmax(fmax(fabs(t), isfinite(t_limit) ? fabs(t_limit) : fabs(t)), 1e-300);
  if (t + 1.01 * h >= t_limit) {{ h = t_limit - t; clipped = 1; }}
  for (;;) {{
    if (h <= h_min) return 2;
    memcpy(K, S + S_K, NX * sizeof(double));
    bad = 0;
    for (s = 1; s < 6 && !bad; s++) {{
      for (i = 0; i < NX; i++) {{ double acc = 0; for (j = 0; j < s; j++) acc += A_[s][j] * K[j * NX + i];
        y[i] = x[i] + h * acc; }}
      bad = f(u, p, y, K + s * NX);
    }}
    if (!bad) {{
      for (i = 0; i < NX; i++) {{ double acc = 0; for (j = 0; j < 6; j++) acc += B_[j] * K[j * NX + i];
        xn[i] = x[i] + h * acc; }}
      t_new = clipped ? t_limit : t + h;
      bad = f(u, p, xn, K + 6 * NX);
    }}
    if (bad) {{ S[S_NREJ] += 1; rejected = 1; clipped = 0; h *= 0.25; continue; }}
    en = 0;
    for (i = 0; i < NX; i++) {{ double acc = 0; for (j = 0; j < 7; j++) acc += E_[j] * K[j * NX + i];
      err = h * acc; sc = scale(S[S_ATOL], S[S_RTOL], x[i], xn[i]); en += (err / sc) * (err / sc); }}
    en = sqrt(en / NX);
    if (en <= 1.0) {{
      fac = en == 0.0 ? 10.0 : fmin(10.0, fmax(0.2, 0.9 * pow(en, -1.0 / 5)));
      if (rejected) fac = fmin(1.0, fac);
      h_next = h * fac;
      if (clipped && !rejected) h_next = fmax(h_next, h_prop);
      break;
    }}
    S[S_NREJ] += 1; rejected = 1; clipped = 0;
    h *= fmax(0.2, 0.9 * pow(en, -1.0 / 5));
  }}
  S[S_NSTEPS] += 1;
  memcpy(S + S_XOLD, x, NX * sizeof(double));
  S[S_TOLD] = t; S[S_HLAST] = t_new - t; S[S_H] = h_next;
  S[S_T] = t_new;
  memcpy(x, xn, NX * sizeof(double));
  memcpy(S + S_K, K + 6 * NX, NX * sizeof(double));
  return 0;
}}

/* the dense output of the last step at t (as DormandPrince.dense) */
void shimmy_dense(const double* S, double t, double* out) {{
  const double* K = S + S_KK;
  double th, pw[4];
  int i, j, c;
  if (S[S_HLAST] == 0.0 || t == S[S_T]) {{ memcpy(out, S + S_X, NX * sizeof(double)); return; }}
  th = (t - S[S_TOLD]) / S[S_HLAST];
  pw[0] = th; pw[1] = th * th; pw[2] = th * th * th; pw[3] = th * th * th * th;
  for (i = 0; i < NX; i++) {{
    double acc = 0;
    for (c = 0; c < 4; c++) {{ double q = 0; for (j = 0; j < 7; j++) q += K[j * NX + i] * P_[j][c]; acc += q * pw[c]; }}
    out[i] = S[S_XOLD + i] + S[S_HLAST] * acc;
  }}
}}

/* advance to t_end (steps limited by t_limit >= t_end), state at t_end into x_out */
int shimmy_advance(const double* u, const double* p, double* S, double t_end, double t_limit, double* x_out,
                   int max_steps) {{
  int n = 0, r;
  while (S[S_T] < t_end) {{
    if (n++ >= max_steps) return 3;
    r = step(u, p, S, t_limit);
    if (r) return r;
  }}
  shimmy_dense(S, t_end, x_out);
  for (r = 0; r < NX; r++) if (!isfinite(x_out[r])) return 4;
  return 0;
}}

int shimmy_state_size(void) {{ return S_SIZE; }}
"""


def c_source(rhs_symbol: str, nx: int, nu: int, np_: int, sz_iw: int, sz_w: int) -> str:
    """The stepper's C source for a right-hand side ``rhs_symbol(x, u, p)`` of the given sizes."""
    return C_TEMPLATE.format(rhs=rhs_symbol, nx=nx, nu=max(nu, 1), np=max(np_, 1), sz_iw=sz_iw, sz_w=sz_w)
