"""Co-simulation scenarios: a TOML file (or a dict) naming FMUs, couplings and the experiment.

The annotated example ``examples/scenarios/creep_tyre_on_caster.toml`` is the documentation of the
format; the contract (issue 10, sec. 9) is::

    connections = [["car.vx", "tyre.vx"], ["tyre.Fy", "car.Fy"]]   # [output, input]
    record = ["car.psi"]

    [experiment]
    t_end = 3.0
    step = 1e-4
    algorithm = "gauss-seidel"          # "jacobi" | "gauss-seidel" | "iterative"

    [fmus.car]
    path = "vehicles/caster.fmu"        # relative to the scenario file
    start = { l = 0.21, psi_0 = 0.01 }

    [fmus.tyre]
    model = "creep-tyre"                # built on the fly with build_fmu
    kind = "tyre"
    params = { a = 0.05, sigma = 0.15 }

Three steps, each reporting every problem at once:

* :func:`load_scenario` parses and checks the *form* (keys, types, numbers, paths) and raises
  :class:`ScenarioError` listing every problem;
* :func:`validate_scenario` builds the FMUs given by ``model`` (cached), reads every
  ``modelDescription.xml`` and checks the *couplings* against them (names, causality, inputs fed
  twice or not at all, types, units from each FMU's ``UnitDefinitions``, algebraic loops through
  direct feedthrough from ``ModelStructure``); it returns a list of :class:`Problem`;
* :func:`~shimmy_fmu.harness.cosim.run_scenario` runs it (raises :class:`ScenarioError` if the
  validation found an error).
"""

from __future__ import annotations

import hashlib
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from shimmy_fmu.errors import ParameterError

from .vehicle import caster_vehicle_model

ALGORITHMS = ("jacobi", "gauss-seidel", "iterative")
_TOP_KEYS = {"name", "description", "fmus", "connections", "record", "plot", "experiment", "perturbation", "output"}
_FMU_KEYS = {"path", "model", "kind", "params", "start", "stepper", "runtime", "description"}
_EXP_KEYS = {"t_start", "t_end", "step", "algorithm", "order", "tolerance", "abs_tolerance", "max_iterations",
             "inputs", "adaptive", "output_interval", "omega", "coarse_phase"}
_ADAPTIVE_KEYS = {"tolerance", "min_step", "max_step"}
_PERT_KEYS = {"input", "shape", "amplitude", "t_start", "duration"}
_OUTPUT_KEYS = {"csv", "plot", "summary"}
_CONN_KEYS = {"from", "to", "cast"}

#: Models a scenario may build on the fly besides the registered ones of ``shimmy_fmu.equations``:
#: name -> factory returning a :class:`~shimmy_fmu.equations.Model` (its parameters are then set
#: with the scenario's ``params``).  Extend with :func:`register_model`.
HARNESS_MODELS: dict[str, Callable[[], Any]] = {}


def register_model(name: str, factory: Callable[[], Any]) -> None:
    """Make ``model = name`` in a scenario build ``factory()`` (a declaration) with ``build_fmu``."""
    HARNESS_MODELS[name] = factory


register_model("caster-vehicle", caster_vehicle_model)

#: file suffix -> reader ``(path, cache_dir=...) -> (scenario dict, base folder)`` for scenario files
#: that are not TOML.  :mod:`.ssp` registers ``".ssp"``: the SSP module depends on this one, never
#: the other way round (no import circle).
SCENARIO_READERS: dict[str, Callable[..., tuple[dict, Path]]] = {}


def register_reader(suffix: str, reader: Callable[..., tuple[dict, Path]]) -> None:
    """Make :func:`load_scenario` read files ending in ``suffix`` (e.g. ``".ssp"``) with ``reader``."""
    SCENARIO_READERS[suffix.lower()] = reader


@dataclass(frozen=True)
class Problem:
    """One thing wrong (``severity="error"``) or worth knowing (``"warning"``) about a scenario.

    Attributes:
        severity: "error" (the scenario will not run) or "warning" (it runs; the result says so).
        fmu: the FMU instance name ("" for the scenario as a whole).
        variable: the variable ("" if the problem is not about one).
        rule: a short key of the rule broken: "syntax", "key", "value", "path", "unknown-fmu",
            "unknown-variable", "causality", "fed-twice", "unconnected", "type", "units",
            "algebraic-loop", "capability", "build", "start", "coarse-step", "order".
        message: the full sentence, naming the thing, the value, what is allowed and the remedy.
    """

    severity: str
    fmu: str
    variable: str
    rule: str
    message: str

    @property
    def where(self) -> str:
        return ".".join(p for p in (self.fmu, self.variable) if p) or "scenario"

    def __str__(self) -> str:
        return f"{self.severity}: {self.where}: {self.message} [{self.rule}]"

    def to_dict(self) -> dict:
        return {"severity": self.severity, "fmu": self.fmu, "variable": self.variable, "rule": self.rule,
                "message": self.message}


class ScenarioError(ParameterError):
    """A scenario that cannot be loaded or run; ``problems`` holds every problem found."""

    def __init__(self, problems: list[Problem], source: str = "scenario"):
        self.problems = list(problems)
        self.source = source
        errors = [p for p in self.problems if p.severity == "error"]
        super().__init__(f"{source}: {len(errors)} problem(s): " + "; ".join(str(p) for p in errors))

    def lines(self) -> list[str]:
        """One line per problem (errors first), as the CLI prints them:
        ``shimmy-fmu: error: FILE: fmu.variable: message [rule]``."""
        ps = sorted(self.problems, key=lambda p: p.severity != "error")
        return [f"shimmy-fmu: {p.severity}: {self.source}: {p.where}: {p.message} [{p.rule}]" for p in ps]


@dataclass
class FmuSpec:
    """One FMU of a scenario: a file (``path``) or a declaration built on the fly (``model``)."""

    name: str
    path: Path | None = None
    model: str | None = None
    kind: str = "generic"
    params: dict[str, float] = field(default_factory=dict)
    start: dict[str, Any] = field(default_factory=dict)
    stepper: str = "auto"
    runtime: str = "pythonfmu"     # build_fmu's runtime: "pythonfmu" or "native" (no Python)


@dataclass
class Connection:
    """``src_fmu.src_var`` (an output) drives ``dst_fmu.dst_var`` (an input); ``cast`` allows an
    Integer/Boolean output into a Real input."""

    src_fmu: str
    src_var: str
    dst_fmu: str
    dst_var: str
    cast: bool = False

    @property
    def src(self) -> str:
        return f"{self.src_fmu}.{self.src_var}"

    @property
    def dst(self) -> str:
        return f"{self.dst_fmu}.{self.dst_var}"


