"""Certified rightmost roots of linear DDEs (:mod:`shimmy_fmu.analysis.dde.roots`).

References, none of them the code under test:
* Lambert W (scipy.special.lambertw): x′ = −x(t − τ) has exactly the roots λ = W_k(−τ)/τ,
  k ∈ Z (λτ e^{λτ} = −τ), the whole spectrum in closed form.
* A high-resolution pseudospectral discretisation of the infinitesimal generator (Breda, Maset,
  Vermiglio; ``dde_linear.ps_matrix``, a different algorithm: eigenvalues of a collocation
  matrix, no Newton, no counting) at a degree N whose trusted disc |λ|τ <= 1.4N − 8 covers the
  compared region twice over; its eigenvalues converge spectrally (methods.md: N = 30 gives
  ~1e-13 for ωτ ~ 10), so 1e-6 is a safe matching tolerance for the raw eigenvalues.
* mpmath.findroot at 30 digits on the closed-form D of the delay tyre (``known_answers.tyre_D``
  written out from the paper's characteristic function), for the root the old path dropped.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from shimmy_fmu.analysis.dde import linear as dl
from shimmy_fmu.analysis.dde import roots as dr
from shimmy_fmu.analysis import linear_stability

from known_answers import tyre_D, tyre_linear_dde


def _reference(dde, radius):
    """Raw pseudospectral eigenvalues (upper half-plane included twice) inside |λ| <= radius."""
    N = int(math.ceil((2 * radius * dde.tau_max + 8) / 1.4))
    N = max(N, 40)
    ev = np.linalg.eigvals(dl.ps_matrix(dde, N))
    ev = ev[np.isfinite(ev)]
    return ev[np.abs(ev) <= radius]


def _assert_complete(dde, cs, n):
    """Every reference root right of the count line is in the list (and vice versa)."""
    assert cs.certified, cs.status
    assert cs.status == "ok"
    assert len(cs.roots) >= n
    radius = max(1.5 * float(np.max(np.abs(cs.roots))), 8.0 / dde.tau_max)
    ref = _reference(dde, radius)
    # ignore reference roots within 1e-6 of the line (none should be there: the line is put in a gap)
    right = ref[ref.real > cs.cut + 1e-6]
    assert not np.any(np.abs(ref.real - cs.cut) <= 1e-6)
    for z in right:
        assert np.min(np.abs(cs.roots - z)) < 1e-6 * (1 + abs(z)), (z, cs.roots)
    listed = cs.roots[cs.roots.real > cs.cut]
    assert len(listed) == len(right)
    # Newton-polished: the error estimate |D/D'| is at rounding level
    assert np.all(cs.errors <= 1e-12 * (1 + np.abs(cs.roots)))
    # the unstable count equals the reference's
    assert cs.unstable_count == int(np.sum(ref.real > 1e-9))


def test_old_bug_delay_tyre_sixth_root():
    """V = 0.1, L = 3: the old adaptive path returned 5 roots with status "ok" for n_roots = 6 and
    12; the sixth root −3.64 ± 16.38i (mpmath, 30 digits) must now be listed, with status ok."""
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 30
    V, L = mp.mpf("0.1"), mp.mpf(3)
    k = (L - 1) / (L * L + mp.mpf(1) / 3)

    def D(z):
        e = mp.exp(-z)
        return V ** 2 * z ** 2 + 1 - k * ((L - 1) * (1 - e) / z - 2 * e / z + 2 * (1 - e) / z ** 2)

    sixth = complex(mp.findroot(D, mp.mpc(-3.64, 16.38)))
    assert abs(sixth - (-3.6417 + 16.3829j)) < 1e-3
    for n in (6, 12):
        r = linear_stability("delay-tyre", {"V": 0.1, "L": 3}, options={"n_roots": n})
        assert r.status == "ok"
        assert len(r.eigenvalues) >= n
        # roots are per unit of T, the same scale as the mpmath D (tau = 1)
        assert np.min(np.abs(r.eigenvalues - sixth)) < 1e-12 * abs(sixth)
        assert np.min(np.abs(r.eigenvalues - sixth.conjugate())) < 1e-12 * abs(sixth)
        assert r.extra["certified"] is True
        assert np.all(np.abs(tyre_D(r.eigenvalues, 0.1, 3.0)) < 1e-12 * (1 + np.abs(r.eigenvalues) ** 2))


@pytest.mark.parametrize("tau", [0.3, 1.0, math.pi / 2 - 0.05, math.pi / 2 + 0.05, 3.0])
def test_discrete_delay_lambert_w(tau):
    """x′ = −x(t − τ): the 8 rightmost roots are the 8 rightmost W_k(−τ)/τ (all of them: the
    branches k = −6..6 contain every root right of the 13th); rounding-level agreement (1e-13
    relative: both are evaluated in double precision)."""
    from scipy.special import lambertw

    d = dl.LinearDDE(0.0, 1.0, 0.0, 0.0, [0.0], delays=((-1.0, tau),))
    cs = dr.certified_spectrum(d, 8)
    assert cs.status == "ok"
    ref = np.array([complex(lambertw(-tau, k)) / tau for k in range(-6, 7)])
    ref = ref[np.lexsort((-ref.imag, -ref.real))]
    assert len(cs.roots) >= 8
    for z in cs.roots:
        assert np.min(np.abs(ref - z)) < 1e-13 * (1 + abs(z))
    for z in ref[:8]:
        assert np.min(np.abs(cs.roots - z)) < 1e-13 * (1 + abs(z))
    assert cs.unstable_count == int(np.sum(ref.real > 0))
    assert cs.unstable_count == (0 if tau < math.pi / 2 else 2)


def test_count_right_lambert_w():
    """The argument-principle count N(c) against the closed-form spectrum W_k(−τ)/τ for a range
    of lines (exact integers; lines chosen away from every root's real part)."""
    from scipy.special import lambertw

    tau = 1.3
    d = dl.LinearDDE(0.0, 1.0, 0.0, 0.0, [0.0], delays=((-1.0, tau),))
    ref = np.array([complex(lambertw(-tau, k)) / tau for k in range(-40, 41)])
    for c in (0.5, 0.1, -0.7, -1.9, -3.0):
        if np.min(np.abs(ref.real - c)) < 1e-3:
            continue
        assert dr.count_right(d, c) == int(np.sum(ref.real > c))


def _random_tyre_points(n, seed):
    rng = np.random.default_rng(seed)
    V = rng.uniform(0.02, 1.0, n)
    L = rng.uniform(0.0, 10.0, n)
    kap = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 0.6, n))
    return list(zip(V, L, kap))


