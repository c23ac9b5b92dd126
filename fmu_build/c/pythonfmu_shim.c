/* FMI 2.0 status shim of a shimmy-fmu pythonfmu FMU (see fmu_build/shim.py for the why of every part).

   Compiled at build time after a generated configuration block (fmu_build/shim.py, c_source) that
   defines STATUS_VR, LIBPYTHON and PYTHON_EXE, and MODEL_IDENTIFIER, INNER_NAME, BUILD_TAG, FMU_GUID,
   N_VARS, VARS (the sg_var table of the declaration) as the constants of the FMU's own small file
   (identity_source), so that this text is the same in every build.  Forwards every fmi2 function to pythonfmu's wrapper
   INNER_NAME (same directory) and adds: the FMI 2.0 state machine (fmi2_guard.h), per-variable set
   rules, value-reference checks, finite-value checks, the status channel to the Python slave,
   FMU-state boxes and the serialized-state header check (STATE_FORMAT.md), and the loading of the
   build's libpython for hosts that are not Python programs. */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2_guard.h"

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
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
  fmi2CallbackLogger logger;
  void* (*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void*);
  void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
  fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define PHASE_VR (STATUS_VR + 1u)

/* status codes of the slave's channel (fmu_slave.py) */
#define CH_ERROR 3        /* fmi2Error, state unchanged */
#define CH_ERROR_STATE 5  /* fmi2Error, the instance is in the FMI Error state */

typedef struct {
  fmi2Component inner;
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  char* name;
  sg_state st;     /* the FMI 2.0 state of this instance */
  int fatal;       /* the wrapper returned fmi2Fatal: only fmi2FreeInstance (not forwarded) is left */
  int defer;       /* fmi2Instantiate was called by libcosim: errors before the first fmi2DoStep are reported there */
  int started;     /* fmi2DoStep was called */
  const char* why; /* why the instance is in state Error */
} Shim;

/* an FMU state handed to the host: the wrapper's state inside a box the shim knows (foreign pointers,
   e.g. another FMU's states, are refused without being touched) */
typedef struct Box {
  struct Box* next;
  fmi2FMUstate inner;
} Box;

typedef struct {
  fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                               fmi2Boolean, fmi2Boolean);
  void (*FreeInstance)(fmi2Component);
  fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
  fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
  fmi2Status (*EnterInitializationMode)(fmi2Component);
  fmi2Status (*ExitInitializationMode)(fmi2Component);
  fmi2Status (*Terminate)(fmi2Component);
  fmi2Status (*Reset)(fmi2Component);
  fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*);
  fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Integer*);
  fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Boolean*);
  fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Real*);
  fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*);
  fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Boolean*);
  fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate*);
  fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
  fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate*);
  fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t*);
  fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte*, size_t);
  fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte*, size_t, fmi2FMUstate*);
  fmi2Status (*GetDirectionalDerivative)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2ValueReference*,
                                         size_t, const fmi2Real*, fmi2Real*);
  fmi2Status (*SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*,
                                        const fmi2Real*);
  fmi2Status (*GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*,
                                         fmi2Real*);
  fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
  fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status*);
  fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real*);
  fmi2Status (*GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer*);
  fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean*);
  fmi2Status (*GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String*);
} Inner;

static pthread_mutex_t lock_ = PTHREAD_MUTEX_INITIALIZER;
static void* handle_ = NULL;
static Inner F;
static void (*inner_finalize_)(void) = NULL;  /* pythonfmu's finalizePythonInterpreter (see shim.py) */
static int exit_hook_ = 0;
static Box* boxes_ = NULL;                     /* live FMU states handed out by this FMU (all instances) */

static void release_python_state_at_exit(void) {
  if (inner_finalize_) inner_finalize_();
}

/* The host's logger takes a printf format: pass the message as a format with every '%' doubled. */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String name, fmi2Status st,
                 const char* cat, const char* msg) {
  char esc[4096];
  size_t j = 0;
  if (!logger) return;
  for (size_t i = 0; msg[i] && j + 2 < sizeof esc; i++) {
    if (msg[i] == '%') esc[j++] = '%';
    esc[j++] = msg[i];
  }
  esc[j] = 0;
  logger(env, name ? name : "", st, cat, esc);
}

