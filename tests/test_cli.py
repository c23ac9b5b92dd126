"""The command line: JSON contracts of the verbs, and bad input -> one line on stderr, exit 2.

Expected numbers come from the closed form of Eq. (3) (l_cr = R sqrt(3 m_w/(2 m_c)) = 0.15 m for
the defaults m_c = 2, m_w = 3, R = 0.1) and from the paper's claim of a subcritical Hopf."""

import json
import os
import subprocess
import sys

import pytest

from shimmy_fmu.cli import main

from known_answers import rigid_wheel_l_cr

L_CR = rigid_wheel_l_cr(R=0.1, m_w=3.0, m_c=2.0)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_models_json(capsys):
    code, out, _ = run(capsys, "models", "--json")
    assert code == 0
    data = json.loads(out)
    rw = next(d for d in data if d["name"] == "rigid-wheel")
    assert {"name", "description", "parameters", "states", "inputs", "outputs"} <= set(rw)
    p = next(p for p in rw["parameters"] if p["name"] == "l")
    assert {"name", "unit", "default", "min", "max", "description"} <= set(p) and p["unit"] == "m"


def test_models_text(capsys):
    code, out, _ = run(capsys, "models")
    assert code == 0 and "rigid-wheel" in out and "parameter l" in out


def test_stability_json(capsys):
    code, out, _ = run(capsys, "stability", "rigid-wheel", "-p", "l=0.1", "--json")
    d = json.loads(out)
    assert code == 0 and d["model"] == "rigid-wheel" and d["parameters"]["l"] == 0.1
    assert d["stable"] is False and d["unstable_count"] == 2
    re = [z[0] for z in d["eigenvalues"]]
    assert re == sorted(re, reverse=True)


def test_boundary_json(capsys):
    code, out, _ = run(capsys, "boundary", "rigid-wheel", "--vary", "l", "--range", "0.05:0.5", "--json")
    d = json.loads(out)
    assert code == 0 and len(d["crossings"]) == 1
    c = d["crossings"][0]
    assert c["value"] == pytest.approx(L_CR, rel=1e-10)
    assert c["kind"] == "hopf" and c["direction"] == "stabilizing" and c["omega"] > 0


def test_hopf_json(capsys):
    code, out, _ = run(capsys, "hopf", "rigid-wheel", "--vary", "l", "--near", "0.16", "--json")
    d = json.loads(out)
    assert code == 0
    assert d["value"] == pytest.approx(L_CR, rel=1e-10)
    assert d["criticality"] == "subcritical" and d["l1"] > 0 and d["cycle_side"] == "above"
    assert d["amplitude_coefficient"] > 0 and "normalisation" in d


def test_chart_png_and_json(capsys, tmp_path):
    png, js = tmp_path / "c.png", tmp_path / "c.json"
    assert run(capsys, "chart", "rigid-wheel", "--x", "v=0.1:5:12", "--y", "l=0.05:0.3:10", "-p", "d_psi=0.1",
               "--out", str(png))[0] == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert run(capsys, "chart", "rigid-wheel", "--x", "v=0.1:5:12", "--y", "l=0.05:0.3:10", "--out", str(js))[0] == 0
    d = json.loads(js.read_text())
    assert len(d["x"]["values"]) == 12 and len(d["unstable_count"]) == 10
    # undamped: unstable exactly below l_cr (Eq. 3), whatever v
    for i, l in enumerate(d["y"]["values"]):
        assert all((n == 2) == (l < L_CR) for n in d["unstable_count"][i])