N_RANDOM = int(os.environ.get("SHIMMY_CERTIFIED_POINTS", "150"))


@pytest.mark.parametrize("chunk", range(2))
def test_no_root_missing_random_delay_tyre(chunk):
    """A few hundred random (V, L, κ) points of the delay tyre (V in [0.02, 1], L in [0, 10],
    κ = 0 or in [0, 0.6]; 2 × SHIMMY_CERTIFIED_POINTS, default 150 each; set it to e.g. 2000 for
    the long version): the certified list equals the high-resolution pseudospectral reference
    right of the count line, no root missing, the unstable counts agree."""
    pts = _random_tyre_points(N_RANDOM, 100 + chunk)
    ddes = [tyre_linear_dde(V, L, kap) for V, L, kap in pts]
    batch = dr.certified_spectra(ddes, 6)
    for d, b in zip(ddes, batch):
        cs = dr.certified_spectrum(d, 6)
        _assert_complete(d, cs, 6)
        _assert_complete(d, b, 6)          # the vectorised path: certified and complete as well


def test_batch_mixed_structures_in_order():
    """certified_spectra on a mixed list (kernel-only, a point delay, no memory term) returns one
    certified result per DDE in order, each equal to the one-point result (1e-12)."""
    ddes = [tyre_linear_dde(0.1, 3.0), dl.LinearDDE(0.0, 1.0, 0.0, 0.0, [0.0], delays=((-1.0, 1.0),)),
            tyre_linear_dde(0.3, 1.0), tyre_linear_dde(0.02, 5.0, 0.2)]
    for d, b in zip(ddes, dr.certified_spectra(ddes, 6)):
        one = dr.certified_spectrum(d, 6)
        assert b.status == one.status == "ok"
        assert b.unstable_count == one.unstable_count
        for z in one.roots:
            assert np.min(np.abs(b.roots - z)) < 1e-12 * (1 + abs(z))


