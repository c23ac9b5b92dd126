r"""The FMU ports of each model and kind, expressed with the declaration's own symbols.

A *port definition* says which FMU inputs feed which model inputs/parameters, which Real
outputs an FMU has (as CasADi expressions of each mode's states, the model inputs ``u`` and the
parameters ``p`` — so they are compiled to C with the right-hand sides), which events switch
between modes, and which parameters the FMU exposes.  Nothing here restates an equation of a
model: the outputs are the declaration's own auxiliary expressions or simple functions of states
and parameters, and the towing-speed jump of ``rigid-wheel`` is *derived* from the model's
Lagrangian (:func:`shimmy_fmu.equations.rigid_wheel.lagrangian_parts`).

Kinds
-----
``towed-wheel`` (every model): the paper's complete system.  The vehicle side of the king pin is
the port: towing speed ``v`` and the vehicle-side lateral motion of the king pin in; lateral
force and yaw moment on the vehicle, ``psi`` and ``psi_dot`` out, plus diagnostics.

``tyre`` (``creep-tyre``, ``delay-tyre``, ``schlippe-dietrich``, ``string-tyre``): a planar force element
(SI, ISO axes x forward, y left, z up): wheel-carrier kinematics in, lateral force and aligning moment out.
(The string tyre's tyre kind keeps its memory by rolled distance, as the delay tyre's: the towed
kind's memory samples in time, which standstill would stall; see :func:`_string_tyre`.)

Towing-speed changes for ``rigid-wheel`` (derivation)
----------------------------------------------------
The declaration takes v constant.  FMI holds inputs constant over a communication step, so a
time-varying v arrives as steps Δv at communication points.  The kinetic energy is quadratic in
(v, q̇), T = ½ q̇ᵀM q̇ + v Bᵀq̇ + ½ c v² with B = ∂²T/∂q̇∂v, so the generalised momentum is
π = M q̇ + B v.  During a jump the positions q stay, the spring, damper and (finite) Coulomb
forces give no impulse, so:

* sliding: π is conserved, M Δq̇ + B Δv = 0, i.e. Δq̇ = −M⁻¹B Δv;
* rolling: the contact impulse has no component along the admissible velocities G (J_P G = 0),
  so Gᵀπ is conserved; with q̇ = G Ω + g₀ v (the solved constraint, linear in v and Ω),
  ΔΩ = −Gᵀ(M g₀ + B) Δv / (GᵀMG).

Both are exact and linear in Δv (M, B, G, g₀ depend on ψ only).  Summed over many small steps
they integrate the force term −Gᵀ(M g₀ + B) v̇ that the v̇ terms of Lagrange's equations add, so
as the communication step shrinks the FMU follows the varying-v equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import ParameterError
# contact-rule tolerances: one source with shimmy_fmu.analysis.simulate, in the numpy-only rules module
# the FMU bundles (fmu_build does not import the analysis layer; tests/test_fmu_suite.py checks them)
from shimmy_fmu.runtime.hybrid_rules import CONTACT_DEFAULTS

KINDS = ("towed-wheel", "tyre", "generic")


@dataclass
class PortOutput:
    name: str
    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    type: str = "Real"   # "Boolean": true where the port expression is > 0.5
    depends: list | None = None   # inputs it depends on, for outputs the runtime computes (memory)


#: the largest contact-memory resolution both runtimes hold (the native one's CM_MAX_N,
#: fmu_build/native/contact_memory_c.h): the declared max of n_points is what is accepted
N_POINTS_MAX = 65536


@dataclass
class PortInput:
    name: str
    unit: str
    description: str
    start: float
    target: tuple  # ("u", index) or ("p", parameter name)
    min: float | None = None
    max: float | None = None
    min_inclusive: bool = True
    max_inclusive: bool = True


@dataclass
class PortDefinition:
    """Everything the build needs beyond the declaration, for one (model, kind)."""

    kind: str
    description: str
    engine: str
    inputs: list[PortInput]
    outputs: list[PortOutput]
    parameters: list[str]                     # model parameters exposed as FMU parameters
    modes: dict[str, dict]                    # mode -> {"ports": SX, "dv": SX | None}
    events: dict[str, list[dict]]             # mode -> event rules (see OdeEngine)
    mode_codes: dict[str, int]
    speed_parameter: str | None = None
    init_states: list[str] = field(default_factory=list)
    documentation: str = ""
    default_experiment: dict = field(default_factory=lambda: {"startTime": 0.0, "stopTime": 10.0,
                                                              "stepSize": 1e-3, "tolerance": 1e-9})
    extra: dict[str, Any] = field(default_factory=dict)


def port_definition(model: Model, kind: str) -> PortDefinition:
    """The port definition of ``model`` as an FMU of ``kind``.

    Raises:
        ParameterError: if the model has no FMU of that kind.
    """
    if kind not in KINDS:
        raise ParameterError(f"FMU kind '{kind}' is not known; kinds: {', '.join(KINDS)}")
    fn = _ADAPTERS.get((model.name, kind))
    if fn is None and kind == "generic":
        return _generic(model)
    if fn is None:
        have = sorted(k for (m, k) in _ADAPTERS if m == model.name)
        raise ParameterError(f"model {model.name} has no FMU of kind '{kind}'"
                             + (f" (kinds for this model: {', '.join(have)})" if have else
                                " (no FMU port definition exists for this model yet)"))
    return fn(model)


def _sym(model: Model) -> dict:
    d = {n: p.symbol for n, p in model.parameters.items()}
    d.update({n: s.symbol for n, s in model.states.items()})
    d.update({n: u.symbol for n, u in model.inputs.items()})
    d.update({n: w.symbol for n, w in model.functionals.items()})
    return d


# ---------------------------------------------------------------------------------------------
# rigid-wheel, towed-wheel
# ---------------------------------------------------------------------------------------------
def _rigid_wheel_towed(model: Model) -> PortDefinition:
    from shimmy_fmu.equations.rigid_wheel import lagrangian_parts

    S = _sym(model)
    par = {k: S[k] for k in ("m_c", "m_w", "R", "l", "s", "d_p", "d_psi", "v", "y_v", "y_v_dot")}
    psi, Omega, p = S["psi"], S["Omega"], S["p"]
    roll, slide = model.modes["rolling"], model.modes["sliding"]
    mu_s, mu_d = S["mu_s"], S["mu_d"]

    # rolling: outputs from the declared auxiliary expressions
    pd_r = roll.aux["p_dot"]
    F_r = S["s"] * (p - S["y_v"]) + S["d_p"] * (pd_r - S["y_v_dot"])
    ports_r = ca.vertcat(F_r, S["d_psi"] * Omega, psi, Omega, p, pd_r, roll.aux["friction_use"], 0, 0)
    # sliding
    pd_s = S["p_dot"]
    F_s = S["s"] * (p - S["y_v"]) + S["d_p"] * (pd_s - S["y_v_dot"])
    ports_s = ca.vertcat(F_s, S["d_psi"] * Omega, psi, Omega, p, pd_s, mu_d / mu_s, slide.switching["slip_speed"], 1)

    # towing-speed jumps (module docstring): rolling keeps G^T pi, sliding keeps pi
    phi = ca.SX.sym("phi")
    dp_s, dphi_s = ca.SX.sym("dp"), ca.SX.sym("dphi")
    lp = lagrangian_parts(psi, p, phi, Omega, dp_s, dphi_s, par)
    dep = ca.vertcat(dp_s, dphi_s)
    Jd = ca.jacobian(lp["vP"], dep)
    rest = ca.substitute(lp["vP"], dep, ca.DM.zeros(2))
    dep_sol = -ca.solve(Jd, rest)
    qd = ca.substitute(lp["qd"], dep, dep_sol)
    G = ca.jacobian(qd, Omega)
    g0 = ca.jacobian(qd, par["v"])
    M = ca.substitute(lp["M"], dep, dep_sol)
    B = ca.jacobian(ca.gradient(lp["T"], lp["qd"]), par["v"])
    B_r = ca.substitute(B, dep, dep_sol)
    dOm = -ca.mtimes(G.T, ca.mtimes(M, g0) + B_r) / ca.mtimes(G.T, ca.mtimes(M, G))
    dv_r = ca.vertcat(0, dOm, 0)
    ls = lagrangian_parts(psi, p, phi, Omega, S["p_dot"], S["phi_dot"], par)
    Bs = ca.jacobian(ca.gradient(ls["T"], ls["qd"]), par["v"])
    dq = -ca.solve(ls["M"], Bs)
    dv_s = ca.vertcat(0, dq[0], 0, dq[1], dq[2])

    outputs = [
        PortOutput("F_y", "N", "lateral force of the wheel assembly on the vehicle at the spring attachment "
                   "(spring and damper, +y left)"),
        PortOutput("M_z", "N.m", "yaw moment of the wheel assembly on the vehicle (torsional king-pin damper, "
                   "+z up)"),
        PortOutput("psi", "rad", "caster angle"),
        PortOutput("psi_dot", "rad/s", "caster angular velocity"),
        PortOutput("p", "m", "lateral displacement of the king pin"),
        PortOutput("p_dot", "m/s", "lateral velocity of the king pin"),
        PortOutput("friction_use", "1", "contact force over mu_s N (rolling needs <= 1, condition 4; "
                   "mu_d/mu_s while sliding)", min=0.0),
        PortOutput("slip_speed", "m/s", "speed of the contact point over the ground (0 while rolling)", min=0.0),
        PortOutput("sliding", "1", "true while the wheel slides", type="Boolean"),
    ]
    inputs = [
        PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed)",
                  model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False),
        PortInput("y_v", "m", model.inputs["y_v"].description, model.inputs["y_v"].start, ("u", 0)),
        PortInput("y_v_dot", "m/s", model.inputs["y_v_dot"].description, model.inputs["y_v_dot"].start, ("u", 1)),
    ]
    # the contact rules are those of the in-process hybrid simulation (runtime/hybrid_rules.py);
    # they need the slip velocity and its Jacobian in sliding
    xs = model.x_sym("sliding")
    vp = ca.vertcat(slide.aux["v_Px"], slide.aux["v_Py"])
    contact_fns = {
        "sliding_vP": ca.Function("contact_vP", [xs, model.u_sym, model.p_sym], [ca.densify(vp)]),
        "sliding_JvP": ca.Function("contact_JvP", [xs, model.u_sym, model.p_sym],
                                   [ca.densify(ca.jacobian(vp, xs))]),
    }
    contact = dict(CONTACT_DEFAULTS)
    events: dict = {}
    doc = ("towed-wheel FMU of rigid-wheel: caster on an elastic king pin, rigid wheel rolling without slip "
           "or sliding with Coulomb friction (Stepan 1998, Sec. 3).")
    return PortDefinition(
        kind="towed-wheel", description=doc, engine="rolling-sliding", inputs=inputs, outputs=outputs,
        parameters=[n for n in model.parameters if n != "v"],
        modes={"rolling": {"ports": ports_r, "dv": dv_r}, "sliding": {"ports": ports_s, "dv": dv_s}},
        events=events, mode_codes={"rolling": 0, "sliding": 1},
        speed_parameter="v", init_states=["psi", "Omega", "p"],
        documentation=_RIGID_DOC,
        default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 1e-3, "tolerance": 1e-9},
        extra={"functions": contact_fns, "contact": contact})


_RIGID_DOC = """\
Model: rigid-wheel (Stepan 1998, Sec. 3): a caster of length l on a king pin A that moves forward
at the towing speed v and is held laterally by a spring s (damper d_p) to the attachment point y_v
on the vehicle; a rigid wheel that rolls without slip (Eq. 2) while static friction can hold it
(condition 4) and slides with Coulomb friction otherwise (Eq. 5).

