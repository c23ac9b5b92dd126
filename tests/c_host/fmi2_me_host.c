/* A minimal FMI 2.0 Model Exchange host in C (no Python), for tests/test_model_exchange.py.

   fmi2_me_host run  DIR MID GUID NX NZ T_END H OUT_VRS [VR=VALUE ...]
       Instantiates the ME FMU (DIR: extracted FMU; binaries/linux64/MID.so), sets VR=VALUE in
       initialization mode, runs the event iteration, then integrates the states itself with the
       classical Runge-Kutta method of fixed step H up to T_END, locating state events (a sign change
       of an event indicator over a step) by bisection to 1e-13 s and honouring time events
       (nextEventTime).  Prints "out t v1 v2 ..." (OUT_VRS, comma-separated) after every step and
       "event t" at every event; every status above fmi2OK is printed as "status FUNCTION CODE".
   fmi2_me_host fuzz DIR MID GUID NX NZ SEED NCALLS IN_VR LOCAL_VR OUT_VR
       A seeded random sequence of NCALLS Model Exchange calls, in and out of order, with valid and
       invalid arguments.  The expected status of every call comes from the table of FMI 2.0.4
       sec. 3.2.3 written here (not from the FMU's guard): a call not allowed in the current state,
       or with an invalid argument (NaN time or state, wrong array length, a local variable or NaN
       set), must be fmi2Error, and must change nothing: the serialized FMU state after it equals the
       one before byte for byte except the FMI state field and the checksum; an allowed call with
       valid arguments must be fmi2OK (after fmi2OK no value is NaN).  IN_VR is a Real input set to
       values in [0.5, 2] (the towing speed), LOCAL_VR a state variable, OUT_VR a Real output.
       Prints "fuzz calls N wrong W changed C nan X" and the first few problems.
   run3 / fuzz3 (same arguments): the same against an FMI 3.0 Model Exchange FMU
       (binaries/x86_64-linux/MID.so, fmi3InstantiateModelExchange; the host's FMI 2 calls are mapped
       onto the fmi3 functions: fmi3EnterInitializationMode(start 0, stop T_END) for fmi2SetupExperiment +
       fmi2EnterInitializationMode, fmi3UpdateDiscreteStates for fmi2NewDiscreteStates, fmi3Get/SetFloat64,
       fmi3GetContinuousStateDerivatives, ...).  The fuzzer's table is the same: for the calls it makes,
       FMI 3.0's Model Exchange state machine (sec. 3.2) allows them in the same states as FMI 2.0's
       (fmi2SetupExperiment has no FMI 3 counterpart and is not called). */
#include <stdbool.h>
#include <stdint.h>
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status;
typedef struct {
  void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
  void *(*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void *);
  void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
  fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
  fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
      valuesOfContinuousStatesChanged, nextEventTimeDefined;
  fmi2Real nextEventTime;
} fmi2EventInfo;

static int quiet = 0;
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
  va_list ap;
  (void)env;
  if (quiet) return;
  printf("log %s %d %s: ", name ? name : "", status, category ? category : "");
  va_start(ap, message);
  vprintf(message, ap);
  va_end(ap);
  printf("\n");
}

typedef fmi2Component (*Inst_t)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean,
                                fmi2Boolean);
typedef fmi2Status (*C_t)(fmi2Component);
typedef fmi2Status (*Setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*RealV_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetRealV_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*Arr_t)(fmi2Component, fmi2Real *, size_t);
typedef fmi2Status (*CArr_t)(fmi2Component, const fmi2Real *, size_t);
typedef fmi2Status (*Time_t)(fmi2Component, fmi2Real);
typedef fmi2Status (*NDS_t)(fmi2Component, fmi2EventInfo *);
typedef fmi2Status (*CIS_t)(fmi2Component, fmi2Boolean, fmi2Boolean *, fmi2Boolean *);
typedef fmi2Status (*GetS_t)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetS_t)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeS_t)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SizeS_t)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*SerS_t)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*Free_t)(fmi2Component);

