/* me_rigid.c -- the Model Exchange component of the rigid-wheel towed-wheel FMU.
 *
 * The co-simulation component sc_rigid.c is compiled into this file as it is (its rolling and sliding
 * equations, contact rules, switch, chattering guard, FMU-state block and checks); this adds the ME
 * part on top.  The host integrates and locates the switching times; the component's discrete state is
 * the mode (rolling / sliding).
 *
 *   continuous states: the sliding mode's five (psi, Omega, p, p_dot, phi_dot).  While rolling, p_dot
 *       and phi_dot are not states of the dynamics (the no-slip constraint gives them): their
 *       derivatives are 0 and the values are held; the switch to sliding sets them from the constraint.
 *   event indicators (2), those of the co-simulation component's integrator (rw_cb_event):
 *       rolling:  z0 = stick_margin (condition 4: rolling needs >= 0), z1 = |cos psi| - singular_tol;
 *       sliding:  z0 = slip_speed - slip_tol, z1 = 1 (unused).
 *   event mode (fmi2NewDiscreteStates) at the host's (t, x): rolling with z0 <= 0 -> the slip start;
 *       rolling with z1 <= 0 -> fmi2Error (the singular surface of the rolling equations); sliding with
 *       z0 <= 0 -> the slip zero (rolling again, a slip reversal, or a near miss that keeps sliding);
 *       otherwise nothing changes (a crossing in the other direction).  The rules are those of the
 *       co-simulation component (hybrid_rules.SlidingContact: slip start, slip zero, near miss, slip
 *       reversal, chattering guard), with their two look-ahead steps left to the host's solver instead
 *       of being taken inside the FMU (the host owns the time):
 *       - slip start at t_e: the consistent slip direction e and the slip acceleration s are those of
 *         slip_start; the state is the no-slip projection; for tau = min(4 slip_tol/s, 1e-4) s the
 *         FMU is in the phase "slip start": sliding with the fixed direction e (rw_rhs_wsd; the
 *         co-simulation FMU takes this as one Heun step), ended by a time event at t_e + tau
 *         (nextEventTime; also event indicator z1 = t_e + tau - t, for hosts that ignore time events);
 *       - slip zero at the event slip_speed = slip_tol (time t_e): slip_zero extrapolates the zero t_z
 *         of the slip; a near miss (|v_P| > slip_tol/10 there) keeps sliding; else the FMU is in the
 *         phase "slip zero": sliding with the fixed direction of the slip at t_e until the time event
 *         t_z, where it rolls (or, when rolling needs more than mu_s N, slips the other way: a slip
 *         start at t_z).
 *       So the switching times and the motion are those of the in-process simulation, up to the
 *       host's tolerance (tests/test_model_exchange.py).  A slip start at t0 (the initial state
 *       violates condition 4) is the co-simulation component's: its Heun step is placed at t0.
 *   inputs: applied at once (sc_set_inputs below).  The towing speed v is used as given: the
 *       declaration takes v constant, and a host that changes v continuously gets the equations at
 *       the current v without the inertial v-dot terms (the co-simulation FMU applies the exact
 *       impulsive jump at each change of v instead); keep v constant in ME, or use the CS FMU.
 */
#include "component.h"

#define sc_set_inputs rw_cs_set_inputs
#define sc_set_stop_time rw_cs_set_stop_time
#define sc_instance_size rw_cs_instance_size
#define sc_validate rw_cs_validate
#include "sc_rigid.c"
#undef sc_set_inputs
#undef sc_set_stop_time
#undef sc_instance_size
#undef sc_validate

#if SC_ME_NX != SC_NX_sliding || SC_ME_NZ != 2
#error "me_rigid.c: the ME state vector is the sliding mode's, with 2 event indicators"
#endif
#if SC_X_sliding_p_dot < SC_NX_rolling || SC_X_sliding_phi_dot < SC_NX_rolling
#error "me_rigid.c: p_dot and phi_dot are held in the block's unused rolling slots"
#endif

void rw_cs_set_inputs(void *vinst, const double *inputs);
void rw_cs_set_stop_time(void *vinst, double t_stop);
size_t rw_cs_instance_size(const double *params);
int rw_cs_validate(const void *vinst, const double *params, char *msg, size_t msglen);

