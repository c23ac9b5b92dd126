r"""The ``tyre`` kind FMU of ``string-tyre`` (issue 20 §5): q1 by (9′) for planar motion, the leading
contact point's trace in the delay tyre's rolled-distance memory, c q over the whole string.

Where the expected numbers come from (none from the code under test):

* **closed form** (derived in :func:`test_steady_slip_closed_form`'s docstring): the steady string at
  constant slip;
* the **in-process towed simulation** :func:`shimmy_fmu.analysis.dde.string_simulate.simulate_string`
  (its own numpy right-hand side, time-sampled Hermite memory, Gauss quadrature, Newton on (14′)):
  the tyre driven with its wheel-centre kinematics must give its king-pin torque;
* the **delay-tyre tyre FMU** (σ = 0, its own port definition) for σ → 0;
* a **closed-form standstill turn**: at V = 0 (9′) is the separable q̇1 = r (q1²/σ − a);
* the **FMI 2.0 standard** (state functions, §2.1.8) and the other runtime (pythonfmu vs native C:
  the same operations on the same numbers, so bit for bit), and the fuzzer's oracle (tests/fmu_fuzz.py);
* the **hand-derived leading-edge equation** and the creep-tyre tyre kind's generated q̇0.

FMUs are built once per module (linux64 only); runs are short (at most 0.08 s of motion).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_common import Loop, status_of

A, SIGMA, C, L_CASTER, V = 0.1, 0.1, 1.0e5, 0.3, 5.0   # the declaration's defaults, l = 0.3 (STRING_P)
OUT = ("Fy", "Mz", "q_trailing", "q1")
#: one worker for the module (its fixtures build FMUs: under xdist each worker would build them)
pytestmark = pytest.mark.xdist_group("string_tyre_kind")


@pytest.fixture(scope="module")
def tyres(tmp_path_factory):
    from shimmy_fmu.fmu_build import build_fmu
    from shimmy_fmu.fmu_build.native_build import build_native_fmu

    out = tmp_path_factory.mktemp("string_tyre_kind")
    return {"pythonfmu": build_fmu("string-tyre", {"l": L_CASTER}, kind="tyre", out_dir=out / "py").fmu,
            "native": build_native_fmu("string-tyre", {"l": L_CASTER}, kind="tyre", out_dir=out / "native",
                                       win64=False).fmu}


def _drive(fmu, motion, h, start=None, names=OUT, integer=None):
    """Step a tyre FMU through ``motion`` (rows (y, yaw) at the communication points t_k = k h) with the
    secant velocities (so the pose the FMU extrapolates lands on the next row); returns the outputs
    after each step (rows 1..)."""
    L = Loop(fmu)
    for k, v in (integer or {}).items():
        L.s.setInteger([L.vr[k]], [int(v)])
    if start:
        L.set(**start)
    X, Y, th = motion[:, 0], motion[:, 1], motion[:, 2]
    L.init(y=Y[0], yaw=th[0])
    out = []
    for j in range(len(X) - 1):
        L.set(vx=(X[j + 1] - X[j]) / h, vy=(Y[j + 1] - Y[j]) / h, y=Y[j], yaw=th[j], yaw_rate=(th[j + 1] - th[j]) / h)
        L.step(h)
        L.set(y=Y[j + 1], yaw=th[j + 1])
        out.append(L.get(*names))
    L.close()
    return np.array(out)


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_steady_slip_closed_form(tyres, runtime):
    r"""A wheel translating at V = 5 m/s with slip angle α = 0.05 rad (vx = V cos α, vy = V sin α, yaw 0).

    Closed form (exact geometry, no small angle): the leading point's steady trace runs along the velocity,
    q1 from 0 = −V_y − (q1/σ) V_x is −σ tan α, and a point laid at (a, q1) is at (a − V_x t, q1 − V_y t)
    later: q(x) = −(σ + a − x) tan α, q2 = −(σ + 2a) tan α.  With the free parts,

        Fy = c[∫q dx + σ(q1 + q2)] = −2c(a + σ)² tan α,
        Mz = c[∫x q dx + σ(a + σ)(q1 − q2)] = 2ca(a²/3 + aσ + σ²) tan α

    (the stretched string's cornering stiffness 2c(a + σ)² and pneumatic trail
    a(a²/3 + aσ + σ²)/(a + σ)², a/3 at σ = 0: the brush value).  After 0.8 s (4 m rolled: 2a + 38σ) the
    transient of q1 has decayed by e^{−38} and the points laid during it have left the contact; the
    straight trace is held exactly by the polyline memory and RK4's fixed point of the linear q1 equation
    is exact, so only round-off remains: 1e-11 relative (measured 4e-15).  The FMU passes fmpy's
    modelDescription validation."""
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(tyres[runtime])) == []
    al = 0.05
    t = np.arange(81) * 1e-2
    motion = np.stack([V * math.cos(al) * t, V * math.sin(al) * t, 0 * t], axis=1)
    Fy, Mz, q2, q1 = _drive(tyres[runtime], motion, 1e-2, integer={"n_points": 16})[-1]
    ta = math.tan(al)
    assert q1 == pytest.approx(-SIGMA * ta, rel=1e-11)
    assert q2 == pytest.approx(-(SIGMA + 2 * A) * ta, rel=1e-11)
    assert Fy == pytest.approx(-2 * C * (A + SIGMA) ** 2 * ta, rel=1e-11)
    assert Mz == pytest.approx(2 * C * A * (A * A / 3 + A * SIGMA + SIGMA ** 2) * ta, rel=1e-11)


@pytest.fixture(scope="module")
def towed():
    """The towed string-tyre wheel in process: straight history, ψ0 = 0, Ω0 = 1 rad/s (so the tyre FMU's
    history, straight along its heading and undeformed, is the same), RK4 step 2e-4 s, 0.08 s (2 delays)."""
    from shimmy_fmu.analysis.dde.string_simulate import simulate_string

    return simulate_string(params={"l": L_CASTER}, t_end=0.08, init={"Omega": 1.0})


def test_towed_motion_gives_the_towed_king_pin_torque(tyres, towed):
    r"""The key cross-check: the tyre driven with the wheel-centre kinematics of the towed simulation
    (king pin A = (v t, 0), C = A − l e_x(ψ), yaw ψ) gives, about the king pin, Mz − l Fy = the towed
    model's M_kingpin = M_memory − cσ(l − a − σ) q1 at every communication point.

    Both are discretisations of the same string, different ones: the tyre holds the laid trace as a
    polyline by rolled distance (n_points = 128) and sees the pose interpolated linearly between the
    communication points (secant velocities, h = the simulation's step 2e-4 s).  Each moves a laid tip
    sideways by at most Δ²/8 · max|y_L''| over a chord of length Δ: the linear pose over h in time
    (ÿ_L, the leading point's lateral acceleration, from the simulation's second differences) and the
    polyline over Δs = 2a/128 along the path (curvature ÿ_L/v²), so by (h² + (Δs/v)²)/8 · max|ÿ_L|
    together; a tip displacement δ moves the torque about the king pin by at most
    c δ [∫(l − x) dx + σ(l + a + σ)] <= c δ [2a(l + a) + σ(l + a + σ)] (contact part and rear free part).
    The tolerance is this bound (measured 4.1e-4 N m of 62 N m, bound 1.1e-3; the simulation's own RK4
    and Newton errors are ~1e-9 relative, tests/test_string_tyre_fmu.py).  q1 sees only the pose
    interpolation: second order in h (checked: the ratio of the errors at 2h and h is 4 ± 0.5; measured
    4.0)."""
    sim = towed
    t, psi = sim.t, sim.psi
    X, Y = V * t - L_CASTER * np.cos(psi), -L_CASTER * np.sin(psi)
    motion = np.stack([X, Y, psi], axis=1)
    h = t[1] - t[0]
    Mk = sim.M_memory - C * SIGMA * (L_CASTER - A - SIGMA) * sim.q1
    out = _drive(tyres["native"], motion, h)
    err_M = np.max(np.abs(out[:, 1] - L_CASTER * out[:, 0] - Mk[1:]))
    yL = -(L_CASTER - A) * np.sin(psi) + sim.q1 * np.cos(psi)
    ydd = np.max(np.abs(np.diff(yL, 2))) / h ** 2
    bound = C * (2 * A * (L_CASTER + A) + SIGMA * (L_CASTER + A + SIGMA)) * (h * h + (2 * A / 128 / V) ** 2) / 8 * ydd
    print(f"towed cross-check: max |Mz - l Fy - M_kingpin| = {err_M:.3g} N m of {np.max(np.abs(Mk)):.3g}; "
          f"bound {bound:.3g}")
    assert np.max(np.abs(Mk)) > 30 and err_M < bound
    e1 = np.max(np.abs(out[:, 3] - sim.q1[1:]))
    out2 = _drive(tyres["native"], motion[::2], 2 * h)
    e2 = np.max(np.abs(out2[:, 3] - sim.q1[2::2]))
    print(f"q1 error at h, 2h: {e1:.3g}, {e2:.3g} m (ratio {e2 / e1:.3g})")
    assert 3.5 < e2 / e1 < 4.5


def _wobble(h, n, y0=2e-3, th0=0.01, w=60.0):
    """A carrier rolling at V with a lateral and a yaw oscillation (not a towed motion)."""
    t = np.arange(n + 1) * h
    return np.stack([V * t, y0 * np.sin(w * t), th0 * np.sin(w * t + 1.0)], axis=1)


@pytest.fixture(scope="module")
def delay_tyre(tmp_path_factory):
    from shimmy_fmu.fmu_build.native_build import build_native_fmu

    return build_native_fmu("delay-tyre", {"a": A, "c": C}, kind="tyre", win64=False,
                            out_dir=tmp_path_factory.mktemp("delay_tyre_kind")).fmu


def test_sigma_to_zero_is_the_delay_tyre(tyres, delay_tyre):
    r"""σ → 0 (the declaration's σ → 0 limit is delay-tyre): for the same wobbling motion (1e-3 s steps,
    0.06 s, 1.5 contact lengths rolled twice) Fy, Mz and q_trailing of the string tyre approach those of
    the delay-tyre tyre FMU, to first order in σ: the free parts add σ(q1 + q2) ~ σ q and the leading
    edge lags by the relaxation length σ.  The differences, relative to the delay tyre's amplitude, are
    below 10 σ/a at σ = 1e-3 and 1e-4 m and fall by 10 ± 3 between them (first order).  Measured:
    Fy 1.9e-2, 1.9e-3; Mz 2.5e-2, 2.5e-3; q_trailing 8.3e-3, 8.3e-4 (ratios 10.0)."""
    m = _wobble(1e-3, 60)
    ref = _drive(delay_tyre, m, 1e-3, names=("Fy", "Mz", "q_trailing"))
    errs = []
    for s in (1e-3, 1e-4):
        out = _drive(tyres["native"], m, 1e-3, start={"sigma": s})
        e = np.max(np.abs(out[:, :3] - ref), axis=0) / np.max(np.abs(ref), axis=0)
        print(f"sigma = {s:g}: relative differences Fy, Mz, q_trailing = {e}")
        assert np.all(e < 10 * s / A)
        errs.append(e)
    ratio = errs[0] / errs[1]
    assert np.all((7 < ratio) & (ratio < 13)), ratio


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_standstill(tyres, runtime):
    r"""Start at rest (all inputs 0 for 5 steps: outputs exactly 0, no error), roll with slip, stop for
    10 steps (nothing rolls, q̇1 = 0: the first standstill step commits the stop point, a vertex on the
    live segment's straight chord, which changes only the last bits, 1e-12 relative; after it the outputs
    are bit for bit constant), turn on the spot at r = 2 rad/s for
    10 steps (q1 from the closed form of the separable dq1/dθ = (q1² − k²)/σ, k = √(aσ):
    q1 = k tanh(atanh(q1_0/k) − kΔθ/σ) for |q1| < k; one RK4 sub-step per communication step, Δθ = 0.02
    rad, on a solution whose angular scale is σ/k = 1 rad: global error ~ Δθ⁴·θ = 3e-8 relative, the
    tolerance; measured 1.3e-9), then roll on:
    the run ends in the closed-form steady slip of test_steady_slip_closed_form (1e-9 relative after the
    turn's memory has left the contact).  Nowhere NaN or an error."""
    fmu = tyres[runtime]
    L = Loop(fmu)
    L.s.setInteger([L.vr["n_points"]], [16])
    L.init()
    h = 1e-2
    for _ in range(5):
        L.step(h)
        assert L.get(*OUT) == [0.0, 0.0, 0.0, 0.0]
    al = 0.05
    y = 0.0
    vx, vy = V * math.cos(al), V * math.sin(al)
    L.set(vx=vx, vy=vy)
    for _ in range(20):
        L.set(y=y)
        L.step(h)
        y += vy * h
    L.set(y=y, vx=0.0, vy=0.0)
    moving = L.get(*OUT)
    L.step(h)
    held = L.get(*OUT)
    assert np.allclose(held, moving, rtol=1e-12, atol=0)
    for _ in range(9):
        L.step(h)
        assert L.get(*OUT) == held
    q10 = held[3]
    r = 2.0
    L.set(yaw_rate=r)
    yaw = 0.0
    for _ in range(10):
        L.step(h)
        yaw += r * h
        L.set(yaw=yaw)
    k = math.sqrt(A * SIGMA)
    q1 = L.get("q1")[0]
    assert q1 == pytest.approx(k * math.tanh(math.atanh(q10 / k) - k * yaw / SIGMA), rel=3e-8)
    assert q1 != q10
    # roll on along the new heading with the same slip angle
    L.set(yaw_rate=0.0, vx=V * math.cos(yaw + al), vy=V * math.sin(yaw + al))
    for _ in range(80):
        L.set(y=y)
        L.step(h)
        y += V * math.sin(yaw + al) * h
    L.set(y=y)
    Fy, Mz, q2, q1 = L.get(*OUT)
    ta = math.tan(al)
    assert Fy == pytest.approx(-2 * C * (A + SIGMA) ** 2 * ta, rel=1e-9)
    assert Mz == pytest.approx(2 * C * A * (A * A / 3 + A * SIGMA + SIGMA ** 2) * ta, rel=1e-9)
    assert all(st == 0 for st, _ in L.log if st > 1) and "rror" not in L.messages()
    L.close()


def _steps(L, m, h, j0, j1, out):
    for j in range(j0, j1):
        L.set(vx=(m[j + 1, 0] - m[j, 0]) / h, vy=(m[j + 1, 1] - m[j, 1]) / h, y=m[j, 1], yaw=m[j, 2],
              yaw_rate=(m[j + 1, 2] - m[j, 2]) / h)
        L.step(h)
        out.append(L.get(*OUT))


def test_state_round_trip_and_runtimes_agree(tyres):
    """FMI 2.0 §2.1.8: the state taken mid-run (after 20 of 40 steps of the wobble), restored in the same
    instance and deserialised (SHIMMYS1 payload) into a fresh one, continues exactly as the uninterrupted
    run, bit for bit, in both runtimes; a payload with a flipped byte is refused.  And the native C
    component does the Python engine's operations in its order: the two runtimes' outputs are equal bit
    for bit along the run (measured: identical)."""
    h = 1e-3
    m = _wobble(h, 40)
    runs = {}
    for rt, fmu in tyres.items():
        A_ = Loop(fmu, "a")
        A_.init(y=m[0, 1], yaw=m[0, 2])
        out = []
        _steps(A_, m, h, 0, 20, out)
        st = A_.s.getFMUstate()
        blob = A_.s.serializeFMUstate(st)
        assert bytes(blob[:8]) == b"SHIMMYS1"
        t_saved = A_.t
        first = []
        _steps(A_, m, h, 20, 40, first)
        A_.s.setFMUstate(st)
        A_.t = t_saved
        again = []
        _steps(A_, m, h, 20, 40, again)
        assert again == first
        B = Loop(fmu, "b")
        B.init()
        bad = bytearray(blob)
        bad[-1] ^= 1
        assert status_of(lambda: B.s.deSerializeFMUstate(bytes(bad))) == 3
        B.s.setFMUstate(B.s.deSerializeFMUstate(blob))
        B.t = t_saved
        fresh = []
        _steps(B, m, h, 20, 40, fresh)
        assert fresh == first
        assert np.all(np.isfinite(first)) and first[0] != first[-1]
        A_.s.freeFMUstate(st)
        A_.close()
        B.close()
        runs[rt] = np.array(out + first)
    d = np.max(np.abs(runs["native"] - runs["pythonfmu"]))
    print(f"native vs pythonfmu: max difference {d:.3g}")
    assert d == 0.0


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_bad_values_are_refused(tyres, runtime):
    """A non-finite input is refused with fmi2Error and a message (never NaN after fmi2OK); a step that
    would need more sub-steps than allowed (1000 m/s over 10 s) is refused naming the cause; σ = 0 (no
    relaxation length: the delay tyre's case, a division in (9′)) is refused at initialisation."""
    from fmu_common import refuse

    L = Loop(tyres[runtime])
    L.init()
    L.step(1e-3)
    L.set(vx=1000.0)
    assert refuse(L, lambda: L.step(10.0)) == 3
    assert "sub-step" in L.messages()
    st = status_of(lambda: L.set(vx=5.0, vy=float("nan")))
    if st == 0:   # accepted by fmi2SetReal: then the step must refuse it
        st = refuse(L, lambda: L.step(1e-3))
    assert st == 3 and "nan" in L.messages().lower()
    L.s.freeInstance()   # after fmi2Error only freeInstance is allowed
    L = Loop(tyres[runtime])   # sigma > 0 (the declaration's bound): refused at initialisation, named
    L.set(sigma=0.0)
    assert status_of(lambda: L.s.exitInitializationMode()) == 3 and "'sigma' = 0.0 is outside" in L.messages()
    L.s.freeInstance()


def test_fuzz_both_runtimes(tyres, tmp_path):
    """The cross-runtime fuzz of tests/test_fmu_fuzz.py (issue 18 §9: seeded random legal and illegal call
    sequences, get/set/serialize state, reset, steps after errors; the status oracle is written from the
    FMI 2.0.4 standard and the modelDescription, tests/fmu_fuzz.py) on this FMU, 8 seeds of 80 calls per
    runtime (one process each, in parallel; the shared tables' 4 + 4 cases per FMU and runtime would cost
    more): 0 crashes, hangs, wrong statuses, NaN after fmi2OK, lost states, and the same answer from both
    runtimes at every call."""
    import json

    from fmu_fuzz import run_pairs

    out = run_pairs({"string_tyre": tyres["pythonfmu"]}, {"string_tyre": tyres["native"]}, range(7000, 7008), 80,
                    tmp_path, timeout=600, keys=("string_tyre",))
    print(f"\nfuzz string tyre, both runtimes: {json.dumps(out['totals'])}")
    assert out["totals"]["calls"] > 0
    assert all(v == 0 for k, v in out["totals"].items() if k not in ("cases", "calls")), \
        json.dumps(out["details"], indent=1)[:6000]


def test_leading_edge_equation_reduces_to_the_creep_tyres():
    r"""The build's q̇1 (the declaration's (9′) under the creep tyre's substitution) is, at random planar
    inputs, the hand-derived −V_y − a r − (q1/σ)(V_x − q1 r) (ports._string_tyre's docstring: sticking
    points, q_x(a) = −q1/σ), and without the exact factor's q1² r/σ it is the creep-tyre tyre kind's q̇0
    (same a, σ): to round-off (1e-12 relative)."""
    import casadi as ca

    from shimmy_fmu.equations import get_model
    from shimmy_fmu.fmu_build.ports import port_definition

    def rhs(name, mode, values):
        m = get_model(name)
        pd = port_definition(m, "tyre")
        md = pd.modes[mode]
        f = ca.Function("f", [md["x"], pd.extra["u_sym"], m.p_sym], [md["rhs"]])
        vals = m.resolve(values)
        p = [vals[n] for n in m.parameters]
        return lambda q, u: float(f([q], u, p))

    fs = rhs("string-tyre", "sticking", {"a": 0.12, "sigma": 0.07})
    fc = rhs("creep-tyre", "creep", {"a": 0.12, "sigma": 0.07})
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(0, 0.01)
        vx, y, vy, yaw, r = rng.normal(0, [5, 1, 1, 0.5, 3])
        u = [vx, y, vy, yaw, r]
        Vx, Vy = math.cos(yaw) * vx + math.sin(yaw) * vy, -math.sin(yaw) * vx + math.cos(yaw) * vy
        want = -Vy - 0.12 * r - (q / 0.07) * (Vx - q * r)
        assert fs(q, u) == pytest.approx(want, rel=1e-12, abs=1e-14)
        assert fs(q, u) - q * q * r / 0.07 == pytest.approx(fc(q, u), rel=1e-12, abs=1e-14)
