"""Benchmark (issue 11 §1, §2): shimmy-fmu against DDE-BIFTOOL, measured side by side in one run.

What it measures (both sides pinned to the same single core, BLAS threads 1, interleaved):

a. **Spectrum per point.**  The rightmost 6 characteristic roots of the linearised delay tyre
   (κ = 0) at the same 200 random points of the 400 × 400 Figure-5 grid as
   ``bench_dde_certified.py`` (V in [0.02, 1], L in [0, 10], ``default_rng(1)``).

   * ours: :func:`shimmy_fmu.analysis.dde.roots.certified_spectrum` (``dde, 6``) on
     ``LinearDDE(*dde._tyre_closed_form(V, L, 0))``: D(λ) = m2 λ² + m1 λ + m0 − ∫_{−τ}^0 g(θ) e^{λθ} dθ,
     g(θ) = K0 + K1 θ (``dde_linear`` / ``dde_roots._Eval``), here m2 = V², m1 = κV,
     m0 = 1 + 2κVL/(L² + 1/3), τ = 1, K0 = k(L − 1), K1 = −2k, k = (L − 1)/(L² + 1/3).
   * DDE-BIFTOOL: the same equation as the first-order system x = (ψ, ψ′),
     ψ″ = (−m1 ψ′ − m0 ψ + Σ_i W_i g(−τ_i) ψ(t − τ_i)) / m2, the distributed delay replaced by the
     m = 16 point Gauss–Legendre sum on [0, 1] (16 discrete delays τ_i, weights W_i), with
     hand-written Jacobians (``sys_deri``); parameters [V, L, κ, τ_1 … τ_16].  Roots by
     ``p_stabil(funcs, stst_point, method.stability)``, ``method = df_mthod('stst')``: the default
     Chebyshev discretisation (``dde_stst_eig_cheb``) with ``min_number_of_eigenvalues = 6``, in two
     configurations, both run at every point: "default" keeps ``minimal_real_part = −1`` (roots left
     of Re λ = −1 are then only the forced minimum, and spurious collocation roots compete with
     them), "tuned" sets ``minimal_real_part`` to one below the real part of our 6th root (what a
     user who wants the 6 rightmost roots must know or guess).  Timed inside Octave (``tic``/``toc``
     and ``cputime`` around ``p_stabil`` only; the point's construction is not timed, nor on our
     side the LinearDDE's).

   Printed: min / median / max / total per point for both, the ratios, and the accuracy of
   DDE-BIFTOOL's roots against ours, split into the m = 16 quadrature error (the exact roots of the
   16-delay quasi-polynomial, Newton-polished here from ours) and the error of its eigenvalue solver
   on that quasi-polynomial; for reference also our vectorised ``certified_spectra`` over the same
   points (not interleaved: one batch, best of 3).

b. **Hopf branch** along the first lobe, L = 2 … 10 (``--no-hopf`` skips it), in alternating
   blocks (5 runs of ours, 1 of DDE-BIFTOOL, twice):

   * ours: :func:`shimmy_fmu.analysis.branch.hopf_branch` (``get_model("delay-tyre")``,
     ``{"V": 0.2185, "L": 2.0}``, ``"L"``, ``10.0``), as in ``bench_branch.py`` (l1 included; the
     continuation alone from its ``extra["timing_s"]``);
   * DDE-BIFTOOL: the same m = 16 system, the tutorial sequence from the stst point
     (V, L) = (0.2185, 2): ``p_stabil``, ``p_tohopf``, ``p_correc`` (free V), a second point at
     L = 2.05, ``df_brnch(funcs, [V, L], 'hopf')`` with ``max_step`` 0.4 in L (our branch's largest
     step) and ``max_bound`` L = 10, ``br_contn`` without plotting or stability; timed inside
     Octave, whole (from the stst point) and ``br_contn`` alone.  No l1 (DDE-BIFTOOL's normal form
     is its separate nmfm extension, not run here).
   Printed: points, points/s, the ratios, and max |V − V_exact| along each branch, V_exact from the
   closed-form κ = 0 lobe at each point's L (an independent check of both).

The machine load (``os.getloadavg()``) is printed before and after.

Requirements (not part of the test suite or CI; without them the script says what is missing and
exits 0):

* GNU Octave on PATH: ``apt-get install octave`` (Debian bookworm: 7.3.0).
* ``DDEBIFTOOL_DIR`` pointing to a DDE-BIFTOOL checkout (the folder holding ``ddebiftool/``), from
  the public repository https://github.com/DDE-BifTool/DDE-Biftool (``git clone`` it; the driver
  uses only ``ddebiftool/``).  Measured here with its files at their newest revision in the
  repository's git history as we could read it (commits 76060b1, 471d1c3, 08818b8, 6c01976,
  1657ab1, 72eb124, 3f7ff51 of github.com/DDE-BifTool/DDE-Biftool; svn ids up to r374,
  2019-09-14), the 43 files the driver calls.  DDE-BIFTOOL is not part of this repository and
  must not be copied into it.

Run: ``DDEBIFTOOL_DIR=/path/to/DDE-Biftool python benchmarks/bench_ddebiftool.py [--sample 200]
[--no-hopf]`` (``--sample 0`` skips part a).  Writes only a temporary folder (the Octave driver), removed at the end.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ.setdefault("SHIMMY_FMU_JIT", "eager")   # measure the compiled pass: compile now if there is no cache

import argparse  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

M_GL = 16

# -- the Octave side (written to a temporary folder at run time) ---------------------------------

TYRE_DDE_M = r"""function funcs = tyre_dde(W)
% delay tyre, first-order form x = (psi, psi'); the distributed delay as
% sum_i W(i) g(-tau_i) psi(t - tau_i); parameters p = [V, L, kappa, tau_1 .. tau_m]
W = W(:).';
m = numel(W);
funcs = set_funcs('sys_rhs', @(x,p) rhs(x,p,W), 'sys_tau', @() 3+(1:m), ...
                  'sys_deri', @(x,p,nx,np,v) deri(x,p,nx,np,v,W));
end

function [m2,m1,m0,K0,K1,d] = coef(p)
% the coefficients of shimmy_fmu's delay tyre (equations/delay_tyre.py, chart_coefficients)
V = p(1); L = p(2); kap = p(3);
q = L^2 + 1/3; k = (L-1)/q; dk = (-L^2 + 2*L + 1/3)/q^2;
m2 = V^2; m1 = kap*V; m0 = 1 + 2*kap*V*L/q;
K0 = k*(L-1); K1 = -2*k;
% d.(name) = [d/dV, d/dL, d/dkappa]
d.m2 = [2*V, 0, 0];
d.m1 = [kap, 0, V];
d.m0 = [2*kap*L/q, 2*kap*V*(1/3 - L^2)/q^2, 2*V*L/q];
d.K0 = [0, dk*(L-1) + k, 0];
d.K1 = [0, -2*dk, 0];
end

function y = rhs(x,p,W)
[m2,m1,m0,K0,K1] = coef(p);
tau = p(4:end);
g = K0 - K1*tau;                       % g(theta) = K0 + K1*theta at theta = -tau_i
y = [x(2,1); (-m1*x(2,1) - m0*x(1,1) + (W.*g)*x(1,2:end).')/m2];
end

function J = deri(x,p,nx,np,v,W)
m = numel(W);
[m2,m1,m0,K0,K1,d] = coef(p);
tau = p(4:end);
g = K0 - K1*tau;
if numel(nx)==1 && isempty(np)
  if nx==0
    J = [0, 1; -m0/m2, -m1/m2];
  else
    J = [0, 0; W(nx)*g(nx)/m2, 0];
  end
elseif numel(nx)==2 && isempty(np)
  J = zeros(2,2);                      % linear: second derivatives in x vanish
elseif isempty(nx) && numel(np)==1
  J = zeros(2,1);
  for j = 0:m
    J = J + dA(j, np)*x(:,j+1);
  end
elseif numel(nx)==1 && numel(np)==1
  J = dA(nx, np);
else
  error('tyre_dde: derivative nx=%s np=%s not implemented', mat2str(nx), mat2str(np));
end
  function A = dA(j, ip)               % d/dp(ip) of the Jacobian wrt x(:,j+1)
    A = zeros(2,2);
    if ip <= 3
      if j==0
        A(2,1) = -(d.m0(ip)*m2 - m0*d.m2(ip))/m2^2;
        A(2,2) = -(d.m1(ip)*m2 - m1*d.m2(ip))/m2^2;
      else
        dg = d.K0(ip) - d.K1(ip)*tau(j);
        A(2,1) = W(j)*(dg*m2 - g(j)*d.m2(ip))/m2^2;
      end
    elseif j>0 && ip-3==j
      A(2,1) = -W(j)*K1/m2;
    end
  end
end
"""

SERVER_M = r"""% shimmy-fmu benchmark driver setup (run in Octave's interactive mode, fed by stdin)
more off;
root = getenv('DDEBIFTOOL_DIR');
addpath(fullfile(root, 'ddebiftool'));
if exist(fullfile(root, 'ddebiftool_utilities'), 'dir')
  addpath(fullfile(root, 'ddebiftool_utilities'));
end
gl = load('gl.txt');                   % columns: tau_i, W_i on [0, 1]
bt_tau = gl(:,1).'; bt_W = gl(:,2).';
bt_funcs = tyre_dde(bt_W);
bt_method = df_mthod('stst');
bt_ms = bt_method.stability;
bt_ms.min_number_of_eigenvalues = 6;
printf('@@READY %s\n', version()); fflush(stdout);
"""

SPEC_M = r"""function bt_spec(funcs, tau, ms, V, L, kap, mrp)
% rightmost roots at (V, L, kappa), timed around p_stabil only; one answer line;
% mrp: method.stability.minimal_real_part (NaN: keep df_mthod's)
pt = dde_stst_create('x', [0; 0], 'parameter', [V, L, kap, tau]);
if ~isnan(mrp)
  ms.minimal_real_part = mrp;
end
c0 = cputime; t0 = tic;
st = p_stabil(funcs, pt, ms);
t = toc(t0); c = cputime - c0;
l = st.l1(:);
printf('@@R %.17g %.17g %d', t, c, numel(l));
printf(' %.17g %.17g', [real(l).'; imag(l).']);
printf('\n'); fflush(stdout);
end
"""

HOPF_M = r"""function bt_hopf(funcs, tau, V0, L0, Lend, maxstep)
% Hopf branch in (V, L) from the stst point (V0, L0) to L = Lend, the tutorial way: stability of
% the stst, p_tohopf, p_correc in V, a second point at L0 + 0.05, br_contn (no plotting, no
% stability along the branch); one answer line
iV = 1; iL = 2;
c0 = cputime; t0 = tic;
pt = dde_stst_create('x', [0; 0], 'parameter', [V0, L0, 0, tau]);
pt.stability = p_stabil(funcs, pt, getfield(df_mthod('stst'), 'stability'));
hopf = p_tohopf(funcs, pt);
mh = df_mthod('hopf');
[hopf, suc1] = p_correc(funcs, hopf, iV, [], mh.point);
br = df_brnch(funcs, [iV, iL], 'hopf');
br.parameter.min_bound = [br.parameter.min_bound; iL, L0 - 0.5];
br.parameter.max_bound = [iL, Lend];
br.parameter.max_step = [iL, maxstep];
br.method.continuation.plot = 0;
br.point = hopf;
hopf.parameter(iL) = L0 + 0.05;
[hopf, suc2] = p_correc(funcs, hopf, iV, [], mh.point);
br.point(2) = hopf;
t1 = tic;
[br, s, f, r] = br_contn(funcs, br, 1000);
t_c = toc(t1); t = toc(t0); c = cputime - c0;
Vs = arrayfun(@(p) p.parameter(iV), br.point);
Ls = arrayfun(@(p) p.parameter(iL), br.point);
ws = arrayfun(@(p) p.omega, br.point);
printf('@@H %.17g %.17g %.17g %d %d %d %d %d %d', t, t_c, c, suc1 && suc2, numel(Vs), s, f, r);
printf(' %.17g %.17g %.17g', [Vs; Ls; ws]);
printf('\n'); fflush(stdout);
end
"""


def _stats_ms(t):
    t = np.asarray(t) * 1e3
    return (f"min {t.min():8.3f}  median {np.median(t):8.3f}  max {t.max():8.3f} ms  "
            f"(total {t.sum() / 1e3:7.2f} s)")


def _requirements():
    """(octave executable, DDE-BIFTOOL folder) or None after printing what is missing."""
    octave = shutil.which("octave-cli") or shutil.which("octave")
    root = os.environ.get("DDEBIFTOOL_DIR", "")
    missing = []
    if octave is None:
        missing.append("GNU Octave on PATH (Debian: apt-get install octave)")
    if not root or not os.path.isfile(os.path.join(root, "ddebiftool", "p_stabil.m")):
        missing.append(f"DDEBIFTOOL_DIR pointing to a DDE-BIFTOOL checkout with ddebiftool/p_stabil.m "
                       f"(got {root!r}); source: https://github.com/DDE-BifTool/DDE-Biftool")
    if missing:
        print("bench_ddebiftool: skipped, it needs " + "; and ".join(missing))
        return None
    return octave, root


class _Octave:
    """One persistent Octave process (interactive mode, commands on stdin: Octave reads a script's
    ``stdin`` in blocks, its command line line by line); one command, one ``@@`` answer line."""

    def __init__(self, octave: str, root: str, workdir: str):
        env = dict(os.environ, DDEBIFTOOL_DIR=root, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        self.p = subprocess.Popen([octave, "--norc", "--quiet", "--no-window-system", "--interactive",
                                   "--no-line-editing"],
                                  cwd=workdir, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=env)
        self.banner = self.ask("PS1(''); PS2(''); server")
        if not self.banner.startswith("READY"):
            raise RuntimeError(f"Octave driver did not start: {self.banner!r}")

    def _line(self) -> str:
        while True:
            s = self.p.stdout.readline()
            if not s:
                err = self.p.stderr.read() if self.p.poll() is not None else ""
                raise RuntimeError(f"Octave driver ended: {err[-2000:]}")
            if "@@" in s:              # answers; anything else is DDE-BIFTOOL's chatter
                return s[s.index("@@") + 2:].strip()

    def ask(self, cmd: str) -> str:
        """Run one command; an Octave error comes back as the answer ``ERR message``."""
        self.p.stdin.write(f"try, {cmd}, catch bt_e, printf('@@ERR %s\\n', bt_e.message); "
                           f"fflush(stdout); end\n")
        self.p.stdin.flush()
        ans = self._line()
        if ans.startswith("ERR"):
            raise RuntimeError(f"Octave: {cmd}: {ans[4:]}")
        return ans

    def close(self):
        try:
            self.p.stdin.write("exit\n")
            self.p.stdin.flush()
            self.p.wait(timeout=30)
        except Exception:  # noqa: BLE001
            self.p.kill()


def _sample(sample: int):
    """The 200 points of bench_dde_certified.py / bench_delay_chart.py."""
    n = 400
    xs = np.linspace(0.02, 1.0, n)
    ys = np.linspace(0.0, 10.0, n)
    rng = np.random.default_rng(1)
    idx = rng.choice(n * n, size=sample, replace=False)
    Vg, Lg = np.meshgrid(xs, ys)
    return Vg.ravel()[idx], Lg.ravel()[idx]


def _gl(m: int):
    """Gauss–Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(m)
    return (x + 1) / 2, w / 2


def _polish_quadrature(d, tau, W, lam):
    """Newton on the m-point quasi-polynomial D_m(λ) = m2λ² + m1λ + m0 − Σ W_i g(−τ_i) e^{−λτ_i}."""
    g = d.kernel[0] - d.kernel[1] * tau if len(d.kernel) > 1 else d.kernel[0] + 0 * tau
    c = W * g
    z = complex(lam)
    for _ in range(30):
        e = c * np.exp(-z * tau)
        f = d.m2 * z * z + d.m1 * z + d.m0 - e.sum()
        df = 2 * d.m2 * z + d.m1 + (tau * e).sum()
        dz = f / df
        z -= dz
        if abs(dz) < 1e-15 * (1 + abs(z)):
            break
    return z


def spectrum_part(oc: _Octave, sample: int, tau, W):
    from shimmy_fmu.analysis.dde import backend as dde
    from shimmy_fmu.analysis.dde import linear as dl
    from shimmy_fmu.analysis.dde import roots as dr

    Vs, Ls = _sample(sample)
    co = dde._tyre_closed_form(Vs, Ls, 0.0)
    ddes = [dl.LinearDDE(co[0][i], co[1][i], co[2][i], co[3][i], co[4][i]) for i in range(sample)]
    dr.certified_spectrum(ddes[0], 6)                       # warm-up, both sides
    oc.ask(f"bt_spec(bt_funcs, bt_tau, bt_ms, {Vs[0]:.17g}, {Ls[0]:.17g}, 0, NaN)")
    # DDE-BIFTOOL configurations: df_mthod's stability method with min_number_of_eigenvalues = 6,
    # (1) as it is (minimal_real_part = -1), (2) minimal_real_part one below our 6th root
    configs = ("default", "tuned")
    t_us, c_us = [], []
    t_bt = {c: [] for c in configs}
    c_bt = {c: [] for c in configs}
    n_bt = {c: [] for c in configs}
    err = {c: ([], [], []) for c in configs}               # total, quadrature, solver
    ok = 0
    quad_bad = []
    for i, d in enumerate(ddes):                            # interleaved point by point
        w0, p0 = time.perf_counter(), time.process_time()
        cs = dr.certified_spectrum(d, 6)
        t_us.append(time.perf_counter() - w0)
        c_us.append(time.process_time() - p0)
        ok += cs.status == "ok"
        want = cs.roots[:6]
        zq = [_polish_quadrature(d, tau, W, z) for z in want]
        for cfg in configs:
            mrp = "NaN" if cfg == "default" else f"{want[-1].real - 1:.17g}"
            ans = oc.ask(f"bt_spec(bt_funcs, bt_tau, bt_ms, {Vs[i]:.17g}, {Ls[i]:.17g}, 0, {mrp})").split()
            t_bt[cfg].append(float(ans[1]))
            c_bt[cfg].append(float(ans[2]))
            k = int(ans[3])
            vals = np.array([float(v) for v in ans[4:4 + 2 * k]]).reshape(-1, 2)
            lb = vals[:, 0] + 1j * vals[:, 1]
            # which of the 6 it found: the m = 16 root (ours polished on its quasi-polynomial) to
            # 1e-6 relative, so that a root moved by the quadrature still counts as found
            dist_q = [np.min(np.abs(lb - q)) / (1 + abs(z)) if len(lb) else np.inf for q, z in zip(zq, want)]
            found = [j for j, x in enumerate(dist_q) if x < 1e-6]
            n_bt[cfg].append(len(found))
            if found:
                err[cfg][0].append(max(np.min(np.abs(lb - want[j])) / (1 + abs(want[j])) for j in found))
                err[cfg][2].append(max(dist_q[j] for j in found))
        eq = [abs(q - z) / (1 + abs(z)) for q, z in zip(zq, want)]
        err["default"][1].append(max(eq))
        if max(eq) > 1e-8:
            j = int(np.argmax(eq))
            quad_bad.append((Vs[i], Ls[i], want[j], max(eq)))
    tb_batch = []
    for _ in range(3):                                      # our vectorised path, for reference
        w0 = time.perf_counter()
        dr.certified_spectra(ddes, 6)
        tb_batch.append((time.perf_counter() - w0) / sample)
    t_batch = min(tb_batch)
    e_quad = np.asarray(err["default"][1])
    print(f"a. delay-tyre rightmost 6 roots at {sample} random points of the 400 x 400 Figure-5 grid "
          f"(kappa = 0), interleaved point by point, one core")
    print(f"  ours (certified_spectrum), wall:         {_stats_ms(t_us)}")
    print(f"  ours, CPU:                               {_stats_ms(c_us)}")
    for cfg in configs:
        what = ("df_mthod('stst') cheb, minimal_real_part -1" if cfg == "default" else
                "same, minimal_real_part = Re(our 6th root) - 1")
        print(f"  DDE-BIFTOOL m={M_GL} p_stabil, {what}, min_number_of_eigenvalues 6:")
        print(f"    wall:                                  {_stats_ms(t_bt[cfg])}")
        print(f"    CPU:                                   {_stats_ms(c_bt[cfg])}")
        tb, cb = np.asarray(t_bt[cfg]), np.asarray(c_bt[cfg])
        print(f"    ratio DDE-BIFTOOL / ours: median {np.median(tb) / np.median(t_us):.1f} x, "
              f"total {tb.sum() / np.sum(t_us):.1f} x, min {tb.min() / np.min(t_us):.1f} x, "
              f"max {tb.max() / np.max(t_us):.1f} x (wall); CPU median "
              f"{np.median(cb) / np.median(c_us):.1f} x, total {cb.sum() / np.sum(c_us):.1f} x")
        nb = np.asarray(n_bt[cfg])
        print(f"    found all 6 (the m = {M_GL} roots nearest ours, to 1e-6) at {int(np.sum(nb == 6))}/{sample} points (per point "
              f"{nb.min()} ... {nb.max()}, median {np.median(nb):.0f})")
        et, es = np.asarray(err[cfg][0]), np.asarray(err[cfg][2])
        print(f"    error of the roots it found vs ours, |dlambda|/(1+|lambda|), max per point: "
              f"median {np.median(et):.1e}, max {np.max(et):.1e}; its eigenvalue solver alone (vs the "
              f"exact roots of the 16-delay quasi-polynomial): median {np.median(es):.1e}, max {np.max(es):.1e}")
    print(f"  m = {M_GL} quadrature error alone (exact roots of the 16-delay quasi-polynomial, Newton from "
          f"ours, vs ours; max over the 6): median {np.median(e_quad):.1e}, max {np.max(e_quad):.1e}")
    if quad_bad:
        print(f"    > 1e-8 at {len(quad_bad)}/{sample} points, all with V <= {max(q[0] for q in quad_bad):.4f}: "
              + "; ".join(f"(V, L) = ({V:.4f}, {L:.3f}) root {z.real:.4f}{z.imag:+.4f}i off by {e:.1e}"
                          for V, L, z, e in sorted(quad_bad, key=lambda q: -q[3])))
    print(f"  ours: status ok at {ok}/{sample}")
    print(f"  for reference, ours vectorised over the {sample} points (certified_spectra, best of 3, after the "
          f"above): {t_batch * 1e3:.3f} ms/point; DDE-BIFTOOL median / this: "
          f"{np.median(t_bt['default']) / t_batch:.0f} x (default), {np.median(t_bt['tuned']) / t_batch:.0f} x (tuned)")
    print(f"  400 x 400 chart by per-point spectra, extrapolated from the means: ours "
          f"{np.mean(t_us) * 160000:.0f} s, DDE-BIFTOOL {np.mean(t_bt['default']) * 160000:.0f} s "
          f"(default), {np.mean(t_bt['tuned']) * 160000:.0f} s (tuned)")
    return {"median_ours": float(np.median(t_us)),
            "median_bt": {c: float(np.median(t_bt[c])) for c in configs}}


def main(sample: int = 200, hopf: bool = True) -> int:
    req = _requirements()
    if req is None:
        return 0
    octave, root = req
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # Octave inherits it
        core = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        core = "not pinned"
    load0 = os.getloadavg()
    tau, W = _gl(M_GL)
    work = tempfile.mkdtemp(prefix="bench_ddebiftool_")
    try:
        for name, text in (("tyre_dde.m", TYRE_DDE_M), ("server.m", SERVER_M), ("bt_spec.m", SPEC_M),
                           ("bt_hopf.m", HOPF_M)):
            with open(os.path.join(work, name), "w") as fh:
                fh.write(text)
        np.savetxt(os.path.join(work, "gl.txt"), np.column_stack([tau, W]), fmt="%.17g")
        oc = _Octave(octave, root, work)
        try:
            print(f"shimmy-fmu vs DDE-BIFTOOL ({root}), Octave {oc.banner.split()[1]}, core {core}, "
                  f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
            if sample:
                spectrum_part(oc, sample, tau, W)
            if hopf:
                hopf_part(oc)
        finally:
            oc.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load1 = os.getloadavg()
    print(f"load average at the end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return 0


def _lobe1_V(L: float, w0: float) -> tuple[float, float]:
    """The exact first-lobe Hopf point (V, ω) at L (κ = 0): Im D(iω) = 0 is
    L = 1 + 2(ω cos ω − sin ω)/(ω(1 − cos ω)) (independent of V), then
    V² = (1 − k Re F)/ω² (equations/delay_tyre.py, the D-subdivision comment); ω by Newton from w0."""
    def Lw(w):
        return 1 + 2 * (w * np.cos(w) - np.sin(w)) / (w * (1 - np.cos(w)))
    w = float(w0)
    for _ in range(60):
        h = 1e-7 * w
        dw = (Lw(w) - L) / ((Lw(w + h) - Lw(w - h)) / (2 * h))
        w -= dw
        if abs(dw) < 1e-15 * w:
            break
    k = (L - 1) / (L * L + 1 / 3)
    ReF = (L + 1) * np.sin(w) / w - 2 * (1 - np.cos(w)) / w ** 2
    return float(np.sqrt((1 - k * ReF) / w ** 2)), w


def hopf_part(oc: _Octave, rounds: int = 2, reps: int = 5, maxstep: float = 0.4):
    from shimmy_fmu.analysis.branch import hopf_branch
    from shimmy_fmu.equations import get_model

    tyre = get_model("delay-tyre")
    start, L_end = {"V": 0.2185, "L": 2.0}, 10.0
    hopf_branch(tyre, start, "L", 2.2)                      # warm-up (imports, CasADi builds)
    oc.ask(f"bt_hopf(bt_funcs, bt_tau, 0.2185, 2.0, 2.3, {maxstep})")
    ours, ours_c, bt, bt_c = [], [], [], []
    for _ in range(rounds):                                 # alternate blocks: same load for both
        for _ in range(reps):
            w0 = time.perf_counter()
            b = hopf_branch(tyre, start, "L", L_end)
            dt = time.perf_counter() - w0
            ours.append(len(b.points) / dt)
            ours_c.append(len(b.points) / b.extra["timing_s"]["continuation"])
        ans = oc.ask(f"bt_hopf(bt_funcs, bt_tau, 0.2185, 2.0, {L_end}, {maxstep})").split()
        t, t_c, c = (float(x) for x in ans[1:4])
        ok, npts, s, f, r = (int(x) for x in ans[4:9])
        trip = np.array([float(x) for x in ans[9:9 + 3 * npts]]).reshape(-1, 3)
        bt.append(npts / t)
        bt_c.append(npts / t_c)
    n_ours = len(b.points)
    e_ours = max(abs(p["V"] - _lobe1_V(p["L"], p["omega"])[0]) for p in b.points)
    e_bt = max(abs(V - _lobe1_V(L, w)[0]) for V, L, w in trip)
    print(f"b. delay-tyre first-lobe Hopf branch, L = 2 ... {L_end:g}, from (V, L) = (0.2185, 2), "
          f"{rounds} rounds of ({reps} x ours, 1 x DDE-BIFTOOL)")
    print(f"  ours hopf_branch (l1 at every point, tol 1e-12): {n_ours} points; points/s per run: "
          f"median {np.median(ours):.1f}, min {min(ours):.1f}, max {max(ours):.1f}; continuation alone "
          f"(no l1) median {np.median(ours_c):.1f}")
    print(f"  DDE-BIFTOOL m={M_GL} (p_tohopf, p_correc, br_contn, max_step {maxstep} in L, no l1): "
          f"{npts} points (succ {s}, fail {f}, rejected {r}, start ok {ok}), points/s per run: "
          f"{', '.join(f'{x:.2f}' for x in bt)} (whole, from the stst point); br_contn alone "
          f"{', '.join(f'{x:.2f}' for x in bt_c)}")
    print(f"  ratio ours / DDE-BIFTOOL points/s: {np.median(ours) / np.median(bt):.0f} x with our l1 "
          f"included; continuation alone {np.median(ours_c) / np.median(bt_c):.0f} x")
    print(f"  max |V - V_exact| along the branch (V_exact from the closed-form lobe at each point's L): "
          f"ours {e_ours:.1e}, DDE-BIFTOOL {e_bt:.1e}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=200)
    ap.add_argument("--no-hopf", action="store_true")
    a = ap.parse_args()
    sys.exit(main(a.sample, not a.no_hopf))
