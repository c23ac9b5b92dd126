"""The king-pin vehicle as a C-source FMU compiled when it is built (issue 10 sec. 5: the harness on a
non-Python FMU).

``build_kingpin_c(out_dir)`` generates ``modelDescription.xml`` from the variable table below (the
same order as the VR_* enumeration of ``kingpin_vehicle.c``; a test checks the two agree), compiles
``kingpin_vehicle.c`` with the system C compiler against the FMI 2.0 headers fmpy ships
(``fmpy/c-code``), and zips an FMI 2.0 co-simulation FMU with ``binaries/linux64`` and ``sources/``.
The equations are those of ``shimmy_fmu.harness.vehicles.kingpin_vehicle_model`` (derived in its
module docstring).

Run: python examples/vehicles/kingpin_c.py   (writes out/vehicles/kingpin_c/kingpin_vehicle_c.fmu and runs the
scenario kingpin_c.toml there with the creep-tyre tyre FMU)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
MODEL_ID = "kingpin_vehicle_c"

# name, causality, unit, start, description (order = value references 0, 1, ...)
VARIABLES = [
    ("Fy", "input", "N", 0.0, "lateral tyre force on the wheel (wheel axes, ISO y left)"),
    ("Mz", "input", "N.m", 0.0, "aligning moment of the tyre on the wheel about +z"),
    ("y_A", "output", "m", None, "lateral king-pin displacement"),
    ("w_A", "output", "m/s", None, "lateral king-pin velocity"),
    ("psi", "output", "rad", None, "caster angle"),
    ("Omega", "output", "rad/s", None, "caster angular velocity"),
    ("v", "output", "m/s", None, "towing speed"),
    ("vx", "output", "m/s", None, "wheel-centre velocity, ground x"),
    ("y", "output", "m", None, "wheel-centre lateral position, ground y"),
    ("vy", "output", "m/s", None, "wheel-centre velocity, ground y"),
    ("yaw", "output", "rad", None, "wheel heading"),
    ("yaw_rate", "output", "rad/s", None, "wheel yaw rate"),
    ("m", "parameter", "kg", 2.0, "mass moving with the king pin"),
    ("k", "parameter", "N/m", 2.0e4, "lateral stiffness of the king pin"),
    ("d", "parameter", "N.s/m", 20.0, "lateral damping of the king pin"),
    ("I_A", "parameter", "kg.m2", 0.2, "yaw inertia of caster and wheel about the king pin"),
    ("l", "parameter", "m", 0.21, "caster length"),
    ("a_x", "parameter", "m/s2", 0.0, "towing acceleration"),
    ("y_A_0", "parameter", "m", 0.0, "initial lateral king-pin displacement"),
    ("w_A_0", "parameter", "m/s", 0.0, "initial lateral king-pin velocity"),
    ("psi_0", "parameter", "rad", 0.0, "initial caster angle"),
    ("Omega_0", "parameter", "rad/s", 0.0, "initial caster angular velocity"),
    ("v_0", "parameter", "m/s", 10.0, "initial towing speed"),
    ("dt_max", "parameter", "s", 1e-5, "largest internal Runge-Kutta sub-step"),
]

_UNITS = {"N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "m": dict(m=1), "m/s": dict(m=1, s=-1),
          "rad": dict(rad=1), "rad/s": dict(rad=1, s=-1), "kg": dict(kg=1), "N/m": dict(kg=1, s=-2),
          "N.s/m": dict(kg=1, s=-1), "kg.m2": dict(kg=1, m=2), "m/s2": dict(m=1, s=-2), "s": dict(s=1)}


def model_description(guid: str, model_id: str = MODEL_ID) -> str:
    """modelDescription.xml (FMI 2.0 co-simulation) generated from :data:`VARIABLES`."""
    units = "".join(f'    <Unit name="{u}"><BaseUnit {" ".join(f"{k}={chr(34)}{v}{chr(34)}" for k, v in e.items())}/></Unit>\n'
                    for u, e in _UNITS.items())
    mv = []
    for vr, (name, caus, unit, start, desc) in enumerate(VARIABLES):
        if caus == "input":
            attrs, real = 'causality="input" variability="continuous"', f'<Real unit="{unit}" start="{start!r}"/>'
        elif caus == "output":
            attrs, real = 'causality="output" variability="continuous" initial="calculated"', f'<Real unit="{unit}"/>'
        else:
            attrs, real = 'causality="parameter" variability="fixed" initial="exact"', f'<Real unit="{unit}" start="{start!r}"/>'
        mv.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" description={quoteattr(desc)} {attrs}>{real}'
                  f'</ScalarVariable>')
    outs = [i + 1 for i, v in enumerate(VARIABLES) if v[1] == "output"]
    ostr = "".join(f'      <Unknown index="{i}" dependencies=""/>\n' for i in outs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="kingpin-vehicle (C)" guid="{guid}"
  description="Towing vehicle with a laterally compliant king pin, hand-written C (shimmy-fmu examples/vehicles)"
  generationTool="shimmy-fmu examples/vehicles/kingpin_c.py" numberOfEventIndicators="0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{model_id}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"
    canSerializeFMUstate="true" providesDirectionalDerivative="false" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0">
    <SourceFiles><File name="kingpin_vehicle.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{units}  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: refused calls, bad values"/>
    <Category name="logAll" description="all messages"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="1e-4"/>
  <ModelVariables>
{chr(10).join(mv)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{ostr}    </Outputs>
    <InitialUnknowns>
{ostr}    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def find_cc() -> str | None:
    """The system C compiler ($CC, cc, gcc) or None."""
    for c in (os.environ.get("CC"), "cc", "gcc"):
        if c and shutil.which(c):
            return c
    return None


def build_kingpin_c(out_dir: str | os.PathLike, rigid: bool = False) -> Path:
    """Compile the C vehicle and package it as ``out_dir/kingpin_vehicle_c.fmu``.

    ``rigid=True`` compiles it with ``-DRIGID_KINGPIN`` (the king pin held: y_A' = w_A' = 0, the
    caster of Stépán 1998 Sec. 4, whose onset with the creep tyre is l_cr = a + σ, Eq. 10) as
    ``caster_vehicle_c.fmu`` (model identifier ``caster_vehicle_c``).

    Raises:
        RuntimeError: no C compiler, or the compilation failed (its output in the message).
    """
    import fmpy

    cc = find_cc()
    if cc is None:
        raise RuntimeError("no C compiler found (set $CC or install gcc): the C vehicle cannot be built")
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    guid = "{" + str(uuid.uuid4()) + "}"
    mid = "caster_vehicle_c" if rigid else MODEL_ID
    src = HERE / "kingpin_vehicle.c"
    inc = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory() as tmp:
        so = Path(tmp) / f"{mid}.so"
        cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", f"-I{inc}", f'-DGUID="{guid}"', str(src),
               "-o", str(so), "-lm"] + (["-DRIGID_KINGPIN"] if rigid else [])
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"compiling {src.name} failed: {' '.join(cmd)}\n{r.stdout}{r.stderr}")
        dest = out / f"{mid}.fmu"
        part = out / f".{mid}.{os.getpid()}.part"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", model_description(guid, mid))
            z.write(so, f"binaries/linux64/{mid}.so")
            z.write(src, "sources/kingpin_vehicle.c")
        os.replace(part, dest)
    return dest


SCENARIO = """\
# The creep tyre (tyre FMU) on the C king-pin vehicle (a hand-written C FMU built by kingpin_c.py):
# a towed wheel whose king pin is laterally compliant (k = 2e4 N/m, m = 2 kg, d = 20 N s/m).
connections = [
    ["car.vx", "tyre.vx"], ["car.y", "tyre.y"], ["car.vy", "tyre.vy"], ["car.yaw", "tyre.yaw"],
    ["car.yaw_rate", "tyre.yaw_rate"], ["tyre.Fy", "car.Fy"], ["tyre.Mz", "car.Mz"],
]
record = ["car.psi", "car.y_A", "tyre.Fy"]

