/* Unit test of fmu_build/c/fmi2_guard.h (compiled and run by tests/test_fmi2_guard.py).
   Expected answers are the FMI 2.0.4 specification's (sec. 4.2.4 table and its footnotes), written
   out here case by case, not derived from the header's tables. Prints "ok N" or "FAIL ..." lines. */
#include <stdio.h>
#include <string.h>
#include "fmi2_guard.h"

static int fails = 0, checks = 0;

static void expect_call(sg_call c, sg_state s, int allowed, const char *what) {
  const char *m = sg_call_refused(c, s);
  checks++;
  if ((m == NULL) != allowed) {
    fails++;
    printf("FAIL call %s in %s: expected %s, got %s\n", what, sg_state_name(s), allowed ? "allowed" : "refused",
           m ? m : "allowed");
  }
}

static void expect_set(const sg_var *v, char type, sg_state s, int allowed, const char *must_contain) {
  char buf[512];
  const char *m = sg_set_refused(v, type, s, buf, sizeof buf);
  checks++;
  if ((m == NULL) != allowed) {
    fails++;
    printf("FAIL set %s (%c) in %s: expected %s, got %s\n", v->name, type, sg_state_name(s),
           allowed ? "allowed" : "refused", m ? m : "allowed");
  } else if (m && must_contain && !strstr(m, must_contain)) {
    fails++;
    printf("FAIL set %s message lacks '%s': %s\n", v->name, must_contain, m);
  }
}