static struct {
  Inst_t inst;
  Free_t free_inst;
  Setup_t setup;
  C_t enter_init, exit_init, terminate, reset, enter_event, enter_ct;
  RealV_t get_real;
  SetRealV_t set_real;
  Arr_t get_der, get_z, get_x, get_nom;
  CArr_t set_x;
  Time_t set_time;
  NDS_t nds;
  CIS_t cis;
  GetS_t get_state;
  SetS_t set_state;
  FreeS_t free_state;
  SizeS_t state_size;
  SerS_t serialize;
  DoStep_t do_step;
} F;

/* ---- FMI 3.0: the fmi3 functions behind the FMI 2 signatures of F ------------------------------------ */
static int fmi3 = 0;
static double t_stop3 = 0.0;
static struct {
  void *(*inst)(const char *, const char *, const char *, bool, bool, void *,
                void (*)(void *, int, const char *, const char *));
  void (*free_inst)(void *);
  int (*enter_init)(void *, bool, double, double, bool, double);
  int (*get_f64)(void *, const unsigned *, size_t, double *, size_t);
  int (*set_f64)(void *, const unsigned *, size_t, const double *, size_t);
  int (*update)(void *, bool *, bool *, bool *, bool *, bool *, double *);
  int (*cis)(void *, bool, bool *, bool *);
  int (*do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);
} G;

static void logger3(void *env, int status, const char *category, const char *message) {
  (void)env;
  if (!quiet) printf("log me_host %d %s: %s\n", status, category ? category : "", message ? message : "");
}
static fmi2Component a_inst(fmi2String name, int type, fmi2String guid, fmi2String uri, const fmi2CallbackFunctions *cb,
                            fmi2Boolean visible, fmi2Boolean logging) {
  (void)type; (void)cb;
  return G.inst(name, guid, uri, visible != 0, logging != 0, NULL, logger3);
}
static fmi2Status a_setup(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real stop) {
  (void)c; (void)td; (void)tol; (void)t0;
  t_stop3 = sd ? stop : 0.0;
  return 0;
}
static fmi2Status a_enter_init(fmi2Component c) { return G.enter_init(c, false, 0.0, 0.0, t_stop3 > 0, t_stop3); }
static fmi2Status a_get_real(fmi2Component c, const fmi2ValueReference *vr, size_t n, fmi2Real *v) {
  return G.get_f64(c, vr, n, v, n);
}
static fmi2Status a_set_real(fmi2Component c, const fmi2ValueReference *vr, size_t n, const fmi2Real *v) {
  return G.set_f64(c, vr, n, v, n);
}
static fmi2Status a_nds(fmi2Component c, fmi2EventInfo *ei) {
  bool a = 0, b = 0, d = 0, e = 0, f = 0;
  double t = 0.0;
  int st;
  if (!ei) return G.update(c, NULL, NULL, NULL, NULL, NULL, NULL);
  st = G.update(c, &a, &b, &d, &e, &f, &t);
  ei->newDiscreteStatesNeeded = a;
  ei->terminateSimulation = b;
  ei->nominalsOfContinuousStatesChanged = d;
  ei->valuesOfContinuousStatesChanged = e;
  ei->nextEventTimeDefined = f;
  ei->nextEventTime = t;
  return st;
}
static fmi2Status a_cis(fmi2Component c, fmi2Boolean no, fmi2Boolean *enter, fmi2Boolean *term) {
  bool a = 0, b = 0;
  int st = G.cis(c, no != 0, &a, &b);
  *enter = a;
  *term = b;
  return st;
}
static fmi2Status a_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no) {
  bool a, b, e;
  double last;
  return G.do_step(c, t, h, no != 0, &a, &b, &e, &last);
}

static int load3(const char *dir, const char *mid) {
  char path[4096];
  void *lib;
  snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, mid);
  lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    printf("dlopen failed: %s\n", dlerror());
    return 1;
  }
