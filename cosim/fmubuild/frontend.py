"""Modelica -> explicit CasADi functions, through pymoca.

pymoca flattens a model into residual equations over CasADi expressions.  The FMI layer needs
explicit functions ``der(x) = f(x, u, p, d)`` and ``y = g(x, u, p, d)``, so the equations are put in
causal order here: repeatedly take an equation with a single unknown left, check that it is
affine in that unknown (its derivative does not depend on it) and solve it.  An equation that
is not affine in its last unknown, or a set of equations where no equation has a single unknown
(an algebraic loop), is an error naming the equations.

``delay(expr, delayTime)`` (Modelica's operator; pymoca 0.12 takes the two-argument form, whose
delayTime must be a parameter expression, so that delayMax is delayTime itself) becomes an
argument ``d`` of both functions: the value of ``expr`` a delayTime ago, which the FMI layer
looks up in a history it keeps; ``delays(x, u, p) -> (expr, delayTime)`` gives it what to record.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca


class ModelError(ValueError):
    """A Modelica model that the build cannot turn into explicit equations."""


def _patch_casadi() -> None:
    # pymoca 0.12 uses the Python 2 division hooks, which CasADi 3.8 no longer defines
    for cls in (ca.MX, ca.SX, ca.DM):
        if not hasattr(cls, "__div__"):
            cls.__div__ = cls.__truediv__
            cls.__rdiv__ = cls.__rtruediv__
        # pymoca looks Modelica's elementary functions up as methods of the expression; CasADi
        # names the inverse trigonometric ones after numpy
        for modelica, numpy_name in (("acos", "arccos"), ("asin", "arcsin"), ("atan", "arctan")):
            if not hasattr(cls, modelica):
                setattr(cls, modelica, getattr(cls, numpy_name))


@dataclass(frozen=True)
class Variable:
    name: str
    start: float
    description: str = ""
    unit: str = ""
    min: float | None = None  # the Modelica min/max when they are numbers (an expression has none here)
    max: float | None = None


@dataclass(frozen=True)
class ExplicitModel:
    """A model in explicit form: ``ode(x, u, p, d) -> der(x)``, ``out(x, u, p, d) -> y``, with
    ``d`` the delayed values and ``delays(x, u, p) -> (expr, delayTime)`` what they delay;
    ``ranges(p) -> (lo, hi)`` the states' declared min and max (parameter expressions allowed)."""

    name: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    ode: ca.Function
    out: ca.Function
    delays: ca.Function
    ranges: ca.Function
    number_of_delays: int = 0
    calculated: tuple[str, ...] = ()  # outputs that are calculated parameters (after the true outputs)


def _variable(var, value=None) -> Variable:
    """Our description of a pymoca variable; ``value`` replaces its start (parameters)."""
    start = var.start if value is None else value
    try:
        start = float(start)
    except (TypeError, ValueError):  # a start given by an expression: the FMU starts from 0
        start = 0.0
    return Variable(name=var.symbol.name(), start=start, description=str(getattr(var, "comment", "") or ""),
                    unit=str(getattr(var, "unit", "") or ""), min=_literal(getattr(var, "min", None)),
                    max=_literal(getattr(var, "max", None)))


def _literal(bound) -> float | None:
    """A min or max that is a finite number; None for unset (pymoca's +-inf or NaN) and for a
    parameter expression, which the modelDescription cannot state (the C layer still checks a
    state's, ``ranges``)."""
    if bound is None or isinstance(bound, (ca.MX, ca.SX)):
        return None
    try:
        value = float(bound)
    except (TypeError, ValueError):
        return None
    return value if value == value and abs(value) != float("inf") else None


