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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import casadi as ca

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError, ShimmyError

from . import units as _units
from .ports import PortDefinition, finite_or_none, port_definition
from .shim import STATUS_VR, install_shim

_RUNTIME = Path(__file__).resolve().parent.parent / "shimmy_fmu" / "runtime"
if not _RUNTIME.is_dir():  # installed (non-editable) layout
    import shimmy_fmu.runtime as _rt

    _RUNTIME = Path(_rt.__file__).resolve().parent

# runtime modules bundled into every FMU; the delay tyre adds its memory modules
# (fmu_contact.py imports hybrid_rules.py: the rolling/sliding rules shared with the in-process simulation)
_RUNTIME_FILES = ["cfunctions.py", "fmu_contact.py", "fmu_engine.py", "fmu_slave.py", "fmu_state.py",
                  "hybrid_rules.py", "integrator.py"]
_DELAY_FILES = ["contact_memory.py", "fmu_delay.py"]


class BuildError(ShimmyError):
    """The FMU could not be built (compiler or packaging failure); the message says which step."""


@dataclass
class BuildResult:
    """What :func:`build_fmu` produced.

    Attributes:
        fmu: path of the written ``<ModelIdentifier>.fmu``.
        model, kind: what was built.
        model_identifier: the FMI model identifier (also the file name).
        compiled: True if the right-hand sides are compiled C; False in the casadi fallback.
        compiler: the compiler command used (None in the fallback).
        notes: human-readable remarks (fallbacks, runtime requirements).
        guid, build_tag: identity of this build (the tag names the bundled code uniquely).
        parameters: the FMU's parameters with their start values (only those the FMU has: a tyre
            FMU lists the tyre's, not the caster's l, v, I_A).
    """

    fmu: Path
    model: str
    kind: str
    model_identifier: str
    compiled: bool
    compiler: str | None
    notes: list[str] = field(default_factory=list)
    guid: str = ""
    build_tag: str = ""
    parameters: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: {"fmu", "model", "kind", "model_identifier", "compiled", "compiler", "notes", ...}."""
        return {"fmu": str(self.fmu), "model": self.model, "kind": self.kind,
                "model_identifier": self.model_identifier, "compiled": self.compiled, "compiler": self.compiler,
                "notes": list(self.notes), "guid": self.guid, "build_tag": self.build_tag,
                "parameters": dict(self.parameters)}


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang`` on PATH; None if none
    (the rule of the in-process compiled integrator, :func:`shimmy_fmu.runtime.dopri_c.find_compiler`)."""
    from shimmy_fmu.runtime.dopri_c import find_compiler as _find

    return _find()


def model_identifier(model_name: str, kind: str) -> str:
    """The FMI model identifier (and FMU file stem) of a model and kind, e.g. ``shimmy_rigid_wheel_towed_wheel``."""
    return "shimmy_" + re.sub(r"\W", "_", model_name) + "_" + re.sub(r"\W", "_", kind)


def build_fmu(model: Model | str, params: Mapping[str, float] | None = None, *, kind: str = "towed-wheel",
              out_dir: str | os.PathLike, compiler: str | None = "auto", rtol: float = 1e-8,
              atol: float = 1e-10, stepper: str = "auto", runtime: str = "pythonfmu") -> BuildResult:
    """Build an FMI 2.0 co-simulation FMU of ``model``.

    Args:
        model: a :class:`~shimmy_fmu.equations.Model` or a registered model name.
        params: parameter overrides by name (physical parameters or aliases); they become the
            FMU's parameter start values.
        kind: ``"towed-wheel"`` (every model), ``"tyre"`` (``creep-tyre``, ``delay-tyre``) or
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

    Returns:
        :class:`BuildResult`.

    Raises:
        ParameterError: unknown model, kind or parameter, or a value outside its bounds.
        BuildError: compilation or packaging failed.
    """
    if runtime not in ("pythonfmu", "native"):
        raise ParameterError(f"build_fmu: runtime {runtime!r} is not one of 'pythonfmu', 'native'")
    if runtime == "native":
        from .native_build import build_native_fmu

        return build_native_fmu(model, params, kind=kind, out_dir=out_dir, compiler=compiler, rtol=rtol, atol=atol,
                                stepper=stepper)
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
        files = list(_RUNTIME_FILES) + (list(_DELAY_FILES) if pd.engine.startswith("delay") else [])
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
import sys as _sys

