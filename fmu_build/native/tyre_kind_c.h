/* tyre_kind_c.h -- what the native components of the contact-memory *tyre* FMUs share (sc_delay_tyre.c,
 * sc_string_tyre.c): the five inputs of the tyre kind (fmu_build/ports.py TYRE_U_NAMES), the memory
 * resolution parameter n_points, and the thinning note (as fmu_delay._report_thinning).  Header-only,
 * included after sc_model.h and contact_memory_c.h.
 */
#ifndef SHIMMY_TYRE_KIND_C_H
#define SHIMMY_TYRE_KIND_C_H

/* the inputs in the engine's order: vx, y, vy, yaw, yaw_rate */
static inline void tk_read_inputs(const double *inputs, double *u) {
  u[0] = inputs[SC_IN_vx];
  u[1] = inputs[SC_IN_y];
  u[2] = inputs[SC_IN_vy];
  u[3] = inputs[SC_IN_yaw];
  u[4] = inputs[SC_IN_yaw_rate];
}

/* the memory resolution of these parameters (4 if not admissible: sc_configure refuses it) */
static inline long tk_n_of(const double *params) {
  double n = params[SC_PAR_n_points];
  if (!(isfinite(n) && n >= 4 && n <= (double)CM_MAX_N)) return 4;
  return (long)n;
}

/* sc_configure's part: n_points an admissible integer, the inputs read into u and u_in and finite */
static inline int tk_configure(const double *params, const double *inputs, double *u, double *u_in, char *msg,
                               size_t msglen) {
  double n = params[SC_PAR_n_points];
  int i;
  if (n != floor(n) || n < 4 || n > (double)CM_MAX_N || (long)n != tk_n_of(params)) {
    snprintf(msg, msglen, "parameter 'n_points' = %.17g is not an integer in [4, %ld]", n, CM_MAX_N);
    return 1;
  }
  tk_read_inputs(inputs, u);
  for (i = 0; i < 5; i++) {
    u_in[i] = u[i];
    if (!isfinite(u[i])) {
      snprintf(msg, msglen, "input %d = %g is not finite; inputs must be finite numbers", i, u[i]);
      return 1;
    }
  }
  return 0;
}

/* sc_do_step's start (the engines' advance): take the stored inputs; 1 if the input pose (y, yaw) differs from
   the extrapolated pose (X, Y, yaw), which the component then commits (every step starts from the input
   pose, whether or not an input was set since the last step: setting an input to its value changes nothing) */
static inline int tk_take_inputs(double *u, const double *u_in, const double *pose) {
  int i;
  for (i = 0; i < 5; i++) u[i] = u_in[i];
  return u[1] != pose[1] || u[3] != pose[2];
}

/* the event note of a thinned memory window (fmu_delay._report_thinning) */
static inline void tk_report_thinning(const cm_mem *mem, long n_thin0, double t_end, char *msg, size_t msglen) {
  if (mem->n_thinned != n_thin0)
    snprintf(msg, msglen, "t=%.12g: contact memory: the window filled its capacity %ld and was thinned (%ld times so "
             "far): the resolution there is about 2*ds; raise n_points (now %ld) or shorten the communication step",
             t_end, mem->capacity, mem->n_thinned, mem->n);
}

#endif
