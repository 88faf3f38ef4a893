/* The per-model callbacks of the cosim FMI layer.
 *
 * The build generates one model.c per Modelica model; it defines the single object `MODEL`
 * below.  Everything FMI-specific (fmi2.c, fmi3.c) and the integrator (core.c) is generic and
 * only sees this description: sizes, start values, names and three functions,
 *     der(x) = ode(x, u, p, d),    y = out(x, u, p, d)    and    (e, T) = dly(x, u, p),
 * all produced by CasADi's C code generation (with jac, their Jacobians, and lim, the states'
 * declared ranges).  d holds the model's delay(e, T) values: each
 * expression e as it was a delay time T ago, which the core looks up in the history of e it
 * records (core.c); a model without delay() has nd = 0.
 */
#ifndef COSIM_MODEL_H
#define COSIM_MODEL_H

#include <stddef.h>

typedef long long int model_int;  /* CasADi's casadi_int */

/* the signature of a CasADi-generated function: arg = {x, u, p, d}, res = {xdot} or {y};
 * for dly, arg = {x, u, p}, res = {e, T} */
typedef int (*model_function)(const double** arg, double** res, model_int* iw, double* w, int mem);

typedef struct {
    const char* identifier;
    const char* token;          /* FMI 2 guid / FMI 3 instantiationToken */
    size_t nx, nu, ny, np, nd;
    const double* x_start;
    const double* u_start;
    const double* p_start;
    const char* const* x_names;
    const char* const* u_names;
    const char* const* y_names;
    const char* const* p_names;
    model_function ode;
    model_function out;
    model_function dly;
    model_function jac;         /* (x, u, p, d) -> dy/dx, dy/du, dxdot/dx, dxdot/du, dense, column major */
    model_function lim;         /* (p) -> lowest, highest value of each state (its Modelica min, max) */
    size_t sz_arg, sz_res, sz_iw, sz_w;  /* the largest of the functions' work sizes */
} ModelDescription;

extern const ModelDescription MODEL;

#endif
