"""The modelDescription.xml of the project's FMUs (FMI 2.0 and 3.0): value references as the C
core lays them out, units, variables, and the ModelStructure with its dependencies."""

from __future__ import annotations

import re
from dataclasses import dataclass
from xml.etree import ElementTree as ET

import casadi as ca

from .frontend import ExplicitModel

DEFAULT_STEP = 1e-4  # s, the integrator's default longest substep (converged: tests/test_fmus.py)


# ---------------------------------------------------------------- value references

@dataclass(frozen=True)
class Layout:
    """Value references as core.h lays them out (unique over all variable types)."""

    nx: int
    nu: int
    ny: int
    np: int

    def state(self, i: int) -> int: return 1 + i
    def derivative(self, i: int) -> int: return 1 + self.nx + i
    def input(self, i: int) -> int: return 1 + 2 * self.nx + i
    def output(self, i: int) -> int: return 1 + 2 * self.nx + self.nu + i
    def parameter(self, i: int) -> int: return 1 + 2 * self.nx + self.nu + self.ny + i
    @property
    def max_step(self) -> int: return 1 + 2 * self.nx + self.nu + self.ny + self.np
    @property
    def substeps(self) -> int: return self.max_step + 1


def layout_of(model: ExplicitModel) -> Layout:
    return Layout(len(model.states), len(model.inputs), len(model.outputs), len(model.parameters))


def dependencies(model: ExplicitModel) -> tuple[list[list[tuple[str, int]]], list[list[tuple[str, int]]]]:
    """Which states and inputs each output and each state derivative depends on: the structural
    sparsity of their Jacobians (ModelStructure's ``dependencies``)."""
    x, u = ca.SX.sym("x", len(model.states)), ca.SX.sym("u", len(model.inputs))
    p, d = ca.SX.sym("p", len(model.parameters)), ca.SX.sym("d", model.number_of_delays)
    found = []
    for expr in (model.out.expand()(x, u, p, d), model.ode.expand()(x, u, p, d)):
        rows = [[] for _ in range(expr.shape[0])]
        for kind, v in (("state", x), ("input", u)):
            sp = ca.jacobian(expr, v).sparsity()
            for r, c in zip(*sp.get_triplet()):
                rows[r].append((kind, c))
        found.append(rows)
    return found[0], found[1]


# ---------------------------------------------------------------- modelDescription.xml

def _units(model: ExplicitModel) -> list[str]:
    seen = []
    for v in (*model.states, *model.inputs, *model.outputs, *model.parameters):
        if (v.unit or "1") not in seen:
            seen.append(v.unit or "1")
    for unit in ("s", "1"):
        if unit not in seen:
            seen.append(unit)
    return seen


# SI base units (FMI's BaseUnit attributes) of the symbols the Modelica package uses
_BASE = {"1": {}, "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1}, "mol": {"mol": 1},
         "cd": {"cd": 1}, "rad": {"rad": 1},
         "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
         "V": {"kg": 1, "m": 2, "s": -3, "A": -1}, "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
         "Pa": {"kg": 1, "m": -1, "s": -2}}


def base_unit(unit: str) -> dict[str, int]:
    """The SI base exponents of a Modelica unit string (``"J/(kg.K)"`` -> m2 s-2 K-1): symbols
    with an optional integer exponent (``m2``), joined by ``.`` (times) and ``/`` (divided by, left
    to right), grouped by parentheses.  An unknown symbol is a ValueError naming it."""
    tokens = re.findall(r"\(|\)|\.|/|[A-Za-z]+-?\d*|\d+", unit)
    if "".join(tokens) != unit.replace(" ", ""):
        raise ValueError(f"unit {unit!r}: cannot read it")
    pos = 0

    def factor() -> dict[str, int]:
        nonlocal pos
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            value = product()
            pos += 1  # the closing parenthesis
            return value
        m = re.fullmatch(r"([A-Za-z]+|1)(-?\d*)", tok)
        if not m or m.group(1) not in _BASE:
            raise ValueError(f"unit {unit!r}: unknown symbol {tok!r}")
        power = int(m.group(2)) if m.group(2) else 1
        return {k: v * power for k, v in _BASE[m.group(1)].items()}

    def product() -> dict[str, int]:
        nonlocal pos
        total = dict(factor())
        while pos < len(tokens) and tokens[pos] in (".", "/"):
            sign = 1 if tokens[pos] == "." else -1
            pos += 1
            for k, v in factor().items():
                total[k] = total.get(k, 0) + sign * v
        return {k: v for k, v in total.items() if v}

    return product()


