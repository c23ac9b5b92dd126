"""FMUs of ``schlippe-dietrich`` (issue 20 §5): towed wheel and tyre, pythonfmu and native.

Where the expected numbers come from:

* the **in-process simulation** ``simulate`` (CasADi's evaluation of the declaration through the compiled
  Dormand–Prince of ``runtime/dopri_c.py`` in the analysis layer, not the FMU's engine and slave);
* the string model's **closed-form steady drift**: at constant wheel-frame velocity (V_x, V_y) the
  straight-tangent equations have q1 = −σ V_y/V_x, q2 = −(σ + 2a) V_y/V_x, so
  F_y = c(a + σ)(q1 + q2) = −C_Fα V_y/V_x and M_z = C_Mα V_y/V_x with Pacejka's string-model
  cornering and aligning stiffnesses C_Fα = 2c(a + σ)², C_Mα = 2ca(σ(a + σ) + a²/3) (Pacejka, *Tyre and
  Vehicle Dynamics*, ch. 5; the same stiffnesses as the creep tyre's docstring) — the straight-tangent
  model is exact in steady state;
* the whole-string force c∫q dx = c(a + σ)(q1 + q2) (integral of the straight line and the two
  exponential free parts, module docstring of ``equations/schlippe_dietrich.py``), against the FMU's
  F_tyre, which the port derives differently (−∂M/∂l of the declaration's torque).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmu_common import SD_P  # noqa: E402  (fixtures ``fmus``, ``native_fmus``: conftest.py)

A, SIG, C = 0.1, 0.1, 1.0e5   # the declaration's defaults (SD_P changes only l)


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_towed_wheel_fmu_reproduces_simulate(fmus, native_fmus, runtime):
    """The towed-wheel FMU (ψ0 = 0.02) against ``simulate`` over 0.3 s at 10 ms output: both integrate the
    same generated C with the same Dormand–Prince and tolerances, so the agreement is to round-off (1e-12
    rad, 1e-12 m; measured: 0 exactly).  The force F_tyre equals the closed form c(a + σ)(q1 + q2) to
    1e-9 relative (round-off of a different evaluation order)."""
    from shimmy_fmu.analysis.simulate import simulate

    r = (fmus if runtime == "pythonfmu" else native_fmus)["sd"]
    assert validate_fmu(str(r.fmu)) == []
    T = 0.3
    sim = simulate("schlippe-dietrich", SD_P, init={"psi": 0.02}, t_end=T, options={"dt_out": 0.01})
    res = simulate_fmu(str(r.fmu), stop_time=T, output_interval=0.01, start_values={"psi_0": 0.02})
    assert len(res) == len(sim.t)
    for a, b in (("psi", "psi"), ("Omega", "psi_dot"), ("q1", "q1"), ("q2", "q2")):
        scale = 1.0 if a == "Omega" else 1e-2
        assert np.max(np.abs(sim.states[a] - res[b])) < 1e-12 * max(1.0, scale), a
    F = C * (A + SIG) * (res["q1"] + res["q2"])
    assert np.max(np.abs(res["F_tyre"] - F)) <= 1e-9 * np.max(np.abs(F))
    assert np.max(np.abs(res["F_y"] - F * np.cos(res["psi"]))) <= 1e-9 * np.max(np.abs(F))
    assert np.all(res["M_z"] == 0.0)


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_tyre_fmu_steady_drift_is_the_string_models(fmus, native_fmus, runtime):
    """Tyre FMU rolling at vx = 10 m/s with vy = 0.1 m/s (yaw 0): after 0.5 s (25 relaxation times
    σ/V = 10 ms and chord times 2a/V = 20 ms; the transient is below e^-25) F_y and M_z are Pacejka's
    −C_Fα V_y/V_x and C_Mα V_y/V_x (module docstring) to 1e-7 relative (the integrator's rtol is 1e-9;
    measured 2e-9).  At standstill (vx = vy = 0) the deflections are frozen: outputs constant after the
    stop, and finite."""
    r = (fmus if runtime == "pythonfmu" else native_fmus)["sd_tyre"]
    assert validate_fmu(str(r.fmu)) == []
    vx, vy = 10.0, 0.1
    res = simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=0.01, start_values={"vx": vx, "vy": vy})
    CF = 2 * C * (A + SIG) ** 2
    CM = 2 * C * A * (SIG * (A + SIG) + A * A / 3)
    assert abs(res["Fy"][-1] - (-CF * vy / vx)) <= 1e-7 * CF * vy / vx
    assert abs(res["Mz"][-1] - CM * vy / vx) <= 1e-7 * CM * vy / vx
    assert abs(res["q1"][-1] - (-SIG * vy / vx)) <= 1e-9
    assert abs(res["q2"][-1] - (-(SIG + 2 * A) * vy / vx)) <= 1e-9
    # standstill after the transient: inputs changed at t = 0.2 s (fmpy's input table, held)
    sig = np.array([(0.0, vx, vy), (0.2, 0.0, 0.0), (0.5, 0.0, 0.0)],
                   dtype=[("time", float), ("vx", float), ("vy", float)])
    res2 = simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=0.01, input=sig)
    after = res2[res2["time"] >= 0.25]
    assert np.all(np.isfinite(after["Fy"])) and np.ptp(after["Fy"]) == 0 and np.ptp(after["Mz"]) == 0
    assert after["Fy"][0] != 0.0