def test_generic_dde_without_quasi_polynomial_structure():
    """Two different delays (the kernel on [−1, 0] and a point delay at 0.7) have no single
    quasi-polynomial form: the seeds come from the pseudospectral matrix; still certified and
    complete against the reference."""
    rng = np.random.default_rng(7)
    for _ in range(12):
        d = dl.LinearDDE(rng.uniform(0.05, 1), rng.uniform(0, 0.3), rng.uniform(0.5, 3), 1.0,
                         rng.uniform(-1, 1, 3), delays=((rng.uniform(-1, 1), 0.7),))
        cs = dr.certified_spectrum(d, 6)
        assert cs.seeds.startswith("pseudospectral")
        _assert_complete(d, cs, 6)


def test_no_memory_term_is_the_whole_finite_spectrum():
    """L = 1 (k = 0): D = V²λ² + 1, the roots ±i/V are the whole spectrum; asking for 6 gives both
    and "ok" (there are no more), the roots on the axis are reported, not counted unstable."""
    r = linear_stability("delay-tyre", {"V": 0.3, "L": 1.0}, options={"n_roots": 6})
    assert r.status == "ok"
    assert len(r.eigenvalues) == 2
    assert np.allclose(sorted(r.eigenvalues.imag), [-1 / 0.3, 1 / 0.3], rtol=1e-14)
    assert r.unstable_count == 0


def test_incomplete_is_reported_not_silent():
    """With no pseudospectral fallback (N_max below the first degree) and only one chain seed the
    list cannot be completed: the result says "incomplete" and how many are missing."""
    d = tyre_linear_dde(0.1, 3.0)
    cs = dr.certified_spectrum(d, 6, N_max=1, jmax=0)
    assert not cs.certified
    assert cs.status.startswith("incomplete")


def test_bad_n_roots():
    from shimmy_fmu.errors import ParameterError

    with pytest.raises(ParameterError, match="n_roots"):
        linear_stability("delay-tyre", {"V": 0.1, "L": 3}, options={"n_roots": 0})