Inputs (held constant over each communication step, FMI semantics):
  v        [m/s]  towing speed (> 0). A change of v at a communication point is applied as the
                  exact velocity jump of the impulsive problem (momentum along the admissible
                  velocities conserved); with small steps this integrates the v-dot terms of
                  Lagrange's equations.
  y_v      [m]    lateral position of the spring attachment on the vehicle (+y left)
  y_v_dot  [m/s]  its lateral velocity (give the derivative of y_v; the damper d_p uses it)
Outputs:
  F_y      [N]    lateral force on the vehicle = s (p - y_v) + d_p (p_dot - y_v_dot)
  M_z      [N.m]  yaw moment on the vehicle = d_psi psi_dot (the king pin is a pin joint)
  psi, psi_dot, p, p_dot, friction_use, slip_speed, mode (0 rolling, 1 sliding), sliding
"""


# ---------------------------------------------------------------------------------------------
# creep-tyre
# ---------------------------------------------------------------------------------------------
def _creep_towed(model: Model) -> PortDefinition:
    r"""The towed-wheel FMU of ``creep-tyre``, with the king pin's lateral velocity as an input.

    *Kinematics.*  The declaration tows the king pin A at (v, 0) in ground axes (ISO: x forward, y
    left); the wheel centre C = A − l e_x, e_x = (cos ψ, sin ψ), e_y = (−sin ψ, cos ψ), has the
    wheel-frame velocity (V_x, V_y) = (v cos ψ, −v sin ψ − l ψ̇).  The declaration's right-hand
    sides (Eqs. 8–9 and the contact damping) depend on v and ψ only through these: v and ψ appear
    only in q̇0 = v sin ψ + (l − a) Ω − (v/σ) q0 cos ψ, which F_d and the yaw equation use (the
    creep law depends on q0 alone); l also appears as the moment arm of the yaw equation.

    With the king pin at velocity (v, ẏ_A), C moves at (v, ẏ_A) − l ψ̇ e_y, so

        V_x = v cos ψ + ẏ_A sin ψ,   V_y = −v sin ψ + ẏ_A cos ψ − l ψ̇.

    Write (v, ẏ_A) = V (cos β, sin β), V = √(v² + ẏ_A²), β = atan2(ẏ_A, v) (the direction of the
    king pin's velocity, counter-clockwise from x).  Then V_x = V cos(ψ − β) and
    V_y = −V sin(ψ − β) − l ψ̇: the substitution v → V, ψ → ψ − β (Ω and l unchanged) turns the
    declaration's expressions into those of this motion exactly — the paper's wheel towed at the
    speed V, with its caster angle measured from the towing direction β.  Written out,

        q̇0 = v sin ψ − ẏ_A cos ψ + (l − a) Ω − (q0/σ)(v cos ψ + ẏ_A sin ψ)

    (tests/test_fmu_kingpin.py checks the generated expression against this).  No division by the
    speed: V cos(ψ − β) and V sin(ψ − β) are products, V ≥ v > 0 on the input domain (v > 0), so the
    square root and atan2 are smooth there, and their values stay finite even at V = 0
    (atan2(0, 0) = 0).  With ẏ_A = 0, fl(√(fl(v·v) + 0)) = v exactly (a correctly rounded square
    root of a correctly rounded square) and atan2(0, v) = +0, so every operation receives the operands
    of the unsubstituted declaration: the FMU is then the old one (no king-pin input) bit for bit.

    *Port outputs.*  The caster has no mass in the declaration (only its yaw inertia I_A about A), so
    its translational balance is 0 = (ground force on the tyre) + (king-pin force on the caster): the
    king pin passes the ground force F e_y, F = F_y + F_d (wheel axes), on to the vehicle.  Its
    component along the vehicle's y axis is F cos ψ; the vehicle axes are the ground axes (the port
    has no vehicle yaw) and ψ is measured from them, so the rotation is by ψ, not by ψ − β (the
    lateral velocity changes the tyre kinematics, not the axes the force is resolved in).  The pin is
    frictionless and the caster's yaw inertia is inside the FMU, so the moment about z on the vehicle
    is M_z = 0.  A lateral *acceleration* of A has no inertial effect: a caster of mass m with its
    centre of mass G = A − e e_x would add the moment of its inertial force about the accelerating A,
    −m ((G − A) × a_A)_z = m e (ÿ_A cos ψ − v̇ sin ψ), to the yaw equation, and −m a_G to the force on
    the vehicle; the declaration carries neither m nor e (a light caster; its mass belongs to the
    vehicle model), so the coupling is kinematic.
    """
    S = _sym(model)
    cr = model.modes["creep"]
    psi, Omega, q0, v = S["psi"], S["Omega"], S["q0"], S["v"]
    y_A_dot = ca.SX.sym("y_A_dot")
    # the king pin's velocity (v, y_A_dot) as speed and direction; v > 0 keeps both smooth
    speed = ca.sqrt(v * v + y_A_dot * y_A_dot)
    beta = ca.atan2(y_A_dot, v)

    def sub(e):
        return ca.substitute(ca.SX(e), ca.vertcat(v, psi), ca.vertcat(speed, psi - beta))

    rhs = ca.vertcat(*[sub(e) for e in cr.rhs])
    F_tot = sub(cr.aux["F_y"] + cr.aux["F_d"])
    sliding = ca.if_else(ca.fabs(q0) >= cr.aux["q0_sl"], 1, 0)
    # F_tot acts along the wheel's e_y; its vehicle-axis y component uses the caster angle psi itself
    ports = ca.vertcat(F_tot * ca.cos(psi), 0, psi, Omega, q0, sub(cr.aux["friction_use"]),
                       sub(cr.aux["slide_length"]), sub(cr.aux["M_kingpin"]), sliding)
    outputs = [
        PortOutput("F_y", "N", "lateral force of the wheel assembly on the vehicle at the king pin, vehicle "
                   "(= ground) axes, +y left: the tyre's ground force (creep + contact damping, along the wheel's "
                   "y axis) passed on by the caster, times cos(psi); the caster has no translational inertia in "
                   "the declaration (a light caster)"),
        PortOutput("M_z", "N.m", "yaw moment on the vehicle (+z up): 0, the king pin is a frictionless pivot and "
                   "the caster's yaw inertia is inside the FMU"),
        PortOutput("psi", "rad", "caster angle from the vehicle's x axis (straight running: atan2(y_A_dot, v))"),
        PortOutput("psi_dot", "rad/s", "caster angular velocity"),
        PortOutput("q0", "m", "lateral deformation of the tyre's leading edge"),
        PortOutput("friction_use", "1", "|F_y| / (mu_d N): 1 in full sliding", min=0.0),
        PortOutput("slide_length", "m", "length of the sliding zone at the rear of the contact (2a: full sliding)",
                   min=0.0),
        PortOutput("M_kingpin", "N.m", "moment of the ground forces about the king pin (Eq. 8)"),
        PortOutput("sliding", "1", "true in full sliding (|q0| >= q0_sl)", type="Boolean"),
    ]
    inputs = [
        PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed, vehicle x axis)",
                  model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False),
        PortInput("y_A_dot", "m/s", "lateral velocity of the king pin (vehicle side), ground axes (ISO y left): "
                  "turns the king pin's velocity to atan2(y_A_dot, v) and enters the tyre kinematics exactly; "
                  "kinematic only (the declaration has no caster mass, so a lateral acceleration has no "
                  "inertial effect)", 0.0, ("u", 0)),
    ]
    return PortDefinition(
        kind="towed-wheel", description="towed-wheel FMU of creep-tyre: caster on a rigid king pin, elastic tyre "
        "with the stationary creep force (Stepan 1998, Sec. 4)", engine="ode", inputs=inputs, outputs=outputs,
        parameters=[n for n in model.parameters if n != "v"],
        modes={"creep": {"ports": ports, "dv": None, "x": model.x_sym("creep"),
                         "states": list(model.state_names("creep")), "rhs": rhs}},
        events={}, mode_codes={"creep": 0}, speed_parameter="v", init_states=["psi", "Omega", "q0"],
        documentation=_CREEP_TOWED_DOC,
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3, "tolerance": 1e-9},
        extra={"u_sym": ca.vertcat(y_A_dot), "u_names": ["y_A_dot"], "u_default": [0.0]})


_CREEP_TOWED_DOC = """\
Model: creep-tyre (Stepan 1998, Sec. 4, Eqs. 6-10): rigid king pin A towed by the vehicle,
caster of length l and yaw inertia I_A about A, stretched-string tyre with leading-edge
deformation q0 and the stationary creep force/aligning moment with partial and full sliding.

