"""The FMI 2.0 status shim: a small C library in front of pythonfmu's wrapper, so FMUs return fmi2Error.

pythonfmu 0.7.0's prebuilt wrapper (``binaries/linux64/<id>.so`` of a pythonfmu FMU) maps a Python
``do_step`` returning False to ``fmi2Discard`` (and reports Terminated), an escaping Python
exception to ``fmi2Fatal`` (after which its ``fmi2FreeInstance`` crashes the host), and has no way
to return ``fmi2Error`` (``pythonfmu-export/src/pythonfmu/fmi_functions.cpp``).  FMI 2.0 wants
fmi2Error for a bad parameter or input.  So :func:`install_shim`, at build time, generates and
compiles the C below and puts it into the FMU as ``binaries/linux64/<id>.so``; pythonfmu's wrapper
moves beside it as ``<id>_pythonfmu.so``.  The shim ``dlopen``s the wrapper by full path (the
directory of the shim itself, found with ``dladdr``; ``RTLD_NOW | RTLD_LOCAL``) at the first
``fmi2Instantiate`` and forwards all 34 functions of FMI 2.0 for co-simulation.  It adds only:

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
import shutil
import subprocess
import zipfile
from pathlib import Path
from typing import Mapping

#: value reference of the status channel between the shim and the Python slave (outside every
#: modelDescription: our value references are 0, 1, 2, ...; refused when a host uses it)
STATUS_VR = 0x7FFFFFF0

#: suffix of pythonfmu's wrapper inside the FMU: binaries/linux64/<id><INNER_SUFFIX>
INNER_SUFFIX = "_pythonfmu.so"

_FUNCTIONS = [
    # name, return type, parameters after the component, the arguments passed on
    ("SetDebugLogging", "fmi2Status", "fmi2Boolean a, size_t b, const fmi2String c[]", "a, b, c"),
    ("SetupExperiment", "fmi2Status", "fmi2Boolean a, fmi2Real b, fmi2Real c, fmi2Boolean d, fmi2Real e",
     "a, b, c, d, e"),
    ("EnterInitializationMode", "fmi2Status", "", ""),
    ("Terminate", "fmi2Status", "", ""),
    ("GetFMUstate", "fmi2Status", "fmi2FMUstate* a", "a"),
    ("SetFMUstate", "fmi2Status", "fmi2FMUstate a", "a"),
    ("FreeFMUstate", "fmi2Status", "fmi2FMUstate* a", "a"),
    ("SerializedFMUstateSize", "fmi2Status", "fmi2FMUstate a, size_t* b", "a, b"),
    ("SerializeFMUstate", "fmi2Status", "fmi2FMUstate a, fmi2Byte b[], size_t c", "a, b, c"),
    ("DeSerializeFMUstate", "fmi2Status", "const fmi2Byte a[], size_t b, fmi2FMUstate* c", "a, b, c"),
    ("GetDirectionalDerivative", "fmi2Status", "const fmi2ValueReference a[], size_t b, "
     "const fmi2ValueReference c[], size_t d, const fmi2Real e[], fmi2Real f[]", "a, b, c, d, e, f"),
    ("SetRealInputDerivatives", "fmi2Status", "const fmi2ValueReference a[], size_t b, const fmi2Integer c[], "
     "const fmi2Real d[]", "a, b, c, d"),
    ("GetRealOutputDerivatives", "fmi2Status", "const fmi2ValueReference a[], size_t b, const fmi2Integer c[], "
     "fmi2Real d[]", "a, b, c, d"),
    ("CancelStep", "fmi2Status", "", ""),
    ("GetStatus", "fmi2Status", "const fmi2StatusKind a, fmi2Status* b", "a, b"),
    ("GetRealStatus", "fmi2Status", "const fmi2StatusKind a, fmi2Real* b", "a, b"),
    ("GetIntegerStatus", "fmi2Status", "const fmi2StatusKind a, fmi2Integer* b", "a, b"),
    ("GetBooleanStatus", "fmi2Status", "const fmi2StatusKind a, fmi2Boolean* b", "a, b"),
    ("GetStringStatus", "fmi2Status", "const fmi2StatusKind a, fmi2String* b", "a, b"),
]
# forwarded by hand in the template (their pointer types are declared there); fmi2GetString and
# fmi2SetString are answered by the shim itself, fmi2GetTypesPlatform and fmi2GetVersion too
_SPECIAL = ["Instantiate", "FreeInstance", "ExitInitializationMode", "SetReal", "DoStep", "Reset"]
# checked in the shim (every value reference must exist), then forwarded: name, value type, the value
# a refused get leaves in the host's array
_CHECKED = [("GetReal", "fmi2Real", "NAN"), ("GetInteger", "fmi2Integer", "0"), ("GetBoolean", "fmi2Boolean", "0"),
            ("SetInteger", "fmi2Integer", None), ("SetBoolean", "fmi2Boolean", None)]

_HEAD = r"""/* FMI 2.0 status shim of FMU {mid}; generated by shimmy-fmu (fmu_build/shim.py), do not edit.
   Forwards every fmi2 function to pythonfmu's wrapper {inner} (same directory) and returns
   fmi2Error where the FMU means an error (see shim.py). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum {{ fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending }} fmi2Status;
typedef enum {{ fmi2ModelExchange, fmi2CoSimulation }} fmi2Type;
typedef enum {{ fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated }} fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {{
  fmi2CallbackLogger logger;
  void* (*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void*);
  void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
  fmi2ComponentEnvironment componentEnvironment;
}} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define STATUS_VR {status_vr}u
#define INNER_NAME "{inner}"
#define N_NAMES {n_names}
static const char* const NAMES[N_NAMES + 1] = {{{names}}};

typedef struct {{
  fmi2Component inner;
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  char* name;
  int fatal;  /* the wrapper returned fmi2Fatal: only fmi2FreeInstance (not forwarded) is left */
  int defer;  /* fmi2Instantiate was called by libcosim: errors before the first fmi2DoStep are reported there
                 (see shim.py) */
  int started;     /* fmi2DoStep was called */
  int init_error;  /* (defer) an error before the first fmi2DoStep is still to be reported */
}} Shim;