@dataclass
class Experiment:
    """Time span, communication step and coupling algorithm with its options.

    Attributes:
        t_start, t_end, step: [s]; ``step`` is the communication (macro) step.
        algorithm: "jacobi", "gauss-seidel" or "iterative" (rollback to a fixed point).
        order: Gauss–Seidel order (FMU names); None = derived from the feedthrough graph.
        tolerance, abs_tolerance: iterative coupling converges when every coupled input changes by
            at most ``abs_tolerance + tolerance * |value|`` between iterations.
        max_iterations: iterations per macro step (iterative).
        inputs: iterative: "end" (inputs held at the newest end-of-step values: implicit) or
            "midpoint" (the mean of start and end values: second order in the step).
        adaptive: None or {"tolerance", "min_step", "max_step"}: iterative macro steps halved or
            doubled from the first-iteration coupling residual.
        output_interval: sample spacing of the recorded variables (a multiple of ``step``).
        omega: the dominant angular frequency [rad/s] if known analytically (else estimated from the
            recorded response) for the coarse-coupling warning; coarse_phase its threshold [rad].
    """

    t_end: float
    step: float
    t_start: float = 0.0
    algorithm: str = "jacobi"
    order: list[str] | None = None
    tolerance: float = 1e-8
    abs_tolerance: float = 1e-10
    max_iterations: int = 20
    inputs: str = "end"
    adaptive: dict[str, float] | None = None
    output_interval: float | None = None
    omega: float | None = None
    coarse_phase: float = 5e-3


@dataclass
class Perturbation:
    """Added to the Real input ``input`` ("fmu.var"): ``amplitude`` for ``duration`` seconds from
    ``t_start`` ("pulse") or from ``t_start`` on ("step")."""

    input: str
    amplitude: float
    t_start: float = 0.0
    duration: float = 0.0
    shape: str = "pulse"


@dataclass
class Scenario:
    """A parsed scenario (see the module docstring); build it with :func:`load_scenario`.

    Attributes:
        name: from the file name or the ``name`` key.
        source: the file it came from (None for a dict).
        base_dir: relative FMU paths are resolved against it (the scenario file's folder).
        fmus: instance name -> :class:`FmuSpec` (declaration order is the default FMU order).
        connections, experiment, record (None: every Real output), plot (variables of the PNG),
        perturbation, output (file names inside the output folder: csv, plot, summary).
        cache_dir: where FMUs given by ``model`` are built (default: ``$SHIMMY_FMU_CACHE`` or
            ``~/.cache/shimmy-fmu/fmus``); allowed_dirs: kept for compatibility (unused).
    """

    name: str
    fmus: dict[str, FmuSpec]
    connections: list[Connection]
    experiment: Experiment
    record: list[str] | None = None
    plot: list[str] | None = None
    perturbation: Perturbation | None = None
    output: dict[str, str] = field(default_factory=lambda: {"csv": "results.csv", "plot": "time_histories.png",
                                                            "summary": "summary.json"})
    source: Path | None = None
    base_dir: Path = field(default_factory=Path.cwd)
    cache_dir: Path | None = None
    allowed_dirs: list[Path] = field(default_factory=list)
    description: str = ""
    _info: dict | None = field(default=None, repr=False, compare=False)

    def with_values(self, values: Mapping[str, Any]) -> "Scenario":
        """A copy with start values ``{"fmu.name": value}`` set, as :func:`load_scenario`'s ``overrides``
        would set them (a build parameter of a built FMU moves to its build when the copy is
        validated).  The copy is not validated yet (``run_scenario`` does that); this one is unchanged.

        Raises:
            ScenarioError: a name that is not FMU.NAME of this scenario, or a value that is not a finite
                number, a bool or a string.
        """
        import copy

        probs = []
        for ref, val in values.items():
            fmu, _, var = str(ref).partition(".")
            if not var or fmu not in self.fmus:
                probs.append(Problem("error", fmu, var, "unknown-fmu" if var else "value",
                                     f"'{ref}' is not FMU.NAME of this scenario (FMUs: {', '.join(self.fmus)})"))
            elif not isinstance(val, (bool, int, float, str)) or (_is_number(val) and not math.isfinite(val)):
                probs.append(Problem("error", fmu, var, "value", f"value {val!r} is not a finite number"))
        if probs:
            raise ScenarioError(probs, str(self.source or self.name))
        new = copy.copy(self)
        new.fmus = {n: copy.copy(f) for n, f in self.fmus.items()}
        for n, f in new.fmus.items():
            f.start, f.params = dict(f.start), dict(f.params)
        for ref, val in values.items():
            fmu, _, var = str(ref).partition(".")
            new.fmus[fmu].start[var] = val
        new.experiment = copy.copy(self.experiment)
        new._info = None
        return new

    def fmu_paths(self) -> dict[str, Path]:
        """Instance name -> ``.fmu`` file (building the ``model`` ones first; see validate_scenario)."""
        info = _materialise(self)
        return {n: i.path for n, i in info["fmus"].items() if i is not None}


# ---------------------------------------------------------------------------------------------
def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _inside(path: Path, roots: list[Path]) -> bool:
    rp = path.resolve()
    for r in roots:
        try:
            rp.relative_to(r.resolve())
            return True
        except ValueError:
            continue
    return False


def safe_output_name(name: str, what: str) -> str:
    """A file name for the output folder: relative, no ``..``, no absolute path (else ParameterError)."""
    p = Path(name)
    if not name or p.is_absolute() or ".." in p.parts or name.startswith("~"):
        raise ParameterError(f"{what} '{name}' must be a relative path inside the output folder (no '..', "
                             "not absolute)")
    return name


