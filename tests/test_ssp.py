"""SSP 1.0 export and import (issue 10 sec. 4): the archive's structure, a round trip through the
importer, unsafe archives refused, and an independent master (libcosimpy: OSP's libcosim, its own
SSP loader and its own fixed-step Jacobi algorithm) running the exported file."""

from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cosim_common import build_probe, compiler, probe_scenario, scenario_cache, towed

from shimmy_fmu.harness import ScenarioError, load_scenario, run_scenario
from shimmy_fmu.harness.ssp import SSD, SSC, SSV, export_ssp

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc/gcc) for the probe test FMU")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return scenario_cache(tmp_path_factory)


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler for the probe FMU")
    d = tmp_path_factory.mktemp("ssp_probes")
    return {"m": build_probe(d, "probe_m"), "mm": build_probe(d, "probe_mm", unit_y="mm"), "dir": d}


def _probe_loop(probes):
    """probe_mm (output y in mm) -> probe_m (input u in m) -> back: a converted connection."""
    d = probe_scenario(probes["mm"], probes["m"], [["a.y", "b.u"], ["b.y", "a.u"]], start_a={"x0": 1000.0},
                       start_b={"tau": 0.05})
    d["record"] = ["a.y", "b.y"]
    return load_scenario(d, base_dir=probes["dir"])


@needs_cc
def test_export_writes_components_connectors_units_connections_and_ssv(probes, tmp_path):
    s = _probe_loop(probes)
    out = export_ssp(s, tmp_path / "loop.ssp")
    with zipfile.ZipFile(out["ssp"]) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/a.fmu", "resources/b.fmu", "resources/a.ssv",
                "resources/b.ssv"} <= names
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        ssv = ET.fromstring(z.read("resources/a.ssv"))
    comps = {c.get("name"): c for c in root.iter(f"{{{SSD}}}Component")}
    assert set(comps) == {"a", "b"} and comps["a"].get("source") == "resources/a.fmu"
    conn = {c.get("name"): c for c in comps["a"].iter(f"{{{SSD}}}Connector")}
    assert conn["y"].get("kind") == "output" and conn["y"].find(f"{{{SSC}}}Real").get("unit") == "mm"
    assert conn["u"].get("kind") == "input" and conn["x0"].get("kind") == "parameter"
    cs = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
          for c in root.iter(f"{{{SSD}}}Connection")]
    assert cs == [("a", "y", "b", "u"), ("b", "y", "a", "u")]        # component to component only
    lt = next(root.iter(f"{{{SSD}}}Connection")).find(f"{{{SSC}}}LinearTransformation")
    assert float(lt.get("factor")) == pytest.approx(1e-3, rel=1e-15)
    units = {u.get("name"): u for u in root.iter(f"{{{SSC}}}Unit")}
    assert units["mm"].find(f"{{{SSC}}}BaseUnit").get("factor") == "0.001"
    pars = {p.get("name"): float(p.find(f"{{{SSV}}}Real").get("value")) for p in ssv.iter(f"{{{SSV}}}Parameter")}
    assert pars == {"x0": 1000.0}


@needs_cc
def test_imported_ssp_runs_like_the_scenario(probes, tmp_path, cache):
    """Export then import: the same FMUs, values, connections and experiment, so the same numbers."""
    s = _probe_loop(probes)
    r0 = run_scenario(s)
    path = export_ssp(s, tmp_path / "loop.ssp")["ssp"]
    r1 = run_scenario(load_scenario(path, cache_dir=cache))
    assert r1.extra["algorithm"] == "jacobi" and r1.steps == r0.steps
    for k in ("a.y", "b.y"):
        assert np.array_equal(r0[k], r1[k]), k


def _libcosim(path, h, n, wanted):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(path), step_size=int(round(h * 1e9)))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vr = {k: {v.name.decode(): v.reference for v in ex.slave_variables(idx[k])} for k in idx}
    out = []
    for _ in range(n):
        ex.step()
        out.append([obs.last_real_values(idx[f], [vr[f][v]])[0] for f, v in (w.split(".") for w in wanted)])
    return np.array(out)


@needs_cc
def test_exported_ssp_runs_in_libcosim_and_agrees_with_jacobi(probes, tmp_path):
    """libcosim loads the exported .ssp with its own SSP parser (parameter bindings from the .ssv,
    the mm -> m LinearTransformation of the connection) and steps it with its fixed-step algorithm,
    in which every FMU reads the outputs of the previous communication point: the harness's
    Jacobi run at the same step must agree to 1e-9 (relative to the signal; the probes step their
    lag exactly, so both hosts compute the same arithmetic and agree far closer)."""
    s = _probe_loop(probes)
    r = run_scenario(s)
    path = export_ssp(s, tmp_path / "loop.ssp")["ssp"]
    lc = _libcosim(path, 0.01, r.steps, ["a.y", "b.y"])
    for j, k in enumerate(("a.y", "b.y")):
        scale = np.max(np.abs(r[k]))
        assert np.max(np.abs(lc[:, j] - r[k][1:])) <= 1e-9 * scale, k