Inputs (held constant over each communication step, FMI semantics; ground = vehicle axes, ISO):
  v        [m/s]  towing speed (> 0): the king pin's velocity along the vehicle's x axis
  y_A_dot  [m/s]  lateral velocity of the king pin (+y left).  The king pin moves at
                  V = sqrt(v^2 + y_A_dot^2) in the direction beta = atan2(y_A_dot, v); the
                  declaration's equations are evaluated at v -> V, psi -> psi - beta (exact: they
                  depend on the motion only through the wheel-frame velocity of the wheel centre
                  and psi_dot; no division by the speed).  Default 0: the paper's towed wheel.
Modelling choices (the declaration's): the king pin is rigid (s -> infinity, as in the paper),
and the caster carries a yaw inertia I_A about the king pin but no mass: a light caster whose
mass belongs to the vehicle model.  So the vehicle-side motion couples kinematically only: a
lateral acceleration of the king pin, or a change of v, has no inertial effect on the caster
(that would need the caster's mass and centre-of-mass offset, which the model does not declare).
The lateral position of the king pin is not an input: the tyre has no memory of the path beyond
q0, so nothing depends on it.
Outputs:
  F_y  [N]    lateral force on the vehicle at the king pin, vehicle axes: the tyre's ground force
              (creep + contact damping, wheel axes) passed on by the massless caster, times
              cos(psi)
  M_z  [N.m]  0: the king pin is a frictionless pivot (no moment passes to the vehicle)
  psi [rad] (from the vehicle x axis; straight running at psi = beta), psi_dot, q0,
  friction_use, slide_length, M_kingpin, sliding (full sliding).
"""


def _memory_towed_inputs(model: Model) -> list[PortInput]:
    """The towed-wheel FMU inputs of the models with a contact-line memory (delay-tyre, string-tyre): the
    towing speed and the king pin's lateral velocity, which moves the contact line kinematically."""
    return [
        PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed)",
                  model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False),
        PortInput("y_A_dot", "m/s", "lateral velocity of the king pin (vehicle side), ground axes: moves the "
                  "contact line kinematically (the declaration has no caster mass, so no inertial coupling)",
                  0.0, ("u", 0)),
    ]


#: the tyre kind's inputs, the same for every tyre FMU (one can replace another in a vehicle model)
TYRE_U_NAMES = ("vx", "y", "vy", "yaw", "yaw_rate")


def _tyre_inputs() -> list[PortInput]:
    """The tyre kind's FMU inputs (:data:`TYRE_U_NAMES`, model inputs u[0..4])."""
    return [
        PortInput("vx", "m/s", "forward velocity of the wheel centre, ground axes (ISO x forward)", 0.0, ("u", 0)),
        PortInput("y", "m", "lateral position of the wheel centre, ground axes (ISO y left)", 0.0, ("u", 1)),
        PortInput("vy", "m/s", "lateral velocity of the wheel centre, ground axes", 0.0, ("u", 2)),
        PortInput("yaw", "rad", "yaw angle of the wheel plane (heading, ISO z up)", 0.0, ("u", 3)),
        PortInput("yaw_rate", "rad/s", "yaw rate of the wheel plane", 0.0, ("u", 4)),
    ]


