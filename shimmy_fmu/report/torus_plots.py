"""Plot of the quasi-periodic motion near P (:class:`shimmy_fmu.analysis.torus.TorusStudy`) and the
demo section that writes it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable


def plot_torus(study, path: str | Path) -> Path:
    """PNG with the time history of ψ (last 60 s), the spectrum of ψ (second half) with P's two Hopf
    frequencies marked, and the Poincaré section (ψ = 0 upwards: return map of Ω)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(15, 4.2))
    sel = study.t >= study.t[-1] - 60
    ax.plot(study.t[sel], study.psi[sel], "k-", lw=0.7)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("psi [rad]")
    ax.set_title(f"{study.model} at V = {study.parameters['V']:.5g}, L = {study.parameters['L']:.5g}")
    m = study.freq < 4
    bx.semilogy(study.freq[m], np.maximum(study.amplitude[m], 1e-12), "b-", lw=0.8)
    for k, c in (("omega1_over_alpha", "r"), ("omega2_over_alpha", "g")):
        bx.axvline(study.P[k], color=c, ls=":", lw=1, label=f"Hopf frequency at P: {study.P[k]:.4f}")
    bx.set_xlabel("omega / alpha")
    bx.set_ylabel("amplitude of psi [rad]")
    bx.set_title("spectrum (second half, Hann window)")
    bx.legend(fontsize=8)
    if len(study.section):
        cx.plot(study.section[:, 0], study.section[:, 1], "k.", ms=2)
    cx.set_xlabel("Omega_k [rad/s]")
    cx.set_ylabel("Omega_k+1 [rad/s]")
    cx.set_title("Poincare section psi = 0 upwards: return map of Omega")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def torus_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """Demo section: the torus just past P (exact delay tyre), plot and JSON."""
    from shimmy_fmu.analysis.results import jsonable
    from shimmy_fmu.analysis.torus import torus_study

    st = torus_study(t_end=200.0 if quick else 600.0)
    files = [plot_torus(st, out / "delay_tyre_torus.png")]
    (out / "delay_tyre_torus.json").write_text(json.dumps(jsonable(st.to_dict()), indent=2))
    files.append(out / "delay_tyre_torus.json")
    pk = ", ".join(f"{w:.4f} ({a:.2g})" for w, a in st.peaks[:5])
    say(f"  quasi-periodic motion just past P (V = {st.parameters['V']:.6g}, L = {st.parameters['L']:.6g}, "
        f"{st.extra['unstable_roots']} unstable roots), exact contact memory, {st.extra['t_end']:g} s: spectral "
        f"peaks of psi at omega/alpha = {pk} (relative amplitude); the Hopf frequencies at P are "
        f"{st.P['omega1_over_alpha']:.4f} and {st.P['omega2_over_alpha']:.4f}; {st.status}")
    return files
