/* A minimal FMI 2.0 co-simulation host in C (a host that is not a Python program), for the tests.

   fmi2_host DIR MODEL_IDENTIFIER GUID H N OUT_VRS [VR=VALUE ...]

   DIR is an extracted FMU; the host dlopens DIR/binaries/linux64/MODEL_IDENTIFIER.so, instantiates
   with a logger that prints to stdout, runs setupExperiment (no stop time) -> enterInitializationMode
   -> the fmi2SetReal of each VR=VALUE -> exitInitializationMode -> N doSteps of size H (the
   communication point accumulated, t += H), printing
   after each step the outputs OUT_VRS (comma-separated value references) with %.17g, and frees the
   instance.  Every status is printed ("status <function> <code>").  After a status above
   fmi2Warning no more steps are taken, but one doStep is still tried (to show the FMU refuses it)
   and fmi2FreeInstance is called.  Exit code 0 when the host ran to its end (whatever the FMU
   answered), 2 on bad usage or when the binary cannot be loaded or instantiated. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char* fmi2String;
typedef int fmi2Status;
typedef struct {
  void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
  void* (*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void*);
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

#define SYM(T, NAME) T NAME = (T)dlsym(lib, #NAME); if (!NAME) { printf("missing %s\n", #NAME); return 2; }

int main(int argc, char** argv) {
  char path[4096], uri[4096];
  fmi2ValueReference outs[64], vr;
  size_t n_out = 0;
  double h, t = 0.0, value, y[64];
  long n;
  int i, failed = 0;
  fmi2Status st;
  void* lib;
  fmi2Component c;
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  char* list;
  char* tok;

  if (argc < 7) {
    fprintf(stderr, "usage: fmi2_host DIR MODEL_IDENTIFIER GUID H N OUT_VRS [VR=VALUE ...]\n");
    return 2;
  }
  h = atof(argv[4]);
  n = atol(argv[5]);
  list = strdup(argv[6]);
  for (tok = strtok(list, ","); tok && n_out < 64; tok = strtok(NULL, ",")) outs[n_out++] = (fmi2ValueReference)atol(tok);
  snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
  snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
  lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    printf("dlopen failed: %s\n", dlerror());
    return 2;
  }
  {
    typedef fmi2Component (*Inst)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions*, fmi2Boolean,
                                  fmi2Boolean);
    typedef fmi2Status (*Setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    typedef fmi2Status (*Plain)(fmi2Component);
    typedef fmi2Status (*RealIO)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*);
    typedef fmi2Status (*Step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    typedef void (*Free)(fmi2Component);
    SYM(Inst, fmi2Instantiate)
    SYM(Setup, fmi2SetupExperiment)
    SYM(Plain, fmi2EnterInitializationMode)
    SYM(Plain, fmi2ExitInitializationMode)
    SYM(RealIO, fmi2SetReal)
    SYM(RealIO, fmi2GetReal)
    SYM(Step, fmi2DoStep)
    SYM(Plain, fmi2Terminate)
    SYM(Free, fmi2FreeInstance)

    c = fmi2Instantiate("c_host", 1 /* fmi2CoSimulation */, argv[3], uri, &cb, 0, 1);
    if (!c) {
      printf("instantiate failed\n");
      return 2;
    }
    printf("status setupExperiment %d\n", fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    printf("status enterInitializationMode %d\n", fmi2EnterInitializationMode(c));
    for (i = 7; i < argc; i++) {
      if (sscanf(argv[i], "%u=%lf", &vr, &value) != 2) {
        fprintf(stderr, "bad VR=VALUE: %s\n", argv[i]);
        return 2;
      }
      st = fmi2SetReal(c, &vr, 1, &value);
      printf("status setReal %u %d\n", vr, st);
    }
    st = fmi2ExitInitializationMode(c);
    printf("status exitInitializationMode %d\n", st);
    failed = st > 1;
    for (i = 0; i < n && !failed; i++) {
      st = fmi2DoStep(c, t, h, 1);
      if (st > 1) {
        printf("status doStep %d at t=%.17g\n", st, t);
        failed = 1;
        break;
      }
      t += h;  /* accumulated, as most masters (and the fmpy loop of the tests) do */
      fmi2GetReal(c, outs, n_out, y);
      printf("out %.17g", t);
      for (size_t k = 0; k < n_out; k++) printf(" %.17g", y[k]);
      printf("\n");
    }
    if (failed) {
      st = fmi2DoStep(c, t, h, 1);
      printf("status doStep %d (after the failure)\n", st);
    } else {
      printf("status terminate %d\n", fmi2Terminate(c));
    }
    fmi2FreeInstance(c);
    printf("freed\n");
  }
  dlclose(lib);
  printf("done\n");
  fflush(stdout);
  free(list);
  return 0;
}