#define PH_NONE 0.0
#define PH_SLIP_START 1.0
#define PH_SLIP_ZERO 2.0

/* the ME block: the co-simulation component's block first (sc_rigid.c's functions take it) */
typedef struct me_rw {
  rw_inst d;
  double phase;     /* PH_NONE, PH_SLIP_START, PH_SLIP_ZERO */
  double phase_end; /* the time event that ends the phase */
  double e[2];      /* the fixed slip direction of the phase */
} me_rw;

size_t sc_instance_size(const double *params) {
  (void)params;
  return sizeof(me_rw);
}

/* while rolling, the held p_dot, phi_dot are those of the no-slip constraint at the rolling state */
static void me_rw_hold_constraint(rw_inst *d) {
  double xs[NXS];
  if (d->mode != SC_MODE_rolling) return;
  rw_rolling_to_sliding(d, d->x, xs);
  d->x[SC_X_sliding_p_dot] = isfinite(xs[SC_X_sliding_p_dot]) ? xs[SC_X_sliding_p_dot] : 0.0;
  d->x[SC_X_sliding_phi_dot] = isfinite(xs[SC_X_sliding_phi_dot]) ? xs[SC_X_sliding_phi_dot] : 0.0;
}

/* called right after each successful sc_configure (component.h): no phase, the held p_dot, phi_dot */
void sc_set_stop_time(void *vinst, double t_stop) {
  me_rw *m = (me_rw *)vinst;
  rw_cs_set_stop_time(vinst, t_stop);
  m->phase = PH_NONE;
  m->phase_end = 0.0;
  m->e[0] = m->e[1] = 0.0;
  me_rw_hold_constraint(&m->d);
}

/* the inputs at once: u and the towing speed (no jump) */
void sc_set_inputs(void *vinst, const double *inputs) {
  rw_inst *d = (rw_inst *)vinst;
  double v;
  rw_cs_set_inputs(vinst, inputs);
  rw_take_inputs(d, d->u_in, d->u, &v);
  d->p[SC_SPEED_P] = v;
  d->in_new = 0;
}

int sc_validate(const void *vinst, const double *params, char *msg, size_t msglen) {
  const me_rw *m = (const me_rw *)vinst;
  const rw_inst *d = &m->d;
  if (m->phase == PH_NONE) {
    if (rw_cs_validate(vinst, params, msg, msglen)) return 1;
    if (!dp_finite(d->x, NXS)) {
      snprintf(msg, msglen, "rigid wheel state: the held states are not finite");
      return 1;
    }
    return 0;
  }
  /* in a phase the integrator part of the block is not used (it is restarted at the phase's end) */
  if (!((m->phase == PH_SLIP_START || m->phase == PH_SLIP_ZERO) && d->mode == SC_MODE_sliding &&
        isfinite(m->phase_end) && isfinite(m->e[0]) && isfinite(m->e[1]) &&
        fabs(m->e[0] * m->e[0] + m->e[1] * m->e[1] - 1.0) < 1e-9 && isfinite(d->t) && dp_finite(d->x, NXS) &&
        dp_finite(d->p, SC_NP) && dp_finite(d->u, SC_NU) && d->n_switch >= 0 && d->n_switch <= RW_CHATTER_MAX &&
        d->chatter_count >= 2 && d->chatter_count <= RW_CHATTER_MAX && d->rtol > 0 && d->atol > 0 &&
        isfinite(d->slip_tol) && d->slip_tol > 0 && (d->in_new == 0 || d->in_new == 1) &&
        (d->has_pending == 0 || d->has_pending == 1))) {
    snprintf(msg, msglen, "rigid wheel state: phase, mode, direction, counters or numbers out of range");
    return 1;
  }
  return 0;
}

void sc_me_set_time(void *vinst, double t) { ((rw_inst *)vinst)->t = t; }

void sc_me_get_x(const void *vinst, double *x) {
  const rw_inst *d = (const rw_inst *)vinst;
  long i;
  if (d->mode == SC_MODE_sliding) {
    for (i = 0; i < NXS; i++) x[i] = d->x[i];
    return;
  }
  x[SC_X_sliding_psi] = d->x[SC_X_rolling_psi];
  x[SC_X_sliding_Omega] = d->x[SC_X_rolling_Omega];
  x[SC_X_sliding_p] = d->x[SC_X_rolling_p];
  x[SC_X_sliding_p_dot] = d->x[SC_X_sliding_p_dot];
  x[SC_X_sliding_phi_dot] = d->x[SC_X_sliding_phi_dot];
}

