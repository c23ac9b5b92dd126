"""Helpers of tests/test_fmu_standard.py (issue 18): FMI calls with statuses instead of exceptions,
and the walk over every declared parameter bound of an FMU."""

from __future__ import annotations

import math

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from fmu_common import Loop


def status(fn, *a, **kw):
    """(status, result) of one fmpy call (fmpy raises for statuses above fmi2Warning)."""
    try:
        return 0, fn(*a, **kw)
    except FMICallException as e:
        return e.status, None


def beyond(v, bound: str):
    """The first value beyond the declared ``bound`` ("min" or "max") of variable ``v``: the next
    double outside for a Real, the next integer for an Integer."""
    b = getattr(v, bound)
    if v.type == "Integer":
        return int(b) - 1 if bound == "min" else int(b) + 1
    return math.nextafter(float(b), -math.inf if bound == "min" else math.inf)


#: the one rule between parameters (the rigid wheel, sc_rigid.c / fmu_contact.py: mu_d <= mu_s): walking
#: one of them, the other is given the same value (the smallest admissible move)
COUPLED = {"mu_s": ("mu_d", min), "mu_d": ("mu_s", max)}


def exit_status(path, v, value) -> tuple[int, int, str]:
    """(status of the set, status of fmi2ExitInitializationMode, messages) with parameter ``v`` set to
    ``value`` and every other variable at its start value (but for :data:`COUPLED`)."""
    L = Loop(path)
    vr = [v.valueReference]
    if v.type == "Integer":
        st_set, _ = status(L.s.setInteger, vr, [int(value)])
    else:
        st_set, _ = status(L.s.setReal, vr, [float(value)])
    if v.name in COUPLED and COUPLED[v.name][0] in L.vr and st_set <= 1:
        other, pick = COUPLED[v.name]
        start = next(float(w.start) for w in L.md.modelVariables if w.name == other)
        st_set, _ = status(L.s.setReal, [L.vr[other]], [pick(start, float(value))])
    st_exit = 3
    if st_set <= 1:
        st_exit, _ = status(L.s.exitInitializationMode)
    msgs = L.messages()
    L.s.freeInstance()
    return st_set, st_exit, msgs


def walk_bounds(path) -> tuple[int, list[str]]:
    """Every declared min/max of every parameter of the FMU at ``path``: the bound itself must be
    accepted (set and fmi2ExitInitializationMode fmi2OK), the first value beyond it refused with
    fmi2Error (at the set or at fmi2ExitInitializationMode).  Returns (number of bounds, problems)."""
    md = read_model_description(str(path))
    problems, n = [], 0
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        for bound in ("min", "max"):
            b = getattr(v, bound)
            if b is None:
                continue
            n += 1
            st_set, st_exit, msgs = exit_status(path, v, b)
            if st_set > 1 or st_exit > 1:
                problems.append(f"{md.coSimulation.modelIdentifier}: {v.name} = declared {bound} {b!r} refused "
                                f"(set {st_set}, exit {st_exit}): {msgs[-300:]}")
            x = beyond(v, bound)
            st_set, st_exit, msgs = exit_status(path, v, x)
            if not (st_set == 3 or st_exit == 3):
                problems.append(f"{md.coSimulation.modelIdentifier}: {v.name} = {x!r} beyond the declared {bound} "
                                f"{b!r} accepted (set {st_set}, exit {st_exit})")
    return n, problems