@pytest.mark.parametrize("argv,needle", [
    (["stability", "no-such-model"], "unknown model 'no-such-model'"),
    (["stability", "rigid-wheel", "-p", "zzz=1"], "'zzz' is not a parameter of model rigid-wheel"),
    (["stability", "rigid-wheel", "-p", "l=-1"], "parameter 'l' = -1 is outside (0, 10]"),
    (["stability", "rigid-wheel", "-p", "l"], "parameter 'l' is not NAME=VALUE"),
    (["stability", "rigid-wheel", "-p", "l=abc"], "is not a number"),
    (["boundary", "rigid-wheel", "--vary", "l", "--range", "0.5"], "--range '0.5' is not LO:HI"),
    (["boundary", "rigid-wheel", "--vary", "l", "--range", "0.5:0.1"], "need LO < HI"),
    (["boundary", "rigid-wheel", "--vary", "nope", "--range", "0.1:0.5"], "'nope' is not a parameter"),
    (["hopf", "rigid-wheel", "--vary", "l", "--near", "0.5"], "no Hopf point of 'l'"),
    (["chart", "rigid-wheel", "--x", "v=0:1", "--y", "l=0.1:0.2:3", "--out", "{tmp}/x.png"], "is not NAME=LO:HI:N"),
    (["chart", "rigid-wheel", "--x", "v=0.1:1:3", "--y", "l=0.1:0.2:3", "--out", "{tmp}/x.txt"], "must end in .png or .json"),
    (["build", "rigid-wheel", "--kind", "tire", "--out", "{tmp}/fmu"], "FMU kind 'tire' is not known; kinds: "
     "towed-wheel, tyre, generic"),
    (["build", "rigid-wheel", "--kind", "tyre", "--out", "{tmp}/fmu"], "model rigid-wheel has no FMU of kind 'tyre'"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, argv, needle):
    code, _, err = run(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not list(tmp_path.iterdir())            # bad input writes nothing


def test_usage_error_one_line_exit_2(capsys):
    """argparse's own errors (missing argument) are also one line with exit status 2."""
    with pytest.raises(SystemExit) as exc:
        main(["stability"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert "the following arguments are required: model" in err and len(err.strip().splitlines()) == 1


def test_console_script_exit_status(tmp_path):
    """The installed entry point exits 2 with one stderr line and no traceback on bad input
    (run from an empty folder so the installed package is the one imported)."""
    r = subprocess.run([sys.executable, "-m", "shimmy_fmu.cli", "stability", "rigid-wheel", "-p", "v=-3"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().startswith("shimmy-fmu: error: parameter 'v' = -3 is outside (0, 500]")
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


_DEMO_THREADS_CHILD = r"""
import json, os, sys, types
fake = types.ModuleType("shimmy_fmu.report.demo")        # the demo itself is not run: what it would see
def run_demo(out, **kw):
    print(json.dumps({v: os.environ.get(v) for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}))
    return []
fake.run_demo = run_demo
sys.modules["shimmy_fmu.report.demo"] = fake
from shimmy_fmu.cli import main
main(["demo", "--out", sys.argv[1], "--json"])
"""


@pytest.mark.parametrize("preset", [None, "3"])
def test_demo_gives_its_processes_one_blas_thread_unless_set(tmp_path, preset):
    """`shimmy-fmu demo` runs one process per core, so it sets OPENBLAS/OMP/MKL_NUM_THREADS=1 before numpy
    loads (shimmy_fmu/cli/demo.py); a value set by the user is kept.  In a child whose environment has none of
    them (or OPENBLAS_NUM_THREADS=3), with the demo's run replaced by a probe of what it would see."""
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    r = subprocess.run([sys.executable, "-c", _DEMO_THREADS_CHILD, str(tmp_path)], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout.splitlines()[0])
    assert seen == {"OPENBLAS_NUM_THREADS": preset or "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def test_demo_writes_outputs(capsys, tmp_path):
    code, out, _ = run(capsys, "demo", "--quick", "--out", str(tmp_path))
    assert code == 0
    for name in ("rigid_wheel_chart.png", "rigid_wheel_chart.json", "rigid_wheel_hopf.json", "summary.txt",
                 "creep_tyre_chart.png", "creep_tyre_hopf.json", "delay_tyre_chart.png", "delay_tyre_codim2.json"):
        assert (tmp_path / name).exists(), name
    hopf = json.loads((tmp_path / "rigid_wheel_hopf.json").read_text())["hopf"]
    assert hopf["value"] == pytest.approx(L_CR, rel=1e-10) and hopf["criticality"] == "subcritical"
    assert "subcritical" in (tmp_path / "summary.txt").read_text()
    # the paper's double-Hopf point P (V = 0.1319, Sec. 5) is among the listed points
    pts = json.loads((tmp_path / "delay_tyre_codim2.json").read_text())["points"]
    assert any(abs(p["V"] - 0.1319) < 5e-4 for p in pts)
    # the co-simulated landing gear (issue 10 sec. 8): take-off CSV, verdict, figure beside the chart
    for name in ("take_off/results.csv", "take_off/summary.json", "verdict.json", "landing_gear.png"):
        assert (tmp_path / "landing_gear" / name).exists(), name
    assert json.loads((tmp_path / "landing_gear" / "verdict.json").read_text())["onset"] is not None
    for model in ("rigid-wheel", "creep-tyre", "delay-tyre"):      # the stability reports (HTML, MD, JSON)
        for f in ("index.html", "report.md", "report.json"):
            assert (tmp_path / "reports" / model / f).exists(), (model, f)
