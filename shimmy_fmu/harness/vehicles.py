r"""Vehicles a user couples our tyre FMUs to (issue 10 sec. 5), as declarations built with ``build_fmu``
(kind ``generic``) and registered for scenarios (``model = "kingpin-vehicle"`` etc.).  Their
scenarios, a C-source version of the king-pin vehicle and the example scripts are in
``examples/vehicles/``.  Every vehicle takes the tyre loads of one wheel (``Fy`` along the wheel's
lateral axis e_y(ψ) = (−sin ψ, cos ψ), ``Mz`` about +z, ISO axes) and gives its carrier's planar
kinematics (``vx, y, vy, yaw, yaw_rate`` of the wheel centre), the tyre FMUs' inputs.

(``tow-vehicle``, :func:`tow_vehicle_model`, is the towing side of a *towed-wheel* FMU instead: speed and
king-pin lateral velocity out, the wheel's force in.)

(a) ``kingpin-vehicle``: towing vehicle with a laterally compliant king pin
-----------------------------------------------------------------------------
The vehicle frame moves along ξ at the speed v(t) = v0 + a_x t (state ``v``, v' = a_x; v0 is the
start value ``v_0`` of the FMU, as every state's ``<name>_0``).  The king
pin A sits on it at lateral position y_A, held by a spring k and a damper d; m is the mass that moves
with the pin (pin, fork, caster: the caster's mass is lumped at A, so its centre of mass is on the
king-pin axis and the pin's acceleration exerts no moment on the caster).  The caster of length l
and yaw inertia I_A about A trails to the wheel centre C = A − l e_x(ψ).  The tyre loads act at C:

    m ÿ_A = −k y_A − d ẏ_A + Fy cos ψ          (ground-y component of Fy e_y; the ξ component is
                                               carried by the towing frame)
    I_A ψ̈ = −l Fy + Mz                        (moment of Fy e_y at −l e_x about A, plus Mz)

and the wheel centre moves with  vx = v + lΩ sin ψ,  y = y_A − l sin ψ,  vy = ẏ_A − lΩ cos ψ,
yaw = ψ, yaw_rate = Ω.  With k → ∞ it is the harness's ``caster-vehicle`` (rigid king pin); with
no tyre loads the pin is a damped oscillator of ω0 = √(k/m), ζ = d/(2√(km)) (tests).

(b) ``nose-gear``: aircraft nose landing gear
-----------------------------------------------
The same kinematics with the strut's **lateral compliance** (k_y, c_y, moving mass m_s at the
axle's strut end: the caster wheel of trail e hangs from it) and its **torsional compliance**: the
wheel fork turns by ψ against the steering collar through a torsional spring k_ψ and a damper c_ψ
(the shimmy damper), inertia I_z of fork and wheel about the strut axis:

    m_s ÿ = −k_y y_s − c_y ẏ_s + Fy cos ψ,      I_z ψ̈ = −k_ψ ψ − c_ψ Ω − e Fy + Mz

and the fuselage speed of the take-off run v(t) = v0 + a_x t (state ``v``).  Without tyre loads the
two are uncoupled damped oscillators (√(k_y/m_s), √(k_ψ/I_z): tests).  With k_ψ = c_ψ = 0 and a
stiff strut it is the towed wheel of Stépán 1998 (free castering wheel), whose delay-tyre chart
(V = v/(2aα), L = e/a) the demo shows beside the co-simulated verdict.

(c) ``car-caravan``: car with caravan (trailer yaw and lateral dynamics)
------------------------------------------------------------------------
Linearised single-track model at constant forward speed U (small angles, lateral positions y
and yaw angles ψ in ground axes).  Car: mass m_c, yaw inertia J_c, front/rear axles at a_f ahead
and b_r behind its centre of gravity with linear cornering stiffnesses C_f, C_r (slip angles
ψ_c − (ẏ_c + a_f ψ̇_c)/U and ψ_c − (ẏ_c − b_r ψ̇_c)/U).  Hitch H at h behind the car's CG:
y_H = y_c − h ψ_c.  Caravan: mass m_t, yaw inertia J_t about its CG at b behind the hitch
(y_t = y_H − b ψ_t), one axle at l_t behind the hitch whose tyre is the external tyre FMU
(wheel centre y = y_H − l_t ψ_t, vy its rate, yaw ψ_t, vx = U).  With the hitch force F_H (on the
caravan; −F_H on the car) and the tyre force Fy, moment Mz:

    m_t ÿ_t = F_H + Fy,                       J_t ψ̈_t = b F_H − (l_t − b) Fy + Mz
    m_c ÿ_c = F_f + F_r − F_H,                J_c ψ̈_c = a_f F_f − b_r F_r + h F_H

Eliminating F_H = m_t ÿ_t − Fy with ÿ_t = ÿ_c − h ψ̈_c − b ψ̈_t gives M q̈ = f for q = (y_c, ψ_c, ψ_t):

    M = [[m_c + m_t, −h m_t, −b m_t], [−h m_t, J_c + h² m_t, h b m_t], [−b m_t, h b m_t, J_t + b² m_t]]
    f = (F_f + F_r + Fy,  a_f F_f − b_r F_r − h Fy,  −l_t Fy + Mz)

M is the kinetic-energy matrix of T = ½m_c ẏ_c² + ½J_c ψ̇_c² + ½m_t ẏ_t² + ½J_t ψ̇_t², so without
tyre forces (C_f = C_r = 0, Fy = Mz = 0) T and the lateral momentum m_c ẏ_c + m_t ẏ_t are conserved
(tests).  The trailer tyres of both sides are one equivalent tyre on the axle centre line.

**Parameters** (the defaults; every one from one published source): the car–trailer example of
B. P. Minaker, *Fundamentals of Vehicle Dynamics and Modelling* (Wiley, 2019), as shipped with his
EoM.jl (github.com/BPMinaker/EoM.jl, ``input_ex_truck_trailer.jl`` and the example script
``truck_trailer.jl`` that sets the trailer geometry): car mass m_c = 16975/9.81 = 1730.4 kg, yaw
inertia J_c = 3508 kg m², CG to front axle a_f = 1.289 m, to rear axle b_r = 2.885 − 1.289 =
1.596 m, axle cornering stiffnesses C_f = C_r = 80 000 N/rad, hitch h = 2.7 m behind the car's CG;
trailer mass m_t = 2000 kg, yaw inertia J_t = 3000 kg m², hitch to trailer CG b = 2.9 m, trailer
CG to axle 0.1 m (l_t = 3.0 m), trailer axle cornering stiffness 80 000 N/rad.  The trailer's
tyre is the external tyre FMU: ``examples/vehicles/car_caravan.toml`` gives the creep tyre the
same cornering stiffness (below) with a relaxation length of 0.5 m.

**Linear analysis** (:func:`car_caravan_linear`, written from these equations with numpy, not
from the declaration or the FMU): with the creep tyre of half contact length a, relaxation length
σ and foundation stiffness c on the trailer axle, linearised about straight running at speed U
(wheel-frame lateral velocity V_y = v_y − U ψ_t, v_y = v_c − h r_c − l_t r_t the axle's):

    q̇0 = −V_y − a r_t − (U/σ) q0,    Fy = k_F q0,    Mz = −k_M q0,

the stretched string's leading edge (Stépán 1998 Eq. 9 for a planar motion) and the first-order
terms of the creep force and moment (creep-tyre docstring, Eqs. 6–7, (*): the rear sliding zone
d ≈ 2(σ + a) q0/q_m contributes at first order):

    k_F = 2c (2a + a²/σ + σ),        k_M = 2c a³/(3σ) + 2c a (σ + a),

so the steady cornering stiffness is C_α = k_F σ.  The 7 × 7 system (y_c, v_c, ψ_c, r_c, ψ_t,
r_t, q0) has two zero eigenvalues (lateral position and heading of the whole train); the snaking
mode is the complex pair near 3 rad/s whose real part crosses zero at the critical speed
(:func:`car_caravan_critical_speed`, by Brent's method on the largest real part of the
oscillatory eigenvalues).
"""

