"""The native (no-Python) model components of the delay tyre, driven through ctypes.

The components (fmu_build/native/sc_delay_tyre.c, sc_delay_towed.c on contact_memory_c.h) are
compiled with the system C compiler and the FMU build's flags into a test library and called
through the component interface (INTERFACES.md C, fmu_build/native/component.h), before and
without the fmi2 layer.

Where expected values come from:

* **the Python reference implementation** (shimmy_fmu/runtime: DelayTyreEngine, DelayTowedEngine
  on contact_memory.py) -- the engines the pythonfmu FMUs run, an independent implementation in
  another language, stepped side by side with the same inputs.  The C is a port with the same
  operations in the same order compiled without contraction (``-ffp-contract=off``), and the towed
  wheel's Omega' is the same CasADi-generated C in both, so the outputs must be *equal*
  (``assert_array_equal``: issue 13 asks for 1e-12 relative and bit for bit where the arithmetic is
  the same; it is the same everywhere here);
* **the exact geometry** of the contact line (Stepan 1998, Sec. 5, sigma = 0: the deformed contact
  line is the leading edge's past ground path, q = (L(t') - C(t)).e_y(t)), computed in the test from
  the prescribed motion on a fine grid of t' (trapezoid rule on 40001 samples, error ~1e-9 of the
  amplitude), for the cases the Python memory cannot run (small steps: IndexError, issue 10 sec. 6);
* **closed-form stopping rules** for bounded work (issue 13 sec. 2): a step that would need more
  than ``max_internal_steps`` sub-steps is refused at once with a message naming the cause.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from native_harness import (TOWED_INPUTS, TOWED_OUTPUTS, TOWED_PARAMS, TYRE_INPUTS, TYRE_OUTPUTS, TYRE_PARAMS,
                            Component, build_component, delay_tyre_model, generate_rhs, model_header, python_spec,
                            towed_header)
from shimmy_fmu.runtime.dopri_c import find_compiler

# one worker for the module (its fixtures compile the components once)
pytestmark = [pytest.mark.skipif(find_compiler() is None,
                                reason="no C compiler (cc/gcc/clang or $CC): the native components cannot be built"),
              pytest.mark.xdist_group("native_components")]

A, C = 0.05, 2e5   # the declaration's defaults of a [m] and c [N/m^2]


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("native_components")
    m = delay_tyre_model()
    tyre = build_component(tmp, "sc_delay_tyre.c", model_header(TYRE_PARAMS, TYRE_INPUTS, TYRE_OUTPUTS),
                           name="tyre")
    f, src, rhs_lib = generate_rhs(m, tmp)
    towed = build_component(tmp, "sc_delay_towed.c", towed_header(m, f), extra_sources=[src], name="towed")
    return {"model": m, "tyre": tyre, "towed": towed, "rhs": rhs_lib, "f": f}


# -- the tyre ------------------------------------------------------------------------------------
def _tyre(libs, n, u0, a=A, c=C):
    comp = Component(libs["tyre"], 3, 5, 3)
    rc, msg = comp.configure([a, c, n], u0)
    assert rc == 0, msg
    return comp


def _python_tyre(libs, n, u0, a=A, c=C):
    from shimmy_fmu.runtime.fmu_delay import DelayTyreEngine

    e = DelayTyreEngine(python_spec(libs["model"]), {})
    e.configure({"a": a, "c": c, "n_points": n}, {}, list(u0), {}, 0.0, None, 1e-8, 1e-10)
    return e


_rng = np.random.default_rng(1)
_JITTER = [[1e-4 * (-1) ** k, 1e-5 * _rng.standard_normal(), 0.0, 0.3 * _rng.standard_normal(), 0.0]
           for k in range(4000)]
TYRE_CASES = {
    # name: (n_points, h, steps, inputs(t) -> [vx, y, vy, yaw, yaw_rate], set inputs every k-th step)
    "shimmy-like yaw, host sets yaw only": (128, 1e-3, 2000, lambda t: [0.641, 0.0, 0.0, 1e-3 * math.sin(30 * t), 0.0], 1),
    "cornering with lateral motion": (128, 1e-3, 2000, lambda t: [1.0, 0.002 * math.sin(4 * t), 0.008 * math.cos(4 * t),
                                                                 0.03 * math.sin(5 * t), 0.15 * math.cos(5 * t)], 1),
    "coarse memory, fast, large angles": (32, 2e-3, 2500, lambda t: [2.0, 0.01 * math.sin(5 * t), 0.0,
                                                                     0.05 * math.sin(12 * t), 0.6 * math.cos(12 * t)], 1),
    "stop, turn on the spot, restart": (64, 1e-3, 2000, lambda t: [0.5 if (t < 1.0 or t > 1.5) else 0.0, 0.0, 0.0,
                                                                  0.02 * min(max(t - 1.0, 0.0), 0.5), 0.0], 1),
    "host sets inputs every 3rd step": (128, 1e-3, 2000, lambda t: [0.8, 0.0, 0.01, 0.02 * math.sin(3 * t),
                                                                    0.06 * math.cos(3 * t)], 3),
    # issue 10 sec. 6: the pythonfmu tyre failed here at t = 0.21 s (IndexError) before helper v10's fix
    "issue 10 case: h = 1e-4, n = 128": (128, 1e-4, 2500, lambda t: [0.641, 0.0, 0.0, 1e-3 * math.sin(30 * t), 0.0], 1),
    "turned round (yaw 4.4 rad: rolling backwards), then back": (
        128, 1e-3, 3000, lambda t: [0.641, 0.0, 0.0, 4.4 if t < 1.0 else (0.02 * math.sin(3 * t) if t > 2.0 else
                                                                          4.4 - 4.4 * (t - 1.0)), 0.0], 1),
    "heading wrapped to (-pi, pi] while turning": (64, 1e-3, 3000, lambda t: [0.5, 0.0, 0.0,
                                                                            math.remainder(2.0 * t, 2 * math.pi), 2.0], 1),
    "forwards and backwards": (32, 1e-3, 3000, lambda t: [0.5 * math.sin(6 * t), 0.0, 0.0, 0.05 * math.sin(2 * t), 0.0], 1),
    # helper v10's grid-test motions (tests/test_contact_memory_grid.py): crabbing through turns with the
    # yaw wrapped (backward rolling while cos psi < 0), and stop-and-go with a jittering pose
    "crabbing through turns, wrapped yaw": (64, 1e-3, 2500, lambda t: [1.0, 0.0, 0.0,
                                                                       math.remainder(0.3 + 2.0 * t, 2 * math.pi), 2.0], 1),
    "stop-and-go with jitter": (32, 1e-3, 2500, lambda t: _JITTER[int(round(t / 1e-3)) % len(_JITTER)], 1),
    # the leading edge circles round the wheel (radius v/r < a): the window fills and is thinned
    "tight circles (the window is thinned)": (16, 1e-3, 3000, lambda t: [0.2, 0.0, 0.0,
                                                                         math.remainder(30.0 * t, 2 * math.pi), 30.0], 1),
    "standstill, turning on the spot back and forth": (16, 1e-4, 2000, lambda t: [0.0, 0.0, 0.0, 0.3 * math.sin(40 * t),
                                                                                12 * math.cos(40 * t)], 1),
}


@pytest.mark.parametrize("case", list(TYRE_CASES))
def test_delay_tyre_component_equals_python_engine(libs, case):
    """Long runs (2000-2500 communication steps, 2-3 s) of the C tyre and DelayTyreEngine side by side, the
    same input sequence (incl. steps where the host sets no input: the engine then extrapolates; the
    issue's failing case; backward rolling, which turns the memory round; a heading wrapped through
    +-pi; standstill turning): every output after every step is equal (bit for bit, see the module
    docstring)."""
    n, h, steps, u, every = TYRE_CASES[case]
    comp, eng = _tyre(libs, n, u(0.0)), _python_tyre(libs, n, u(0.0))
    np.testing.assert_array_equal(comp.outputs(), eng.outputs(np.array(u(0.0)), {}))
    cur = u(0.0)
    thinned = 0
    for k in range(steps):
        t = k * h
        if k % every == 0:
            cur = u(t)
            eng.set_inputs(np.array(cur), {})
            comp.set_inputs(cur)
        eng.advance(t + h)
        rc, msg = comp.do_step(t, h)
        assert rc == 0 and (msg == "" or "was thinned" in msg), msg
        thinned += bool(msg)
        np.testing.assert_array_equal(comp.outputs(), eng.outputs(np.array(cur), {}), err_msg=f"step {k}")
    assert np.all(np.isfinite(comp.outputs()))
    assert thinned == eng.mem.n_thinned   # the C reports each thinning as the Python engine counts it
    if "thinned" in case:
        assert thinned > 0


def _exact_Fy(t, X_of, psi_of, rolling_of, a=A, c=C, samples=40001):
    """c * integral of q dx over the exact contact line at time t: the leading edge's past ground path
    L(t') = C(t') + a e_x(t') of the times t' it was rolling (u > 0; a stop lays no tread, so the path
    jumps from the stop point to the restart point, as the contact line does), in the wheel frame at t,
    clipped at x = -a (x is monotone in t' for these motions)."""
    tp = np.linspace(-1.0, t, samples)
    tp = tp[rolling_of(tp) | (tp == t)]
    X, ps = X_of(tp), psi_of(tp)
    Lx, Ly = X + a * np.cos(ps), a * np.sin(ps)
    Cx, p = X_of(np.array([t]))[0], psi_of(np.array([t]))[0]
    x = (Lx - Cx) * math.cos(p) + Ly * math.sin(p)
    q = -(Lx - Cx) * math.sin(p) + Ly * math.cos(p)
    i = int(np.searchsorted(x, -a))
    f = (-a - x[i - 1]) / (x[i] - x[i - 1])
    xs = np.concatenate([[-a], x[i:]])
    qs = np.concatenate([[q[i - 1] + f * (q[i] - q[i - 1])], q[i:]])
    return c * float(np.sum(np.diff(xs) * (qs[:-1] + qs[1:]) * 0.5))


@pytest.mark.parametrize("n", [16, 128])
@pytest.mark.parametrize("h", [1e-5, 1e-4, 1e-3, 1e-2])
def test_delay_tyre_small_steps_never_fail_and_match_exact_geometry(libs, n, h):
    """Issue 10 sec. 6: the pythonfmu tyre failed with IndexError at h = 1e-4, vx = 0.641 m/s,
    yaw = 1e-3 sin(30 t) (the host's pose correction every step lays a stop and a restart point, so the
    window outgrows the arrays).  The C memory thins instead (to about the nominal spacing): no step
    fails, and Fy stays close to the exact geometry (_exact_Fy), incl. a standstill with a turn on the
    spot (0.01 rad) in the middle (its corner lies mid-contact at the end).  Tolerance: the memory's
    chord error (k ds)^2/12 (k = 30/0.641 1/m the wave number of the laid path, ds = 2a/n;
    contact_memory.py's estimate), doubled, relative to the scale 2 c a^2 (1e-3 + 0.01) of Fy (a
    constant angle psi gives 2 c a^2 tan psi).  Measured with the memory of helper v10's commit
    26bb135 (stop/resume corners kept): at most 3e-5 (n = 16) and 7.6e-5 (n = 128, h = 1e-2) of the
    scale; without the corner rule n = 128, h = 1e-5 was 3.2e-3 (the turn smeared over ds)."""
    amp, w, v = 1e-3, 30.0, 0.641
    t_stop, t_go = 0.15, 0.18    # standstill in between; yaw turns by 0.01 rad on the spot

    def vx(t):
        return 0.0 if t_stop <= t < t_go else v

    def X_of(t):
        t = np.asarray(t, dtype=float)
        return v * np.where(t < t_stop, t, np.where(t < t_go, t_stop, t - (t_go - t_stop)))

    def psi_of(t):
        t = np.asarray(t, dtype=float)
        turn = 0.01 * np.clip((t - t_stop) / (t_go - t_stop), 0.0, 1.0)
        return np.where(t > 0, amp * np.sin(w * t), 0.0) + turn

    def rolling_of(t):
        t = np.asarray(t, dtype=float)
        return (t < t_stop) | (t >= t_go)

    T = 0.25   # the stop/restart corner is then in the middle of the contact line
    steps = int(round(T / h))
    comp = _tyre(libs, n, [v, 0.0, 0.0, 0.0, 0.0])
    notes = 0
    for k in range(steps):
        t = k * h
        turning = 0.01 / (t_go - t_stop) if t_stop <= t < t_go else 0.0
        comp.set_inputs([vx(t), 0.0, 0.0, float(psi_of(t)), amp * w * math.cos(w * t) + turning])
        rc, msg = comp.do_step(t, h)
        assert rc == 0, msg
        notes += bool(msg)
        assert ("thinned" in msg) == bool(msg)
    t_end = steps * h
    comp.set_inputs([v, 0.0, 0.0, float(psi_of(t_end)), 0.0])
    Fy = comp.outputs()[0]
    exact = _exact_Fy(t_end, X_of, psi_of, rolling_of)
    tol = 2 * ((w / v) * (2 * A / n)) ** 2 / 12
    assert abs(Fy - exact) <= tol * 2 * C * A * A * (amp + 0.01), (Fy, exact, notes)


def test_delay_tyre_steady_cornering_closed_form(libs):
    """Towed straight along x at a constant yaw psi: the contact line is the straight past path,
    q(x) = (a - x) tan psi, so Fy = 2 c a^2 tan psi and Mz = -(2/3) c a^3 tan psi (exact for the
    polyline: straight lines have no chord error); 1e-12 relative (rounding of ~10^3 additions)."""
    psi = 0.02
    comp = _tyre(libs, 128, [1.0, 0.0, 0.0, psi, 0.0])
    for k in range(400):   # 0.4 m rolled: the initial (undeformed) history has left the contact line
        rc, msg = comp.do_step(k * 1e-3, 1e-3)
        assert rc == 0, msg
    Fy, Mz, _ = comp.outputs()
    assert Fy == pytest.approx(2 * C * A * A * math.tan(psi), rel=1e-12)
    assert Mz == pytest.approx(-2.0 / 3.0 * C * A ** 3 * math.tan(psi), rel=1e-12)


@pytest.mark.parametrize("inputs", [[0.641, 0.0, 0.0, 0.0, -1e300], [1e300, 0.0, 0.0, 0.0, 0.0],
                                    [0.0, 0.0, 1e300, 0.0, 0.0], [1e200, 1e200, 1e200, 1e200, 1e200]])
def test_delay_tyre_huge_inputs_answer_an_error_at_once(libs, inputs):
    """Issue 13 sec. 2: yaw_rate = -1e300 took 274 s in one pythonfmu doStep.  The number of commit
    sub-steps is known before stepping ((|v| + a|r|) h / ds): over the cap the step is refused at once
    with a message naming the cause (or, for an absurd pose jump, the memory refuses the commit), and the block is restored (the fmi2 layer's rule, done by the
    harness), so the instance goes on from the start of the step."""
    comp = _tyre(libs, 128, [0.641, 0.0, 0.0, 0.0, 0.0])
    before = comp.outputs()
    comp.set_inputs(inputs)
    t0 = time.perf_counter()
    rc, msg = comp.do_step(0.0, 1e-3, max_steps=100_000)
    assert time.perf_counter() - t0 < 1.0
    assert rc == 1 and ("sub-steps" in msg or "jumped too far" in msg), msg
    comp.set_inputs([0.641, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(comp.outputs(), before)
    assert comp.do_step(0.0, 1e-3)[0] == 0
    assert np.all(np.isfinite(comp.outputs()))


def test_delay_tyre_state_copy_resteps_bit_for_bit_and_bad_blocks_are_rejected(libs):
    """The block is the whole state: a copy taken mid-run and restored re-steps to identical outputs;
    sc_validate accepts the block and rejects one with an index outside the arrays (a crafted state)."""
    import ctypes

    u = TYRE_CASES["cornering with lateral motion"][3]
    comp = _tyre(libs, 64, u(0.0))
    for k in range(300):
        comp.set_inputs(u(k * 1e-3))
        comp.do_step(k * 1e-3, 1e-3)
    saved = comp.get_state()

    def run():
        out = []
        for k in range(300, 600):
            comp.set_inputs(u(k * 1e-3))
            assert comp.do_step(k * 1e-3, 1e-3)[0] == 0
            out.append(comp.outputs())
        return np.array(out)

    first = run()
    comp.set_state(saved)
    np.testing.assert_array_equal(run(), first)
    lib = comp.lib
    lib.sc_validate.restype = ctypes.c_int
    lib.sc_validate.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_char_p, ctypes.c_size_t]
    p = np.array([A, C, 64.0])
    pp = p.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    assert lib.sc_validate(comp.block, pp, comp.msg, len(comp.msg)) == 0, comp.msg.value
    # corrupt the memory's end index (cm_mem.h, the 6th 8-byte field of the header after the engine part)
    raw = bytearray(comp.get_state())
    ok = bytes(raw)
    off = raw.find(np.array([A, 2 * A / 64], dtype=float).tobytes())   # cm_mem starts with a, ds
    assert off > 0
    raw[off + 40: off + 48] = np.array([10 ** 9], dtype=np.int64).tobytes()
    comp.set_state(bytes(raw))
    assert lib.sc_validate(comp.block, pp, comp.msg, len(comp.msg)) == 1
    assert b"out of range" in comp.msg.value
    comp.set_state(ok)
    p[0] = 0.06
    assert lib.sc_validate(comp.block, pp, comp.msg, len(comp.msg)) == 1


# -- the towed wheel -------------------------------------------------------------------------------
def _towed(libs, P, v0, w0):
    comp = Component(libs["towed"], len(TOWED_PARAMS), 2, 7)
    rc, msg = comp.configure([P[k] for k in TOWED_PARAMS], [v0, w0])
    return comp, rc, msg


def _python_towed(libs, P, v0, w0):
    from shimmy_fmu.runtime.cfunctions import CFunction, load_library
    from shimmy_fmu.runtime.fmu_delay import DelayTowedEngine

    f = libs["f"]
    funcs = {f"{libs['model'].default_mode}_rhs": CFunction(load_library(str(libs["rhs"])), f.name(), [2, 1, 6], 2)}
    e = DelayTowedEngine(python_spec(libs["model"]), funcs)
    params = {k: v for k, v in P.items() if k not in ("psi_0", "Omega_0")}
    e.configure(params, {"psi": P["psi_0"], "Omega": P["Omega_0"]}, np.array([w0]), {"v": v0}, 0.0, None,
                1e-8, 1e-10)
    return e


DEFAULTS = dict(a=0.05, l=0.15, c=2e5, I_A=0.5, d=0.0, psi_0=0.01, Omega_0=0.0, n_points=128, dt_max=0.0)
TOWED_CASES = {
    # name: (parameter overrides, h, steps, v(t), y_A_dot(t))
    "default wheel, constant speed": ({}, 1e-3, 2000, lambda t: 1.0, lambda t: 0.0),
    "tread damping, varying speed, lateral king pin": ({"d": 5.0}, 1e-3, 2000, lambda t: 0.8 + 0.3 * math.sin(2 * t),
                                                       lambda t: 0.05 * math.sin(7 * t)),
    "slow, coarse memory, large angle": ({"psi_0": 0.2, "n_points": 32}, 3e-3, 1200, lambda t: 0.3, lambda t: 0.0),
    "explicit dt_max, long communication steps": ({"dt_max": 2e-4, "l": 0.1}, 1e-2, 200, lambda t: 1.5,
                                                  lambda t: 0.01 * math.cos(3 * t)),
}


@pytest.mark.parametrize("case", list(TOWED_CASES))
def test_delay_towed_component_equals_python_engine(libs, case):
    """Long runs (200-2000 communication steps, 2-3.6 s: many shimmy periods, growing or decaying) of the
    C towed wheel and DelayTowedEngine side by side: all seven outputs equal after every step (same
    RK4, same memory arithmetic, the same generated Omega')."""
    over, h, steps, v, w = TOWED_CASES[case]
    P = dict(DEFAULTS, **over)
    comp, rc, msg = _towed(libs, P, v(0.0), w(0.0))
    assert rc == 0, msg
    eng = _python_towed(libs, P, v(0.0), w(0.0))
    for k in range(steps):
        t = k * h
        eng.set_inputs(np.array([w(t)]), {"v": v(t)})
        comp.set_inputs([v(t), w(t)])
        eng.advance(t + h)
        rc, msg = comp.do_step(t, h)
        assert rc == 0 and msg == "", msg
        np.testing.assert_array_equal(comp.outputs(), eng.outputs(None, None), err_msg=f"step {k}")
    assert abs(comp.outputs()[2]) > 0   # it moved


@pytest.mark.parametrize("over", [{"c": 1e300}, {"I_A": 1e-300}, {"dt_max": 1e-300}])
def test_delay_towed_huge_parameters_answer_an_error_at_once(libs, over):
    """Issue 13 sec. 2: c = 1e300 did not return in 400 s.  The RK4 sub-step dt_max (the in-process
    rule min(2a/v, 2 pi/alpha)/100 with alpha^2 = 2ac(l^2 + a^2/3)/I_A) is known before stepping: a step
    needing more sub-steps than the cap is refused at once, naming dt_max."""
    comp, rc, msg = _towed(libs, dict(DEFAULTS, **over), 1.0, 0.0)
    assert rc == 0, msg
    t0 = time.perf_counter()
    rc, msg = comp.do_step(0.0, 1e-3, max_steps=100_000)
    assert time.perf_counter() - t0 < 1.0
    assert rc == 1 and "dt_max" in msg, msg


def test_delay_towed_divergence_is_an_error_not_nan(libs):
    """A sub-step far too long for the stiff tread (dt_max = 0.05 s against a natural period of
    2 pi/alpha = 0.06 s... at c = 2e7: 0.006 s) makes RK4 diverge: the step answers an error naming the
    cause (|psi| reaching pi/2 or a non-finite state), never NaN outputs with success."""
    comp, rc, msg = _towed(libs, dict(DEFAULTS, c=2e7, dt_max=0.05, psi_0=0.05), 1.0, 0.0)
    assert rc == 0, msg
    for k in range(2000):
        rc, msg = comp.do_step(k * 0.05, 0.05)
        if rc:
            break
        assert np.all(np.isfinite(comp.outputs()))
    assert rc == 1 and ("pi/2" in msg or "non-finite" in msg), msg


@pytest.mark.parametrize("over,what", [({"a": -1.0}, "'a'"), ({"n_points": 3.5}, "n_points"),
                                       ({"l": math.nan}, "'l'"), ({"I_A": 0.0}, "'I_A'")])
def test_delay_towed_bad_parameters_refused_at_configure(libs, over, what):
    """Bad values are refused by sc_configure with a message naming the parameter (the Python engine
    raises ParameterError for the same values)."""
    comp, rc, msg = _towed(libs, dict(DEFAULTS, **over), 1.0, 0.0)
    assert rc != 0 and what in msg, msg


# -- the rigid wheel -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rigid(tmp_path_factory):
    from native_harness import build_rigid

    spec, lib, flib = build_rigid(tmp_path_factory.mktemp("native_rigid"))
    params = [v["name"] for v in spec["variables"] if v["causality"] == "parameter"]
    start = {v["name"]: v["start"] for v in spec["variables"] if v["causality"] == "parameter"}
    return {"spec": spec, "lib": lib, "flib": flib, "params": params, "start": start}


def _rigid_pair(rigid, over, v0=2.0, u0=(0.0, 0.0), python=True, psi_shift=0.0):
    from native_harness import python_rigid_engine

    P = dict(rigid["start"], **over)
    comp = Component(rigid["lib"], len(rigid["params"]), 3, 10)
    rc, msg = comp.configure([P[k] for k in rigid["params"]], [v0, *u0])
    if not python:
        return comp, rc, msg, None
    eng = python_rigid_engine(rigid["spec"], rigid["flib"])
    prm = {k: P[k] for k in rigid["params"] if k not in ("psi_0", "Omega_0", "p_0", "rtol", "atol")}
    eng.configure(prm, {"psi": P["psi_0"] + psi_shift, "Omega": P["Omega_0"], "p": P["p_0"]}, np.array(u0),
                  {"v": v0}, 0.0, None, P["rtol"], P["atol"])
    return comp, rc, msg, eng


def _python_outputs(rigid, eng, u, pin):
    return np.array(list(eng.outputs(np.array(u), pin)) + [rigid["spec"]["mode_codes"][eng.mode]], dtype=float)


RIGID_CASES = {
    # name: (parameter overrides, towing speed v(t), (y_v, y_v_dot)(t))
    "rolls, then slides once, then rolls": ({"psi_0": 0.3, "mu_s": 0.15, "mu_d": 0.1, "d_p": 2.0},
                                            lambda t: 2.0, lambda t: (0.0, 0.0)),
    "stick-slip with reversals": ({"psi_0": 0.1, "Omega_0": 8.0, "mu_s": 0.6, "mu_d": 0.5, "d_psi": 0.05},
                                  lambda t: 2.0, lambda t: (0.0, 0.0)),
    "soft king pin, repeated slip reversals": ({"psi_0": 0.4, "mu_s": 0.3, "mu_d": 0.25, "s": 500.0},
                                               lambda t: 2.0, lambda t: (0.0, 0.0)),
    "starts sliding at initialisation": ({"psi_0": 0.5, "mu_s": 0.1, "mu_d": 0.05}, lambda t: 2.0,
                                         lambda t: (0.0, 0.0)),
    "varying speed (velocity jumps) and moving king pin": ({"psi_0": 0.2, "mu_s": 0.3, "mu_d": 0.2},
                                                           lambda t: 1.5 + 0.5 * math.sin(3 * t),
                                                           lambda t: (0.01 * math.sin(4 * t), 0.04 * math.cos(4 * t))),
}


@pytest.mark.parametrize("case", list(RIGID_CASES))
def test_rigid_component_agrees_with_python_engine(rigid, case):
    """3 s (3000 communication steps of 1 ms) of the C rigid wheel and RollingSlidingEngine side by
    side: the same events (names and modes, in the same order, times within 1e-9 s or the tolerance
    below) and outputs that agree to rounding.  On x86-64 with numpy 2's bundled OpenBLAS they are
    equal bit for bit (the C mirrors the summation orders numpy's kernels were measured to use,
    dopri_events.h), but those orders depend on the numpy build and the CPU's kernel, so equality is
    not asserted.  Instead the tolerance is measured, not guessed: the Python engine run against
    itself with psi_0 moved by one ulp gives this problem's own amplification of a rounding-level
    change (5e-14 ... 6e-7 of an output's range for these cases: the stick-slip switches amplify);
    the C must stay within 100 times that (several last-bit differences per step instead of one),
    or within 1e-12 where the run is that well conditioned."""
    over, v, u = RIGID_CASES[case]
    h, steps = 1e-3, 3000
    comp, rc, msg, eng = _rigid_pair(rigid, over, v(0.0), u(0.0))
    assert rc == 0, msg
    _, _, _, ref = _rigid_pair(rigid, over, v(0.0), u(0.0), psi_shift=math.ulp(over["psi_0"]))
    out_c, out_p, out_r, ev_c, ev_p, ev_r = [], [], [], [], [], []
    for k in range(steps):
        t = k * h
        pin = {"v": v(t)}
        for e in (eng, ref):
            e.set_inputs(np.array(u(t)), pin)
        comp.set_inputs([v(t), *u(t)])
        n0, r0 = eng.n_events, ref.n_events
        eng.advance(t + h)
        ref.advance(t + h)
        ev_r += ref.event_log[len(ref.event_log) - (ref.n_events - r0):] if ref.n_events > r0 else []
        rc, msg = comp.do_step(t, h)
        assert rc == 0, msg
        ev_c += [line for line in msg.split("\n") if line]
        ev_p += eng.event_log[len(eng.event_log) - (eng.n_events - n0):] if eng.n_events > n0 else []
        out_c.append(comp.outputs())
        out_p.append(_python_outputs(rigid, eng, u(t), pin))
        out_r.append(_python_outputs(rigid, ref, u(t), pin))
    assert len(ev_p) > 0 and len(ev_c) == len(ev_p) == len(ev_r)
    for line, (te, name, a, b), (tr, *_) in zip(ev_c, ev_p, ev_r):
        tc = float(line.split(":")[0][2:])   # logged with 12 significant digits
        assert f"event '{name}': mode {a} -> {b}" in line
        assert abs(tc - te) <= max(1e-9, 100 * abs(tr - te)), (line, te, tr)
    out_c, out_p, out_r = np.array(out_c), np.array(out_p), np.array(out_r)
    np.testing.assert_array_equal(out_c[:, -1], out_p[:, -1])   # the mode sequence
    scale = np.maximum(np.abs(out_p).max(axis=0), 1e-300)
    diff = np.abs(out_c - out_p).max(axis=0) / scale
    own = np.abs(out_r - out_p).max(axis=0) / scale
    assert np.all(diff <= np.maximum(100 * own, 1e-12)), (diff, own)


def test_rigid_rolling_only_run_is_equal_to_rounding(rigid):
    """A rolling run without events (10 s, speed changes every step: a velocity jump and a restart of
    the integrator at every communication point): outputs within 1e-12 of their range (a run without
    switches does not amplify rounding; bit for bit on x86-64 with numpy 2, see above)."""
    comp, rc, msg, eng = _rigid_pair(rigid, {"psi_0": 0.05}, 1.0)
    assert rc == 0, msg
    oc, op = [], []
    for k in range(2000):
        t = k * 5e-3
        v = 1.0 + 0.2 * math.sin(t)
        eng.set_inputs(np.zeros(2), {"v": v})
        comp.set_inputs([v, 0.0, 0.0])
        eng.advance(t + 5e-3)
        assert comp.do_step(t, 5e-3)[0] == 0
        oc.append(comp.outputs())
        op.append(_python_outputs(rigid, eng, (0.0, 0.0), {"v": v}))
    oc, op = np.array(oc), np.array(op)
    assert eng.n_events == 0
    scale = np.maximum(np.abs(op).max(axis=0), 1e-300)
    assert np.all(np.abs(oc - op).max(axis=0) / scale <= 1e-12)


@pytest.mark.parametrize("over,inputs", [({"psi_0": 0.3, "mu_s": 0.15, "mu_d": 0.1, "d_p": 1e12}, (1.0, 0.0, 0.0)),
                                         ({"d_p": 1e300, "psi_0": 0.1}, (1.0, 0.0, 0.0)),
                                         ({"psi_0": 0.1}, (1e300, 0.0, 0.0)),
                                         ({"d_psi": 1e300, "psi_0": 0.1}, (1.0, 0.0, 0.0))])
def test_rigid_huge_values_answer_an_error_within_a_second(rigid, over, inputs):
    """Issue 13 sec. 2: d_p = 1e300 did not return in 400 s.  Every case answers an error within a
    second -- at sc_configure (outputs that cannot be evaluated) or in the first steps (a step cap
    of 50000 integrator steps: a capped step costs ~0.15 s here, 200000 ~0.6-1.1 s on this loaded
    machine; step-size underflow; a non-finite derivative) -- with a message that names it, and nothing
    non-finite is ever returned with success."""
    comp, rc, msg, _ = _rigid_pair(rigid, over, inputs[0], inputs[1:], python=False)
    t0 = time.perf_counter()
    k = 0
    while rc == 0 and k < 200:
        rc, msg = comp.do_step(k * 1e-3, 1e-3, max_steps=50_000)
        if rc == 0:
            assert np.all(np.isfinite(comp.outputs()))
        k += 1
    assert time.perf_counter() - t0 < 1.0
    assert rc != 0 and any(w in msg for w in ("not finite", "integrator steps", "underflow", "non-finite")), msg


def test_rigid_state_copy_resteps_bit_for_bit(rigid):
    """The block is the whole state (integrator, mode, pending event, chatter history): restored
    mid-run (while sliding) it re-steps to identical outputs and events; sc_validate accepts it and
    rejects a block with an unknown mode number (a crafted state)."""
    comp, rc, msg, _ = _rigid_pair(rigid, RIGID_CASES["stick-slip with reversals"][0], python=False)
    assert rc == 0, msg
    for k in range(700):
        assert comp.do_step(k * 1e-3, 1e-3)[0] == 0
    saved = comp.get_state()

    def run():
        out = []
        for k in range(700, 1400):
            rc, msg = comp.do_step(k * 1e-3, 1e-3)
            assert rc == 0
            out.append(np.append(comp.outputs(), len(msg)))
        return np.array(out)

    first = run()
    comp.set_state(saved)
    np.testing.assert_array_equal(run(), first)
    import ctypes

    lib = comp.lib
    lib.sc_validate.restype = ctypes.c_int
    lib.sc_validate.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_char_p, ctypes.c_size_t]
    p = np.zeros(len(rigid["params"]))
    pp = p.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    assert lib.sc_validate(comp.block, pp, comp.msg, len(comp.msg)) == 0, comp.msg.value
    raw = bytearray(comp.get_state())
    raw[16:24] = np.array([7], dtype=np.int64).tobytes()   # rw_inst.mode (after t, t_stop): no such mode
    comp.set_state(bytes(raw))
    assert lib.sc_validate(comp.block, pp, comp.msg, len(comp.msg)) == 1