def _tyre_kinematics(model: Model):
    """The tyre kind's input symbols u = (vx, y, vy, yaw, yaw_rate), the wheel-frame velocity (V_x, V_y) of
    the wheel centre (the ground velocity rotated by −yaw) and the substitution ``sub(e)`` of a towed
    declaration's expression e: l → 0, v → |V|, ψ → atan2(−V_y, V_x), Ω → yaw_rate (derivation:
    :func:`_creep_tyre`).  Returns (u, V_x, V_y, sub)."""
    S = _sym(model)
    u = ca.vertcat(*[ca.SX.sym(n) for n in TYRE_U_NAMES])
    vx, y, vy, yaw, r = (u[i] for i in range(5))
    Vx = ca.cos(yaw) * vx + ca.sin(yaw) * vy
    Vy = -ca.sin(yaw) * vx + ca.cos(yaw) * vy
    speed = ca.sqrt(Vx * Vx + Vy * Vy)
    subs_from = ca.vertcat(S["l"], S["v"], S["psi"], S["Omega"])
    subs_to = ca.vertcat(0, speed, ca.atan2(-Vy, Vx), r)

    def sub(e):
        return ca.substitute(ca.SX(e), subs_from, subs_to)
    return u, Vx, Vy, sub


def _creep_tyre(model: Model) -> PortDefinition:
    """The planar tyre force element, derived from the towed declaration by substitution.

    In the towed model the wheel centre C moves with the king pin: its velocity in the wheel frame
    is (v cos ψ, −v sin ψ − l ψ̇), and the declaration's equations depend on the motion only through
    these two components and ψ̇.  For any planar wheel-carrier motion with wheel-frame velocity
    (V_x, V_y) of C and yaw rate r, the substitution l -> 0, v -> |V|, ψ -> atan2(−V_y, V_x),
    Ω -> r reproduces exactly those components (v cos ψ = V_x, −v sin ψ − l Ω = V_y), so the
    declaration's q̇0, F_y, F_d, M_z, M_d evaluated there are the tyre's.  No division by the
    speed occurs (v cos ψ and v sin ψ are V_x and −V_y), so standstill is regular.
    """
    S = _sym(model)
    cr = model.modes["creep"]
    u, Vx, Vy, sub = _tyre_kinematics(model)
    names = list(TYRE_U_NAMES)
    q0 = S["q0"]

    q0_dot = sub(cr.rhs[cr.states.index("q0")])
    F = sub(cr.aux["F_y"] + cr.aux["F_d"])
    Mz = -sub(cr.aux["M_z"] + cr.aux["M_d"])       # about +z (ISO) acting on the wheel
    slip = ca.atan2(Vy, ca.fmax(ca.fabs(Vx), 1e-12))
    sliding = ca.if_else(ca.fabs(q0) >= sub(cr.aux["q0_sl"]), 1, 0)
    ports = ca.vertcat(F, Mz, q0, sub(cr.aux["friction_use"]), sub(cr.aux["slide_length"]), slip, sliding)
    outputs = [
        PortOutput("Fy", "N", "lateral force of the ground on the wheel at the wheel centre, wheel axes (ISO: "
                   "y left), creep force plus contact damping"),
        PortOutput("Mz", "N.m", "aligning moment of the ground on the wheel about the vertical axis through the "
                   "wheel centre (ISO: +z up, counter-clockwise positive)"),
        PortOutput("q0", "m", "lateral deformation of the tyre's leading edge"),
        PortOutput("friction_use", "1", "|creep force| / (mu_d N): 1 in full sliding", min=0.0),
        PortOutput("slide_length", "m", "length of the sliding zone at the rear of the contact (2a: full sliding)",
                   min=0.0),
        PortOutput("slip_angle", "rad", "kinematic slip angle atan(V_y/|V_x|) of the wheel centre (diagnostic)"),
        PortOutput("sliding", "1", "true in full sliding", type="Boolean"),
    ]
    inputs = _tyre_inputs()
    x = ca.vertcat(q0)
    return PortDefinition(
        kind="tyre", description="tyre FMU of creep-tyre: planar stretched-string tyre with the stationary creep "
        "force and aligning moment (Stepan 1998, Sec. 4); wheel-carrier kinematics in, force and moment out",
        engine="ode", inputs=inputs, outputs=outputs,
        parameters=["a", "sigma", "c", "N", "mu_d", "kappa"],
        modes={"creep": {"ports": ports, "dv": None, "x": x, "states": ["q0"], "rhs": q0_dot}},
        events={}, mode_codes={"creep": 0}, speed_parameter=None, init_states=["q0"],
        documentation=_TYRE_DOC.format(model="creep-tyre", extra=_CREEP_TYRE_EXTRA),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3, "tolerance": 1e-9},
        extra={"u_sym": u, "u_names": names, "u_default": [0.0] * 5})


_TYRE_DOC = """\
Tyre FMU of {model}: a planar force element for vehicle models that own their caster/steering.
Conventions: SI units; ground axes ISO (x forward, y left, z up); wheel axes rotated by the yaw
angle.  Inputs (held constant over each communication step; give consistent positions and rates):
  vx, vy    [m/s]    velocity of the wheel centre in ground axes
  y         [m]      lateral position of the wheel centre in ground axes
  yaw       [rad]    heading of the wheel plane; yaw_rate [rad/s] its rate
Outputs (acting on the wheel, at the wheel centre, wheel axes):
  Fy [N] lateral force, Mz [N.m] aligning moment about +z; diagnostics.
{extra}"""

_CREEP_TYRE_EXTRA = """\
The tyre state is the leading-edge deformation q0 (Eq. 9 for a general planar motion, obtained
from the declaration by substitution: see fmu_build/ports.py).  Safe at standstill: no division
by the speed; with vx = vy = 0 the deformation is frozen.  The position y does not enter (the
stretched-string tyre has no memory of the path beyond q0): Fy and Mz do not depend on it.
"""


# ---------------------------------------------------------------------------------------------
# delay-tyre (exact contact-line memory in the runtime)
# ---------------------------------------------------------------------------------------------
def _memory_default_n() -> int:
    from shimmy_fmu.runtime.contact_memory import DEFAULT_N
    return int(DEFAULT_N)


def _delay_towed(model: Model) -> PortDefinition:
    n_def = _memory_default_n()
    outputs = [
        PortOutput("F_y", "N", "lateral force of the wheel assembly on the vehicle at the king pin, vehicle axes "
                   "(+y left): the tread-spring force c*int(q dx) transmitted by the caster (tread damping and the "
                   "caster's translational inertia are not included)", depends=[]),
        PortOutput("M_z", "N.m", "yaw moment on the vehicle (+z up): 0, the king pin is a free pivot", depends=[]),
        PortOutput("psi", "rad", "caster angle", depends=[]),
        PortOutput("psi_dot", "rad/s", "caster angular velocity", depends=[]),
        PortOutput("M_contact", "N.m", "contact torque about the king pin, Eq. (11), from the exact memory",
                   depends=[]),
        PortOutput("F_tyre", "N", "lateral tread force on the wheel, wheel axes (c times the integral of q)",
                   depends=[]),
        PortOutput("q_trailing", "m", "lateral deformation at the trailing edge (the leading edge has q = 0, "
                   "sigma = 0)", depends=[]),
    ]
    inputs = _memory_towed_inputs(model)
    return PortDefinition(
        kind="towed-wheel", description="towed-wheel FMU of delay-tyre: caster on a rigid king pin, tyre with the "
        "exact contact-line memory (Stepan 1998, Sec. 5)", engine="delay-towed", inputs=inputs, outputs=outputs,
        parameters=[n for n in model.parameters if n != "v"], modes={m: {"ports": None} for m in model.modes},
        events={}, mode_codes={model.default_mode: 0}, speed_parameter="v", init_states=["psi", "Omega"],
        documentation=_DELAY_TOWED_DOC.format(n=n_def),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3},
        extra={"solver": "rk4", "spec": {"n_default": n_def},
               "parameters": [
                   {"name": "n_points", "type": "Integer", "description": "contact-line memory resolution: points "
                    "per contact length 2a", "start": n_def, "min": 4, "max": N_POINTS_MAX},
                   {"name": "dt_max", "unit": "s", "description": "largest internal RK4 sub-step; 0: the in-process "
                    "simulation's rule min(2a/v, 2 pi/alpha)/100", "start": 0.0, "min": 0.0, "max": 1.0}]})


