r"""Vehicles for the tyre FMUs (issue 10 sec. 5): shimmy_fmu.harness.vehicles and examples/vehicles/.

Known answers, each independent of the code under test:

* **Free king pin / strut** (no tyre loads): the lateral king-pin (strut) motion is the damped
  oscillator m ÿ + d ẏ + k y = 0 (module docstring of shimmy_fmu.harness.vehicles), from y0 at rest:
  y(t) = y0 e^{−ζω0 t}(cos ω_d t + ζω0/ω_d sin ω_d t), ω0 = √(k/m), ζ = d/(2√(km)), ω_d = ω0√(1 − ζ²);
  the nose gear's torsion is the same with (I_z, c_ψ, k_ψ).
* **Caravan under a constant axle force** (car tyres off): the accelerations satisfy the
  Newton–Euler equations of car and caravan with the hitch force (before its elimination).
* **Nose gear through the shimmy band**: with a stiff strut and a free castering wheel the gear is
  the delay-tyre towed wheel at L = e/a = 3; while the take-off run is slow (V < 0.2098) the
  oscillation grows, once through the band it decays.  The sign of the envelope's growth rate in
  windows away from the crossing is compared with the sign of Re λ of the rightmost root of the
  paper's characteristic function D (tests/known_answers.py) at the window's mean speed.
* **C vehicle vs declaration**: the hand-written C FMU (RK4, 10 µs sub-steps) and the generic FMU of
  the declaration (CasADi, Dormand–Prince at rtol 1e-8) are two implementations of the same
  equations; coupled to the same creep-tyre FMU they agree to 1e-6 of the amplitude.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(ROOT / "examples" / "vehicles"))
from known_answers import tyre_root  # noqa: E402


def _damped(t, y0, m, d, k):
    w0 = math.sqrt(k / m)
    z = d / (2 * math.sqrt(k * m))
    wd = w0 * math.sqrt(1 - z * z)
    return y0 * np.exp(-z * w0 * t) * (np.cos(wd * t) + z * w0 / wd * np.sin(wd * t))


@pytest.fixture(scope="module")
def c_fmu(tmp_path_factory):
    import kingpin_c

    if kingpin_c.find_cc() is None:
        pytest.skip("no C compiler (install gcc): the C vehicle cannot be built")
    return kingpin_c.build_kingpin_c(tmp_path_factory.mktemp("cveh"))


def test_c_vehicle_validates_and_its_state_round_trips(c_fmu):
    """The C FMU: fmpy's validate_fmu finds nothing; get/setFMUstate and serialize/deserialize
    re-step bit for bit; the free king pin follows the closed form (RK4 at 10 µs: error
    ~(ω0 dt)⁴ ≈ 1e-12 relative, tolerance 1e-9); a bad parameter and illegal calls are fmi2Error
    with a message and change nothing."""
    from fmpy.fmi1 import FMICallException
    from fmpy.validation import validate_fmu

    from fmu_common import Loop

    assert validate_fmu(str(c_fmu)) == []
    L = Loop(c_fmu, name="c1")
    m, d, k, y0 = 2.0, 20.0, 2.0e4, 1e-3
    L.init(y_A_0=y0, m=m, d=d, k=k)
    h = 1e-3
    ys = []
    for i in range(200):
        if i == 100:
            st = L.s.getFMUstate()
            blob = L.s.serializeFMUstate(st)
            L.step(h)
            a = L.get("y_A", "vx")
            L.s.setFMUstate(st)
            L.t -= h
            L.step(h)
            assert L.get("y_A", "vx") == a
            st2 = L.s.deSerializeFMUstate(blob)
            L.s.setFMUstate(st2)
            L.t -= h
            L.step(h)
            assert L.get("y_A", "vx") == a
            L.s.freeFMUstate(st)
            L.s.freeFMUstate(st2)
        else:
            L.step(h)
        ys.append(L.get("y_A")[0])
    t = h * np.arange(1, 201)
    assert np.max(np.abs(np.array(ys) - _damped(t, y0, m, d, k))) < 1e-9 * y0
    with pytest.raises(FMICallException):
        L.s.setReal([L.vr["m"]], [3.0])          # a fixed parameter after initialisation
    with pytest.raises(FMICallException):
        L.s.doStep(currentCommunicationPoint=L.t, communicationStepSize=-1.0)
    with pytest.raises(FMICallException):
        L.s.deSerializeFMUstate(b"garbage" * 10)
    assert L.get("y_A")[0] == ys[-1]
    assert "fixed" in L.messages() and "must be a finite number" in L.messages()
    L.close()
    L = Loop(c_fmu, name="c2")
    L.set(m=-1.0)
    with pytest.raises(FMICallException):
        L.s.exitInitializationMode()
    assert "'m' = -1 is outside (0, inf)" in L.messages()
    L.s.freeInstance()


def test_c_vehicle_matches_the_declaration_in_cosimulation(c_fmu, tmp_path):
    """The harness on a non-Python FMU: the C vehicle and the declaration's generic FMU, each with
    the creep-tyre FMU, Gauss–Seidel at 0.1 ms over 0.05 s (module docstring)."""
    import kingpin_c

    from shimmy_fmu.harness import load_scenario, run_scenario

    scen = tmp_path / "kingpin_c.toml"
    import shutil
    shutil.copy(c_fmu, tmp_path / c_fmu.name)
    scen.write_text(kingpin_c.SCENARIO.format(t_end=0.05))
    rc = run_scenario(load_scenario(scen))
    assert rc.status == "ok", rc.message
    data = {"connections": [[f"car.{k}", f"tyre.{k}"] for k in ("vx", "y", "vy", "yaw", "yaw_rate")]
            + [["tyre.Fy", "car.Fy"], ["tyre.Mz", "car.Mz"]],
            "record": ["car.psi", "car.y_A"],
            "experiment": {"t_end": 0.05, "step": 1e-4, "algorithm": "gauss-seidel"},
            "fmus": {"car": {"model": "kingpin-vehicle", "kind": "generic",
                             "start": {"l": 0.21, "psi_0": 0.01, "v_0": 10.0, "I_A": 0.2}},
                     "tyre": {"model": "creep-tyre", "kind": "tyre", "params": {"a": 0.05, "sigma": 0.15}}}}
    rp = run_scenario(load_scenario(data))
    assert rp.status == "ok", rp.message
    amp = np.max(np.abs(rp["car.psi"]))
    assert np.max(np.abs(rc["car.psi"] - rp["car.psi"])) < 1e-6 * amp
    assert np.max(np.abs(rc["car.y_A"] - rp["car.y_A"])) < 1e-6 * np.max(np.abs(rp["car.y_A"]))


def _simulate(model, start, t_end, dt, out):
    from fmpy import simulate_fmu

    from shimmy_fmu.fmu_build import build_fmu

    r = build_fmu(model, kind="generic", out_dir=out)
    return simulate_fmu(str(r.fmu), start_values=start, stop_time=t_end, output_interval=dt, step_size=dt)


def test_nose_gear_free_strut_and_torsion_are_damped_oscillators(tmp_path):
    """No tyre loads: lateral and torsional motions are the closed-form damped oscillators
    (module docstring); the generic FMU integrates with rtol 1e-8: tolerance 1e-6 relative."""
    from shimmy_fmu.harness.vehicles import nose_gear_model

    p = dict(m_s=30.0, k_y=3.0e5, c_y=300.0, k_psi=800.0, c_psi=2.0, I_z=0.5)
    res = _simulate(nose_gear_model(**p), {"y_s_0": 1e-3, "psi_0": 0.01}, 0.5, 1e-3, tmp_path)
    t = res["time"]
    assert np.max(np.abs(res["y_s"] - _damped(t, 1e-3, p["m_s"], p["c_y"], p["k_y"]))) < 1e-6 * 1e-3
    assert np.max(np.abs(res["psi"] - _damped(t, 0.01, p["I_z"], p["c_psi"], p["k_psi"]))) < 1e-6 * 0.01
    assert np.allclose(res["v"], 0.3 + 0.25 * t, rtol=1e-12, atol=1e-12)


def test_car_caravan_satisfies_the_newton_euler_equations_with_the_hitch_force(tmp_path):
    """C_f = C_r = 0 and a constant axle force Fy = 1 kN with Mz = 50 N m: the FMU's accelerations
    (constant: velocities linear in t) must satisfy the four Newton–Euler equations of the module
    docstring *before* the hitch force was eliminated, with F_H = m_t ÿ_t − Fy taken from the
    caravan's lateral equation: caravan yaw J_t ψ̈_t = b F_H − (l_t − b) Fy + Mz, car lateral
    m_c ÿ_c = −F_H, car yaw J_c ψ̈_c = h F_H.  That checks the mass matrix and the elimination
    independently of how the FMU solves M q̈ = f (tolerance 1e-7 relative: rtol 1e-8)."""
    from shimmy_fmu.harness.vehicles import car_caravan_model

    P = dict(m_c=1500.0, J_c=2500.0, h=2.5, m_t=1200.0, J_t=2000.0, b=3.5, l_t=3.8)
    Fy, Mz, T = 1000.0, 50.0, 1.0
    res = _simulate(car_caravan_model(C_f=0.0, C_r=0.0, **P), {"Fy": Fy, "Mz": Mz}, T, 1e-2, tmp_path)
    acc_c, alp_c, alp_t = (float(res[k][-1]) / T for k in ("v_c", "r_c", "r_t"))
    acc_t = acc_c - P["h"] * alp_c - P["b"] * alp_t
    FH = P["m_t"] * acc_t - Fy
    scale = Fy
    assert abs(P["J_t"] * alp_t - (P["b"] * FH - (P["l_t"] - P["b"]) * Fy + Mz)) < 1e-7 * scale * P["l_t"]
    assert abs(P["m_c"] * acc_c + FH) < 1e-7 * scale
    assert abs(P["J_c"] * alp_c - P["h"] * FH) < 1e-7 * scale * P["h"]
    assert abs(FH) > 1e-2 * Fy    # the hitch does carry load (39 N here), far above the tolerance


def test_nose_gear_take_off_run_shimmies_in_the_band_only():
    """shimmy_fmu/harness/scenarios/nose_gear.toml (the demo's scenario): the envelope grows where Re λ > 0 and decays where Re λ < 0
    (module docstring), λ the rightmost root of D at the window's mean V, L = e/a = 3."""
    from shimmy_fmu.harness import load_scenario, run_scenario
    from shimmy_fmu.harness.verdict import growth_rate

    r = run_scenario(load_scenario(ROOT / "shimmy_fmu" / "harness" / "scenarios" / "nose_gear.toml"))
    assert r.status in ("ok", "warning"), r.message
    t, y, v = r.time, r["gear.psi"], r["gear.v"]
    a, e, c, I = 0.05, 0.15, 2.0e5, 0.5
    alpha = math.sqrt(2 * a * c * (e * e + a * a / 3) / I)
    for lo, hi in ((0.6, 1.2), (1.8, 2.4)):
        k = (t >= lo) & (t <= hi)
        g = growth_rate(t[k], y[k], skip=0.0, min_cycles=3)
        V = float(np.mean(v[k])) / (2 * a * alpha)
        lam = tyre_root(1.08j / V, V, e / a)   # the shimmy root, ω ≈ 1.08 α, i.e. 1.08/V per unit T
        assert g.status == "ok"
        assert np.sign(g.rate) == np.sign(lam.real) and abs(g.rate) > 3 * g.rate_error, (lo, hi, V, lam, g)


def test_c_variable_table_matches_the_c_source():
    """The modelDescription generator's table and the C source's NAMES[] list the same variables in
    the same order (value references), so the XML describes the binary."""
    import re

    import kingpin_c

    src = (ROOT / "examples" / "vehicles" / "kingpin_vehicle.c").read_text()
    names = re.search(r"NAMES\[NVR\] = \{(.*?)\};", src, re.S).group(1)
    assert re.findall(r'"([^"]+)"', names) == [v[0] for v in kingpin_c.VARIABLES]


@pytest.mark.parametrize("path", ["examples/vehicles/kingpin_vehicle.toml", "shimmy_fmu/harness/scenarios/nose_gear.toml",
                                  "examples/vehicles/car_caravan.toml", "examples/vehicles/kingpin_constant_speed.toml"])
def test_vehicle_scenarios_validate(path):
    """Every vehicle scenario (examples/vehicles/, and the demo's nose gear, package data) passes the
    harness's validation (no errors)."""
    from shimmy_fmu.harness import load_scenario, validate_scenario

    probs = validate_scenario(load_scenario(ROOT / path))
    assert not [p for p in probs if p.severity == "error"], probs


# -- (c) car-caravan: published parameters, a linear analysis, the co-simulated verdict ------------
_CARAVAN_TYRE = {"a": 0.1, "sigma": 0.5, "c": 111111.111111}


def test_creep_tyre_linear_coefficients_match_the_declaration():
    """k_F = 2c(2a + a²/σ + σ), k_M = 2ca³/(3σ) + 2ca(σ + a) (derived in vehicles.py, (c), from the
    creep-tyre docstring's F_y, M_z and the sliding-zone length d ≈ 2(σ + a) q0/q_m) against the
    declaration's own F_y(q0)/q0 and M_z(q0)/q0 at q0 = 1e-9 (second-order terms 1e-9/q_sl
    relative: tolerance 1e-6)."""
    import casadi as ca
    from shimmy_fmu.equations import get_model
    from shimmy_fmu.harness.vehicles import creep_tyre_linear

    m = get_model("creep-tyre")
    cr = m.modes["creep"]
    S = {n: p.symbol for n, p in m.parameters.items()}
    S.update({n: s_.symbol for n, s_ in m.states.items()})
    f = ca.Function("f", list(S.values()), [cr.aux["F_y"], cr.aux["M_z"]])
    vals = {n: p.default for n, p in m.parameters.items()}
    vals.update(a=0.1, sigma=0.5, c=111111.111111, N=18966.0, mu_d=0.9, psi=0.0, Omega=0.0, q0=1e-9)
    F, M = (float(x) / 1e-9 for x in f(*[vals[n] for n in S]))
    kF, kM = creep_tyre_linear(0.1, 0.5, 111111.111111)
    assert F == pytest.approx(kF, rel=1e-6) and M == pytest.approx(kM, rel=1e-6)
    assert kF * 0.5 == pytest.approx(8.0e4, rel=1e-9)     # the published trailer cornering stiffness


def test_car_caravan_linear_analysis_matches_the_declaration_jacobian():
    """Two formulations of the same linear system: car_caravan_linear (numpy, hand-written) against
    the Jacobian of the car-caravan declaration (CasADi) closed with the linear tyre — equal to
    rounding at three speeds; and the critical speed is where the snaking pair crosses (its real
    part changes sign there, the frequency ≈ 3 rad/s, 0.48 Hz)."""
    import casadi as ca
    from shimmy_fmu.harness.vehicles import (car_caravan_critical_speed, car_caravan_linear, car_caravan_model,
                                             car_caravan_snaking, creep_tyre_linear)

    m = car_caravan_model()
    md = m.modes["driving"]
    order = ["y_c", "v_c", "psi_c", "r_c", "psi_t", "r_t"]
    x = ca.vertcat(*[m.states[n].symbol for n in order])
    rhs = ca.vertcat(*[md.rhs[md.states.index(n)] for n in order])
    kF, kM = creep_tyre_linear(**_CARAVAN_TYRE)
    q0 = ca.SX.sym("q0")
    Fy, Mz = m.inputs["Fy"].symbol, m.inputs["Mz"].symbol
    U = m.parameters["U"].symbol
    for speed in (12.0, 20.6, 30.0):
        closed = ca.substitute(rhs, ca.vertcat(Fy, Mz), ca.vertcat(kF * q0, -kM * q0))
        vy_w = m.states["v_c"].symbol - m.parameters["h"].symbol * m.states["r_c"].symbol \
            - m.parameters["l_t"].symbol * m.states["r_t"].symbol
        q_dot = -(vy_w - U * m.states["psi_t"].symbol) - _CARAVAN_TYRE["a"] * m.states["r_t"].symbol \
            - U / _CARAVAN_TYRE["sigma"] * q0
        full = ca.vertcat(closed, q_dot)
        xs = ca.vertcat(x, q0)
        J = ca.Function("J", [xs] + [p.symbol for p in m.parameters.values()], [ca.jacobian(full, xs)])
        pv = {n: p.default for n, p in m.parameters.items()}
        pv["U"] = speed
        A = np.array(J(np.zeros(7), *pv.values()))
        assert np.allclose(A, car_caravan_linear(speed, _CARAVAN_TYRE), rtol=1e-12, atol=1e-9)
    u, w = car_caravan_critical_speed(5.0, 40.0, _CARAVAN_TYRE)
    assert car_caravan_snaking(u - 0.5, _CARAVAN_TYRE).real < 0 < car_caravan_snaking(u + 0.5, _CARAVAN_TYRE).real
    assert 2.5 < w < 3.5 and 15 < u < 30, (u, w)


def test_car_caravan_verdict_is_the_linear_critical_speed():
    """The co-simulated verdict (examples/vehicles/car_caravan.toml: the car–caravan FMU with the
    creep-tyre FMU on the trailer axle, Gauss–Seidel at 10 and 5 ms, car.U in 17:24) against the
    in-process linear analysis U_cr = 20.622 m/s: the analysis inside the stated interval, the
    onset within 0.5 % (measured −0.04 %, extrapolated +0.05 %), the interval at most 10x the
    actual error (measured 6.8x)."""
    from shimmy_fmu.harness.vehicles import car_caravan_critical_speed
    from shimmy_fmu.harness.verdict import shimmy_verdict

    u, _ = car_caravan_critical_speed(5.0, 40.0, _CARAVAN_TYRE)
    v = shimmy_verdict(ROOT / "examples" / "vehicles" / "car_caravan.toml", "car.U", 17.0, 24.0, steps=[1e-2, 5e-3])
    assert v.onset is not None, v.reason
    err = abs(v.onset - u)
    assert err <= v.uncertainty <= 10 * err, (v.onset, u, v.budget)
    assert err <= 5e-3 * u
    assert abs(v.step_convergence["extrapolated"] - u) <= 5e-3 * u


def test_kingpin_linear_analysis_and_verdict():
    """(a) at a constant 10 m/s (examples/vehicles/kingpin_constant_speed.toml).  The hand-written
    linear analysis (vehicles.kingpin_linear: the linearised creep tyre on the compliant king pin)
    reduces, with the pin held, to the paper's boundary l = a + σ = 0.2 m (Eq. 10, to 1e-12: a
    check of the linear tyre); with the compliant pin it gives l_cr = 0.471454 (the value issue 17
    quotes).  The co-simulated verdict (Gauss–Seidel, 0.2 and 0.1 ms) holds it in its interval
    (measured 0.471487 ± 4.3e-5), at most 10x the actual error, within 0.01 %."""
    from shimmy_fmu.harness.vehicles import kingpin_critical_length
    from shimmy_fmu.harness.verdict import shimmy_verdict

    tyre = {"a": 0.05, "sigma": 0.15, "c": 3.75e5}    # the creep-tyre defaults the scenario builds
    assert kingpin_critical_length(0.15, 0.3, tyre, I_A=0.2, rigid=True) == pytest.approx(0.2, abs=1e-12)
    l_cr = kingpin_critical_length(0.4, 0.55, tyre, I_A=0.2, m=2.0, k=2.0e4, d=20.0, v=10.0)
    assert l_cr == pytest.approx(0.471454, abs=1e-6)
    v = shimmy_verdict(ROOT / "examples" / "vehicles" / "kingpin_constant_speed.toml", "car.l", 0.4, 0.55,
                       steps=[2e-4, 1e-4])
    err = abs(v.onset - l_cr)
    assert err <= v.uncertainty <= 10 * err, (v.onset, l_cr, v.budget)
    assert err <= 1e-4 * l_cr