#define L3(dst, name) if (!(*(void **)&(dst) = dlsym(lib, name))) { printf("missing %s\n", name); return 1; }
  L3(G.inst, "fmi3InstantiateModelExchange") L3(G.free_inst, "fmi3FreeInstance")
  L3(G.enter_init, "fmi3EnterInitializationMode") L3(G.get_f64, "fmi3GetFloat64") L3(G.set_f64, "fmi3SetFloat64")
  L3(G.update, "fmi3UpdateDiscreteStates") L3(G.cis, "fmi3CompletedIntegratorStep") L3(G.do_step, "fmi3DoStep")
  L3(F.exit_init, "fmi3ExitInitializationMode") L3(F.terminate, "fmi3Terminate") L3(F.reset, "fmi3Reset")
  L3(F.enter_event, "fmi3EnterEventMode") L3(F.enter_ct, "fmi3EnterContinuousTimeMode")
  L3(F.get_der, "fmi3GetContinuousStateDerivatives") L3(F.get_z, "fmi3GetEventIndicators")
  L3(F.get_x, "fmi3GetContinuousStates") L3(F.get_nom, "fmi3GetNominalsOfContinuousStates")
  L3(F.set_x, "fmi3SetContinuousStates") L3(F.set_time, "fmi3SetTime") L3(F.get_state, "fmi3GetFMUState")
  L3(F.set_state, "fmi3SetFMUState") L3(F.free_state, "fmi3FreeFMUState")
  L3(F.state_size, "fmi3SerializedFMUStateSize") L3(F.serialize, "fmi3SerializeFMUState")
#undef L3
  F.inst = a_inst;
  F.free_inst = (Free_t)G.free_inst;
  F.setup = a_setup;
  F.enter_init = a_enter_init;
  F.get_real = a_get_real;
  F.set_real = a_set_real;
  F.nds = a_nds;
  F.cis = a_cis;
  F.do_step = a_do_step;
  fmi3 = 1;
  return 0;
}

static int load(const char *dir, const char *mid) {
  char path[4096];
  void *lib;
  snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, mid);
  lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    printf("dlopen failed: %s\n", dlerror());
    return 1;
  }
#define L(field, T, name) if (!(F.field = (T)dlsym(lib, name))) { printf("missing %s\n", name); return 1; }
  L(inst, Inst_t, "fmi2Instantiate") L(free_inst, Free_t, "fmi2FreeInstance") L(setup, Setup_t, "fmi2SetupExperiment")
  L(enter_init, C_t, "fmi2EnterInitializationMode") L(exit_init, C_t, "fmi2ExitInitializationMode")
  L(terminate, C_t, "fmi2Terminate") L(reset, C_t, "fmi2Reset") L(enter_event, C_t, "fmi2EnterEventMode")
  L(enter_ct, C_t, "fmi2EnterContinuousTimeMode") L(get_real, RealV_t, "fmi2GetReal")
  L(set_real, SetRealV_t, "fmi2SetReal") L(get_der, Arr_t, "fmi2GetDerivatives")
  L(get_z, Arr_t, "fmi2GetEventIndicators") L(get_x, Arr_t, "fmi2GetContinuousStates")
  L(get_nom, Arr_t, "fmi2GetNominalsOfContinuousStates") L(set_x, CArr_t, "fmi2SetContinuousStates")
  L(set_time, Time_t, "fmi2SetTime") L(nds, NDS_t, "fmi2NewDiscreteStates") L(cis, CIS_t, "fmi2CompletedIntegratorStep")
  L(get_state, GetS_t, "fmi2GetFMUstate") L(set_state, SetS_t, "fmi2SetFMUstate") L(free_state, FreeS_t, "fmi2FreeFMUstate")
  L(state_size, SizeS_t, "fmi2SerializedFMUstateSize") L(serialize, SerS_t, "fmi2SerializeFMUstate")
  L(do_step, DoStep_t, "fmi2DoStep")
#undef L
  return 0;
}

static int check(const char *fn, fmi2Status st) {
  if (st != 0) printf("status %s %d\n", fn, st);
  return st > 1;
}

