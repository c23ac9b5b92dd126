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

``tyre`` (``creep-tyre``, ``delay-tyre``): a planar force element (SI, ISO axes x forward,
y left, z up): wheel-carrier kinematics in, lateral force and aligning moment out.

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

KINDS = ("towed-wheel", "tyre")


@dataclass
class PortOutput:
    name: str
    unit: str
    description: str
    min: float | None = None
    max: float | None = None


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
    mode_flags: list[dict] = field(default_factory=list)   # Boolean outputs true in given modes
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
    N = roll.aux["N"]

    # rolling: outputs from the declared auxiliary expressions
    pd_r = roll.aux["p_dot"]
    F_r = S["s"] * (p - S["y_v"]) + S["d_p"] * (pd_r - S["y_v_dot"])
    ports_r = ca.vertcat(F_r, S["d_psi"] * Omega, psi, Omega, p, pd_r, roll.aux["friction_use"], 0)
    # sliding
    pd_s = S["p_dot"]
    F_s = S["s"] * (p - S["y_v"]) + S["d_p"] * (pd_s - S["y_v_dot"])
    ports_s = ca.vertcat(F_s, S["d_psi"] * Omega, psi, Omega, p, pd_s, mu_d / mu_s, slide.switching["slip_speed"])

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
    ]
    inputs = [
        PortInput("v", "m/s", "towing speed of the vehicle (king pin forward speed)",
                  model.parameters["v"].default, ("p", "v"), min=0.0, min_inclusive=False),
        PortInput("y_v", "m", model.inputs["y_v"].description, model.inputs["y_v"].start, ("u", 0)),
        PortInput("y_v_dot", "m/s", model.inputs["y_v_dot"].description, model.inputs["y_v_dot"].start, ("u", 1)),
    ]
    events = {
        "rolling": [
            {"name": "stick_margin", "direction": -1, "action": "switch", "target": "sliding"},
            {"name": "cos_psi", "direction": 0, "action": "error",
             "message": "the caster reached the singular surface cos(psi) = 0 (psi = +-pi/2, Sec. 3), where the "
                        "rolling equations are singular; the FMU cannot continue"},
        ],
        "sliding": [
            {"name": "slip_speed", "direction": -1, "action": "switch", "target": "rolling",
             "guard": {"mode_event": "stick_margin", "min": 0.0, "else": "sliding"}},
        ],
    }
    doc = ("towed-wheel FMU of rigid-wheel: caster on an elastic king pin, rigid wheel rolling without slip "
           "or sliding with Coulomb friction (Stepan 1998, Sec. 3).")
    return PortDefinition(
        kind="towed-wheel", description=doc, engine="ode", inputs=inputs, outputs=outputs,
        parameters=[n for n in model.parameters if n != "v"],
        modes={"rolling": {"ports": ports_r, "dv": dv_r}, "sliding": {"ports": ports_s, "dv": dv_s}},
        events=events, mode_codes={"rolling": 0, "sliding": 1},
        mode_flags=[{"name": "sliding", "modes": ["sliding"], "description": "true while the wheel slides"}],
        speed_parameter="v", init_states=["psi", "Omega", "p"],
        documentation=_RIGID_DOC,
        default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 1e-3, "tolerance": 1e-9})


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
_ADAPTERS = {
    ("rigid-wheel", "towed-wheel"): _rigid_wheel_towed,
}


def register(model_name: str, kind: str):
    """Decorator registering a port-definition function for (model, kind)."""
    def deco(fn):
        _ADAPTERS[(model_name, kind)] = fn
        return fn
    return deco


def finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)