typedef struct {{
  fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                               fmi2Boolean, fmi2Boolean);
  void (*FreeInstance)(fmi2Component);
  fmi2Status (*ExitInitializationMode)(fmi2Component);
  fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
  fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
  fmi2Status (*Reset)(fmi2Component);
  fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*);
  fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Integer*);
  fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Boolean*);
  fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*);
  fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Boolean*);
{members}
}} Inner;

static pthread_mutex_t lock_ = PTHREAD_MUTEX_INITIALIZER;
static void* handle_ = NULL;
static Inner F;
static void (*inner_finalize_)(void) = NULL;  /* pythonfmu's finalizePythonInterpreter (see shim.py) */
static int exit_hook_ = 0;

static void release_python_state_at_exit(void) {{
  if (inner_finalize_) inner_finalize_();
}}

/* The host's logger takes a printf format: pass the message as a format with every '%' doubled. */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String name, fmi2Status st,
                 const char* cat, const char* msg) {{
  char esc[4096];
  size_t j = 0;
  if (!logger) return;
  for (size_t i = 0; msg[i] && j + 2 < sizeof esc; i++) {{
    if (msg[i] == '%') esc[j++] = '%';
    esc[j++] = msg[i];
  }}
  esc[j] = 0;
  logger(env, name ? name : "", st, cat, esc);
}}