def _attrs(**kw) -> dict[str, str]:
    return {k: str(v) for k, v in kw.items() if v not in (None, "")}


def _number(value: float) -> str:
    return repr(float(value))


def model_description(model: ExplicitModel, identifier: str, token: str, fmi_version: str,
                      generation_tool: str, source_files: list[str] = ()) -> bytes:
    """The modelDescription.xml of one FMU, FMI 2.0 or 3.0, with the core's value references.

    Long on purpose: it writes the XML top to bottom in the standard's element order, and the
    FMI 2.0 / 3.0 differences sit beside each other where they occur (split, the order of the
    elements would be spread over several functions)."""
    lay = layout_of(model)
    fmi3 = fmi_version == "3.0"
    root = ET.Element("fmiModelDescription", _attrs(
        fmiVersion=fmi_version, modelName=model.name,
        **({"instantiationToken": token} if fmi3 else {"guid": token}),
        description=f"{model.name} from the cosim Modelica package (modelica/)",
        generationTool=generation_tool, variableNamingConvention="structured",
        **({} if fmi3 else {"numberOfEventIndicators": "0"})))
    state_flags = {"canGetAndSetFMUState" if fmi3 else "canGetAndSetFMUstate": "true",
                   "canSerializeFMUState" if fmi3 else "canSerializeFMUstate": "true"}
    if not fmi3:
        state_flags["canNotUseMemoryManagementFunctions"] = "true"
    state_flags["providesDirectionalDerivatives" if fmi3 else "providesDirectionalDerivative"] = "true"
    kinds = [ET.SubElement(root, "ModelExchange", {"modelIdentifier": identifier, **state_flags}),
             ET.SubElement(root, "CoSimulation", {"modelIdentifier": identifier,
                                                  "canHandleVariableCommunicationStepSize": "true", **state_flags})]
    if source_files and not fmi3:  # FMI 2 lists the sources per interface; FMI 3 in buildDescription.xml
        for kind in kinds:
            files = ET.SubElement(kind, "SourceFiles")
            for name in source_files:
                ET.SubElement(files, "File", {"name": name})
    units = ET.SubElement(root, "UnitDefinitions")

    def define(unit: str) -> None:
        element = ET.SubElement(units, "Unit", {"name": unit})
        ET.SubElement(element, "BaseUnit", {k: str(v) for k, v in sorted(base_unit(unit).items())})

    for unit in _units(model):
        define(unit)
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0", "stopTime": "1", "stepSize": _number(DEFAULT_STEP)})
    variables = ET.SubElement(root, "ModelVariables")
    index: dict[int, int] = {}  # value reference -> 1-based position in ModelVariables (FMI 2)
    output_names = {v.name for v in model.outputs}

    def add(name, vr, causality, variability, description="", unit="", start=None, initial=None,
            derivative_of=None, kind="Real", bounds=None):
        index[vr] = len(variables) + 1
        if kind == "Real" and not unit:
            unit = "1"  # dimensionless, said so
        # the Modelica min/max where they are numbers (a bound that is a parameter expression,
        # the wire's T <= T_max, is checked by the C layer at run time instead)
        low, high = (None, None) if bounds is None else (bounds.min, bounds.max)
        limits = {"min": None if low is None else _number(low), "max": None if high is None else _number(high)}
        if fmi3:
            tag = "Float64" if kind == "Real" else "Int32"
            derivative = None if derivative_of is None else derivative_of
            ET.SubElement(variables, tag, _attrs(
                name=name, valueReference=vr, description=description, causality=causality,
                variability=variability, initial=initial, derivative=derivative, unit=unit, **limits,
                start=None if start is None else (_number(start) if kind == "Real" else int(start))))
        else:
            sv = ET.SubElement(variables, "ScalarVariable", _attrs(
                name=name, valueReference=vr, description=description, causality=causality,
                variability=variability, initial=initial))
            derivative = None if derivative_of is None else index[derivative_of]
            ET.SubElement(sv, kind, _attrs(
                unit=unit, derivative=derivative, **limits,
                start=None if start is None else (_number(start) if kind == "Real" else int(start))))

    if fmi3:  # FMI 3 requires the independent variable; FMI 2 makes it optional (and FMI Library rejects it)
        add("time", 0, "independent", "continuous", "simulation time", unit="s")
    # a state that is also an output (theta of the standalone joint) is one variable, an output
    for i, v in enumerate(model.states):
        add(v.name, lay.state(i), "output" if v.name in output_names else "local", "continuous",
            v.description, v.unit, start=v.start, initial="exact", bounds=v)
    for i, v in enumerate(model.states):
        add(f"der({v.name})", lay.derivative(i), "local", "continuous", f"time derivative of {v.name}",
            f"{v.unit or '1'}/s", derivative_of=lay.state(i), initial="calculated")
    for i, v in enumerate(model.inputs):
        add(v.name, lay.input(i), "input", "continuous", v.description, v.unit, start=v.start, bounds=v)
    state_vr = {v.name: lay.state(i) for i, v in enumerate(model.states)}
    output_vrs, calculated_vrs = [], []
    output_rows = {}  # value reference of an output -> its row of the output function
    for i, v in enumerate(model.outputs):
        if v.name in state_vr:
            output_vrs.append(state_vr[v.name])
            output_rows[state_vr[v.name]] = i
        elif v.name in model.calculated:  # computed in an output slot, but fixed: a parameter of the parameters
            add(v.name, lay.output(i), "calculatedParameter", "fixed", v.description, v.unit, initial="calculated",
                bounds=v)
            calculated_vrs.append(lay.output(i))
        else:
            add(v.name, lay.output(i), "output", "continuous", v.description, v.unit, initial="calculated", bounds=v)
            output_vrs.append(lay.output(i))
            output_rows[lay.output(i)] = i
    for i, v in enumerate(model.parameters):
        add(v.name, lay.parameter(i), "parameter", "fixed", v.description, v.unit, start=v.start, initial="exact",
            bounds=v)
    add("cs_max_step", lay.max_step, "parameter", "fixed",
        "co-simulation: longest RK4 substep inside one doStep", "s", start=DEFAULT_STEP, initial="exact")
    add("cs_substeps", lay.substeps, "parameter", "fixed",
        "co-simulation: fewest RK4 substeps per doStep", start=1, initial="exact", kind="Integer")
    # the unit strings of derivatives need definitions too
    for unit in sorted({f"{v.unit or '1'}/s" for v in model.states} - set(_units(model))):
        define(unit)

    structure = ET.SubElement(root, "ModelStructure")
    derivative_vrs = [lay.derivative(i) for i in range(len(model.states))]
    # FMI 2.0 section 2.2.8 and FMI 3.0 section 2.4.8: outputs and calculated parameters computed in
    # Initialization Mode, and the state derivatives
    initial = sorted(set(output_vrs) - set(state_vr.values())) + calculated_vrs + derivative_vrs
    out_deps, der_deps = dependencies(model)
    known_vr = {"state": lay.state, "input": lay.input}

    def depends(deps) -> dict[str, str]:  # FMI 2 names variables by index, FMI 3 by value reference
        refs = sorted({known_vr[k](i) for k, i in deps}, key=(lambda vr: vr) if fmi3 else index.get)
        names = [str(vr if fmi3 else index[vr]) for vr in refs]
        return {"dependencies": " ".join(names), "dependenciesKind": " ".join(["dependent"] * len(names))}

    deps_of = {vr: out_deps[row] for vr, row in output_rows.items()} | dict(zip(derivative_vrs, der_deps))
    if fmi3:
        for vr in output_vrs:
            ET.SubElement(structure, "Output", {"valueReference": str(vr), **depends(deps_of[vr])})
        for vr in derivative_vrs:
            ET.SubElement(structure, "ContinuousStateDerivative", {"valueReference": str(vr), **depends(deps_of[vr])})
        for vr in sorted(initial):
            ET.SubElement(structure, "InitialUnknown", {"valueReference": str(vr)})
    else:
        for tag, vrs in (("Outputs", output_vrs), ("Derivatives", derivative_vrs),
                         ("InitialUnknowns", sorted(initial, key=index.get))):
            if vrs:
                group = ET.SubElement(structure, tag)
                for vr in sorted(vrs, key=index.get):
                    deps = depends(deps_of[vr]) if tag != "InitialUnknowns" else {}
                    ET.SubElement(group, "Unknown", {"index": str(index[vr]), **deps})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