from __future__ import annotations

import casadi as ca

from shimmy_fmu.equations import Model, ModelBuilder


def _tyre_inputs(b):
    Fy = b.input("Fy", unit="N", description="lateral tyre force on the wheel (wheel axes, ISO y left)")
    Mz = b.input("Mz", unit="N.m", description="aligning moment of the tyre on the wheel about +z")
    return Fy, Mz


def kingpin_vehicle_model(m: float = 2.0, k: float = 2.0e4, d: float = 20.0, I_A: float = 0.2, l: float = 0.21,
                          v0: float = 10.0, a_x: float = 0.0) -> Model:
    """(a) The towing vehicle with a laterally compliant king pin (module docstring)."""
    b = ModelBuilder("kingpin-vehicle", "Towing vehicle with a laterally compliant king pin (mass, spring, "
                     "damper) at constant or varying speed; tyre loads as inputs", doc=__doc__)
    M = b.parameter("m", unit="kg", default=m, min=0, min_inclusive=False, description="mass moving with the king pin")
    K = b.parameter("k", unit="N/m", default=k, min=0, description="lateral stiffness of the king pin")
    D = b.parameter("d", unit="N.s/m", default=d, min=0, description="lateral damping of the king pin")
    I = b.parameter("I_A", unit="kg.m2", default=I_A, min=0, min_inclusive=False,
                    description="yaw inertia of caster and wheel about the king pin")
    L = b.parameter("l", unit="m", default=l, min=0, min_inclusive=False, description="caster length")
    A = b.parameter("a_x", unit="m/s2", default=a_x, description="towing acceleration")
    Fy, Mz = _tyre_inputs(b)
    yA = b.state("y_A", unit="m", description="lateral king-pin displacement")
    wA = b.state("w_A", unit="m/s", description="lateral king-pin velocity")
    psi = b.state("psi", unit="rad", description="caster angle")
    Om = b.state("Omega", unit="rad/s", description="caster angular velocity")
    v = b.state("v", unit="m/s", description="towing speed", start=v0)
    b.mode("towed", {yA: wA, wA: (-K * yA - D * wA + Fy * ca.cos(psi)) / M, psi: Om, Om: (-L * Fy + Mz) / I, v: A})
    b.output("vx", v + L * Om * ca.sin(psi), unit="m/s", description="wheel-centre velocity, ground x")
    b.output("y", yA - L * ca.sin(psi), unit="m", description="wheel-centre lateral position, ground y")
    b.output("vy", wA - L * Om * ca.cos(psi), unit="m/s", description="wheel-centre velocity, ground y")
    b.output("yaw", psi, unit="rad", description="wheel heading")
    b.output("yaw_rate", Om, unit="rad/s", description="wheel yaw rate")
    return b.build()