def test_towed_wheel_ssp_runs_in_libcosim(tmp_path, cache):
    """The towed wheel (creep tyre on caster, both our FMUs) exported to SSP runs in libcosim with the
    start values of the .ssv (l = 0.21, psi(0) = 0.002) and agrees with the harness's Jacobi run at
    the same step (1 ms, 300 steps, through the growth that Jacobi's delay causes and into tyre
    saturation) to 1e-9 relative.  Both hosts leave the stop time undefined: our FMUs plan their
    internal steps towards a declared stop time, which alone moves their numbers at the 1e-8
    (integrator tolerance) level."""
    s = load_scenario(towed("jacobi", 1e-3, 0.3, l=0.21, psi0=0.002), cache_dir=cache)
    r = run_scenario(s)
    path = export_ssp(s, tmp_path / "towed.ssp")["ssp"]
    lc = _libcosim(path, 1e-3, 300, ["car.psi", "car.Omega", "tyre.Fy"])
    for j, k in enumerate(("car.psi", "car.Omega", "tyre.Fy")):
        scale = np.max(np.abs(r[k]))
        assert np.max(np.abs(lc[:, j] - r[k][1:])) <= 1e-9 * scale, k


def _zip(path, members: dict):
    with zipfile.ZipFile(path, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return path


_SSD_OK = (f'<ssd:SystemStructureDescription xmlns:ssd="{SSD}" version="1.0" name="x"><ssd:System name="s">'
           '<ssd:Elements><ssd:Component name="a" source="resources/a.fmu"/></ssd:Elements>'
           '<ssd:Connections><ssd:Connection startConnector="in" endElement="a" endConnector="u"/></ssd:Connections>'
           '</ssd:System></ssd:SystemStructureDescription>')


def test_unsafe_or_unsupported_archives_are_refused(tmp_path, cache):
    """Members escaping the archive, XML with entities, connections to system-level connectors, a
    missing step: each is one named problem, nothing is extracted outside the cache."""
    cases = {
        "escape.ssp": ({"SystemStructure.ssd": _SSD_OK, "../evil.fmu": b"x"}, "escapes the archive"),
        "entity.ssp": ({"SystemStructure.ssd": '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "b">]>' + _SSD_OK},
                       "DOCTYPE or entities"),
        "syslevel.ssp": ({"SystemStructure.ssd": _SSD_OK, "resources/a.fmu": b"x"}, "system-level connector"),
        "nostep.ssp": ({"SystemStructure.ssd": _SSD_OK, "resources/a.fmu": b"x"}, "no communication step"),
        "notzip.ssp": (None, "not a readable SSP"),
    }
    for name, (members, text) in cases.items():
        p = tmp_path / name
        if members is None:
            p.write_text("hello")
        else:
            _zip(p, members)
        with pytest.raises(ScenarioError, match=text):
            load_scenario(p, cache_dir=cache)
    assert not (tmp_path.parent / "evil.fmu").exists()


@needs_cc
def test_cli_exports_and_runs_an_ssp(probes, tmp_path, cache):
    """``shimmy-fmu cosim S.toml --export-ssp F.ssp`` then ``shimmy-fmu cosim F.ssp --out DIR --json``."""
    import json
    import os
    import shutil
    import subprocess
    import sys

    shutil.copy(probes["mm"], tmp_path / "a.fmu")
    shutil.copy(probes["m"], tmp_path / "b.fmu")
    (tmp_path / "s.toml").write_text(
        'connections = [["a.y", "b.u"], ["b.y", "a.u"]]\nrecord = ["a.y", "b.y"]\n'
        '[experiment]\nt_end = 0.3\nstep = 0.01\nalgorithm = "jacobi"\n'
        '[fmus.a]\npath = "a.fmu"\nstart = { x0 = 1000.0 }\n[fmus.b]\npath = "b.fmu"\nstart = { tau = 0.05 }\n')
    env = dict(os.environ, SHIMMY_FMU_CACHE=str(cache))
    cmd = [sys.executable, "-m", "shimmy_fmu.cli", "cosim"]
    r = subprocess.run(cmd + [str(tmp_path / "s.toml"), "--export-ssp", str(tmp_path / "f.ssp")], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "f.ssp").is_file(), r.stderr
    r = subprocess.run(cmd + [str(tmp_path / "f.ssp"), "--out", str(tmp_path / "o"), "--json"], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 30 and out["status"] == "warning"      # the mm -> m conversion is said
    assert any("converted from 'mm' to 'm'" in w for w in out["warnings"])
