"""What the FMU test files share: the build parameters and a low-level fmpy loop (the session fixture
``fmus`` that builds every FMU once is in conftest.py)."""

from __future__ import annotations

import os
import shutil

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

RIGID_P = {"l": 0.3}
CREEP_P = {"l": 0.19}
DELAY_P = {"L": 3.0, "V": 0.2}
SD_P = {"l": 0.3}
STRING_P = {"l": 0.3}
#: the win64 tools, None where not installed (the win64 DLL tests' skip marks, conftest.py's ``wine_env``)
MINGW = shutil.which("x86_64-w64-mingw32-gcc")
WINE = shutil.which("wine64") or ("/usr/lib/wine/wine64" if os.path.exists("/usr/lib/wine/wine64") else None)
KEEP = []  # ctypes callbacks handed to FMUs must outlive them (see harness/cosim.py)


def _b(model, params, **kw):
    def build(out):
        from shimmy_fmu.fmu_build import build_fmu
        return build_fmu(model, params, out_dir=out, **kw)
    return build


#: every FMU of the suite: key -> build(out_dir) (the conftest fixture ``fmus``)
BUILDS = {
    "rigid": _b("rigid-wheel", RIGID_P),
    "creep": _b("creep-tyre", CREEP_P),
    "creep_tyre": _b("creep-tyre", CREEP_P, kind="tyre"),
    "delay": _b("delay-tyre", DELAY_P),
    "delay_tyre": _b("delay-tyre", DELAY_P, kind="tyre"),
    "creep_c": _b("creep-tyre", CREEP_P, stepper="c"),
    "sd": _b("schlippe-dietrich", SD_P),
    "sd_tyre": _b("schlippe-dietrich", SD_P, kind="tyre"),
    "string": _b("string-tyre", STRING_P),
}

def _n(model, params, **kw):
    """A native build; linux64 only unless ``win64`` is given (the win64 DLL tests use the creep FMU's, and a
    MinGW cross-compile is ~1.6 s a build)."""
    def build(out):
        from shimmy_fmu.fmu_build.native_build import build_native_fmu
        return build_native_fmu(model, params, out_dir=out, **{"win64": False, **kw})
    return build


#: the native C runtime's FMUs of the same models, kinds and parameters (the fixture ``native_fmus``); the
#: creep towed wheel with its win64 DLL (tests/test_native_fmu.py's DLL tests)
NATIVE_BUILDS = {k: _n(m, p, **kw) for k, (m, p, kw) in {
    "rigid": ("rigid-wheel", RIGID_P, {}),
    "creep": ("creep-tyre", CREEP_P, {"win64": "auto"}),
    "creep_tyre": ("creep-tyre", CREEP_P, {"kind": "tyre"}),
    "delay": ("delay-tyre", DELAY_P, {}),
    "delay_tyre": ("delay-tyre", DELAY_P, {"kind": "tyre"}),
    "sd": ("schlippe-dietrich", SD_P, {}),
    "sd_tyre": ("schlippe-dietrich", SD_P, {"kind": "tyre"}),
    "string": ("string-tyre", STRING_P, {}),
}.items()}


def _vehicle():
    """The generic declaration of the FMI 3.0 tests (tests/test_fmi3.py): the caster vehicle at l = 0.19."""
    from shimmy_fmu.harness.vehicle import caster_vehicle_model

    return caster_vehicle_model(l=0.19)


#: the FMI 3.0 co-simulation builds (model or None for the generic vehicle, parameters, kind) of
#: tests/test_fmi3.py and tests/test_fmu_fuzz3.py (the conftest fixture ``fmi3_fmus``); linux64 only but
#: WIN64_KEY's, whose DLL tests/test_fmi3.py runs
FMI3_CASES = {
    "rigid": ("rigid-wheel", RIGID_P, "towed-wheel"),
    "creep": ("creep-tyre", CREEP_P, "towed-wheel"),
    "creep_tyre": ("creep-tyre", CREEP_P, "tyre"),
    "delay": ("delay-tyre", DELAY_P, "towed-wheel"),
    "delay_tyre": ("delay-tyre", DELAY_P, "tyre"),
    "generic": (None, {}, "generic"),
    "sd": ("schlippe-dietrich", SD_P, "towed-wheel"),
    "sd_tyre": ("schlippe-dietrich", SD_P, "tyre"),
    "string": ("string-tyre", STRING_P, "towed-wheel"),
    "string_tyre": ("string-tyre", STRING_P, "tyre"),
    "mol": ("delay-tyre-mol", {}, "towed-wheel"),
}
WIN64_KEY = "creep"


def _fmi3(key):
    model, params, kind = FMI3_CASES[key]

    def build(out):
        from shimmy_fmu.fmu_build.native_build import build_native_fmu
        return build_native_fmu(model or _vehicle(), params, kind=kind, out_dir=out, fmi_version=3,
                                win64="auto" if key == WIN64_KEY else False)
    return build


FMI3_BUILDS = {k: _fmi3(k) for k in FMI3_CASES}


def build_all(out):
    """Every FMU of :data:`BUILDS`, built into ``out/<key>/``."""
    return {k: build(out / k) for k, build in BUILDS.items()}


def build_all_native(out):
    """Every FMU of :data:`NATIVE_BUILDS`, built into ``out/<key>/``."""
    return {k: build(out / k) for k, build in NATIVE_BUILDS.items()}


class Loop:
    """fmpy FMU2Slave with a message-collecting logger."""

    def __init__(self, path, name="inst", stop=None):
        from fmpy import extract
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
            fmi2CallbackFreeMemoryTYPE
        from fmpy import calloc, free

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.log = []
        log = self.log
        cb = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: log.append((st, (msg or b"").decode())))
        cbs = fmi2CallbackFunctions()
        cbs.logger = cb
        cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        KEEP.append((cb, cbs, log))
        self.s.instantiate(loggingOn=True, callbacks=cbs)
        self.s.setupExperiment(startTime=0.0, stopTime=stop)
        self.s.enterInitializationMode()
        self.t = 0.0

    def set(self, **values):
        for k, v in values.items():
            self.s.setReal([self.vr[k]], [float(v)])

    def init(self, **values):
        self.set(**values)
        self.s.exitInitializationMode()

    def get(self, *names):
        return self.s.getReal([self.vr[n] for n in names])

    def step(self, h):
        self.s.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def messages(self):
        return "\n".join(m for _, m in self.log)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def status_of(call) -> int:
    """The fmi2Status of an fmpy call (fmpy raises for statuses above fmi2Warning)."""
    from fmpy.fmi1 import FMICallException

    try:
        call()
        return 0
    except FMICallException as e:
        return e.status


def refuse(L: Loop, call) -> int:
    """The status of ``call`` on ``L``; when it is fmi2Error the instance must then be in state Error
    (FMI 2.0.4 sec. 2.1.3: after fmi2Error a step is refused, naming the state), and the FMU state
    taken just before the call is restored (fmi2SetFMUstate, the standard's way on), so that a test
    can go on and compare the run with a twin's: what the refused call must not have changed."""
    saved = L.s.getFMUstate()
    st = status_of(call)
    if st == 3:
        n = len(L.log)
        assert status_of(lambda: L.s.doStep(L.t, 1e-3)) == 3
        assert "not allowed in state Error" in "\n".join(m for _, m in L.log[n:]), L.log[n:]
        L.s.setFMUstate(saved)
    L.s.freeFMUstate(saved)
    return st
