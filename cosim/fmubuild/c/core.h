/* The model-independent part of the cosim FMUs: instance data, value references, the
 * co-simulation integrator.  fmi2.c and fmi3.c are thin translations of the FMI calls onto
 * these functions; model.c (generated) supplies the equations.
 *
 * Value references (unique over all types, so that FMI 2 and FMI 3 share them):
 *   0                      time (independent variable)
 *   1 .. nx                continuous states
 *   nx+1 .. 2nx            their derivatives
 *   then the inputs, the outputs, the model parameters,
 *   then cs_max_step (Real) and cs_substeps (Integer), the integrator's settings.
 */
#ifndef COSIM_CORE_H
#define COSIM_CORE_H

#include <stddef.h>
#include "model.h"

/* statuses numbered as fmi2Status and fmi3Status both are */
enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3, CORE_FATAL = 4 };

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_EVENT, MODE_CONTINUOUS, MODE_STEP,
               MODE_TERMINATED, MODE_ERROR } CoreMode;

typedef void (*core_logger)(void* env, const char* instance, int status, const char* category,
                            const char* message);

typedef enum { KIND_TIME, KIND_STATE, KIND_DERIVATIVE, KIND_INPUT, KIND_OUTPUT, KIND_PARAMETER,
               KIND_MAX_STEP, KIND_SUBSTEPS, KIND_UNKNOWN } VariableKind;

typedef struct {
    char* name;
    int co_simulation;
    CoreMode mode;
    core_logger logger;
    void* logger_env;
    int logging_on;

    double time;
    double* x;
    double* u;
    double* p;
    double* y;    /* outputs, valid when y_valid */
    double* dx;   /* derivatives at (time, x, u), valid when dx_valid */
    int y_valid, dx_valid;
    int jac_valid;  /* the Jacobians below are at (time, x, u), as y and dx */
    double max_step;  /* longest RK4 substep in a doStep, s */
    int substeps;     /* fewest RK4 substeps per doStep */

    /* delay(): what the delayed expressions were, recorded at accepted steps, oldest first */
    double* d;       /* the delayed values for the evaluation at hand (nd) */
    double* e_now;   /* the expressions now (nd) */
    double* T_now;   /* their delay times (nd) */
    double* ht;      /* times of the history's samples (hcap) */
    double* hv;      /* values, one row of nd per sample (hcap x nd) */
    size_t hn, hcap;

    /* Jacobians for directional derivatives: dy/dx, dy/du, dxdot/dx, dxdot/du (column major) */
    double *jyx, *jyu, *jfx, *jfu;

    /* the states' declared ranges (Modelica min, max), and which state is outside its own: a
     * warning is logged once each time a state leaves its range */
    double *x_lo, *x_hi;
    int* outside;

    /* work of the CasADi functions and of RK4 */
    const double** arg;
    double** res;
    model_int* iw;
    double* w;
    double *k1, *k2, *k3, *k4, *xtmp;
} Core;

Core* core_new(const char* instance_name, const char* token, int co_simulation, core_logger logger,
               void* logger_env, int logging_on);
void core_free(Core* c);
void core_reset(Core* c);
void core_log(Core* c, int status, const char* category, const char* fmt, ...);

VariableKind core_kind(unsigned vr, size_t* index);
const char* core_variable_name(unsigned vr);

int core_get_real(Core* c, const unsigned vr[], size_t n, double values[]);
int core_set_real(Core* c, const unsigned vr[], size_t n, const double values[]);
int core_get_integer(Core* c, const unsigned vr[], size_t n, int values[]);
int core_set_integer(Core* c, const unsigned vr[], size_t n, const int values[]);

int core_derivatives(Core* c, double dx[], size_t n);
/* sensitivity[k] = sum_j d unknown[k] / d known[j] * seed[j], unknowns outputs or state
 * derivatives, knowns states or inputs (the exact Jacobians CasADi generates) */
int core_directional(Core* c, const unsigned unknown[], size_t n_unknown, const unsigned known[], size_t n_known,
                     const double seed[], double sensitivity[]);
int core_set_states(Core* c, const double x[], size_t n);
void core_set_time(Core* c, double time);
int core_get_states(Core* c, double x[], size_t n);
int core_do_step(Core* c, double t, double h);
/* the delay history: started at the end of initialization, extended at each accepted step of an
 * importer's integrator (Model Exchange; Co-Simulation records at every RK4 substep itself) */
int core_initialized(Core* c);
int core_completed_step(Core* c);

/* FMU state: a snapshot of everything that determines the future (the delay history included) */
void* core_snapshot(Core* c, void* reuse);
int core_restore(Core* c, const void* snapshot);
size_t core_snapshot_size(const void* snapshot);
void core_serialize(const void* snapshot, unsigned char* bytes);
void* core_deserialize(const unsigned char* bytes, size_t size);

#endif
