"""`build --kind tyre` lists only the parameters the tyre FMU has (issue 10: it listed l, v, I_A)."""

import json
import subprocess
import sys

from fmpy import read_model_description


def test_tyre_build_lists_only_the_fmus_parameters(tmp_path):
    """The parameters reported by the build are exactly the Real parameters of the FMU's model
    description (read by fmpy, an independent reader), minus the integrator/resolution settings."""
    r = subprocess.run([sys.executable, "-m", "shimmy_fmu.cli", "build", "delay-tyre", "--kind", "tyre",
                        "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)  # not the checkout: its shimmy_fmu/ folder would shadow the installed package
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    md = read_model_description(d["fmu"])
    fmu_params = {v.name for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"}
    assert set(d["parameters"]) == {"a", "c"}
    assert set(d["parameters"]) <= fmu_params
    assert not {"l", "v", "I_A"} & fmu_params


def test_build_with_a_relative_out_dir(tmp_path, monkeypatch):
    """``build_fmu(..., out_dir="out/fmu")`` (the README's own call) puts the FMU under the current
    directory, for both runtimes (pythonfmu builds in a temporary folder: a relative path was
    resolved there and the build failed)."""
    from shimmy_fmu.fmu_build import build_fmu

    monkeypatch.chdir(tmp_path)
    for runtime in ("pythonfmu", "native"):
        r = build_fmu("creep-tyre", {}, kind="tyre", out_dir="out/fmu", runtime=runtime)
        fmu = tmp_path / "out" / "fmu" / "shimmy_creep_tyre_tyre.fmu"
        assert fmu.is_file(), (runtime, r)
        assert read_model_description(str(fmu)).coSimulation.modelIdentifier == "shimmy_creep_tyre_tyre"
        fmu.unlink()
