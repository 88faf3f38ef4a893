/* Instance data, value references and the co-simulation integrator of the cosim FMUs. */
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- value references (layout documented in core.h) ---- */

static unsigned first_state(void) { return 1; }
static unsigned first_derivative(void) { return 1 + (unsigned)MODEL.nx; }
static unsigned first_input(void) { return 1 + 2 * (unsigned)MODEL.nx; }
static unsigned first_output(void) { return first_input() + (unsigned)MODEL.nu; }
static unsigned first_parameter(void) { return first_output() + (unsigned)MODEL.ny; }
static unsigned vr_max_step(void) { return first_parameter() + (unsigned)MODEL.np; }
static unsigned vr_substeps(void) { return vr_max_step() + 1; }

VariableKind core_kind(unsigned vr, size_t* index) {
    if (vr == 0) { *index = 0; return KIND_TIME; }
    if (vr < first_derivative()) { *index = vr - first_state(); return KIND_STATE; }
    if (vr < first_input()) { *index = vr - first_derivative(); return KIND_DERIVATIVE; }
    if (vr < first_output()) { *index = vr - first_input(); return KIND_INPUT; }
    if (vr < first_parameter()) { *index = vr - first_output(); return KIND_OUTPUT; }
    if (vr < vr_max_step()) { *index = vr - first_parameter(); return KIND_PARAMETER; }
    if (vr == vr_max_step()) { *index = 0; return KIND_MAX_STEP; }
    if (vr == vr_substeps()) { *index = 0; return KIND_SUBSTEPS; }
    *index = 0;
    return KIND_UNKNOWN;
}

const char* core_variable_name(unsigned vr) {
    size_t i;
    switch (core_kind(vr, &i)) {
        case KIND_TIME: return "time";
        case KIND_STATE: return MODEL.x_names[i];
        case KIND_DERIVATIVE: return "a state derivative";
        case KIND_INPUT: return MODEL.u_names[i];
        case KIND_OUTPUT: return MODEL.y_names[i];
        case KIND_PARAMETER: return MODEL.p_names[i];
        case KIND_MAX_STEP: return "cs_max_step";
        case KIND_SUBSTEPS: return "cs_substeps";
        default: return "an unknown variable";
    }
}

/* ---- logging ---- */

