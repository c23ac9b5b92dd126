"""``build_fmu``: a model declaration -> an FMI 2.0 co-simulation FMU (pythonfmu), C right-hand sides.

Pipeline (every step reads the one declaration; nothing is kept by hand):

1. resolve the parameters (``Model.resolve``: names, aliases, bounds) and take the port
   definition of the (model, kind) from :mod:`.ports`;
2. generate C with CasADi: ``Model.generate_c`` for the right-hand sides, Jacobians, auxiliary
   and switching functions of the modes, and one more generated file for the FMU's port outputs
   and the towing-speed jump; compile both into one shared library with the C compiler
   (``cc``/``gcc``, or ``$CC``) — ``-O2 -ffp-contract=off`` so the C code rounds as CasADi's own
   evaluation does, ``-Wl,-Bsymbolic`` so two FMUs' libraries never bind to each other's symbols.
   Without a compiler the functions are stored serialised by CasADi and the FMU needs casadi at
   run time (documented in the FMU and said in the build result's notes);
3. copy the runtime (:mod:`shimmy_fmu.runtime`: integrator, engine, contact rules, slave, memory) into a package
   with a **unique name per build** (``shimmy_rt_<tag>``), rewriting its imports, and write the
   specification ``spec.json`` (variables, value references, units, bounds, descriptions, start
   values, model structure, modes, events) next to it;
4. write a slave script with a unique module name (``<ModelIdentifier>_<tag>.py``) and run
   ``python -m pythonfmu build`` in a subprocess (the builder imports the script; a subprocess
   keeps the caller's ``sys.modules`` clean) with state handling and serialisation enabled and a
   generated ``documentation/index.html``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Mapping

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError

from .ports import port_definition
from .shim import STATUS_VR, install_shim
from .spec import (BuildError, BuildResult, _doc_text, _documentation, _functions, _spec, find_compiler,
                   model_identifier)

_RUNTIME = Path(__file__).resolve().parent.parent / "shimmy_fmu" / "runtime"
if not _RUNTIME.is_dir():  # installed (non-editable) layout
    import shimmy_fmu.runtime as _rt

    _RUNTIME = Path(_rt.__file__).resolve().parent

# runtime modules bundled into every FMU; the delay tyre adds its memory modules
# (fmu_contact.py imports hybrid_rules.py: the rolling/sliding rules shared with the in-process simulation)
_RUNTIME_FILES = ["cfunctions.py", "fmu_contact.py", "fmu_engine.py", "fmu_slave.py", "fmu_state.py",
                  "hybrid_rules.py", "integrator.py"]
_DELAY_FILES = ["contact_memory.py", "fmu_delay.py"]
_STRING_FILES = ["fmu_string.py"]
# the string tyre's tyre kind is the delay tyre's tyre engine with the string's leading edge
_STRING_TYRE_FILES = _DELAY_FILES + ["fmu_string_tyre.py"]


def _engine_files(engine: str) -> list[str]:
    """The runtime modules an engine needs beyond :data:`_RUNTIME_FILES`."""
    if engine == "string-tyre":
        return list(_STRING_TYRE_FILES)
    if engine.startswith("delay"):
        return list(_DELAY_FILES)
    if engine.startswith("string"):
        return list(_STRING_FILES)
    return []


def build_fmu(model: Model | str, params: Mapping[str, float] | None = None, *, kind: str = "towed-wheel",
              out_dir: str | os.PathLike, compiler: str | None = "auto", rtol: float = 1e-8,
              atol: float = 1e-10, stepper: str = "auto", runtime: str = "pythonfmu",
              fmi_version: int = 2, interface: str = "cs") -> BuildResult:
    """Build an FMI 2.0 co-simulation FMU of ``model``.

    Args:
        model: a :class:`~shimmy_fmu.equations.Model` or a registered model name.
        params: parameter overrides by name (physical parameters or aliases); they become the
            FMU's parameter start values.
        kind: ``"towed-wheel"`` (every model), ``"tyre"`` (``creep-tyre``, ``delay-tyre``,
            ``schlippe-dietrich``, ``string-tyre``) or
            ``"generic"`` (any single-mode ODE declaration without functionals: its inputs in, its
            states and declared outputs out).
        out_dir: directory for ``<ModelIdentifier>.fmu`` (created if missing).
        compiler: C compiler command, ``"auto"`` (:func:`find_compiler`) or None to force the
            documented fallback (CasADi serialisation; casadi needed at run time).
        rtol, atol: start values of the FMU's integrator tolerance parameters (default: those of the
            in-process ``simulate``, so that the FMU reproduces it).
        stepper: the FMU's integrator.  ``"c"``: the compiled Dormand–Prince of
            :mod:`shimmy_fmu.runtime.dopri_c`, the same C source and compiler flags as the in-process
            ``simulate`` uses for such models (one C call per communication step); only for an ODE
            engine with one mode, no events and no speed jump (creep-tyre, generic declarations),
            and it needs a compiler.  ``"python"``: the runtime's Python Dormand–Prince (the code of
            the in-process simulation for hybrid models).  ``"auto"`` (default): ``"c"`` where
            eligible and a compiler is found, else ``"python"``.
        runtime: ``"pythonfmu"`` (default: the pythonfmu FMU, the reference implementation) or
            ``"native"``: an FMU with no Python at all, one shared library from the same spec and the
            same generated C plus the C runtime of ``fmu_build/native/`` (see :mod:`.native_build`;
            needs a C compiler; ``stepper`` must be ``"auto"`` or ``"c"``).
        fmi_version: ``2`` (default: FMI 2.0 co-simulation) or ``3`` (FMI 3.0 co-simulation; only with
            ``runtime="native"``).
        interface: ``"cs"`` (default: co-simulation) or ``"me"``: FMI 2.0 Model Exchange (the host
            integrates; only with ``runtime="native"``; for the ODE models creep-tyre (both kinds),
            rigid-wheel (rolling/sliding as state events) and delay-tyre-mol; the delay tyre's exact
            memory has co-simulation only).

    Returns:
        :class:`BuildResult`.

    Raises:
        ParameterError: unknown model, kind or parameter, or a value outside its bounds.
        BuildError: compilation or packaging failed.
    """
    if runtime not in ("pythonfmu", "native"):
        raise ParameterError(f"build_fmu: runtime {runtime!r} is not one of 'pythonfmu', 'native'")
    if fmi_version not in (2, 3):
        raise ParameterError(f"build_fmu: fmi_version {fmi_version!r} is not one of 2, 3")
    if fmi_version == 3 and runtime != "native":
        raise ParameterError(f"build_fmu: fmi_version 3 is built by runtime 'native' only, not {runtime!r} "
                             f"(allowed: fmi_version=2 with 'pythonfmu' or 'native', fmi_version=3 with 'native')")
    if interface not in ("cs", "me"):
        raise ParameterError(f"build_fmu: interface {interface!r} is not one of 'cs' (co-simulation), 'me' (model "
                             f"exchange)")
    if interface == "me" and runtime != "native":
        raise ParameterError(f"build_fmu: interface 'me' (Model Exchange) is built by runtime 'native' only, not "
                             f"{runtime!r} (give runtime='native')")
    if runtime == "native":
        from .native_build import build_native_fmu

        return build_native_fmu(model, params, kind=kind, out_dir=out_dir, compiler=compiler, rtol=rtol, atol=atol,
                                stepper=stepper, fmi_version=fmi_version, interface=interface)
    m = get_model(model) if isinstance(model, str) else model
    values = m.resolve(params)
    pd = port_definition(m, kind)
    if stepper not in ("auto", "python", "c"):
        raise ParameterError(f"build_fmu: stepper {stepper!r} is not one of 'auto', 'c', 'python'")
    c_eligible = (pd.engine == "ode" and len(pd.modes) == 1 and not any(pd.events.values())
                  and all(md.get("dv") is None for md in pd.modes.values()))
    if stepper == "c" and not c_eligible:
        raise ParameterError(f"stepper 'c' needs a single-mode model without events or speed jumps; {m.name} ({kind}) "
                             f"has engine {pd.engine} and modes {list(pd.modes)}: use stepper='python' or 'auto'")
    if stepper == "c" and compiler is None:
        raise ParameterError("stepper 'c' needs a C compiler (compiler=None was given): use stepper='python' or "
                             "'auto'")
    if not (0 < rtol < 1 and 0 < atol <= 1):
        raise ParameterError(f"rtol={rtol!r} must be in (0, 1) and atol={atol!r} in (0, 1]")
    out = Path(out_dir).resolve()        # pythonfmu runs in a temporary folder: a relative path would land there
    out.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex[:12]
    mid = model_identifier(m.name, kind)
    pkg = f"shimmy_rt_{tag}"
    module = f"{mid}_{tag}"
    notes: list[str] = []
    cc = find_compiler() if compiler == "auto" else compiler
    if cc is not None and shutil.which(cc) is None:
        raise BuildError(f"build_fmu: compiler {cc!r} was not found; give a compiler on PATH, 'auto', or None "
                         f"(no compiled C: CasADi serialisation, needs casadi at run time)")
    if stepper == "auto":
        stepper = "c" if c_eligible and cc else "python"
    with tempfile.TemporaryDirectory(prefix="shimmy_fmu_build_") as tmp:
        tmp = Path(tmp)
        pkgdir = tmp / pkg
        pkgdir.mkdir()
        files = list(_RUNTIME_FILES) + _engine_files(pd.engine)
        if stepper == "c":
            if not cc:
                raise BuildError("stepper 'c' needs a C compiler, and none was found (set $CC)")
            files += ["dopri_c.py", "fmu_cstep.py"]
        _copy_runtime(files, pkgdir, pkg)
        fn_spec, compiled, used_cc = _functions(m, pd, tmp / "gen", pkgdir, tag, cc, notes, stepper)
        spec = _spec(m, pd, values, fn_spec, tag, mid, compiled, used_cc, rtol, atol)
        spec["library"] = f"lib_{tag}.so" if compiled else None
        spec["stepper"] = stepper
        spec["status_vr"] = STATUS_VR  # the status shim's channel to the slave (see .shim)
        spec["slave_module"] = module
        (pkgdir / "spec.json").write_text(json.dumps(spec, indent=1))
        script = tmp / f"{module}.py"
        script.write_text(_SCRIPT.format(pkg=pkg, cls=f"Slave_{tag}", model=m.name, kind=kind))
        req = tmp / "requirements.txt"
        req.write_text("numpy\n" + ("" if compiled else "casadi\n"))
        docdir = tmp / "documentation"
        docdir.mkdir()
        (docdir / "index.html").write_text(_documentation(m, pd, spec, compiled, used_cc))
        (docdir / "README.txt").write_text(_doc_text(m, pd, spec, compiled, used_cc))
        dest = out / f"{mid}.fmu"
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out), "--doc", str(docdir),
               "--handle-state", "--serialize-state", str(pkgdir), str(req)]
        env = dict(os.environ)
        env.pop("PYTHONPATH", None)
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=str(tmp), env=env)
        if r.returncode != 0 or not dest.exists():
            raise BuildError(f"pythonfmu build of {mid} failed (exit {r.returncode}):\n{r.stdout}\n{r.stderr}")
        _keep_platform(dest, compiled)
        if compiled:
            _install_status_shim(dest, spec, used_cc, tmp, notes)
        else:
            notes.append("no FMI status shim without a C compiler: errors are reported as fmi2Discard "
                         "(pythonfmu also reports Terminated), not fmi2Error")
    if not compiled:
        note = ("no C compiler found: right-hand sides are stored as CasADi serialisations; the FMU needs "
                "casadi installed in the Python environment that runs it")
        notes.append(note)
        import warnings

        warnings.warn(f"{mid}: {note}", RuntimeWarning, stacklevel=2)
    # the parameters the FMU has (a tyre FMU has only the tyre's: not the caster's l, v, I_A)
    exposed = {k: values[k] for k in pd.parameters if k in values}
    return BuildResult(dest, m.name, kind, mid, compiled, used_cc, notes, spec["guid"], tag, exposed)


def _install_status_shim(fmu: Path, spec: dict, cc: str, workdir: Path, notes: list[str]) -> None:
    """Put the FMI status shim (:mod:`.shim`) in front of pythonfmu's wrapper, so that the FMU returns
    fmi2Error for bad parameters, non-finite inputs and failed steps (pythonfmu alone gives
    fmi2Discard).  Linux only (the platform the compiled library is built for)."""
    import platform

    if platform.system() != "Linux":
        notes.append(f"no FMI status shim on {platform.system()}: errors are reported as fmi2Discard")
        return
    try:
        install_shim(fmu, spec, cc, workdir / "shim")
    except (OSError, RuntimeError) as exc:
        raise BuildError(f"build_fmu: installing the FMI status shim into {fmu.name} failed: {exc}") from exc


def _keep_platform(fmu: Path, compiled: bool) -> None:
    """Drop pythonfmu's wrappers for platforms the compiled library was not built for (an FMU must not
    claim a platform on which it cannot run)."""
    import platform
    import zipfile

    if not compiled:
        return
    here = {"Linux": "linux64", "Darwin": "darwin64", "Windows": "win64"}.get(platform.system(), "")
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            parts = item.filename.split("/")
            if len(parts) > 2 and parts[0] == "binaries" and parts[1] != here:
                continue
            zout.writestr(item, zin.read(item.filename))
    tmp.replace(fmu)


# ---------------------------------------------------------------------------------------------
_SCRIPT = '''"""FMU slave of shimmy-fmu model {model} (kind {kind}); generated, do not edit.
All code lives in the uniquely named bundled package {pkg}."""
import os as _os
import sys as _sys

from pythonfmu import Fmi2Slave

# The bundled package stays imported across instances (re-importing it at every fmi2Instantiate kept
# every copy alive: 350 kB per instantiate/free cycle, issue 18).  It is imported afresh only when the
# copy in sys.modules is stale: its directory is gone (the host deleted the extraction directory and
# unpacked the FMU again elsewhere, after unloading the binary).
_old = _sys.modules.get("{pkg}")
if _old is not None and not _os.path.isfile(_os.path.join(_os.path.dirname(_old.__file__ or ""), "spec.json")):
    for _k in [_k for _k in _sys.modules if _k == "{pkg}" or _k.startswith("{pkg}.")]:
        del _sys.modules[_k]
from {pkg} import fmu_slave as _rt

# pythonfmu 0.7.0's binary executes this script again in this namespace at every fmi2Instantiate
# and then releases one reference to the namespace that it never took.  A script whose own
# functions reference the namespace survives that; this one (its methods live in {pkg}) would
# lose its namespace, so every execution takes one reference of its own.
_sys.__dict__.setdefault("_shimmy_fmu_namespaces", []).append(globals())


class {cls}(Fmi2Slave):
    __init__ = _rt.slave_init
    to_xml = _rt.slave_to_xml
    setup_experiment = _rt.slave_setup_experiment
    enter_initialization_mode = _rt.slave_enter_initialization_mode
    exit_initialization_mode = _rt.slave_exit_initialization_mode
    do_step = _rt.slave_do_step
    terminate = _rt.slave_terminate
    get_real = _rt.slave_get_real
    get_integer = _rt.slave_get_integer
    get_string = _rt.slave_get_string
    set_string = _rt.slave_set_string
    get_boolean = _rt.slave_get_boolean
    set_real = _rt.slave_set_real
    set_integer = _rt.slave_set_integer
    set_boolean = _rt.slave_set_boolean
    _get_fmu_state = _rt.slave_get_fmu_state
    _set_fmu_state = _rt.slave_set_fmu_state
    _fmu_state_to_bytes = staticmethod(_rt.state_to_bytes)
    _fmu_state_from_bytes = staticmethod(_rt.state_from_bytes)
    __del__ = _rt.slave_del
'''

_IMPORT = re.compile(r"^\s*(from|import)\s+shimmy_fmu\b", re.M)


def _copy_runtime(files: list[str], pkgdir: Path, pkg: str) -> None:
    """Copy runtime modules into the bundled package, pointing their imports at it."""
    for f in files:
        src = _RUNTIME / f
        if not src.exists():
            raise BuildError(f"runtime module {src} is missing (needed inside the FMU)")
        text = src.read_text(encoding="utf-8")
        text = text.replace("shimmy_fmu.runtime.", f"{pkg}.").replace("shimmy_fmu.runtime", pkg)
        text = text.replace("from shimmy_fmu.errors import", f"from {pkg}._errors import")
        left = [ln for ln in text.splitlines() if _IMPORT.match(ln)]
        if left:
            raise BuildError(f"runtime module {f} imports the project ({left[0].strip()!r}); FMU code may "
                             f"import only numpy and its own package")
        (pkgdir / f).write_text(text, encoding="utf-8")
    (pkgdir / "_errors.py").write_text(
        '"""Error classes of the bundled runtime (the FMU never imports the host\'s shimmy_fmu)."""\n\n\n'
        "class ShimmyError(Exception):\n    pass\n\n\nclass AnalysisError(ShimmyError, RuntimeError):\n    pass\n\n\n"
        "class ParameterError(ShimmyError, ValueError):\n    pass\n", encoding="utf-8")
    (pkgdir / "__init__.py").write_text(f'"""Runtime of one shimmy-fmu FMU build ({pkg})."""\n', encoding="utf-8")