_DELAY_TOWED_DOC = """\
Model: delay-tyre (Stepan 1998, Sec. 5): rigid carcass (sigma = 0), the whole contact line sticks
to the ground; the deformed contact line is the leading edge's past path, held in the FMU by the
exact contact-line memory (resolution n_points, default {n}; bounded ring buffer; exact for any
speed history, standstill included).  Caster equation from the declaration's generated C,
classical RK4 with sub-steps of at most dt_max (the in-process simulation's method and step rule).
History before t = 0: towed straight along the vehicle's x axis at the constant angle psi_0
(q = (a - x) tan psi_0; a lateral king-pin velocity starts at t = 0).
Inputs (constant over each step; ground = vehicle axes, ISO):
  v        [m/s]  towing speed (> 0), the king pin's velocity along the vehicle's x axis
  y_A_dot  [m/s]  lateral velocity of the king pin (+y left): the king pin moves at (v, y_A_dot)
                  and the contact line is laid from the actual path.  Kinematic only: the
                  caster has a yaw inertia I_A but no mass in the declaration (a light caster;
                  its mass belongs to the vehicle model), so a lateral acceleration of the king
                  pin has no inertial effect.  The tread damping d (default 0) is evaluated at
                  the equivalent straight towing (speed sqrt(v^2 + y_A_dot^2) at the angle
                  psi - atan2(y_A_dot, v)), i.e. exactly.
Outputs: F_y on the vehicle (vehicle axes: the tread force in wheel axes times cos psi),
M_z = 0 (frictionless pivot), psi (from the vehicle x axis), psi_dot, M_contact, F_tyre,
q_trailing.
"""


def _delay_tyre(model: Model) -> PortDefinition:
    n_def = _memory_default_n()
    outputs = [
        PortOutput("Fy", "N", "lateral force of the tread on the wheel at the wheel centre, wheel axes (ISO y left)",
                   depends=["y", "yaw"]),
        PortOutput("Mz", "N.m", "aligning moment of the tread on the wheel about the vertical axis through the wheel "
                   "centre (ISO +z up)", depends=["y", "yaw"]),
        PortOutput("q_trailing", "m", "lateral deformation at the trailing edge", depends=["y", "yaw"]),
    ]
    inputs = _tyre_inputs()
    names = list(TYRE_U_NAMES)
    return PortDefinition(
        kind="tyre", description="tyre FMU of delay-tyre: planar tyre with the exact contact-line memory (Stepan "
        "1998, Sec. 5); wheel-carrier kinematics in, force and aligning moment out", engine="delay-tyre",
        inputs=inputs, outputs=outputs, parameters=["a", "c"], modes={m: {"ports": None} for m in model.modes},
        events={}, mode_codes={model.default_mode: 0}, speed_parameter=None, init_states=[],
        documentation=_TYRE_DOC.format(model="delay-tyre", extra=_DELAY_TYRE_EXTRA.format(n=n_def)),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3},
        extra={"solver": "none", "spec": {"n_default": n_def}, "u_sym": ca.vertcat(*[ca.SX.sym(n) for n in names]),
               "u_names": names, "u_default": [0.0] * 5,
               "parameters": [{"name": "n_points", "type": "Integer", "description": "contact-line memory resolution: "
                               "points per contact length 2a", "start": n_def, "min": 4, "max": N_POINTS_MAX}]})


_DELAY_TYRE_EXTRA = """\
The tread tips stick where the leading edge laid them; the FMU holds them (exact contact-line
memory, n_points = {n} per contact length by default, bounded memory).  Over a communication step
the pose moves with the given velocities and the memory is committed at sub-steps rolling at
most one point spacing; a pose given at the next step that differs from the extrapolation is
followed (the tips are sheared accordingly).  Fy and Mz depend directly on the current y and yaw
(the tips near the leading edge follow the rim).  History at start: rolled straight along its
heading (undeformed).  The tread damping d of the declaration is not part of this kind.
The forward position is integrated from vx inside the FMU (x itself is not an input).
"""


# ---------------------------------------------------------------------------------------------
# string-tyre (the leading-point-path memory in the runtime)
# ---------------------------------------------------------------------------------------------
#: Gauss-Legendre nodes of the string tyre FMU's contact quadrature (the in-process default, n = 32)
STRING_NODES = 32
#: default capacity of the string tyre FMU's path memory (points at the RK4 sub-step): the contact line
#: 2a/v at the reference's step T/200 is 200 points and a cut keeps twice that, so the speed may fall
#: by a factor of about 10 below the start value
STRING_HISTORY = 4096


def _string_towed(model: Model) -> PortDefinition:
    import numpy as np

    xg, wg = np.polynomial.legendre.leggauss(STRING_NODES)
    outputs = [
        PortOutput("F_y", "N", "lateral force of the wheel assembly on the vehicle at the king pin, vehicle axes "
                   "(+y left): the string's foundation force c*int(q dx) over the whole string (wheel axes) passed "
                   "on by the light caster, times cos(psi)", depends=[]),
        PortOutput("M_z", "N.m", "yaw moment on the vehicle (+z up): 0, the king pin is a free pivot", depends=[]),
        PortOutput("psi", "rad", "caster angle from the vehicle's x axis", depends=[]),
        PortOutput("psi_dot", "rad/s", "caster angular velocity", depends=[]),
        PortOutput("q1", "m", "lateral deflection of the string at the leading edge x = a", depends=[]),
        PortOutput("q_trailing", "m", "lateral deflection of the string at the trailing edge x = -a, from the "
                   "memory (15')", depends=[]),
        PortOutput("M_memory", "N.m", "torque of the contact part and the rear free part about the king pin, from "
                   "the exact leading-point-path memory (14')-(15')", depends=[]),
        PortOutput("M_kingpin", "N.m", "torque of the whole string about the king pin (M_memory + front free part)",
                   depends=[]),
        PortOutput("F_tyre", "N", "lateral force of the string on the wheel, wheel axes (c*int(q dx), whole string)",
                   depends=[]),
    ]
    inputs = _memory_towed_inputs(model)
    return PortDefinition(
        kind="towed-wheel", description="towed-wheel FMU of string-tyre: caster on a rigid king pin, stretched-string "
        "tyre with relaxation length sigma and the exact contact-line memory (Takacs, Orosz, Stepan 2009)",
        engine="string-towed", inputs=inputs, outputs=outputs,
        parameters=[n for n in model.parameters if n != "v"], modes={m: {"ports": None} for m in model.modes},
        events={}, mode_codes={model.default_mode: 0}, speed_parameter="v", init_states=["psi", "Omega", "q1"],
        documentation=_STRING_TOWED_DOC.format(n=STRING_NODES, cap=STRING_HISTORY),
        default_experiment={"startTime": 0.0, "stopTime": 1.0, "stepSize": 1e-3},
        extra={"solver": "rk4", "spec": {"gauss_x": [float(z) for z in xg], "gauss_w": [float(z) for z in wg],
                                          "history_default": STRING_HISTORY},
               "parameters": [
                   {"name": "history_points", "type": "Integer", "description": "capacity of the leading-point-path "
                    "memory (points at the RK4 sub-step): it must hold twice the contact's delay 2a/v",
                    "start": STRING_HISTORY, "min": 64, "max": 1_000_000},
                   {"name": "dt_max", "unit": "s", "description": "largest internal RK4 sub-step; 0: the in-process "
                    "simulation's rule min(2a/v/200, sigma/(2v)) at the initial speed", "start": 0.0, "min": 0.0,
                    "max": 1.0}]})