from pythonfmu import Fmi2Slave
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


def _dense(f: ca.Function, name: str) -> ca.Function:
    ins = f.sx_in()
    return ca.Function(name, ins, [ca.densify(f.call(ins)[0])])


def _mode_parts(m: Model, pd: PortDefinition, k: str) -> dict:
    """States, symbols and CasADi functions of FMU mode ``k``: the model's own mode, or a mode the port
    definition derives from the declaration (e.g. the tyre kind's substituted equations)."""
    md = pd.modes[k]
    u = _u_sym(m, pd)
    if "rhs" in md:
        x = md["x"]
        aux = ca.vertcat(*md.get("aux", [])) if md.get("aux") else ca.SX(0, 1)
        return {"x": x, "states": list(md["states"]), "aux_names": list(md.get("aux_names", [])),
                "rhs": ca.Function(f"fmu_{k}_rhs", [x, u, m.p_sym], [ca.densify(ca.vertcat(md["rhs"]))]),
                "aux": ca.Function(f"fmu_{k}_aux", [x, u, m.p_sym], [ca.densify(aux)]), "own": True}
    return {"x": m.x_sym(k), "states": list(m.state_names(k)), "aux_names": m.aux_names(k),
            "rhs": m.rhs_function(k), "aux": m.aux_function(k), "own": False}


def _u_sym(m: Model, pd: PortDefinition) -> ca.SX:
    return pd.extra["u_sym"] if "u_sym" in pd.extra else m.u_sym


def _u_names(m: Model, pd: PortDefinition) -> tuple[list[str], list[float]]:
    if "u_sym" in pd.extra:
        return list(pd.extra["u_names"]), [float(x) for x in pd.extra["u_default"]]
    names = list(m.inputs) + list(m.functionals)
    return names, [float(m.inputs[n].start) if n in m.inputs else 0.0 for n in names]


def _functions(m: Model, pd: PortDefinition, gendir: Path, pkgdir: Path, tag: str, cc: str | None,
               notes: list[str], stepper: str = "python", generated: dict | None = None) -> tuple[dict, bool, str | None]:
    """Generate (and compile) every function the FMU evaluates; returns (function spec, compiled, compiler).

    ``generated`` (a dict, for the native runtime): receives ``"sources"`` (the generated C files) and
    ``"functions"`` (name -> casadi.Function), and nothing is compiled."""
    gendir.mkdir(parents=True, exist_ok=True)
    modes = list(pd.modes)
    fns: dict[str, ca.Function] = {}
    extra: list[ca.Function] = []
    model_modes = []
    u = _u_sym(m, pd)
    for k in modes:
        parts = _mode_parts(m, pd, k)
        if not parts["own"]:
            model_modes.append(k)
        for role in ("rhs", "aux"):
            f = parts[role]
            if parts["own"]:
                fns[f"{k}_{role}"] = f
                extra.append(f)
            elif f.sparsity_out(0).is_dense():
                fns[f"{k}_{role}"] = f
            else:
                g = _dense(f, f"dense_{k}_{role}")
                fns[f"{k}_{role}"] = g
                extra.append(g)
        ins = [parts["x"], u, m.p_sym]
        if pd.modes[k].get("ports") is not None:
            g = ca.Function(f"ports_{k}", ins, [ca.densify(ca.vertcat(pd.modes[k]["ports"]))])
            fns[f"{k}_ports"] = g
            extra.append(g)
        if pd.modes[k].get("dv") is not None:
            g = ca.Function(f"dv_{k}", ins, [ca.densify(ca.vertcat(pd.modes[k]["dv"]))])
            fns[f"{k}_dv"] = g
            extra.append(g)
    for name, g in pd.extra.get("functions", {}).items():
        fns[name] = g
        extra.append(g)
    spec = {}
    for name, f in fns.items():
        spec[name] = {"symbol": f.name(), "in": [int(f.size1_in(i) * f.size2_in(i)) for i in range(f.n_in())],
                      "out": int(f.size1_out(0) * f.size2_out(0))}
    if cc:
        sources = []
        if model_modes:
            sources.append(m.generate_c(str(gendir), basename=f"model_{tag}", modes=model_modes))
        cg = ca.CodeGenerator(f"fmu_{tag}.c", {"with_header": False})
        for g in extra:
            cg.add(g)
        cg.generate(str(gendir) + "/")
        sources.append(str(gendir / f"fmu_{tag}.c"))
        if stepper == "c":
            from shimmy_fmu.runtime.dopri_c import c_source

            k = modes[0]
            f = fns[f"{k}_rhs"]
            src = gendir / f"stepper_{tag}.c"
            src.write_text(c_source(f.name(), f.size1_in(0), f.size1_in(1), f.size1_in(2), f.sz_iw(), f.sz_w()))
            sources.append(str(src))
        if generated is not None:
            generated.update(sources=sources, functions=fns)
            return spec, True, cc
        lib = pkgdir / f"lib_{tag}.so"
        # the flags of the in-process compiled integrator too (one definition: runtime/dopri_c.py)
        from shimmy_fmu.runtime.dopri_c import compile_command

        cmd = compile_command(cc, lib, sources)
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise BuildError(f"compiling the generated C failed ({' '.join(cmd)}):\n{r.stderr[-4000:]}")
        return spec, True, cc
    ser = {name: f.serialize() for name, f in fns.items()}
    (pkgdir / "functions.json").write_text(json.dumps(ser))
    return spec, False, None


