"""``build_fmu(..., runtime="native")``: an FMI 2.0 co-simulation FMU with no Python at all.

The native FMU is built from the same things as the pythonfmu FMU, by the same code:

1. the port definition and the spec (variables, value references, units, bounds, descriptions,
   start values, model structure: :func:`.spec._spec`) and the CasADi-generated C of every function
   the FMU evaluates (:func:`.spec._functions`, which for single-mode ODE models also writes the
   C Dormand-Prince of :mod:`shimmy_fmu.runtime.dopri_c` -- the pythonfmu FMU's own integrator);
2. the modelDescription of :func:`shimmy_fmu.runtime.fmu_slave.model_description` (the pythonfmu
   FMU's), with ``needsExecutionTool="false"`` and the ``SourceFiles`` of the C sources;
3. ``sc_model.h``, generated here from the spec: the variable table and the index macros for the model
   component (see ``fmu_build/native/component.h``), and ``sc_build.c`` (:func:`build_source`: the build's
   GUID and start values);
4. the C runtime of ``fmu_build/native/``: ``fmi2_native.c`` (the fmi2 functions, state machine
   of ``fmu_build/c/fmi2_guard.h``, checks, FMU states) and one component per engine; the FMI layer
   includes the fixed ``sc_layer.h`` (the model's data as extern objects, sizes read at run time), never
   ``sc_model.h``, so its object is the same for every model of one configuration and is compiled once;
   ``sc_tables.c`` (:data:`TABLES_C`, fixed text) defines those externs from ``sc_model.h``;
5. compiled with the flags of the in-process integrator (``-O2 -ffp-contract=off``, so the C rounds as
   written and the numbers are the pythonfmu FMU's) into ``binaries/linux64/<id>.so``, and with
   MinGW-w64 (``x86_64-w64-mingw32-gcc``) into ``binaries/win64/<id>.dll`` when that compiler is on
   PATH; every C file (and the FMI headers) is copied into ``sources/`` with a
   ``buildDescription.xml`` (FMI 2.0.4 / 3.0 form) and the FMI 2.0 ``SourceFiles`` list, so an
   importer (or ``fmpy.build.build_platform_binary``) can rebuild the binary for its platform.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Mapping
from xml.etree.ElementTree import Element, SubElement, tostring

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError

from . import spec as _b
from .ports import port_definition

_HERE = Path(__file__).resolve().parent
NATIVE_DIR = _HERE / "native"
GUARD_H = _HERE / "c" / "fmi2_guard.h"
#: forced into every linux64 translation unit: no libm symbol newer than GLIBC_2.17 (issue 18)
GLIBC_FLOOR_H = _HERE / "c" / "glibc_floor.h"
#: the oldest glibc the linux64 binaries need (manylinux2014's floor; tests/test_fmu_standard.py checks
#: it with objdump -T)
GLIBC_FLOOR = (2, 17)

#: the component (C file in fmu_build/native/) of each engine of the port definitions
COMPONENTS = {"ode": "sc_ode.c", "delay-towed": "sc_delay_towed.c", "delay-tyre": "sc_delay_tyre.c",
              "rolling-sliding": "sc_rigid.c", "string-towed": "sc_string_towed.c",
              "string-tyre": "sc_string_tyre.c"}

#: flags of the native library: those of every compiled shimmy-fmu library (dopri_c.C_FLAGS: no fused
#: multiply-adds, so the same numbers as the pythonfmu FMU), hidden symbols except the fmi2 functions
NATIVE_FLAGS = ("-O2", "-ffp-contract=off", "-std=gnu99", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")
#: the FMI layer (fmi2_native.c, fmi3_native.c: argument checks, the state machine, copies of values, the
#: state format; no model arithmetic) is compiled at -O1, half its -O2 compile time, the largest file of a
#: build; the numbers come from the component and the generated functions, at -O2 (IEEE arithmetic at
#: either level: no -ffast-math, no contraction).  The layer is model-independent (it includes
#: sc_layer.h, not sc_model.h), so the object cache compiles it once per FMI version, interface (cs/me),
#: platform and flags, whatever the model
FMI_LAYER_FLAGS = ("-O1",)
#: the FMI layer's C files (compiled at :data:`FMI_LAYER_FLAGS`), the only ones that read :data:`ME_DEFINE` and
#: :data:`FMI3_CORE_DEFINE` (through the headers only they include: fmi2_me.h, fmi2_me_guard.h,
#: fmi2_core_names.h); the other files (the component, the generated functions, sc_tables.c) are the same text
#: for FMI 2.0 and 3.0, co-simulation and Model Exchange, so they get neither define and the object cache
#: compiles them once for all four (buildDescription.xml still defines them for the whole set: harmless)
FMI_LAYER_FILES = ("fmi2_native.c", "fmi3_native.c")
LINUX_FLAGS = ("-fPIC", "-shared", "-Wl,-Bsymbolic")
WIN64_CC = "x86_64-w64-mingw32-gcc"
WIN64_FLAGS = ("-shared", "-static-libgcc")

#: internal integration steps allowed per fmi2DoStep when the spec names no cap (bounded work: fmi2Error
#: beyond, well within a second); see :func:`max_internal_steps`
MAX_STEPS_PER_STEP = 100_000

_CAUSALITY = {"parameter": "p", "calculatedParameter": "c", "input": "i", "output": "o", "local": "l",
              "independent": "n"}
_VARIABILITY = {"constant": "c", "fixed": "f", "tunable": "t", "discrete": "d", "continuous": "C"}
_INITIAL = {"exact": "e", "approx": "a", "calculated": "c"}
_TYPE = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}

_HOST_NOTE = """\
Running this FMU
----------------
This is a native FMU (shimmy-fmu's C runtime): binaries/linux64/{mid}.so{win} hold the model's
CasADi-generated C, the integrator and the fmi2 functions; no Python, no other library than the C
library and libm (needsExecutionTool="false").  Any FMI 2.0 co-simulation host loads it.
sources/ holds every C file and buildDescription.xml (and modelDescription.xml lists the
SourceFiles), so an importer can compile it for another platform, e.g. `fmpy compile` /
fmpy.build.build_platform_binary.  Compile with no fused multiply-adds (-ffp-contract=off) to get
the same numbers as the shipped binaries.
* Numbers: the same spec, the same generated C and {stepping}: the outputs are those of the pythonfmu
  FMU of this model (shimmy-fmu's reference implementation).
* The FMI 2.0 state machine is enforced: a call that is not allowed in the current state is
  fmi2Error with a message naming the call and the state, and changes nothing.  fmi2Set* of an
  output, a fixed parameter after initialisation, a value reference that does not exist or a
  variable of another type, or a NaN/infinite value, is fmi2Error and takes no value of that call.
* Parameters are checked against their bounds at fmi2ExitInitializationMode (fmi2Error, a logged
  message naming parameter, value and bounds; the FMU is then in the Error state: fmi2Reset, or
  fmi2SetFMUstate of a state saved before).
* fmi2DoStep: the communication point must be the FMU's time, the step finite and > 0; the
  integration takes at most {max_steps} internal steps per communication step and has a step-size
  floor; a step that fails (the message says what diverged) or would give a non-finite output is
  fmi2Error and leaves the FMU at the start of the step.  Outputs after fmi2OK are always finite.
* fmi2GetFMUstate/SetFMUstate save all hidden state; serialised states have the format of
  shimmy-fmu's STATE_FORMAT.md (magic SHIMMYS1, version, runtime 1, model identifier, build tag,
  payload length, FNV-1a checksum; plain numbers): garbage, truncated or foreign bytes, or a state
  of another build, are fmi2Error and change nothing.
* The tolerance passed to fmi2SetupExperiment is not used (set the parameters rtol/atol).
* Messages go to the logger callback; errors and warnings always, logEvents with logging on.
"""


def build_native_fmu(model: Model | str, params: Mapping[str, float] | None = None, *, kind: str = "towed-wheel",
                     out_dir: str | os.PathLike, compiler: str | None = "auto", rtol: float = 1e-8,
                     atol: float = 1e-10, stepper: str = "auto", win64: str | bool = "auto",
                     fmi_version: int = 2, interface: str = "cs") -> _b.BuildResult:
    """Build the native FMU of ``model`` (the arguments of :func:`.build.build_fmu`).

    Args:
        interface: ``"cs"`` (default: co-simulation, the FMU integrates) or ``"me"`` (FMI 2.0 Model
            Exchange: the host integrates the FMU's continuous states with its own solver and locates
            its state events; see :data:`ME_COMPONENTS` for the models that have it).
        fmi_version: 2 (default: FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation: the same C
            runtime with the fmi3 entry points of ``fmu_build/native/fmi3_native.c`` and the
            modelDescription of :func:`model_description_fmi3`).
        win64: ``"auto"`` (default): also cross-compile ``binaries/win64`` when MinGW-w64
            (``x86_64-w64-mingw32-gcc``) is on PATH; True: require it; False: linux64 only.

    Raises:
        ParameterError: bad arguments, or a model/kind without a native component.
        BuildError: compilation or packaging failed.
    """
    if fmi_version not in (2, 3):
        raise ParameterError(f"build_fmu: fmi_version {fmi_version!r} is not one of 2, 3")
    if interface not in ("cs", "me"):
        raise ParameterError(f"build_fmu: interface {interface!r} is not one of 'cs' (co-simulation), 'me' (model "
                             f"exchange)")
    m = get_model(model) if isinstance(model, str) else model
    values = m.resolve(params)
    pd = port_definition(m, kind)
    me = interface == "me"
    if me:
        me_check(m, pd, fmi_version)
    if stepper not in ("auto", "c"):
        raise ParameterError(f"build_fmu: runtime 'native' integrates in C; stepper {stepper!r} is not allowed "
                             f"(use 'auto' or 'c', or runtime='pythonfmu' for stepper='python')")
    if not (rtol > 0 and atol > 0):
        raise ParameterError(f"rtol={rtol!r} and atol={atol!r} must be > 0")
    if compiler is None:
        raise ParameterError("build_fmu: runtime 'native' needs a C compiler (compiler=None was given)")
    cc = _b.find_compiler() if compiler == "auto" else compiler
    if cc is None or shutil.which(cc) is None:
        raise _b.BuildError(f"build_fmu: runtime 'native' needs a C compiler; {cc or 'none'!r} was not found (set "
                            f"$CC or pass compiler=)")
    component = COMPONENTS.get(pd.engine)
    if pd.engine == "ode" and not (len(pd.modes) == 1 and not any(pd.events.values())
                                   and all(md.get("dv") is None for md in pd.modes.values())):
        component = None
    if me:
        component = ME_COMPONENTS[pd.engine]
    if component is None or not (NATIVE_DIR / component).exists():
        raise ParameterError(f"build_fmu: runtime 'native' has no component for {m.name} ({kind}, engine "
                             f"{pd.engine}, modes {list(pd.modes)}); use runtime='pythonfmu'")
    want_win = shutil.which(WIN64_CC) is not None if win64 == "auto" else bool(win64)
    if want_win and shutil.which(WIN64_CC) is None:
        raise _b.BuildError(f"build_fmu: win64=True needs {WIN64_CC} on PATH (Debian: apt-get install "
                            f"gcc-mingw-w64-x86-64)")
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex[:12]
    mid = _b.model_identifier(m.name, kind)
    notes: list[str] = []
    step_kind = "c" if pd.engine == "ode" and not me else "python"
    with tempfile.TemporaryDirectory(prefix="shimmy_native_build_") as tmp:
        tmp = Path(tmp)
        gen: dict = {}
        fn_spec, _, _ = _b._functions(m, pd, tmp / "gen", tmp, tag, cc, notes, step_kind, generated=gen)
        spec = _b._spec(m, pd, values, fn_spec, tag, mid, True, cc, rtol, atol)
        spec.update(library=None, stepper=step_kind, runtime="native",
                    generation_tool="shimmy-fmu (native C runtime)")
        if me:
            me_spec(m, pd, spec, fmi_version)
        root = tmp / "fmu"
        src_dir = root / "sources"
        src_dir.mkdir(parents=True)
        c_files = []
        for s in gen["sources"]:
            shutil.copy(s, src_dir / Path(s).name)
            c_files.append(Path(s).name)
        for name in ("fmi2_native.c",) + (("fmi3_native.c",) if fmi_version == 3 else ()) + (component, TABLES_C):
            shutil.copy(NATIVE_DIR / name, src_dir / name)
            c_files.append(name)
        for h in sorted(NATIVE_DIR.glob("*.h")):  # component.h and the components' header-only helpers
            if h.name in ME_FILES and not me:
                continue
            shutil.copy(h, src_dir / h.name)
        if me and component == "me_rigid.c":  # compiled into me_rigid.c (#include), not on its own
            shutil.copy(NATIVE_DIR / "sc_rigid.c", src_dir / "sc_rigid.c")
        shutil.copy(_guard_header(), src_dir / "fmi2_guard.h")
        shutil.copy(GLIBC_FLOOR_H, src_dir / "glibc_floor.h")
        for h in _fmi_headers(fmi_version):
            shutil.copy(h, src_dir / h.name)
        (src_dir / "sc_model.h").write_text(model_header(spec, gen["functions"]), encoding="utf-8")
        (src_dir / BUILD_C).write_text(build_source(spec), encoding="utf-8")
        c_files.append(BUILD_C)
        (src_dir / "buildDescription.xml").write_text(_build_description(mid, c_files, fmi_version, me=me),
                                                       encoding="utf-8")
        if me and fmi_version == 3:
            md = model_description_me3(spec)
        elif me:
            md = model_description_me(spec, c_files)
        elif fmi_version == 3:
            md = model_description_fmi3(spec)
        else:
            # the modelDescription of the pythonfmu FMU (one code), marked native, with its sources
            from shimmy_fmu.runtime.fmu_slave import model_description

            md = model_description(spec)
            cs = md.find("CoSimulation")
            cs.set("needsExecutionTool", "false")
            sf = SubElement(cs, "SourceFiles")
            for f in c_files:
                SubElement(sf, "File", {"name": f})
        from xml.etree.ElementTree import indent

        indent(md, space="\t")
        (root / "modelDescription.xml").write_bytes(b'<?xml version="1.0" encoding="UTF-8"?>\n'
                                                     + tostring(md, encoding="utf-8"))
        docdir = root / "documentation"
        docdir.mkdir()
        note = _HOST_NOTE.format(
            mid=mid, win=f" and binaries/win64/{mid}.dll" if want_win else "", max_steps=f"{max_internal_steps(spec)}",
            stepping=("the same C Dormand-Prince 5(4) (shimmy_fmu/runtime/dopri_c.py) with the same compiler "
                      "flags" if pd.engine == "ode" else "a C port of the pythonfmu runtime's stepping"))
        if me:
            note = me_note(m, pd, spec, mid, want_win, fmi_version)
        elif fmi_version == 3:
            note = _FMI3_NOTE + note
        doc_html, doc_txt = _b._documentation(m, pd, spec, True, cc, note), _b._doc_text(m, pd, spec, True, cc, note)
        if me:
            doc_html, doc_txt = (d.replace("FMI 2.0 co-simulation FMU", f"FMI {fmi_version}.0 Model Exchange FMU")
                                 for d in (doc_html, doc_txt))
        (docdir / "index.html").write_text(doc_html, encoding="utf-8")
        (docdir / "README.txt").write_text(doc_txt, encoding="utf-8")
        (root / "resources").mkdir()
        (root / "resources" / "spec.json").write_text(json.dumps(spec, indent=1), encoding="utf-8")
        srcs = [src_dir / f for f in c_files]
        if platform.system() == "Linux":
            # FMI 3.0 names platforms by tuple (sec. 2.5.1.1), FMI 2.0 by linux64/win64
            lib = root / "binaries" / ("x86_64-linux" if fmi_version == 3 else "linux64") / f"{mid}.so"
            lib.parent.mkdir(parents=True)
            _compile(cc, lib, srcs, src_dir, "linux64", fmi_version=fmi_version, me=me)
        else:
            notes.append(f"no binary for {platform.system()} (native builds compile linux64 and win64); compile "
                         f"sources/ on the target")
        if want_win:
            dll = root / "binaries" / ("x86_64-windows" if fmi_version == 3 else "win64") / f"{mid}.dll"
            dll.parent.mkdir(parents=True)
            _compile(shutil.which(WIN64_CC), dll, srcs, src_dir, "win64", win64=True, fmi_version=fmi_version, me=me)
        elif win64 is False:
            notes.append("no binaries/win64: not asked for (win64=False); sources/ lets a Windows importer "
                         "compile it")
        else:
            notes.append(f"no binaries/win64: {WIN64_CC} not found (Debian: gcc-mingw-w64-x86-64); sources/ "
                         f"lets a Windows importer compile it")
        dest = out / f"{mid}.fmu"
        tmp_fmu = dest.with_suffix(".fmu.tmp")
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(root).as_posix())
        tmp_fmu.replace(dest)
    return _b.BuildResult(dest, m.name, kind, mid, True, cc, notes, spec["guid"], tag, dict(values))


#: defined in an FMI 3.0 native build: the fmi2 functions become the hidden core of fmi3_native.c
#: (shimmy_core_fmi2*, fmu_build/native/fmi2_core_names.h)
FMI3_CORE_DEFINE = "SHIMMY_FMI2_CORE"

_FMI3_NOTE = """\
FMI 3.0 co-simulation
---------------------
This FMU implements FMI 3.0 co-simulation (fmi3InstantiateCoSimulation; no event mode, no early
return, no intermediate update, no Model Exchange).  Its fmi3 functions (sources/fmi3_native.c) are a
thin layer over the FMI 2.0 functions of the same C runtime (sources/fmi2_native.c, compiled with
SHIMMY_FMI2_CORE defined: renamed shimmy_core_fmi2*, not exported): the states Instantiated, \
InitializationMode, StepMode,
Terminated, Error and Fatal, the checks and the FMU-state format below are those of the FMI 2.0
FMU, in FMI 3 terms (fmi3GetFloat64 for fmi2GetReal, StepMode for StepComplete, ...), and an FMI 3.0
run gives the numbers of the FMI 2.0 FMU bit for bit.  Calls of features it does not have (other
variable types, clocks, event mode, Model Exchange, derivatives) are fmi3Error with a message.

"""


def model_description_fmi3(sp: dict) -> Element:
    """The FMI 3.0 co-simulation modelDescription of the native FMU of spec ``sp`` (the same spec, and the
    same variables, value references, units, bounds and dependencies, as the FMI 2.0 modelDescription of
    :func:`shimmy_fmu.runtime.fmu_slave.model_description`)."""
    import datetime

    from shimmy_fmu.runtime.fmu_slave import LOG_CATEGORIES, _num

    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": sp["model_identifier"], "instantiationToken": "{" + sp["guid"] + "}",
        "description": sp["description"], "author": "shimmy-fmu", "version": sp.get("version", ""),
        "generationTool": sp["generation_tool"],
        "generationDateAndTime": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured"})
    SubElement(root, "CoSimulation", {
        "modelIdentifier": sp["model_identifier"], "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    units = SubElement(root, "UnitDefinitions")
    unit_list = list(sp["units"])
    if not any(u["name"] == "s" for u in unit_list):  # the unit of "time"
        unit_list.append({"name": "s", "base": {"s": 1}})
    for u in unit_list:
        ue = SubElement(units, "Unit", {"name": u["name"]})
        if u.get("base"):
            SubElement(ue, "BaseUnit", {k: str(v) for k, v in u["base"].items()})
    cats = SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES.items():
        SubElement(cats, "Category", {"name": name, "description": desc.replace("fmi2", "fmi3")})
    de = sp["default_experiment"]
    SubElement(root, "DefaultExperiment", {k: _num(v) for k, v in de.items()})
    mv = SubElement(root, "ModelVariables")
    tag = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    # FMI 3.0 needs exactly one independent variable; value reference len(variables), after the spec's
    # 0..n-1 (fmi3_native.c TIME_VR)
    if sorted(v["vr"] for v in sp["variables"]) != list(range(len(sp["variables"]))):
        raise _b.BuildError("FMI 3.0 modelDescription: the spec's value references are not 0..n-1")
    SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(sp["variables"])),
                               "description": "Simulation time", "causality": "independent",
                               "variability": "continuous", "unit": "s"})
    for v in sp["variables"]:
        if v["type"] not in tag:
            raise _b.BuildError(f"FMI 3.0 modelDescription: variable {v['name']!r} has type {v['type']!r}, "
                                f"which the native FMI 3 layer does not map (Real, Integer, Boolean)")
        a = {"name": v["name"], "valueReference": str(v["vr"]), "description": v["description"],
             "causality": v["causality"], "variability": v["variability"]}
        if v.get("initial"):
            a["initial"] = v["initial"]
        if v["type"] == "Real":
            a["unit"] = v["unit"]
            for k in ("min", "max", "nominal", "start"):
                if v.get(k) is not None:
                    a[k] = _num(v[k])
        elif v["type"] == "Integer":
            for k in ("min", "max", "start"):
                if v.get(k) is not None:
                    a[k] = str(int(v[k]))
        elif v.get("start") is not None:
            a["start"] = "true" if v["start"] else "false"
        SubElement(mv, tag[v["type"]], a)
    ms = SubElement(root, "ModelStructure")
    vr_of = {v["name"]: v["vr"] for v in sp["variables"]}
    outs = [v for v in sp["variables"] if v["causality"] == "output"]
    for v in outs:  # FMI 3.0: dependencies are value references (FMI 2.0: indices)
        SubElement(ms, "Output", {"valueReference": str(v["vr"]),
                                  "dependencies": " ".join(str(vr_of[d]) for d in v.get("dependencies", []))})
    for v in outs:  # every output is initial="calculated": it depends on the parameters and inputs
        SubElement(ms, "InitialUnknown", {"valueReference": str(v["vr"])})
    return root


# ---------------------------------------------------------------------------------------------
# FMI 2.0 Model Exchange
# ---------------------------------------------------------------------------------------------
#: defined in a Model Exchange build: fmi2_native.c takes the ME state machine (fmi2_me_guard.h) and
#: adds the ME functions (fmi2_me.h)
ME_DEFINE = "SHIMMY_FMI2_ME"
#: the ME component of each engine that has one (the delay tyre's exact memory has none: a delay is
#: not a finite state vector; delay-tyre-mol is its method-of-lines approximation, an "ode" model)
ME_COMPONENTS = {"ode": "me_ode.c", "rolling-sliding": "me_rigid.c"}
#: the files only an ME build ships
ME_FILES = ("fmi2_me_guard.h", "fmi2_me.h")


def me_check(m: Model, pd, fmi_version: int) -> None:
    """Raise ParameterError unless (model, kind) has a Model Exchange FMU (naming why and what to use)."""
    if pd.engine.startswith("delay"):
        raise ParameterError(
            f"build_fmu: interface 'me' (Model Exchange) is not available for {m.name} (kind {pd.kind}): its exact "
            f"contact-line memory is a delay, not a finite set of continuous states a host can integrate; use model "
            f"'delay-tyre-mol' (the method-of-lines approximation of the same tyre, kind towed-wheel) with interface "
            f"'me', or interface 'cs' for the exact memory")
    if pd.engine == "ode" and not (len(pd.modes) == 1 and not any(pd.events.values())
                                   and all(md.get("dv") is None for md in pd.modes.values())):
        raise ParameterError(f"build_fmu: interface 'me' has no component for {m.name} ({pd.kind}: modes "
                             f"{list(pd.modes)} with events or speed jumps); use interface 'cs'")
    if pd.engine not in ME_COMPONENTS:
        raise ParameterError(f"build_fmu: interface 'me' has no component for engine {pd.engine} ({m.name}, "
                             f"{pd.kind}); use interface 'cs'")


def _der_unit(u: str) -> str:
    if u in ("1", ""):
        return "1/s"
    if u.endswith("/s"):
        return u + "2"
    return u + "/s" if "/" not in u else u + ".s-1"


def me_spec(m: Model, pd, spec: dict, fmi_version: int = 2) -> None:
    """Make the spec of a native build that of its Model Exchange FMU (in place): the continuous states
    as local variables ``state.<x>`` and their derivatives ``der(state.<x>)`` (value references after the
    others), for FMI 3.0 also the event indicators as local variables ``event_indicator_<i>`` (FMI 3.0
    declares them in ModelStructure/EventIndicator), ``spec["me"]`` for sc_model.h; for single-mode ODE
    models the integrator tolerances rtol/atol are not variables (the host integrates)."""
    V = spec["variables"]
    if pd.engine == "ode":
        V[:] = [v for v in V if v["name"] not in ("rtol", "atol")]
        for i, v in enumerate(V):
            v["vr"] = i
        states = list(spec["modes"][spec["default_mode"]]["states"])
        nz = sum(1 for v in V if v["causality"] == "output" and v["type"] == "Boolean")
    else:  # rolling-sliding: the sliding mode's states
        for v in V:
            if v["name"] == "rtol":
                v["description"] = ("sets the slip tolerance slip_tol = min(1e3 rtol, 1e-4) max(v, 1e-3) of the "
                                    "stick/slip switching (the host's solver integrates; its tolerance is the host's)")
            elif v["name"] == "atol":
                v["description"] = "not used in Model Exchange (kept for the FMU-state format of the rigid wheel)"
        states = list(spec["modes"]["sliding"]["states"])
        nz = 2
    x_vr0 = len(V)
    units = {u["name"] for u in spec["units"]}
    for s in states:
        st = m.states[s]
        V.append(_b._var(f"state.{s}", len(V), "Real", "local", "continuous", f"continuous state: {st.description}",
                         "state", unit=st.unit, initial="calculated"))
    for i, s in enumerate(states):
        st = m.states[s]
        du = _der_unit(st.unit)
        V.append(_b._var(f"der(state.{s})", len(V), "Real", "local", "continuous", f"time derivative of state.{s}",
                         "derivative", unit=du, initial="calculated", derivative_of=x_vr0 + i))
        if du not in units:
            from . import units as _units
            spec["units"].append({"name": du, "base": _units.base_unit(du) or {}})
            units.add(du)
    nzv = nz if fmi_version == 3 else 0
    for i in range(nzv):
        V.append(_b._var(f"event_indicator_{i}", len(V), "Real", "local", "continuous",
                         f"event indicator {i} (see the documentation)", "indicator", unit="1", initial="calculated"))
    if nzv and "1" not in units:
        spec["units"].append({"name": "1", "base": {}})
    spec["me"] = {"states": states, "nz": nz, "nzv": nzv, "x_vr0": x_vr0, "nominals": [1.0] * len(states)}
    spec["interface"] = "me"


def model_description_me(sp: dict, c_files: list[str]) -> Element:
    """The FMI 2.0 Model Exchange modelDescription of the spec ``sp`` (of :func:`me_spec`): the variables,
    units, log categories and DefaultExperiment of the co-simulation FMU's (one writer,
    :func:`shimmy_fmu.runtime.fmu_slave.model_description`), with ``<ModelExchange>`` for
    ``<CoSimulation>``, the ``derivative`` attributes, ``numberOfEventIndicators`` and the ME
    ``<ModelStructure>`` (Outputs, Derivatives, InitialUnknowns; the outputs depend on the states, so
    no ``dependencies`` are declared: a host then assumes all)."""
    from shimmy_fmu.runtime.fmu_slave import model_description

    root = model_description(sp)
    me = sp["me"]
    if sp["model"] == "delay-tyre-mol":
        root.set("description", sp["description"] + "; error against the exact memory (measured, psi_0 = 0.05, "
                 "V = 0.2, L = 3): " + MOL_ERROR_TEXT)
    root.set("numberOfEventIndicators", str(int(me["nz"])))
    cs = root.find("CoSimulation")
    root.remove(cs)
    mex = Element("ModelExchange", {
        "modelIdentifier": sp["model_identifier"], "needsExecutionTool": "false",
        "completedIntegratorStepNotNeeded": "true", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    sf = SubElement(mex, "SourceFiles")
    for f in c_files:
        SubElement(sf, "File", {"name": f})
    root.insert(0, mex)
    svs = root.find("ModelVariables").findall("ScalarVariable")
    for v in sp["variables"]:
        if v.get("role") == "derivative":
            svs[v["vr"]].find("Real").set("derivative", str(v["derivative_of"] + 1))
    ms = root.find("ModelStructure")
    for e in list(ms):
        ms.remove(e)
    outs = [v["vr"] + 1 for v in sp["variables"] if v["causality"] == "output"]
    ders = [v["vr"] + 1 for v in sp["variables"] if v.get("role") == "derivative"]
    states = [v["vr"] + 1 for v in sp["variables"] if v.get("role") == "state"]
    if outs:
        oe = SubElement(ms, "Outputs")
        for i in outs:
            SubElement(oe, "Unknown", {"index": str(i)})
    de = SubElement(ms, "Derivatives")
    for i in ders:
        SubElement(de, "Unknown", {"index": str(i)})
    ie = SubElement(ms, "InitialUnknowns")
    for i in sorted(outs + states + ders):
        SubElement(ie, "Unknown", {"index": str(i)})
    return root


def model_description_me3(sp: dict) -> Element:
    """The FMI 3.0 Model Exchange modelDescription of the spec ``sp`` (of :func:`me_spec` with
    fmi_version 3): the co-simulation FMU's FMI 3.0 writer (:func:`model_description_fmi3`) with
    ``<ModelExchange>`` for ``<CoSimulation>``, ``derivative`` attributes (value references),
    ``<ContinuousStateDerivative>``, ``<InitialUnknown>`` (outputs, states, derivatives) and
    ``<EventIndicator>`` entries; outputs without ``dependencies`` (they depend on the states)."""
    root = model_description_fmi3(sp)
    if sp["model"] == "delay-tyre-mol":
        root.set("description", sp["description"] + "; error against the exact memory (measured, psi_0 = 0.05, "
                 "V = 0.2, L = 3): " + MOL_ERROR_TEXT)
    cs = root.find("CoSimulation")
    i = list(root).index(cs)
    root.remove(cs)
    root.insert(i, Element("ModelExchange", {
        "modelIdentifier": sp["model_identifier"], "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "needsCompletedIntegratorStep": "false", "providesEvaluateDiscreteStates": "false"}))
    by_vr = {int(e.get("valueReference")): e for e in root.find("ModelVariables")}
    for v in sp["variables"]:
        if v.get("role") == "derivative":
            by_vr[v["vr"]].set("derivative", str(v["derivative_of"]))
    ms = root.find("ModelStructure")
    for e in list(ms):
        ms.remove(e)
    outs = [v["vr"] for v in sp["variables"] if v["causality"] == "output"]
    ders = [v["vr"] for v in sp["variables"] if v.get("role") == "derivative"]
    states = [v["vr"] for v in sp["variables"] if v.get("role") == "state"]
    inds = [v["vr"] for v in sp["variables"] if v.get("role") == "indicator"]
    for vr in outs:
        SubElement(ms, "Output", {"valueReference": str(vr)})
    for vr in ders:
        SubElement(ms, "ContinuousStateDerivative", {"valueReference": str(vr)})
    for vr in sorted(outs + states + ders):
        SubElement(ms, "InitialUnknown", {"valueReference": str(vr)})
    for vr in inds:
        SubElement(ms, "EventIndicator", {"valueReference": str(vr)})
    return root


#: the n-node error of delay-tyre-mol against the exact memory, measured (fmpy CVode rtol 1e-11 on the ME
#: FMU vs simulate("delay-tyre", history="undeformed", n=3200, dt=2.5e-5), whose own error is ~1e-9 rad;
#: tests/test_model_exchange.py test_me_delay_tyre_mol_matches_in_process_and_exact_memory checks n = 8, 12)
MOL_ERROR_TEXT = ("max |psi - psi_exact| / psi_0 over 0.5 s (~3 delays): n = 8: 6.5e-5, n = 12: 8.9e-6, "
                  "n = 16: 2.2e-6, n = 24: 4.1e-7, n = 32: 1.2e-7 (the registered n)")

_MOL_ERROR = """\
* Approximation: this is delay-tyre-mol, the Chebyshev method-of-lines discretisation of the delay
  tyre's contact line (n = {n} nodes: states state.q_1..state.q_{n}), not the exact contact-line
  memory of delay-tyre (which only the co-simulation FMU of delay-tyre has).  Its error against the
  exact memory, measured at V = 0.2, L = 3, psi_0 = 0.05 from the undeformed contact line (the
  leading-edge slope jump of that start makes the convergence algebraic, about n^-4, rather than
  spectral):
  {mol_error}.
  The equations are stiff (eigenvalues of order -n^2 v/a): integrate with an implicit solver.