static void shim_log(Shim* s, fmi2Status st, const char* cat, const char* fmt, ...) {
  char buf[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  emit(s->logger, s->env, s->name, st, cat, buf);
}

static const char* var_name(fmi2ValueReference vr) {
  return vr < N_VARS ? VARS[vr].name : "(no such variable)";
}

/* ---- the build's Python, for hosts that are not Python programs -------------------------------- */
/* Loaded only when no libpython is in the process yet (a Python host has its own): the shared
   libpython recorded at build (LIBPYTHON), or $SHIMMY_FMU_LIBPYTHON; RTLD_GLOBAL, so that
   pythonfmu's wrapper binds to it.  pythonfmu's wrapper initialises the interpreter itself and takes
   its prefix from the python3 first on PATH; the shim puts the directory of the build's Python
   (PYTHON_EXE, or $SHIMMY_FMU_PYTHON) first on PATH of this process before that, when the host's
   PATH would find another python3 first. */
static char* host_path_ = NULL;   /* the host's PATH while the build's Python is first on it */
static int path_changed_ = 0;

/* after pythonfmu started its interpreter (the first fmi2Instantiate): give the host its PATH back */
static void restore_host_path(void) {
  if (!path_changed_) return;
  path_changed_ = 0;
  if (host_path_) {
    setenv("PATH", host_path_, 1);
    free(host_path_);
    host_path_ = NULL;
  } else {
    unsetenv("PATH");
  }
}

static int python_in_process(void) {
  return dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL;
}

static int load_python(char* err, size_t n, int* loaded) {
  const char* lib = getenv("SHIMMY_FMU_LIBPYTHON");
  const char* exe = getenv("SHIMMY_FMU_PYTHON");
  const char* from = "recorded at build";
  void* h;
  *loaded = 0;
  if (python_in_process()) return 1;
  if (lib && *lib) from = "from $SHIMMY_FMU_LIBPYTHON";
  else lib = LIBPYTHON;
  if (!exe || !*exe) exe = PYTHON_EXE;
  if (!*lib) {
    snprintf(err, n, "this host has no Python in its process and the FMU's build recorded no shared libpython "
             "(the building Python has none): set SHIMMY_FMU_LIBPYTHON to the shared libpython3.so of a Python "
             "environment holding numpy (or LD_PRELOAD it, with that environment's bin first on PATH)");
    return 0;
  }
  h = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
  if (!h) {
    const char* e = dlerror();
    snprintf(err, n, "this host has no Python in its process, and the shared libpython %s (%s) cannot be loaded: "
             "%s -- this is a pythonfmu FMU: install that Python (the environment that built the FMU, with numpy) "
             "or set SHIMMY_FMU_LIBPYTHON to the shared libpython of another Python environment holding numpy "
             "and SHIMMY_FMU_PYTHON to its python3 (see the FMU's documentation)", lib, from, e ? e : "?");
    return 0;
  }
  *loaded = 1;
  if (exe && *exe) {
    /* pythonfmu takes its prefix from the python3 on PATH: make it this one */
    const char* path = getenv("PATH");
    const char* slash = strrchr(exe, '/');
    if (access(exe, X_OK) != 0) {
      snprintf(err, n, "the Python %s (%s) of this FMU's libpython %s does not exist: install it or set "
               "SHIMMY_FMU_PYTHON to the python3 of the environment of SHIMMY_FMU_LIBPYTHON", exe,
               getenv("SHIMMY_FMU_PYTHON") && *getenv("SHIMMY_FMU_PYTHON") ? "from $SHIMMY_FMU_PYTHON" :
               "recorded at build", lib);
      return 0;
    }
    if (slash) {
      size_t d = (size_t)(slash - exe);
      size_t m = d + 2 + (path ? strlen(path) : 0);
      char* np = (char*)malloc(m);
      if (np) {
        snprintf(np, m, "%.*s%s%s", (int)d, exe, path && *path ? ":" : "", path ? path : "");
        host_path_ = path ? strdup(path) : NULL;
        path_changed_ = 1;
        setenv("PATH", np, 1);
        free(np);
      }
    }
  }
  return 1;
}

static int load_inner(char* err, size_t n) {
  int ok = 1, loaded_python = 0;
  pthread_mutex_lock(&lock_);
  if (!handle_) {
    Dl_info info;
    char path[4096];
    void* h;
    const char* slash;
    if (!dladdr((void*)&load_inner, &info) || !info.dli_fname) {
      snprintf(err, n, "cannot find the directory of the FMU's binary (dladdr failed)");
      ok = 0;
      goto done;
    }
    if (!load_python(err, n, &loaded_python)) {
      ok = 0;
      goto done;
    }
    slash = strrchr(info.dli_fname, '/');
    if (slash) snprintf(path, sizeof path, "%.*s/%s", (int)(slash - info.dli_fname), info.dli_fname, INNER_NAME);
    else snprintf(path, sizeof path, "./%s", INNER_NAME);
    h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = dlerror();
      snprintf(err, n, "cannot load pythonfmu's wrapper %s: %s%s", path, e ? e : "?",
               (e && strstr(e, "undefined symbol: _Py")) ?
               " -- this is a pythonfmu FMU: a host that is not a Python program must preload the shared "
               "libpython of the Python that should run it (LD_PRELOAD), or set SHIMMY_FMU_LIBPYTHON, see the "
               "FMU's documentation" : "");
      ok = 0;
      goto done;
    }
#define LOAD(NAME) do { *(void**)(&F.NAME) = dlsym(h, "fmi2" #NAME); \
    if (!F.NAME) { snprintf(err, n, "pythonfmu's wrapper %s lacks fmi2" #NAME, path); dlclose(h); ok = 0; goto done; } } while (0)
    LOAD(Instantiate); LOAD(FreeInstance); LOAD(SetDebugLogging); LOAD(SetupExperiment);
    LOAD(EnterInitializationMode); LOAD(ExitInitializationMode); LOAD(Terminate); LOAD(Reset);
    LOAD(GetReal); LOAD(GetInteger); LOAD(GetBoolean); LOAD(SetReal); LOAD(SetInteger); LOAD(SetBoolean);
    LOAD(GetFMUstate); LOAD(SetFMUstate); LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize);
    LOAD(SerializeFMUstate); LOAD(DeSerializeFMUstate); LOAD(GetDirectionalDerivative);
    LOAD(SetRealInputDerivatives); LOAD(GetRealOutputDerivatives); LOAD(DoStep); LOAD(GetStatus);
    LOAD(GetRealStatus); LOAD(GetIntegerStatus); LOAD(GetBooleanStatus); LOAD(GetStringStatus);
#undef LOAD
    *(void**)(&inner_finalize_) = dlsym(h, "finalizePythonInterpreter");  /* exported (NULL: another pythonfmu) */
    handle_ = h;
  }
done:
  pthread_mutex_unlock(&lock_);
  (void)loaded_python;
  return ok;
}

/* Whether the code at `caller` (the return address of fmi2Instantiate) is libcosim's: a shared object
   named libcosim* (libcosimpy ships libcosimc.so, with the FMI Library that makes the call linked in
   statically). */
static int called_by_libcosim(const void* caller) {
  Dl_info info;
  const char* b;
  if (!caller || !dladdr(caller, &info) || !info.dli_fname) return 0;
  b = strrchr(info.dli_fname, '/');
  b = b ? b + 1 : info.dli_fname;
  return strncmp(b, "libcosim", 8) == 0;
}

/* An error before the first fmi2DoStep: libcosim aborts the process on it, so tell it later. */
static fmi2Status enter_error_(Shim* s);
static fmi2Status defer_init_error(Shim* s, fmi2Status st, const char* where) {
  if (st == fmi2Error) enter_error_(s);
  if (st != fmi2Error || !s->defer || s->started) return st;
  shim_log(s, fmi2Warning, "logStatusWarning", "%s: the error above is answered with fmi2Warning and every "
           "fmi2DoStep with fmi2Error, because this host (libcosim) aborts the process on an error during "
           "initialisation", where);
  return fmi2Warning;
}

/* 1 (logged) if a value reference of the call is not a variable of this FMU: valid are 0..N_VARS-1;
   STATUS_VR and PHASE_VR, the shim's channel to the slave, are refused too (the shim asks through
   F.GetInteger). */
static int bad_vr(Shim* s, const char* what, const fmi2ValueReference vr[], size_t nvr, const char* effect) {
  if (nvr && !vr) {
    shim_log(s, fmi2Error, "logStatusError", "%s: the value reference array is NULL for %zu values; %s", what, nvr,
             effect);
    return 1;
  }
  for (size_t i = 0; i < nvr; i++) {
    if (vr[i] >= N_VARS) {
      shim_log(s, fmi2Error, "logStatusError", "%s: value reference %u does not exist (this FMU's value references "
               "are 0..%d, see its modelDescription); %s", what, vr[i], N_VARS - 1, effect);
      return 1;
    }
  }
  return 0;
}

static fmi2Status track(Shim* s, fmi2Status st) {
  if (st == fmi2Fatal) {
    s->fatal = 1;
    s->st = SG_FATAL;
  }
  return st;
}

/* FMI 2.0.4 sec. 2.1.3: every fmi2Error puts the instance in state Error (fmi2_guard.h sg_after_status);
   the slave is told (its phase is saved with every FMU state, so that a state taken in Error restores
   to Error, as in the native runtime) */
static void enter_error(Shim* s, const char* why) {
  sg_state n = sg_after_status(s->st, fmi2Error);
  if (n == s->st) return;
  s->st = n;
  if (!s->why) s->why = why ? why : "an earlier call failed with fmi2Error (see the message logged then)";
  if (n == SG_ERROR && !s->fatal) {
    fmi2ValueReference vr = PHASE_VR;
    fmi2Integer v = SG_ERROR;
    track(s, F.SetInteger(s->inner, &vr, 1, &v));
  }
}

static fmi2Status enter_error_(Shim* s) {
  enter_error(s, NULL);
  return fmi2Error;
}

/* every exported call returns through here: an fmi2Error moves the instance to state Error */
static fmi2Status done(Shim* s, fmi2Status st) {
  if (st == fmi2Error) enter_error(s, NULL);
  return st;
}

/* The status the Python slave meant for its last refusal (0 ok, 2 discard, 3 error, 5 error and the
   Error state). */
static int ask(Shim* s) {
  fmi2ValueReference vr = STATUS_VR;
  fmi2Integer v = 0;
  fmi2Status q = F.GetInteger(s->inner, &vr, 1, &v);
  if (q == fmi2Fatal) {
    track(s, q);
    return CH_ERROR;
  }
  return q > fmi2Warning ? 0 : v;
}

static fmi2Status asked(Shim* s, fmi2Status st, const char* why) {
  int v;
  if (st == fmi2Fatal) return st;
  v = ask(s);
  if (s->fatal) return fmi2Fatal;
  if (v == CH_ERROR_STATE) {
    s->st = SG_ERROR;
    s->why = why;
    return fmi2Error;
  }
  if (v == CH_ERROR) return fmi2Error;
  if (v == 2 && st < fmi2Discard) return fmi2Discard;
  return st;
}

#define SHIM(c, what) Shim* s = (Shim*)(c); \
  if (!s) return fmi2Error; \
  if (s->fatal) { shim_log(s, fmi2Fatal, "logStatusFatal", what ": the instance had a fatal error; only " \
                           "fmi2FreeInstance is allowed"); return fmi2Fatal; }

/* refuse a call the state machine does not allow in the current state: logged, nothing changed */
#define GUARD(CALL) do { const char* m_ = sg_call_refused(CALL, s->st); \
    if (m_) { \
      if (s->st == SG_ERROR && s->why) shim_log(s, fmi2Error, "logStatusError", "%s refused: %s; %s", \
                                                sg_call_name(CALL), s->why, m_); \
      else shim_log(s, fmi2Error, "logStatusError", "%s", m_); \
      return defer_init_error(s, fmi2Error, sg_call_name(CALL)); } } while (0)