def nose_gear_model(m_s: float = 30.0, k_y: float = 3.0e6, c_y: float = 300.0, k_psi: float = 0.0,
                    c_psi: float = 0.0, I_z: float = 0.5, e: float = 0.15, v0: float = 0.3, a_x: float = 0.25) -> Model:
    """(b) The nose landing gear (module docstring).  Defaults: a stiff strut and a free castering
    wheel (k_ψ = c_ψ = 0) of trail e = 0.15 m, I_z = 0.5 kg m², on the delay tyre of a = 0.05 m
    (L = 3), accelerating from 0.3 m/s at 0.25 m/s² through the shimmy band below V = 0.2098
    (0.641 m/s) — a small-scale model of a take-off run."""
    b = ModelBuilder("nose-gear", "Aircraft nose landing gear: strut lateral and torsional compliance, "
                     "fuselage speed profile of a take-off run; tyre loads as inputs", doc=__doc__)
    M = b.parameter("m_s", unit="kg", default=m_s, min=0, min_inclusive=False,
                    description="mass moving laterally with the strut end")
    K = b.parameter("k_y", unit="N/m", default=k_y, min=0, description="lateral stiffness of the strut")
    C = b.parameter("c_y", unit="N.s/m", default=c_y, min=0, description="lateral damping of the strut")
    Kp = b.parameter("k_psi", unit="N.m/rad", default=k_psi, min=0,
                     description="torsional stiffness of the strut between steering collar and fork")
    Cp = b.parameter("c_psi", unit="N.m.s/rad", default=c_psi, min=0, description="torsional (shimmy) damping")
    I = b.parameter("I_z", unit="kg.m2", default=I_z, min=0, min_inclusive=False,
                    description="yaw inertia of fork and wheel about the strut axis")
    E = b.parameter("e", unit="m", default=e, min=0, min_inclusive=False, description="trail (caster length)")
    A = b.parameter("a_x", unit="m/s2", default=a_x, description="acceleration of the take-off run")
    Fy, Mz = _tyre_inputs(b)
    ys = b.state("y_s", unit="m", description="lateral deflection of the strut end")
    ws = b.state("w_s", unit="m/s", description="lateral velocity of the strut end")
    psi = b.state("psi", unit="rad", description="fork (wheel) angle about the strut axis")
    Om = b.state("Omega", unit="rad/s", description="fork angular velocity")
    v = b.state("v", unit="m/s", description="ground speed of the fuselage", start=v0)
    b.mode("rolling", {ys: ws, ws: (-K * ys - C * ws + Fy * ca.cos(psi)) / M, psi: Om,
                       Om: (-Kp * psi - Cp * Om - E * Fy + Mz) / I, v: A})
    b.output("vx", v + E * Om * ca.sin(psi), unit="m/s", description="wheel-centre velocity, ground x")
    b.output("y", ys - E * ca.sin(psi), unit="m", description="wheel-centre lateral position, ground y")
    b.output("vy", ws - E * Om * ca.cos(psi), unit="m/s", description="wheel-centre velocity, ground y")
    b.output("yaw", psi, unit="rad", description="wheel heading")
    b.output("yaw_rate", Om, unit="rad/s", description="wheel yaw rate")
    return b.build()