void core_log(Core* c, int status, const char* category, const char* fmt, ...) {
    if (!c->logger) return;
    if (status == CORE_OK && !c->logging_on) return;
    char message[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(message, sizeof message, fmt, ap);
    va_end(ap);
    c->logger(c->logger_env, c->name, status, category, message);
}

/* ---- misbehaviour for the test suite ----
 * Compiled in only with -DCOSIM_HOSTILE=<mode> (never in the shipped FMUs): the FMUs a hostile
 * or broken importer-side world can produce, so that the tests can check what the master and the
 * filter make of them.  Modes act at instantiation (5) or at the first doStep past
 * COSIM_HOSTILE_TIME seconds (default 0.05). */
#define HOSTILE_ABORT 1
#define HOSTILE_SEGFAULT 2
#define HOSTILE_HANG 3
#define HOSTILE_NAN 4
#define HOSTILE_INSTANTIATE 5
#define HOSTILE_STEP_ERROR 6
#ifndef COSIM_HOSTILE_TIME
#define COSIM_HOSTILE_TIME 0.05
#endif

#ifdef COSIM_HOSTILE
static int hostile_step(Core* c) {
    if (c->time < COSIM_HOSTILE_TIME) return CORE_OK;
    switch (COSIM_HOSTILE) {
    case HOSTILE_ABORT: abort();
    case HOSTILE_SEGFAULT: { volatile int* nowhere = NULL; *nowhere = 1; break; }
    case HOSTILE_HANG: for (volatile int spin = 1; spin;) {} break;
    case HOSTILE_STEP_ERROR:
        core_log(c, CORE_ERROR, "logStatusError", "%s: hostile build: doStep fails at t = %g s", MODEL.identifier, c->time);
        return CORE_ERROR;
    default: break;
    }
    return CORE_OK;
}
#endif

/* ---- life cycle ---- */

static void* zeros(size_t n, size_t size) { return calloc(n ? n : 1, size); }

Core* core_new(const char* instance_name, const char* token, int co_simulation, core_logger logger,
               void* logger_env, int logging_on) {
    Core* c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->logger = logger;
    c->logger_env = logger_env;
    c->logging_on = logging_on;
    const char* name = instance_name ? instance_name : MODEL.identifier;
    c->name = malloc(strlen(name) + 1);
    if (c->name) memcpy(c->name, name, strlen(name) + 1);
    c->co_simulation = co_simulation;
#if defined(COSIM_HOSTILE) && COSIM_HOSTILE == HOSTILE_INSTANTIATE
    core_log(c, CORE_ERROR, "logStatusError", "%s: hostile build: instantiation refused", MODEL.identifier);
    free(c->name);
    free(c);
    return NULL;
#endif
    if (token && strcmp(token, MODEL.token) != 0) {
        core_log(c, CORE_ERROR, "logStatusError",
                 "%s: instantiation token %s does not match this binary's %s (modelDescription and binary from different builds)",
                 MODEL.identifier, token, MODEL.token);
        free(c->name);
        free(c);
        return NULL;
    }
    c->x = zeros(MODEL.nx, sizeof(double));
    c->u = zeros(MODEL.nu, sizeof(double));
    c->p = zeros(MODEL.np, sizeof(double));
    c->y = zeros(MODEL.ny, sizeof(double));
    c->dx = zeros(MODEL.nx, sizeof(double));
    c->arg = zeros(MODEL.sz_arg, sizeof(double*));
    c->res = zeros(MODEL.sz_res, sizeof(double*));
    c->iw = zeros(MODEL.sz_iw, sizeof(model_int));
    c->w = zeros(MODEL.sz_w, sizeof(double));
    c->k1 = zeros(MODEL.nx, sizeof(double));
    c->k2 = zeros(MODEL.nx, sizeof(double));
    c->k3 = zeros(MODEL.nx, sizeof(double));
    c->k4 = zeros(MODEL.nx, sizeof(double));
    c->xtmp = zeros(MODEL.nx, sizeof(double));
    c->d = zeros(MODEL.nd, sizeof(double));
    c->jyx = zeros(MODEL.ny * MODEL.nx, sizeof(double));
    c->jyu = zeros(MODEL.ny * MODEL.nu, sizeof(double));
    c->jfx = zeros(MODEL.nx * MODEL.nx, sizeof(double));
    c->jfu = zeros(MODEL.nx * MODEL.nu, sizeof(double));
    c->e_now = zeros(MODEL.nd, sizeof(double));
    c->T_now = zeros(MODEL.nd, sizeof(double));
    c->x_lo = zeros(MODEL.nx, sizeof(double));
    c->x_hi = zeros(MODEL.nx, sizeof(double));
    c->outside = zeros(MODEL.nx, sizeof(int));
    core_reset(c);
    return c;
}

void core_reset(Core* c) {
    c->mode = MODE_INSTANTIATED;
    c->time = 0;
    memcpy(c->x, MODEL.x_start, MODEL.nx * sizeof(double));
    memcpy(c->u, MODEL.u_start, MODEL.nu * sizeof(double));
    memcpy(c->p, MODEL.p_start, MODEL.np * sizeof(double));
    c->max_step = 1e-4;  /* description.py's DEFAULT_STEP: within 0.1 % of the converged solution */
    c->substeps = 1;
    c->y_valid = c->dx_valid = c->jac_valid = 0;
    c->hn = 0;
}

void core_free(Core* c) {
    if (!c) return;
    free(c->x); free(c->u); free(c->p); free(c->y); free(c->dx);
    free(c->arg); free(c->res); free(c->iw); free(c->w);
    free(c->k1); free(c->k2); free(c->k3); free(c->k4); free(c->xtmp);
    free(c->d); free(c->e_now); free(c->T_now); free(c->ht); free(c->hv);
    free(c->jyx); free(c->jyu); free(c->jfx); free(c->jfu);
    free(c->x_lo); free(c->x_hi); free(c->outside);
    free(c->name);
    free(c);
}

/* ---- delay(): the history of the delayed expressions ---- */

/* the expressions and their delay times at (x, u, p) into e_now and T_now */
static int delay_inputs(Core* c, const double* x) {
    c->arg[0] = x;
    c->arg[1] = c->u;
    c->arg[2] = c->p;
    c->res[0] = c->e_now;
    c->res[1] = c->T_now;
    return MODEL.dly(c->arg, c->res, c->iw, c->w, 0);
}

/* expression i at time `at` from the history, linear between samples; before the first sample
 * it is the first (Modelica: delay(e, T) = e(t_start) while t - T <= t_start); past the last
 * sample, between it and the value now (an evaluation inside a step, at a time t) */
static double history_value(const Core* c, size_t i, double at, double t) {
    const size_t nd = MODEL.nd;
    if (c->hn == 0) return c->e_now[i];
    if (at <= c->ht[0]) return c->hv[i];
    size_t last = c->hn - 1;
    if (at >= c->ht[last]) {
        double t0 = c->ht[last], v0 = c->hv[last * nd + i];
        if (t <= t0) return v0;
        double w = (at - t0) / (t - t0);
        return v0 + (w > 1 ? 1 : w) * (c->e_now[i] - v0);
    }
    size_t lo = 0, hi = last;  /* ht[lo] <= at < ht[hi] */
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (c->ht[mid] <= at) lo = mid; else hi = mid;
    }
    double w = (at - c->ht[lo]) / (c->ht[hi] - c->ht[lo]);
    return c->hv[lo * nd + i] + w * (c->hv[hi * nd + i] - c->hv[lo * nd + i]);
}