/* fmuResourceLocation as pythonfmu's wrapper reads it ("file://" + a plain absolute path, which it
   strips): RFC 3986/8089 file URIs "file:///p", "file://localhost/p", "file:/p" with percent-encoded
   octets (hosts encode non-ASCII and reserved characters: pythonfmu would look for "%C3%BC" in the
   path and crash the host on the missing slave), or a plain absolute path.  1 and the URI in `out`, or
   0 and the reason in `err`. */
static int resource_uri(const char* in, char* out, size_t n, char* err, size_t en) {
  const char* p;
  char path[4096];
  size_t k = 0;
  if (!in || !*in) {
    snprintf(err, en, "fmi2Instantiate: fmuResourceLocation is %s; expected the file URI of the FMU's resources "
             "directory (e.g. file:///path/to/fmu/resources)", in ? "empty" : "NULL");
    return 0;
  }
  if (!strncmp(in, "file://localhost/", 17)) p = in + 16;
  else if (!strncmp(in, "file:///", 8)) p = in + 7;
  else if (!strncmp(in, "file:/", 6) && in[6] != '/') p = in + 5;
  else if (in[0] == '/') p = in;
  else {
    snprintf(err, en, "fmi2Instantiate: fmuResourceLocation '%.1000s' is not a local file URI (file:///path, "
             "file://localhost/path, file:/path) or an absolute path", in);
    return 0;
  }
  for (; *p; p++) {
    unsigned char ch = (unsigned char)*p;
    if (ch == '%' && in[0] != '/') {
      int hi, lo;
      char a = p[1], b = a ? p[2] : 0;
      hi = (a >= '0' && a <= '9') ? a - '0' : (a >= 'a' && a <= 'f') ? a - 'a' + 10 : (a >= 'A' && a <= 'F') ? a - 'A' + 10 : -1;
      lo = (b >= '0' && b <= '9') ? b - '0' : (b >= 'a' && b <= 'f') ? b - 'a' + 10 : (b >= 'A' && b <= 'F') ? b - 'A' + 10 : -1;
      if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
        snprintf(err, en, "fmi2Instantiate: fmuResourceLocation '%.1000s' has an invalid percent-encoding at "
                 "'%.3s' (RFC 3986: %% and two hex digits, not %%00)", in, p);
        return 0;
      }
      ch = (unsigned char)(hi * 16 + lo);
      p += 2;
    }
    if (k + 1 >= sizeof path) {
      snprintf(err, en, "fmi2Instantiate: fmuResourceLocation is longer than %zu bytes", sizeof path - 1);
      return 0;
    }
    path[k++] = (char)ch;
  }
  path[k] = 0;
  if (access(path, R_OK | X_OK) != 0) {
    snprintf(err, en, "fmi2Instantiate: the resources directory '%.2000s' (fmuResourceLocation '%.1000s') cannot be "
             "read; unpack the FMU and pass its resources directory", path, in);
    return 0;
  }
  if (strlen(path) + 8 > n) {
    snprintf(err, en, "fmi2Instantiate: fmuResourceLocation is too long");
    return 0;
  }
  snprintf(out, n, "file://%s", path);
  return 1;
}

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
  /* decided per instance from the caller, not per process: a process may hold libcosim and another host */
  const void* caller = __builtin_extract_return_addr(__builtin_return_address(0));
  char err[4096], uri[4200];
  Shim* s;
  if (!load_inner(err, sizeof err)) {
    if (cb) emit(cb->logger, cb->componentEnvironment, name, fmi2Error, "logStatusError", err);
    else fprintf(stderr, "%s: fmi2Instantiate: %s\n", MODEL_IDENTIFIER, err);
    return NULL;
  }
  if (type != fmi2CoSimulation) {
    if (cb) emit(cb->logger, cb->componentEnvironment, name, fmi2Error, "logStatusError",
                 "fmi2Instantiate: this FMU supports co-simulation only (fmuType fmi2CoSimulation)");
    return NULL;
  }
  if (!guid || strcmp(guid, FMU_GUID) != 0) {
    snprintf(err, sizeof err, "fmi2Instantiate: the GUID '%.200s' does not match this FMU's binary (%s"
             "): the modelDescription.xml and the binary are of different builds", guid ? guid : "(NULL)", FMU_GUID);
    if (cb) emit(cb->logger, cb->componentEnvironment, name, fmi2Error, "logStatusError", err);
    else fprintf(stderr, "%s: %s\n", MODEL_IDENTIFIER, err);
    return NULL;
  }
  if (!resource_uri(resources, uri, sizeof uri, err, sizeof err)) {
    if (cb) emit(cb->logger, cb->componentEnvironment, name, fmi2Error, "logStatusError", err);
    else fprintf(stderr, "%s: %s\n", MODEL_IDENTIFIER, err);
    return NULL;
  }
  s = (Shim*)calloc(1, sizeof *s);
  if (!s) return NULL;
  s->logger = cb ? cb->logger : NULL;
  s->env = cb ? cb->componentEnvironment : NULL;
  s->name = strdup(name ? name : "");
  s->defer = called_by_libcosim(caller);
  s->st = SG_INSTANTIATED;
  s->inner = F.Instantiate(name, type, guid, uri, cb, visible, loggingOn);
  pthread_mutex_lock(&lock_);
  restore_host_path();   /* the interpreter has its prefix now */
  pthread_mutex_unlock(&lock_);
  if (!s->inner) {
    free(s->name);
    free(s);
    return NULL;
  }
  /* after the first instantiation (numpy is imported by then): runs before the wrapper's and
     numpy's static destructors at exit */
  pthread_mutex_lock(&lock_);
  if (!exit_hook_ && inner_finalize_) {
    exit_hook_ = 1;
    atexit(release_python_state_at_exit);
  }
  pthread_mutex_unlock(&lock_);
  return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
  Shim* s = (Shim*)c;
  if (!s) return;
  if (!s->fatal) F.FreeInstance(s->inner);
  else shim_log(s, fmi2Warning, "logStatusWarning", "fmi2FreeInstance: the Python instance is left allocated "
                "after its fatal error (pythonfmu's cleanup would crash the host)");
  free(s->name);
  free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
  SHIM(c, "fmi2SetDebugLogging")
  return done(s, track(s, F.SetDebugLogging(s->inner, on, n, cats)));
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real t0,
                                      fmi2Boolean stopDefined, fmi2Real t1) {
  SHIM(c, "fmi2SetupExperiment")
  GUARD(SG_CALL_setupExperiment);
  if (!isfinite(t0) || (tolDefined && !(tol > 0 && isfinite(tol))) || (stopDefined && !(t1 >= t0))) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2SetupExperiment: startTime = %.17g, tolerance = %.17g (%s), stopTime "
             "= %.17g (%s): the start time must be finite, a defined tolerance finite and > 0, a defined stop time "
             ">= the start time; nothing was changed", t0, tol, tolDefined ? "defined" : "undefined", t1,
             stopDefined ? "defined" : "undefined");
    return done(s, defer_init_error(s, fmi2Error, "fmi2SetupExperiment"));
  }
  return done(s, track(s, F.SetupExperiment(s->inner, tolDefined, tol, t0, stopDefined, t1)));
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  SHIM(c, "fmi2EnterInitializationMode")
  GUARD(SG_CALL_enterInitializationMode);
  fmi2Status st = track(s, F.EnterInitializationMode(s->inner));
  if (st <= fmi2Warning) s->st = SG_INIT_MODE;
  return done(s, st);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  SHIM(c, "fmi2ExitInitializationMode")
  GUARD(SG_CALL_exitInitializationMode);
  fmi2Status st = track(s, F.ExitInitializationMode(s->inner));
  if (st == fmi2Fatal) return done(s, st);
  st = asked(s, st, "the initialisation failed (see the messages logged then)");
  if (st == fmi2Error) {
    if (s->st != SG_ERROR) {
      s->st = SG_ERROR;
      s->why = "the initialisation failed (see the messages logged then)";
    }
  } else if (st <= fmi2Warning) {
    s->st = SG_STEP_COMPLETE;
  }
  return done(s, defer_init_error(s, st, "fmi2ExitInitializationMode"));
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
  SHIM(c, "fmi2Terminate")
  GUARD(SG_CALL_terminate);
  fmi2Status st = track(s, F.Terminate(s->inner));
  if (st <= fmi2Warning) s->st = SG_TERMINATED;
  return done(s, st);
}