"""


def me_note(m: Model, pd, spec: dict, mid: str, win: bool, fmi_version: int = 2) -> str:
    me = spec["me"]
    v3 = "" if fmi_version == 2 else f"""\
FMI 3.0 Model Exchange
----------------------
This FMU implements FMI 3.0 Model Exchange (fmi3InstantiateModelExchange): its fmi3 functions
(sources/fmi3_native.c, compiled with -D{FMI3_CORE_DEFINE}=1) are a thin layer over the FMI 2.0
Model Exchange functions of the same C runtime described below (fmi3UpdateDiscreteStates for
fmi2NewDiscreteStates, fmi3GetContinuousStateDerivatives for fmi2GetDerivatives, ...; the event
indicators are also the variables event_indicator_<i>); binaries/x86_64-linux, x86_64-windows.

"""
    head = v3 + f"""\
FMI 2.0 Model Exchange
----------------------
This FMU implements FMI 2.0 Model Exchange (fmi2ModelExchange; it has no co-simulation: fmi2DoStep
and the other co-simulation functions answer fmi2Error).  The host integrates its {len(me['states'])}
continuous states (variables state.<x>, derivatives der(state.<x>): {', '.join(me['states'])})
with its own solver and tolerance and locates its {me['nz']} event indicator(s).  It is a native FMU
(shimmy-fmu's C runtime): binaries/linux64/{mid}.so{f' and binaries/win64/{mid}.dll' if win else ''}
hold the model's CasADi-generated C (the code of the co-simulation FMU of the same model) and the
fmi2 functions; sources/ holds every C file (compile with -D{ME_DEFINE}=1, see
buildDescription.xml).
* The FMI 2.0 Model Exchange state machine (sec. 3.2.3) is enforced: a call not allowed in the
  current state (Instantiated, InitializationMode, EventMode, ContinuousTimeMode, Terminated,
  Error) is fmi2Error with a message naming the call and the state, and changes nothing; so are a
  wrong array length, a NULL array and a non-finite time, state or value.  Continuous-time mode
  accepts only the (continuous) inputs; parameters are fixed after initialisation.
* Derivatives and event indicators that cannot be evaluated (not finite) are fmi2Discard (the host
  reduces its step); outputs after fmi2OK are always finite.
* fmi2Get/SetFMUstate and serialisation save time, states, mode and the FMI state, in the format of
  shimmy-fmu's STATE_FORMAT.md (the co-simulation FMU's; garbage, truncated or foreign bytes are
  fmi2Error and change nothing).
