/* A plain C FMI 2.0 co-simulation host for native FMUs: the call sequence of a compliance check
   (the FMU Compliance Checker is not installable from PyPI or Debian, so this host runs the same
   kind of sequence), with no Python anywhere.  Builds on Linux (dlopen) and win64 (LoadLibrary,
   cross-compiled with MinGW-w64 and run under wine).

   fmi2_check_host LIBRARY GUID H N OUT_VRS [VR=VALUE ...]

   1. illegal calls before initialisation, each printed as "status <call> <code>": doStep in
      Instantiated, exitInitializationMode without enter, getReal in Instantiated, setReal of an
      output, setInteger on a Real, NaN into the first VR=VALUE's variable (if any);
   2. setupExperiment (start 0, no stop time) -> enterInitializationMode -> enterInitializationMode
      again (illegal) -> setReal of each VR=VALUE -> exitInitializationMode -> setupExperiment again
      (illegal) -> setReal of a parameter (the last VR=VALUE, if any; illegal after initialisation);
   3. N doSteps of size H (t += H), printing after each "out <k> <values %.17g>"; after step N/2 the
      state is taken (getFMUstate) and serialised, and after the last step the host deserialises it,
      sets it, re-runs the second half and prints "rerun_equal <0|1>" (bit for bit), and it prints
      the statuses of deserialising garbage, a truncated state, and a state with one payload byte
      flipped ("status deserialize_garbage 3" ...); doStep with a NaN step and at a wrong time;
   4. terminate, terminate again (illegal), doStep after terminate (illegal), freeInstance.
   Exit code 0 when the sequence ran to its end, 2 on bad usage or when the library cannot be loaded
   or instantiated. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#define LOAD(p) ((void *)LoadLibraryA(p))
#define SYMBOL(l, n) ((void *)GetProcAddress((HMODULE)(l), n))
#else
#include <dlfcn.h>
#define LOAD(p) dlopen(p, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(l, n) dlsym(l, n)
#endif

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Byte;
typedef const char *fmi2String;
typedef int fmi2Status;
typedef struct {
  void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
  void *(*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void *);
  void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
  fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
  va_list ap;
  (void)env;
  printf("log %s %d %s: ", name ? name : "", status, category ? category : "");
  va_start(ap, message);
  vprintf(message, ap);
  va_end(ap);
  printf("\n");
  fflush(stdout);
}

typedef fmi2Component (*InstT)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean,
                               fmi2Boolean);
typedef void (*FreeT)(fmi2Component);
typedef fmi2Status (*SetupT)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*CompT)(fmi2Component);
typedef fmi2Status (*RealT)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetRealT)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*SetIntT)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*StepT)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetStT)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetStT)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeStT)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SizeT)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*SerT)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*DeserT)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

#define SYM(T, NAME)                                   \
  T NAME = (T)SYMBOL(lib, #NAME);                      \
  if (!NAME) {                                         \
    printf("missing %s\n", #NAME);                     \
    return 2;                                          \
  }
#define ST(name, call)                          \
  do {                                          \
    st = (call);                                \
    printf("status %s %d\n", name, st);         \
    fflush(stdout);                             \
  } while (0)

/* a call expected to be refused: fmi2Error puts the instance in state Error (FMI 2.0.4 sec. 2.1.3), so the
   FMU state saved just before is restored to go on (fmi2SetFMUstate, the standard's way on) */
#define STR(name, call)                                  \
  do {                                                   \
    fmi2FMUstate sv_ = NULL;                             \
    fmi2GetFMUstate(c, &sv_);                            \
    ST(name, call);                                      \
    if (st == 3 && sv_) fmi2SetFMUstate(c, sv_);         \
    if (sv_) fmi2FreeFMUstate(c, &sv_);                  \
  } while (0)

