/* King-pin vehicle as a hand-written FMI 2.0 co-simulation FMU in C (issue 10 sec. 5 (a)).
 *
 * The towing vehicle with a laterally compliant king pin of shimmy_fmu/harness/vehicles.py
 * (kingpin_vehicle_model; the equations are derived in that module's docstring):
 *     m y_A'' = -k y_A - d y_A' + Fy cos(psi),   I_A psi'' = -l Fy + Mz,   v' = a_x
 * outputs the wheel-carrier kinematics vx = v + l Om sin psi, y = y_A - l sin psi,
 * vy = y_A' - l Om cos psi, yaw = psi, yaw_rate = Om.  Inputs are held over a communication step;
 * the step is cut into ceil(h / dt_max) classical Runge-Kutta sub-steps.
 * Variables and value references: see VR_* below; the modelDescription.xml is generated from the
 * same table by examples/vehicles/kingpin_c.py.  Compiled with the FMI 2.0 headers fmpy ships.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { VR_FY, VR_MZ, VR_YA, VR_WA, VR_PSI, VR_OM, VR_V, VR_VX, VR_Y, VR_VY, VR_YAW, VR_YAWRATE,
       VR_M, VR_K, VR_D, VR_IA, VR_L, VR_AX, VR_YA0, VR_WA0, VR_PSI0, VR_OM0, VR_V0, VR_DTMAX, NVR };
#define FIRST_OUT VR_YA
#define FIRST_PAR VR_M
static const char *NAMES[NVR] = {"Fy", "Mz", "y_A", "w_A", "psi", "Omega", "v", "vx", "y", "vy", "yaw",
    "yaw_rate", "m", "k", "d", "I_A", "l", "a_x", "y_A_0", "w_A_0", "psi_0", "Omega_0", "v_0", "dt_max"};
static const double START[NVR] = {0, 0, 0, 0, 0, 0, 10, 10, 0, 0, 0, 0,
    2.0, 2.0e4, 20.0, 0.2, 0.21, 0.0, 0, 0, 0, 0, 10.0, 1e-5};

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } mstate;

typedef struct {            /* everything that determines the future: memcpy is the FMU state */
    double r[NVR];
    double x[5];            /* y_A, w_A, psi, Omega, v */
    double t;
    int st;
} core;

typedef struct {
    core c;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
} inst;

#define MAGIC "KPVEHIC1"

static void logm(inst *s, fmi2Status status, const char *msg) {
    /* the message is the format, with every '%' doubled: hosts that do not format their
       arguments (several Python hosts) then still show the full text */
    char fmt[600];
    size_t j = 0;
    for (size_t i = 0; msg[i] && j + 2 < sizeof fmt; i++) {
        if (msg[i] == '%') fmt[j++] = '%';
        fmt[j++] = msg[i];
    }
    fmt[j] = 0;
    if (s && s->cb.logger)
        s->cb.logger(s->cb.componentEnvironment, s->name, status, status == fmi2OK ? "logAll" : "logStatusError", fmt);
}

static fmi2Status refuse(inst *s, const char *fn) {
    char buf[256];
    snprintf(buf, sizeof buf, "%s is not allowed in state %d (0 instantiated, 1 initialization, 2 step, "
             "3 terminated, 4 error)", fn, s->c.st);
    logm(s, fmi2Error, buf);
    return fmi2Error;
}

static void rhs(const double *r, const double *x, double *dx) {
    double Fy = r[VR_FY], Mz = r[VR_MZ];
#ifdef RIGID_KINGPIN
    /* the rigid king pin (k -> infinity): the pin stays where it starts (y_A_0 = w_A_0 = 0), the
       caster of Stepan 1998 Sec. 4; built by kingpin_c.build_kingpin_c(rigid=True) */
    dx[0] = 0.0;
    dx[1] = 0.0;
#else
    dx[0] = x[1];
    dx[1] = (-r[VR_K] * x[0] - r[VR_D] * x[1] + Fy * cos(x[2])) / r[VR_M];
#endif
    dx[2] = x[3];
    dx[3] = (-r[VR_L] * Fy + Mz) / r[VR_IA];
    dx[4] = r[VR_AX];
}

static void outputs(core *c) {
    const double *x = c->x;
    double l = c->r[VR_L];
    c->r[VR_YA] = x[0]; c->r[VR_WA] = x[1]; c->r[VR_PSI] = x[2]; c->r[VR_OM] = x[3]; c->r[VR_V] = x[4];
    c->r[VR_VX] = x[4] + l * x[3] * sin(x[2]);
    c->r[VR_Y] = x[0] - l * sin(x[2]);
    c->r[VR_VY] = x[1] - l * x[3] * cos(x[2]);
    c->r[VR_YAW] = x[2];
    c->r[VR_YAWRATE] = x[3];
}