static int delayed_values(Core* c, double t, const double* x) {
    if (MODEL.nd == 0) return 0;
    if (delay_inputs(c, x)) return 1;
    for (size_t i = 0; i < MODEL.nd; i++) c->d[i] = history_value(c, i, t - c->T_now[i], t);
    return 0;
}

static int reserve_history(Core* c, size_t n) {
    if (n <= c->hcap) return 0;
    size_t cap = c->hcap ? c->hcap : 256;
    while (cap < n) cap *= 2;
    double* ht = realloc(c->ht, cap * sizeof(double));
    if (!ht) return 1;
    c->ht = ht;
    double* hv = realloc(c->hv, cap * MODEL.nd * sizeof(double));
    if (!hv) return 1;
    c->hv = hv;
    c->hcap = cap;
    return 0;
}

/* append (t, e(x)) and forget what no delay can reach any more (one older sample is kept to
 * interpolate from): the history holds the longest delay time's worth of samples */
static int record_history(Core* c, double t, const double* x) {
    const size_t nd = MODEL.nd;
    if (nd == 0) return CORE_OK;
    if (delay_inputs(c, x) || reserve_history(c, c->hn + 1)) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: recording the delay history failed at t = %g s",
                 MODEL.identifier, t);
        return CORE_ERROR;
    }
    if (c->hn > 0 && t <= c->ht[c->hn - 1]) c->hn--;  /* the same instant again: replace it */
    c->ht[c->hn] = t;
    memcpy(c->hv + c->hn * nd, c->e_now, nd * sizeof(double));
    c->hn++;
    double longest = 0;
    for (size_t i = 0; i < nd; i++) if (c->T_now[i] > longest) longest = c->T_now[i];
    size_t drop = 0;
    while (drop + 1 < c->hn && c->ht[drop + 1] <= t - longest) drop++;
    if (drop > c->hn / 2) {  /* compact now and then, not at every sample */
        memmove(c->ht, c->ht + drop, (c->hn - drop) * sizeof(double));
        memmove(c->hv, c->hv + drop * nd, (c->hn - drop) * nd * sizeof(double));
        c->hn -= drop;
    }
    return CORE_OK;
}

/* a state that leaves the range its Modelica declaration gives (e.g. the wire's temperature
 * limit) is not an error of the model: the importer or the inputs forced it there.  It is logged
 * as a warning once per excursion.  An RK4 substep may carry a state a little past a bound that
 * its equation then restores (the martensite fraction, which the drift correction holds on its
 * loop, overshot 0 and 1 by up to 4e-5): excursions within 1e-4 of the range's span (of the
 * bound, or 1, if the range is open on one side) are that round-off, not a departure. */
static double range_tolerance(double lo, double hi) {
    if (isfinite(lo) && isfinite(hi)) return 1e-4 * (hi - lo);
    const double bound = isfinite(lo) ? fabs(lo) : isfinite(hi) ? fabs(hi) : 1.0;
    return 1e-4 * (bound > 1.0 ? bound : 1.0);
}