#: (c)'s published parameters (module docstring: Minaker 2019 / EoM.jl)
CAR_CARAVAN = {"m_c": 16975.0 / 9.81, "J_c": 3508.0, "a_f": 1.289, "b_r": 2.885 - 1.289, "C_f": 8.0e4, "C_r": 8.0e4,
               "h": 2.7, "m_t": 2000.0, "J_t": 3000.0, "b": 2.9, "l_t": 3.0}


def car_caravan_model(m_c: float = CAR_CARAVAN["m_c"], J_c: float = CAR_CARAVAN["J_c"],
                      a_f: float = CAR_CARAVAN["a_f"], b_r: float = CAR_CARAVAN["b_r"],
                      C_f: float = CAR_CARAVAN["C_f"], C_r: float = CAR_CARAVAN["C_r"], h: float = CAR_CARAVAN["h"],
                      m_t: float = CAR_CARAVAN["m_t"], J_t: float = CAR_CARAVAN["J_t"], b: float = CAR_CARAVAN["b"],
                      l_t: float = CAR_CARAVAN["l_t"], U: float = 15.0) -> Model:
    """(c) The car with caravan (module docstring); defaults from Minaker (2019)."""
    mb = ModelBuilder("car-caravan", "Car with caravan, linear single-track model at constant speed; the caravan "
                      "axle's tyre loads as inputs", doc=__doc__)
    P = {}
    for name, val, unit, desc in [("m_c", m_c, "kg", "car mass"), ("J_c", J_c, "kg.m2", "car yaw inertia"),
                                  ("a_f", a_f, "m", "car CG to front axle"), ("b_r", b_r, "m", "car CG to rear axle"),
                                  ("C_f", C_f, "N/rad", "front axle cornering stiffness"),
                                  ("C_r", C_r, "N/rad", "rear axle cornering stiffness"),
                                  ("h", h, "m", "car CG to hitch (behind)"), ("m_t", m_t, "kg", "caravan mass"),
                                  ("J_t", J_t, "kg.m2", "caravan yaw inertia about its CG"),
                                  ("b", b, "m", "hitch to caravan CG (behind)"),
                                  ("l_t", l_t, "m", "hitch to caravan axle (behind)"),
                                  ("U", U, "m/s", "forward speed")]:
        P[name] = mb.parameter(name, unit=unit, default=val, description=desc, min=0,
                               min_inclusive=name not in ("m_c", "J_c", "m_t", "J_t", "U"))
    Fy, Mz = _tyre_inputs(mb)
    yc = mb.state("y_c", unit="m", description="car CG lateral position")
    vc = mb.state("v_c", unit="m/s", description="car CG lateral velocity")
    pc = mb.state("psi_c", unit="rad", description="car yaw angle")
    rc = mb.state("r_c", unit="rad/s", description="car yaw rate")
    pt = mb.state("psi_t", unit="rad", description="caravan yaw angle")
    rt = mb.state("r_t", unit="rad/s", description="caravan yaw rate")
    mc, Jc, af, br, Cf, Cr, hh, mt, Jt, bb, lt, UU = (P[k] for k in ("m_c", "J_c", "a_f", "b_r", "C_f", "C_r", "h",
                                                                       "m_t", "J_t", "b", "l_t", "U"))
    Ff = Cf * (pc - (vc + af * rc) / UU)
    Fr = Cr * (pc - (vc - br * rc) / UU)
    Mm = ca.vertcat(ca.horzcat(mc + mt, -hh * mt, -bb * mt), ca.horzcat(-hh * mt, Jc + hh ** 2 * mt, hh * bb * mt),
                    ca.horzcat(-bb * mt, hh * bb * mt, Jt + bb ** 2 * mt))
    f = ca.vertcat(Ff + Fr + Fy, af * Ff - br * Fr - hh * Fy, -lt * Fy + Mz)
    acc = ca.solve(Mm, f)
    mb.mode("driving", {yc: vc, vc: acc[0], pc: rc, rc: acc[1], pt: rt, rt: acc[2]})
    mb.output("vx", UU, unit="m/s", description="caravan axle centre velocity, ground x")
    mb.output("y", yc - hh * pc - lt * pt, unit="m", description="caravan axle centre lateral position")
    mb.output("vy", vc - hh * rc - lt * rt, unit="m/s", description="caravan axle centre lateral velocity")
    mb.output("yaw", pt, unit="rad", description="caravan yaw angle (wheel heading)")
    mb.output("yaw_rate", rt, unit="rad/s", description="caravan yaw rate")
    return mb.build()