"""
    if pd.engine == "rolling-sliding":
        head += """\
* Rolling/sliding switching: event indicators z0 = stick_margin (rolling: condition 4 holds while
  >= 0) / slip_speed - slip_tol (sliding), z1 = |cos psi| - singular_tol (rolling) / 1 (sliding).  At
  an event, fmi2NewDiscreteStates switches the mode with the rules of the co-simulation FMU (slip
  start, slip zero, slip reversal, chattering guard) and reports valuesOfContinuousStatesChanged.
  The slip start and slip zero look a few microseconds ahead (the co-simulation FMU's rules); here
  the new state is given at the host's event time.  While rolling, state.p_dot and state.phi_dot are
  held (derivative 0): the no-slip constraint gives them; the outputs p_dot etc. are the constraint's.
* The towing speed v is used as given; the declaration takes v constant and the ME equations have
  no v-dot terms (the co-simulation FMU applies the exact impulsive jump instead): keep v constant.
"""
    elif me["nz"]:
        head += """\
* Boolean outputs are discrete: each has an event indicator (+0.5 where its expression is true,
  -0.5 where false); the value changes at the event the host locates there.
"""
    if m.name == "delay-tyre-mol":
        head += _MOL_ERROR.format(n=int(m.extras.get("n", 0)), mol_error=MOL_ERROR_TEXT)
    return head + "\n"


def max_internal_steps(spec: dict) -> int:
    """The cap on internal steps per fmi2DoStep: the pythonfmu FMU's for the same engine (so both runtimes
    refuse the same steps): the compiled stepper's ``max_steps_per_step`` for single-mode ODE models,
    the Python engines' ``max_internal_steps`` (integrator steps, RK4 sub-steps, memory commits) for the
    others; :data:`MAX_STEPS_PER_STEP` if the spec has none."""
    key = "max_steps_per_step" if spec["engine"] == "ode" else "max_internal_steps"
    return int(spec.get(key, MAX_STEPS_PER_STEP))


def _native_flags(win64: bool, fmi_version: int, me: bool, include: Path) -> tuple[list[str], list[str], list[str]]:
    """(flags of every source, flags of the FMI layer's files after them, headers included before each source
    with ``-include``) of a native build."""
    flags = list(NATIVE_FLAGS) + list(WIN64_FLAGS if win64 else LINUX_FLAGS)
    layer = []
    if me:
        layer.append(f"-D{ME_DEFINE}=1")
    if fmi_version == 3:
        layer.append(f"-D{FMI3_CORE_DEFINE}=1")
    forced = ["glibc_floor.h"] if not win64 and (Path(include) / "glibc_floor.h").exists() else []
    return flags, layer + list(FMI_LAYER_FLAGS), forced


def _compile(cc: str, out: Path, sources: list[Path], include: Path, what: str, win64: bool = False,
             fmi_version: int = 2, me: bool = False) -> None:
    """Compile and link the native library (:data:`NATIVE_FLAGS`; the files of :data:`FMI_LAYER_FILES` also get,
    for FMI 3, :data:`FMI3_CORE_DEFINE` (the fmi2 layer is the hidden core of the fmi3 layer), for Model
    Exchange, :data:`ME_DEFINE`, and :data:`FMI_LAYER_FLAGS`), each source through the object cache of
    :mod:`.objcache` (a source, headers and flags compiled before are not compiled again)."""
    from .objcache import CompileFailed, build_shared_library

    flags, layer, forced = _native_flags(win64, fmi_version, me, include)
    try:
        build_shared_library(cc, out, sources, flags, include_dirs=[include], forced_includes=forced,
                             file_flags={name: layer for name in FMI_LAYER_FILES})
    except CompileFailed as e:
        raise _b.BuildError(f"compiling the native FMU for {what} failed ({' '.join(e.cmd)}):\n"
                            f"{e.stderr[-4000:]}") from None


def _guard_header() -> Path:
    if not GUARD_H.exists():
        raise _b.BuildError(f"the FMI state-machine guard {GUARD_H} is missing (package data of shimmy_fmu.fmu_build)")
    return GUARD_H


def _fmi_headers(fmi_version: int = 2) -> list[Path]:
    """The FMI 2.0 headers, and for FMI 3 also the FMI 3.0 ones (fmpy ships the standard's: fmpy/c-code)."""
    import fmpy

    d = Path(fmpy.__file__).resolve().parent / "c-code"
    names = ["fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"]
    if fmi_version == 3:
        names += ["fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"]
    hs = [d / n for n in names]
    missing = [str(h) for h in hs if not h.exists()]
    if missing:
        raise _b.BuildError(f"the FMI headers are missing: {', '.join(missing)} (they come with fmpy)")
    return hs


def _build_description(mid: str, c_files: list[str], fmi_version: int = 2, me: bool = False) -> str:
    """sources/buildDescription.xml (FMI 2.0.4 refers to FMI 3.0's format, fmiVersion="3.0")."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = SubElement(root, "BuildConfiguration", {"modelIdentifier": mid})
    sfs = SubElement(bc, "SourceFileSet", {"language": "C99", "compilerOptions": "-ffp-contract=off"})
    for f in c_files:
        SubElement(sfs, "SourceFile", {"name": f})
    if fmi_version == 3:  # the schema's order: SourceFile*, PreprocessorDefinition*, ...
        SubElement(sfs, "PreprocessorDefinition", {"name": FMI3_CORE_DEFINE, "value": "1"})
    if me:
        SubElement(sfs, "PreprocessorDefinition", {"name": ME_DEFINE, "value": "1"})
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


# ---------------------------------------------------------------------------------------------
# sc_model.h
# ---------------------------------------------------------------------------------------------
def _c_ident(name: str) -> str:
    return re.sub(r"\W", "_", str(name))


def _c_num(x) -> str:
    if x is None:
        return "0.0"
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    r = repr(x)
    return r if ("." in r or "e" in r) else r + ".0"


def _c_str(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _array(ctype: str, name: str, items: list[str]) -> str:
    body = ", ".join(items) if items else "0"
    return f"static const {ctype} {name}[{max(len(items), 1)}] = {{{body}}};"


#: the generated C file of what differs between the builds of one model and kind: the identity of the build
#: (GUID, build tag) and its start values; every other file is the same text in all of them, which the object
#: cache compiles once (fmu_build/objcache.py)
BUILD_C = "sc_build.c"
#: the fixed C file (fmu_build/native/) that defines the externs of sc_layer.h (the model's data for the FMI
#: layer) from sc_model.h's macros and tables: compiled once per model and kind (it includes sc_model.h), like
#: the component, so that the FMI layer, which includes only sc_layer.h, is compiled once for all models.  A
#: fixed file rather than more generated text in sc_build.c: sc_build.c differs in every build (its GUID) and
#: is compiled every time, sc_tables.c only when sc_model.h is new; and its definitions are sc_model.h's own
#: tables, which the components use, so the two cannot disagree
TABLES_C = "sc_tables.c"


def _start_values(spec: dict) -> list[str]:
    """The start value of every variable (by value reference), as C numbers."""
    out = []
    for v in spec["variables"]:
        st = v.get("start")
        out.append(_c_num(0.0 if st is None else (1.0 if st is True else 0.0 if st is False else st)))
    return out


def build_source(spec: dict) -> str:
    """The text of :data:`BUILD_C` for ``spec``: the GUID (``{...}``, as in the modelDescription), the build tag
    of serialized FMU states (its 32 hex digits), the start values of the variables (``SC_START``) and the
    default CasADi parameter vector (``SC_P_DEFAULT``); declared in ``sc_model.h`` (for the components), all but
    ``SC_P_DEFAULT`` also in ``sc_layer.h`` (for the FMI layer)."""
    starts, p_default = _start_values(spec), [_c_num(x) for x in spec["p_default"]]
    return ("/* sc_build.c -- generated by shimmy_fmu.fmu_build.native_build: what is this build's own (its identity\n"
            "   and start values); hidden like every symbol but the FMI functions (-fvisibility=hidden). */\n"
            f"const char sc_guid[] = {_c_str('{' + spec['guid'] + '}')};\n"
            f"const char sc_build_tag[] = {_c_str(spec['guid'].replace('-', '').lower())};\n"
            f"const double sc_start[{max(len(starts), 1)}] = {{{', '.join(starts) or '0'}}};\n"
            f"const double sc_p_default[{max(len(p_default), 1)}] = {{{', '.join(p_default) or '0'}}};\n")


def model_header(spec: dict, functions: dict) -> str:
    """The text of ``sc_model.h`` for a spec (see fmu_build/native/component.h for its contents): included by the
    component and by ``sc_tables.c`` (:data:`TABLES_C`, which gives the FMI layer the model's data as the extern
    objects of ``sc_layer.h``), never by the FMI layer itself.

    Args:
        spec: the build spec (:func:`.spec._spec`).
        functions: name -> casadi.Function of ``spec["functions"]`` (for their work sizes).
    """
    V = spec["variables"]
    lines = ["/* sc_model.h -- generated by shimmy_fmu.fmu_build.native_build from the FMU's spec; do not edit. */",
             "#ifndef SC_MODEL_H", "#define SC_MODEL_H", "#include <math.h>", '#include "fmi2_guard.h"', ""]
    d = lines.append
    d(f"#define SC_MODEL_IDENTIFIER {_c_str(spec['model_identifier'])}")
    d(f"#define SC_MODEL_NAME {_c_str(spec['model'])}")
    d(f"#define SC_KIND {_c_str(spec['kind'])}")
    # the identity of the build and its start values are in sc_build.c (build_source), so that the builds of one
    # model and kind compile the same text everywhere else (fmu_build/objcache.py)
    d("extern const char sc_guid[];")
    d("extern const char sc_build_tag[];")
    d("#define SC_GUID sc_guid")
    d("#define SC_BUILD_TAG sc_build_tag")
    d(f"#define SC_MAX_STEPS_PER_STEP {max_internal_steps(spec)}L")
    d(f"#define SC_MAX_EVENTS_PER_STEP {int(spec.get('max_events_per_step', 1000))}")
    d(f"#define SC_RTOL {_c_num(spec['rtol'])}")
    d(f"#define SC_ATOL {_c_num(spec['atol'])}")
    d("")
    params = [v for v in V if v["causality"] == "parameter"]
    inputs = [v for v in V if v["causality"] == "input"]
    outputs = [v for v in V if v["causality"] == "output"]
    slot = {}
    for group in (params, inputs, outputs):
        for i, v in enumerate(group):
            slot[v["vr"]] = i
    d(f"#define SC_NV {len(V)}")
    d(f"#define SC_N_PARAMS {len(params)}")
    d(f"#define SC_N_INPUTS {len(inputs)}")
    d(f"#define SC_N_OUTPUTS {len(outputs)}")
    rows = []
    for v in V:
        init = _INITIAL.get(v.get("initial") or "", "-")
        rows.append(f"{{{v['vr']}u, '{_TYPE[v['type']]}', '{_CAUSALITY[v['causality']]}', "
                    f"'{_VARIABILITY[v['variability']]}', '{init}', {_c_str(v['name'])}}}")
    d(f"static const sg_var SC_VARS[{max(len(V), 1)}] = {{\n  " + ",\n  ".join(rows) + "};")
    d(f"extern const double sc_start[{max(len(V), 1)}];                   /* sc_build.c */")
    d("#define SC_START sc_start")
    d(_array("int", "SC_VAR_SLOT", [str(slot.get(v["vr"], -1)) for v in V]))
    d("")
    p_names = list(spec["p_names"])
    u_names = list(spec["u_names"])
    mode0 = spec["default_mode"]
    states0 = spec["modes"][mode0]["states"]
    for i, v in enumerate(params):
        d(f"#define SC_PAR_{_c_ident(v['name'])} {i}")
    role, index = [], []
    for v in params:
        if v["role"] == "param" and v["name"] in p_names:
            role.append("'p'"), index.append(str(p_names.index(v["name"])))
        elif v["role"] == "init":
            role.append("'x'"), index.append(str(states0.index(v["state"])))
        else:
            role.append("'e'"), index.append("-1")
    d(_array("char", "SC_PARAM_ROLE", role))
    d(_array("int", "SC_PARAM_INDEX", index))
    d(_array("char *const", "SC_PARAM_NAME", [_c_str(v["name"]) for v in params]))
    d(_array("double", "SC_PARAM_LO", [_c_num(-math.inf if v.get("check_min") is None else v["check_min"])
                                       for v in params]))
    d(_array("double", "SC_PARAM_HI", [_c_num(math.inf if v.get("check_max") is None else v["check_max"])
                                       for v in params]))
    d(_array("int", "SC_PARAM_LO_INCL", ["1" if v.get("min_inclusive", True) else "0" for v in params]))
    d(_array("int", "SC_PARAM_HI_INCL", ["1" if v.get("max_inclusive", True) else "0" for v in params]))
    d("")
    for i, v in enumerate(inputs):
        d(f"#define SC_IN_{_c_ident(v['name'])} {i}")
    kinds, idx, lo, hi, loi, hii = [], [], [], [], [], []
    for v in inputs:
        k, where = v["target"]
        kinds.append(f"'{k}'")
        if k == "u":
            idx.append(str(int(where)))
            lim = None
        else:
            idx.append(str(p_names.index(where)))
            lim = spec["input_limits"].get(where)
        lo.append(_c_num(-math.inf if not lim or lim[0] is None else lim[0]))
        hi.append(_c_num(math.inf if not lim or lim[1] is None else lim[1]))
        loi.append("1" if not lim or lim[2] else "0")
        hii.append("1" if not lim or lim[3] else "0")
    d(_array("char", "SC_INPUT_KIND", kinds))
    d(_array("int", "SC_INPUT_INDEX", idx))
    d(_array("char *const", "SC_INPUT_NAME", [_c_str(v["name"]) for v in inputs]))
    d(_array("double", "SC_INPUT_LO", lo))
    d(_array("double", "SC_INPUT_HI", hi))
    d(_array("int", "SC_INPUT_LO_INCL", loi))
    d(_array("int", "SC_INPUT_HI_INCL", hii))
    d("")
    for i, v in enumerate(outputs):
        d(f"#define SC_OUT_{_c_ident(v['name'])} {i}")
    d(_array("char *const", "SC_OUTPUT_NAME", [_c_str(v["name"]) for v in outputs]))
    d(_array("char", "SC_OUTPUT_TYPE", [f"'{_TYPE[v['type']]}'" for v in outputs]))
    d("")
    d(f"#define SC_NP {len(p_names)}")
    for i, n in enumerate(p_names):
        d(f"#define SC_P_{_c_ident(n)} {i}")
    d(f"extern const double sc_p_default[{max(len(spec['p_default']), 1)}];               /* sc_build.c */")
    d("#define SC_P_DEFAULT sc_p_default")
    d(f"#define SC_NU {len(u_names)}")
    for i, n in enumerate(u_names):
        d(f"#define SC_U_{_c_ident(n)} {i}")
    d(_array("double", "SC_U_DEFAULT", [_c_num(x) for x in spec["u_default"]]))
    sp_name = spec.get("speed_parameter")
    d(f"#define SC_SPEED_P {p_names.index(sp_name) if sp_name in p_names else -1}")
    d("")
    modes = list(spec["modes"])
    d(f"#define SC_NMODES {len(modes)}")
    d(f"#define SC_DEFAULT_MODE {modes.index(mode0)}")
    for j, k in enumerate(modes):
        md = spec["modes"][k]
        K = _c_ident(k)
        d(f"#define SC_MODE_{K} {j}")
        d(f"#define SC_MODE_CODE_{K} {int(spec['mode_codes'].get(k, j))}")
        d(f"#define SC_NX_{K} {len(md['states'])}")
        for i, s in enumerate(md["states"]):
            d(f"#define SC_X_{K}_{_c_ident(s)} {i}")
        d(f"#define SC_NAUX_{K} {len(md.get('aux_names', []))}")
        for i, s in enumerate(md.get("aux_names", [])):
            d(f"#define SC_AUX_{K}_{_c_ident(s)} {i}")
    d(f"#define SC_DEFAULT_NX {len(states0)}")
    d("")
    d("/* generated functions (CasADi calling convention) */")
    aliases = {}
    m0 = spec["modes"][mode0]
    for role_ in ("rhs", "aux", "ports", "dv"):
        if m0.get(role_ if role_ != "aux" else "switch"):
            aliases[m0[role_ if role_ != "aux" else "switch"]] = "DEFAULT_" + role_.upper()
    for name, f in spec["functions"].items():
        fn = functions[name]
        sym = f["symbol"]
        d(f"int {sym}(const double** arg, double** res, long long* iw, double* w, int mem);")
        for pre in ["FN_" + _c_ident(name)] + ([aliases[name]] if name in aliases else []):
            d(f"#define SC_{pre} {sym}")
            d(f"#define SC_{pre}_SZ_IW {int(fn.sz_iw())}")
            d(f"#define SC_{pre}_SZ_W {int(fn.sz_w())}")
            d(f"#define SC_{pre}_N_IN {len(f['in'])}")
            d(f"#define SC_{pre}_NOUT {int(f['out'])}")
            for j, n in enumerate(f["in"]):
                d(f"#define SC_{pre}_IN{j} {int(n)}")
    d(f"#define SC_HAS_DEFAULT_PORTS {1 if m0.get('ports') else 0}")
    d("")
    me = spec.get("me")
    if me:
        d("/* Model Exchange (fmi2_me.h, me_*.c) */")
        d(f"#define SC_ME_NX {len(me['states'])}")
        d(f"#define SC_ME_NZ {int(me['nz'])}")
        d(f"#define SC_ME_X_VR0 {int(me['x_vr0'])}")
        d(f"#define SC_ME_DX_VR0 {int(me['x_vr0']) + len(me['states'])}")
        d(f"#define SC_ME_NZV {int(me.get('nzv', 0))}")
        d(_array("char *const", "SC_ME_STATE_NAME", [_c_str(n) for n in me["states"]]))
        d(_array("double", "SC_ME_NOMINAL", [_c_num(x) for x in me["nominals"]]))
        d("")
    for pre, dct in (("EXTRA", spec.get("extra") or {}), ("CONTACT", spec.get("contact") or {})):
        for k, v in dct.items():
            if isinstance(v, bool):
                d(f"#define SC_{pre}_{_c_ident(k)} {int(v)}")
            elif isinstance(v, (int, float)):
                d(f"#define SC_{pre}_{_c_ident(k)} {_c_num(v)}")
            elif isinstance(v, list) and v and all(isinstance(z, (int, float)) for z in v):
                d(_array("double", f"SC_{pre}_{_c_ident(k)}", [_c_num(z) for z in v]))
                d(f"#define SC_{pre}_{_c_ident(k)}_N {len(v)}")
    d("")
    d("#endif")
    return "\n".join(lines) + "\n"
