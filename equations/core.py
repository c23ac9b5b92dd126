"""Declaring a model once: parameters, states, inputs, outputs, modes and equations.

A model of shimmy-fmu is a :class:`Model` built with a :class:`ModelBuilder`::

    b = ModelBuilder("toy", "a damped oscillator", doc=__doc__)
    k = b.parameter("k", unit="N/m", default=1.0, min=0.0, min_inclusive=False,
                    description="spring stiffness", ref="Eq. (1)")
    x = b.state("x", unit="m", description="position")
    xd = b.state("xd", unit="m/s", description="velocity")
    b.output("force", -k * x, unit="N", description="spring force")
    b.mode("default", rhs={x: xd, xd: -k * x})
    model = b.build()          # validates; raises DeclarationError listing every problem

Everything else — right-hand sides, Jacobians, higher derivatives, equilibria, generated C —
is *derived* from the declaration (see :class:`Model`), never restated.

Elements a later consumer needs and that the declaration carries:

* **modes** (e.g. rolling / sliding), each with its own active states, right-hand side,
  named auxiliary expressions (constraint forces, ...) and switching functions (an event is a
  zero of a switching function; their meaning is documented by the model);
* **aliases**: dimensionless or alternative parameters (``L = l/a``) that determine one
  physical parameter each; giving an alias and the parameter it determines is an error;
* **functionals**: named scalar terms of the equations whose value is not an expression of
  the current state but is supplied by a model-specific representation, e.g. the torque of the
  tyre's contact-line memory.  They enter every derived function after the inputs (``u`` is
  inputs followed by functionals); :attr:`Model.inputs` lists only the true inputs;
* **extras**: model-specific representations that are not ODEs (the distributed-delay form of
  the delay tyre), documented by the model that sets them.

Parameters are looked up by name, never by position.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np

from shimmy_fmu.errors import AnalysisError, DeclarationError, ParameterError

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


@dataclass(frozen=True)
class Parameter:
    """A model parameter, in SI units.

    ``min``/``max`` bound the admissible values; ``min_inclusive``/``max_inclusive`` say
    whether the bound itself is allowed.  ``ref`` says where in the paper it appears.
    """

    name: str
    unit: str
    default: float
    min: float
    max: float
    description: str
    ref: str = ""
    min_inclusive: bool = True
    max_inclusive: bool = True
    symbol: Any = field(default=None, repr=False, compare=False)

    def interval(self) -> str:
        lo = "[" if self.min_inclusive and not math.isinf(self.min) else "("
        hi = "]" if self.max_inclusive and not math.isinf(self.max) else ")"
        return f"{lo}{_fmt(self.min)}, {_fmt(self.max)}{hi}"

    def admits(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        lo_ok = value >= self.min if self.min_inclusive else value > self.min
        hi_ok = value <= self.max if self.max_inclusive else value < self.max
        return lo_ok and hi_ok

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "unit": self.unit,
            "default": self.default,
            "min": None if math.isinf(self.min) else self.min,
            "max": None if math.isinf(self.max) else self.max,
            "min_inclusive": self.min_inclusive,
            "max_inclusive": self.max_inclusive,
            "description": self.description,
            "ref": self.ref,
        }


@dataclass(frozen=True)
class Variable:
    """A state, input or output: name, SI unit, one-line description, start value."""

    name: str
    unit: str
    description: str
    start: float = 0.0
    symbol: Any = field(default=None, repr=False, compare=False)
    expr: Any = field(default=None, repr=False, compare=False)  # outputs only

    def as_dict(self) -> dict:
        return {"name": self.name, "unit": self.unit, "description": self.description, "start": self.start}


@dataclass(frozen=True)
class Alias:
    """An alternative parameter that determines one physical parameter.

    ``to_physical(values, alias_value)`` returns the value of ``determines`` given the
    (already resolved) physical values; ``from_physical(values)`` computes the alias from them.
    Aliases are resolved in declaration order, so a later alias may use an earlier one's result.
    """

    name: str
    unit: str
    description: str
    determines: str
    to_physical: Callable[[Mapping[str, float], float], float]
    from_physical: Callable[[Mapping[str, float]], float]
    min: float = -math.inf
    max: float = math.inf
    min_inclusive: bool = True
    max_inclusive: bool = True
    ref: str = ""

    def as_parameter(self) -> Parameter:
        return Parameter(self.name, self.unit, math.nan, self.min, self.max, self.description, self.ref,
                         self.min_inclusive, self.max_inclusive)

    def as_dict(self) -> dict:
        d = self.as_parameter().as_dict()
        d.pop("default")
        d["determines"] = self.determines
        return d


@dataclass(frozen=True)
class Mode:
    """One set of equations of a model (e.g. rolling, sliding).

    ``states`` are the names of the states active in this mode, in order; ``rhs`` their time
    derivatives; ``aux`` named auxiliary expressions (constraint forces, diagnostics); and
    ``switching`` named switching functions whose zeros are the mode's events.
    """

    name: str
    states: tuple[str, ...]
    rhs: tuple[Any, ...]
    aux: dict[str, Any]
    switching: dict[str, Any]
    description: str = ""


class ModelBuilder:
    """Collects a declaration; :meth:`build` validates it and returns a frozen :class:`Model`."""

    def __init__(self, name: str, description: str, doc: str | None = None, kind: str = "ode"):
        self.name = name
        self.description = description
        self.doc = doc or ""
        self.kind = kind
        self._params: dict[str, Parameter] = {}
        self._states: dict[str, Variable] = {}
        self._inputs: dict[str, Variable] = {}
        self._outputs: dict[str, Variable] = {}
        self._functionals: dict[str, Variable] = {}
        self._aliases: dict[str, Alias] = {}
        self._modes: dict[str, dict] = {}
        self._default_mode: str | None = None
        self._problems: list[str] = []
        self._names: dict[str, str] = {}
        self.extras: dict[str, Any] = {}

    # -- helpers -----------------------------------------------------------------------
    def _claim(self, name: str, what: str) -> None:
        if not isinstance(name, str) or not _NAME.match(name):
            self._problems.append(f"{what} name {name!r} is not an identifier (letters, digits, '_')")
        if name in self._names:
            self._problems.append(f"duplicate name '{name}': declared as {self._names[name]} and as {what}")
        else:
            self._names[name] = what

    def _check_text(self, name: str, what: str, unit: str, description: str) -> None:
        if not unit or not isinstance(unit, str):
            self._problems.append(f"{what} '{name}' has no unit (use '1' for dimensionless)")
        if not description or not isinstance(description, str):
            self._problems.append(f"{what} '{name}' has no description")

    # -- declaration verbs -------------------------------------------------------------
    def parameter(self, name: str, *, unit: str, default: float, description: str, min: float = -math.inf,
                  max: float = math.inf, ref: str = "", min_inclusive: bool = True,
                  max_inclusive: bool = True) -> ca.SX:
        """Declare a parameter and return its CasADi symbol."""
        self._claim(name, "parameter")
        self._check_text(name, "parameter", unit, description)
        sym = ca.SX.sym(name)
        p = Parameter(name, unit, float(default), float(min), float(max), description, ref,
                      min_inclusive, max_inclusive, sym)
        if p.min > p.max:
            self._problems.append(f"parameter '{name}' has min {_fmt(p.min)} > max {_fmt(p.max)}")
        elif not p.admits(p.default):
            self._problems.append(f"parameter '{name}' default {_fmt(p.default)} is outside {p.interval()}")
        self._params[name] = p
        return sym

    def state(self, name: str, *, unit: str, description: str, start: float = 0.0) -> ca.SX:
        """Declare a state and return its CasADi symbol."""
        self._claim(name, "state")
        self._check_text(name, "state", unit, description)
        sym = ca.SX.sym(name)
        self._states[name] = Variable(name, unit, description, float(start), sym)
        return sym

    def input(self, name: str, *, unit: str, description: str, start: float = 0.0) -> ca.SX:
        """Declare an input (held constant by the analyses, at its start value unless given)."""
        self._claim(name, "input")
        self._check_text(name, "input", unit, description)
        sym = ca.SX.sym(name)
        self._inputs[name] = Variable(name, unit, description, float(start), sym)
        return sym

    def functional(self, name: str, *, unit: str, description: str) -> ca.SX:
        """Declare a functional term (value supplied by a model-specific representation, such as a
        memory); it is passed to derived functions after the inputs."""
        self._claim(name, "functional")
        self._check_text(name, "functional", unit, description)
        sym = ca.SX.sym(name)
        self._functionals[name] = Variable(name, unit, description, 0.0, sym)
        return sym

    def output(self, name: str, expr: Any, *, unit: str, description: str) -> None:
        """Declare an output: an expression of states, inputs and parameters (default mode)."""
        self._claim(name, "output")
        self._check_text(name, "output", unit, description)
        self._outputs[name] = Variable(name, unit, description, 0.0, None, ca.SX(expr))

    def alias(self, name: str, *, unit: str, description: str, determines: str,
              to_physical: Callable, from_physical: Callable, min: float = -math.inf, max: float = math.inf,
              min_inclusive: bool = True, max_inclusive: bool = True, ref: str = "") -> None:
        """Declare an alternative parameter that determines the physical parameter ``determines``."""
        self._claim(name, "alias")
        self._check_text(name, "alias", unit, description)
        self._aliases[name] = Alias(name, unit, description, determines, to_physical, from_physical,
                                    float(min), float(max), min_inclusive, max_inclusive, ref)

    def parameters_of(self, base: "Model") -> dict[str, Any]:
        """Declare every parameter and alias of ``base`` here, unchanged (a discretised or truncated
        form of a model keeps its parameters); returns name -> parameter symbol."""
        par = {}
        for p in base.parameters.values():
            par[p.name] = self.parameter(p.name, unit=p.unit, default=p.default, description=p.description,
                                         min=p.min, max=p.max, ref=p.ref, min_inclusive=p.min_inclusive,
                                         max_inclusive=p.max_inclusive)
        for al in base.aliases.values():
            self.alias(al.name, unit=al.unit, description=al.description, determines=al.determines,
                       to_physical=al.to_physical, from_physical=al.from_physical, min=al.min, max=al.max,
                       min_inclusive=al.min_inclusive, max_inclusive=al.max_inclusive, ref=al.ref)
        return par

    def mode(self, name: str, rhs: Mapping[Any, Any], *, aux: Mapping[str, Any] | None = None,
             switching: Mapping[str, Any] | None = None, description: str = "",
             default: bool | None = None) -> None:
        """Declare a mode: ``rhs`` maps each active state (symbol or name) to its derivative."""
        if name in self._modes:
            self._problems.append(f"duplicate mode '{name}'")
        self._modes[name] = {"rhs": dict(rhs), "aux": dict(aux or {}), "switching": dict(switching or {}),
                             "description": description}
        if default or (default is None and self._default_mode is None):
            self._default_mode = name

    # -- validation ---------------------------------------------------------------------
    def _state_name(self, key: Any) -> str | None:
        if isinstance(key, str):
            return key if key in self._states else None
        for n, s in self._states.items():
            if s.symbol is key or (isinstance(key, ca.SX) and key.is_symbolic() and ca.is_equal(key, s.symbol)):
                return n
        return None

    def build(self) -> "Model":
        """Validate the declaration and return the model; raise :class:`DeclarationError` with
        every problem found."""
        problems = list(self._problems)
        if not self._states:
            problems.append("no state declared (use ModelBuilder.state)")
        if not self._modes:
            problems.append("no equations declared (use ModelBuilder.mode with an rhs for every state)")
        known = set(self._params) | set(self._states) | set(self._inputs) | set(self._functionals)
        modes: dict[str, Mode] = {}
        for mname, spec in self._modes.items():
            names, exprs = [], []
            for key, expr in spec["rhs"].items():
                n = self._state_name(key)
                if n is None:
                    problems.append(f"mode '{mname}': rhs given for {key!r}, which is not a declared state")
                    continue
                names.append(n)
                exprs.append(ca.SX(expr))
            if not names:
                problems.append(f"mode '{mname}': no right-hand side given")
            for label, group in (("rhs", dict(zip(names, exprs))), ("aux", spec["aux"]),
                                 ("switching", spec["switching"])):
                for k, e in group.items():
                    e = ca.SX(e)
                    if e.shape != (1, 1):
                        problems.append(f"mode '{mname}': {label} '{k}' is not scalar (shape {e.shape})")
                        continue
                    for s in ca.symvar(e):
                        if s.name() not in known:
                            problems.append(f"mode '{mname}': {label} '{k}' uses undeclared symbol '{s.name()}'")
                        elif s.name() in self._states and s.name() not in names:
                            problems.append(f"mode '{mname}': {label} '{k}' uses state '{s.name()}', "
                                            f"which is not active in this mode")
            modes[mname] = Mode(mname, tuple(names), tuple(exprs), {k: ca.SX(e) for k, e in spec["aux"].items()},
                                {k: ca.SX(e) for k, e in spec["switching"].items()}, spec["description"])
        for a in self._aliases.values():
            if a.determines not in self._params:
                problems.append(f"alias '{a.name}' determines '{a.determines}', which is not a declared parameter")
        if self._default_mode in modes:
            default_states = set(modes[self._default_mode].states)
            for o in self._outputs.values():
                for s in ca.symvar(o.expr):
                    if s.name() not in known:
                        problems.append(f"output '{o.name}' uses undeclared symbol '{s.name()}'")
                    elif s.name() in self._states and s.name() not in default_states:
                        problems.append(f"output '{o.name}' uses state '{s.name()}', not active in the default mode")
        if problems:
            raise DeclarationError(self.name, problems)
        return Model(self.name, self.description, self.doc, self.kind, dict(self._params), dict(self._states),
                     dict(self._inputs), dict(self._outputs), dict(self._aliases), modes,
                     self._default_mode, dict(self.extras), dict(self._functionals))


class Model:
    """A validated, frozen model declaration and everything derived from it.

    Attributes:
        name, description, doc, kind: identity; ``doc`` is the model module's docstring.
        parameters, states, inputs, outputs, aliases, functionals: ordered name -> declaration maps.
        modes: name -> :class:`Mode`; ``default_mode`` is the one analyses use by default.
        extras: model-specific non-ODE representations (documented by the model).
    """

    def __init__(self, name, description, doc, kind, parameters, states, inputs, outputs, aliases, modes,
                 default_mode, extras, functionals=None):
        self.name = name
        self.description = description
        self.doc = doc
        self.kind = kind
        self.parameters: dict[str, Parameter] = parameters
        self.states: dict[str, Variable] = states
        self.inputs: dict[str, Variable] = inputs
        self.outputs: dict[str, Variable] = outputs
        self.aliases: dict[str, Alias] = aliases
        self.modes: dict[str, Mode] = modes
        self.default_mode: str = default_mode
        self.extras: dict[str, Any] = extras
        self.functionals: dict[str, Variable] = dict(functionals or {})
        self._cache: dict = {}

    def __repr__(self) -> str:
        return f"<Model {self.name}: {len(self.parameters)} parameters, modes {list(self.modes)}>"

    # -- symbols ---------------------------------------------------------------------------
    @cached_property
    def p_sym(self) -> ca.SX:
        return ca.vertcat(*[p.symbol for p in self.parameters.values()]) if self.parameters else ca.SX(0, 1)

    @cached_property
    def u_sym(self) -> ca.SX:
        """Inputs followed by functionals."""
        syms = [u.symbol for u in self.inputs.values()] + [w.symbol for w in self.functionals.values()]
        return ca.vertcat(*syms) if syms else ca.SX(0, 1)

    def x_sym(self, mode: str | None = None) -> ca.SX:
        m = self.mode(mode)
        return ca.vertcat(*[self.states[n].symbol for n in m.states])

    def mode(self, mode: str | None = None) -> Mode:
        name = self.default_mode if mode is None else mode
        if name not in self.modes:
            raise ParameterError(f"mode '{name}' is not a mode of model {self.name}; modes: {', '.join(self.modes)}")
        return self.modes[name]

    def state_names(self, mode: str | None = None) -> tuple[str, ...]:
        return self.mode(mode).states

    def rhs_expr(self, mode: str | None = None) -> ca.SX:
        return ca.vertcat(*self.mode(mode).rhs)

    # -- derived CasADi functions ------------------------------------------------------------
    def _fn(self, key: tuple, build: Callable[[], ca.Function]) -> ca.Function:
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def _ident(self, *parts: str) -> str:
        return "_".join([re.sub(r"\W", "_", self.name), *parts])

    def rhs_function(self, mode: str | None = None) -> ca.Function:
        """``f(x, u, p) -> xdot`` of a mode."""
        m = self.mode(mode)
        return self._fn(("rhs", m.name), lambda: ca.Function(
            self._ident(m.name, "rhs"), [self.x_sym(m.name), self.u_sym, self.p_sym],
            [ca.cse(self.rhs_expr(m.name))], ["x", "u", "p"], ["xdot"]))

    def jacobian_function(self, mode: str | None = None) -> ca.Function:
        """``J(x, u, p) -> df/dx`` (exact, by CasADi AD)."""
        m = self.mode(mode)

        def build():
            x = self.x_sym(m.name)
            return ca.Function(self._ident(m.name, "jac"), [x, self.u_sym, self.p_sym],
                               [ca.cse(ca.jacobian(self.rhs_expr(m.name), x))], ["x", "u", "p"], ["J"])
        return self._fn(("jac", m.name), build)

    def parameter_jacobian_function(self, name: str, mode: str | None = None) -> ca.Function:
        """``(x, u, p) -> (df/dx, d/dname df/dx, df/dname)``: what Newton on a boundary needs."""
        m = self.mode(mode)
        psym = self.parameters[name].symbol

        def build():
            x = self.x_sym(m.name)
            f = self.rhs_expr(m.name)
            J = ca.jacobian(f, x)
            return ca.Function(self._ident(m.name, "dJ", name), [x, self.u_sym, self.p_sym],
                               [J, ca.jacobian(ca.vec(J), psym), ca.jacobian(f, psym)])
        return self._fn(("pjac", m.name, name), build)

    def directional_derivatives_function(self, mode: str | None = None) -> ca.Function:
        """``(x, u, p, a, b, c) -> (B(a,b), C(a,b,c))``: exact second and third directional
        derivatives of the right-hand side at ``x`` (for normal forms)."""
        m = self.mode(mode)

        def build():
            x = self.x_sym(m.name)
            n = x.numel()
            a, b, c = (ca.SX.sym(k, n) for k in "abc")
            f = self.rhs_expr(m.name)
            d1 = ca.jtimes(f, x, a)
            d2 = ca.jtimes(d1, x, b)
            d3 = ca.jtimes(d2, x, c)
            return ca.Function(self._ident(m.name, "BC"), [x, self.u_sym, self.p_sym, a, b, c], [d2, d3],
                               ["x", "u", "p", "a", "b", "c"], ["B", "C"])
        return self._fn(("bc", m.name), build)

    def output_function(self) -> ca.Function:
        """``y(x, u, p)`` of the default mode's states."""
        def build():
            exprs = [o.expr for o in self.outputs.values()]
            return ca.Function(self._ident("outputs"), [self.x_sym(), self.u_sym, self.p_sym],
                               [ca.vertcat(*exprs) if exprs else ca.SX(0, 1)], ["x", "u", "p"], ["y"])
        return self._fn(("out",), build)

    def aux_function(self, mode: str | None = None) -> ca.Function:
        """``aux(x, u, p)``: the mode's auxiliary expressions followed by its switching functions,
        in declaration order (names in :meth:`aux_names`)."""
        m = self.mode(mode)

        def build():
            exprs = list(m.aux.values()) + list(m.switching.values())
            return ca.Function(self._ident(m.name, "aux"), [self.x_sym(m.name), self.u_sym, self.p_sym],
                               [ca.vertcat(*exprs) if exprs else ca.SX(0, 1)], ["x", "u", "p"], ["aux"])
        return self._fn(("aux", m.name), build)

    def aux_names(self, mode: str | None = None) -> list[str]:
        m = self.mode(mode)
        return list(m.aux) + list(m.switching)

    def generate_c(self, directory: str, basename: str | None = None, modes: list[str] | None = None) -> str:
        """Write CasADi-generated C for the right-hand sides, Jacobians, outputs and auxiliary
        functions of the given modes (all by default) and return the path of the C file."""
        import os
        basename = basename or self._ident("gen")
        cg = ca.CodeGenerator(basename + ".c", {"with_header": True})
        for mname in modes or list(self.modes):
            cg.add(self.rhs_function(mname))
            cg.add(self.jacobian_function(mname))
            cg.add(self.aux_function(mname))
        cg.add(self.output_function())
        os.makedirs(directory, exist_ok=True)
        cg.generate(directory.rstrip("/") + "/")
        return os.path.join(directory, basename + ".c")

    # -- values ------------------------------------------------------------------------------
    def defaults(self) -> dict[str, float]:
        return {n: p.default for n, p in self.parameters.items()}

    def resolve(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """All physical parameter values, from the defaults and ``overrides`` (physical parameters
        or aliases), validated.  Raises :class:`ParameterError` naming every bad entry."""
        overrides = dict(overrides or {})
        problems = []
        values = self.defaults()
        for k in overrides:
            if k not in self.parameters and k not in self.aliases:
                allowed = ", ".join(list(self.parameters) + list(self.aliases))
                problems.append(f"'{k}' is not a parameter of model {self.name} (parameters: {allowed})")
        for k, val in overrides.items():
            try:
                overrides[k] = float(val)
            except (TypeError, ValueError):
                problems.append(f"parameter '{k}' = {val!r} is not a number")
        if problems:
            raise ParameterError("; ".join(problems))
        for k, val in overrides.items():
            if k in self.parameters:
                values[k] = val
        for a in self.aliases.values():
            if a.name in overrides:
                if a.determines in overrides:
                    problems.append(f"parameters '{a.determines}' and '{a.name}' are both given, but '{a.name}' "
                                    f"determines '{a.determines}' (model {self.name}); give only one of them")
                    continue
                ap = a.as_parameter()
                if not ap.admits(overrides[a.name]):
                    problems.append(f"parameter '{a.name}' = {_fmt(overrides[a.name])} is outside {ap.interval()} "
                                    f"(model {self.name})")
                    continue
                values[a.determines] = float(a.to_physical(values, overrides[a.name]))
        by_alias = {a.determines for a in self.aliases.values() if a.name in overrides}
        for n, p in self.parameters.items():
            # A parameter an alias determines is checked against its lower bound only: upper bounds
            # are the physical range a user or an FMU host may give, while a dimensionless point is a
            # point of the dimensionless problem whatever physical values stand for it (the paper's
            # Eqs. (19)-(20) are the limit L -> inf; the analysis evaluates the model there).
            q = replace(p, max=math.inf) if n in by_alias and n not in overrides else p
            if not q.admits(values[n]):
                src = "" if n in overrides else " (determined by an alias)" if n in by_alias else " (default)"
                problems.append(f"parameter '{n}' = {_fmt(values[n])}{src} is outside {q.interval()} "
                                f"(model {self.name})")
        if problems:
            raise ParameterError("; ".join(problems))
        return values

    def alias_values(self, values: Mapping[str, float]) -> dict[str, float]:
        """The aliases' values at the given physical parameters."""
        return {a.name: float(a.from_physical(values)) for a in self.aliases.values()}

    def line(self, vary: str, params: Mapping[str, float] | None = None) -> "ParameterLine":
        """The model along the parameter (or alias) ``vary`` with ``params`` fixed: the common ground of
        every one-parameter analysis (boundaries, Hopf points, continuation).

        Raises:
            ParameterError: ``vary`` is not a parameter or alias, is also among ``params``, or ``params``
                do not resolve.
        """
        return ParameterLine(self, vary, params)

    def p_vector(self, values: Mapping[str, float]) -> np.ndarray:
        return np.array([float(values[n]) for n in self.parameters], dtype=float)

    def u_vector(self, inputs: Mapping[str, float] | None = None,
                 functionals: Mapping[str, float] | None = None) -> np.ndarray:
        """The ``u`` argument of derived functions: inputs (start values unless given) followed by
        functionals (0 unless given)."""
        inputs, functionals = dict(inputs or {}), dict(functionals or {})
        bad = [k for k in inputs if k not in self.inputs]
        if bad:
            raise ParameterError(f"'{bad[0]}' is not an input of model {self.name} "
                                 f"(inputs: {', '.join(self.inputs) or 'none'})")
        bad = [k for k in functionals if k not in self.functionals]
        if bad:
            raise ParameterError(f"'{bad[0]}' is not a functional of model {self.name} "
                                 f"(functionals: {', '.join(self.functionals) or 'none'})")
        vals = [float(inputs.get(n, u.start)) for n, u in self.inputs.items()]
        vals += [float(functionals.get(n, 0.0)) for n in self.functionals]
        return np.array(vals, dtype=float)

    def x_vector(self, init: Mapping[str, float] | None = None, mode: str | None = None) -> np.ndarray:
        """State vector of a mode from start values and ``init`` overrides (by name)."""
        init = dict(init or {})
        names = self.state_names(mode)
        bad = [k for k in init if k not in names]
        if bad:
            raise ParameterError(f"'{bad[0]}' is not a state of model {self.name} in mode {self.mode(mode).name} "
                                 f"(states: {', '.join(names)})")
        return np.array([float(init.get(n, self.states[n].start)) for n in names], dtype=float)

    def equilibrium(self, values: Mapping[str, float], inputs: Mapping[str, float] | None = None,
                    x0: np.ndarray | None = None, mode: str | None = None, tol: float = 1e-12) -> np.ndarray:
        """An equilibrium of a mode by Newton from ``x0`` (default: the start values), with the
        exact Jacobian.  Raises :class:`AnalysisError` if Newton does not converge."""
        f, J = self.rhs_function(mode), self.jacobian_function(mode)
        p, u = self.p_vector(values), self.u_vector(inputs)
        x = self.x_vector(mode=mode) if x0 is None else np.array(x0, dtype=float)
        for _ in range(50):
            r = np.array(f(x, u, p)).ravel()
            if not np.all(np.isfinite(r)):
                break
            if np.linalg.norm(r) <= tol * (1 + np.linalg.norm(x)):
                return x
            try:
                x = x - np.linalg.solve(np.array(J(x, u, p)), r)
            except np.linalg.LinAlgError:
                break
        raise AnalysisError(f"no equilibrium of model {self.name} found near x0={list(np.round(x, 6))}: Newton did "
                            f"not converge; try another starting point or parameter values")

    def describe(self) -> dict:
        """JSON-ready description: name, description, parameters, aliases, states, inputs, outputs, modes."""
        return {
            "name": self.name,
            "description": self.description,
            "kind": self.kind,
            "parameters": [p.as_dict() for p in self.parameters.values()],
            "aliases": [a.as_dict() for a in self.aliases.values()],
            "states": [s.as_dict() for s in self.states.values()],
            "inputs": [u.as_dict() for u in self.inputs.values()],
            "outputs": [{k: v for k, v in o.as_dict().items() if k != "start"} for o in self.outputs.values()],
            "functionals": [{k: v for k, v in w.as_dict().items() if k != "start"} for w in self.functionals.values()],
            "modes": [{"name": m.name, "states": list(m.states), "description": m.description,
                       "aux": list(m.aux), "switching": list(m.switching)} for m in self.modes.values()],
            "default_mode": self.default_mode,
        }


class ParameterLine:
    """A model along one parameter or alias ``vary``, every other parameter fixed (see :meth:`Model.line`).

    Attributes:
        model, vary, params: the model, the varied name, the fixed overrides.
        phys: the physical parameter that ``vary`` sets (``vary`` itself, or the one its alias determines).
        index: position of ``phys`` in the parameter vector.
        parameter: the :class:`Parameter` of ``vary`` (bounds; an alias as a parameter).
    """

    def __init__(self, model: Model, vary: str, params: Mapping[str, float] | None = None):
        if vary not in model.parameters and vary not in model.aliases:
            allowed = ", ".join(list(model.parameters) + list(model.aliases))
            raise ParameterError(f"'{vary}' is not a parameter of model {model.name} (parameters: {allowed})")
        self.model, self.vary, self.params = model, vary, dict(params or {})
        if vary in self.params:
            raise ParameterError(f"parameter '{vary}' is varied and also given as a fixed value (-p / params); "
                                 f"give it only once")
        model.resolve(self.params)  # the fixed values, validated once with the model's messages
        self.is_alias = vary in model.aliases
        self.phys = model.aliases[vary].determines if self.is_alias else vary
        self.index = list(model.parameters).index(self.phys)
        self.parameter = model.parameters[vary] if not self.is_alias else model.aliases[vary].as_parameter()
        # an alias among the fixed values is resolved after ``vary`` and may depend on it (delay tyre:
        # V = v/(2aα) held while l varies moves v, α depending on l): then more than ``phys`` moves
        self.coupled = any(k in model.aliases for k in self.params)

    def values(self, mu: float) -> dict[str, float]:
        """The resolved physical parameter values at ``vary = mu``."""
        return self.model.resolve({**self.params, self.vary: mu})

    def report(self, mu: float) -> dict[str, float]:
        """:meth:`values` plus the aliases' values (what results report)."""
        vals = self.values(mu)
        return {**vals, **self.model.alias_values(vals)}

    def lower_bound(self, open_margin: float = 0.0) -> float:
        """The lower bound of ``vary`` (the infimum of its admissible values; −inf if none); an open
        bound is moved inside by ``open_margin``·max(1, |bound|)."""
        lo = self.parameter.min
        if math.isinf(lo):
            return -math.inf
        return lo if self.parameter.min_inclusive else lo + open_margin * max(1.0, abs(lo))

    def dparams_dmu(self, mu: float) -> dict[str, float]:
        """{physical parameter: d/d(vary)} of every physical parameter that moves along the line.

        ``{phys: 1.0}`` when ``vary`` is physical and no alias is among the fixed values; otherwise
        central differences of the resolved values, step 1e-6·max(1, |mu|) (one-sided at the lower
        bound), error O(h²) ≈ 1e-12 relative."""
        if not self.is_alias and not self.coupled:
            return {self.phys: 1.0}
        h = 1e-6 * max(1.0, abs(mu))
        lo = self.lower_bound()
        hi = self.parameter.max
        if mu - h <= lo:
            a, b = mu, mu + h
        elif mu + h >= hi:
            a, b = mu - h, mu
        else:
            a, b = mu - h, mu + h
        va, vb = self.values(a), self.values(b)
        return {k: (vb[k] - va[k]) / (b - a) for k in vb if vb[k] != va[k]}