def _var(name, vr, typ, causality, variability, description, role, **kw) -> dict:
    d = {"name": name, "vr": vr, "type": typ, "causality": causality, "variability": variability,
         "description": description, "role": role}
    d.update(kw)
    return d


def _spec(m: Model, pd: PortDefinition, values: dict, fn_spec: dict, tag: str, mid: str, compiled: bool,
          cc: str | None, rtol: float, atol: float) -> dict:
    variables: list[dict] = []

    def add(*a, **kw):
        variables.append(_var(a[0], len(variables), *a[1:], **kw))

    p_syms = {n: p.symbol for n, p in m.parameters.items()}
    u_list, u_default = _u_names(m, pd)
    u_sym = _u_sym(m, pd)
    for inp in pd.inputs:
        add(inp.name, "Real", "input", "continuous", inp.description, "input", unit=inp.unit,
            start=float(values[inp.target[1]]) if inp.target[0] == "p" else float(inp.start),
            min=inp.min if inp.min is not None and inp.min_inclusive else None, max=inp.max,
            target=list(inp.target))
    # honest output dependencies: structural dependence of each port expression on each input,
    # and on the speed input through the velocity jump
    deps: list[set] = [set() for _ in pd.outputs]
    for i, o in enumerate(pd.outputs):
        if o.depends is not None:
            deps[i].update(o.depends)
    for k, md in pd.modes.items():
        if md.get("ports") is None:   # outputs computed by the runtime (memory): declared dependencies
            continue
        ports = ca.vertcat(md["ports"])
        jump = md.get("dv")
        x = _mode_parts(m, pd, k)["x"]
        jumped = set()
        if jump is not None:
            jv = ca.vertcat(jump)
            jumped = {i for i in range(x.numel()) if not (jv[i].is_zero())}
        for i in range(len(pd.outputs)):
            e = ports[i]
            for inp in pd.inputs:
                kind_, where = inp.target
                sym = u_sym[int(where)] if kind_ == "u" else p_syms[where]
                if ca.depends_on(e, sym):
                    deps[i].add(inp.name)
                if kind_ == "p" and where == pd.speed_parameter and any(ca.depends_on(e, x[j]) for j in jumped):
                    deps[i].add(inp.name)
    order = [i.name for i in pd.inputs]
    for o, d in zip(pd.outputs, deps):
        if o.type == "Boolean":
            add(o.name, "Boolean", "output", "discrete", o.description, "output", initial="calculated",
                dependencies=[n for n in order if n in d])
        else:
            add(o.name, "Real", "output", "continuous", o.description, "output", unit=o.unit, initial="calculated",
                min=o.min, max=o.max, dependencies=[n for n in order if n in d])
    if len(pd.mode_codes) > 1:
        add("mode", "Integer", "output", "discrete",
            "active mode: " + ", ".join(f"{c} {n}" for n, c in pd.mode_codes.items()), "mode_code",
            initial="calculated", dependencies=[], min=min(pd.mode_codes.values()), max=max(pd.mode_codes.values()))
    for n in pd.parameters:
        p = m.parameters[n]
        add(n, "Real", "parameter", "fixed", f"{p.description} ({p.ref})" if p.ref else p.description, "param",
            unit=p.unit, initial="exact", start=float(values[n]), min=finite_or_none(p.min), max=finite_or_none(p.max),
            check_min=p.min, check_max=p.max, min_inclusive=p.min_inclusive, max_inclusive=p.max_inclusive)
    for s in pd.init_states:
        st = m.states[s]
        add(f"{s}_0", "Real", "parameter", "fixed", f"initial value of {s}: {st.description}", "init",
            unit=st.unit, initial="exact", start=float(pd.extra.get("init_start", {}).get(s, st.start)), state=s,
            check_min=-float("inf"), check_max=float("inf"))
    for xp in pd.extra.get("parameters", []):
        add(xp["name"], xp.get("type", "Real"), "parameter", "fixed", xp["description"], "param", unit=xp.get("unit", "1"),
            initial="exact", start=xp["start"], min=xp.get("min"), max=xp.get("max"), check_min=xp.get("min"),
            check_max=xp.get("max"), min_inclusive=xp.get("min_inclusive", True))
    if pd.extra.get("solver", "dopri") != "dopri":
        return _finish_spec(m, pd, values, fn_spec, tag, mid, compiled, cc, rtol, atol, variables, u_list, u_default)
    add("rtol", "Real", "parameter", "fixed", "relative tolerance of the FMU's internal Dormand-Prince 5(4) "
        "integrator (the same code as the in-process simulation)", "param", unit="1", initial="exact",
        start=float(rtol), min=0.0, max=1.0, check_min=0.0, check_max=1.0, min_inclusive=False, max_inclusive=False)
    # atol <= 1: a tolerance of one unit of the state (1 rad, 1 m, 1 rad/s) is no error control at all
    add("atol", "Real", "parameter", "fixed", "absolute tolerance of the internal integrator (in the units "
        "of each state)", "param", unit="1", initial="exact", start=float(atol), min=0.0, max=1.0, check_min=0.0,
        check_max=1.0, min_inclusive=False)
    return _finish_spec(m, pd, values, fn_spec, tag, mid, compiled, cc, rtol, atol, variables, u_list, u_default)