int main(int argc, char **argv) {
  fmi2ValueReference outs[64], set_vr[64];
  double set_val[64], h, t = 0.0, y[64], *first_half, *rerun;
  size_t n_out = 0, n_set = 0, i, sz = 0;
  long n, k;
  int st, equal = 1, j;
  void *lib;
  fmi2Component c;
  fmi2FMUstate mid = NULL, back = NULL, junk = NULL;
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  char *list, *tok, *bytes;
  const double nan_ = NAN;
  const fmi2Integer one = 1;
  if (argc < 6) {
    fprintf(stderr, "usage: fmi2_check_host LIBRARY GUID H N OUT_VRS [VR=VALUE ...]\n");
    return 2;
  }
  h = atof(argv[3]);
  n = atol(argv[4]);
  list = argv[5];
  for (tok = strtok(list, ","); tok && n_out < 64; tok = strtok(NULL, ",")) outs[n_out++] = (fmi2ValueReference)atol(tok);
  for (j = 6; j < argc && n_set < 64; j++) {
    char *eq = strchr(argv[j], '=');
    if (!eq) return 2;
    *eq = 0;
    set_vr[n_set] = (fmi2ValueReference)atol(argv[j]);
    set_val[n_set++] = atof(eq + 1);
  }
  lib = LOAD(argv[1]);
  if (!lib) {
    printf("cannot load %s\n", argv[1]);
    return 2;
  }
  {
    SYM(InstT, fmi2Instantiate)
    SYM(FreeT, fmi2FreeInstance)
    SYM(SetupT, fmi2SetupExperiment)
    SYM(CompT, fmi2EnterInitializationMode)
    SYM(CompT, fmi2ExitInitializationMode)
    SYM(CompT, fmi2Terminate)
    SYM(RealT, fmi2GetReal)
    SYM(SetRealT, fmi2SetReal)
    SYM(SetIntT, fmi2SetInteger)
    SYM(StepT, fmi2DoStep)
    SYM(GetStT, fmi2GetFMUstate)
    SYM(SetStT, fmi2SetFMUstate)
    SYM(FreeStT, fmi2FreeFMUstate)
    SYM(SizeT, fmi2SerializedFMUstateSize)
    SYM(SerT, fmi2SerializeFMUstate)
    SYM(DeserT, fmi2DeSerializeFMUstate)
    c = fmi2Instantiate("host", 1 /* fmi2CoSimulation */, argv[2], "file:///nonexistent", &cb, 0, 1);
    if (!c) {
      printf("instantiate failed\n");
      return 2;
    }
    /* 1. illegal before initialisation */
    STR("doStep_instantiated", fmi2DoStep(c, 0.0, h, 1));
    STR("exit_without_enter", fmi2ExitInitializationMode(c));
    STR("getReal_instantiated", fmi2GetReal(c, outs, n_out, y));
    STR("setReal_output", fmi2SetReal(c, outs, 1, set_val));
    STR("setInteger_on_real", fmi2SetInteger(c, outs, 1, &one));
    if (n_set) STR("setReal_nan", fmi2SetReal(c, set_vr, 1, &nan_));
    /* 2. initialisation */
    ST("setupExperiment", fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    ST("enterInitializationMode", fmi2EnterInitializationMode(c));
    STR("enter_twice", fmi2EnterInitializationMode(c));
    if (n_set) ST("setReal_start", fmi2SetReal(c, set_vr, n_set, set_val));
    ST("exitInitializationMode", fmi2ExitInitializationMode(c));
    if (st > 1) {
      fmi2FreeInstance(c);
      printf("end\n");
      return 0;
    }
    STR("setup_after_init", fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    if (n_set) STR("setReal_parameter_after_init", fmi2SetReal(c, &set_vr[n_set - 1], 1, &set_val[n_set - 1]));
    /* 3. steps, states */
    first_half = (double *)calloc((size_t)(n + 1) * (n_out + 1), sizeof(double));
    rerun = (double *)calloc((size_t)(n + 1) * (n_out + 1), sizeof(double));
    for (k = 0; k < n; k++) {
      if (k == n / 2) {
        ST("getFMUstate", fmi2GetFMUstate(c, &mid));
      }
      st = fmi2DoStep(c, t, h, 1);
      if (st > 1) {
        printf("status doStep %d\n", st);
        break;
      }
      t += h;
      fmi2GetReal(c, outs, n_out, y);
      printf("out %ld", k);
      for (i = 0; i < n_out; i++) printf(" %.17g", y[i]);
      printf("\n");
      if (k >= n / 2) memcpy(first_half + (size_t)k * n_out, y, n_out * sizeof(double));
    }
    STR("doStep_nan_step", fmi2DoStep(c, t, nan_, 1));
    STR("doStep_wrong_time", fmi2DoStep(c, t + 1.0, h, 1));
    STR("doStep_nan_time", fmi2DoStep(c, nan_, h, 1));
    ST("serializedFMUstateSize", fmi2SerializedFMUstateSize(c, mid, &sz));
    bytes = (char *)malloc(sz);
    ST("serializeFMUstate", fmi2SerializeFMUstate(c, mid, bytes, sz));
    ST("deSerializeFMUstate", fmi2DeSerializeFMUstate(c, bytes, sz, &back));
    ST("setFMUstate", fmi2SetFMUstate(c, back));
    t = (double)(n / 2) * h;
    {
      double t2 = 0.0;
      for (k = 0; k < n / 2; k++) t2 += h;
      t = t2;
    }
    for (k = n / 2; k < n; k++) {
      st = fmi2DoStep(c, t, h, 1);
      if (st > 1) {
        equal = 0;
        break;
      }
      t += h;
      fmi2GetReal(c, outs, n_out, y);
      if (memcmp(first_half + (size_t)k * n_out, y, n_out * sizeof(double))) equal = 0;
    }
    printf("rerun_equal %d\n", equal);
    {
      char garbage[300];
      for (j = 0; j < 300; j++) garbage[j] = (char)(j * 37 + 11);
      STR("deserialize_garbage", fmi2DeSerializeFMUstate(c, garbage, sizeof garbage, &junk));
      STR("deserialize_truncated", fmi2DeSerializeFMUstate(c, bytes, sz - 8, &junk));
      bytes[sz - 1] ^= 1;
      STR("deserialize_flipped", fmi2DeSerializeFMUstate(c, bytes, sz, &junk));
    }
    fmi2FreeFMUstate(c, &mid);
    fmi2FreeFMUstate(c, &back);
    /* 4. the end */
    ST("terminate", fmi2Terminate(c));
    STR("terminate_twice", fmi2Terminate(c));
    ST("doStep_after_terminate", fmi2DoStep(c, t, h, 1));
    fmi2FreeInstance(c);
    free(bytes);
    free(first_half);
    free(rerun);
  }
  printf("end\n");
  return 0;
}
