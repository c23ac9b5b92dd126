"""The stretched-string tyre with contact-line memory (``string-tyre``) beside its straight-tangent
(von Schlippe–Dietrich) approximation (``schlippe-dietrich``): stability charts in (v, l) on the
same grid, side by side, and a table of where the approximation is good and where it misses lobes.

Parameters a = 0.1 m, σ = 0.1 m, c = 1e5 N/m², I_A = 1 kg m² (issue 20's reference point).  The
string tyre's counts come from certified characteristic roots at every grid point (argument
principle), the straight-tangent model's from the eigenvalues of its exact Jacobian.

Run: python examples/string_vs_schlippe.py   (writes out/examples/)
"""

from __future__ import annotations

import json
from pathlib import Path

BANDS = [(0.5, 1.0), (1.0, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 30.0)]


def compare(counts_exact, counts_approx, v):
    """Per speed band: the fraction of grid points where the two unstable counts agree, where the
    exact model is unstable and the approximation is not (missed instability), and the converse."""
    import numpy as np

    rows = []
    for lo, hi in BANDS:
        sel = (v >= lo) & (v <= hi)
        if not np.any(sel):
            continue
        e = counts_exact[:, sel] > 0
        a = counts_approx[:, sel] > 0
        rows.append({"v_lo": lo, "v_hi": hi, "agree": float(np.mean(e == a)),
                     "missed_unstable": float(np.mean(e & ~a)), "false_unstable": float(np.mean(~e & a))})
    return rows


def main(quick: bool = False, out: str | Path = "out/examples") -> dict:
    import numpy as np

    from shimmy_fmu.analysis import stability_boundaries, stability_chart
    from shimmy_fmu.analysis.results import jsonable

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fixed = {"a": 0.1, "sigma": 0.1, "c": 1e5, "I_A": 1.0}
    nx, ny = (12, 8) if quick else (120, 80)
    x = ("v", 0.5, 30.0, nx)
    y = ("l", 0.05, 0.6, ny)
    opts = {"seed_grid": 16} if quick else {}
    exact = stability_chart("string-tyre", x, y, fixed, options=opts)
    approx = stability_chart("schlippe-dietrich", x, y, fixed)
    v = np.asarray(exact.x_values)
    rows = compare(np.asarray(exact.unstable_count), np.asarray(approx.unstable_count), v)
    # lobes along v at l = 0.3 (> a + σ: stable at high speed)
    lobes = {}
    for name in ("string-tyre", "schlippe-dietrich"):
        br = stability_boundaries(name, "v", 0.2, 30.0, {**fixed, "l": 0.3})   # grid adapted to the lobes
        lobes[name] = sum(1 for c in br.crossings if c.direction == "destabilizing")
    print("string tyre vs straight tangent (a = sigma = 0.1 m): fraction of the (v, l) grid in agreement")
    print(f"{'v [m/s]':>12} {'agree':>7} {'missed':>7} {'false':>7}")
    for r in rows:
        print(f"{r['v_lo']:5.1f}-{r['v_hi']:<5.1f} {r['agree']:7.2f} {r['missed_unstable']:7.2f} "
              f"{r['false_unstable']:7.2f}")
    print(f"unstable lobes crossed along v in [0.2, 30] at l = 0.3: string tyre {lobes['string-tyre']}, "
          f"straight tangent {lobes['schlippe-dietrich']}")
    png = None
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        for ax, ch, title in ((axs[0], exact, "string-tyre (exact memory)"),
                              (axs[1], approx, "schlippe-dietrich (straight tangent)")):
            ax.pcolormesh(ch.x_values, ch.y_values, np.asarray(ch.unstable_count) > 0, cmap="Greys", shading="auto",
                          vmin=0, vmax=1.5)
            for cu in ch.curves:
                ax.plot(cu["x"], cu["y"], "r-", lw=0.8)
            ax.set_xscale("log")
            ax.set_title(title)
            ax.set_xlabel("v [m/s]")
        axs[0].set_ylabel("l [m]")
        fig.tight_layout()
        png = out / "string_vs_schlippe.png"
        fig.savefig(png, dpi=110)
        plt.close(fig)
    except ImportError:          # pragma: no cover - matplotlib is a dependency of the report
        pass
    summary = {"bands": rows, "lobes_l_0.3": lobes, "png": str(png) if png else None,
               "grid": [nx, ny], "string_method": exact.method, "sd_method": approx.method}
    (out / "string_vs_schlippe.json").write_text(json.dumps(jsonable(summary), indent=1))
    return summary


if __name__ == "__main__":
    main()
