"""Every example runs with quick=True (examples are functions main(quick=False))."""

import importlib.util
import math
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_declare_model_example():
    """Brusselator with A = 1: Hopf at B = 2 and l1 = −1/2 (known answer, methods.md)."""
    r = load("declare_model").main(quick=True)
    assert r["crossings"] == pytest.approx([2.0], rel=1e-10)
    assert r["l1"] == pytest.approx(-0.5, rel=1e-9)


def test_rigid_wheel_hopf_example():
    """l_cr of Eq. (3) (0.15 m for the defaults) and shooting amplitude within 1 % of the normal form."""
    r = load("rigid_wheel_hopf").main(quick=True)
    assert r["l_cr"] == pytest.approx(0.1 * math.sqrt(2.25), rel=1e-10)
    assert r["amplitude"] == pytest.approx(r["predicted"], rel=0.01)


def test_stability_chart_example(tmp_path):
    """The example's 20 x 20 chart (d_psi = 0.1, defaults m_c = 2, m_w = 3, R = 0.1) has exactly the
    stable fraction of the Routh-Hurwitz closed form m_c l² v/6 + d_psi l − m_w R² v/4 > 0
    (rigid-wheel docstring, d_p = 0) on the same grid."""
    import numpy as np
    r = load("stability_chart").main(quick=True, out=tmp_path)
    assert Path(r["png"]).exists()
    v, l = np.meshgrid(np.linspace(0.1, 10.0, 20), np.linspace(0.01, 0.3, 20))
    expected = float(np.mean(2.0 * l**2 * v / 6 + 0.1 * l - 3.0 * 0.01 * v / 4 > 0))
    assert r["stable_fraction"] == expected


def test_fmu_towed_wheel_example(tmp_path):
    """The towed-wheel FMU (l = 0.14 < l_cr, Eq. 3) reproduces the in-process simulation to 1e-9
    (same integrator code and tolerances; see tests/test_fmu_suite.py)."""
    r = load("fmu_towed_wheel").main(quick=True, out=tmp_path)
    assert r["max_diff"] < 1e-9


def test_fmu_tyre_example(tmp_path):
    """Tyre FMU + vehicle FMU through the harness approach the monolithic towed wheel with the
    first-order error of Gauss–Seidel coupling: halving the step halves the error (order 1 ± 0.2),
    and at 2e-4 s the error is below 1 % of the initial angle 0.05 rad."""
    r = load("fmu_tyre").main(quick=True, out=tmp_path)
    assert abs(r["order"] - 1.0) < 0.2
    assert r["errors"][2e-4] < 5e-4