/* a reset instance starts afresh (pythonfmu creates a new Python instance) */
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
  SHIM(c, "fmi2Reset")
  GUARD(SG_CALL_reset);
  fmi2Status st = track(s, F.Reset(s->inner));
  if (st <= fmi2Warning) {
    s->started = 0;
    s->st = SG_INSTANTIATED;
    s->why = NULL;
  }
  return done(s, st);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
  SHIM(c, "fmi2DoStep")
  s->started = 1;
  GUARD(SG_CALL_doStep);
  if (!isfinite(t)) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2DoStep: communication point %.17g must be a finite number; the "
             "step is refused and the FMU is unchanged", t);
    return done(s, fmi2Error);
  }
  if (!(isfinite(h) && h > 0)) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2DoStep: communication step size %.17g must be a finite number > 0; "
             "the step is refused and the FMU is unchanged", h);
    return done(s, fmi2Error);
  }
  fmi2Status st = track(s, F.DoStep(s->inner, t, h, noSetPrior));
  if (st != fmi2Discard) return done(s, st);
  st = asked(s, st, "an earlier step failed and left the FMU in an undefined state (restore a saved state)");
  if (st == fmi2Discard) s->st = SG_STEP_FAILED;
  return done(s, st);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
  SHIM(c, "fmi2CancelStep")
  GUARD(SG_CALL_cancelStep);
  return done(s, fmi2Error);  /* not reached: fmi2DoStep is synchronous, a step is never in progress */
}

