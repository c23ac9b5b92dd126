"""The FMI 2.0 status shim: a small C library in front of pythonfmu's wrapper, so FMUs return fmi2Error.

pythonfmu 0.7.0's prebuilt wrapper (``binaries/linux64/<id>.so`` of a pythonfmu FMU) maps a Python
``do_step`` returning False to ``fmi2Discard`` (and reports Terminated), an escaping Python
exception to ``fmi2Fatal`` (after which its ``fmi2FreeInstance`` crashes the host), and has no way
to return ``fmi2Error`` (``pythonfmu-export/src/pythonfmu/fmi_functions.cpp``).  FMI 2.0 wants
fmi2Error for a bad parameter or input.  So :func:`install_shim`, at build time, generates and
compiles the C below and puts it into the FMU as ``binaries/linux64/<id>.so``; pythonfmu's wrapper
moves beside it as ``<id>_pythonfmu.so``.  The shim ``dlopen``s the wrapper by full path (the
directory of the shim itself, found with ``dladdr``; ``RTLD_NOW | RTLD_LOCAL``) at the first
``fmi2Instantiate`` and forwards all 34 functions of FMI 2.0 for co-simulation.  The C is
``fmu_build/c/pythonfmu_shim.c`` after a generated configuration block (:func:`c_source`: the recorded
libpython and python3), compiled with a small file of what the FMU has of its own (:func:`identity_source`:
model identifier, GUID, build tag, the ``sg_var`` table of the variables from the specification).  It adds (issue 13):

* the FMI 2.0 co-simulation state machine of ``fmu_build/c/fmi2_guard.h`` (shared with the native
  runtime): a call not allowed in the instance's state, and a set the variable's causality,
  variability, initial or type forbids in that state, is logged naming call, variable and state and
  answered with ``fmi2Error``, nothing forwarded; ``fmi2DoStep`` with a NaN/infinite communication
  point or a NaN/infinite/non-positive step likewise.  The state follows the answers
  (exitInitializationMode -> StepComplete, or Error when it failed; a failed step -> Error; terminate,
  reset); after ``fmi2SetFMUstate`` the shim asks the slave the FMI state the restored state was
  taken in (``fmi2GetInteger`` of ``STATUS_VR + 1``);
* FMU states in boxes the shim knows: a pointer that is not a live state of this FMU (another FMU's,
  a freed one) is refused without being touched; ``fmi2DeSerializeFMUstate`` checks the header of
  ``fmu_build/c/STATE_FORMAT.md`` (magic, version, runtime, model identifier, build tag, length,
  FNV-1a checksum) in C before Python sees the bytes, and asks the slave whether the payload parsed;
  ``fmi2SetFMUstate`` asks whether the state fit: either failure is ``fmi2Error``;
* ``fmi2GetReal`` never returns a non-finite value with ``fmi2OK`` (``fmi2Error``: the model diverged);
* a host without Python in its process: the shim loads the shared libpython recorded at build
  (``$SHIMMY_FMU_LIBPYTHON`` overrides) with ``RTLD_GLOBAL`` and puts the build's ``python3``
  (``$SHIMMY_FMU_PYTHON``) first on ``PATH`` while the first ``fmi2Instantiate`` of pythonfmu's
  wrapper starts its interpreter, then gives the host its ``PATH`` back; a missing library gives a
  message saying what to install or set.

And, as before:

* ``fmi2GetReal``/``GetInteger``/``GetBoolean``/``SetReal``/``SetInteger``/``SetBoolean``: a value
  reference that is not a variable of the FMU (the value references are 0..n-1, n variables, from
  the specification) is refused in C — logged (category ``logStatusError``, naming the value
  reference and the valid range) and answered with ``fmi2Error``; a refused set takes no value of
  the call, a refused get returns NaN (Real) or 0 (Integer, Boolean) for every value of the call.
  Without this check pythonfmu's wrapper passed a value reference >= 2^31 to Python as a negative
  int, which read another variable, and one that does not exist gave ``fmi2OK``.  The reserved
  :data:`STATUS_VR` is refused like any other (the shim itself reads it through the wrapper's
  function, not through its own exported ``fmi2GetInteger``);
* ``fmi2SetReal``: a non-finite value is refused in C — logged (category ``logStatusError``,
  naming the variable from a value-reference table generated from the specification) and
  answered with ``fmi2Error``; no value of that call is taken;
* after ``fmi2ExitInitializationMode`` (always) and after any forwarded call that returned
  ``fmi2Discard`` (``fmi2DoStep``): the shim asks the Python slave which status it meant, by
  ``fmi2GetInteger`` of the reserved value reference :data:`STATUS_VR` (not in the
  modelDescription; per instance, under the GIL, no ctypes).  The slave answers its pending
  status (0 ok, 2 discard, 3 error) and clears it; 3 becomes ``fmi2Error``;
* ``fmi2GetString``/``fmi2SetString``: our FMUs have no String variables; a call with values is
  answered with ``fmi2Error`` in C (pythonfmu's base class would raise, i.e. ``fmi2Fatal``);
* after any ``fmi2Fatal`` from the wrapper the instance is dead: every call but
  ``fmi2FreeInstance`` answers ``fmi2Fatal`` without reaching Python, and ``fmi2FreeInstance``
  frees only the shim's part (after a Python exception the wrapper has already released the
  Python instance: measured, the next fmi2DoStep through pythonfmu alone is a segmentation fault;
  leaking that instance is the price of keeping the host alive);
* **libcosim** (OSP's master, libcosimpy) calls fmi2SetReal (start values),
  fmi2EnterInitializationMode and fmi2ExitInitializationMode in worker threads without catching
  the exception it throws for fmi2Error, so an honest error there aborts the whole process
  (``terminate called after throwing an instance of 'cosim::error'``; measured with libcosimpy
  0.0.6, ``fixed_step_algorithm::initialize`` and ``utility/thread_pool.hpp`` of libcosim); its
  ``do_step`` catches and reports.  So when the calling host is libcosim, an error before the first
  fmi2DoStep is logged with status error as usual but answered with ``fmi2Warning``, and every
  fmi2DoStep then answers ``fmi2Error`` (libcosim: the run fails, the process lives).  Every other
  host gets ``fmi2Error`` where it happens, also in a process that holds libcosim too (fmpy beside
  a libcosimpy execution).  "The calling host is libcosim" is decided per instance in
  fmi2Instantiate, from its return address (``dladdr(__builtin_return_address(0))``): the shared
  object it lies in is named ``libcosim*``.  Measured: libcosimpy 0.0.6's call comes from its
  ``libcosimc.so`` (the FMI Library that makes the call is linked into it statically), fmpy's from
  ``libffi.so.8`` (ctypes).  A libcosim built against a shared FMI Library (``libfmilib_shared.so``)
  would not be recognised and get ``fmi2Error``, i.e. abort: not seen with libcosimpy;
* loading failures (typically a non-Python host without libpython preloaded: ``undefined symbol:
  _Py_NoneStruct``) are logged with the remedy and ``fmi2Instantiate`` returns NULL, instead of
  the host failing to load the FMU's binary;
* **exit**: pythonfmu 0.7.0's wrapper releases its interpreter state twice when the process exits
  (its C++ static ``shared_ptr`` is destroyed by an exit handler, then its library destructor
  ``finalizePythonInterpreter`` assigns to the destroyed object — valgrind: invalid read in
  ``finalizePythonInterpreter`` under ``_dl_fini``, in Python hosts too).  In a host that is not a
  Python program that double release corrupts the heap and the process aborts after ``main``
  returned (``free(): corrupted unsorted chunks``; measured with the creep-tyre FMU in the C host
  of the tests, from the second run of an extraction on).  The shim looks up the wrapper's exported
  ``finalizePythonInterpreter`` with ``dlsym`` and calls it from an ``atexit`` handler registered
  after the first fmi2Instantiate, i.e. before the static destructor: the state is released once,
  the later calls find it released.  The shim is linked ``-z nodelete`` (pythonfmu's wrapper is
  never unloaded either: its ``STB_GNU_UNIQUE`` symbols make it so), so that handler runs at exit
  and not when a host unloads the FMU's binary — unloading would otherwise end the embedded
  interpreter of a non-Python host, which numpy cannot survive being started again.

The shim links no libpython and imports nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import Mapping

#: value reference of the status channel between the shim and the Python slave (outside every
#: modelDescription: our value references are 0, 1, 2, ...; refused when a host uses it); the next
#: one, STATUS_VR + 1, is where the shim asks the slave for the FMI state of a restored FMU state
STATUS_VR = 0x7FFFFFF0

#: suffix of pythonfmu's wrapper inside the FMU: binaries/linux64/<id><INNER_SUFFIX>
INNER_SUFFIX = "_pythonfmu.so"

#: the C sources shared with the native runtime: fmi2_guard.h, and the shim itself
C_DIR = Path(__file__).resolve().parent / "c"

_CAUSALITY = {"parameter": "p", "calculatedParameter": "c", "input": "i", "output": "o", "local": "l",
              "independent": "n"}
_VARIABILITY = {"constant": "c", "fixed": "f", "tunable": "t", "discrete": "d", "continuous": "C"}
_INITIAL = {"exact": "e", "approx": "a", "calculated": "c"}


def sg_var_table(variables: list[Mapping]) -> str:
    """The C initialiser of the ``sg_var`` table (fmi2_guard.h) of a specification's variables, one
    row per value reference 0..n-1, generated from the declaration (nothing kept by hand)."""
    rows = []
    for i, v in enumerate(sorted(variables, key=lambda v: v["vr"])):
        if v["vr"] != i:
            raise ValueError(f"value references must be 0..n-1; {v['name']!r} has {v['vr']}")
        initial = _INITIAL.get(v.get("initial") or "", "-")
        if v["causality"] == "input" and initial == "-":
            initial = "-"   # inputs carry a start value but no initial attribute (FMI 2.0 sec. 2.2.7)
        rows.append("  {%du, '%s', '%s', '%s', '%s', %s}" % (
            v["vr"], v["type"][0], _CAUSALITY[v["causality"]], _VARIABILITY[v["variability"]], initial,
            json.dumps(v["name"])))
    return ",\n".join(rows) if rows else "  {0u, 'R', 'l', 'c', '-', \"(none)\"}"


def build_python() -> tuple[str, str]:
    """(shared libpython, python3) of the Python running the build: what the shim loads in a host that
    is not a Python program (``""`` for the library when this Python has no shared libpython)."""
    import sys
    import sysconfig

    so = sysconfig.get_config_var("INSTSONAME") or ""
    lib = os.path.join(sysconfig.get_config_var("LIBDIR") or "", so) if so else ""
    if not (sysconfig.get_config_var("Py_ENABLE_SHARED") and lib and os.path.exists(lib)):
        lib = ""
    exe = sys.executable
    # pythonfmu's interpreter takes its prefix from "python3" on PATH: the directory must hold one
    d = os.path.dirname(exe)
    if not os.path.exists(os.path.join(d, "python3")):
        exe = ""
    else:
        exe = os.path.join(d, "python3")
    return lib, exe


def c_source(libpython: str | None = None, python: str | None = None) -> str:
    """The C source of the shim: a generated configuration block, then ``fmu_build/c/pythonfmu_shim.c``
    (compiled with ``-I fmu_build/c`` for ``fmi2_guard.h``).  Nothing of one FMU is in it (its identity and
    its variables are :func:`identity_source`'s), so it is the same text for every FMU a Python builds and the
    object cache (fmu_build/objcache.py) compiles it once.

    Args:
        libpython, python: the shared libpython and python3 a host without Python gets (default:
            those of the Python running the build, :func:`build_python`).

    Returns:
        The C source text.
    """
    if libpython is None or python is None:
        lib0, exe0 = build_python()
        libpython = lib0 if libpython is None else libpython
        python = exe0 if python is None else python
    config = "\n".join([
        "/* FMI 2.0 status shim of a shimmy-fmu pythonfmu FMU; generated by shimmy-fmu (fmu_build/shim.py), do not "
        "edit. */",
        "#define _GNU_SOURCE",
        "#include <stddef.h>",
        '#include "fmi2_guard.h"',
        # what is one FMU's own is compiled on its own (identity_source), so that this is the same text in every
        # build (the object cache, fmu_build/objcache.py)
        "extern const char shim_model_identifier[];",
        "extern const char shim_inner_name[];",
        "extern const char shim_build_tag[];",
        "extern const char shim_guid[];",
        "extern const int shim_n_vars;",
        "extern const sg_var shim_vars[];",
        "#define MODEL_IDENTIFIER shim_model_identifier",
        "#define INNER_NAME shim_inner_name",
        "#define BUILD_TAG shim_build_tag",
        "#define FMU_GUID shim_guid",
        "#define N_VARS shim_n_vars",
        "#define VARS shim_vars",
        f"#define STATUS_VR {STATUS_VR}u",
        f"#define LIBPYTHON {json.dumps(libpython)}",
        f"#define PYTHON_EXE {json.dumps(python)}",
        ""])
    return config + '#line 1 "pythonfmu_shim.c"\n' + (C_DIR / "pythonfmu_shim.c").read_text(encoding="utf-8")


def identity_source(model_identifier: str, variables: list[Mapping], guid: str, inner: str | None = None) -> str:
    """The C of what one FMU's shim has of its own, compiled beside :func:`c_source`'s text: the model
    identifier, the file name of pythonfmu's wrapper next to the shim, the GUID (``{...}``), the build tag of
    serialized states (its 32 hex digits) and the ``sg_var`` table of the variables.

    Args:
        model_identifier: the FMU's model identifier (the shim becomes ``<id>.so``).
        variables: the specification's variables (name, vr, type, causality, variability, initial);
            value references must be 0..n-1.
        guid: the FMU's GUID.
        inner: file name of pythonfmu's wrapper next to the shim (default ``<id>_pythonfmu.so``).
    """
    inner = inner or model_identifier + INNER_SUFFIX
    tag = "".join(ch for ch in guid.lower() if ch in "0123456789abcdef")
    return ("/* what this FMU's FMI status shim has of its own; generated by shimmy-fmu (fmu_build/shim.py) */\n"
            "#include <stddef.h>\n"
            '#include "fmi2_guard.h"\n'
            f"const char shim_model_identifier[] = {json.dumps(model_identifier)};\n"
            f"const char shim_inner_name[] = {json.dumps(inner)};\n"
            f"const char shim_build_tag[] = {json.dumps(tag)};\n"
            f"const char shim_guid[] = {json.dumps(guid if guid.startswith('{') else '{' + guid + '}')};\n"
            f"const int shim_n_vars = {len(variables)};\n"
            f"const sg_var shim_vars[{max(1, len(variables))}] = {{\n{sg_var_table(variables)}\n}};\n")


#: how the shim is compiled; -z nodelete: never unloaded (see the module docstring: the exit handler must
#: run at exit only)
SHIM_FLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,nodelete", "-pthread")


def compile_shim(source: str, out: Path, cc: str, identity: str) -> None:
    """Compile the shim (``source``, :func:`c_source`) and what one FMU has of its own (``identity``,
    :func:`identity_source`) into the shared library ``out``, each through the object cache.

    Raises:
        RuntimeError: the compiler failed (its stderr in the message).
    """
    from .objcache import CompileFailed, build_shared_library

    src = out.with_suffix(".c")
    src.write_text(source, encoding="utf-8")
    ident = out.with_name(out.stem + "_identity.c")
    ident.write_text(identity, encoding="utf-8")
    try:
        build_shared_library(cc, out, [src, ident], SHIM_FLAGS, include_dirs=[C_DIR], libs=("-ldl", "-lm"))
    except CompileFailed as e:
        raise RuntimeError(f"compiling the FMI status shim failed ({' '.join(e.cmd)}):\n{e.stderr[-4000:]}") from None


def install_shim(fmu: Path, spec: Mapping, cc: str, workdir: Path, platform_dir: str = "linux64") -> None:
    """Put the shim into a built FMU: ``binaries/<platform>/<id>.so`` becomes ``<id>_pythonfmu.so``
    and the compiled shim takes its name (the zip is rewritten in place).

    Args:
        fmu: the FMU file written by pythonfmu.
        spec: its specification (model_identifier, guid, variables).
        cc: the C compiler command.
        workdir: a scratch directory for the source and library.
        platform_dir: the FMI platform folder (only linux64 is supported).

    Raises:
        RuntimeError: compilation failed, or the FMU has no pythonfmu binary for the platform.
    """
    model_identifier = spec["model_identifier"]
    Path(workdir).mkdir(parents=True, exist_ok=True)
    lib = Path(workdir) / f"{model_identifier}.so"
    compile_shim(c_source(), lib, cc, identity_source(model_identifier, spec["variables"], spec["guid"]))
    wrapper = f"binaries/{platform_dir}/{model_identifier}.so"
    inner = f"binaries/{platform_dir}/{model_identifier}{INNER_SUFFIX}"
    tmp = fmu.with_suffix(".shim.tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        if wrapper not in zin.namelist():
            raise RuntimeError(f"{fmu} has no {wrapper} (pythonfmu's wrapper) to put the status shim in front of")
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == wrapper:
                info = zipfile.ZipInfo(inner, item.date_time)
                info.external_attr, info.compress_type = item.external_attr, zipfile.ZIP_DEFLATED
                zout.writestr(info, data)
                info = zipfile.ZipInfo(wrapper, item.date_time)
                info.external_attr, info.compress_type = item.external_attr, zipfile.ZIP_DEFLATED
                zout.writestr(info, lib.read_bytes())
            else:
                zout.writestr(item, data)
    shutil.move(str(tmp), str(fmu))