def _finish_spec(m, pd, values, fn_spec, tag, mid, compiled, cc, rtol, atol, variables, u_list, u_default) -> dict:
    import pythonfmu

    unit_names = sorted({v["unit"] for v in variables if v["type"] == "Real"})
    units = [{"name": u, "base": _units.base_unit(u) or {}} for u in unit_names]
    for v in variables:
        for key in ("check_min", "check_max"):
            if key in v and v[key] in (float("inf"), -float("inf")):
                v[key] = None
    modes = {}
    for k in pd.modes:
        parts = _mode_parts(m, pd, k)
        aux_names = parts["aux_names"]
        evs = []
        for e in pd.events.get(k, []):
            e = dict(e)
            e["index"] = aux_names.index(e["name"])
            g = e.get("guard")
            if g is not None:
                g = dict(g)
                g["index"] = m.aux_names(e["target"]).index(g.pop("mode_event"))
                e["guard"] = g
            evs.append(e)
        modes[k] = {"states": parts["states"], "rhs": f"{k}_rhs", "switch": f"{k}_aux",
                    "aux_names": aux_names, "ports": f"{k}_ports" if pd.modes[k].get("ports") is not None else None,
                    "dv": f"{k}_dv" if pd.modes[k].get("dv") is not None else None, "events": evs}
    input_limits = {}
    for inp in pd.inputs:
        if inp.target[0] == "p":
            p = m.parameters[inp.target[1]]
            input_limits[inp.target[1]] = [p.min if p.min > -float("inf") else None,
                                           p.max if p.max < float("inf") else None,
                                           p.min_inclusive, p.max_inclusive]
    return {
        "model": m.name, "kind": pd.kind, "model_identifier": mid, "guid": str(uuid.uuid4()), "build_tag": tag,
        "description": pd.description, "generation_tool": f"shimmy-fmu (pythonfmu {pythonfmu.__version__})",
        "version": "0.1.0", "engine": pd.engine, "compiled": compiled, "compiler": cc,
        "functions": fn_spec, "variables": variables, "units": units,
        "default_experiment": ({**pd.default_experiment, "tolerance": float(rtol)}
                               if "tolerance" in pd.default_experiment else dict(pd.default_experiment)),
        "p_names": list(m.parameters), "p_default": [float(values[n]) for n in m.parameters],
        "u_names": u_list, "u_default": u_default,
        "modes": modes, "default_mode": m.default_mode if m.default_mode in modes else list(modes)[0],
        "mode_codes": pd.mode_codes, "speed_parameter": pd.speed_parameter, "input_limits": input_limits,
        "rtol": float(rtol), "atol": float(atol), "max_events_per_step": 1000,
        # bounded work per doStep (issue 13: fmi2Error within about a second): internal steps of the
        # Python engines (measured on the 2-core build machine under load: up to ~200 us per step of the
        # rigid wheel, i.e. ~1 s), and of the compiled stepper (fmu_cstep.py, ~3 us per step)
        "max_internal_steps": 5000, "max_steps_per_step": 200_000, "extra": pd.extra.get("spec", {}),
        "contact": pd.extra.get("contact"),
    }