def _comments(folder: Path, name: str) -> dict[str, str]:
    """Description strings of the model's variables, from the Modelica text (the flattened model
    drops them): the model's own declarations first, then those of the classes it extends."""
    from pymoca import parser

    package, _, model = name.rpartition(".")
    text = "\n".join(f.read_text() for f in sorted(Path(folder).glob("*.mo")))
    tree = parser.parse(text)
    classes = tree.classes[package].classes if package else tree.classes
    found: dict[str, str] = {}

    def visit(cls) -> None:
        for symbol_name, symbol in cls.symbols.items():
            if symbol.comment:
                found.setdefault(symbol_name, str(symbol.comment))
        for base in cls.extends:
            if base.component.name in classes:
                visit(classes[base.component.name])

    visit(classes[model])
    return found


def _split_parameters(parameters) -> tuple[list, list]:
    """Free parameters (a number) and calculated ones (bound to an expression of others), the
    calculated ones' expressions in terms of free parameters only."""
    free = [v for v in parameters if not isinstance(v.value, (ca.MX, ca.SX))]
    calculated = [v for v in parameters if isinstance(v.value, (ca.MX, ca.SX))]
    syms = [v.symbol for v in calculated]
    for _ in range(len(calculated)):  # a calculated parameter may use another one
        for v in calculated:
            v.value = _bind(v.value, syms, [w.value for w in calculated])
    return free, calculated


def _bound(value, default: float):
    """A state's min or max as pymoca gives it: a number, an expression, or None/NaN if unset."""
    if value is None:
        return default
    if isinstance(value, (ca.MX, ca.SX)):
        return value
    value = float(value)
    return default if value != value else value


def _bind(expr, symbols: list, values: list) -> ca.MX:
    expr = ca.MX(expr)
    return ca.substitute([expr], symbols, values)[0] if symbols else expr


def _causalise(name: str, equations: list, unknowns: dict) -> dict[str, ca.MX]:
    """Solve the equations one unknown at a time (each affine in the one it solves), in causal
    order; an algebraic loop, a non-affine or an overdetermined equation is a ModelError."""
    solved: dict[str, ca.MX] = {}
    pending = list(range(len(equations)))
    while pending:
        progress = False
        for i in list(pending):
            eq = equations[i]
            left = [v for n, v in unknowns.items() if n not in solved and ca.depends_on(eq, v)]
            if len(left) > 1:
                continue
            if not left:
                raise ModelError(f"{name}: equation {i + 1} ({eq}) determines no unknown (overdetermined)")
            var = left[0]
            slope = ca.jacobian(eq, var)
            if ca.depends_on(slope, var):
                raise ModelError(f"{name}: equation {i + 1} is not affine in {var.name()}: {eq}")
            value = -ca.substitute(eq, var, ca.MX(0)) / slope
            solved[var.name()] = value
            # substitute the solution into every pending equation
            for j in pending:
                if j != i:
                    equations[j] = ca.substitute(equations[j], var, value)
            pending.remove(i)
            progress = True
        if not progress:
            names = sorted({v.name() for i in pending for n, v in unknowns.items()
                            if n not in solved and ca.depends_on(equations[i], v)})
            raise ModelError(f"{name}: algebraic loop among equations {[i + 1 for i in pending]} "
                             f"in {', '.join(names)}")
    return solved