static const char *check(const core *c) {
    static char buf[200];
    const double *r = c->r;
    const int pos[] = {VR_M, VR_IA, VR_L, VR_DTMAX}, nonneg[] = {VR_K, VR_D};
    for (int i = FIRST_PAR; i < NVR; i++)
        if (!isfinite(r[i])) { snprintf(buf, sizeof buf, "parameter '%s' = %g is not finite", NAMES[i], r[i]); return buf; }
    for (int i = 0; i < 4; i++)
        if (!(r[pos[i]] > 0)) {
            snprintf(buf, sizeof buf, "parameter '%s' = %g is outside (0, inf)", NAMES[pos[i]], r[pos[i]]); return buf; }
    for (int i = 0; i < 2; i++)
        if (!(r[nonneg[i]] >= 0)) {
            snprintf(buf, sizeof buf, "parameter '%s' = %g is outside [0, inf)", NAMES[nonneg[i]], r[nonneg[i]]); return buf; }
    return NULL;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((inst *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)location; (void)visible;
    if (type != fmi2CoSimulation || !cb || !guid || strcmp(guid, GUID) != 0) return NULL;
    inst *s = (inst *)calloc(1, sizeof(inst));
    if (!s) return NULL;
    s->cb = *cb;
    snprintf(s->name, sizeof s->name, "%s", name ? name : "kingpin");
    s->logging = logging;
    memcpy(s->c.r, START, sizeof START);
    s->c.st = ST_INSTANTIATED;
    return s;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real tstop) {
    inst *s = (inst *)c; (void)tolDef; (void)tol; (void)stopDef; (void)tstop;
    if (s->c.st != ST_INSTANTIATED) return refuse(s, "fmi2SetupExperiment");
    if (!isfinite(t0)) { logm(s, fmi2Error, "fmi2SetupExperiment: start time is not finite"); return fmi2Error; }
    s->c.t = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    inst *s = (inst *)c;
    if (s->c.st != ST_INSTANTIATED) return refuse(s, "fmi2EnterInitializationMode");
    s->c.st = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    inst *s = (inst *)c;
    if (s->c.st != ST_INIT) return refuse(s, "fmi2ExitInitializationMode");
    const char *bad = check(&s->c);
    if (bad) { logm(s, fmi2Error, bad); return fmi2Error; }   /* stays in initialization mode */
    s->c.x[0] = s->c.r[VR_YA0]; s->c.x[1] = s->c.r[VR_WA0]; s->c.x[2] = s->c.r[VR_PSI0];
    s->c.x[3] = s->c.r[VR_OM0]; s->c.x[4] = s->c.r[VR_V0];
    outputs(&s->c);
    s->c.st = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    inst *s = (inst *)c;
    if (s->c.st != ST_STEP && s->c.st != ST_ERROR) return refuse(s, "fmi2Terminate");
    s->c.st = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    inst *s = (inst *)c;
    memset(&s->c, 0, sizeof s->c);
    memcpy(s->c.r, START, sizeof START);
    s->c.st = ST_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    inst *s = (inst *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR) { logm(s, fmi2Error, "fmi2GetReal: value reference does not exist"); return fmi2Error; }
        value[i] = s->c.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    inst *s = (inst *)c;
    char buf[200];
    for (size_t i = 0; i < n; i++) {   /* check everything first: a refused call changes nothing */
        if (vr[i] >= NVR) { logm(s, fmi2Error, "fmi2SetReal: value reference does not exist"); return fmi2Error; }
        if (vr[i] >= FIRST_OUT && vr[i] < FIRST_PAR) {
            snprintf(buf, sizeof buf, "fmi2SetReal: '%s' is an output and cannot be set", NAMES[vr[i]]);
            logm(s, fmi2Error, buf); return fmi2Error; }
        if (vr[i] >= FIRST_PAR && s->c.st != ST_INSTANTIATED && s->c.st != ST_INIT) {
            snprintf(buf, sizeof buf, "fmi2SetReal: parameter '%s' (variability fixed) cannot be set after "
                     "initialization", NAMES[vr[i]]);
            logm(s, fmi2Error, buf); return fmi2Error; }
        if (!isfinite(value[i])) {
            snprintf(buf, sizeof buf, "fmi2SetReal: '%s' = %g is not finite", NAMES[vr[i]], value[i]);
            logm(s, fmi2Error, buf); return fmi2Error; }
    }
    for (size_t i = 0; i < n; i++) s->c.r[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2GetInteger: this FMU has no Integer variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2GetBoolean: this FMU has no Boolean variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2GetString: this FMU has no String variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2SetInteger: this FMU has no Integer variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2SetBoolean: this FMU has no Boolean variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; if (n) { logm((inst *)c, fmi2Error, "fmi2SetString: this FMU has no String variables"); return fmi2Error; } return fmi2OK; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    inst *s = (inst *)c;
    core *k = *state ? (core *)*state : (core *)malloc(sizeof(core));
    if (!k) { logm(s, fmi2Error, "fmi2GetFMUstate: out of memory"); return fmi2Error; }
    *k = s->c;
    *state = k;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    inst *s = (inst *)c;
    if (!state) { logm(s, fmi2Error, "fmi2SetFMUstate: no state given"); return fmi2Error; }
    s->c = *(core *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state) { free(*state); *state = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = 8 + sizeof(core);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte buf[], size_t size) {
    inst *s = (inst *)c;
    if (size < 8 + sizeof(core)) { logm(s, fmi2Error, "fmi2SerializeFMUstate: buffer too small"); return fmi2Error; }
    memcpy(buf, MAGIC, 8);
    memcpy(buf + 8, state, sizeof(core));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte buf[], size_t size, fmi2FMUstate *state) {
    inst *s = (inst *)c;
    core k;
    if (size != 8 + sizeof(core) || memcmp(buf, MAGIC, 8) != 0) {
        logm(s, fmi2Error, "fmi2DeSerializeFMUstate: not a state of this FMU (size or magic mismatch)");
        return fmi2Error; }
    memcpy(&k, buf + 8, sizeof k);
    for (int i = 0; i < NVR; i++) if (!isfinite(k.r[i])) {
        logm(s, fmi2Error, "fmi2DeSerializeFMUstate: the state holds non-finite values"); return fmi2Error; }
    for (int i = 0; i < 5; i++) if (!isfinite(k.x[i])) {
        logm(s, fmi2Error, "fmi2DeSerializeFMUstate: the state holds non-finite values"); return fmi2Error; }
    if (k.st < ST_INSTANTIATED || k.st > ST_ERROR || !isfinite(k.t)) {
        logm(s, fmi2Error, "fmi2DeSerializeFMUstate: the state is damaged"); return fmi2Error; }
    core *out = (core *)malloc(sizeof(core));
    if (!out) return fmi2Error;
    *out = k;
    *state = out;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    logm((inst *)c, fmi2Error, "fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative=false)");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logm((inst *)c, fmi2Error, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logm((inst *)c, fmi2Error, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    inst *s = (inst *)c;
    (void)noSetPrior;
    char buf[200];
    if (s->c.st != ST_STEP) return refuse(s, "fmi2DoStep");
    if (!(isfinite(h) && h > 0)) {
        snprintf(buf, sizeof buf, "fmi2DoStep: communication step %g must be a finite number > 0", h);
        logm(s, fmi2Error, buf); return fmi2Error; }
    if (fabs(t - s->c.t) > 1e-12 * fmax(1.0, fabs(s->c.t))) {
        snprintf(buf, sizeof buf, "fmi2DoStep at t=%.17g, but the FMU is at t=%.17g", t, s->c.t);
        logm(s, fmi2Error, buf); return fmi2Error; }
    double steps = ceil(h / s->c.r[VR_DTMAX] - 1e-9);
    if (steps > 1e7) {
        snprintf(buf, sizeof buf, "fmi2DoStep: step %g needs %g sub-steps of dt_max = %g (limit 1e7): take a "
                 "shorter communication step", h, steps, s->c.r[VR_DTMAX]);
        logm(s, fmi2Error, buf); return fmi2Error; }
    long n = steps < 1 ? 1 : (long)steps;
    double dt = h / n, x[5], k1[5], k2[5], k3[5], k4[5], y[5];
    memcpy(x, s->c.x, sizeof x);
    for (long j = 0; j < n; j++) {
        rhs(s->c.r, x, k1);
        for (int i = 0; i < 5; i++) y[i] = x[i] + 0.5 * dt * k1[i];
        rhs(s->c.r, y, k2);
        for (int i = 0; i < 5; i++) y[i] = x[i] + 0.5 * dt * k2[i];
        rhs(s->c.r, y, k3);
        for (int i = 0; i < 5; i++) y[i] = x[i] + dt * k3[i];
        rhs(s->c.r, y, k4);
        for (int i = 0; i < 5; i++) x[i] += dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
    for (int i = 0; i < 5; i++)
        if (!isfinite(x[i])) {   /* state unchanged: the step is refused */
            snprintf(buf, sizeof buf, "fmi2DoStep from t=%g: the state became non-finite (inputs Fy=%g, Mz=%g)",
                     t, s->c.r[VR_FY], s->c.r[VR_MZ]);
            logm(s, fmi2Error, buf); return fmi2Error; }
    memcpy(s->c.x, x, sizeof x);
    s->c.t = t + h;
    outputs(&s->c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { logm((inst *)c, fmi2Error, "fmi2CancelStep: steps are synchronous"); return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)c; (void)k; *v = fmi2OK; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k == fmi2LastSuccessfulTime) { *v = ((inst *)c)->c.t; return fmi2OK; } return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c; if (k == fmi2Terminated) { *v = fmi2False; return fmi2OK; } return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