void sc_me_set_x(void *vinst, const double *x) {
  rw_inst *d = (rw_inst *)vinst;
  long i;
  if (d->mode == SC_MODE_sliding) {
    for (i = 0; i < NXS; i++) d->x[i] = x[i];
    return;
  }
  d->x[SC_X_rolling_psi] = x[SC_X_sliding_psi];
  d->x[SC_X_rolling_Omega] = x[SC_X_sliding_Omega];
  d->x[SC_X_rolling_p] = x[SC_X_sliding_p];
  d->x[SC_X_sliding_p_dot] = x[SC_X_sliding_p_dot];
  d->x[SC_X_sliding_phi_dot] = x[SC_X_sliding_phi_dot];
}

int sc_me_derivatives(const void *vinst, double *dx) {
  const me_rw *m = (const me_rw *)vinst;
  const rw_inst *d = &m->d;
  double f[NXS];
  long i;
  if (m->phase != PH_NONE) {
    if (rw_rhs_wsd(d, d->x, m->e, f)) return 1;
    for (i = 0; i < NXS; i++) dx[i] = f[i];
  } else if (d->mode == SC_MODE_sliding) {
    if (rw_sliding_rhs(d->x, d->u, d->p, f)) return 1;
    for (i = 0; i < NXS; i++) dx[i] = f[i];
  } else {
    if (rw_rolling_rhs(d->x, d->u, d->p, f)) return 1;
    dx[SC_X_sliding_psi] = f[SC_X_rolling_psi];
    dx[SC_X_sliding_Omega] = f[SC_X_rolling_Omega];
    dx[SC_X_sliding_p] = f[SC_X_rolling_p];
    dx[SC_X_sliding_p_dot] = 0.0;
    dx[SC_X_sliding_phi_dot] = 0.0;
  }
  return !dp_finite(dx, NXS);
}

int sc_me_indicators(const void *vinst, double *z) {
  const me_rw *m = (const me_rw *)vinst;
  rw_ctx c;
  c.d = (rw_inst *)&m->d;
  c.mode = c.d->mode;
  c.refine = 0;
  c.lim = 0.0;
  c.err = 0;
  if (m->phase != PH_NONE) {
    z[0] = 1.0;
    z[1] = m->phase_end - c.d->t;
  } else {
    z[0] = rw_cb_event(&c, 0, c.d->t, c.d->x);
    z[1] = c.mode == SC_MODE_rolling ? rw_cb_event(&c, 1, c.d->t, c.d->x) : 1.0;
  }
  return !(isfinite(z[0]) && isfinite(z[1]));
}

/* the time event that ends the current phase, or 0 */
int sc_me_next_event(const void *vinst, double *t_next) {
  const me_rw *m = (const me_rw *)vinst;
  if (m->phase == PH_NONE) return 0;
  *t_next = m->phase_end;
  return 1;
}