_STRING_TOWED_DOC = """\
Model: string-tyre (Takacs, Orosz, Stepan 2009): rigid king pin towed by the vehicle, caster of
length l and yaw inertia I_A, stretched-string tyre with relaxation length sigma on a foundation c,
contact [-a, a] sticking, the contact line the past path of the leading contact point (exact
geometry (14')-(15')).  The FMU holds that path (bounded: history_points points at the RK4
sub-step; older points are dropped) and integrates (psi, Omega, q1) and the king-pin position by
classical RK4 with sub-steps of at most dt_max, the torque at every stage by {n}-point
Gauss-Legendre quadrature on the contact: the algorithm of the in-process simulation
(shimmy_fmu.analysis.dde.string_simulate), which it reproduces.
History before t = 0: towed straight along x with psi = 0, q = 0 (the initial state psi_0,
Omega_0, q1_0 may have a kink against it).  Needs v > 0 (no standstill: the path is sampled in
time; a speed below about 1/10 of the initial one overfills the default memory of {cap} points,
answered by fmi2Error naming history_points).
Inputs (constant over each step; ground = vehicle axes, ISO):
  v        [m/s]  towing speed (> 0), the king pin's velocity along the vehicle's x axis
  y_A_dot  [m/s]  lateral velocity of the king pin (+y left): the king pin moves at (v, y_A_dot),
                  the leading edge's equation is evaluated at the equivalent straight towing (exact)
                  and the contact line is laid from the actual path.  Kinematic only.
Outputs: F_y (vehicle axes), M_z = 0, psi, psi_dot, q1, q_trailing, M_memory, M_kingpin, F_tyre.
"""


def _string_tyre(model: Model) -> PortDefinition:
    r"""The planar tyre force element of ``string-tyre``: the delay tyre's tyre kind with the string's
    relaxation (inputs, outputs and axes as :func:`_delay_tyre`, so one can replace the other).

    *Leading edge, general planar motion.*  Wheel centre C with ground velocity V, heading θ, yaw rate
    r; wheel-frame velocity (V_x, V_y) = (V·e_x, V·e_y).  A sticking contact point G has wheel
    coordinates (x, q) with G = C + x e_x + q e_y; differentiating at constant G (ė_x = r e_y,
    ė_y = −r e_x) gives ẋ = −V_x + q r and d/dt q = −V_y − x r along the point, so the deflection field
    obeys q_t = −V_y − x r + q_x (V_x − q r).  At the leading edge, where the string enters the contact
    without a kink (q_x(a) = −q1/σ, module docstring of the declaration),

        q̇1 = −V_y − a r − (q1/σ)(V_x − q1 r).                                                  (9′)

    This is the declaration's (9′) under the creep tyre's substitution (:func:`_creep_tyre`) l → 0,
    v → |V|, ψ → atan2(−V_y, V_x), Ω → r (then v sin ψ = −V_y, v cos ψ = V_x), and the rhs below *is*
    that substitution of the declaration's expression.  Without the exact factor (the q1 r term, which
    the creep tyre's Eq. 9 drops) it is the creep tyre's tyre-kind q̇0 = −V_y − a r − (q0/σ) V_x.  No
    division by the speed: at standstill (V = 0) q1 moves only by the yaw terms −a r + q1² r/σ.

    *Memory.*  The leading contact point L = C + a e_x + q1 e_y moves at
    L̇ = (V_x − q1 r)(e_x − (q1/σ) e_y): along the string's tangent, at the rolling rate V_x − q1 r.
    Its ground trace is the contact line (points stick where L laid them).  In the frame of the shifted
    centre C′ = C + q1 e_y (same heading) L is C′ + a e_x: the delay tyre's leading edge.  So the
    delay tyre's contact memory (:class:`~shimmy_fmu.runtime.contact_memory.ContactMemory`, sampled by
    rolled distance (L̇·e_x = V_x − q1 r), exact geometry) committed at the poses (C′, θ) holds the
    string tyre's trace, and a contact point at x has the deflection q(x) = q′(x) + q1, q′ the delay
    memory's deflection relative to C′ (x is the same in both frames; this is (14′)–(15′) with the king
    pin at the wheel centre).

    *Force and moment* (the towed model's torque with l = 0): the foundation pulls the rim with c q e_y
    per unit length over the whole string, the free parts q1 e^{−(x−a)/σ} (x > a) and q2 e^{(x+a)/σ}
    (x < −a) integrating in closed form (∫_0^∞ e^{−u/σ} du = σ, ∫_0^∞ (a + u) e^{−u/σ} du = σ(a + σ)):

        Fy = c [ ∫_{−a}^{a} q dx + σ (q1 + q2) ],   Mz = c [ ∫_{−a}^{a} x q dx + σ(a + σ)(q1 − q2) ],
        ∫_{−a}^{a} q dx = ∫ q′ dx + 2a q1,   ∫_{−a}^{a} x q dx = ∫ x q′ dx,   q2 = q′(−a) + q1.

    About a point A = C + l e_x ahead of the centre (a king pin) the moment is Mz − l Fy: the towed
    model's M_kingpin = −c ∫ (l − x) q dx.
    """
    S = _sym(model)
    md = model.modes["sticking"]
    u, _, _, sub = _tyre_kinematics(model)
    names = list(TYRE_U_NAMES)
    q1_dot = sub(md.rhs[list(md.states).index("q1")])
    n_def = _memory_default_n()
    outputs = [
        PortOutput("Fy", "N", "lateral force of the string on the wheel at the wheel centre, wheel axes (ISO y left): "
                   "c*int(q dx) over the whole string (contact and both free parts)", depends=["y", "yaw"]),
        PortOutput("Mz", "N.m", "aligning moment of the string on the wheel about the vertical axis through the wheel "
                   "centre (ISO +z up): c*int(x q dx) over the whole string", depends=["y", "yaw"]),
        PortOutput("q_trailing", "m", "lateral deflection of the string at the trailing edge x = -a (q2)",
                   depends=["y", "yaw"]),
        PortOutput("q1", "m", "lateral deflection of the string at the leading edge x = a (the tyre's state)",
                   depends=[]),
    ]
    inputs = _tyre_inputs()
    return PortDefinition(
        kind="tyre", description="tyre FMU of string-tyre: planar stretched-string tyre with relaxation length sigma "
        "and the exact contact-line memory (Takacs, Orosz, Stepan 2009); wheel-carrier kinematics in, force and "
        "aligning moment out", engine="string-tyre", inputs=inputs, outputs=outputs, parameters=["a", "sigma", "c"],
        modes={"sticking": {"ports": None, "dv": None, "x": ca.vertcat(S["q1"]), "states": ["q1"], "rhs": q1_dot}},
        events={}, mode_codes={"sticking": 0}, speed_parameter=None, init_states=[],
        documentation=_TYRE_DOC.format(model="string-tyre", extra=_STRING_TYRE_EXTRA.format(n=n_def)),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3},
        extra={"solver": "rk4", "spec": {"n_default": n_def}, "u_sym": u, "u_names": names,
               "u_default": [0.0] * 5,
               "parameters": [{"name": "n_points", "type": "Integer", "description": "contact-line memory resolution: "
                               "points per contact length 2a", "start": n_def, "min": 4, "max": N_POINTS_MAX}]})