/* ---- get / set ------------------------------------------------------------------------------------ */
/* 1 (logged) if a variable of the call is of another type than `type` (a get of the wrong type). */
static int bad_type(Shim* s, const char* what, const fmi2ValueReference vr[], size_t nvr, char type) {
  for (size_t i = 0; i < nvr; i++) {
    if (VARS[vr[i]].type != type) {
      shim_log(s, fmi2Error, "logStatusError", "%s: variable '%s' (value reference %u) is a %s, not a%s %s; no value of "
               "this call was read", what, VARS[vr[i]].name, vr[i], sg_type_name(VARS[vr[i]].type),
               type == 'I' ? "n" : "", sg_type_name(type));
      return 1;
    }
  }
  return 0;
}

/* 1 (logged) if a variable of the call may not be set now (fmi2_guard.h: type, causality, variability, state) */
static int bad_set(Shim* s, const fmi2ValueReference vr[], size_t nvr, char type) {
  char buf[1024];
  for (size_t i = 0; i < nvr; i++) {
    const char* m = sg_set_refused(&VARS[vr[i]], type, s->st, buf, sizeof buf);
    if (m) {
      shim_log(s, fmi2Error, "logStatusError", "%s; no value of this call was taken", m);
      return 1;
    }
  }
  return 0;
}