def load_scenario(path_or_dict: str | os.PathLike | Mapping, overrides: Mapping[str, Any] | None = None,
                  base_dir: str | os.PathLike | None = None, *, cache_dir: str | os.PathLike | None = None,
                  allowed_dirs: list | None = None) -> Scenario:
    """Parse a scenario from a TOML file, an ``.ssp`` file or a dict, checking its form.

    Args:
        path_or_dict: a ``.toml`` file, an ``.ssp`` (SSP 1.0, see :mod:`.ssp`) or the parsed dict.
        overrides: ``{"fmu.name": value}`` start/parameter values taking precedence over the
            scenario's (the CLI's ``--set``); for a built FMU a name that is not one of its variables
            but a parameter of its declaration is passed to ``build_fmu`` instead.
        base_dir: folder relative FMU paths are resolved against (default: the file's folder, or the
            working directory for a dict).
        cache_dir: folder for FMUs built from ``model`` (default ``$SHIMMY_FMU_CACHE`` or
            ``~/.cache/shimmy-fmu/fmus``).
        allowed_dirs: accepted and ignored (kept for compatibility): a scenario may name any FMU
            path; only the FMUs of an SSP archive are confined to its unpack folder.

    Returns:
        The :class:`Scenario` (FMUs are not built or read yet: :func:`validate_scenario` does that).

    Raises:
        ScenarioError: every problem of form found (one :class:`Problem` each).
    """
    source = None
    confined = False
    if isinstance(path_or_dict, Mapping):
        data = dict(path_or_dict)
        label = "scenario"
        bdir = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        source = Path(path_or_dict)
        label = str(source)
        if not source.is_file():
            raise ScenarioError([Problem("error", "", "", "path", f"scenario file '{source}' does not exist")], label)
        bdir = Path(base_dir) if base_dir is not None else source.resolve().parent
        reader = SCENARIO_READERS.get(source.suffix.lower())
        confined = reader is not None   # FMUs out of an archive stay inside its unpack folder
        if reader is not None:       # e.g. ".ssp" (registered by .ssp, which imports this module)
            data, bdir = reader(source, cache_dir=cache_dir)
        else:
            try:
                data = tomllib.loads(source.read_text(encoding="utf-8"))
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise ScenarioError([Problem("error", "", "", "syntax", f"not valid TOML: {exc}")], label) from None
    probs: list[Problem] = []

    def err(fmu, var, rule, msg):
        probs.append(Problem("error", fmu, var, rule, msg))

    for k in data:
        if k not in _TOP_KEYS:
            err("", "", "key", f"unknown key '{k}' (allowed: {', '.join(sorted(_TOP_KEYS))})")
    roots = [bdir]
    # -- fmus
    fmus: dict[str, FmuSpec] = {}
    raw_fmus = data.get("fmus")
    if not isinstance(raw_fmus, Mapping) or not raw_fmus:
        err("", "", "value", "no FMUs: add at least one [fmus.NAME] table with 'path' or 'model'")
        raw_fmus = {}
    for name, spec in raw_fmus.items():
        if not isinstance(spec, Mapping):
            err(name, "", "value", f"[fmus.{name}] must be a table with 'path' or 'model'")
            continue
        if not name.replace("_", "").isalnum() or not name[0].isalpha():
            err(name, "", "value", f"FMU name '{name}' must start with a letter and hold only letters, digits, '_'")
        for k in spec:
            if k not in _FMU_KEYS:
                err(name, "", "key", f"unknown key '{k}' in [fmus.{name}] (allowed: {', '.join(sorted(_FMU_KEYS))})")
        fs = FmuSpec(name)
        has_p, has_m = "path" in spec, "model" in spec
        if has_p == has_m:
            err(name, "", "value", f"[fmus.{name}] needs exactly one of 'path' (an .fmu file) or 'model' "
                                   "(a declaration built on the fly)")
        if has_p:
            if not isinstance(spec["path"], str):
                err(name, "", "path", f"path must be a string, got {spec['path']!r}")
            else:
                # a scenario names the user's FMUs wherever they live (relative to the scenario
                # file or absolute); only the members of an archive (SSP) are confined to its
                # unpack folder
                p = Path(spec["path"]).expanduser()
                p = p if p.is_absolute() else bdir / p
                if confined and not _inside(p, roots):
                    err(name, "", "path", f"path '{spec['path']}' leaves the archive's unpack folder {bdir}; an "
                                          "archive's FMUs must be members of it")
                elif not p.is_file():
                    err(name, "", "path", f"FMU file '{p}' does not exist" + (
                        f" (a relative path is taken from the scenario's folder {bdir})"
                        if not Path(spec["path"]).expanduser().is_absolute() else ""))
                fs.path = p
        if has_m:
            if not isinstance(spec["model"], str):
                err(name, "", "value", f"model must be a string, got {spec['model']!r}")
            else:
                fs.model = spec["model"]
                if not _known_model(fs.model):
                    err(name, "", "value", f"unknown model '{fs.model}' (models: {', '.join(_model_names())})")
            kind = spec.get("kind", "generic")
            if not isinstance(kind, str):
                err(name, "", "value", f"kind must be a string, got {kind!r}")
            else:
                fs.kind = kind
            st = spec.get("stepper", "auto")
            if st not in ("auto", "c", "python"):
                err(name, "", "value", f"stepper '{st}' is not 'auto', 'c' or 'python'")
            else:
                fs.stepper = st
            rt = spec.get("runtime", "pythonfmu")
            if rt not in ("pythonfmu", "native"):
                err(name, "", "value", f"runtime '{rt}' is not 'pythonfmu' or 'native'")
            else:
                fs.runtime = rt
        elif "kind" in spec or "params" in spec or "stepper" in spec or "runtime" in spec:
            err(name, "", "key", "'kind', 'params', 'stepper' and 'runtime' belong to FMUs built from 'model'; set "
                                 "values of an FMU file with 'start'")
        for key in ("params", "start"):
            tab = spec.get(key, {})
            if not isinstance(tab, Mapping):
                err(name, "", "value", f"'{key}' must be a table of name = value")
                continue
            for var, val in tab.items():
                if key == "params" and not _is_number(val):
                    err(name, var, "value", f"parameter value {val!r} is not a number")
                elif key == "start" and not (isinstance(val, (bool, int, float, str))):
                    err(name, var, "value", f"start value {val!r} is not a number, boolean or string")
                elif _is_number(val) and not math.isfinite(val):
                    err(name, var, "value", f"value {val!r} is not finite")
                else:
                    getattr(fs, key)[var] = val
        fmus[name] = fs
    # -- overrides (--set): start values by "fmu.name"
    for ref, val in (overrides or {}).items():
        fmu, _, var = str(ref).partition(".")
        if not var:
            err("", str(ref), "value", f"override '{ref}' is not FMU.NAME")
        elif fmu not in fmus:
            err(fmu, var, "unknown-fmu", f"override '{ref}': no FMU '{fmu}' (FMUs: {', '.join(fmus)})")
        elif not isinstance(val, (bool, int, float, str)) or (_is_number(val) and not math.isfinite(val)):
            err(fmu, var, "value", f"override value {val!r} is not a finite number")
        else:
            fmus[fmu].start[var] = val
    # -- connections
    conns: list[Connection] = []
    raw_c = data.get("connections", [])
    if not isinstance(raw_c, list):
        err("", "", "value", "'connections' must be a list of [\"fmu.output\", \"fmu.input\"] pairs")
        raw_c = []
    for i, c in enumerate(raw_c):
        cast = False
        if isinstance(c, Mapping):
            for k in c:
                if k not in _CONN_KEYS:
                    err("", "", "key", f"connection {i + 1}: unknown key '{k}' (allowed: from, to, cast)")
            pair = (c.get("from"), c.get("to"))
            cast = c.get("cast", False)
            if not isinstance(cast, bool):
                err("", "", "value", f"connection {i + 1}: cast must be true or false, got {cast!r}")
                cast = False
        elif isinstance(c, list) and len(c) == 2:
            pair = tuple(c)
        else:
            err("", "", "value", f"connection {i + 1} {c!r} is not [\"fmu.output\", \"fmu.input\"] or "
                                 "{from = ..., to = ..., cast = true}")
            continue
        ends = []
        for end in pair:
            if not isinstance(end, str) or "." not in end or end.startswith(".") or end.endswith("."):
                err("", "", "value", f"connection {i + 1}: end {end!r} is not 'fmu.variable'")
                break
            ends.append(end.split(".", 1))
        if len(ends) == 2:
            conns.append(Connection(ends[0][0], ends[0][1], ends[1][0], ends[1][1], cast))
    # -- record / plot
    lists = {}
    for key in ("record", "plot"):
        val = data.get(key)
        if val is None:
            lists[key] = None
        elif not isinstance(val, list) or not all(isinstance(x, str) and "." in x for x in val):
            err("", "", "value", f"'{key}' must be a list of \"fmu.variable\" names, got {val!r}")
            lists[key] = None
        else:
            lists[key] = list(val)
    # -- experiment
    exp = _parse_experiment(data.get("experiment"), err, list(fmus))
    # -- perturbation
    pert = None
    if "perturbation" in data:
        pert = _parse_perturbation(data["perturbation"], err)
    # -- output names
    output = {"csv": "results.csv", "plot": "time_histories.png", "summary": "summary.json"}
    raw_o = data.get("output", {})
    if not isinstance(raw_o, Mapping):
        err("", "", "value", "[output] must be a table (csv, plot, summary file names)")
        raw_o = {}
    for k, v in raw_o.items():
        if k not in _OUTPUT_KEYS:
            err("", "", "key", f"unknown key '{k}' in [output] (allowed: csv, plot, summary)")
            continue
        try:
            output[k] = safe_output_name(v if isinstance(v, str) else "", f"output.{k}")
        except ParameterError as exc:
            err("", "", "path", str(exc))
    name = data.get("name", source.stem if source else "scenario")
    if not isinstance(name, str):
        err("", "", "value", f"name must be a string, got {name!r}")
        name = "scenario"
    if probs or exp is None:
        raise ScenarioError(probs, label)
    cdir = Path(cache_dir) if cache_dir else None
    return Scenario(name=name, fmus=fmus, connections=conns, experiment=exp, record=lists["record"],
                    plot=lists["plot"], perturbation=pert, output=output, source=source, base_dir=bdir,
                    cache_dir=cdir, allowed_dirs=[Path(d) for d in (allowed_dirs or [])],
                    description=str(data.get("description", "")))


