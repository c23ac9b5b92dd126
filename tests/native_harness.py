"""ctypes driver of one native model component (fmu_build/native/sc_*.c) for the tests.

Compiles a component with a minimal ``sc_model.h`` (only the macros the component uses, written
here from the build's names) into a shared library in a temporary directory and calls the
interface of INTERFACES.md section C (fmu_build/native/component.h) directly, before/without the
fmi2 layer.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
from pathlib import Path

import numpy as np

from shimmy_fmu.runtime.dopri_c import compile_command, find_compiler

NATIVE = Path(__file__).resolve().parent.parent / "fmu_build" / "native"


def _ident(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def model_header(params, inputs, outputs, extra: str = "") -> str:
    """A minimal sc_model.h: counts and SC_PAR_/SC_IN_/SC_OUT_ index macros by name, plus ``extra``."""
    lines = ["#ifndef SC_MODEL_H", "#define SC_MODEL_H",
             f"#define SC_N_PARAMS {len(params)}", f"#define SC_N_INPUTS {len(inputs)}",
             f"#define SC_N_OUTPUTS {len(outputs)}"]
    for pre, names in (("SC_PAR_", params), ("SC_IN_", inputs), ("SC_OUT_", outputs)):
        lines += [f"#define {pre}{_ident(n)} {i}" for i, n in enumerate(names)]
    lines += [extra, "#endif", ""]
    return "\n".join(lines)


class Component:
    """One compiled component and one instance of it (the block is a ctypes buffer)."""

    def __init__(self, lib_path: Path, n_params: int, n_inputs: int, n_outputs: int):
        self.lib = ctypes.CDLL(str(lib_path), mode=getattr(ctypes, "RTLD_LOCAL", 0))
        L = self.lib
        dp = ctypes.POINTER(ctypes.c_double)
        L.sc_instance_size.restype = ctypes.c_size_t
        L.sc_instance_size.argtypes = [dp]
        L.sc_configure.restype = ctypes.c_int
        L.sc_configure.argtypes = [ctypes.c_void_p, dp, dp, ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
        L.sc_set_inputs.restype = None
        L.sc_set_inputs.argtypes = [ctypes.c_void_p, dp]
        L.sc_do_step.restype = ctypes.c_int
        L.sc_do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                 ctypes.c_char_p, ctypes.c_size_t]
        L.sc_outputs.restype = None
        L.sc_outputs.argtypes = [ctypes.c_void_p, dp]
        self.np_, self.ni, self.no = n_params, n_inputs, n_outputs
        self.msg = ctypes.create_string_buffer(2048)
        self.block = None
        self._out = np.zeros(n_outputs)
        self._in = np.zeros(max(n_inputs, 1))

    @staticmethod
    def _dp(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def configure(self, params, inputs, t0=0.0):
        """Allocate (zeroed) and configure; returns (status, message)."""
        self._p = np.array(params, dtype=float)
        size = self.lib.sc_instance_size(self._dp(self._p))
        self.block = ctypes.create_string_buffer(size)
        self._in[:] = inputs
        rc = self.lib.sc_configure(self.block, self._dp(self._p), self._dp(self._in), t0, self.msg, len(self.msg))
        return rc, self.msg.value.decode()

    def set_inputs(self, inputs):
        self._in[:] = inputs
        self.lib.sc_set_inputs(self.block, self._dp(self._in))

    def do_step(self, t, h, max_steps=1_000_000):
        """One step; on error the block is restored (as the fmi2 layer does); returns (status, message)."""
        saved = self.block.raw
        rc = self.lib.sc_do_step(self.block, t, h, max_steps, self.msg, len(self.msg))
        if rc != 0:
            ctypes.memmove(self.block, saved, len(saved))
        return rc, self.msg.value.decode()

    def outputs(self):
        self.lib.sc_outputs(self.block, self._dp(self._out))
        return self._out.copy()

    def get_state(self) -> bytes:
        return self.block.raw

    def set_state(self, raw: bytes) -> None:
        ctypes.memmove(self.block, raw, len(raw))


def build_component(tmp: Path, source: str, header: str, extra_sources=(), name="comp") -> Path:
    """Compile ``fmu_build/native/<source>`` with ``header`` as sc_model.h (and ``extra_sources``)
    with the FMU build's flags; returns the library path.  Raises RuntimeError with the compiler output."""
    cc = find_compiler()
    tmp = Path(tmp)
    (tmp / "sc_model.h").write_text(header)
    lib = tmp / f"lib{name}.so"
    cmd = compile_command(cc, lib, [NATIVE / source, *extra_sources])
    cmd[1:1] = ["-std=c99", "-Wall", "-Werror", f"-I{tmp}", f"-I{NATIVE}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling {source} failed ({' '.join(map(str, cmd))}):\n{r.stderr}")
    return lib


# ---------------------------------------------------------------------------------------------
# the delay-tyre components: headers and the Python reference engines with the same generated C
# ---------------------------------------------------------------------------------------------
TYRE_PARAMS = ["a", "c", "n_points"]
TYRE_INPUTS = ["vx", "y", "vy", "yaw", "yaw_rate"]
TYRE_OUTPUTS = ["Fy", "Mz", "q_trailing"]
TOWED_PARAMS = ["a", "l", "c", "I_A", "d", "psi_0", "Omega_0", "n_points", "dt_max"]   # the FMU's vr order
TOWED_INPUTS = ["v", "y_A_dot"]
TOWED_OUTPUTS = ["F_y", "M_z", "psi", "psi_dot", "M_contact", "F_tyre", "q_trailing"]