_STRING_TYRE_EXTRA = """\
The tyre state is the leading-edge deflection q1 (Eq. 9' for a general planar motion, the
declaration's expression under the creep tyre's substitution; classical RK4 over sub-steps).  The
contact points stick where the leading contact point (leading edge + q1 along the wheel's y axis)
laid them; the FMU holds that trace in the delay tyre's exact contact-line memory (n_points = {n}
per contact length by default, sampled by rolled distance, bounded memory).  Over a communication
step the pose moves with the given velocities; sub-steps roll at most one point spacing and relax
q1 by at most half a relaxation length.  Fy and Mz are c*q integrated over the whole string: the
contact line plus the free parts q1*exp(-(x-a)/sigma) and q2*exp((x+a)/sigma) in closed form.
Safe at standstill: no division by the speed; with vx = vy = yaw_rate = 0 nothing changes.
History at start: rolled straight along its heading (undeformed, q1 = 0).  Rolling backwards is not
modelled (as the delay tyre's memory, and the leading-edge equation assumes forward rolling).
The forward position is integrated from vx inside the FMU (x itself is not an input).
"""


# ---------------------------------------------------------------------------------------------
# schlippe-dietrich (straight-tangent approximation of the string tyre: an ODE, no memory)
# ---------------------------------------------------------------------------------------------
def _sd_force(model: Model, M_tyre):
    """The tyre's lateral ground force on the wheel along its e_y, derived from the declaration's torque:
    M = −c ∫ (l − x) q dx about the king pin is linear in the caster length l with ∂M/∂l = −c ∫ q dx = −F
    (the foundation force on the rim is +c q e_y per unit length; the string's deflection q1, q2 and the
    parameters other than l do not depend on l), so F = −∂M/∂l — the declaration's own expression."""
    return -ca.jacobian(M_tyre, model.parameters["l"].symbol)


def _sd_towed(model: Model) -> PortDefinition:
    r"""The towed-wheel FMU of ``schlippe-dietrich``, with the king pin's lateral velocity as an input.

    The declaration's right-hand sides depend on v and ψ only through v sin ψ and v cos ψ in q̇1 and q̇2
    (the torque depends on q1, q2 and the parameters): the same structure as the creep tyre's q̇0, so
    the same exact substitution v → V = √(v² + ẏ_A²), ψ → ψ − β, β = atan2(ẏ_A, v), gives the wheel
    towed by a king pin moving at (v, ẏ_A) (see :func:`_creep_towed` for the derivation; with
    ẏ_A = 0 every operand is the unsubstituted declaration's, bit for bit).  The ground force
    F = −∂M/∂l (:func:`_sd_force`) is passed on by the massless caster to the vehicle, whose y axis
    sees F cos ψ; the frictionless pivot passes no moment (M_z = 0).
    """
    S = _sym(model)
    md = model.modes["sticking"]
    psi, Omega, v = S["psi"], S["Omega"], S["v"]
    y_A_dot = ca.SX.sym("y_A_dot")
    speed = ca.sqrt(v * v + y_A_dot * y_A_dot)
    beta = ca.atan2(y_A_dot, v)

    def sub(e):
        return ca.substitute(ca.SX(e), ca.vertcat(v, psi), ca.vertcat(speed, psi - beta))

    rhs = ca.vertcat(*[sub(e) for e in md.rhs])
    M = md.aux["M_tyre"]
    F = _sd_force(model, M)
    ports = ca.vertcat(F * ca.cos(psi), 0, psi, Omega, S["q1"], S["q2"], M, F)
    outputs = [
        PortOutput("F_y", "N", "lateral force of the wheel assembly on the vehicle at the king pin, vehicle "
                   "(= ground) axes, +y left: the string's foundation force c*int(q dx) over the whole string "
                   "(along the wheel's y axis) passed on by the light caster, times cos(psi)"),
        PortOutput("M_z", "N.m", "yaw moment on the vehicle (+z up): 0, the king pin is a frictionless pivot and "
                   "the caster's yaw inertia is inside the FMU"),
        PortOutput("psi", "rad", "caster angle from the vehicle's x axis"),
        PortOutput("psi_dot", "rad/s", "caster angular velocity"),
        PortOutput("q1", "m", "lateral deflection of the string at the leading edge x = a"),
        PortOutput("q2", "m", "lateral deflection of the string at the trailing edge x = -a"),
        PortOutput("M_kingpin", "N.m", "torque of the string's foundation force about the king pin"),
        PortOutput("F_tyre", "N", "lateral force of the string on the wheel, wheel axes (c*int(q dx))"),
    ]
    inputs = [
        PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed, vehicle x axis)",
                  model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False),
        PortInput("y_A_dot", "m/s", "lateral velocity of the king pin (vehicle side), ground axes (ISO y left): "
                  "turns the king pin's velocity to atan2(y_A_dot, v) and enters the tyre kinematics exactly; "
                  "kinematic only (the declaration has no caster mass)", 0.0, ("u", 0)),
    ]
    return PortDefinition(
        kind="towed-wheel", description="towed-wheel FMU of schlippe-dietrich: caster on a rigid king pin, "
        "stretched-string tyre in the straight-tangent approximation (leading and trailing deflections)",
        engine="ode", inputs=inputs, outputs=outputs, parameters=[n for n in model.parameters if n != "v"],
        modes={"sticking": {"ports": ports, "dv": None, "x": model.x_sym("sticking"),
                            "states": list(model.state_names("sticking")), "rhs": rhs}},
        events={}, mode_codes={"sticking": 0}, speed_parameter="v", init_states=["psi", "Omega", "q1", "q2"],
        documentation=_SD_TOWED_DOC,
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3, "tolerance": 1e-9},
        extra={"u_sym": ca.vertcat(y_A_dot), "u_names": ["y_A_dot"], "u_default": [0.0]})


_SD_TOWED_DOC = """\
Model: schlippe-dietrich: the straight-tangent (von Schlippe-Dietrich) approximation of the
stretched-string tyre (Pacejka, Tyre and Vehicle Dynamics, ch. 5): rigid king pin A towed by the
vehicle, caster of length l and yaw inertia I_A about A, string of relaxation length sigma on a
foundation c, contact [-a, a] sticking, the contact line straight between the leading and
trailing deflections q1, q2 (states).  No memory: an ODE, integrated by the compiled
Dormand-Prince 5(4) of the in-process simulation.

Inputs (held constant over each communication step, FMI semantics; ground = vehicle axes, ISO):
  v        [m/s]  towing speed (> 0): the king pin's velocity along the vehicle's x axis
  y_A_dot  [m/s]  lateral velocity of the king pin (+y left); the equations are evaluated at
                  v -> sqrt(v^2 + y_A_dot^2), psi -> psi - atan2(y_A_dot, v) (exact; no division
                  by the speed).  Kinematic only: the caster has no mass in the declaration.
Outputs:
  F_y  [N]    lateral force on the vehicle at the king pin, vehicle axes: F_tyre cos(psi)
  M_z  [N.m]  0: frictionless pivot
  psi [rad], psi_dot, q1, q2, M_kingpin (torque about the king pin), F_tyre (wheel axes).
"""