static void check_ranges(Core* c) {
    for (size_t i = 0; i < MODEL.nx; i++) {
        const double tol = range_tolerance(c->x_lo[i], c->x_hi[i]);
        const int out = c->x[i] < c->x_lo[i] - tol || c->x[i] > c->x_hi[i] + tol;
        if (out && !c->outside[i]) {
            const int high = c->x[i] > c->x_hi[i] + tol;
            core_log(c, CORE_WARNING, "logStatusWarning", "%s: state %s = %g is %s its declared %s %g at t = %g s",
                     MODEL.identifier, MODEL.x_names[i], c->x[i], high ? "above" : "below", high ? "max" : "min",
                     high ? c->x_hi[i] : c->x_lo[i], c->time);
        }
        c->outside[i] = out;
    }
}

int core_initialized(Core* c) {
    c->hn = 0;
    c->arg[0] = c->p;
    c->res[0] = c->x_lo;
    c->res[1] = c->x_hi;
    if (MODEL.nx && MODEL.lim(c->arg, c->res, c->iw, c->w, 0)) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: evaluating the states' ranges failed", MODEL.identifier);
        return CORE_ERROR;
    }
    memset(c->outside, 0, MODEL.nx * sizeof(int));
    check_ranges(c);
    return record_history(c, c->time, c->x);
}

int core_completed_step(Core* c) {
    check_ranges(c);
    return record_history(c, c->time, c->x);
}

/* ---- evaluation of the generated functions ---- */

static int eval(Core* c, model_function f, double t, const double* x, double* out) {
    if (delayed_values(c, t, x)) return 1;
    c->arg[0] = x;
    c->arg[1] = c->u;
    c->arg[2] = c->p;
    c->arg[3] = c->d;
    c->res[0] = out;
    return f(c->arg, c->res, c->iw, c->w, 0);
}

/* evaluate f into buffer unless *valid says it is current (outputs and derivatives are cached
 * until a set or a step changes what they depend on) */
static int update(Core* c, model_function f, double* buffer, int* valid, const char* what) {
    if (*valid) return CORE_OK;
    if (eval(c, f, c->time, c->x, buffer)) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: evaluating the %s failed", MODEL.identifier, what);
        return CORE_ERROR;
    }
    *valid = 1;
    return CORE_OK;
}

static int update_outputs(Core* c) {
    int status = update(c, MODEL.out, c->y, &c->y_valid, "outputs");
#if defined(COSIM_HOSTILE) && COSIM_HOSTILE == HOSTILE_NAN
    if (c->time >= COSIM_HOSTILE_TIME)
        for (size_t i = 0; i < MODEL.ny; i++) c->y[i] = NAN;
#endif
    return status;
}
static int update_derivatives(Core* c) { return update(c, MODEL.ode, c->dx, &c->dx_valid, "derivatives"); }

static void invalidate(Core* c) { c->y_valid = c->dx_valid = c->jac_valid = 0; }

/* Model Exchange's time: what the outputs, derivatives and Jacobians are evaluated at (a delay's
 * values depend on it), so the cached ones are stale once it moves */
void core_set_time(Core* c, double time) {
    c->time = time;
    invalidate(c);
}

static int settable_now(Core* c, VariableKind kind) {
    int before_run = c->mode == MODE_INSTANTIATED || c->mode == MODE_INITIALIZATION;
    switch (kind) {
        case KIND_INPUT: return c->mode != MODE_TERMINATED && c->mode != MODE_ERROR;
        case KIND_STATE: case KIND_PARAMETER: case KIND_MAX_STEP: case KIND_SUBSTEPS: return before_run;
        default: return 0;
    }
}

int core_get_real(Core* c, const unsigned vr[], size_t n, double values[]) {
    for (size_t k = 0; k < n; k++) {
        size_t i;
        switch (core_kind(vr[k], &i)) {
            case KIND_TIME: values[k] = c->time; break;
            case KIND_STATE: values[k] = c->x[i]; break;
            case KIND_DERIVATIVE:
                if (update_derivatives(c)) return CORE_ERROR;
                values[k] = c->dx[i];
                break;
            case KIND_INPUT: values[k] = c->u[i]; break;
            case KIND_OUTPUT:
                if (update_outputs(c)) return CORE_ERROR;
                values[k] = c->y[i];
                break;
            case KIND_PARAMETER: values[k] = c->p[i]; break;
            case KIND_MAX_STEP: values[k] = c->max_step; break;
            default:
                core_log(c, CORE_ERROR, "logStatusError", "%s: no Real variable has value reference %u",
                         MODEL.identifier, vr[k]);
                return CORE_ERROR;
        }
    }
    return CORE_OK;
}