def delay_tyre_model():
    from shimmy_fmu.equations import get_model

    return get_model("delay-tyre")


def python_spec(m) -> dict:
    """The parts of spec.json the delay engines read (as fmu_build/build.py writes them)."""
    pn = list(m.parameters)
    d = m.defaults()
    return {"p_names": pn, "p_default": [float(d[k]) for k in pn], "default_mode": m.default_mode,
            "modes": {m.default_mode: {"rhs": f"{m.default_mode}_rhs"}}, "u_names": ["M_contact"],
            "extra": {"n_default": 128}}


def generate_rhs(m, tmp: Path):
    """CasADi-generated C of the default mode's right-hand side (as the build generates it), compiled
    alone for the Python engine (cfunctions.CFunction); returns (casadi Function, C file, library)."""
    import casadi as ca

    f = m.rhs_function(m.default_mode)
    cg = ca.CodeGenerator("gen_rhs.c", {"with_header": False})
    cg.add(f)
    cg.generate(str(tmp) + "/")
    lib = tmp / "librhs.so"
    r = subprocess.run(compile_command(find_compiler(), lib, [tmp / "gen_rhs.c"]), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    return f, tmp / "gen_rhs.c", lib


def towed_header(m, f) -> str:
    pn = list(m.parameters)
    d = m.defaults()
    states = list(m.state_names(m.default_mode))
    role = "".join("p" if k in pn else ("x" if k.endswith("_0") else "e") for k in TOWED_PARAMS)
    idx = [pn.index(k) if k in pn else (states.index(k[:-2]) if k.endswith("_0") else -1) for k in TOWED_PARAMS]
    mode = m.default_mode
    extra = "\n".join([
        f"#define SC_NP {len(pn)}",
        "static const double SC_P_DEFAULT[SC_NP] = {" + ", ".join(repr(float(d[k])) for k in pn) + "};",
        *[f"#define SC_P_{_ident(k)} {i}" for i, k in enumerate(pn)],
        "#define SC_NU 1", "#define SC_U_M_contact 0",
        f'static const char SC_PARAM_ROLE[] = "{role}";',
        "static const int SC_PARAM_INDEX[] = {" + ", ".join(map(str, idx)) + "};",
        f"#define SC_FN_{mode}_rhs {f.name()}",
        f"#define SC_FN_{mode}_rhs_SZ_IW {f.sz_iw()}", f"#define SC_FN_{mode}_rhs_SZ_W {f.sz_w()}",
        f"#define SC_FN_{mode}_rhs_N_IN {f.n_in()}", f"#define SC_FN_{mode}_rhs_SZ_ARG {f.sz_arg()}",
        f"#define SC_FN_{mode}_rhs_SZ_RES {f.sz_res()}",
        f"int {f.name()}(const double** arg, double** res, long long* iw, double* w, int mem);"])
    return model_header(TOWED_PARAMS, TOWED_INPUTS, TOWED_OUTPUTS, extra)


# ---------------------------------------------------------------------------------------------
# the rigid wheel: the build's generated C and sc_model.h (fmu_build/native_build.py), the Python engine
# ---------------------------------------------------------------------------------------------
def generate_model(model: str, kind: str, tmp: Path):
    """The build's spec, generated C sources (CasADi), sc_model.h and sc_build.c (written to ``tmp``), as
    build_native_fmu makes them; returns (spec, list of the generated C sources)."""
    import shimmy_fmu.fmu_build.spec as _b
    from shimmy_fmu.equations import get_model
    from shimmy_fmu.fmu_build.native_build import BUILD_C, build_source
    from shimmy_fmu.fmu_build.native_build import model_header as native_model_header
    from shimmy_fmu.fmu_build.ports import port_definition

    tmp.mkdir(parents=True, exist_ok=True)
    m = get_model(model)
    values = m.resolve(None)
    pd = port_definition(m, kind)
    cc = find_compiler()
    gen: dict = {}
    fn_spec, _, _ = _b._functions(m, pd, tmp / "gen", tmp, "t0", cc, [], "python", generated=gen)
    spec = _b._spec(m, pd, values, fn_spec, "t0", _b.model_identifier(m.name, kind), True, cc, 1e-8, 1e-10)
    (tmp / "sc_model.h").write_text(native_model_header(spec, gen["functions"]))
    (tmp / BUILD_C).write_text(build_source(spec))        # the start values and identity sc_model.h declares
    return spec, [Path(s) for s in gen["sources"]]


def build_rigid(tmp: Path):
    """(spec, component library, library of the generated functions alone for the Python engine)."""
    spec, sources = generate_model("rigid-wheel", "towed-wheel", tmp)
    cc = find_compiler()
    flib = tmp / "libfuncs.so"
    r = subprocess.run(compile_command(cc, flib, sources), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    lib = tmp / "librigid.so"
    guard = NATIVE.parent / "c"
    cmd = compile_command(cc, lib, [NATIVE / "sc_rigid.c", *sources, tmp / "sc_build.c"])
    cmd[1:1] = ["-std=c99", "-Wall", "-Werror", f"-I{tmp}", f"-I{NATIVE}", f"-I{guard}", f"-I{tmp / 'gen'}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling sc_rigid.c failed:\n{r.stderr}")
    return spec, lib, flib


def python_rigid_engine(spec: dict, flib: Path):
    from shimmy_fmu.runtime.cfunctions import CFunction, load_library
    from shimmy_fmu.runtime.fmu_contact import RollingSlidingEngine

    L = load_library(str(flib))
    funcs = {k: CFunction(L, f["symbol"], f["in"], f["out"]) for k, f in spec["functions"].items()}
    return RollingSlidingEngine(spec, funcs)