def test_cli_stability_n_roots_contract(capsys):
    """``stability MODEL --n-roots N --json``: at least N rightmost roots, conjugates separately,
    status ok with certified true (the list is the Lambert-free mpmath-checked case above: the
    sixth root −3.6417 ± 16.3829i of V = 0.1, L = 3 must be there)."""
    import json

    from shimmy_fmu.cli import main

    for n in (6, 12):
        assert main(["stability", "delay-tyre", "-p", "V=0.1", "-p", "L=3", "--n-roots", str(n), "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert d["status"] == "ok" and d["certified"] is True
        ev = np.array([complex(a, b) for a, b in d["eigenvalues"]])
        assert len(ev) >= n
        assert np.min(np.abs(ev - (-3.6417 + 16.3829j))) < 1e-4
        assert np.min(np.abs(ev - (-3.6417 - 16.3829j))) < 1e-4
        assert d["unstable_count"] == 0


def test_cli_stability_n_roots_bad_value(capsys):
    from shimmy_fmu.cli import main

    with pytest.raises(SystemExit) as exc:       # argparse's type check: exit 2, one line
        main(["stability", "delay-tyre", "--n-roots", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("shimmy-fmu: error:") and "--n-roots" in err and len(err.strip().splitlines()) == 1


def test_cli_hopf_json_has_extra_block(capsys):
    """``hopf --json`` carries the Python result's ``extra`` as one object (same keys, same
    values as ``HopfResult.extra`` through jsonable)."""
    import json

    from shimmy_fmu.analysis import hopf_normal_form
    from shimmy_fmu.analysis.results import jsonable
    from shimmy_fmu.cli import main

    assert main(["hopf", "delay-tyre", "--vary", "V", "--near", "0.13", "-p", "L=3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    r = hopf_normal_form("delay-tyre", "V", 0.13, {"L": 3})
    assert "extra" in d and set(d["extra"]) == set(r.extra)
    assert d["extra"]["omega_over_alpha"] == pytest.approx(r.extra["omega_over_alpha"], rel=1e-12)
    assert json.loads(json.dumps(jsonable(r.extra)))["dimensionless"] == d["extra"]["dimensionless"]


@pytest.mark.parametrize("c", [3.0, 0.0, -5.0, -30.0, -90.0])
def test_line_bounds_of_the_count(c):
    """The bounds the count relies on (module docstring of dde_roots): B_Q = Σ|k_j|∫_0^τ s^j e^{−cs}ds
    equals scipy.integrate.quad's value (to 1e-8, it carries a 1e-9 safety margin) and is above
    |D(λ) − P(λ)| on the line Re λ = c (sampled); B_2 bounds |D″| there (finite differences)."""
    from scipy.integrate import quad

    d = tyre_linear_dde(0.1, 3.0, 0.2)
    bq, b1, b2 = dr._bounds(d, c)
    K = np.abs(d.kernel)
    ref = sum(K[j] * quad(lambda s: s ** j * math.exp(-c * s), 0, 1, epsabs=0, epsrel=1e-13)[0] for j in range(2))
    assert ref <= bq <= ref * (1 + 1e-8)
    lam = c + 1j * np.linspace(0, 200, 4001)
    D = d.D(lam)
    P = d.m2 * lam ** 2 + d.m1 * lam + d.m0
    assert np.all(np.abs(D - P) <= bq)
    # second difference with h = 1e-3: truncation ~h^2/12 |D^(4)|, rounding ~4 eps |D|/h^2
    # (|D| <= B_Q + |P|): both far below the 1e-4 B_2 + 1e-8 (1 + |P|) + 1e-9 B_Q allowed
    h = 1e-3
    D2 = (d.D(lam + h) - 2 * D + d.D(lam - h)) / h ** 2
    assert np.all(np.abs(D2) <= b2 * (1 + 1e-4) + 1e-8 * (1 + np.abs(P)) + 1e-9 * bq)


@pytest.mark.xdist_group("numba_eager")    # one worker compiles the pass once for both tests
def test_compiled_first_pass_equals_the_python_method(monkeypatch):
    """The compiled first pass (:mod:`shimmy_fmu.analysis.dde._jit`, Numba) and the Python method
    (the same algorithm in numpy, run with the compiled pass switched off) at 60 random (V, L, κ)
    points of the delay tyre: both certified, the same roots to 1e-12 (both Newton-polished to
    rounding on the same D; 1e-12 allows a few ulps of |λ| ~ 10–100 and the different summation
    order of D), the same counts right of the line and right of 0.  Completeness of either list is
    tested against the independent pseudospectral reference above."""
    pytest.importorskip("numba")
    from shimmy_fmu.analysis.dde import _jit as _dde_jit
    monkeypatch.setenv("SHIMMY_FMU_JIT", "eager")       # compile here if no cache yet (not in the background)

    pts = _random_tyre_points(60, 7)
    ddes = [tyre_linear_dde(V, L, kap) for V, L, kap in pts]
    fast = [dr.certified_spectrum(d, 6) for d in ddes]
    assert all(f.seeds.endswith("(compiled)") for f in fast), {f.seeds for f in fast}
    monkeypatch.setattr(_dde_jit, "AVAILABLE", False)
    for d, f in zip(ddes, fast):
        slow = dr.certified_spectrum(d, 6)
        assert "compiled" not in slow.seeds
        assert f.status == slow.status == "ok"
        assert len(f.roots) == len(slow.roots)
        assert np.all(np.abs(f.roots - slow.roots) <= 1e-12 * (1 + np.abs(slow.roots)))
        assert f.cut == slow.cut
        assert (f.count_right_of_cut, f.count_unstable) == (slow.count_right_of_cut, slow.count_unstable)


def _random_quasi_polynomial_ddes(n, seed):
    """Random retarded DDEs of the quasi-polynomial structure: m2 > 0 or first order, a kernel of
    1–4 coefficients on [−τ, 0] (sometimes zero), sometimes point delays at τ and at 0."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        m2 = 0.0 if rng.random() < 0.25 else rng.uniform(0.01, 2)
        m1 = rng.uniform(0.05, 1) if m2 == 0 else rng.uniform(-0.2, 1)
        tau = rng.uniform(0.2, 3)
        K = rng.uniform(-2, 2, int(rng.integers(1, 5))) * (0 if rng.random() < 0.1 else 1)
        delays = []
        if rng.random() < 0.3 or not np.any(K):
            delays.append((rng.uniform(-1, 1), tau))
        if rng.random() < 0.2:
            delays.append((rng.uniform(-1, 1), 0.0))
        out.append((dl.LinearDDE(m2, m1, rng.uniform(-2, 3), tau, K, tuple(delays)), int(rng.integers(2, 10))))
    return out


@pytest.mark.xdist_group("numba_eager")    # one worker compiles the pass once for both tests
def test_compiled_first_pass_on_random_quasi_polynomial_ddes(monkeypatch):
    """80 random quasi-polynomial DDEs (first and second order, kernels of 1–4 coefficients, point
    delays at τ and 0, 2–9 roots asked): the compiled pass and the Python method give the same
    status and roots (1e-10 relative: Newton-polished on the same D, larger |D′| spread than the
    tyre), and the certified lists are complete against the pseudospectral reference."""
    pytest.importorskip("numba")
    from shimmy_fmu.analysis.dde import _jit as _dde_jit
    monkeypatch.setenv("SHIMMY_FMU_JIT", "eager")       # compile here if no cache yet (not in the background)

    cases = _random_quasi_polynomial_ddes(80, 3)
    fast = [dr.certified_spectrum(d, n) for d, n in cases]
    assert sum(f.seeds.endswith("(compiled)") for f in fast) >= 70       # the compiled pass is the usual one
    monkeypatch.setattr(_dde_jit, "AVAILABLE", False)
    for (d, n), f in zip(cases, fast):
        slow = dr.certified_spectrum(d, n)
        assert f.status == slow.status == "ok"
        assert len(f.roots) == len(slow.roots)
        assert np.all(np.abs(f.roots - slow.roots) <= 1e-10 * (1 + np.abs(slow.roots)))
        _assert_complete(d, f, n)


def test_a_running_compilation_is_waited_for_not_repeated(monkeypatch, tmp_path):
    """The lock file of the background compilation (shimmy_fmu.analysis.dde._jit): a live other process in it
    is a compilation to wait for; the compiling process itself (its own pid in the lock), a process that is
    gone, no lock, or a garbled one are none — so the compiling process, run with SHIMMY_FMU_JIT=eager,
    never waits for itself (it did: 180 s), and nobody waits for a dead one."""
    import subprocess
    import sys

    from shimmy_fmu.analysis.dde import _jit as jit

    lock = tmp_path / "shimmy_fmu_jit.lock"
    monkeypatch.setattr(jit, "_lock_path", lambda: str(lock))
    assert jit._compiling_pid() is None and jit.wait_for_background_compilation() is False
    lock.write_text(str(os.getpid()))
    assert jit._compiling_pid() is None
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock.write_text(str(p.pid))
        assert jit._compiling_pid() == p.pid
        monkeypatch.setattr(jit, "ready", lambda: True)    # its cache appears: the wait ends at once
        assert jit.wait_for_background_compilation(timeout=5) is True
    finally:
        p.kill()
        p.wait()
    assert jit._compiling_pid() is None                   # gone (reaped)
    lock.write_text("garbage")
    assert jit._compiling_pid() is None