/* SlidingContact.slip_start without its Heun step: the projected state xs, the direction e, tau */
static int me_slip_dir(const rw_inst *d, const double *xs_in, double slip_tol, double *xs, double *e_out,
                       double *tau) {
  double J[2][NXS], f[NXS], ap[2], am[2], a2[2], e[2], s_hi, s_lo, g_lo, g_hi, s, ax, ay, na, nB, tr, det, sq;
  rw_gctx gc;
  if (rw_project_no_slip(d, xs_in, xs)) return -1;
  rw_JvP(d, xs, J);
  e[0] = 1.0; e[1] = 0.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, ap);
  e[0] = -1.0; e[1] = 0.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, am);
  e[0] = 0.0; e[1] = 1.0;
  if (rw_rhs_wsd(d, xs, e, f)) return -1;
  rw_matvec(J, f, a2);
  gc.a0x = 0.5 * (ap[0] + am[0]);
  gc.a0y = 0.5 * (ap[1] + am[1]);
  gc.B00 = 0.5 * (ap[0] - am[0]);
  gc.B10 = 0.5 * (ap[1] - am[1]);
  gc.B01 = a2[0] - gc.a0x;
  gc.B11 = a2[1] - gc.a0y;
  tr = gc.B00 * gc.B00 + gc.B01 * gc.B01 + gc.B10 * gc.B10 + gc.B11 * gc.B11;
  det = gc.B00 * gc.B11 - gc.B01 * gc.B10;
  sq = 0.25 * tr * tr - det * det;
  nB = sqrt(0.5 * tr + sqrt(sq > 0 ? sq : 0.0));
  s_hi = (rw_norm2(gc.a0x, gc.a0y) + nB) * 1.01 + 1e-300;
  s_lo = s_hi * 1e-12;
  g_lo = rw_slip_g(&gc, s_lo);
  g_hi = rw_slip_g(&gc, s_hi);
  if (!(g_lo > 0 && 0 > g_hi)) return 0;
  s = rw_root_g(&gc, s_hi, s_lo, g_hi, g_lo, 1e-13 * s_hi);
  if (rw_solve2(1.0 - gc.B00 / s, 0.0 - gc.B01 / s, 0.0 - gc.B10 / s, 1.0 - gc.B11 / s, gc.a0x, gc.a0y, &ax, &ay))
    return -1;
  na = rw_norm2(ax, ay);
  e_out[0] = ax / na;
  e_out[1] = ay / na;
  *tau = dp_min(4 * slip_tol / s, 1e-4);
  return (isfinite(e_out[0]) && isfinite(e_out[1]) && dp_finite(xs, NXS) && *tau > 0) ? 1 : -1;
}

/* a switch at t_ev: the chattering guard of rw_switch and the note; 1 + message when chattering */
static int me_record(rw_inst *d, double t_ev, const char *name, long from, long to, char *note, size_t notelen,
                     char *msg, size_t msglen) {
  long i;
  if (d->n_switch >= d->chatter_count || d->n_switch >= RW_CHATTER_MAX) {
    long drop = d->n_switch - (d->chatter_count - 1);
    for (i = 0; i + drop < d->n_switch; i++) d->switch_times[i] = d->switch_times[i + drop];
    d->n_switch -= drop;
  }
  d->switch_times[d->n_switch++] = t_ev;
  if (rw_is_chattering(d)) {
    snprintf(msg, msglen, "stick-slip chattering at t=%.10g: %ld consecutive switches each within %g s (the "
             "trajectory grazes the boundary of condition (4))", t_ev, d->chatter_count, d->chatter_dt);
    return 1;
  }
  rw_note(note, notelen, t_ev, name, from, to);
  d->n_events += 1;
  return 0;
}

/* a slip starts at (t, xs_in): the phase "slip start" */
static int me_start_slip(me_rw *m, const double *xs_in, const char *name, char *note, size_t notelen, char *msg,
                         size_t msglen) {
  rw_inst *d = &m->d;
  double xs[NXS], e[2], tau = 0.0;
  long i, from = d->mode;
  int r = me_slip_dir(d, xs_in, d->slip_tol, xs, e, &tau);
  if (r <= 0) {
    if (from == SC_MODE_rolling)
      snprintf(msg, msglen, "at t=%.10g rolling is no longer admissible but no slip develops (mu_d >= mu_s?)", d->t);
    else
      snprintf(msg, msglen, "at t=%.10g the slip vanished, rolling needs more than mu_s N, yet no slip develops "
               "(inconsistent friction data)", d->t);
    return 1;
  }
  if (me_record(d, d->t, name, from, SC_MODE_sliding, note, notelen, msg, msglen)) return 1;
  d->mode = SC_MODE_sliding;
  for (i = 0; i < NXS; i++) d->x[i] = xs[i];
  m->phase = PH_SLIP_START;
  m->phase_end = d->t + tau;
  m->e[0] = e[0];
  m->e[1] = e[1];
  return 0;
}

