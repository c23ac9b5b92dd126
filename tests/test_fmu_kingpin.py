r"""The vehicle-side lateral motion of the king pin as an input of the towed-wheel FMUs (issue 6 §2).

Truth from an exact symmetry, not from the code.  The towed-wheel declarations are invariant under
rotations of the ground plane: the tyre sees only the motion of the wheel relative to the ground.
A king pin moving at the constant velocity (v, w) (towing speed v along the vehicle's x axis,
lateral velocity w = ``y_A_dot``, ISO y left) moves at the speed V = √(v² + w²) along the direction
β = atan2(w, v), counter-clockwise from x.  In ground axes turned by +β it is the paper's wheel
towed at the speed V along the turned x axis, and an angle measured from the old x axis is the
turned-axis angle plus β (ψ = ψ' + β, the caster angle counting counter-clockwise seen from above,
as the declarations do).  Rotation-invariant quantities (ψ̇, q0, the moment about the king pin, the
tyre force in wheel axes) are equal in both descriptions.  So the FMU run with inputs (v, w) and the
initial angle ψ0 equals the in-process simulation of the same model at the parameter v = V with the
initial angle ψ0 − β, shifted back by β.  The FMU's lateral force on the vehicle (ground axes) is
the wheel-axis force F times cos ψ = cos(ψ' + β): that checks the output rotation with a transient.

Each test docstring says which integrator tolerance bounds the comparison and why.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from fmpy import read_model_description, simulate_fmu

from shimmy_fmu.equations import get_model
from shimmy_fmu.fmu_build import build_fmu

# a stable caster (l = 0.25 m > l_cr = 0.2 m) with contact damping, so that the damping force
# F_d = 2 a kappa (q0' + a Omega), which carries the kinematics into F_y, is not zero
CREEP_P = {"kappa": 50.0}
DELAY_P = {"L": 3.0, "V": 0.2}
V_IN, W_IN = 8.0, 6.0          # king-pin velocity (v, w): V = 10 m/s (creep-tyre's default), beta = atan2(3, 4)


# one worker runs this module (pytest-xdist --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("kingpin_fmus")

@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("kingpin")
    return {"creep": build_fmu("creep-tyre", CREEP_P, out_dir=out).fmu,
            "delay": build_fmu("delay-tyre", DELAY_P, out_dir=out).fmu}


def _creep_closed_form(vals, psi, Omega, q0, v, w):
    """q0' and Omega' of the towed creep tyre with the king pin at (v, w), from the kinematics.

    The wheel centre C = A − l e_x moves at (v, w) − l ψ̇ e_y, so its wheel-frame velocity is
    V_x = v cos ψ + w sin ψ, V_y = −v sin ψ + w cos ψ − l ψ̇.  Eq. (9) of the declaration is the
    no-slip condition of the leading edge, q0' = −V_y − a ψ̇ − (q0/σ) V_x (its v sin ψ + (l − a) ψ̇
    − (v/σ) q0 cos ψ at w = 0); the yaw equation (8) with the contact damping is
    I_A Ω' = −l (F_y(q0) + F_d) − (M_z(q0) + M_d), F_d = 2aκ(q0' + aΩ), M_d = 2κa³Ω/3, with the
    creep law F_y(q0), M_z(q0) of the declaration (a function of q0 alone, untouched by the motion).
    """
    from shimmy_fmu.equations.creep_tyre import creep_force_moment

    a, l, s, k, I_A = (vals[n] for n in ("a", "l", "sigma", "kappa", "I_A"))
    Vx = v * math.cos(psi) + w * math.sin(psi)
    Vy = -v * math.sin(psi) + w * math.cos(psi) - l * Omega
    q0_dot = -Vy - a * Omega - q0 / s * Vx
    cm = creep_force_moment(q0, a, s, vals["c"], vals["N"], vals["mu_d"])
    Fy, Mz = float(ca.DM(cm["F_y"])), float(ca.DM(cm["M_z"]))
    Om_dot = (-l * (Fy + 2 * a * k * (q0_dot + a * Omega)) - (Mz + 2 * k * a**3 / 3 * Omega)) / I_A
    return q0_dot, Om_dot


def test_creep_towed_equations_are_the_rotated_kinematics():
    """The generated right-hand side of the creep towed-wheel FMU equals the closed form derived
    from the wheel-centre kinematics (see ``_creep_towed`` and the helper above), at random states
    and king-pin velocities, and stays finite at standstill of the king pin (v = w = 0, outside the
    FMU's input domain v > 0, where the expression has no division by the speed).  Tolerance 1e-12
    relative: two evaluations of the same formula in different operation orders (rounding)."""
    from shimmy_fmu.fmu_build.ports import port_definition

    m = get_model("creep-tyre")
    vals = m.resolve(CREEP_P)
    pd = port_definition(m, "towed-wheel")
    md = pd.modes["creep"]
    f = ca.Function("f", [md["x"], pd.extra["u_sym"], m.p_sym], [md["rhs"]])
    rng = np.random.default_rng(6)
    pts = [(float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-5, 5)), float(rng.uniform(-0.01, 0.01)),
            float(rng.uniform(0.1, 20)), float(rng.uniform(-10, 10))) for _ in range(40)]
    pts += [(0.3, 2.0, 0.003, 0.0, 0.0), (-0.2, -1.0, 0.002, 0.0, 4.0)]   # standstill; purely lateral
    for psi, Om, q0, v, w in pts:
        p = m.p_vector(dict(vals, v=v))
        out = np.array(f([psi, Om, q0], [w], p)).ravel()
        q0_dot, Om_dot = _creep_closed_form(vals, psi, Om, q0, v, w)
        assert np.all(np.isfinite(out))
        assert out[0] == Om
        assert out[2] == pytest.approx(q0_dot, rel=1e-12, abs=1e-14)
        assert out[1] == pytest.approx(Om_dot, rel=1e-12, abs=1e-9)


def test_creep_towed_port_metadata(fmus):
    """The new input is declared (unit m/s, start 0, description naming the kinematic coupling) and
    the output dependencies are honest: F_y = F cos ψ with F = F_y(q0) + 2aκ(q0' + aΩ), and q0'
    contains v sin ψ − y_A_dot cos ψ (derivation in ``_creep_towed``), so F_y and M_kingpin depend
    directly on v and y_A_dot; ψ, ψ̇, q0 are states and M_z is 0: no input.  The FMU validates."""
    from fmpy.validation import validate_fmu

    md = read_model_description(str(fmus["creep"]))
    var = {v.name: v for v in md.modelVariables}
    u = var["y_A_dot"]
    assert u.causality == "input" and u.unit == "m/s" and float(u.start) == 0.0
    assert "kinematic" in u.description and "lateral velocity of the king pin" in u.description
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert deps["F_y"] == {"v", "y_A_dot"} and deps["M_kingpin"] == {"v", "y_A_dot"}
    for n in ("M_z", "psi", "psi_dot", "q0", "slide_length", "friction_use", "sliding"):
        assert deps[n] == set(), n
    assert validate_fmu(str(fmus["creep"])) == []


def test_creep_towed_without_lateral_motion_is_simulate_bit_for_bit(fmus):
    """y_A_dot = 0 gives exactly the in-process ``simulate`` (as the old FMU without the input did):
    with w = 0 the substitution is exact in floating point, fl(√(fl(v·v) + 0)) = v and
    atan2(0, v) = +0, so the generated C gets the declaration's operands, and the FMU runs the same
    Dormand-Prince code with the same tolerances (issue 6 §2, "vehicle side at rest")."""
    from shimmy_fmu.analysis.simulate import simulate

    T = 0.3
    init = {"psi": 0.05, "Omega": 1.0, "q0": 0.002}
    sim = simulate("creep-tyre", CREEP_P, init=init, t_end=T, options={"dt_out": 0.01})
    res = simulate_fmu(str(fmus["creep"]), stop_time=T, output_interval=0.01,
                       start_values={"psi_0": 0.05, "Omega_0": 1.0, "q0_0": 0.002, "y_A_dot": 0.0})
    assert np.array_equal(sim.t, res["time"])
    for a, b in (("psi", "psi"), ("Omega", "psi_dot"), ("q0", "q0")):
        assert np.array_equal(sim.states[a], res[b]), a
    assert np.array_equal(sim.outputs["M_kingpin"], res["M_kingpin"])


def test_creep_towed_lateral_king_pin_velocity_is_a_turned_towing(fmus):
    """Symmetry (module doc): the FMU with (v, w) = (8, 6) m/s and ψ0 = β + 0.05 equals the in-process
    simulation at V = 10 m/s with ψ0' = 0.05, ψ = ψ' + β, ψ̇, q0, M_kingpin equal, and the force on
    the vehicle F_y = F cos(ψ' + β) with F = F_y(q0) + 2aκ(q0' + aΩ) evaluated from the in-process
    states by Eq. (9) (a partially sliding transient, |q0| up to 0.35 q0_sl).

    Tolerance: the two runs integrate the same trajectory in two frames, with the same adaptive
    Dormand-Prince code; their right-hand sides differ by rounding, which changes the adaptive
    step sequence continuously, so they differ by their global errors, not by rounding.  The FMU
    runs at rtol = 1e-10 (atol 1e-12), the reference at rtol = 1e-13, so the difference is the FMU
    run's global error: measured 3e-9 (ψ − β) to 1e-8 (q0, M_kingpin, F_y) of each signal's largest
    magnitude, the size of the in-process run's own error at rtol = 1e-10 on this transient.  The
    bound, 1e-7 of the largest magnitude, leaves a factor 10; the symmetry with the other sign
    (ψ = ψ' − β) or with w ignored is off by more than ψ's whole excursion, asserted as a control."""
    from shimmy_fmu.analysis.simulate import simulate

    V, beta = math.hypot(V_IN, W_IN), math.atan2(W_IN, V_IN)
    T = 0.3
    init = {"psi": 0.05, "Omega": 1.0, "q0": 0.002}
    res = simulate_fmu(str(fmus["creep"]), stop_time=T, output_interval=0.01,
                       start_values={"psi_0": beta + 0.05, "Omega_0": 1.0, "q0_0": 0.002, "v": V_IN,
                                     "y_A_dot": W_IN, "rtol": 1e-10, "atol": 1e-12})
    ref = simulate("creep-tyre", dict(CREEP_P, v=V), init=init, t_end=T,
                   options={"dt_out": 0.01, "rtol": 1e-13, "atol": 1e-15})
    assert np.max(np.abs(ref.t - res["time"])) < 1e-12
    vals = get_model("creep-tyre").resolve(dict(CREEP_P, v=V))
    a, l, s, k = (vals[n] for n in ("a", "l", "sigma", "kappa"))
    ps, Om, q0 = (ref.states[n] for n in ("psi", "Omega", "q0"))
    q0_dot = V * np.sin(ps) + (l - a) * Om - V / s * q0 * np.cos(ps)
    F = ref.outputs["F_y"] + 2 * a * k * (q0_dot + a * Om)
    pairs = [(ps, res["psi"] - beta), (Om, res["psi_dot"]), (q0, res["q0"]),
             (ref.outputs["M_kingpin"], res["M_kingpin"]), (F * np.cos(ps + beta), res["F_y"])]
    for want, got in pairs:
        assert np.max(np.abs(got - want)) < 1e-7 * np.max(np.abs(want))
    # controls: the other sign (psi = psi' - beta, from psi0' = psi0 + beta) or w ignored do not pass
    other_sign = simulate("creep-tyre", dict(CREEP_P, v=V), init=dict(init, psi=0.05 + 2 * beta), t_end=T,
                          options={"dt_out": 0.01})
    ignored = simulate("creep-tyre", dict(CREEP_P, v=V_IN), init=dict(init, psi=beta + 0.05), t_end=T,
                       options={"dt_out": 0.01})
    for got in (other_sign.states["psi"] - beta, ignored.states["psi"]):
        assert np.max(np.abs(got - res["psi"])) > np.max(np.abs(ps))


def test_creep_towed_straight_running_along_the_king_pin_velocity(fmus):
    """Equilibrium of the turned towing: the wheel trails straight behind the king pin, ψ = β,
    Ω = 0, q0 = 0.  There V_x = V, V_y = 0 (the wheel centre moves along the wheel plane), so
    q0' = 0 by Eq. (9), the creep force and moment vanish and Ω' = 0: ψ, q0 stay, and the force on
    the vehicle F_y = F cos ψ is 0.  Tolerance: at ψ0 = β the argument ψ − β is 0 up to one
    rounding of atan2 (1e-16), a residual that decays on the stable caster (l > l_cr), so 1e-12."""
    beta = math.atan2(W_IN, V_IN)
    res = simulate_fmu(str(fmus["creep"]), stop_time=0.3, output_interval=0.01,
                       start_values={"psi_0": beta, "v": V_IN, "y_A_dot": W_IN})
    assert np.max(np.abs(res["psi"] - beta)) < 1e-12
    assert np.max(np.abs(res["psi_dot"])) < 1e-12 and np.max(np.abs(res["q0"])) < 1e-12
    assert np.max(np.abs(res["F_y"])) < 1e-12 * 1e3 and np.max(np.abs(res["M_kingpin"])) < 1e-9
    # and the straight running of the w = 0 wheel (psi = 0) is not an equilibrium here
    moving = simulate_fmu(str(fmus["creep"]), stop_time=0.01, output_interval=0.01,
                          start_values={"psi_0": 0.0, "v": V_IN, "y_A_dot": W_IN})
    assert abs(moving["q0"][-1]) > 1e-4 and abs(moving["F_y"][-1]) > 10.0


def _delay_turned(fmu, params):
    """Run the delay-tyre towed FMU with (v, w) = (0.8, 0.6) V and the in-process ``dde_simulate`` at
    V, matched as derived in the test docstring; returns (beta, in-process result, FMU result)."""
    from shimmy_fmu.analysis.dde.simulate import simulate

    V = get_model("delay-tyre").resolve(params)["v"]
    v, w = 0.8 * V, 0.6 * V
    beta = math.atan2(w, v)
    T = 0.2
    sim = simulate("delay-tyre", params, init={"psi": -beta, "Omega": 2.0}, t_end=T,
                   options={"history": "undeformed"})
    dt = sim.extra["dt"]
    h = 10 * dt
    res = simulate_fmu(str(fmu), stop_time=T, output_interval=h, step_size=h,
                       start_values={"psi_0": 0.0, "Omega_0": 2.0, "dt_max": dt * (1 + 1e-9), "v": v,
                                     "y_A_dot": w})
    j = np.searchsorted(sim.t, res["time"] - 1e-12)
    assert np.max(np.abs(sim.t[j] - res["time"])) < 1e-12
    return beta, {k: np.asarray(x)[j] for k, x in {**sim.states, **sim.outputs}.items()}, res


def test_delay_towed_lateral_king_pin_velocity_is_a_turned_towing(fmus):
    """Symmetry (module doc) for the delay tyre, whose towed FMU moves the king pin laterally at
    y_A_dot (TowedCaster: η_A' = w) and lays the contact line from the actual path.

    History.  The FMU assumes that before t = 0 the caster was towed along the vehicle's x axis at
    the constant angle ψ0 (the lateral motion starts at t = 0), i.e. the contact line is a straight
    path of direction 0 through the leading edge.  With ψ0 = 0 that is the undeformed tyre rolled
    along its own heading; in the axes turned by β it is the heading −β and a path of direction −β:
    the in-process history ``"undeformed"`` with ψ0' = −β.  (For ψ0 ≠ 0 the FMU's history is a path
    at −β to the turned towing direction, which the in-process histories do not express; Ω0 = 2 rad/s
    makes the transient non-trivial: ψ swings by 0.4 rad.)  So ψ = ψ' + β, ψ̇, M_contact and the
    tread force in wheel axes (F_tyre) are equal, and F_y = F_tyre cos(ψ' + β).

    Tolerance: both runs take the same fixed RK4 steps (dt_max = the in-process dt) on memories laid
    along the same path in turned coordinates, so they differ by rounding only (measured ~1e-15 rad
    and 1e-13 relative): 1e-10 relative to each signal's range."""
    beta, sim, res = _delay_turned(fmus["delay"], DELAY_P)
    pairs = [(sim["psi"] + beta, res["psi"]), (sim["Omega"], res["psi_dot"]), (sim["M_contact"], res["M_contact"]),
             (sim["F_y"], res["F_tyre"]), (sim["F_y"] * np.cos(sim["psi"] + beta), res["F_y"])]
    for want, got in pairs:
        scale = np.max(np.abs(want))
        assert scale > 0 and np.max(np.abs(got - want)) < 1e-10 * scale
    assert np.ptp(res["psi"]) > 0.1


def test_delay_towed_turned_towing_with_tread_damping(fmus, tmp_path):
    """As above with tread damping d > 0 (κ = 0.5): the damping torque −d [2al (v sin ψ − w cos ψ)
    + 2a(l² + a²/3) ψ̇] (the tip's lateral velocity relative to the rim, with the king pin at (v, w))
    is rotation invariant, so the symmetry holds with the same rounding-level tolerance.  (The engine
    once evaluated the damping with v alone and missed by 0.05 rad here.)"""
    params = dict(DELAY_P, kappa=0.5)
    fmu = build_fmu("delay-tyre", params, out_dir=tmp_path).fmu
    beta, sim, res = _delay_turned(fmu, params)
    want, got = sim["psi"] + beta, res["psi"]
    assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))