static void shim_log(Shim* s, fmi2Status st, const char* cat, const char* fmt, ...) {{
  char buf[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  emit(s->logger, s->env, s->name, st, cat, buf);
}}

static const char* var_name(fmi2ValueReference vr) {{
  return vr < N_NAMES ? NAMES[vr] : "(no such variable)";
}}

static int load_inner(char* err, size_t n) {{
  int ok = 1;
  pthread_mutex_lock(&lock_);
  if (!handle_) {{
    Dl_info info;
    char path[4096];
    void* h;
    const char* slash;
    if (!dladdr((void*)&load_inner, &info) || !info.dli_fname) {{
      snprintf(err, n, "cannot find the directory of the FMU's binary (dladdr failed)");
      ok = 0;
      goto done;
    }}
    slash = strrchr(info.dli_fname, '/');
    if (slash) snprintf(path, sizeof path, "%.*s/%s", (int)(slash - info.dli_fname), info.dli_fname, INNER_NAME);
    else snprintf(path, sizeof path, "./%s", INNER_NAME);
    h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) {{
      const char* e = dlerror();
      snprintf(err, n, "cannot load pythonfmu's wrapper %s: %s%s", path, e ? e : "?",
               (e && strstr(e, "undefined symbol: _Py")) ?
               " -- this is a pythonfmu FMU: a host that is not a Python program must preload the shared "
               "libpython of the Python that should run it (LD_PRELOAD), see the FMU's documentation" : "");
      ok = 0;
      goto done;
    }}
#define LOAD(NAME) do {{ *(void**)(&F.NAME) = dlsym(h, "fmi2" #NAME); \
    if (!F.NAME) {{ snprintf(err, n, "pythonfmu's wrapper %s lacks fmi2" #NAME, path); dlclose(h); ok = 0; goto done; }} }} while (0)
{loads}
#undef LOAD
    *(void**)(&inner_finalize_) = dlsym(h, "finalizePythonInterpreter");  /* exported (NULL: another pythonfmu) */
    handle_ = h;
  }}
done:
  pthread_mutex_unlock(&lock_);
  return ok;
}}

/* Whether the code at `caller` (the return address of fmi2Instantiate) is libcosim's: a shared object
   named libcosim* (libcosimpy ships libcosimc.so, with the FMI Library that makes the call linked in
   statically). */
static int called_by_libcosim(const void* caller) {{
  Dl_info info;
  const char* b;
  if (!caller || !dladdr(caller, &info) || !info.dli_fname) return 0;
  b = strrchr(info.dli_fname, '/');
  b = b ? b + 1 : info.dli_fname;
  return strncmp(b, "libcosim", 8) == 0;
}}

/* An error before the first fmi2DoStep: libcosim aborts the process on it, so tell it later. */
static fmi2Status defer_init_error(Shim* s, fmi2Status st, const char* where) {{
  if (st != fmi2Error || !s->defer || s->started) return st;
  s->init_error = 1;
  shim_log(s, fmi2Warning, "logStatusWarning", "%s: the error above is answered with fmi2Warning and every "
           "fmi2DoStep with fmi2Error, because this host (libcosim) aborts the process on an error during "
           "initialisation", where);
  return fmi2Warning;
}}

/* 1 (logged) if a value reference of the call is not a variable of this FMU: valid are 0..N_NAMES-1;
   STATUS_VR, the shim's channel to the slave, is refused too (the shim asks through F.GetInteger). */
static int bad_vr(Shim* s, const char* what, const fmi2ValueReference vr[], size_t nvr, const char* effect) {{
  for (size_t i = 0; i < nvr; i++) {{
    if (vr[i] >= N_NAMES) {{
      shim_log(s, fmi2Error, "logStatusError", "%s: value reference %u does not exist (this FMU's value references "
               "are 0..%d, see its modelDescription); %s", what, vr[i], N_NAMES - 1, effect);
      return 1;
    }}
  }}
  return 0;
}}

static fmi2Status track(Shim* s, fmi2Status st) {{
  if (st == fmi2Fatal) s->fatal = 1;
  return st;
}}

/* The status the Python slave meant for its last refusal (0 ok, 2 discard, 3 error). */
static fmi2Status asked(Shim* s, fmi2Status st) {{
  fmi2ValueReference vr = STATUS_VR;
  fmi2Integer v = 0;
  fmi2Status q = F.GetInteger(s->inner, &vr, 1, &v);
  if (q == fmi2Fatal) return track(s, q);
  if (q > fmi2Warning) return st;
  if (v == 3) return fmi2Error;
  if (v == 2 && st < fmi2Discard) return fmi2Discard;
  return st;
}}

#define SHIM(c, what) Shim* s = (Shim*)(c); \
  if (!s) return fmi2Error; \
  if (s->fatal) {{ shim_log(s, fmi2Fatal, "logStatusFatal", what ": the instance had a fatal error; only " \
                            "fmi2FreeInstance is allowed"); return fmi2Fatal; }}

EXPORT const char* fmi2GetTypesPlatform(void) {{ return "default"; }}
EXPORT const char* fmi2GetVersion(void) {{ return "2.0"; }}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean loggingOn) {{
  /* decided per instance from the caller, not per process: a process may hold libcosim and another host */
  const void* caller = __builtin_extract_return_addr(__builtin_return_address(0));
  char err[4096];
  Shim* s;
  if (!load_inner(err, sizeof err)) {{
    if (cb) emit(cb->logger, cb->componentEnvironment, name, fmi2Error, "logStatusError", err);
    return NULL;
  }}
  s = (Shim*)calloc(1, sizeof *s);
  if (!s) return NULL;
  s->logger = cb ? cb->logger : NULL;
  s->env = cb ? cb->componentEnvironment : NULL;
  s->name = strdup(name ? name : "");
  s->defer = called_by_libcosim(caller);
  s->inner = F.Instantiate(name, type, guid, resources, cb, visible, loggingOn);
  if (!s->inner) {{
    free(s->name);
    free(s);
    return NULL;
  }}
  /* after the first instantiation (numpy is imported by then): runs before the wrapper's and
     numpy's static destructors at exit */
  pthread_mutex_lock(&lock_);
  if (!exit_hook_ && inner_finalize_) {{
    exit_hook_ = 1;
    atexit(release_python_state_at_exit);
  }}
  pthread_mutex_unlock(&lock_);
  return s;
}}

EXPORT void fmi2FreeInstance(fmi2Component c) {{
  Shim* s = (Shim*)c;
  if (!s) return;
  if (!s->fatal) F.FreeInstance(s->inner);
  else shim_log(s, fmi2Warning, "logStatusWarning", "fmi2FreeInstance: the Python instance is left allocated "
                "after its fatal error (pythonfmu's cleanup would crash the host)");
  free(s->name);
  free(s);
}}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  SHIM(c, "fmi2ExitInitializationMode")
  fmi2Status st = track(s, F.ExitInitializationMode(s->inner));
  if (st == fmi2Fatal) return st;
  return defer_init_error(s, asked(s, st), "fmi2ExitInitializationMode");
}}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {{
  SHIM(c, "fmi2SetReal")
  if (bad_vr(s, "fmi2SetReal", vr, nvr, "no value of this call was taken"))
    return defer_init_error(s, fmi2Error, "fmi2SetReal");
  for (size_t i = 0; i < nvr; i++) {{
    if (!isfinite(value[i])) {{
      shim_log(s, fmi2Error, "logStatusError", "fmi2SetReal: variable '%s' (value reference %u) = %.17g must be a "
               "finite number; no value of this call was taken", var_name(vr[i]), vr[i], value[i]);
      return defer_init_error(s, fmi2Error, "fmi2SetReal");
    }}
  }}
  return track(s, F.SetReal(s->inner, vr, nvr, value));
}}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {{
  SHIM(c, "fmi2DoStep")
  s->started = 1;
  if (s->init_error) {{
    shim_log(s, fmi2Error, "logStatusError", "fmi2DoStep at t=%.17g refused: the initialisation failed (see the "
             "messages logged then)", t);
    return fmi2Error;
  }}
  fmi2Status st = track(s, F.DoStep(s->inner, t, h, noSetPrior));
  return st == fmi2Discard ? asked(s, st) : st;
}}