_HOST_NOTE = """\
Running this FMU
----------------
The FMU is a pythonfmu FMU: binaries/linux64/{mid}.so embeds no Python interpreter but runs
inside the Python of the host.
* Python hosts (fmpy, libcosimpy, ...): the FMU runs in the host's interpreter; that environment
  must provide numpy{casadi}.
* Non-Python hosts (C programs, the FMU Compliance Checker, Simulink, ...): the status shim
  (binaries/linux64/{mid}.so) loads the shared libpython recorded at build ({libpython}) when the
  host has no Python, and puts {python} first on the process's PATH while the first
  fmi2Instantiate starts pythonfmu's embedded interpreter (it takes its prefix, and so its
  site-packages, from the python3 it finds first on PATH; the host's PATH is restored after).  So on the build machine a plain host works.  Elsewhere set SHIMMY_FMU_LIBPYTHON to the
  shared libpython of a Python environment holding numpy and SHIMMY_FMU_PYTHON to its python3;
  when the library is missing, fmi2Instantiate logs what to install or set and returns NULL.
  The older recipe works too: preload that libpython and put the environment's bin first on PATH:
    PY=/path/to/env/bin/python3
    export LD_PRELOAD=$($PY -c "import sysconfig,os;print(os.path.join(sysconfig.get_config_var('LIBDIR'),sysconfig.get_config_var('INSTSONAME')))")
    export PATH=$(dirname $PY):$PATH
  (needsExecutionTool="true").  Free every instance before exit(): an
  atexit handler of the host registered before the first fmi2Instantiate that frees an instance
  crashes inside pythonfmu (so does its wrapper alone if registered before loading the binary).
  Value references 0x7FFFFFF0 and 0x7FFFFFF1 are reserved (fmi2Error).
* All code of this FMU is in resources/{pkg}/ (a package name unique to this build), so several
  FMUs and several builds run side by side in one process, whatever shimmy_fmu the host imported.
* Right-hand sides: {rhs}.
* Inputs are held constant over each communication step; internal sub-steps make any
  communication step size correct: {stepping}.  The tolerance passed to fmi2SetupExperiment is
  not used (set the parameters rtol/atol), so every importer runs the same integration.
* fmi2GetFMUstate/SetFMUstate/SerializeFMUstate save all hidden state (integrator, mode, time{mem},
  the FMI state).  Serialized states are plain data in a versioned format (magic "SHIMMYS1",
  version, runtime, model identifier, build tag = the GUID's hex digits, payload length, FNV-1a
  checksum, then numbers; never pickle): empty, garbage, truncated or altered bytes and states of
  another FMU or build give fmi2Error at fmi2DeSerializeFMUstate / fmi2SetFMUstate, naming the
  field, and the instance is unchanged.
* Errors.  pythonfmu 0.7.0 alone cannot return fmi2Error; builds with a C compiler put a small C
  status shim in front of its wrapper (binaries/linux64/{mid}.so; the wrapper is
  {mid}_pythonfmu.so beside it).  With it: the FMI 2.0 co-simulation state machine is enforced (a
  call not allowed in the current state, setting an output, a calculated parameter, a fixed
  parameter after initialisation or a variable of another type, a NaN or infinite communication
  point or step: fmi2Error naming the call and the state, nothing changed); every parameter has an
  upper bound (max); each fmi2DoStep is capped in internal steps and answers fmi2Error saying what
  diverged; no output is NaN or infinite with fmi2OK; an out-of-bounds parameter gives fmi2Error at
  fmi2ExitInitializationMode with a logged message (category logStatusError) naming parameter,
  value and bounds, and every later fmi2DoStep gives fmi2Error; fmi2SetReal with a NaN or
  infinite value gives fmi2Error naming the variable and takes no value of that call; a value
  reference that is not a variable (not in 0..n-1) gives fmi2Error in every get and set; a step at
  the wrong time or of non-positive size gives fmi2Error and leaves the state at the start of the
  step; a step that fails inside the model gives fmi2Error with its traceback logged, and steps
  are refused until fmi2SetFMUstate restores a saved state.  After an fmi2Fatal (an exception
  escaping the Python code; ours catch them all) only fmi2FreeInstance is accepted, and it is
  safe.  When the calling host is libcosim (decided per instance: fmi2Instantiate called from a
  library libcosim*), which aborts the process on an error during initialisation, such an error
  is answered with fmi2Warning and the first fmi2DoStep with fmi2Error.  Without a C
  compiler (the casadi fallback) there is no shim: the same refusals are fmi2Discard (pythonfmu
  also reports Terminated).  Turn logging on to see the messages.
"""