int core_set_real(Core* c, const unsigned vr[], size_t n, const double values[]) {
    for (size_t k = 0; k < n; k++) {
        size_t i;
        VariableKind kind = core_kind(vr[k], &i);
        if (kind == KIND_UNKNOWN || kind == KIND_SUBSTEPS) {
            core_log(c, CORE_ERROR, "logStatusError", "%s: no Real variable has value reference %u",
                     MODEL.identifier, vr[k]);
            return CORE_ERROR;
        }
        if (!settable_now(c, kind)) {
            core_log(c, CORE_ERROR, "logStatusError", "%s: variable %s cannot be set in this state",
                     MODEL.identifier, core_variable_name(vr[k]));
            return CORE_ERROR;
        }
        switch (kind) {
            case KIND_STATE: c->x[i] = values[k]; break;
            case KIND_INPUT: c->u[i] = values[k]; break;
            case KIND_PARAMETER: c->p[i] = values[k]; break;
            case KIND_MAX_STEP:
                if (!(values[k] > 0)) {
                    core_log(c, CORE_ERROR, "logStatusError", "%s: cs_max_step must be > 0, not %g",
                             MODEL.identifier, values[k]);
                    return CORE_ERROR;
                }
                c->max_step = values[k];
                break;
            default: break;
        }
    }
    invalidate(c);
    return CORE_OK;
}

int core_get_integer(Core* c, const unsigned vr[], size_t n, int values[]) {
    for (size_t k = 0; k < n; k++) {
        size_t i;
        if (core_kind(vr[k], &i) != KIND_SUBSTEPS) {
            core_log(c, CORE_ERROR, "logStatusError", "%s: no Integer variable has value reference %u",
                     MODEL.identifier, vr[k]);
            return CORE_ERROR;
        }
        values[k] = c->substeps;
    }
    return CORE_OK;
}

int core_set_integer(Core* c, const unsigned vr[], size_t n, const int values[]) {
    for (size_t k = 0; k < n; k++) {
        size_t i;
        if (core_kind(vr[k], &i) != KIND_SUBSTEPS) {
            core_log(c, CORE_ERROR, "logStatusError", "%s: no Integer variable has value reference %u",
                     MODEL.identifier, vr[k]);
            return CORE_ERROR;
        }
        if (!settable_now(c, KIND_SUBSTEPS) || values[k] < 1) {
            core_log(c, CORE_ERROR, "logStatusError", "%s: cs_substeps must be >= 1 and set before initialization",
                     MODEL.identifier);
            return CORE_ERROR;
        }
        c->substeps = values[k];
    }
    return CORE_OK;
}

int core_derivatives(Core* c, double dx[], size_t n) {
    if (n != MODEL.nx) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: %zu derivatives asked for, the model has %zu states",
                 MODEL.identifier, n, MODEL.nx);
        return CORE_ERROR;
    }
    if (update_derivatives(c)) return CORE_ERROR;
    memcpy(dx, c->dx, n * sizeof(double));
    return CORE_OK;
}