/* a reset instance starts afresh (pythonfmu creates a new Python instance) */
EXPORT fmi2Status fmi2Reset(fmi2Component c) {{
  SHIM(c, "fmi2Reset")
  fmi2Status st = track(s, F.Reset(s->inner));
  if (st <= fmi2Warning) s->started = s->init_error = 0;
  return st;
}}

/* no String variables: pythonfmu's base class would raise (fmi2Fatal) on any value reference */
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {{
  SHIM(c, "fmi2GetString")
  (void)value;
  if (nvr == 0) return fmi2OK;
  shim_log(s, fmi2Error, "logStatusError", "fmi2GetString: value reference %u is not a String variable (this FMU "
           "has none)", vr[0]);
  return fmi2Error;
}}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {{
  SHIM(c, "fmi2SetString")
  (void)value;
  if (nvr == 0) return fmi2OK;
  shim_log(s, fmi2Error, "logStatusError", "fmi2SetString: value reference %u is not a String variable (this FMU "
           "has none)", vr[0]);
  return fmi2Error;
}}
"""

_CHECKED_FORWARD = r"""
EXPORT fmi2Status fmi2{name}(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, {const}{typ} value[]) {{
  SHIM(c, "fmi2{name}")
  if (bad_vr(s, "fmi2{name}", vr, nvr, "{effect}")) {{
{fill}    return defer_init_error(s, fmi2Error, "fmi2{name}");
  }}
  return track(s, F.{name}(s->inner, vr, nvr, value));
}}
"""

_FORWARD = r"""
EXPORT {ret} fmi2{name}(fmi2Component comp{comma}{params}) {{
  SHIM(comp, "fmi2{name}")
  {body}
}}
"""


def c_source(model_identifier: str, names: Mapping[int, str], inner: str | None = None) -> str:
    """The C source of the shim of one FMU.

    Args:
        model_identifier: the FMU's model identifier (the shim becomes ``<id>.so``).
        names: value reference -> variable name (for the messages); references must be 0..n-1.
        inner: file name of pythonfmu's wrapper next to the shim (default ``<id>_pythonfmu.so``).

    Returns:
        The C source text.
    """
    inner = inner or model_identifier + INNER_SUFFIX
    n = max(names) + 1 if names else 0
    table = [names.get(i, "(no such variable)") for i in range(n)] + [""]
    members = []
    loads = []
    for name, ret, params, args in _FUNCTIONS:
        p = "fmi2Component" + (", " + ", ".join(_types(params)) if params else "")
        members.append(f"  {ret} (*{name})({p});")
    for name in _SPECIAL + [f[0] for f in _CHECKED] + [f[0] for f in _FUNCTIONS]:
        loads.append(f"    LOAD({name});")
    text = _HEAD.format(mid=model_identifier, inner=inner, status_vr=STATUS_VR, n_names=n,
                        names=", ".join(json.dumps(t) for t in table), members="\n".join(members),
                        loads="\n".join(loads))
    for name, typ, fill in _CHECKED:
        text += _CHECKED_FORWARD.format(
            name=name, typ=typ, const="" if fill else "const ",
            effect="no value of this call was read" if fill else "no value of this call was taken",
            fill=f"    for (size_t i = 0; i < nvr; i++) value[i] = {fill};\n" if fill else "")
    for name, ret, params, args in _FUNCTIONS:
        body = f"return track(s, F.{name}(s->inner{', ' + args if args else ''}));"
        text += _FORWARD.format(ret=ret, name=name, comma=", " if params else "", params=params, body=body)
    return text


def _types(params: str) -> list[str]:
    """'const fmi2ValueReference a[], size_t b' -> ['const fmi2ValueReference*', 'size_t']."""
    out = []
    for p in params.split(","):
        p = p.strip()
        typ, _, var = p.rpartition(" ")
        out.append(typ + ("*" if var.endswith("[]") else ""))
    return out


def compile_shim(source: str, out: Path, cc: str) -> None:
    """Compile the shim into the shared library ``out``.

    Raises:
        RuntimeError: the compiler failed (its stderr in the message).
    """
    src = out.with_suffix(".c")
    src.write_text(source, encoding="utf-8")
    # -z nodelete: never unloaded (see the module docstring: the exit handler must run at exit only)
    cmd = [cc, "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,nodelete", "-pthread",
           "-o", str(out), str(src), "-ldl", "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling the FMI status shim failed ({' '.join(cmd)}):\n{r.stderr[-4000:]}")


def install_shim(fmu: Path, model_identifier: str, names: Mapping[int, str], cc: str, workdir: Path,
                 platform_dir: str = "linux64") -> None:
    """Put the shim into a built FMU: ``binaries/<platform>/<id>.so`` becomes ``<id>_pythonfmu.so``
    and the compiled shim takes its name (the zip is rewritten in place).

    Args:
        fmu: the FMU file written by pythonfmu.
        model_identifier: its model identifier.
        names: value reference -> variable name.
        cc: the C compiler command.
        workdir: a scratch directory for the source and library.
        platform_dir: the FMI platform folder (only linux64 is supported).

    Raises:
        RuntimeError: compilation failed, or the FMU has no pythonfmu binary for the platform.
    """
    Path(workdir).mkdir(parents=True, exist_ok=True)
    lib = Path(workdir) / f"{model_identifier}.so"
    compile_shim(c_source(model_identifier, names), lib, cc)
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
