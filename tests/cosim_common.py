"""What the harness tests share: a small C test FMU ("probe", tests/c_fmu/probe.c) packaged with a
modelDescription written here, and a tmp FMU cache for scenario builds."""

from __future__ import annotations

import shutil
import subprocess
import uuid
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def scenario_cache(tmp_path_factory) -> Path:
    """The harness tests' FMU cache for scenario builds: one folder for the whole run, shared by the xdist
    workers (the parent of each worker's base temp), so no worker builds an FMU another has built
    (``build_cached`` builds into a temporary folder and renames it: concurrent builds are safe)."""
    import os

    base = tmp_path_factory.getbasetemp()
    return (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "h10_fmu_cache"


def compiler() -> str | None:
    return shutil.which("cc") or shutil.which("gcc")


def build_probe(out: Path, identifier: str = "probe", unit_y: str = "m", can_state: bool = True,
                y_mm_factor: bool = True) -> Path:
    """Compile tests/c_fmu/probe.c and package ``<identifier>.fmu`` in ``out``.

    ``unit_y`` is the unit of the output ``y`` and the input ``u`` keeps "m"; "mm" is defined with
    BaseUnit m=1 factor=0.001 (FMI 2.0.4 sec. 2.2.2).  ``can_state`` sets canGetAndSetFMUstate.
    """
    import fmpy

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = out / f"_{identifier}_build"
    shutil.rmtree(work, ignore_errors=True)
    (work / "binaries" / "linux64").mkdir(parents=True)
    inc = Path(fmpy.__file__).parent / "c-code"
    so = work / "binaries" / "linux64" / f"{identifier}.so"
    subprocess.run([compiler(), "-shared", "-fPIC", "-O2", "-I", str(inc), str(HERE / "c_fmu" / "probe.c"), "-o",
                    str(so), "-lm"], check=True, capture_output=True)
    guid = "{" + str(uuid.uuid4()) + "}"
    st = "true" if can_state else "false"
    md = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="{st}" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories><Category name="logStatusWarning"/><Category name="logStatusDiscard"/><Category name="logStatusError"/></LogCategories>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real unit="m" start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="{unit_y}"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="tau" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.1" min="0"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real unit="{unit_y}" start="0"/></ScalarVariable>
    <ScalarVariable name="warn_at" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="-1"/></ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="-1"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="8" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="9" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="-1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/><Unknown index="3" dependencies="1"/><Unknown index="9" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2"/><Unknown index="3"/><Unknown index="9"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
    (work / "modelDescription.xml").write_text(md)
    dest = out / f"{identifier}.fmu"
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(work.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(work).as_posix())
    shutil.rmtree(work, ignore_errors=True)
    return dest


TOWED = [[f"car.{k}", f"tyre.{k}"] for k in ("vx", "y", "vy", "yaw", "yaw_rate")] + \
    [["tyre.Fy", "car.Fy"], ["tyre.Mz", "car.Mz"]]


def towed(algorithm="gauss-seidel", step=1e-4, t_end=0.1, l=0.19, psi0=0.01, tyre_start=None, order=None,
          first="car", **exp):
    """The creep tyre (tyre FMU) on the caster vehicle (generic FMU) as a scenario dict: the towed
    wheel of Stepan 1998 Sec. 4 with the declarations' defaults (a = 0.05, sigma = 0.15, I_A = 0.2,
    v = 10)."""
    fm = {"car": {"model": "caster-vehicle", "kind": "generic", "start": {"l": l, "psi_0": psi0}},
          "tyre": {"model": "creep-tyre", "kind": "tyre", "start": dict(tyre_start or {})}}
    if first != "car":
        fm = {"tyre": fm["tyre"], "car": fm["car"]}
    e = {"t_end": t_end, "step": step, "algorithm": algorithm, **exp}
    if order:
        e["order"] = order
    return {"fmus": fm, "connections": [list(c) for c in TOWED], "record": ["car.psi", "car.Omega", "tyre.Fy"],
            "experiment": e}


def probe_scenario(path_a, path_b=None, connections=(), start_a=None, start_b=None, **exp):
    fm = {"a": {"path": str(path_a), "start": dict(start_a or {})}}
    if path_b is not None:
        fm["b"] = {"path": str(path_b), "start": dict(start_b or {})}
    e = {"t_end": 0.3, "step": 0.01, "algorithm": "jacobi"}
    e.update(exp)
    return {"fmus": fm, "connections": [list(c) for c in connections], "experiment": e}
