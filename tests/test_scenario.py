"""Scenario files and their validation (issue 10 sec. 1): every rule with a scenario that breaks it,
all problems reported at once, each naming FMU, variable and rule; units converted from the FMUs'
own UnitDefinitions; the CLI's one-line errors and exit status 2.

FMUs: the creep tyre (tyre kind) and the caster vehicle (generic) built on the fly into a cache
shared by the harness tests, and "probe", a small C FMU (tests/c_fmu/probe.c) whose closed-form
behaviour (an exact first-order lag) gives known answers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim_common import build_probe, compiler, probe_scenario, scenario_cache, towed

from shimmy_fmu.harness import ScenarioError, load_scenario, run_scenario, validate_scenario

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc/gcc) for the probe test FMU")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return scenario_cache(tmp_path_factory)


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler for the probe FMU")
    d = tmp_path_factory.mktemp("probes")
    return {"m": build_probe(d, "probe_m"), "mm": build_probe(d, "probe_mm", unit_y="mm"),
            "nostate": build_probe(d, "probe_nostate", can_state=False), "dir": d}


def rules(problems, severity=None):
    return {(p.rule, p.fmu + "." + p.variable if p.variable else p.fmu) for p in problems
            if severity is None or p.severity == severity}


# -- form ----------------------------------------------------------------------------------------
def test_load_reports_every_form_problem_at_once(tmp_path):
    """Seven independent mistakes of form give seven problems in one ScenarioError."""
    d = {"fmus": {"car": {"path": "../missing.fmu"},                    # outside the folder and missing
                  "tyre": {"model": "creep-tyre", "path": "x.fmu"},     # both path and model
                  "w": {"model": "no-such-model"}},
         "connections": [["car.vx"], ["tyre.Fy", "car.Fy"]],             # a one-ended connection
         "experiment": {"t_end": 1.0, "step": -1e-3, "algorithm": "newton"},
         "output": {"csv": "../../etc/results.csv"},
         "colour": "red"}
    with pytest.raises(ScenarioError) as ei:
        load_scenario(d, base_dir=tmp_path)
    msgs = [p.message for p in ei.value.problems]
    got = rules(ei.value.problems)
    assert ("path", "car") in got and any("missing.fmu' does not exist (a relative path is taken from the "
                                          "scenario's folder" in m for m in msgs)
    assert ("value", "tyre") in got and any("exactly one of 'path'" in m for m in msgs)
    assert ("value", "w") in got and any("unknown model 'no-such-model'" in m for m in msgs)
    assert any("is not 'fmu.variable'" in m or "is not [" in m for m in msgs)
    assert any("experiment.step" in m for m in msgs) and any("'newton'" in m for m in msgs)
    assert any("output.csv" in m and "inside the output folder" in m for m in msgs)
    assert any("unknown key 'colour'" in m for m in msgs)


def test_fmu_paths_anywhere_relative_or_absolute(tmp_path):
    """Issue 17: a scenario names the user's FMU wherever it lives: '../x.fmu' relative to the
    scenario file, or an absolute path, with no --allow-dir; the path is resolved as written."""
    fmus = tmp_path / "elsewhere" / "fmus"
    fmus.mkdir(parents=True)
    (fmus / "car.fmu").write_bytes(b"PK")
    sdir = tmp_path / "scenarios"
    sdir.mkdir()
    base = "[experiment]\nt_end = 1.0\nstep = 1e-3\n"
    (sdir / "rel.toml").write_text(base + '[fmus.car]\npath = "../elsewhere/fmus/car.fmu"\n')
    (sdir / "abs.toml").write_text(base + f'[fmus.car]\npath = "{fmus / "car.fmu"}"\n')
    for f in ("rel.toml", "abs.toml"):
        s = load_scenario(sdir / f)
        assert s.fmus["car"].path.resolve() == (fmus / "car.fmu").resolve()


def test_bad_toml_and_missing_file_are_one_problem(tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text("[experiment\nt_end = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


# -- couplings -----------------------------------------------------------------------------------
def test_validation_names_every_broken_rule(cache):
    """One scenario breaking each coupling rule: every problem comes back, naming FMU.variable and
    the rule (issue 10 sec. 1 list)."""
    d = towed()
    d["connections"] = [
        ["car.vx", "tyre.vx"],
        ["car.psi", "tyre.vx"],          # fed twice (and rad -> m/s: units)
        ["car.vx", "tyre.Fy"],           # into an output
        ["tyre.vy", "car.Fy"],           # from an input
        ["tyre.Fy", "car.l"],            # into a parameter (N -> m: units too)
        ["tyre.sliding", "car.Mz"],      # Boolean -> Real without cast
        ["car.nope", "tyre.y"],          # unknown variable
        ["zz.a", "tyre.yaw"],            # unknown FMU
    ]
    d["fmus"]["car"]["start"]["foo"] = 1.0     # unknown start name
    d["fmus"]["car"]["start"]["l"] = -0.1      # below min 0
    d["fmus"]["tyre"]["start"]["Fy"] = 1.0     # an output cannot be set
    probs = validate_scenario(load_scenario(d, cache_dir=cache))
    err = rules(probs, "error")
    assert ("fed-twice", "tyre.vx") in err
    assert ("causality", "tyre.Fy") in err and ("causality", "tyre.vy") in err and ("causality", "car.l") in err
    assert ("type", "car.Mz") in err
    assert ("units", "tyre.vx") in err and ("units", "car.l") in err
    assert ("unknown-variable", "car.nope") in err and ("unknown-fmu", "zz.a") in err
    assert ("unknown-variable", "car.foo") in err and ("start", "car.l") in err and ("start", "tyre.Fy") in err
    warn = rules(probs, "warning")
    # tyre.yaw_rate is not connected at all: a warning naming the start value it keeps
    assert ("unconnected", "tyre.yaw_rate") in warn
    msg = next(p.message for p in probs if p.rule == "unconnected" and p.variable == "yaw_rate")
    assert "start value 0.0" in msg
    p = next(p for p in probs if p.rule == "causality" and p.variable == "l")
    assert "never by a connection" in p.message
    with pytest.raises(ScenarioError) as ei:
        run_scenario(load_scenario(d, cache_dir=cache))
    assert len(ei.value.problems) == len(probs)


def test_cast_allows_boolean_into_real_only_when_stated(cache):
    d = towed()
    d["connections"] = [c for c in d["connections"] if c[1] != "car.Mz"] + [
        {"from": "tyre.sliding", "to": "car.Mz", "cast": True}]
    probs = validate_scenario(load_scenario(d, cache_dir=cache))
    assert not [p for p in probs if p.severity == "error"], probs


@needs_cc
def test_mm_output_into_m_input_is_converted(probes):
    """probe_mm's output y is declared in mm (BaseUnit m=1, factor 0.001), probe_m's input u in m:
    validation says it converts, and the value b receives is exactly 0.001 * a.y of the previous
    communication point (Jacobi).  With a's input u = 1 (its start), a.y = 1 - exp(-t/tau)
    exactly (the probe steps the lag exactly; tau = 0.1): the known answer the samples meet to
    rounding."""
    d = probe_scenario(probes["mm"], probes["m"], [["a.y", "b.u"]], start_a={"u": 1.0})
    d["record"] = ["a.y", "b.u"]
    s = load_scenario(d, base_dir=probes["dir"])
    probs = validate_scenario(s)
    conv = [p for p in probs if p.rule == "units"]
    assert len(conv) == 1 and conv[0].severity == "warning" and "converted from 'mm' to 'm'" in conv[0].message
    r = run_scenario(s)
    t = r.time
    assert np.allclose(r["a.y"], 1 - np.exp(-t / 0.1), rtol=0, atol=1e-14)
    assert np.allclose(r["b.u"][1:], 0.001 * r["a.y"][:-1], rtol=1e-15, atol=0)


def _repack(src: Path, dest: Path, unit_y: str, unit_def: str) -> Path:
    """A copy of the probe FMU whose output y (and x0) is in ``unit_y`` defined by ``unit_def``
    (a <Unit> element, or "" to leave it out of UnitDefinitions): a modelDescription as other tools
    write it, not generated by this project."""
    import re
    import zipfile
    with zipfile.ZipFile(src) as z:
        items = {i.filename: z.read(i.filename) for i in z.infolist()}
    md = items["modelDescription.xml"].decode()
    md = md.replace('<Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>', unit_def)
    md = re.sub(r'(name="(?:y|x0)"[^>]*><Real unit=")[^"]*"', lambda m: m.group(1) + unit_y + '"', md)
    items["modelDescription.xml"] = md.encode()
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in items.items():
            z.writestr(n, b)
    return dest


@needs_cc
@pytest.mark.parametrize("case", ["bare-rad", "rad-not-listed", "deg-factor", "mm-into-m", "deg-undeclared"])
def test_units_rules_with_foreign_fmus(probes, cache, tmp_path, case):
    """Issue 17 item 4: units with the same name are the same unit; a conversion only when both
    sides declare a BaseUnit and they differ; different names without BaseUnits are passed
    unchanged with a warning; each connection says which rule applied (plan and run
    ``extra["units"]``).  The foreign FMU is the C probe with a hand-edited modelDescription; the
    other side is our creep tyre (inputs y in m and yaw in rad, both with BaseUnits).  Known answer
    (Jacobi; probe: a.y = 1 − exp(−t/τ) exactly with u = 1, τ = 0.1): the tyre's input receives
    factor × a.y of the previous communication point: 1 for the same name, π/180 for degrees
    (BaseUnit rad=1 factor=0.017453292519943295), 1e-3 for mm."""
    import math
    unit_y, unit_def, dst, rule, kind, factor = {
        "bare-rad": ("rad", '<Unit name="rad"/>', "yaw", "same-name", "same", 1.0),
        "rad-not-listed": ("rad", "", "yaw", "same-name", "same", 1.0),
        "deg-factor": ("deg", '<Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>', "yaw",
                       "base-units", "convert", math.pi / 180),
        "mm-into-m": ("mm", '<Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>', "y", "base-units",
                      "convert", 1e-3),
        "deg-undeclared": ("deg", '<Unit name="deg"/>', "yaw", "undeclared", "unknown", 1.0),
    }[case]
    fmu = _repack(probes["m"], tmp_path / f"probe_{case.replace('-', '_')}.fmu", unit_y, unit_def)
    d = probe_scenario(fmu, start_a={"u": 1.0})
    d["fmus"]["tyre"] = {"model": "creep-tyre", "kind": "tyre", "params": {"a": 0.05, "sigma": 0.15}}
    d["fmus"]["tyre"]["start"] = {"vx": 1.0}
    d["connections"] = [["a.y", f"tyre.{dst}"]]
    d["record"] = ["a.y", f"tyre.{dst}"]
    s = load_scenario(d, cache_dir=cache)
    probs = validate_scenario(s)
    assert not [p for p in probs if p.severity == "error"], probs
    units = s._info["plan"]["units"]
    assert len(units) == 1 and units[0]["rule"] == rule and units[0]["kind"] == kind, units
    msgs = [p.message for p in probs if p.rule == "units"]
    if kind == "convert":
        assert len(msgs) == 1 and "rule base-units" in msgs[0] and f"to '{'rad' if dst == 'yaw' else 'm'}'" in msgs[0]
    elif kind == "unknown":
        assert len(msgs) == 1 and "passed unchanged (rule undeclared)" in msgs[0]
    else:
        assert not msgs
    r = run_scenario(s)
    assert r.extra["units"] == units
    assert np.allclose(r["a.y"], 1 - np.exp(-r.time / 0.1), rtol=0, atol=1e-14)
    assert np.allclose(r[f"tyre.{dst}"][1:], factor * r["a.y"][:-1], rtol=1e-15, atol=0)


@needs_cc
def test_incompatible_units_are_an_error(probes, cache):
    d = probe_scenario(probes["m"])
    d["fmus"]["car"] = {"model": "caster-vehicle"}
    d["connections"] = [["a.y", "car.Fy"]]        # m -> N
    probs = validate_scenario(load_scenario(d, base_dir=probes["dir"], cache_dir=cache))
    p = [p for p in probs if p.rule == "units"]
    assert len(p) == 1 and p[0].severity == "error" and "'m' (m) cannot be converted to 'N' (kg.m.s-2)" in p[0].message


@needs_cc
def test_algebraic_loop_is_named(probes):
    """probe's z = gain * u has direct feedthrough (ModelStructure dependencies="1"), y does not:
    a.z -> b.u, b.z -> a.u is an algebraic loop, named variable by variable; a.y -> b.u, b.y -> a.u
    is not."""
    d = probe_scenario(probes["m"], probes["m"], [["a.z", "b.u"], ["b.z", "a.u"]])
    probs = validate_scenario(load_scenario(d, base_dir=probes["dir"]))
    loops = [p for p in probs if p.rule == "algebraic-loop"]
    assert len(loops) == 1
    assert "a.u -> a.z -> b.u -> b.z -> a.u" in loops[0].message
    d = probe_scenario(probes["m"], probes["m"], [["a.y", "b.u"], ["b.y", "a.u"]])
    assert not [p for p in validate_scenario(load_scenario(d, base_dir=probes["dir"])) if p.rule == "algebraic-loop"]
    d = probe_scenario(probes["m"], probes["m"], [["a.z", "b.u"], ["b.z", "a.u"]], algorithm="iterative")
    assert not [p for p in validate_scenario(load_scenario(d, base_dir=probes["dir"])) if p.rule == "algebraic-loop"]


@needs_cc
def test_iterative_needs_state_rollback(probes):
    d = probe_scenario(probes["nostate"], probes["m"], [["a.y", "b.u"], ["b.y", "a.u"]], algorithm="iterative")
    probs = validate_scenario(load_scenario(d, base_dir=probes["dir"]))
    p = [p for p in probs if p.rule == "capability"]
    assert len(p) == 1 and p[0].fmu == "a" and "canGetAndSetFMUstate=false" in p[0].message


def test_overrides_set_start_values_and_unknown_names_fail(cache):
    s = load_scenario(towed(), overrides={"car.l": 0.21, "tyre.kappa": 500.0}, cache_dir=cache)
    assert s.fmus["car"].start["l"] == 0.21 and s.fmus["tyre"].start["kappa"] == 500.0
    with pytest.raises(ScenarioError, match="no FMU 'truck'"):
        load_scenario(towed(), overrides={"truck.l": 1.0})


def test_example_scenarios_validate_and_run(cache):
    """Every scenario in examples/scenarios/ loads and validates without errors, and runs (cut to
    20 ms) to its end."""
    import tomllib

    files = sorted((ROOT / "examples" / "scenarios").glob("*.toml"))
    assert len(files) >= 3
    for f in files:
        s = load_scenario(f, cache_dir=cache)
        errs = [p for p in validate_scenario(s) if p.severity == "error"]
        assert not errs, (f.name, errs)
        d = tomllib.loads(f.read_text())
        d["experiment"]["t_end"] = 0.02
        d["experiment"].pop("output_interval", None)
        r = run_scenario(load_scenario(d, base_dir=f.parent, cache_dir=cache))
        assert r.status in ("ok", "warning") and r.time[-1] == pytest.approx(0.02), (f.name, r.message)


@needs_cc
def test_runtime_native_and_auto_run_the_pythonfmu_numbers(cache):
    """``runtime = "native"`` (and ``"auto"`` where a compiler is found) builds the native C FMU of a
    declaration: no Python in its binaries, and the co-simulation gives the pythonfmu FMUs' numbers bit for
    bit (the two runtimes are one spec, one generated C, one integrator: tests/test_native_fmu.py); a bad
    runtime, stepper "python" with the native runtime, and a runtime for an FMU file are problems of form."""
    import zipfile

    runs = {}
    for rt in ("pythonfmu", "native", "auto"):
        d = towed(t_end=0.05)
        for f in d["fmus"].values():
            f["runtime"] = rt
        s = load_scenario(d, cache_dir=cache)
        r = run_scenario(s)
        assert r.status == "ok", (rt, r.message)
        runs[rt] = r
        if rt != "pythonfmu":
            for name in ("car", "tyre"):
                names = zipfile.ZipFile(s._info["fmus"][name].path).namelist()
                assert not any("pythonfmu" in n or n.endswith(".py") for n in names), (rt, name)
    for rt in ("native", "auto"):
        for k in ("car.psi", "car.Omega", "tyre.Fy"):
            assert np.array_equal(runs[rt][k], runs["pythonfmu"][k]), (rt, k)
    for bad, msg in (({"runtime": "fortran"}, "runtime 'fortran' is not one of pythonfmu, native, auto"),
                     ({"runtime": "native", "stepper": "python"}, "stepper 'python' needs runtime 'pythonfmu'"),
                     ({"path": "x.fmu", "runtime": "native"}, "'runtime' belong to FMUs built from 'model'")):
        d = towed()
        if "path" in bad:                 # a file FMU: built elsewhere, no runtime to choose
            d["fmus"]["tyre"] = bad
        else:
            d["fmus"]["tyre"].update(bad)
        with pytest.raises(ScenarioError, match=msg):
            load_scenario(d)


# -- CLI -----------------------------------------------------------------------------------------
def _cli(args, cache):
    # cwd away from the repository root: there `python -m` would import the source tree's
    # shimmy_fmu/, which lacks the package-dir mapped sub-packages of the installed one
    env = dict(os.environ, SHIMMY_FMU_CACHE=str(cache))
    cache.mkdir(parents=True, exist_ok=True)
    return subprocess.run([sys.executable, "-m", "shimmy_fmu.cli", *args], capture_output=True, text=True, env=env,
                          cwd=cache)


def test_cli_prints_every_problem_one_line_each_and_exits_2(tmp_path, cache):
    d = towed()
    d["connections"].append(["car.psi", "tyre.vx"])   # fed twice + units
    d["connections"].append(["tyre.Fy", "car.l"])     # causality + units
    f = tmp_path / "bad.toml"
    f.write_text(_toml(d))
    s = load_scenario(f, cache_dir=cache)
    expected = validate_scenario(s)
    r = _cli(["cosim", str(f), "--out", str(tmp_path / "o")], cache)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == len(expected)
    assert all(line.startswith("shimmy-fmu: error: ") or line.startswith("shimmy-fmu: warning: ") for line in lines)
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()


def test_cli_bad_input_is_one_line(tmp_path, cache):
    for args in (["cosim", str(tmp_path / "none.toml"), "--out", str(tmp_path)],
                 ["cosim", str(ROOT / "examples" / "scenarios" / "creep_tyre_on_caster.toml"), "--out", str(tmp_path),
                  "--set", "car.l=abc"],
                 ["cosim", str(ROOT / "examples" / "scenarios" / "creep_tyre_on_caster.toml"), "--out", str(tmp_path),
                  "--set", "l=0.2"]):
        r = _cli(args, cache)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stderr.startswith("shimmy-fmu: error: ")


def test_cli_runs_a_scenario_with_json(tmp_path, cache):
    d = towed(t_end=0.02)
    f = tmp_path / "ok.toml"
    f.write_text(_toml(d))
    r = _cli(["cosim", str(f), "--out", str(tmp_path / "o"), "--json", "--set", "car.l=0.15"], cache)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {"status", "warnings", "csv", "steps", "wall_s"} <= set(out)
    assert out["steps"] == 200 and out["status"] in ("ok", "warning")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["steps"] == 200 and (tmp_path / "o" / "time_histories.png").stat().st_size > 1000
    data = np.loadtxt(out["csv"], delimiter=",", skiprows=1)
    assert data.shape == (201, 4)


def test_boundary_json_into_a_closed_pipe_is_quiet(tmp_path):
    """``shimmy-fmu boundary ... --json | head -1``: no BrokenPipeError traceback."""
    cmd = (f"{sys.executable} -m shimmy_fmu.cli boundary creep-tyre --vary l --range 0.1:0.5 --json | head -c 1")
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=tmp_path)
    assert r.stdout == "{" and "BrokenPipe" not in r.stderr and "Traceback" not in r.stderr, r.stderr


def _toml(d: dict) -> str:
    """A scenario dict as TOML (strings, numbers, lists, one level of tables)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)
    lines = [f"{k} = {val(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict) and k != "fmus":
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(x)}" for kk, x in v.items()]
    for name, spec in d.get("fmus", {}).items():
        lines.append(f"[fmus.{name}]")
        lines += [f"{kk} = {val(x)}" for kk, x in spec.items()]
    return "\n".join(lines) + "\n"


def test_a_declaration_parameter_that_is_no_fmu_variable_goes_to_the_build(cache):
    """The tyre FMU of creep-tyre has no variable 'l' (the caster length belongs to the vehicle), but
    the declaration has that parameter: a start value for it is passed to build_fmu, not reported
    as an unknown variable.  The build's ``parameters`` list only what the FMU has (issue 10: a tyre
    FMU listed the caster's l, v, I_A), so 'l' is not among them."""
    import json

    s = load_scenario(towed(), overrides={"tyre.l": 0.3}, cache_dir=cache)
    probs = validate_scenario(s)
    assert not [p for p in probs if p.severity == "error"], probs
    info = s._info["fmus"]["tyre"]
    assert "l" not in info.vars and "l" not in info.start
    built = json.loads((info.path.parent / "build.json").read_text())
    assert built["parameters"] and not {"l", "v", "I_A"} & set(built["parameters"])