def _parse_experiment(raw, err, fmu_names) -> Experiment | None:
    if not isinstance(raw, Mapping):
        err("", "", "value", "missing [experiment] table (t_end, step, algorithm)")
        return None
    for k in raw:
        if k not in _EXP_KEYS:
            err("", "", "key", f"unknown key '{k}' in [experiment] (allowed: {', '.join(sorted(_EXP_KEYS))})")
    ok = True

    def num(key, default=None, positive=False, required=False):
        nonlocal ok
        if key not in raw:
            if required:
                err("", "", "value", f"[experiment] needs '{key}'")
                ok = False
            return default
        v = raw[key]
        if not _is_number(v) or not math.isfinite(v) or (positive and v <= 0):
            err("", "", "value", f"experiment.{key} = {v!r} must be a finite number{' > 0' if positive else ''}")
            ok = False
            return default
        return float(v)

    t0 = num("t_start", 0.0)
    t_end = num("t_end", required=True)
    step = num("step", positive=True, required=True)
    if ok and t_end is not None and t0 is not None and not t_end > t0:
        err("", "", "value", f"experiment.t_end = {t_end:g} must be > t_start = {t0:g}")
        ok = False
    if ok and step is not None and step > t_end - t0:
        err("", "", "value", f"experiment.step = {step:g} is longer than the run ({t_end - t0:g} s)")
        ok = False
    alg = raw.get("algorithm", "jacobi")
    if alg not in ALGORITHMS:
        err("", "", "value", f"experiment.algorithm = {alg!r} is not one of {', '.join(ALGORITHMS)}")
        ok = False
    order = raw.get("order")
    if order is not None:
        if not isinstance(order, list) or sorted(map(str, order)) != sorted(fmu_names) or len(set(order)) != len(order):
            err("", "", "order", f"experiment.order = {order!r} must list every FMU once ({', '.join(fmu_names)})")
            ok = False
    tol = num("tolerance", 1e-8, positive=True)
    atol = num("abs_tolerance", 1e-10, positive=True)
    mi = raw.get("max_iterations", 20)
    if not isinstance(mi, int) or isinstance(mi, bool) or not 1 <= mi <= 1000:
        err("", "", "value", f"experiment.max_iterations = {mi!r} must be an integer in [1, 1000]")
        ok = False
    inputs = raw.get("inputs", "end")
    if inputs not in ("end", "midpoint"):
        err("", "", "value", f"experiment.inputs = {inputs!r} is not 'end' or 'midpoint'")
        ok = False
    adaptive = raw.get("adaptive")
    if adaptive is not None:
        if not isinstance(adaptive, Mapping):
            err("", "", "value", "experiment.adaptive must be a table {tolerance, min_step, max_step}")
            ok = False
        else:
            for k in adaptive:
                if k not in _ADAPTIVE_KEYS:
                    err("", "", "key", f"unknown key '{k}' in experiment.adaptive (allowed: tolerance, min_step, "
                                       "max_step)")
                    ok = False
            a = {"tolerance": adaptive.get("tolerance", 1e-6), "min_step": adaptive.get("min_step", (step or 1) / 64),
                 "max_step": adaptive.get("max_step", (step or 1) * 16)}
            for k, v in a.items():
                if not _is_number(v) or not math.isfinite(v) or v <= 0:
                    err("", "", "value", f"experiment.adaptive.{k} = {v!r} must be a finite number > 0")
                    ok = False
            if ok and not a["min_step"] <= (step or 0) <= a["max_step"]:
                err("", "", "value", f"experiment.adaptive: need min_step <= step <= max_step (got {a['min_step']:g}, "
                                     f"{step:g}, {a['max_step']:g})")
                ok = False
            if ok and alg != "iterative":
                err("", "", "value", "experiment.adaptive needs algorithm = 'iterative' (the step is chosen from "
                                     "the coupling residual of the iteration)")
                ok = False
            adaptive = {k: float(v) for k, v in a.items()} if ok else None
    oi = num("output_interval", None, positive=True)
    if oi is not None and step and ok:
        k = oi / step
        if abs(k - round(k)) > 1e-9 * max(1.0, k) or round(k) < 1:
            err("", "", "value", f"experiment.output_interval = {oi:g} must be a whole multiple of step = {step:g}")
            ok = False
    omega = num("omega", None, positive=True)
    cp = num("coarse_phase", 5e-3, positive=True)
    if not ok:
        return None
    return Experiment(t_end=t_end, step=step, t_start=t0, algorithm=alg, order=list(order) if order else None,
                      tolerance=tol, abs_tolerance=atol, max_iterations=int(mi), inputs=inputs, adaptive=adaptive,
                      output_interval=oi, omega=omega, coarse_phase=cp)


