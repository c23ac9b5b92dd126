/* A minimal FMI 3.0 co-simulation host in C, compiled in the tests against the standard's headers
   (fmpy/c-code/fmi3FunctionTypes.h): the FMI 3 counterpart of fmi2_host.c, with the same arguments
   and the same output, so that the two runs can be compared line by line.

   fmi3_host DIR MODEL_IDENTIFIER TOKEN H N OUT_VRS [VR=VALUE ...]

   DIR is an extracted FMU; the host dlopens DIR/binaries/x86_64-linux/MODEL_IDENTIFIER.so (built for
   win64 with MinGW-w64: LoadLibrary of DIR/binaries/x86_64-windows/MODEL_IDENTIFIER.dll),
   fmi3InstantiateCoSimulation (eventModeUsed and earlyReturnAllowed false) with a logger that prints
   to stdout, fmi3EnterInitializationMode (no stop time) -> the fmi3SetFloat64 of each VR=VALUE ->
   fmi3ExitInitializationMode -> N fmi3DoStep of size H (t += H), printing after each step the
   outputs OUT_VRS with %.17g ("out T Y1 Y2 ...") and checking the doStep flags (eventHandlingNeeded,
   terminateSimulation, earlyReturn false; lastSuccessfulTime = t + H), then frees the instance.
   Statuses are printed as "status <function> <code>".  Exit code 0 when the host ran to its end,
   2 on bad usage or when the binary cannot be loaded or instantiated, 3 when a doStep flag is wrong. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

#ifdef _WIN32
#include <windows.h>
#define LOAD(p) ((void *)LoadLibraryA(p))
#define SYMBOL(l, n) ((void *)GetProcAddress((HMODULE)(l), n))
#define UNLOAD(l) FreeLibrary((HMODULE)(l))
#define LOAD_ERROR() "LoadLibrary failed"
#define PLATFORM "x86_64-windows"
#define EXT "dll"
#define SEP "\\"
#else
#include <dlfcn.h>
#define LOAD(p) dlopen(p, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(l, n) dlsym(l, n)
#define UNLOAD(l) dlclose(l)
#define LOAD_ERROR() dlerror()
#define PLATFORM "x86_64-linux"
#define EXT "so"
#define SEP "/"
#endif

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
  (void)env;
  printf("log %d %s: %s\n", (int)status, category ? category : "", message ? message : "");
  fflush(stdout);
}

#define SYM(NAME) NAME##TYPE* NAME = (NAME##TYPE*)SYMBOL(lib, #NAME); if (!NAME) { printf("missing %s\n", #NAME); return 2; }

int main(int argc, char** argv) {
  char path[4096], res[4096];
  fmi3ValueReference outs[64], vr;
  size_t n_out = 0, k;
  double h, t = 0.0, value, y[64];
  long n, i;
  int failed = 0, bad_flags = 0;
  fmi3Status st;
  void* lib;
  fmi3Instance c;
  char* list;
  char* tok;

  if (argc < 7) {
    fprintf(stderr, "usage: fmi3_host DIR MODEL_IDENTIFIER TOKEN H N OUT_VRS [VR=VALUE ...]\n");
    return 2;
  }
  h = atof(argv[4]);
  n = atol(argv[5]);
  list = strdup(argv[6]);
  for (tok = strtok(list, ","); tok && n_out < 64; tok = strtok(NULL, ",")) outs[n_out++] = (fmi3ValueReference)atol(tok);
  snprintf(path, sizeof path, "%s" SEP "binaries" SEP PLATFORM SEP "%s." EXT, argv[1], argv[2]);
  snprintf(res, sizeof res, "%s" SEP "resources" SEP, argv[1]);
  lib = LOAD(path);
  if (!lib) {
    printf("loading %s failed: %s\n", path, LOAD_ERROR());
    return 2;
  }
  {
    SYM(fmi3GetVersion)
    SYM(fmi3InstantiateCoSimulation)
    SYM(fmi3EnterInitializationMode)
    SYM(fmi3ExitInitializationMode)
    SYM(fmi3SetFloat64)
    SYM(fmi3GetFloat64)
    SYM(fmi3DoStep)
    SYM(fmi3Terminate)
    SYM(fmi3FreeInstance)

    printf("version %s\n", fmi3GetVersion());
    c = fmi3InstantiateCoSimulation("c_host", argv[3], res, fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
                                    logger, NULL);
    if (!c) {
      printf("instantiate failed\n");
      return 2;
    }
    printf("status enterInitializationMode %d\n", (int)fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    for (i = 7; i < argc; i++) {
      if (sscanf(argv[i], "%u=%lf", &vr, &value) != 2) {
        fprintf(stderr, "bad VR=VALUE: %s\n", argv[i]);
        return 2;
      }
      st = fmi3SetFloat64(c, &vr, 1, &value, 1);
      printf("status setReal %u %d\n", vr, (int)st);
    }
    st = fmi3ExitInitializationMode(c);
    printf("status exitInitializationMode %d\n", (int)st);
    failed = st > fmi3Warning;
    for (i = 0; i < n && !failed; i++) {
      fmi3Boolean ev = fmi3True, term = fmi3True, early = fmi3True;
      fmi3Float64 last = -1.0;
      st = fmi3DoStep(c, t, h, fmi3True, &ev, &term, &early, &last);
      if (st > fmi3Warning) {
        printf("status doStep %d at t=%.17g\n", (int)st, t);
        failed = 1;
        break;
      }
      if (ev || term || early || last != t + h) {
        printf("bad doStep flags at t=%.17g: eventHandlingNeeded %d terminateSimulation %d earlyReturn %d "
               "lastSuccessfulTime %.17g\n", t, ev, term, early, last);
        bad_flags = 1;
      }
      t += h;
      fmi3GetFloat64(c, outs, n_out, y, n_out);
      printf("out %.17g", t);
      for (k = 0; k < n_out; k++) printf(" %.17g", y[k]);
      printf("\n");
    }
    if (!failed) printf("status terminate %d\n", (int)fmi3Terminate(c));
    fmi3FreeInstance(c);
    printf("freed\n");
  }
  UNLOAD(lib);
  printf("done\n");
  fflush(stdout);
  free(list);
  return bad_flags ? 3 : 0;
}