/* the slip is zero at (t, xz): roll, or slip the other way */
static int me_slip_zero_reached(me_rw *m, const double *xz, char *note, size_t notelen, char *msg, size_t msglen) {
  rw_inst *d = &m->d;
  double xr[NXR];
  long i;
  rw_sliding_to_rolling(xz, xr);
  if (!rw_can_roll(d, xr)) return me_start_slip(m, xz, "slip_reversal", note, notelen, msg, msglen);
  if (me_record(d, d->t, "slip_speed", SC_MODE_sliding, SC_MODE_rolling, note, notelen, msg, msglen)) return 1;
  d->mode = SC_MODE_rolling;
  for (i = 0; i < NXR; i++) d->x[i] = xr[i];
  me_rw_hold_constraint(d);
  return rw_start(d, d->integ.h > 0 ? d->integ.h : 0.0, msg, msglen);
}

int sc_me_event_update(void *vinst, int *x_changed, char *note, size_t notelen, char *msg, size_t msglen) {
  me_rw *m = (me_rw *)vinst;
  rw_inst *d = &m->d;
  double z[2], xs_before[NXS], xs_after[NXS], t = d->t;
  long mode_before = d->mode;
  int rc = 0;
  *x_changed = 0;
  sc_me_get_x(d, xs_before);
  if (m->phase != PH_NONE) {
    /* the phase ends at its time event (the host stops there: nextEventTime), or when the host's
       state event z1 = phase_end - t found it */
    if (t < m->phase_end - 1e-12 * dp_max(1.0, fabs(m->phase_end))) return 0;
    if (m->phase == PH_SLIP_START) {
      m->phase = PH_NONE;
      rc = rw_start(d, 0.0, msg, msglen); /* sliding, with the slip the phase produced */
    } else {
      double xz[NXS];
      long i;
      for (i = 0; i < NXS; i++) xz[i] = d->x[i];
      m->phase = PH_NONE;
      rc = me_slip_zero_reached(m, xz, note, notelen, msg, msglen);
    }
  } else {
    if (sc_me_indicators(m, z)) {
      snprintf(msg, msglen, "the event indicators are not finite at t=%g in mode '%s'", t, rw_mode_name(d->mode));
      return 1;
    }
    if (d->mode == SC_MODE_rolling && z[1] <= 0) {
      snprintf(msg, msglen, "the caster reached the singular surface cos(psi) = 0 at t=%.10g (psi = %+.6f rad, "
               "|cos psi| <= %g) of the rolling equations (Eq. 2); the FMU cannot continue", t,
               d->x[SC_X_rolling_psi], d->singular_tol);
      return 1;
    }
    if (d->mode == SC_MODE_rolling && z[0] <= 0) { /* CVode returns a root where the indicator is 0 or past it */
      double xs[NXS];
      rw_rolling_to_sliding(d, d->x, xs);
      rc = me_start_slip(m, xs, "stick_margin", note, notelen, msg, msglen);
    } else if (d->mode == SC_MODE_sliding && z[0] <= 0) {
      double tz, xz[NXS], v[2], tA, xA[NXS], nv;
      if (rw_slip_zero(d, t, d->x, d->slip_tol, &tz, xz)) {
        snprintf(msg, msglen, "at t=%.10g the slip-zero extrapolation failed (singular contact Jacobian)", t);
        return 1;
      }
      rw_sliding_vP(xz, d->u, d->p, v);
      if (rw_norm2(v[0], v[1]) > 0.1 * d->slip_tol) return 0; /* near miss: sliding goes on */
      /* the direction slip_zero extrapolates with: that of the slip after refine_slip */
      rw_refine_slip(d, t, d->x, d->slip_tol, &tA, xA);
      rw_sliding_vP(xA, d->u, d->p, v);
      nv = dp_max(rw_norm2(v[0], v[1]), 1e-300);
      if (tz > t) {
        m->phase = PH_SLIP_ZERO;
        m->phase_end = tz;
        m->e[0] = v[0] / nv;
        m->e[1] = v[1] / nv;
        if (!(isfinite(m->e[0]) && isfinite(m->e[1]))) {
          snprintf(msg, msglen, "at t=%.10g the slip direction is not defined", t);
          return 1;
        }
      } else {
        rc = me_slip_zero_reached(m, xz, note, notelen, msg, msglen);
      }
    }
  }
  if (rc) return 1;
  sc_me_get_x(d, xs_after);
  *x_changed = d->mode != mode_before || memcmp(xs_before, xs_after, sizeof xs_before) != 0;
  return 0;
}