[experiment]
t_end = {t_end}
step = 1e-4
algorithm = "gauss-seidel"

[fmus.car]
path = "kingpin_vehicle_c.fmu"
start = {{ l = 0.21, psi_0 = 0.01, v_0 = 10.0, I_A = 0.2 }}

[fmus.tyre]
model = "creep-tyre"
kind = "tyre"
params = {{ a = 0.05, sigma = 0.15 }}
"""


def main(quick: bool = False, out: str | os.PathLike | None = None) -> dict:
    """Build the C vehicle, write its scenario next to it and run it (Gauss–Seidel, creep tyre)."""
    from shimmy_fmu.harness import load_scenario, run_scenario

    out = Path(out) if out is not None else HERE.parents[1] / "out" / "vehicles" / "kingpin_c"
    fmu = build_kingpin_c(out)
    scen = out / "kingpin_c.toml"
    scen.write_text(SCENARIO.format(t_end=0.05 if quick else 0.3))
    r = run_scenario(load_scenario(scen), out_dir=out / "run")
    print(f"{fmu}: {r.status} {r.message}; psi(end) = {r['car.psi'][-1]:+.3e} rad")
    return {"fmu": str(fmu), "status": r.status, "psi": r["car.psi"], "t": r.time}


if __name__ == "__main__":
    main()
