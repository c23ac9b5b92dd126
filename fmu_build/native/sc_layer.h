/* sc_layer.h -- what the FMI layer (fmi2_native.c, fmi3_native.c, fmi2_me.h) knows of the model.
 *
 * Not generated: the same text in every build.  The FMI layer includes this header and never
 * sc_model.h, so its object is the same for every model of one configuration (FMI version, co-simulation
 * or Model Exchange, platform and flags) and the object cache (fmu_build/objcache.py) compiles it once.
 * The model's data are extern objects here, defined from the generated sc_model.h by sc_tables.c (a
 * small file compiled once per model and kind, like the component) and, for what is a build's own (its
 * GUID, build tag and start values), by the generated sc_build.c.  Sizes are therefore numbers read at
 * run time: the layer allocates what they size (fmi2Instantiate).
 *
 * In the layer the model's data keep the names of sc_model.h (SC_NV, SC_VARS, ...), as macros over
 * the externs; sc_tables.c, which includes sc_model.h first, sees only the declarations (so the
 * compiler checks its definitions against them).
 */
#ifndef SC_LAYER_H
#define SC_LAYER_H

#include "fmi2_guard.h" /* sg_var */

/* sc_build.c (generated): the build's identity and start values */
extern const char sc_guid[];      /* "{...}", the modelDescription's GUID / instantiationToken */
extern const char sc_build_tag[]; /* its 32 hex digits: the build tag of serialized FMU states */
extern const double sc_start[];   /* the start value of every variable, by value reference */

/* sc_tables.c (from sc_model.h): the model and kind */
extern const char sc_model_identifier[], sc_model_name[];
extern const long sc_max_steps_per_step;
extern const int sc_nv, sc_n_params, sc_n_inputs, sc_n_outputs;
extern const sg_var *const sc_vars;       /* [sc_nv], by value reference */
extern const int *const sc_var_slot;      /* [sc_nv]: index of the variable in params / inputs / out, or -1 */
extern const char *const *const sc_param_name;                       /* [sc_n_params] */
extern const double *const sc_param_lo, *const sc_param_hi;          /* the declaration's bounds */
extern const int *const sc_param_lo_incl, *const sc_param_hi_incl;
extern const char *const sc_input_kind;                              /* [sc_n_inputs]: 'u' or 'p' */
extern const char *const *const sc_input_name;
extern const double *const sc_input_lo, *const sc_input_hi;          /* bounds of a 'p' input */
extern const int *const sc_input_lo_incl, *const sc_input_hi_incl;
extern const char *const *const sc_output_name;                      /* [sc_n_outputs] */

/* Model Exchange builds only (defined by sc_tables.c when sc_model.h has SC_ME_NX) */
extern const int sc_me_nx, sc_me_nz, sc_me_nzv, sc_me_x_vr0;
extern const char *const *const sc_me_state_name;                    /* [sc_me_nx] */
extern const double *const sc_me_nominal;                            /* [sc_me_nx] */

#ifndef SC_MODEL_H /* the FMI layer: sc_model.h's names for the externs */
#define SC_GUID sc_guid
#define SC_BUILD_TAG sc_build_tag
#define SC_START sc_start
#define SC_MODEL_IDENTIFIER sc_model_identifier
#define SC_MODEL_NAME sc_model_name
#define SC_MAX_STEPS_PER_STEP sc_max_steps_per_step
#define SC_NV sc_nv
#define SC_N_PARAMS sc_n_params
#define SC_N_INPUTS sc_n_inputs
#define SC_N_OUTPUTS sc_n_outputs
#define SC_VARS sc_vars
#define SC_VAR_SLOT sc_var_slot
#define SC_PARAM_NAME sc_param_name
#define SC_PARAM_LO sc_param_lo
#define SC_PARAM_HI sc_param_hi
#define SC_PARAM_LO_INCL sc_param_lo_incl
#define SC_PARAM_HI_INCL sc_param_hi_incl
#define SC_INPUT_KIND sc_input_kind
#define SC_INPUT_NAME sc_input_name
#define SC_INPUT_LO sc_input_lo
#define SC_INPUT_HI sc_input_hi
#define SC_INPUT_LO_INCL sc_input_lo_incl
#define SC_INPUT_HI_INCL sc_input_hi_incl
#define SC_OUTPUT_NAME sc_output_name
#define SC_ME_NX sc_me_nx
#define SC_ME_NZ sc_me_nz
#define SC_ME_NZV sc_me_nzv
#define SC_ME_X_VR0 sc_me_x_vr0
#define SC_ME_STATE_NAME sc_me_state_name
#define SC_ME_NOMINAL sc_me_nominal
#endif

#endif /* SC_LAYER_H */
