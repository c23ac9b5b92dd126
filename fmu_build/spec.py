"""What both FMU builders share: the build result and error, the compiler, the model identifier,
the CasADi-generated functions of a (model, kind), the FMU specification ``spec.json`` and the FMU's
documentation.  :mod:`.build` (pythonfmu) and :mod:`.native_build` (no Python) both import it; it
imports neither."""

from __future__ import annotations

import json
import math
import re
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import ShimmyError

from . import units as _units
from .ports import PortDefinition, finite_or_none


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
        # generated under fixed names (CasADi prefixes its helpers with the name: model_casadi_sq, ...), then
        # named after the build: the same functions give the same C text in every build, which the object
        # cache (fmu_build/objcache.py) compiles once; the libraries' symbols are bound within each library
        # (-Wl,-Bsymbolic; hidden in the native FMUs), so two FMUs in one process never mix them
        sources = []
        if model_modes:
            generic = Path(m.generate_c(str(gendir), basename="model", modes=model_modes))
            for ext in (".c", ".h"):
                if generic.with_suffix(ext).exists():
                    generic.with_suffix(ext).replace(gendir / f"model_{tag}{ext}")
            sources.append(str(gendir / f"model_{tag}.c"))
        cg = ca.CodeGenerator("fmu.c", {"with_header": False})
        for g in extra:
            cg.add(g)
        cg.generate(str(gendir) + "/")
        (gendir / "fmu.c").replace(gendir / f"fmu_{tag}.c")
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
        # the flags of the in-process compiled integrator too (one definition: runtime/dopri_c.py), each
        # source through the object cache
        from shimmy_fmu.runtime.dopri_c import C_FLAGS

        from .objcache import CompileFailed, build_shared_library

        try:
            build_shared_library(cc, lib, [Path(x) for x in sources], C_FLAGS)
        except CompileFailed as e:
            raise BuildError(f"compiling the generated C failed ({' '.join(e.cmd)}):\n{e.stderr[-4000:]}") from None
        return spec, True, cc
    ser = {name: f.serialize() for name, f in fns.items()}
    (pkgdir / "functions.json").write_text(json.dumps(ser))
    return spec, False, None


def first_admissible(bound, inclusive: bool, direction: int, typ: str = "Real"):
    """The FMI (inclusive) form of a bound of a checked interval: ``bound`` itself when it is admitted,
    else the next value towards the inside (``direction`` +1 for a lower bound, -1 for an upper one):
    the next double (``math.nextafter``) for a Real, the next integer for an Integer; None for no
    (or an infinite) bound."""
    if bound is None or not math.isfinite(float(bound)):
        return None
    if inclusive:
        return int(bound) if typ == "Integer" else float(bound)
    if typ == "Integer":
        return int(math.floor(bound)) + 1 if direction > 0 else int(math.ceil(bound)) - 1
    return math.nextafter(float(bound), direction * math.inf)


#: how far inside an exclusive bound b the FMU's inclusive bound lies, relative to the larger of |b| and
#: the parameter's scale (its declared default): closer to b the models' terms leave double precision
#: (1/sigma overflows at sigma = 5e-324; an RK4 sub-step 2a/v/100 underflows to 0) and the bound
#: would be declared but not accepted
EXCLUSIVE_FLOOR = 1e-9


def inclusive_bound(bound: float, direction: int, scale, typ: str = "Real"):
    """The inclusive bound the FMU declares and checks for the exclusive ``bound`` of a declaration
    (``direction`` +1 for a lower bound, -1 for an upper one): ``bound`` moved inside by
    EXCLUSIVE_FLOOR * max(|bound|, |scale|); the next integer for an Integer; the next double when
    both are 0."""
    if typ == "Integer":
        return first_admissible(bound, False, direction, typ)
    step = EXCLUSIVE_FLOOR * max(abs(float(bound)), abs(float(scale or 0.0)))
    b = float(bound) + direction * step
    if b == float(bound):
        b = math.nextafter(float(bound), direction * math.inf)
    return b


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
            min=first_admissible(inp.min, inp.min_inclusive, +1),
            max=first_admissible(inp.max, inp.max_inclusive, -1),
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
            check_min=p.min, check_max=p.max, min_inclusive=p.min_inclusive, max_inclusive=p.max_inclusive,
            scale=float(p.default))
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
        if v["causality"] == "parameter":
            # FMI bounds are inclusive (FMI 2.0.4 sec. 2.2.7): an exclusive bound of the declaration is
            # declared, and checked by both runtimes, as the inclusive bound EXCLUSIVE_FLOOR of the
            # scale inside it, so that every declared bound is accepted (the model evaluates there) and
            # the first value beyond it refused (issue 18)
            scale = v.pop("scale", None)
            for key, incl, d in (("min", "min_inclusive", +1), ("max", "max_inclusive", -1)):
                b = v.get("check_" + key)
                if b is not None and not v.get(incl, True):
                    b = inclusive_bound(b, d, scale if scale is not None else v.get("start"), v["type"])
                    v["check_" + key], v[incl] = b, True
                v[key] = first_admissible(b, True, d, v["type"])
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
        mem=", contact-line memory" if pd.engine.startswith(("delay", "string")) else "",
        stepping=("classical RK4 with sub-steps of at most dt_max, the memory committed at each" if
                  pd.engine == "delay-towed" else "classical RK4 on (psi, Omega, q1) and the king-pin position "
                  "with sub-steps of at most dt_max, the memory committed at each" if
                  pd.engine == "string-towed" else "the memory committed at sub-steps rolling at most one point "
                  "spacing" if pd.engine == "delay-tyre" else "classical RK4 on q1 over sub-steps rolling at most "
                  "one point spacing and half a relaxation length, the memory committed at each" if
                  pd.engine == "string-tyre" else "error-controlled Dormand-Prince 5(4), parameters "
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