def creep_tyre_linear(a: float, sigma: float, c: float) -> tuple[float, float]:
    """(k_F, k_M) of the creep tyre linearised about q0 = 0 (module docstring, (c))."""
    return 2 * c * (2 * a + a * a / sigma + sigma), 2 * c * a ** 3 / (3 * sigma) + 2 * c * a * (sigma + a)


def car_caravan_linear(U: float, tyre: dict, **car) -> "np.ndarray":
    """The 7 × 7 state matrix of the car–caravan with the linearised creep tyre on the trailer axle
    at speed U (module docstring, (c)); states (y_c, v_c, psi_c, r_c, psi_t, r_t, q0).

    Args:
        U: forward speed [m/s]; tyre: {"a", "sigma", "c"} of the creep tyre; car: parameters of
            :func:`car_caravan_model` (default :data:`CAR_CARAVAN`).
    """
    import numpy as np

    P = dict(CAR_CARAVAN)
    P.update(car)
    mc, Jc, af, br, Cf, Cr, h, mt, Jt, b, lt = (P[k] for k in ("m_c", "J_c", "a_f", "b_r", "C_f", "C_r", "h", "m_t",
                                                              "J_t", "b", "l_t"))
    kF, kM = creep_tyre_linear(tyre["a"], tyre["sigma"], tyre["c"])
    M = np.array([[mc + mt, -h * mt, -b * mt], [-h * mt, Jc + h * h * mt, h * b * mt],
                  [-b * mt, h * b * mt, Jt + b * b * mt]])
    A = np.zeros((7, 7))
    for j in range(7):
        x = np.zeros(7)
        x[j] = 1.0
        yc, vc, pc, rc, pt, rt, q0 = x
        Ff = Cf * (pc - (vc + af * rc) / U)
        Fr = Cr * (pc - (vc - br * rc) / U)
        Fy, Mz = kF * q0, -kM * q0
        acc = np.linalg.solve(M, [Ff + Fr + Fy, af * Ff - br * Fr - h * Fy, -lt * Fy + Mz])
        Vy = (vc - h * rc - lt * rt) - U * pt
        A[:, j] = [vc, acc[0], rc, acc[1], rt, acc[2], -Vy - tyre["a"] * rt - U / tyre["sigma"] * q0]
    return A


def car_caravan_snaking(U: float, tyre: dict, **car) -> complex:
    """The snaking eigenvalue (the oscillatory one with the largest real part) at speed U."""
    import numpy as np

    ev = np.linalg.eigvals(car_caravan_linear(U, tyre, **car))
    osc = ev[np.abs(ev.imag) > 1e-6]
    return complex(osc[np.argmax(osc.real)])


def car_caravan_critical_speed(lo: float, hi: float, tyre: dict, **car) -> tuple[float, float]:
    """(U_cr, omega) where the snaking mode's real part crosses zero in [lo, hi] (Brent's method)."""
    from scipy.optimize import brentq

    f = lambda u: car_caravan_snaking(u, tyre, **car).real  # noqa: E731
    if f(lo) * f(hi) > 0:
        raise ValueError(f"no snaking onset in [{lo:g}, {hi:g}] m/s: real parts {f(lo):+.3g}, {f(hi):+.3g}")
    u = brentq(f, lo, hi, xtol=1e-12, rtol=1e-14)
    return u, abs(car_caravan_snaking(u, tyre, **car).imag)