def _doc_text(m: Model, pd: PortDefinition, spec: dict, compiled: bool, cc: str | None,
              host_note: str | None = None) -> str:
    lines = [f"{spec['model_identifier']}: FMI 2.0 co-simulation FMU of shimmy-fmu model '{m.name}', "
             f"kind '{pd.kind}'", "", pd.description, "", pd.documentation, "", "Variables", "---------"]
    for v in spec["variables"]:
        unit = f" [{v['unit']}]" if v["type"] == "Real" else ""
        start = f" start={v['start']!r}" if v.get("start") is not None else ""
        dep = ""
        if v["causality"] == "output":
            dep = " depends on: " + (", ".join(v["dependencies"]) or "no input")
        lines.append(f"  vr {v['vr']:3d} {v['causality']:9s} {v['type']:7s} {v['name']}{unit}{start}: "
                     f"{v['description']}{dep}")
    from .shim import build_python

    libpython, python = build_python()
    lines += ["", host_note if host_note is not None else _HOST_NOTE.format(
        mid=spec["model_identifier"], pkg=f"shimmy_rt_{spec['build_tag']}",
        libpython=libpython or "none: this Python has no shared libpython", python=python or "(none)",
        casadi="" if compiled else " and casadi (this build had no C compiler)",
        rhs=(f"CasADi-generated C compiled at build time with {cc}, loaded with ctypes" if compiled else
             "CasADi serialisations (no C compiler at build time): casadi is needed at run time"),
        mem=", contact-line memory" if pd.engine.startswith("delay") else "",
        stepping=("classical RK4 with sub-steps of at most dt_max, the memory committed at each" if
                  pd.engine == "delay-towed" else "the memory committed at sub-steps rolling at most one point "
                  "spacing" if pd.engine == "delay-tyre" else "error-controlled Dormand-Prince 5(4), parameters "
                  "rtol/atol, " + ("the same compiled Dormand-Prince as the in-process simulation (one C source "
                                   "and the same compiler flags; simulate's stepper 'c', its default for this "
                                   "model), one C call per communication step" if spec.get("stepper") == "c" else
                                   "the runtime's Python Dormand-Prince, the same code as the in-process "
                                   "simulation (simulate's stepper 'python')"))),
        "", "Model documentation (the declaration's docstring)", "-----------------------------------", m.doc]
    return "\n".join(lines)


def _documentation(m: Model, pd: PortDefinition, spec: dict, compiled: bool, cc: str | None,
                   host_note: str | None = None) -> str:
    import html

    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + html.escape(spec["model_identifier"])
            + "</title></head><body><pre>\n" + html.escape(_doc_text(m, pd, spec, compiled, cc, host_note))
            + "\n</pre></body></html>\n")