def _parse_perturbation(raw, err) -> Perturbation | None:
    if not isinstance(raw, Mapping):
        err("", "", "value", "[perturbation] must be a table {input, amplitude, t_start, duration, shape}")
        return None
    for k in raw:
        if k not in _PERT_KEYS:
            err("", "", "key", f"unknown key '{k}' in [perturbation] (allowed: {', '.join(sorted(_PERT_KEYS))})")
    inp = raw.get("input")
    good = True
    if not isinstance(inp, str) or "." not in inp:
        err("", "", "value", f"perturbation.input = {inp!r} must be \"fmu.input\"")
        good = False
    vals = {}
    for k, d in (("amplitude", None), ("t_start", 0.0), ("duration", 0.0)):
        v = raw.get(k, d)
        if v is None or not _is_number(v) or not math.isfinite(v) or (k == "duration" and v < 0):
            err("", "", "value", f"perturbation.{k} = {v!r} must be a finite number" + (" >= 0" if k == "duration" else ""))
            good = False
        else:
            vals[k] = float(v)
    shape = raw.get("shape", "pulse")
    if shape not in ("pulse", "step"):
        err("", "", "value", f"perturbation.shape = {shape!r} is not 'pulse' or 'step'")
        good = False
    if good and shape == "pulse" and vals["duration"] <= 0:
        err("", "", "value", "perturbation: a pulse needs duration > 0")
        good = False
    return Perturbation(inp, vals["amplitude"], vals["t_start"], vals["duration"], shape) if good else None


def _model_names() -> list[str]:
    from shimmy_fmu.equations import model_names
    return sorted(set(model_names()) | set(HARNESS_MODELS))


def _known_model(name: str) -> bool:
    return name in _model_names()


def _declaration(name: str):
    if name in HARNESS_MODELS:
        return HARNESS_MODELS[name]()
    from shimmy_fmu.equations import get_model
    return get_model(name)


