"""examples/scenarios/string_tyre_towed.toml (issue 20): the string tyre's native towed-wheel FMU behind the
tow-vehicle; the co-simulated shimmy verdict against the linear analysis.

The expected onset comes from the analysis, not from the co-simulation: the last lobe's upper boundary
in v of the closed-form characteristic function, Newton-refined by ``stability_boundaries`` on the
declaration's scaled DDE (4.682109 m/s at a = σ = 0.1 m, l = 0.3 m, c = 1e5 N/m², I_A = 1 kg m²;
the same crossing tests/test_string_tyre.py checks against formula (D) directly).  The verdict
interval must hold it (the verdict's own stated uncertainty is the tolerance; measured: onset
4.6821097 ± 1.4e-6, the analysis 7e-7 below it).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shimmy_fmu.fmu_build import find_compiler

SCEN = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "string_tyre_towed.toml"

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="the scenario's wheel is a native FMU")


def test_string_tyre_verdict_agrees_with_the_analysis(tmp_path, monkeypatch):
    from shimmy_fmu.analysis import stability_boundaries
    from shimmy_fmu.harness.verdict import shimmy_verdict

    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(tmp_path / "cache"))
    b = stability_boundaries("string-tyre", "v", 4.4, 5.0, {"l": 0.3})
    assert len(b.crossings) == 1 and b.crossings[0].direction == "stabilizing"
    v_cr = b.crossings[0].value
    v = shimmy_verdict(SCEN, "car.v", 4.4, 5.0)
    d = v.to_dict()
    assert v.status == "ok", (v.status, v.warnings)
    lo, hi = d["interval"]
    assert lo <= v_cr <= hi, (lo, v_cr, hi)
    assert hi - lo < 1e-4 * v_cr          # a statement worth making: the interval is narrow
    assert d["analytic"]["onset"] == pytest.approx(v_cr, rel=1e-12)