int main(void) {
  const sg_state all[] = {SG_INSTANTIATED, SG_INIT_MODE, SG_STEP_COMPLETE, SG_STEP_FAILED, SG_TERMINATED,
                          SG_ERROR, SG_FATAL};
  size_t i;
  char buf[64];
  /* the sequences */
  expect_call(SG_CALL_exitInitializationMode, SG_INSTANTIATED, 0, "exit without enter");
  expect_call(SG_CALL_enterInitializationMode, SG_INIT_MODE, 0, "enter twice");
  expect_call(SG_CALL_setupExperiment, SG_STEP_COMPLETE, 0, "setupExperiment after init");
  expect_call(SG_CALL_setupExperiment, SG_INIT_MODE, 0, "setupExperiment in init mode");
  expect_call(SG_CALL_terminate, SG_TERMINATED, 0, "terminate twice");
  expect_call(SG_CALL_doStep, SG_TERMINATED, 0, "doStep after terminate");
  expect_call(SG_CALL_setReal, SG_TERMINATED, 0, "setReal after terminate");
  expect_call(SG_CALL_doStep, SG_INSTANTIATED, 0, "doStep before init");
  expect_call(SG_CALL_doStep, SG_INIT_MODE, 0, "doStep in init mode");
  expect_call(SG_CALL_getReal, SG_INSTANTIATED, 0, "getReal before init mode");
  /* the normal sequence */
  expect_call(SG_CALL_setupExperiment, SG_INSTANTIATED, 1, "setupExperiment");
  expect_call(SG_CALL_enterInitializationMode, SG_INSTANTIATED, 1, "enter");
  expect_call(SG_CALL_exitInitializationMode, SG_INIT_MODE, 1, "exit");
  expect_call(SG_CALL_doStep, SG_STEP_COMPLETE, 1, "doStep");
  expect_call(SG_CALL_getReal, SG_INIT_MODE, 1, "getReal in init");
  expect_call(SG_CALL_getReal, SG_STEP_COMPLETE, 1, "getReal");
  expect_call(SG_CALL_getReal, SG_TERMINATED, 1, "getReal after terminate");
  expect_call(SG_CALL_getReal, SG_ERROR, 1, "getReal in error (diagnosis)");
  expect_call(SG_CALL_terminate, SG_STEP_COMPLETE, 1, "terminate");
  expect_call(SG_CALL_terminate, SG_STEP_FAILED, 1, "terminate after discard");
  expect_call(SG_CALL_getBooleanStatus, SG_STEP_COMPLETE, 1, "getBooleanStatus");
  expect_call(SG_CALL_getBooleanStatus, SG_INSTANTIATED, 0, "getBooleanStatus before init");
  expect_call(SG_CALL_cancelStep, SG_STEP_COMPLETE, 0, "cancelStep without a step in progress");
  expect_call(SG_CALL_getRealOutputDerivatives, SG_INIT_MODE, 0, "output derivatives in init");
  /* reset and the states: everywhere but Fatal */
  for (i = 0; i < sizeof all / sizeof all[0]; i++) {
    int live = all[i] != SG_FATAL;
    expect_call(SG_CALL_reset, all[i], live, "reset");
    expect_call(SG_CALL_getFMUstate, all[i], live, "getFMUstate");
    expect_call(SG_CALL_setFMUstate, all[i], live, "setFMUstate");
    expect_call(SG_CALL_deSerializeFMUstate, all[i], live, "deSerializeFMUstate");
    expect_call(SG_CALL_doStep, all[i], all[i] == SG_STEP_COMPLETE, "doStep");
  }
  /* message names the call and the state */
  {
    const char *m = sg_call_refused(SG_CALL_doStep, SG_INSTANTIATED);
    checks++;
    if (!m || !strstr(m, "fmi2DoStep") || !strstr(m, "Instantiated")) {
      fails++;
      printf("FAIL message: %s\n", m ? m : "(null)");
    }
    m = sg_call_refused((sg_call)SG_CALL_COUNT, SG_INSTANTIATED);
    checks++;
    if (!m) { fails++; printf("FAIL invalid call allowed\n"); }
    m = sg_call_refused(SG_CALL_doStep, (sg_state)99);
    checks++;
    if (!m) { fails++; printf("FAIL invalid state allowed\n"); }
  }
  {
    sg_var par = {3, 'R', 'p', 'f', 'e', "c"};
    sg_var tun = {4, 'R', 'p', 't', 'e', "k"};
    sg_var inp = {0, 'R', 'i', 'C', '-', "vx"};
    sg_var out = {1, 'R', 'o', 'C', 'c', "Fy"};
    sg_var cpar = {2, 'R', 'c', 'f', 'c', "derived"};
    sg_var cst = {5, 'R', 'p', 'c', 'e', "g"};
    sg_var ivar = {6, 'I', 'o', 'd', 'c', "mode"};
    sg_var calc_par_in = {7, 'R', 'p', 'f', 'c', "p_calc"};
    sg_var approx = {8, 'R', 'p', 'f', 'a', "guess"};
    /* fixed parameter: before and during init, not after */
    expect_set(&par, 'R', SG_INSTANTIATED, 1, NULL);
    expect_set(&par, 'R', SG_INIT_MODE, 1, NULL);
    expect_set(&par, 'R', SG_STEP_COMPLETE, 0, "fixed");
    expect_set(&par, 'R', SG_TERMINATED, 0, "Terminated");
    expect_set(&par, 'I', SG_INSTANTIATED, 0, "another type");
    expect_set(&par, 'B', SG_INIT_MODE, 0, "Real");
    /* tunable parameter: also after init */
    expect_set(&tun, 'R', SG_STEP_COMPLETE, 1, NULL);
    /* input: always in I, N, C */
    expect_set(&inp, 'R', SG_INSTANTIATED, 1, NULL);
    expect_set(&inp, 'R', SG_INIT_MODE, 1, NULL);
    expect_set(&inp, 'R', SG_STEP_COMPLETE, 1, NULL);
    expect_set(&inp, 'R', SG_ERROR, 0, "Error");
    expect_set(&inp, 'I', SG_STEP_COMPLETE, 0, "another type");
    /* output, calculated parameter, constant: never */
    for (i = 0; i < sizeof all / sizeof all[0]; i++) {
      expect_set(&out, 'R', all[i], 0, "output");
      expect_set(&cpar, 'R', all[i], 0, "calculatedParameter");
      expect_set(&cst, 'R', all[i], 0, "constant");
      expect_set(&ivar, 'I', all[i], 0, "mode");
    }
    /* initial = calculated parameter: not settable; approx: before init only */
    expect_set(&calc_par_in, 'R', SG_INSTANTIATED, 0, NULL);
    expect_set(&approx, 'R', SG_INSTANTIATED, 1, NULL);
    expect_set(&approx, 'R', SG_INIT_MODE, 0, "exact");
    /* the message fits a small buffer without overflow (truncated, NUL-terminated) */
    {
      const char *m = sg_set_refused(&out, 'R', SG_STEP_COMPLETE, buf, sizeof buf);
      checks++;
      if (!m || strlen(m) != sizeof buf - 1) { fails++; printf("FAIL truncation: %s\n", m ? m : "(null)"); }
    }
  }
  printf("%s %d checks, %d failed\n", fails ? "FAIL" : "ok", checks, fails);
  return fails != 0;
}