def _sd_tyre(model: Model) -> PortDefinition:
    """The planar tyre force element of ``schlippe-dietrich``, derived from the towed declaration by the
    substitution of :func:`_creep_tyre` (l → 0, v → |V|, ψ → atan2(−V_y, V_x), Ω → r): the right-hand
    sides depend on the motion only through the wheel-frame velocity of the wheel centre and ψ̇, and with
    l = 0 the king pin is the wheel centre, so the declaration's torque M_tyre is the aligning moment about
    the wheel centre (+z) and F = −∂M/∂l (:func:`_sd_force`) the lateral force (F does not contain l)."""
    S = _sym(model)
    md = model.modes["sticking"]
    u, Vx, Vy, sub = _tyre_kinematics(model)
    names = list(TYRE_U_NAMES)
    st = list(md.states)
    rhs = ca.vertcat(*[sub(md.rhs[st.index(n)]) for n in ("q1", "q2")])
    M = md.aux["M_tyre"]
    F = sub(_sd_force(model, M))
    slip = ca.atan2(Vy, ca.fmax(ca.fabs(Vx), 1e-12))
    ports = ca.vertcat(F, sub(M), S["q1"], S["q2"], slip)
    outputs = [
        PortOutput("Fy", "N", "lateral force of the string on the wheel at the wheel centre, wheel axes (ISO y left)"),
        PortOutput("Mz", "N.m", "aligning moment of the string on the wheel about the vertical axis through the "
                   "wheel centre (ISO +z up, counter-clockwise positive)"),
        PortOutput("q1", "m", "lateral deflection of the string at the leading edge"),
        PortOutput("q2", "m", "lateral deflection of the string at the trailing edge"),
        PortOutput("slip_angle", "rad", "kinematic slip angle atan(V_y/|V_x|) of the wheel centre (diagnostic)"),
    ]
    inputs = _tyre_inputs()
    return PortDefinition(
        kind="tyre", description="tyre FMU of schlippe-dietrich: planar stretched-string tyre in the straight-"
        "tangent approximation; wheel-carrier kinematics in, force and aligning moment out", engine="ode",
        inputs=inputs, outputs=outputs, parameters=["a", "sigma", "c"],
        modes={"sticking": {"ports": ports, "dv": None, "x": ca.vertcat(S["q1"], S["q2"]), "states": ["q1", "q2"],
                            "rhs": rhs}},
        events={}, mode_codes={"sticking": 0}, speed_parameter=None, init_states=["q1", "q2"],
        documentation=_TYRE_DOC.format(model="schlippe-dietrich", extra=_SD_TYRE_EXTRA),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3, "tolerance": 1e-9},
        extra={"u_sym": u, "u_names": names, "u_default": [0.0] * 5})


_SD_TYRE_EXTRA = """\
The tyre states are the string's deflections q1 (leading edge) and q2 (trailing edge); the contact
line is straight between them (von Schlippe-Dietrich), its points stick.  Safe at standstill: no
division by the speed; with vx = vy = 0 the deflections are frozen.  The position y does not enter.
"""


# ---------------------------------------------------------------------------------------------
# generic: any single-mode ODE declaration (inputs in; states and declared outputs out)
# ---------------------------------------------------------------------------------------------
def _generic(model: Model) -> PortDefinition:
    """Ports of a single-mode ODE model: its inputs in, its states and declared outputs out (used for
    small auxiliary FMUs such as the harness's caster vehicle)."""
    if model.kind != "ode" or len(model.modes) != 1 or model.functionals:
        raise ParameterError(f"model {model.name}: kind 'generic' needs a single-mode ODE declaration without "
                             f"functionals (has kind {model.kind}, modes {list(model.modes)}); use its own kind")
    k = model.default_mode
    mode = model.modes[k]
    S = _sym(model)
    states = list(mode.states)
    ports = ca.vertcat(*[S[n] for n in states], *[o.expr for o in model.outputs.values()])
    outputs = [PortOutput(n, model.states[n].unit, model.states[n].description) for n in states]
    outputs += [PortOutput(o.name, o.unit, o.description) for o in model.outputs.values()]
    inputs = [PortInput(n, u.unit, u.description, u.start, ("u", i)) for i, (n, u) in enumerate(model.inputs.items())]
    return PortDefinition(
        kind="generic", description=model.description, engine="ode", inputs=inputs, outputs=outputs,
        parameters=list(model.parameters), modes={k: {"ports": ports, "dv": None}}, events={}, mode_codes={k: 0},
        speed_parameter=None, init_states=states, documentation=f"Generic FMU of model {model.name}.",
        default_experiment={"startTime": 0.0, "stopTime": 1.0, "stepSize": 1e-3, "tolerance": 1e-9})


# ---------------------------------------------------------------------------------------------
# delay-tyre-mol (the method-of-lines delay tyre: an ODE, so it has Model Exchange)
# ---------------------------------------------------------------------------------------------
def _delay_mol_towed(model: Model) -> PortDefinition:
    """The towed-wheel FMU of ``delay-tyre-mol``: the towing speed in, the caster's motion and the
    declaration's own outputs (contact and damping torques, trailing-edge deformation) out.  The
    states are the caster's and the string nodes q_1..q_n of the Chebyshev method of lines."""
    S = _sym(model)
    k = model.default_mode
    outs = model.outputs
    ports = ca.vertcat(S["psi"], S["Omega"], *[outs[n].expr for n in ("M_contact", "M_damping", "q_trailing")])
    outputs = [
        PortOutput("psi", "rad", "caster angle"),
        PortOutput("psi_dot", "rad/s", "caster angular velocity"),
        PortOutput("M_contact", "N.m", outs["M_contact"].description),
        PortOutput("M_damping", "N.m", outs["M_damping"].description),
        PortOutput("q_trailing", "m", outs["q_trailing"].description),
    ]
    inputs = [PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed)",
                        model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False)]
    n = int(model.extras.get("n", 0))
    return PortDefinition(
        kind="towed-wheel", description=f"towed-wheel FMU of delay-tyre-mol: caster on a rigid king pin, memory tyre "
        f"as the Chebyshev method-of-lines discretisation of its contact line (n = {n} nodes; an approximation of "
        f"delay-tyre's exact memory) (Stepan 1998, Sec. 5)", engine="ode", inputs=inputs, outputs=outputs,
        parameters=[p for p in model.parameters if p != "v"], modes={k: {"ports": ports, "dv": None}}, events={},
        mode_codes={k: 0}, speed_parameter="v", init_states=["psi", "Omega"],
        documentation=_DELAY_MOL_DOC.format(n=n),
        default_experiment={"startTime": 0.0, "stopTime": 2.0, "stepSize": 1e-3, "tolerance": 1e-9})


_DELAY_MOL_DOC = """\
Model: delay-tyre-mol (Stepan 1998, Sec. 5, Eqs. 11-13 discretised): the memory tyre of delay-tyre
(rigid carcass, the contact line sticks) with its contact line on n = {n} Chebyshev nodes; the
states are psi, Omega and the lateral deformations q_1..q_n (q_0 = 0 at the leading edge).  An
approximation of the exact contact-line memory (which the delay-tyre FMU holds): spectrally
accurate in n where n resolves the travelling wave (see the model's docstring); stiff (eigenvalues
of order -n^2 v/a): the host needs an implicit solver (CVode BDF, DASSL, ...).
History at start: undeformed contact line (q = 0), caster at psi_0.
Inputs: v [m/s] towing speed (> 0), held as given (the declaration takes v constant).
Outputs: psi, psi_dot, M_contact, M_damping, q_trailing.
"""


# ---------------------------------------------------------------------------------------------
_ADAPTERS = {
    ("rigid-wheel", "towed-wheel"): _rigid_wheel_towed,
    ("creep-tyre", "towed-wheel"): _creep_towed,
    ("creep-tyre", "tyre"): _creep_tyre,
    ("delay-tyre", "towed-wheel"): _delay_towed,
    ("delay-tyre", "tyre"): _delay_tyre,
    ("delay-tyre-mol", "towed-wheel"): _delay_mol_towed,
    ("schlippe-dietrich", "towed-wheel"): _sd_towed,
    ("string-tyre", "towed-wheel"): _string_towed,
    ("string-tyre", "tyre"): _string_tyre,
    ("schlippe-dietrich", "tyre"): _sd_tyre,
}


def register(model_name: str, kind: str):
    """Decorator registering a port-definition function for (model, kind)."""
    def deco(fn):
        _ADAPTERS[(model_name, kind)] = fn
        return fn
    return deco


def finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)
