"""A two-parameter stability chart (Figure 2): caster length l against towing speed v of the
rigid wheel with torsional damping at the king pin, as PNG and JSON.

Run: python examples/stability_chart.py   (writes out/examples/)
"""

from __future__ import annotations

import json
from pathlib import Path


def main(quick: bool = False, out: str | Path = "out/examples") -> dict:
    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.analysis.results import jsonable
    from shimmy_fmu.equations import get_model
    from shimmy_fmu.report.plots import plot_chart

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = get_model("rigid-wheel")
    n = 20 if quick else 200
    chart = stability_chart(model, ("v", 0.1, 10.0, n), ("l", 0.01, 0.3, n), {"d_psi": 0.1})
    units = {k: p.unit for k, p in model.parameters.items()}
    plot_chart(chart, out / "rigid_wheel_chart.png", units=units)
    (out / "rigid_wheel_chart.json").write_text(json.dumps(jsonable(chart.to_dict())))
    print(f"wrote {out / 'rigid_wheel_chart.png'} and .json ({n}x{n} points, {chart.method})")
    return {"png": str(out / "rigid_wheel_chart.png"), "stable_fraction": float((chart.unstable_count == 0).mean())}


if __name__ == "__main__":
    main()
