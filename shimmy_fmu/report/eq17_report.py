"""The demo's section on the paper's Eq. (17) beside the exact delay tyre (issue 11 §3, §4).

:func:`eq17_section` writes ``delay_tyre_eq17.json`` (the first-lobe Hopf results of both models at
L = 2 and 3 with the model each describes), ``delay_tyre_branches.png`` / ``.json`` (the first lobe,
L = 2 … 10, of both, with l1 along it) and says the finding in the summary.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from shimmy_fmu.analysis import hopf_normal_form
from shimmy_fmu.analysis.branch import hopf_branch
from shimmy_fmu.analysis.results import jsonable


def _plot_branches(b_exact, b_eq17, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for b, style, label in ((b_exact, "r-", "exact window (delay-tyre)"), (b_eq17, "b--", "Eq. (17), fixed window")):
        ax.plot(b.column("V"), b.column("L"), style, label=label)
        bx.plot(b.column("L"), b.column("l1"), style, label=label)
    ax.set_xlabel("V")
    ax.set_ylabel("L")
    ax.set_title("first lobe: the same Hopf curve (same linear part)")
    ax.legend(fontsize=8)
    bx.axhline(0, color="0.6", lw=0.8)
    bx.set_xlabel("L")
    bx.set_ylabel("l1 (q_psi = 1)")
    bx.set_title("l1 > 0 subcritical, < 0 supercritical")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def eq17_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """Eq. (17) against the exact window: criticality of the first lobe, and both branches."""
    files = []
    rows = []
    for L in (2.0, 3.0):
        for name in ("delay-tyre", "delay-tyre-eq17"):
            h = hopf_normal_form(name, "V", 0.215, {"L": L})
            rows.append(h.to_dict())
    (out / "delay_tyre_eq17.json").write_text(json.dumps(jsonable({"first_lobe_hopf": rows}), indent=2))
    files.append(out / "delay_tyre_eq17.json")
    txt = "; ".join(f"L = {r['L']:g}: l1 = {r['l1']:+.4f} {r['criticality']} ({r['model']})" for r in rows)
    say("delay-tyre-eq17 (the paper's printed Eq. 17: contact window held fixed at [-1, 0], cubic truncation) "
        "has the exact model's linear part, hence the same chart, but the opposite criticality on the first "
        f"lobe: {txt}. DDE-BIFTOOL's normal-form extension on Eq. (17) gave -0.731 (L = 2) and -0.766 (L = 3). "
        "The subcritical (exact) result is confirmed by simulating the exact contact memory, the supercritical "
        "one by simulating Eq. (17) (tests/test_delay_tyre_eq17.py).")
    to = 4.0 if quick else 10.0
    bx = hopf_branch("delay-tyre", {"V": 0.2185, "L": 2.0}, "L", to)
    b17 = hopf_branch("delay-tyre-eq17", {"V": 0.2185, "L": 2.0}, "L", to)
    (out / "delay_tyre_branches.json").write_text(json.dumps(jsonable({"exact": bx.to_dict(), "eq17": b17.to_dict()})))
    files.append(out / "delay_tyre_branches.json")
    files.append(_plot_branches(bx, b17, out / "delay_tyre_branches.png"))
    say(f"  first lobe L = 2 ... {to:g} by continuation ({len(bx.points)} points): exact l1 in "
        f"[{min(bx.column('l1')):.4f}, {max(bx.column('l1')):.4f}] (subcritical), Eq. (17) l1 in "
        f"[{min(b17.column('l1')):.4f}, {max(b17.column('l1')):.4f}] (supercritical); special points: "
        + ", ".join(f"{s['kind']} V = {s['V']:.8g}" for s in bx.special_points))
    return files