#define GETTER(NAME, TYPE, CODE, CALL, FILL) \
EXPORT fmi2Status fmi2##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, TYPE value[]) { \
  SHIM(c, "fmi2" #NAME) \
  { const char* m_ = sg_call_refused(CALL, s->st); \
    if (m_) { shim_log(s, fmi2Error, "logStatusError", "%s", m_); \
              if (value) for (size_t i = 0; i < nvr; i++) value[i] = FILL; \
              return done(s, defer_init_error(s, fmi2Error, "fmi2" #NAME)); } } \
  if (nvr && !value) { shim_log(s, fmi2Error, "logStatusError", "fmi2" #NAME ": the value array is NULL"); \
                       return done(s, defer_init_error(s, fmi2Error, "fmi2" #NAME)); } \
  if (bad_vr(s, "fmi2" #NAME, vr, nvr, "no value of this call was read") || bad_type(s, "fmi2" #NAME, vr, nvr, CODE)) { \
    for (size_t i = 0; i < nvr; i++) value[i] = FILL; \
    return done(s, defer_init_error(s, fmi2Error, "fmi2" #NAME)); \
  } \
  return done(s, POST(s, track(s, F.NAME(s->inner, vr, nvr, value)), vr, nvr, value)); \
}
/* never a non-finite Real with fmi2OK (issue 13): the model diverged (extreme parameters or inputs) */
static fmi2Status finite_reals(Shim* s, fmi2Status st, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
  if (st > fmi2Warning) return st;
  for (size_t i = 0; i < nvr; i++) {
    if (!isfinite(value[i])) {
      shim_log(s, fmi2Error, "logStatusError", "fmi2GetReal: variable '%s' (value reference %u) = %.17g is not a finite "
               "number: the model diverged (check parameters and inputs of extreme size)", var_name(vr[i]), vr[i],
               value[i]);
      return defer_init_error(s, fmi2Error, "fmi2GetReal");
    }
  }
  return st;
}
#define NO_POST(s, st, vr, nvr, value) (st)
#define POST finite_reals
GETTER(GetReal, fmi2Real, 'R', SG_CALL_getReal, NAN)
#undef POST
#define POST NO_POST
GETTER(GetInteger, fmi2Integer, 'I', SG_CALL_getInteger, 0)
GETTER(GetBoolean, fmi2Boolean, 'B', SG_CALL_getBoolean, 0)

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
  SHIM(c, "fmi2SetReal")
  GUARD(SG_CALL_setReal);
  if (nvr && !value) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2SetReal: the value array is NULL");
    return done(s, defer_init_error(s, fmi2Error, "fmi2SetReal"));
  }
  if (bad_vr(s, "fmi2SetReal", vr, nvr, "no value of this call was taken") || bad_set(s, vr, nvr, 'R'))
    return done(s, defer_init_error(s, fmi2Error, "fmi2SetReal"));
  for (size_t i = 0; i < nvr; i++) {
    if (!isfinite(value[i])) {
      shim_log(s, fmi2Error, "logStatusError", "fmi2SetReal: variable '%s' (value reference %u) = %.17g must be a "
               "finite number; no value of this call was taken", var_name(vr[i]), vr[i], value[i]);
      return done(s, defer_init_error(s, fmi2Error, "fmi2SetReal"));
    }
  }
  return done(s, track(s, F.SetReal(s->inner, vr, nvr, value)));
}

#define SETTER(NAME, TYPE, CODE, CALL) \
EXPORT fmi2Status fmi2##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const TYPE value[]) { \
  SHIM(c, "fmi2" #NAME) \
  GUARD(CALL); \
  if (nvr && !value) { shim_log(s, fmi2Error, "logStatusError", "fmi2" #NAME ": the value array is NULL"); \
                       return done(s, defer_init_error(s, fmi2Error, "fmi2" #NAME)); } \
  if (bad_vr(s, "fmi2" #NAME, vr, nvr, "no value of this call was taken") || bad_set(s, vr, nvr, CODE)) \
    return done(s, defer_init_error(s, fmi2Error, "fmi2" #NAME)); \
  return done(s, track(s, F.NAME(s->inner, vr, nvr, value))); \
}
SETTER(SetInteger, fmi2Integer, 'I', SG_CALL_setInteger)
SETTER(SetBoolean, fmi2Boolean, 'B', SG_CALL_setBoolean)

/* no String variables: pythonfmu's base class would raise (fmi2Fatal) on any value reference */
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
  SHIM(c, "fmi2GetString")
  GUARD(SG_CALL_getString);
  if (nvr == 0) return done(s, fmi2OK);
  if (value) for (size_t i = 0; i < nvr; i++) value[i] = "";
  shim_log(s, fmi2Error, "logStatusError", "fmi2GetString: value reference %u is not a String variable (this FMU "
           "has none)", vr ? vr[0] : 0u);
  return done(s, defer_init_error(s, fmi2Error, "fmi2GetString"));
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
  SHIM(c, "fmi2SetString")
  GUARD(SG_CALL_setString);
  (void)value;
  if (nvr == 0) return done(s, fmi2OK);
  shim_log(s, fmi2Error, "logStatusError", "fmi2SetString: value reference %u is not a String variable (this FMU "
           "has none)", vr ? vr[0] : 0u);
  return done(s, defer_init_error(s, fmi2Error, "fmi2SetString"));
}

/* ---- FMU states ---------------------------------------------------------------------------------- */
static Box* box_find(fmi2FMUstate p) {
  Box* b;
  pthread_mutex_lock(&lock_);
  for (b = boxes_; b; b = b->next)
    if ((void*)b == p) break;
  pthread_mutex_unlock(&lock_);
  return b;
}

static Box* box_new(fmi2FMUstate inner) {
  Box* b = (Box*)calloc(1, sizeof *b);
  if (!b) return NULL;
  b->inner = inner;
  pthread_mutex_lock(&lock_);
  b->next = boxes_;
  boxes_ = b;
  pthread_mutex_unlock(&lock_);
  return b;
}

static void box_drop(Box* b) {
  Box** p;
  pthread_mutex_lock(&lock_);
  for (p = &boxes_; *p; p = &(*p)->next) {
    if (*p == b) {
      *p = b->next;
      break;
    }
  }
  pthread_mutex_unlock(&lock_);
  free(b);
}

static fmi2Status foreign_state(Shim* s, const char* what, fmi2FMUstate p) {
  shim_log(s, fmi2Error, "logStatusError", "%s: %p is not an FMU state of this FMU (%s, build %s) that is still "
           "allocated (a state of another FMU, a freed one, or not a state); nothing was changed", what, p,
           MODEL_IDENTIFIER, BUILD_TAG);
  return fmi2Error;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
  SHIM(c, "fmi2GetFMUstate")
  GUARD(SG_CALL_getFMUstate);
  if (!state) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2GetFMUstate: the FMUstate pointer is NULL");
    return done(s, fmi2Error);
  }
  if (*state) {   /* update a state handed out before */
    Box* b = box_find(*state);
    if (!b) return done(s, foreign_state(s, "fmi2GetFMUstate", *state));
    fmi2Status st = track(s, F.GetFMUstate(s->inner, &b->inner));
    return done(s, st <= fmi2Warning ? asked(s, st, NULL) : st);
  }
  fmi2FMUstate inner = NULL;
  fmi2Status st = track(s, F.GetFMUstate(s->inner, &inner));
  if (st > fmi2Warning) return done(s, st);
  st = asked(s, st, NULL);
  if (st > fmi2Warning) {
    if (inner) F.FreeFMUstate(s->inner, &inner);
    return done(s, st);
  }
  Box* b = box_new(inner);
  if (!b) {
    F.FreeFMUstate(s->inner, &inner);
    shim_log(s, fmi2Error, "logStatusError", "fmi2GetFMUstate: out of memory");
    return done(s, fmi2Error);
  }
  *state = b;
  return done(s, st);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
  SHIM(c, "fmi2SetFMUstate")
  GUARD(SG_CALL_setFMUstate);
  Box* b = box_find(state);
  if (!b) return done(s, foreign_state(s, "fmi2SetFMUstate", state));
  fmi2Status st = track(s, F.SetFMUstate(s->inner, b->inner));
  if (st > fmi2Warning) return done(s, st);
  st = asked(s, st, "restoring an FMU state failed half-way (restore another state)");
  if (st > fmi2Warning) return done(s, st);
  /* the FMI state the restored FMU state was taken in */
  {
    fmi2ValueReference vr = PHASE_VR;
    fmi2Integer ph = -1;
    if (F.GetInteger(s->inner, &vr, 1, &ph) <= fmi2Warning && ph >= SG_INSTANTIATED && ph <= SG_ERROR) {
      s->st = (sg_state)ph;
      s->why = ph == SG_ERROR ? "the FMU state restored was taken in state Error" : NULL;
    }
  }
  return done(s, st);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
  SHIM(c, "fmi2FreeFMUstate")
  GUARD(SG_CALL_freeFMUstate);
  if (!state || !*state) return done(s, fmi2OK);
  Box* b = box_find(*state);
  if (!b) return done(s, foreign_state(s, "fmi2FreeFMUstate", *state));
  fmi2Status st = track(s, F.FreeFMUstate(s->inner, &b->inner));
  box_drop(b);
  *state = NULL;
  return done(s, st);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
  SHIM(c, "fmi2SerializedFMUstateSize")
  GUARD(SG_CALL_serializedFMUstateSize);
  Box* b = box_find(state);
  if (!b) return done(s, foreign_state(s, "fmi2SerializedFMUstateSize", state));
  if (!size) return done(s, fmi2Error);
  return done(s, track(s, F.SerializedFMUstateSize(s->inner, b->inner, size)));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
  SHIM(c, "fmi2SerializeFMUstate")
  GUARD(SG_CALL_serializeFMUstate);
  Box* b = box_find(state);
  if (!b) return done(s, foreign_state(s, "fmi2SerializeFMUstate", state));
  if (size && !bytes) return done(s, fmi2Error);
  size_t need = 0;
  fmi2Status st = track(s, F.SerializedFMUstateSize(s->inner, b->inner, &need));
  if (st > fmi2Warning) return done(s, st);
  if (size < need) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: the buffer holds %zu bytes, the state needs %zu "
             "(fmi2SerializedFMUstateSize)", size, need);
    return done(s, fmi2Error);
  }
  return done(s, track(s, F.SerializeFMUstate(s->inner, b->inner, bytes, size)));
}

/* FNV-1a 64 (STATE_FORMAT.md) */
static uint64_t fnv1a64(const unsigned char* p, size_t n) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < n; i++) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

static uint32_t le32(const unsigned char* p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint64_t le64(const unsigned char* p) {
  return (uint64_t)le32(p) | (uint64_t)le32(p + 4) << 32;
}

/* NULL if `bytes` carry the header of a state of this FMU and build (STATE_FORMAT.md), else the
   message naming the field that mismatches */
static const char* header_refused(const unsigned char* p, size_t n, char* buf, size_t bn) {
  char field[65];
  if (!p && n) return "the byte array is NULL";
  if (n < 128) {
    snprintf(buf, bn, "%zu bytes are fewer than the 128 of the state header (empty or truncated)", n);
    return buf;
  }
  if (memcmp(p, "SHIMMYS1", 8) != 0) return "magic is not \"SHIMMYS1\" (not a shimmy-fmu FMU state)";
  if (le32(p + 8) != 1) {
    snprintf(buf, bn, "format version %u is not 1", le32(p + 8));
    return buf;
  }
  if (le32(p + 12) != 0) {
    snprintf(buf, bn, "runtime %u is not 0 (pythonfmu): a state of %s", le32(p + 12),
             le32(p + 12) == 1 ? "a native C build" : "an unknown runtime");
    return buf;
  }
  memcpy(field, p + 16, 64);
  field[64] = 0;
  if (strcmp(field, MODEL_IDENTIFIER) != 0) {
    snprintf(buf, bn, "model identifier '%.64s' is not '%s' (a state of another FMU)", field, MODEL_IDENTIFIER);
    return buf;
  }
  memcpy(field, p + 80, 32);
  field[32] = 0;
  if (strcmp(field, BUILD_TAG) != 0) {
    snprintf(buf, bn, "build tag '%.32s' is not '%s' (a state of another build of this FMU)", field, BUILD_TAG);
    return buf;
  }
  if (le64(p + 112) != (uint64_t)(n - 128)) {
    snprintf(buf, bn, "payload length %llu in the header, but %zu bytes follow it (truncated or extended)",
             (unsigned long long)le64(p + 112), n - 128);
    return buf;
  }
  if (fnv1a64(p + 128, n - 128) != le64(p + 120)) return "checksum mismatch (the payload was altered)";
  return NULL;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
  SHIM(c, "fmi2DeSerializeFMUstate")
  GUARD(SG_CALL_deSerializeFMUstate);
  char buf[512];
  const char* why;
  if (!state) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: the FMUstate pointer is NULL");
    return done(s, fmi2Error);
  }
  why = header_refused((const unsigned char*)bytes, size, buf, sizeof buf);
  if (why) {
    shim_log(s, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate refused: serialized FMU state: %s; no FMU "
             "state was made and the instance is unchanged", why);
    return done(s, fmi2Error);
  }
  if (*state && !box_find(*state)) return done(s, foreign_state(s, "fmi2DeSerializeFMUstate", *state));
  fmi2FMUstate inner = NULL;
  fmi2Status st = track(s, F.DeSerializeFMUstate(s->inner, bytes, size, &inner));
  if (st > fmi2Warning) return done(s, st);
  st = asked(s, st, NULL);   /* the payload did not parse (the slave logged why) */
  if (st > fmi2Warning) {
    if (inner) F.FreeFMUstate(s->inner, &inner);
    return done(s, st);
  }
  if (*state) {   /* reuse the host's state: replace what it held */
    Box* b = (Box*)*state;
    F.FreeFMUstate(s->inner, &b->inner);
    b->inner = inner;
    return done(s, st);
  }
  Box* b = box_new(inner);
  if (!b) {
    F.FreeFMUstate(s->inner, &inner);
    return done(s, fmi2Error);
  }
  *state = b;
  return done(s, st);
}

/* ---- the rest: guarded and forwarded -------------------------------------------------------------- */
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t b,
                                               const fmi2ValueReference d[], size_t e, const fmi2Real f[],
                                               fmi2Real g[]) {
  SHIM(c, "fmi2GetDirectionalDerivative")
  GUARD(SG_CALL_getDirectionalDerivative);
  shim_log(s, fmi2Error, "logStatusError", "fmi2GetDirectionalDerivative: not provided by this FMU "
           "(providesDirectionalDerivative is false)");
  (void)a; (void)b; (void)d; (void)e; (void)f; (void)g;
  return done(s, fmi2Error);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference a[], size_t b,
                                              const fmi2Integer d[], const fmi2Real e[]) {
  SHIM(c, "fmi2SetRealInputDerivatives")
  GUARD(SG_CALL_setRealInputDerivatives);
  shim_log(s, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives: this FMU cannot interpolate inputs "
           "(canInterpolateInputs is false)");
  (void)a; (void)b; (void)d; (void)e;
  return done(s, fmi2Error);
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference a[], size_t b,
                                               const fmi2Integer d[], fmi2Real e[]) {
  SHIM(c, "fmi2GetRealOutputDerivatives")
  GUARD(SG_CALL_getRealOutputDerivatives);
  shim_log(s, fmi2Error, "logStatusError", "fmi2GetRealOutputDerivatives: not provided by this FMU "
           "(maxOutputDerivativeOrder is 0)");
  (void)a; (void)b; (void)d; (void)e;
  return done(s, fmi2Error);
}

#define STATUS_FN(NAME, TYPE, CALL) \
EXPORT fmi2Status fmi2##NAME(fmi2Component c, const fmi2StatusKind k, TYPE* v) { \
  SHIM(c, "fmi2" #NAME) \
  GUARD(CALL); \
  if (!v) return done(s, fmi2Error); \
  return done(s, track(s, F.NAME(s->inner, k, v))); \
}
STATUS_FN(GetStatus, fmi2Status, SG_CALL_getStatus)
STATUS_FN(GetRealStatus, fmi2Real, SG_CALL_getRealStatus)
STATUS_FN(GetIntegerStatus, fmi2Integer, SG_CALL_getIntegerStatus)
STATUS_FN(GetBooleanStatus, fmi2Boolean, SG_CALL_getBooleanStatus)
STATUS_FN(GetStringStatus, fmi2String, SG_CALL_getStringStatus)