def kingpin_linear(l: float, tyre: dict, *, v: float = 10.0, m: float = 2.0, k: float = 2.0e4, d: float = 20.0,
                   I_A: float = 0.2, rigid: bool = False) -> "np.ndarray":
    """The 5 × 5 state matrix of (a), the king-pin vehicle with the linearised creep tyre (k_F, k_M
    of :func:`creep_tyre_linear`, q̇0 = −V_y − a r − (v/σ) q0), at constant speed v; states (y_A,
    w_A, ψ, Ω, q0).  The wheel centre moves with y = y_A − l ψ, v_y = w_A − l Ω (linearised), so
    V_y = w_A − l Ω − v ψ.  ``rigid``: the king pin held (y_A = w_A = 0), the creep-tyre towed wheel
    of Stépán 1998 Sec. 4, whose boundary is l = a + σ (Eq. 10; tested)."""
    import numpy as np

    a, sig = tyre["a"], tyre["sigma"]
    kF, kM = creep_tyre_linear(a, sig, tyre["c"])
    A = np.zeros((5, 5))
    for j in range(5):
        x = np.zeros(5)
        x[j] = 1.0
        yA, wA, psi, Om, q0 = x
        Fy, Mz = kF * q0, -kM * q0
        Vy = wA - l * Om - v * psi
        A[:, j] = [0.0 if rigid else wA, 0.0 if rigid else (-k * yA - d * wA + Fy) / m, Om, (-l * Fy + Mz) / I_A,
                   -Vy - a * Om - v / sig * q0]
    return A


def kingpin_critical_length(lo: float, hi: float, tyre: dict, **kw) -> float:
    """The caster length l in [lo, hi] where the oscillatory eigenvalue of :func:`kingpin_linear`
    with the largest real part crosses zero (Brent's method)."""
    import numpy as np
    from scipy.optimize import brentq

    def g(l):
        ev = np.linalg.eigvals(kingpin_linear(l, tyre, **kw))
        return float(ev[np.abs(ev.imag) > 1e-9].real.max())
    if g(lo) * g(hi) > 0:
        raise ValueError(f"no onset in [{lo:g}, {hi:g}] m: real parts {g(lo):+.3g}, {g(hi):+.3g}")
    return brentq(g, lo, hi, xtol=1e-14, rtol=1e-15)


def tow_vehicle_model(v: float = 5.0) -> Model:
    """Declare ``tow-vehicle``: the towing side of a towed-wheel FMU (kind ``towed-wheel``: inputs ``v``,
    ``y_A_dot``; output ``F_y`` on the vehicle): a heavy vehicle driving straight at the constant speed v
    whose king pin is laterally rigid, so it takes the wheel's lateral force (input ``F_y``, recorded as
    the output ``F_A``) without moving: ``v_A`` = v, ``y_A_dot`` = 0.  With it a towed-wheel FMU runs the
    paper's towed wheel (rigid king pin, constant speed), whose stability boundary the analysis of the
    wheel's model gives (``shimmy-fmu boundary MODEL --vary v``).  State: the distance x driven (x' = v).

    Args:
        v: towing speed [m/s].
    """
    b = ModelBuilder("tow-vehicle", "Heavy vehicle towing at constant speed on a laterally rigid king pin; the "
                     "towed wheel's force as input", doc=tow_vehicle_model.__doc__)
    V = b.parameter("v", unit="m/s", default=v, min=0, min_inclusive=False, description="towing speed")
    F = b.input("F_y", unit="N", description="lateral force of the towed wheel on the king pin (vehicle axes)")
    x = b.state("x", unit="m", description="distance driven")
    b.mode("driving", {x: V})
    b.output("v_A", V, unit="m/s", description="king-pin forward speed (the towed wheel's input v)")
    b.output("y_A_dot", 0 * V, unit="m/s", description="king-pin lateral velocity: 0 (rigid king pin)")
    b.output("F_A", F, unit="N", description="the towed wheel's lateral force taken by the king pin")
    return b.build()


def register_vehicles() -> None:
    """Make ``model = "kingpin-vehicle" | "nose-gear" | "car-caravan" | "tow-vehicle"`` buildable in
    scenarios."""
    from .scenario import register_model

    register_model("tow-vehicle", tow_vehicle_model)
    register_model("kingpin-vehicle", kingpin_vehicle_model)
    register_model("nose-gear", nose_gear_model)
    register_model("car-caravan", car_caravan_model)