int core_directional(Core* c, const unsigned unknown[], size_t n_unknown, const unsigned known[], size_t n_known,
                     const double seed[], double sensitivity[]) {
    /* one evaluation of the full Jacobians serves every call until the time, states, inputs or
     * parameters change (a master asks for dtau/dtheta and dtau/domega in two calls) */
    if (!c->jac_valid) {
        if (delayed_values(c, c->time, c->x)) goto failed;
        c->arg[0] = c->x;
        c->arg[1] = c->u;
        c->arg[2] = c->p;
        c->arg[3] = c->d;
        c->res[0] = c->jyx; c->res[1] = c->jyu; c->res[2] = c->jfx; c->res[3] = c->jfu;
        if (MODEL.jac(c->arg, c->res, c->iw, c->w, 0)) goto failed;
        c->jac_valid = 1;
    }
    for (size_t k = 0; k < n_unknown; k++) {
        size_t row;
        VariableKind kind = core_kind(unknown[k], &row);
        const double *by_x, *by_u;
        size_t rows;
        if (kind == KIND_OUTPUT) { by_x = c->jyx; by_u = c->jyu; rows = MODEL.ny; }
        else if (kind == KIND_DERIVATIVE) { by_x = c->jfx; by_u = c->jfu; rows = MODEL.nx; }
        else if (kind == KIND_STATE) { by_x = NULL; by_u = NULL; rows = 0; }  /* a state output: itself */
        else {
            core_log(c, CORE_ERROR, "logStatusError", "%s: no derivative of %s (only of outputs and state derivatives)",
                     MODEL.identifier, core_variable_name(unknown[k]));
            return CORE_ERROR;
        }
        double sum = 0;
        for (size_t j = 0; j < n_known; j++) {
            size_t col;
            VariableKind known_kind = core_kind(known[j], &col);
            if (known_kind == KIND_STATE) {
                sum += seed[j] * (by_x ? by_x[row + rows * col] : (col == row ? 1.0 : 0.0));
            } else if (known_kind == KIND_INPUT) {
                sum += seed[j] * (by_u ? by_u[row + rows * col] : 0.0);
            } else {
                core_log(c, CORE_ERROR, "logStatusError", "%s: no derivative with respect to %s (only states and inputs)",
                         MODEL.identifier, core_variable_name(known[j]));
                return CORE_ERROR;
            }
        }
        sensitivity[k] = sum;
    }
    return CORE_OK;
failed:
    core_log(c, CORE_ERROR, "logStatusError", "%s: evaluating the Jacobians failed at t = %g s", MODEL.identifier, c->time);
    return CORE_ERROR;
}

int core_set_states(Core* c, const double x[], size_t n) {
    if (n != MODEL.nx) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: %zu states given, the model has %zu",
                 MODEL.identifier, n, MODEL.nx);
        return CORE_ERROR;
    }
    memcpy(c->x, x, n * sizeof(double));
    invalidate(c);
    return CORE_OK;
}

int core_get_states(Core* c, double x[], size_t n) {
    if (n != MODEL.nx) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: %zu states asked for, the model has %zu",
                 MODEL.identifier, n, MODEL.nx);
        return CORE_ERROR;
    }
    memcpy(x, c->x, n * sizeof(double));
    return CORE_OK;
}

/* One classical RK4 substep of the states from ts to ts + dt, the inputs held.  The states are
 * checked at every substep: a long step (an importer's warm-up held in one 2 s step) then names
 * the substep where a state overflowed, not the step's end; the instance is left at that time. */
static int rk4_substep(Core* c, double ts, double dt) {
    const size_t nx = MODEL.nx;
    if (eval(c, MODEL.ode, ts, c->x, c->k1)) goto failed;
    for (size_t i = 0; i < nx; i++) c->xtmp[i] = c->x[i] + 0.5 * dt * c->k1[i];
    if (eval(c, MODEL.ode, ts + 0.5 * dt, c->xtmp, c->k2)) goto failed;
    for (size_t i = 0; i < nx; i++) c->xtmp[i] = c->x[i] + 0.5 * dt * c->k2[i];
    if (eval(c, MODEL.ode, ts + 0.5 * dt, c->xtmp, c->k3)) goto failed;
    for (size_t i = 0; i < nx; i++) c->xtmp[i] = c->x[i] + dt * c->k3[i];
    if (eval(c, MODEL.ode, ts + dt, c->xtmp, c->k4)) goto failed;
    for (size_t i = 0; i < nx; i++)
        c->x[i] += dt / 6.0 * (c->k1[i] + 2.0 * c->k2[i] + 2.0 * c->k3[i] + c->k4[i]);
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(c->x[i])) {
            c->time = ts + dt;
            invalidate(c);
            core_log(c, CORE_ERROR, "logStatusError", "%s: state %s is not finite (%g) at t = %g s",
                     MODEL.identifier, MODEL.x_names[i], c->x[i], c->time);
            return CORE_ERROR;
        }
    }
    return CORE_OK;
failed:
    c->time = ts;
    invalidate(c);
    core_log(c, CORE_ERROR, "logStatusError", "%s: evaluating the derivatives failed in the substep from t = %g s",
             MODEL.identifier, ts);
    return CORE_ERROR;
}