# ---------------------------------------------------------------------------------------------
def default_cache_dir() -> Path:
    """``$SHIMMY_FMU_CACHE`` or ``~/.cache/shimmy-fmu/fmus``: where scenario FMUs are built."""
    env = os.environ.get("SHIMMY_FMU_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "shimmy-fmu" / "fmus"


_SOURCE_HASH: str | None = None


def _source_hash() -> str:
    """Hash of the code an FMU is built from (a cached FMU of older code is not reused)."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        import shimmy_fmu
        from shimmy_fmu import equations, fmu_build, runtime
        h = hashlib.sha256()
        for mod in (equations, fmu_build, runtime):
            root = Path(mod.__file__).parent
            for p in sorted(root.rglob("*")):
                if p.suffix in (".py", ".c", ".h", ".json") and "__pycache__" not in p.parts:
                    h.update(str(p.relative_to(root)).encode())
                    h.update(p.read_bytes())
        h.update(getattr(shimmy_fmu, "__version__", "").encode())
        _SOURCE_HASH = h.hexdigest()[:16]
    return _SOURCE_HASH


def build_cached(model: str, kind: str, params: Mapping[str, float], stepper: str = "auto",
                 cache_dir: Path | None = None, runtime: str = "pythonfmu") -> Path:
    """Build (or reuse) the FMU of declaration ``model`` with ``params``; returns the ``.fmu`` path.

    The cache key is the model, kind, parameters, stepper, runtime and a hash of the building code; a build
    goes to a temporary folder first and is moved into place, so concurrent builds (sweep workers)
    never see a half-written FMU.
    """
    import json
    import shutil
    import tempfile

    from shimmy_fmu.fmu_build import build_fmu

    cache = Path(cache_dir or default_cache_dir()).resolve()
    code = _source_hash()
    if model in HARNESS_MODELS:  # a declaration outside the hashed packages: hash its module too
        import inspect
        try:
            src = inspect.getsourcefile(HARNESS_MODELS[model])
            mod = inspect.getmodule(HARNESS_MODELS[model])
            files = {src} | ({inspect.getsourcefile(mod)} if mod is not None else set())
            code += hashlib.sha256(b"".join(Path(f).read_bytes() for f in sorted(x for x in files if x))).hexdigest()[:16]
        except (TypeError, OSError):
            pass
    kd = {"model": model, "kind": kind, "params": {k: float(v) for k, v in sorted(params.items())},
          "stepper": stepper, "code": code}
    if runtime != "pythonfmu":   # (the pythonfmu builds keep their keys: existing caches stay valid)
        kd["runtime"] = runtime
        from shimmy_fmu.fmu_build.native_build import NATIVE_DIR
        code_c = hashlib.sha256(b"".join(f.read_bytes() for f in sorted(NATIVE_DIR.glob("*")) if f.is_file()))
        kd["code_c"] = code_c.hexdigest()[:16]
    key = json.dumps(kd, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    dest_dir = cache / f"{model}-{kind}-{digest}"
    if dest_dir.is_dir():
        found = sorted(dest_dir.glob("*.fmu"))
        if found:
            return found[0]
    cache.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=cache))
    try:
        r = build_fmu(_declaration(model), dict(params), kind=kind, out_dir=tmp, stepper=stepper, runtime=runtime)
        (tmp / "build.json").write_text(json.dumps(r.to_dict(), indent=1, default=str))
        try:
            os.replace(tmp, dest_dir)
        except OSError:  # another process won the race: use its build
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return sorted(dest_dir.glob("*.fmu"))[0]


@dataclass
class FmuInfo:
    """What validation reads from one FMU's modelDescription.xml."""

    name: str
    path: Path
    md: Any
    vars: dict[str, Any]
    units: dict[str, Any]
    feedthrough: dict[str, set[str] | None]   # output -> inputs it depends on directly (None: all)
    start: dict[str, Any]                     # start values to set (scenario's, after build moves)

    def unit_of(self, var) -> str | None:
        u = getattr(var, "unit", None)
        if u is None and getattr(var, "declaredType", None) is not None:
            u = getattr(var.declaredType, "unit", None)
        return u


def _read_fmu(name: str, path: Path, start: dict) -> FmuInfo:
    from fmpy import read_model_description

    md = read_model_description(str(path), validate=False)
    vars_ = {v.name: v for v in md.modelVariables}
    units = {u.name: u for u in (md.unitDefinitions or [])}
    ft: dict[str, set[str] | None] = {}
    for u in md.outputs or []:
        ft[u.variable.name] = None if u.dependencies is None else {d.name for d in u.dependencies}
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in ft:
            ft[v.name] = None
    return FmuInfo(name, path, md, vars_, units, ft, dict(start))


def _materialise(s: Scenario) -> dict:
    """Build the ``model`` FMUs and read every model description (once per scenario object).

    Returns {"fmus": name -> FmuInfo | None, "problems": [...]}.
    """
    if s._info is not None:
        return s._info
    probs: list[Problem] = []
    infos: dict[str, FmuInfo | None] = {}
    for name, fs in s.fmus.items():
        try:
            if fs.path is not None:
                infos[name] = _read_fmu(name, fs.path, fs.start)
                if infos[name].md.coSimulation is None:
                    probs.append(Problem("error", name, "", "capability", f"FMU '{fs.path}' has no co-simulation "
                                         "interface (FMI 2.0 co-simulation FMUs only)"))
                continue
            params = dict(fs.params)
            start = dict(fs.start)
            path = build_cached(fs.model, fs.kind, params, fs.stepper, s.cache_dir, fs.runtime)
            info = _read_fmu(name, path, start)
            # start names that are not variables of the built FMU but parameters of the declaration
            # are build parameters (e.g. an alias): rebuild with them
            decl = _declaration(fs.model)
            movable = [k for k in start if k not in info.vars and _is_number(start[k])
                       and (k in decl.parameters or k in getattr(decl, "aliases", {}))]
            if movable:
                for k in movable:
                    params[k] = float(start.pop(k))
                path = build_cached(fs.model, fs.kind, params, fs.stepper, s.cache_dir, fs.runtime)
                info = _read_fmu(name, path, start)
            infos[name] = info
        except ParameterError as exc:
            probs.append(Problem("error", name, "", "build", f"cannot build model '{fs.model}' (kind {fs.kind}): {exc}"))
            infos[name] = None
        except Exception as exc:  # a broken .fmu, a failed compile: named, not a traceback
            what = f"read '{fs.path}'" if fs.path is not None else f"build model '{fs.model}' (kind {fs.kind})"
            probs.append(Problem("error", name, "", "build", f"cannot {what}: {type(exc).__name__}: "
                                 f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"))
            infos[name] = None
    s._info = {"fmus": infos, "problems": probs}
    return s._info


# ---------------------------------------------------------------------------------------------
_BASE_KEYS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def unit_conversion(info_src: FmuInfo, unit_src: str | None, info_dst: FmuInfo, unit_dst: str | None):
    """How a value in ``unit_src`` (as the source FMU defines it) is written in ``unit_dst``.

    The rules, in this order (``UNIT_RULES`` names them):

    1. **base-units**: both units are defined with a ``BaseUnit`` (FMI 2.0.4 sec. 2.2.2:
       ``value_SI = factor * value + offset`` and the exponents of the SI base units): equal
       definitions are the same unit, equal exponents are converted (mm -> m, deg -> rad),
       different exponents are incompatible (m -> m/s: an error).
    2. **same-name**: otherwise units with the same name are the same unit (an FMU may declare
       ``rad`` without a BaseUnit, or not list it in UnitDefinitions at all: legal FMI 2.0).
    3. **undeclared**: different names and at least one without a BaseUnit: they cannot be compared;
       the value is passed unchanged (a warning says so); also when one side has no unit.

    Returns ``(kind, a, b, rule)``: kind "same" (a = 1, b = 0), "convert" (``dst = a * src + b``),
    "incompatible" (a, b the exponent dicts) or "unknown" (not comparable: passed unchanged).
    """
    if not unit_src or not unit_dst:
        return ("unknown", None, None, "undeclared")
    us, ud = info_src.units.get(unit_src), info_dst.units.get(unit_dst)
    bs = getattr(us, "baseUnit", None) if us is not None else None
    bd = getattr(ud, "baseUnit", None) if ud is not None else None
    if bs is None or bd is None:
        if unit_src == unit_dst:
            return ("same", 1.0, 0.0, "same-name")
        return ("unknown", None, None, "undeclared")
    es = {k: int(getattr(bs, k, 0) or 0) for k in _BASE_KEYS}
    ed = {k: int(getattr(bd, k, 0) or 0) for k in _BASE_KEYS}
    if es != ed:
        return ("incompatible", es, ed, "base-units")
    fs, os_ = float(bs.factor or 1.0), float(bs.offset or 0.0)
    fd, od = float(bd.factor or 1.0), float(bd.offset or 0.0)
    a, b = fs / fd, (os_ - od) / fd
    if a == 1.0 and b == 0.0:
        return ("same", 1.0, 0.0, "base-units")
    return ("convert", a, b, "base-units")


#: the unit rules of :func:`unit_conversion`, as the validation's messages and the run's
#: ``extra["units"]`` name them
UNIT_RULES = {"base-units": "both units declare a BaseUnit: compared by their definitions",
              "same-name": "the same unit name: the same unit (at least one side declares no BaseUnit)",
              "undeclared": "different names, at least one without a BaseUnit (or no unit): not comparable, "
                            "passed unchanged"}


def _a(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _fmt_exps(e: dict) -> str:
    s = ".".join(f"{k}{v if v != 1 else ''}" for k, v in e.items() if v)
    return s or "1"


def validate_scenario(scenario: Scenario) -> list[Problem]:
    """Check a scenario against its FMUs; every problem at once.

    Builds the FMUs given by ``model`` (cached, see :func:`build_cached`) and reads each
    ``modelDescription.xml``.  Rules (``Problem.rule``): unknown-fmu / unknown-variable; causality
    (a connection runs from an output to an input, never into a parameter or an output); fed-twice
    (an input with two sources); unconnected (an input nobody drives: a warning naming the start
    value it keeps); type (Real <- Real; Integer/Boolean -> Real only with ``cast = true``); units
    (from each FMU's UnitDefinitions: convertible units are converted, which is said in a
    warning; incompatible ones are errors); algebraic-loop (a cycle through direct feedthrough,
    from ModelStructure/Outputs dependencies, named variable by variable); start (unknown names,
    values into outputs or constants, out of min/max, wrong type); capability (iterative coupling
    needs canGetAndSetFMUstate, adaptive steps canHandleVariableCommunicationStepSize); record,
    perturbation names.

    Returns:
        list of :class:`Problem` (errors and warnings); empty when all is well.  The plan of the
        run (unit conversions, Gauss–Seidel order, feedthrough) is kept on the scenario for
        :func:`run_scenario`.
    """
    info = _materialise(scenario)
    probs: list[Problem] = list(info["problems"])
    fi: dict[str, FmuInfo | None] = info["fmus"]
    exp = scenario.experiment

    def add(sev, fmu, var, rule, msg):
        probs.append(Problem(sev, fmu, var, rule, msg))

    def lookup(fmu, var, what) -> Any:
        if fmu not in scenario.fmus:
            add("error", fmu, var, "unknown-fmu", f"{what}: no FMU '{fmu}' (FMUs: {', '.join(scenario.fmus)})")
            return None
        f = fi.get(fmu)
        if f is None:
            return None  # its build/read problem is reported already
        v = f.vars.get(var)
        if v is None:
            close = [n for n in f.vars if n.lower() == var.lower()]
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            add("error", fmu, var, "unknown-variable", f"{what}: FMU '{fmu}' has no variable '{var}'{hint}; its "
                f"inputs: {', '.join(n for n, x in f.vars.items() if x.causality == 'input') or 'none'}; outputs: "
                f"{', '.join(n for n, x in f.vars.items() if x.causality == 'output') or 'none'}")
        return v

    conv: dict[int, tuple[float, float]] = {}
    unit_plan: list[dict] = []
    fed: dict[str, list[str]] = {}
    for ci, c in enumerate(scenario.connections):
        what = f"connection {c.src} -> {c.dst}"
        vs, vd = lookup(c.src_fmu, c.src_var, what), lookup(c.dst_fmu, c.dst_var, what)
        if vs is not None and vs.causality != "output":
            add("error", c.src_fmu, c.src_var, "causality", f"{what}: the source is {_a(vs.causality)}, not an output "
                f"(connections run [output, input]); only outputs drive inputs")
        if vd is not None and vd.causality != "input":
            extra = (" (a parameter is set with 'start', never by a connection)" if vd.causality in
                     ("parameter", "calculatedParameter") else "")
            add("error", c.dst_fmu, c.dst_var, "causality", f"{what}: the destination is {_a(vd.causality)}, not an "
                f"input{extra}")
        if c.src_fmu == c.dst_fmu and vs is not None and vd is not None:
            add("warning", c.dst_fmu, c.dst_var, "causality", f"{what}: an FMU feeds itself (through one step's delay)")
        fed.setdefault(c.dst, []).append(c.src)
        if vs is None or vd is None:
            continue
        ts, td = vs.type, vd.type
        if td != "Real" and ts != td:
            add("error", c.dst_fmu, c.dst_var, "type", f"{what}: a {ts} output cannot drive a {td} input "
                f"(only Integer/Boolean -> Real with cast = true)")
        elif td == "Real" and ts in ("Integer", "Boolean", "Enumeration") and not c.cast:
            add("error", c.dst_fmu, c.dst_var, "type", f"{what}: a {ts} output into a Real input needs the "
                f"connection written {{from = \"{c.src}\", to = \"{c.dst}\", cast = true}}")
        elif td == "Real" and ts not in ("Real", "Integer", "Boolean", "Enumeration"):
            add("error", c.dst_fmu, c.dst_var, "type", f"{what}: a {ts} output cannot drive a Real input")
        elif td != "Real" and ts == td and td == "String":
            add("error", c.dst_fmu, c.dst_var, "type", f"{what}: String connections are not supported")
        if ts == "Real" and td == "Real":
            us, ud = fi[c.src_fmu].unit_of(vs), fi[c.dst_fmu].unit_of(vd)
            kind, a, b, rule = unit_conversion(fi[c.src_fmu], us, fi[c.dst_fmu], ud)
            unit_plan.append({"connection": f"{c.src} -> {c.dst}", "from": us, "to": ud, "rule": rule,
                              "kind": kind, "factor": a if kind in ("same", "convert") else None,
                              "offset": b if kind in ("same", "convert") else None})
            if kind == "incompatible":
                add("error", c.dst_fmu, c.dst_var, "units", f"{what}: unit '{us}' ({_fmt_exps(a)}) cannot be "
                    f"converted to '{ud}' ({_fmt_exps(b)}) (rule base-units: both declare a BaseUnit and the "
                    "exponents differ)")
            elif kind == "convert":
                conv[ci] = (a, b)
                add("warning", c.dst_fmu, c.dst_var, "units", f"{what}: converted from '{us}' to '{ud}' "
                    f"(value * {a:.12g}{f' + {b:.12g}' if b else ''}; rule base-units: both declare a BaseUnit)")
            elif kind == "unknown" and us and ud and us != ud:
                add("warning", c.dst_fmu, c.dst_var, "units", f"{what}: units '{us}' and '{ud}' differ and not both "
                    "have a BaseUnit to compare them; the value is passed unchanged (rule undeclared)")
    for dst, srcs in fed.items():
        if len(srcs) > 1:
            f, v = dst.split(".", 1)
            add("error", f, v, "fed-twice", f"input {dst} is driven by {len(srcs)} connections ({', '.join(srcs)}); "
                "an input takes one source")
    # unconnected inputs
    pert_target = scenario.perturbation.input if scenario.perturbation else None
    for name, f in fi.items():
        if f is None:
            continue
        for v in f.md.modelVariables:
            ref = f"{name}.{v.name}"
            if v.causality == "input" and ref not in fed:
                val = f.start.get(v.name, v.start)
                src = "scenario start" if v.name in f.start else "the FMU's start"
                add("warning", name, v.name, "unconnected", f"input {ref} is not connected: it keeps {src} value "
                    f"{val if val is not None else 0}" + (" plus the perturbation" if ref == pert_target else ""))
    # start values
    for name, f in fi.items():
        if f is None:
            continue
        for var, val in f.start.items():
            v = f.vars.get(var)
            if v is None:
                lookup(name, var, "start value")
                continue
            if v.causality in ("output", "independent") or v.variability == "constant" or \
                    v.causality == "calculatedParameter":
                add("error", name, var, "start", f"start value {val!r}: {name}.{var} is a {v.variability} "
                    f"{v.causality}; only parameters and inputs (and locals with a start) can be set")
                continue
            if v.type == "Real" and not _is_number(val):
                add("error", name, var, "start", f"start value {val!r} for Real {name}.{var} is not a number")
            elif v.type in ("Integer", "Enumeration") and not (isinstance(val, int) and not isinstance(val, bool)) and \
                    not (_is_number(val) and float(val).is_integer()):
                add("error", name, var, "start", f"start value {val!r} for {v.type} {name}.{var} is not an integer")
            elif v.type == "Boolean" and not isinstance(val, bool):
                add("error", name, var, "start", f"start value {val!r} for Boolean {name}.{var} is not true/false")
            elif v.type == "String" and not isinstance(val, str):
                add("error", name, var, "start", f"start value {val!r} for String {name}.{var} is not a string")
            elif _is_number(val) and v.type in ("Real", "Integer"):
                lo, hi = getattr(v, "min", None), getattr(v, "max", None)
                try:
                    lo = float(lo) if lo is not None else None
                    hi = float(hi) if hi is not None else None
                except (TypeError, ValueError):
                    lo = hi = None
                if (lo is not None and val < lo) or (hi is not None and val > hi):
                    add("error", name, var, "start", f"start value {val!r} is outside [{lo if lo is not None else '-inf'}"
                        f", {hi if hi is not None else 'inf'}] of {name}.{var}")
    # record / plot / perturbation names
    for key, lst in (("record", scenario.record), ("plot", scenario.plot)):
        for ref in lst or []:
            fmu, var = ref.split(".", 1)
            lookup(fmu, var, key)
    if scenario.perturbation is not None:
        fmu, _, var = scenario.perturbation.input.partition(".")
        v = lookup(fmu, var, "perturbation")
        if v is not None and (v.causality != "input" or v.type != "Real"):
            add("error", fmu, var, "causality", f"perturbation: {fmu}.{var} is a {v.type} {v.causality}; a "
                "perturbation is added to a Real input")
    # capabilities
    for name, f in fi.items():
        if f is None:
            continue
        cs = f.md.coSimulation
        if cs is None:
            continue
        if exp.algorithm == "iterative" and not cs.canGetAndSetFMUstate:
            add("error", name, "", "capability", f"algorithm 'iterative' rolls every FMU back each macro step, but "
                f"FMU '{name}' has canGetAndSetFMUstate=false; use 'gauss-seidel' or 'jacobi'")
        if exp.adaptive is not None and not cs.canHandleVariableCommunicationStepSize:
            add("error", name, "", "capability", f"adaptive steps need canHandleVariableCommunicationStepSize, which "
                f"FMU '{name}' does not have; remove experiment.adaptive")
    # the coupling graph: algebraic loops and Gauss–Seidel order
    plan = {"conversions": conv, "units": unit_plan, "order": list(scenario.fmus), "loops": [], "fmu_loop": False,
            "backward_feedthrough": False}
    if not any(p.severity == "error" for p in probs):
        _plan_graph(scenario, fi, plan, add)
    scenario._info["plan"] = plan
    return probs


def _plan_graph(s: Scenario, fi: dict[str, FmuInfo], plan: dict, add) -> None:
    """Algebraic loops (cycles of output -> input connections and input -> output feedthrough) and
    the Gauss–Seidel order (FMUs whose connected outputs do not depend on their inputs first)."""
    names = list(s.fmus)
    # variable graph
    edges: dict[str, set[str]] = {}
    for c in s.connections:
        edges.setdefault(c.src, set()).add(c.dst)
    for name, f in fi.items():
        for out, deps in f.feedthrough.items():
            ins = [v.name for v in f.md.modelVariables if v.causality == "input"] if deps is None else deps
            for i in ins:
                edges.setdefault(f"{name}.{i}", set()).add(f"{name}.{out}")
    loops = _cycles(edges)
    plan["loops"] = loops
    for loop in loops:
        names_l = " -> ".join(loop + [loop[0]])
        if s.experiment.algorithm != "iterative":
            add("warning", loop[0].split(".")[0], loop[0].split(".", 1)[1], "algebraic-loop",
                f"algebraic loop through direct feedthrough: {names_l}; {s.experiment.algorithm} breaks it with a "
                "one-step delay; algorithm = 'iterative' solves it at every communication point")
    # FMU graph: A -> B if a connection A.out -> B.in and B has direct feedthrough from that input
    fdeps: dict[str, set[str]] = {n: set() for n in names}
    fmu_edges: dict[str, set[str]] = {n: set() for n in names}
    for c in s.connections:
        if c.src_fmu == c.dst_fmu:
            continue
        fmu_edges[c.src_fmu].add(c.dst_fmu)
        f = fi[c.dst_fmu]
        if any(deps is None or c.dst_var in deps for out, deps in f.feedthrough.items()
               if any(cc.src == f"{c.dst_fmu}.{out}" for cc in s.connections)):
            fdeps[c.dst_fmu].add(c.src_fmu)
    plan["fmu_loop"] = bool(_cycles({f"{a}": set(b) for a, b in fmu_edges.items()}))
    if s.experiment.order:
        order = list(s.experiment.order)
    else:
        order, left = [], list(names)
        while left:
            ready = [n for n in left if not (fdeps[n] & set(left))]
            pick = ready[0] if ready else left[0]
            order.append(pick)
            left.remove(pick)
    plan["order"] = order
    pos = {n: i for i, n in enumerate(order)}
    # Gauss–Seidel is first order in the step when an FMU steps before an FMU it reads and has
    # direct feedthrough from that input to a connected output (its outputs at the end of the
    # step then hold the old input); otherwise the held-input errors cancel to first order
    plan["backward_feedthrough"] = any(pos[src] > pos[x] or src == x for x, srcs in fdeps.items() for src in srcs)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Elementary cycles, one per strongly connected component (Tarjan; a named representative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []
    counter = [0]
    nodes = set(edges) | {d for ds in edges.values() for d in ds}

    def strong(v):
        work = [(v, iter(sorted(edges.get(v, ()))))]
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(edges.get(nxt, ())))))
                elif nxt in on:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1 or node in edges.get(node, ()):
                        comps.append(comp)

    for n in sorted(nodes):
        if n not in index:
            strong(n)
    out = []
    for comp in comps:
        cs = set(comp)
        start = min(comp)
        # a shortest cycle through `start` inside the component (BFS), for a readable name
        prev = {start: None}
        q = [start]
        found = None
        while q and found is None:
            nq = []
            for u in q:
                for w in sorted(edges.get(u, ())):
                    if w == start:
                        found = u
                        break
                    if w in cs and w not in prev:
                        prev[w] = u
                        nq.append(w)
                if found is not None:
                    break
            q = nq
        path = []
        u = found
        while u is not None:
            path.append(u)
            u = prev[u]
        out.append(path[::-1])
    return out