#define MAXN 64
static int nx, nz;

/* the derivatives at (t, x) */
static int deriv(fmi2Component c, double t, const double *x, double *dx) {
  if (check("fmi2SetTime", F.set_time(c, t))) return 1;
  if (check("fmi2SetContinuousStates", F.set_x(c, x, (size_t)nx))) return 1;
  return check("fmi2GetDerivatives", F.get_der(c, dx, (size_t)nx));
}

static int rk4(fmi2Component c, double t, const double *x, double h, double *out) {
  double k1[MAXN], k2[MAXN], k3[MAXN], k4[MAXN], y[MAXN];
  int i;
  if (deriv(c, t, x, k1)) return 1;
  for (i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k1[i];
  if (deriv(c, t + 0.5 * h, y, k2)) return 1;
  for (i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k2[i];
  if (deriv(c, t + 0.5 * h, y, k3)) return 1;
  for (i = 0; i < nx; i++) y[i] = x[i] + h * k3[i];
  if (deriv(c, t + h, y, k4)) return 1;
  for (i = 0; i < nx; i++) out[i] = x[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  return 0;
}

static int indicators(fmi2Component c, double t, const double *x, double *z) {
  if (check("fmi2SetTime", F.set_time(c, t))) return 1;
  if (check("fmi2SetContinuousStates", F.set_x(c, x, (size_t)nx))) return 1;
  return check("fmi2GetEventIndicators", F.get_z(c, z, (size_t)nz));
}

static int crossed(const double *z0, const double *z1) {
  int i;
  for (i = 0; i < nz; i++)
    if ((z0[i] > 0) != (z1[i] > 0)) return 1;
  return 0;
}

static int event_iteration(fmi2Component c, fmi2EventInfo *ei) {
  int k;
  for (k = 0; k < 100; k++) {
    if (check("fmi2NewDiscreteStates", F.nds(c, ei))) return 1;
    if (!ei->newDiscreteStatesNeeded) return 0;
  }
  printf("event iteration did not converge\n");
  return 1;
}

static int run(int argc, char **argv) {
  char uri[4096], *list, *tok;
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c;
  fmi2ValueReference outs[MAXN];
  size_t n_out = 0;
  double t_end = atof(argv[7]), h = atof(argv[8]), t = 0.0, x[MAXN], x1[MAXN], z0[MAXN], z1[MAXN], y[MAXN];
  fmi2EventInfo ei;
  int i;
  list = strdup(argv[9]);
  for (tok = strtok(list, ","); tok && n_out < MAXN; tok = strtok(NULL, ",")) outs[n_out++] = (fmi2ValueReference)atol(tok);
  snprintf(uri, sizeof uri, "file://%s/resources", argv[2]);
  c = F.inst("me_host", 0 /* fmi2ModelExchange */, argv[4], uri, &cb, 0, 1);
  if (!c) {
    printf("instantiate failed\n");
    return 2;
  }
  if (check("fmi2SetupExperiment", F.setup(c, 0, 0.0, 0.0, 1, t_end))) return 1;
  if (check("fmi2EnterInitializationMode", F.enter_init(c))) return 1;
  for (i = 10; i < argc; i++) {
    fmi2ValueReference vr = (fmi2ValueReference)atol(argv[i]);
    double v = atof(strchr(argv[i], '=') + 1);
    if (check("fmi2SetReal", F.set_real(c, &vr, 1, &v))) return 1;
  }
  if (check("fmi2ExitInitializationMode", F.exit_init(c))) return 1;
  if (event_iteration(c, &ei)) return 1;
  if (check("fmi2EnterContinuousTimeMode", F.enter_ct(c))) return 1;
  if (check("fmi2GetContinuousStates", F.get_x(c, x, (size_t)nx))) return 1;
  if (nz && indicators(c, t, x, z0)) return 1;
  while (t < t_end - 1e-12) {
    double step = fmin(h, t_end - t), t1;
    int time_event = 0;
    fmi2Boolean enter = 0, term = 0;
    if (ei.nextEventTimeDefined && ei.nextEventTime > t && ei.nextEventTime <= t + step) {
      step = ei.nextEventTime - t;
      time_event = 1;
    }
    t1 = t + step;
    if (rk4(c, t, x, step, x1)) return 1;
    if (nz && indicators(c, t1, x1, z1)) return 1;
    if (nz && crossed(z0, z1)) { /* bisection on the step length: the first sign change */
      double lo = 0.0, hi = step, xm[MAXN], zm[MAXN];
      while (hi - lo > 1e-13) {
        double mid = 0.5 * (lo + hi);
        if (rk4(c, t, x, mid, xm) || indicators(c, t + mid, xm, zm)) return 1;
        if (crossed(z0, zm)) hi = mid;
        else lo = mid;
      }
      if (rk4(c, t, x, hi, x1)) return 1;
      t1 = t + hi;
      time_event = 1; /* a state event: event mode below */
    }
    t = t1;
    memcpy(x, x1, sizeof(double) * (size_t)nx);
    if (check("fmi2SetTime", F.set_time(c, t)) || check("fmi2SetContinuousStates", F.set_x(c, x, (size_t)nx)))
      return 1;
    if (check("fmi2CompletedIntegratorStep", F.cis(c, 1, &enter, &term))) return 1;
    if (time_event || enter) {
      if (check("fmi2EnterEventMode", F.enter_event(c))) return 1;
      if (event_iteration(c, &ei)) return 1;
      if (check("fmi2EnterContinuousTimeMode", F.enter_ct(c))) return 1;
      if (check("fmi2GetContinuousStates", F.get_x(c, x, (size_t)nx))) return 1;
      printf("event %.17g\n", t);
    }
    if (nz && indicators(c, t, x, z0)) return 1;
    if (check("fmi2GetReal", F.get_real(c, outs, n_out, y))) return 1;
    printf("out %.17g", t);
    for (i = 0; i < (int)n_out; i++) printf(" %.17g", y[i]);
    printf("\n");
  }
  check("fmi2Terminate", F.terminate(c));
  F.free_inst(c);
  printf("done\n");
  return 0;
}

/* ---- fuzz ---------------------------------------------------------------------------------------- */
enum { SI, SN, SV, SC, ST, SE };
#define B(s) (1u << (s))
#define ANY (B(SI) | B(SN) | B(SV) | B(SC) | B(ST) | B(SE))
#define GETS (B(SN) | B(SV) | B(SC) | B(ST) | B(SE))
static const char *NAMES[] = {"Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated",
                              "Error"};

static unsigned long long rng = 88172645463325252ULL;
static unsigned rnd(unsigned n) {
  rng ^= rng << 13;
  rng ^= rng >> 7;
  rng ^= rng << 17;
  return (unsigned)(rng % n);
}

static unsigned char *ser(fmi2Component c, size_t *n) {
  fmi2FMUstate s = NULL;
  unsigned char *buf;
  buf = NULL;
  if (F.get_state(c, &s) == 0 && F.state_size(c, s, n) == 0) {
    buf = (unsigned char *)malloc(*n);
    if (buf && F.serialize(c, s, (fmi2Byte *)buf, *n) != 0) {
      free(buf);
      buf = NULL;
    }
  }
  if (s) F.free_state(c, &s);
  return buf;
}

static int fuzz(char **argv) {
  char uri[4096];
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c;
  unsigned seed = (unsigned)atol(argv[7]), ncalls = (unsigned)atol(argv[8]), k;
  fmi2ValueReference in_vr = (fmi2ValueReference)atol(argv[9]), local_vr = (fmi2ValueReference)atol(argv[10]),
                     out_vr = (fmi2ValueReference)atol(argv[11]);
  int st = SI, saved_st = -1, wrong = 0, changed = 0, nan_ok = 0, reported = 0, i, n_ok = 0, n_err = 0;
  fmi2FMUstate saved = NULL;
  double xs[MAXN], buf[MAXN + 4], v, t = 0.0;
  fmi2EventInfo ei;
  quiet = 1;
  rng += seed * 2654435761ULL;
  snprintf(uri, sizeof uri, "file://%s/resources", argv[2]);
  c = F.inst("fuzz", 0, argv[4], uri, &cb, 0, 0);
  if (!c) {
    printf("instantiate failed\n");
    return 2;
  }
  for (i = 0; i < nx; i++) xs[i] = 0.0;
  for (k = 0; k < ncalls; k++) {
    unsigned call = rnd(26), allowed = 0, ok_next;
    int valid = 1, status, got_values = 0, nvals = 0;
    size_t n0 = 0, n1 = 0;
    unsigned char *before = ser(c, &n0), *after;
    const char *name = "?";
    ok_next = (unsigned)st;
    if (fmi3 && call == 0) { /* no fmi3SetupExperiment */
      free(before);
      continue;
    }
    switch (call) {
      case 0: name = "setupExperiment"; allowed = B(SI);
        status = F.setup(c, 0, 0.0, 0.0, 0, 0.0); break;
      case 1: name = "enterInitializationMode"; allowed = B(SI); ok_next = SN;
        status = F.enter_init(c); break;
      case 2: name = "exitInitializationMode"; allowed = B(SN); ok_next = SV;
        status = F.exit_init(c); break;
      case 3: name = "terminate"; allowed = B(SV) | B(SC); ok_next = ST;
        status = F.terminate(c); break;
      case 4: name = "reset"; allowed = ANY; ok_next = SI;
        status = F.reset(c); break;
      case 5: name = "getReal(output)"; allowed = GETS;
        status = F.get_real(c, &out_vr, 1, buf); got_values = 1; nvals = 1; break;
      case 6: name = "setReal(input)"; allowed = B(SI) | B(SN) | B(SV) | B(SC);
        v = 0.5 + 1.5 * rnd(1000) / 1000.0; status = F.set_real(c, &in_vr, 1, &v); break;
      case 7: name = "setReal(state variable)"; allowed = 0; valid = 0;
        v = 0.1; status = F.set_real(c, &local_vr, 1, &v); break;
      case 8: name = "enterEventMode"; allowed = B(SV) | B(SC); ok_next = SV;
        status = F.enter_event(c); break;
      case 9: name = "newDiscreteStates"; allowed = B(SV);
        status = F.nds(c, &ei); break;
      case 10: name = "enterContinuousTimeMode"; allowed = B(SV); ok_next = SC;
        status = F.enter_ct(c); break;
      case 11: {
        fmi2Boolean a, b;
        name = "completedIntegratorStep"; allowed = B(SC);
        status = F.cis(c, 1, &a, &b); break;
      }
      case 12: name = "setTime"; allowed = B(SV) | B(SC);
        t += 1e-3 * rnd(10); status = F.set_time(c, t); break;
      case 13: name = "setTime(NaN)"; allowed = 0; valid = 0;
        status = F.set_time(c, NAN); break;
      case 14: name = "setContinuousStates"; allowed = B(SC);
        for (i = 0; i < nx; i++) buf[i] = xs[i] + 1e-3 * ((double)rnd(2001) - 1000.0) / 1000.0;
        status = F.set_x(c, buf, (size_t)nx); break;
      case 15: name = "setContinuousStates(NaN)"; allowed = 0; valid = 0;
        for (i = 0; i < nx; i++) buf[i] = i == nx - 1 ? NAN : xs[i];
        status = F.set_x(c, buf, (size_t)nx); break;
      case 16: name = "setContinuousStates(wrong nx)"; allowed = 0; valid = 0;
        for (i = 0; i <= nx; i++) buf[i] = 0.0;
        status = F.set_x(c, buf, (size_t)nx + 1); break;
      case 17: name = "getDerivatives"; allowed = GETS;
        status = F.get_der(c, buf, (size_t)nx); got_values = 1; nvals = nx; break;
      case 18: name = "getEventIndicators"; allowed = GETS;
        status = F.get_z(c, buf, (size_t)nz); got_values = 1; nvals = nz; break;
      case 19: name = "getContinuousStates"; allowed = GETS;
        status = F.get_x(c, buf, (size_t)nx); got_values = 1; nvals = nx; break;
      case 20: name = "getNominalsOfContinuousStates"; allowed = ANY;
        status = F.get_nom(c, buf, (size_t)nx); got_values = 1; nvals = nx; break;
      case 21: name = "getDerivatives(wrong nx)"; allowed = 0; valid = 0;
        status = F.get_der(c, buf, (size_t)nx + 1); break;
      case 22: name = "doStep"; allowed = 0; valid = 0;
        status = F.do_step(c, t, 1e-3, 1); break;
      case 23: name = "setFMUstate"; allowed = saved ? ANY : 0; valid = saved != NULL;
        if (saved_st >= 0) ok_next = (unsigned)saved_st;
        status = saved ? F.set_state(c, saved) : -1; break;
      case 24: name = "getFMUstate"; allowed = ANY;
        status = F.get_state(c, &saved); if (status == 0) saved_st = st; break;
      default: name = "setReal(input NaN)"; allowed = 0; valid = 0;
        v = NAN; status = F.set_real(c, &in_vr, 1, &v); break;
    }
    if (status == -1) { free(before); continue; }
    {
      int legal = valid && (allowed & B(st));
      int want = legal ? 0 : 3;
      if (status != want) {
        wrong++;
        if (reported++ < 5) printf("wrong: call %u %s in %s: status %d, expected %d\n", k, name, NAMES[st], status, want);
      }
      if (status == 0 && got_values)
        for (i = 0; i < nvals; i++)
          if (!isfinite(buf[i])) {
            nan_ok++;
            if (reported++ < 5) printf("nan: call %u %s in %s\n", k, name, NAMES[st]);
          }
      if (status == 0 && call == 19)
        for (i = 0; i < nx; i++) xs[i] = buf[i];
      if (status == 3 && before) { /* nothing changed but the FMI state (payload offset 0) and the checksum */
        after = ser(c, &n1);
        if (!after || n1 != n0 || memcmp(before, after, 120) || memcmp(before + 132, after + 132, n0 - 132)) {
          changed++;
          if (reported++ < 5) printf("changed: call %u %s in %s\n", k, name, NAMES[st]);
        }
        free(after);
      }
      n_ok += status == 0;
      n_err += status == 3;
      if (status == 0) st = (int)ok_next;
      else if (status == 3) st = SE;
    }
    free(before);
  }
  F.free_inst(c);
  printf("fuzz calls %u ok %d error %d wrong %d changed %d nan %d\n", ncalls, n_ok, n_err, wrong, changed, nan_ok);
  return 0;
}

int main(int argc, char **argv) {
  int v3 = argc > 1 && (!strcmp(argv[1], "run3") || !strcmp(argv[1], "fuzz3"));
  if (argc >= 10 && (!strcmp(argv[1], "run") || !strcmp(argv[1], "run3"))) {
    nx = atoi(argv[5]);
    nz = atoi(argv[6]);
    if (nx > MAXN || nz > MAXN || (v3 ? load3(argv[2], argv[3]) : load(argv[2], argv[3]))) return 2;
    return run(argc, argv);
  }
  if (argc >= 12 && (!strcmp(argv[1], "fuzz") || !strcmp(argv[1], "fuzz3"))) {
    nx = atoi(argv[5]);
    nz = atoi(argv[6]);
    if (nx > MAXN || nz > MAXN || (v3 ? load3(argv[2], argv[3]) : load(argv[2], argv[3]))) return 2;
    return fuzz(argv);
  }
  fprintf(stderr, "usage: fmi2_me_host run|run3 DIR MID GUID NX NZ T_END H OUT_VRS [VR=VALUE ...]\n"
                  "       fmi2_me_host fuzz|fuzz3 DIR MID GUID NX NZ SEED NCALLS IN_VR LOCAL_VR OUT_VR\n");
  return 2;
}