def load_model(folder: Path, name: str) -> ExplicitModel:
    """Flatten ``name`` (e.g. ``SMAActuators.SMAWire``) from the .mo files in ``folder``.

    pymoca's flat model, causalised (``_causalise``), with the delays and the calculated
    parameters bound; kept as one pass over the flat model (about 60 lines) so that the names it
    collects are at hand for the explicit functions."""
    _patch_casadi()
    from pymoca.backends.casadi.api import transfer_model

    try:
        m = transfer_model(str(folder), name, {"replace_constant_values": True, "cache": False})
    except Exception as exc:  # pymoca raises bare Exceptions and parser errors
        raise ModelError(f"{name}: pymoca cannot flatten the model: {exc}") from None
    states = [s.symbol for s in m.states]
    ders = [s.symbol for s in m.der_states]
    delayed = set(m.delay_states)  # pymoca lists the symbol of each delay() among the inputs
    inputs = [s.symbol for s in m.inputs if s.symbol.name() not in delayed]
    d_syms = [s.symbol for s in m.inputs if s.symbol.name() in delayed]
    free, calculated = _split_parameters(m.parameters)
    params = [s.symbol for s in free]
    algebraic = [s.symbol for s in m.alg_states]
    unknowns = {v.name(): v for v in ders + algebraic}
    bound = ([v.symbol for v in calculated], [v.value for v in calculated])
    equations = [_bind(e, *bound) for e in m.equations]
    if len(equations) != len(unknowns):
        raise ModelError(f"{name}: {len(equations)} equations for {len(unknowns)} unknowns")
    solved = _causalise(name, equations, unknowns)
    x, u, p, d = ca.vertcat(*states), ca.vertcat(*inputs), ca.vertcat(*params), ca.vertcat(*d_syms)
    xdot = ca.vertcat(*[solved[d.name()] for d in ders])
    by_name = {v.symbol.name(): v for v in list(m.states) + list(m.inputs) + list(m.alg_states)}
    # an output is a state or an input itself, or an algebraic variable that was solved
    output_symbols = [solved.get(o, by_name[o].symbol) for o in m.outputs]
    # a calculated parameter (a parameter bound to an expression of others, e.g. Eq 17's time
    # constant) is computed like an output, from the parameters; the modelDescription declares it
    # a calculatedParameter
    output_symbols += [v.value for v in calculated]
    y = ca.vertcat(*output_symbols)
    ode = ca.Function("ode", [x, u, p, d], [xdot], ["x", "u", "p", "d"], ["xdot"])
    out = ca.Function("out", [x, u, p, d], [y], ["x", "u", "p", "d"], ["y"])
    order = [m.delay_states.index(s.name()) for s in d_syms]
    known = [unknowns[n] for n in solved]  # a delay's arguments may name algebraic variables
    values = [solved[n] for n in solved]

    def explicit(e):
        return ca.substitute([ca.MX(e)], known, values)[0] if known else ca.MX(e)

    exprs = [explicit(_bind(m.delay_arguments[i].expr, *bound)) for i in order]
    times = [explicit(_bind(m.delay_arguments[i].duration, *bound)) for i in order]
    for e, t in zip(exprs, times):
        if any(ca.depends_on(t, v) for v in states + inputs + d_syms):
            raise ModelError(f"{name}: delay({e}, {t}): the delay time must be a parameter expression")
        if any(ca.depends_on(e, v) for v in d_syms):
            raise ModelError(f"{name}: delay({e}, ...) of a delayed value is not supported")
    delays = ca.Function("delays", [x, u, p], [ca.vertcat(*exprs), ca.vertcat(*times)], ["x", "u", "p"],
                         ["expr", "delay_time"])
    lo = [_bind(_bound(v.min, -ca.inf), *bound) for v in m.states]
    hi = [_bind(_bound(v.max, ca.inf), *bound) for v in m.states]
    for v, e in zip(m.states, lo + hi):
        if any(ca.depends_on(e, w) for w in states + inputs + d_syms + algebraic):
            raise ModelError(f"{name}: the min or max of {v.symbol.name()} must be a parameter expression")
    ranges = ca.Function("ranges", [p], [ca.vertcat(*lo) if lo else ca.MX(0, 1), ca.vertcat(*hi) if hi else ca.MX(0, 1)],
                         ["p"], ["lo", "hi"])
    comments = _comments(folder, name)
    describe = lambda v: replace(v, description=v.description or comments.get(v.name, ""))  # noqa: E731
    return ExplicitModel(
        name=name,
        states=tuple(describe(_variable(v)) for v in m.states),
        inputs=tuple(describe(_variable(v)) for v in m.inputs if v.symbol.name() not in delayed),
        outputs=tuple(describe(_variable(by_name[o])) for o in m.outputs)
        + tuple(describe(_variable(v, 0.0)) for v in calculated),
        parameters=tuple(describe(_variable(v, v.value)) for v in free),
        ode=ode, out=out, delays=delays, ranges=ranges, number_of_delays=len(d_syms),
        calculated=tuple(v.symbol.name() for v in calculated),
    )
