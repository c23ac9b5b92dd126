/* sc_tables.c -- the model's data for the FMI layer: defines the externs of sc_layer.h from the generated
 * sc_model.h.
 *
 * Not generated (the same text in every build): its object differs with sc_model.h only, so the
 * object cache (fmu_build/objcache.py) compiles it once per model and kind, like the component, and
 * the FMI layer (fmi2_native.c, fmi3_native.c), which includes sc_layer.h and not sc_model.h, once
 * per configuration.  The tables stay sc_model.h's static arrays (the components use them as they
 * are); the layer reaches them through the pointers defined here.
 */
#include "sc_model.h"
#include "sc_layer.h" /* after sc_model.h: the declarations only, to check these definitions against */

const char sc_model_identifier[] = SC_MODEL_IDENTIFIER;
const char sc_model_name[] = SC_MODEL_NAME;
const long sc_max_steps_per_step = SC_MAX_STEPS_PER_STEP;
const int sc_nv = SC_NV, sc_n_params = SC_N_PARAMS, sc_n_inputs = SC_N_INPUTS, sc_n_outputs = SC_N_OUTPUTS;
const sg_var *const sc_vars = SC_VARS;
const int *const sc_var_slot = SC_VAR_SLOT;
const char *const *const sc_param_name = SC_PARAM_NAME;
const double *const sc_param_lo = SC_PARAM_LO, *const sc_param_hi = SC_PARAM_HI;
const int *const sc_param_lo_incl = SC_PARAM_LO_INCL, *const sc_param_hi_incl = SC_PARAM_HI_INCL;
const char *const sc_input_kind = SC_INPUT_KIND;
const char *const *const sc_input_name = SC_INPUT_NAME;
const double *const sc_input_lo = SC_INPUT_LO, *const sc_input_hi = SC_INPUT_HI;
const int *const sc_input_lo_incl = SC_INPUT_LO_INCL, *const sc_input_hi_incl = SC_INPUT_HI_INCL;
const char *const *const sc_output_name = SC_OUTPUT_NAME;

#ifdef SC_ME_NX /* a Model Exchange build */
const int sc_me_nx = SC_ME_NX, sc_me_nz = SC_ME_NZ, sc_me_nzv = SC_ME_NZV, sc_me_x_vr0 = SC_ME_X_VR0;
const char *const *const sc_me_state_name = SC_ME_STATE_NAME;
const double *const sc_me_nominal = SC_ME_NOMINAL;
#endif
