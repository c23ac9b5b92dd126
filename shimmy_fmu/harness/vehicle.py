r"""A minimal vehicle for co-simulating a tyre FMU: a caster on a rigid king pin (a declaration).

The king pin A moves at the constant speed ``v`` along the ground x axis; the caster of length
``l`` and yaw inertia ``I_A`` about A trails to the wheel centre C = A − l e_x.  The tyre FMU puts
the lateral force ``Fy`` (wheel axes) and the aligning moment ``Mz`` (about +z) on the wheel at C,
so about A (moment of Fy e_y applied at −l e_x, plus Mz):

    I_A ψ̈ = −l Fy + Mz.

Outputs are the tyre FMU's inputs, the wheel-carrier kinematics of C in ground axes:

    vx = v + l Ω sin ψ,   y = −l sin ψ,   vy = −l Ω cos ψ,   yaw = ψ,   yaw_rate = Ω.

Coupled to the ``creep-tyre`` tyre FMU it is the paper's towed wheel of Sec. 4 (with the
declaration's own parameters), which the tests use as the monolithic reference.
"""

from __future__ import annotations

import casadi as ca

from shimmy_fmu.equations import Model, ModelBuilder


def caster_vehicle_model(I_A: float = 0.2, l: float = 0.25, v: float = 10.0) -> Model:
    """Declare the caster vehicle (defaults: those of ``creep-tyre``).

    Args:
        I_A: yaw inertia about the king pin [kg m²]; l: caster length [m]; v: towing speed [m/s].

    Returns:
        The validated model ``caster-vehicle`` (inputs Fy, Mz; states psi, Omega).
    """
    b = ModelBuilder("caster-vehicle", "Caster on a rigid king pin towed at constant speed; tyre loads as inputs",
                     doc=__doc__)
    I = b.parameter("I_A", unit="kg.m2", default=I_A, min=0, min_inclusive=False,
                    description="yaw moment of inertia of wheel and caster about the king pin")
    L = b.parameter("l", unit="m", default=l, min=0, min_inclusive=False, description="caster length")
    V = b.parameter("v", unit="m/s", default=v, min=0, description="towing speed")
    Fy = b.input("Fy", unit="N", description="lateral tyre force on the wheel (wheel axes)")
    Mz = b.input("Mz", unit="N.m", description="aligning moment of the tyre on the wheel about +z")
    psi = b.state("psi", unit="rad", description="caster angle")
    Om = b.state("Omega", unit="rad/s", description="caster angular velocity")
    b.mode("towed", {psi: Om, Om: (-L * Fy + Mz) / I})
    b.output("vx", V + L * Om * ca.sin(psi), unit="m/s", description="wheel-centre velocity, ground x")
    b.output("y", -L * ca.sin(psi), unit="m", description="wheel-centre lateral position, ground y")
    b.output("vy", -L * Om * ca.cos(psi), unit="m/s", description="wheel-centre velocity, ground y")
    b.output("yaw", psi, unit="rad", description="wheel heading")
    b.output("yaw_rate", Om, unit="rad/s", description="wheel yaw rate")
    return b.build()