/* Co-simulation: the inputs are held over the step (zero-order hold) and the states advanced
 * by classical RK4 in max(cs_substeps, ceil(h / cs_max_step)) equal substeps. */
int core_do_step(Core* c, double t, double h) {
    const size_t nx = MODEL.nx;
#ifdef COSIM_HOSTILE
    if (hostile_step(c)) return CORE_ERROR;
#endif
    if (h < 0) {
        core_log(c, CORE_ERROR, "logStatusError", "%s: negative communication step %g", MODEL.identifier, h);
        return CORE_ERROR;
    }
    if (fabs(t - c->time) > 1e-9 * (1 + fabs(t))) {
        core_log(c, CORE_WARNING, "logStatusWarning", "%s: doStep from t = %.17g but the instance is at %.17g",
                 MODEL.identifier, t, c->time);
    }
    long steps = (long)ceil(h / c->max_step - 1e-9);
    if (steps < c->substeps) steps = c->substeps;
    const double dt = steps ? h / (double)steps : 0.0;
    for (long s = 0; s < steps; s++) {
        const double ts = t + (double)s * dt;
        if (nx && rk4_substep(c, ts, dt)) return CORE_ERROR;
        if (record_history(c, ts + dt, c->x)) return CORE_ERROR;  /* the inputs held over the step */
    }
    c->time = t + h;
    invalidate(c);
    check_ranges(c);
    return CORE_OK;
}

/* ---- FMU state ---- */

typedef struct {
    CoreMode mode;
    double time, max_step;
    int substeps;
    size_t hn;        /* delay history samples that follow x, u, p */
    double values[];  /* x, u, p, then the history's times (hn) and values (hn x nd) */
} Snapshot;

static size_t snapshot_bytes(size_t hn) {
    return sizeof(Snapshot) + (MODEL.nx + MODEL.nu + MODEL.np + hn * (1 + MODEL.nd)) * sizeof(double);
}

size_t core_snapshot_size(const void* snapshot) { return snapshot_bytes(((const Snapshot*)snapshot)->hn); }

void* core_snapshot(Core* c, void* reuse) {
    Snapshot* s = realloc(reuse, snapshot_bytes(c->hn));
    if (!s) return NULL;
    s->mode = c->mode;
    s->time = c->time;
    s->max_step = c->max_step;
    s->substeps = c->substeps;
    s->hn = c->hn;
    double* v = s->values;
    memcpy(v, c->x, MODEL.nx * sizeof(double)); v += MODEL.nx;
    memcpy(v, c->u, MODEL.nu * sizeof(double)); v += MODEL.nu;
    memcpy(v, c->p, MODEL.np * sizeof(double)); v += MODEL.np;
    if (c->hn) {
        memcpy(v, c->ht, c->hn * sizeof(double)); v += c->hn;
        memcpy(v, c->hv, c->hn * MODEL.nd * sizeof(double));
    }
    return s;
}

int core_restore(Core* c, const void* snapshot) {
    const Snapshot* s = snapshot;
    if (reserve_history(c, s->hn)) return CORE_ERROR;
    c->mode = s->mode;
    c->time = s->time;
    c->max_step = s->max_step;
    c->substeps = s->substeps;
    const double* v = s->values;
    memcpy(c->x, v, MODEL.nx * sizeof(double)); v += MODEL.nx;
    memcpy(c->u, v, MODEL.nu * sizeof(double)); v += MODEL.nu;
    memcpy(c->p, v, MODEL.np * sizeof(double)); v += MODEL.np;
    c->hn = s->hn;
    if (s->hn) {
        memcpy(c->ht, v, s->hn * sizeof(double)); v += s->hn;
        memcpy(c->hv, v, s->hn * MODEL.nd * sizeof(double));
    }
    invalidate(c);
    return CORE_OK;
}

void core_serialize(const void* snapshot, unsigned char* bytes) {
    memcpy(bytes, snapshot, core_snapshot_size(snapshot));
}

void* core_deserialize(const unsigned char* bytes, size_t size) {
    if (size < sizeof(Snapshot)) return NULL;
    Snapshot head;
    memcpy(&head, bytes, sizeof head);
    if (size != snapshot_bytes(head.hn)) return NULL;
    void* s = malloc(size);
    if (s) memcpy(s, bytes, size);
    return s;
}
