"""Scenario files: YAML, validated against the published JSON Schema, with dotted overrides.

The schema (``cosim/data/scenario.schema.json``, printed by ``cosim schema``) is the single
source of the keys, types, units, ranges and defaults; editors that speak JSON Schema can
validate a scenario with it.  Validation uses the ``jsonschema`` package (the reference
implementation) rather than hand-written checks; the few rules that span several keys
(xed, xsd within Ds/2) are checked after it.

Every error is a :class:`ScenarioError` whose message is one line naming the file, the line
where known, and the dotted key.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from .errors import UserError


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading numbers as YAML 1.2 does: PyYAML follows YAML 1.1, whose
    float needs a dot, so ``172e6`` or ``1e-4`` (how one writes a stress or a diameter) would be a
    string and fail the schema.  Only the float rule changes; no tags, no code.  (The first
    add_implicit_resolver gives the subclass its own copy of the resolvers: SafeLoader keeps its.)"""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _yaml(text: str):
    return yaml.load(text, Loader=_Loader)  # (a SafeLoader: no tags, no code)


class ScenarioError(UserError, ValueError):
    """A scenario that is not valid: the message names the file and line, or the key."""


class ScenarioNotFound(ScenarioError, FileNotFoundError):
    """No scenario file (nor shipped scenario) of that name."""


SCHEMA_PATH = Path(str(resources.files("cosim.data").joinpath("scenario.schema.json")))


@lru_cache(maxsize=1)
def schema() -> dict:
    with open(SCHEMA_PATH) as f:
        return json.load(f)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with every default filled in (plain nested dicts, SI units)."""

    data: dict
    source: str

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def get(self, dotted: str) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            node = node[part]
        return node

    @property
    def xed(self) -> float:
        value = self.data["control"]["xed"]
        return self.data["gait"]["step_length"] / 4 if value is None else float(value)

    @property
    def xsd(self) -> float:
        value = self.data["control"]["xsd"]
        return self.data["gait"]["step_length"] / 4 if value is None else float(value)


MAX_VALUES = 100_000  # a scenario is a few hundred values; more is an alias bomb


MAX_DEPTH = 64  # levels of nesting: a scenario has 4; past this a document is not one


def _depth(node) -> int:
    """How deep the composed document nests (walked without recursion: a hostile file may nest
    thousands of levels; an alias's node is walked once)."""
    deepest, seen, stack = 0, set(), [(node, 1)] if node is not None else []
    while stack:
        current, level = stack.pop()
        deepest = max(deepest, level)
        if id(current) in seen or level > MAX_DEPTH:
            continue
        seen.add(id(current))
        if isinstance(current, yaml.MappingNode):
            stack += [(n, level + 1) for pair in current.value for n in pair]
        elif isinstance(current, yaml.SequenceNode):
            stack += [(n, level + 1) for n in current.value]
    return deepest


def _expanded_size(node, memo=None) -> int:
    """How many values the document holds once its aliases are expanded (counted on the node
    graph, where an alias is a shared node, so that counting does not expand it)."""
    memo = {} if memo is None else memo
    if id(node) in memo:
        return memo[id(node)]
    memo[id(node)] = 1  # a node that contains itself counts once
    if isinstance(node, yaml.MappingNode):
        size = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(v, memo) for v in node.value)
    else:
        size = 1
    memo[id(node)] = size
    return size


def _key_lines(node, path=(), seen=None) -> dict[tuple, int]:
    """Map each key path of a composed YAML document to its 1-based line; a node reached again
    through an alias is not walked again."""
    seen = set() if seen is None else seen
    lines = {}
    if isinstance(node, yaml.MappingNode) and id(node) not in seen:
        seen.add(id(node))
        for key_node, value_node in node.value:
            sub = path + (key_node.value,)
            if sub in lines:  # PyYAML keeps the last silently; YAML requires unique keys
                raise _DuplicateKey(sub, lines[sub], key_node.start_mark.line + 1)
            lines[sub] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, sub, seen))
    return lines


class _DuplicateKey(Exception):
    def __init__(self, path: tuple, first: int, again: int):
        super().__init__(path, first, again)
        self.path, self.first, self.again = path, first, again


def _fill_defaults(data: dict, node_schema: dict) -> None:
    """Insert the schema's defaults for missing keys, creating optional sections."""
    for key, sub in node_schema.get("properties", {}).items():
        if sub.get("type") == "object":
            data.setdefault(key, {})
            if isinstance(data[key], dict):
                _fill_defaults(data[key], sub)
        elif key not in data and "default" in sub:
            data[key] = copy.deepcopy(sub["default"])


def _integers(data: dict, node_schema: dict) -> None:
    """An integer key given as a whole float (``1e2``, which JSON Schema counts as an integer)
    becomes an int: the code takes it as a count (``np.linspace``'s, ``range``'s)."""
    for key, sub in node_schema.get("properties", {}).items():
        value = data.get(key)
        if isinstance(value, dict):
            _integers(value, sub)
        elif isinstance(value, float) and "integer" in (sub.get("type") or ()):
            data[key] = int(value)  # (the schema has checked that it is whole)


def parse_override(text: str, label: str = "--set") -> tuple[list[str], Any]:
    """``gait.cycle_time=2.5`` -> (["gait", "cycle_time"], 2.5); values are parsed as YAML."""
    if "=" not in text:
        raise ScenarioError(f"{label} {text!r}: expected KEY=VALUE, e.g. gait.cycle_time=2.5")
    key, raw = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(parts):
        raise ScenarioError(f"{label} {text!r}: empty part in the key {key!r}")
    try:
        value = _yaml(raw)
    except yaml.YAMLError:
        raise ScenarioError(f"{label} {key}: cannot read the value {raw!r}") from None
    if isinstance(value, str):
        try:  # on a command line, nan or inf is meant as a number (and then refused as not finite)
            value = float(value)
        except ValueError:
            pass
    return parts, value


def apply_override(data: dict, parts: list[str], value: Any, label: str = "--set") -> None:
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ScenarioError(f"{label} {'.'.join(parts)}: {'.'.join(parts[:i + 1])} is not a section")
        node = child
    node[parts[-1]] = value


def _describe(error: jsonschema.ValidationError) -> tuple[tuple, str]:
    path = tuple(str(p) for p in error.absolute_path)
    if error.validator == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        extra = sorted(set(error.instance) - set(known))
        path = path + (extra[0],)
        close = difflib.get_close_matches(str(extra[0]), known, n=1)
        return path, "unknown key" + (f" (did you mean {'.'.join(path[:-1] + (close[0],))}?)" if close else "")
    if error.validator == "required":
        missing = [k for k in error.validator_value if k not in error.instance]
        return path + (missing[0],), "missing required key"
    unit = error.schema.get("x-unit") if isinstance(error.schema, dict) else None
    message = error.message
    if unit and unit != "1":
        message += f" (unit: {unit})"
    return path, message


def _numbers(node, path=()):
    """Every number in a document with its key path."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _numbers(value, path + (str(key),))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _numbers(value, path + (str(i),))
    elif isinstance(node, float):
        yield path, node


def validate(data: Any, source: str, lines: dict[tuple, int] | None = None,
             overridden: frozenset = frozenset(), label: str = "--set") -> Scenario:
    """Validate a loaded document, fill defaults, check cross-key rules."""
    lines = lines or {}

    def fail(path: tuple, message: str):
        # the key overridden, or a place within its value, or a section only an override made
        if (any(path[:i] in overridden for i in range(1, len(path) + 1))
                or (path not in lines and any(o[:len(path)] == path for o in overridden))):
            raise ScenarioError(f"{label} {'.'.join(map(str, path))}: {message}")
        where = source
        line = lines.get(path) or next((lines[path[:i]] for i in range(len(path) - 1, 0, -1) if path[:i] in lines), None)
        if line:
            where += f":{line}"
        key = ".".join(path) if path else "(top level)"
        raise ScenarioError(f"{where}: {key}: {message}")

    if not isinstance(data, dict):
        fail((), "a scenario must be a mapping of sections (robot, gait, ...)")
    for path, value in _numbers(data):
        if not math.isfinite(value):  # JSON Schema's ranges let NaN through
            fail(path, f"{value} is not a finite number")
    validator = jsonschema.Draft202012Validator(schema())
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        fail(*_describe(errors[0]))
    data = copy.deepcopy(data)
    _fill_defaults(data, schema())
    _integers(data, schema())
    half_step = data["gait"]["step_length"] / 2
    for key in ("xed", "xsd"):
        value = data["control"][key]
        if value is not None and value > half_step:
            fail(("control", key), f"{value} m is beyond Ds/2 = {half_step:g} m")
    if data["filter"]["real_trajectory"] == "chain" and data["gait"]["feet"] != "flat":
        fail(("filter", "real_trajectory"), f"chain needs gait.feet = flat (it is measured against the co-simulation on flat feet only; "
                                            f"this gait's feet are {data['gait']['feet']}): set gait.feet: flat, or "
                                            "filter.real_trajectory: standalone")
    if not data["limits"]["allow_large"]:
        for path, what, count, limit in _sizes(data):
            if count > limit:
                fail(path, f"makes {what} {count:.3g}, beyond the limit of {limit:g} (about "
                           f"{count / limit:.3g} times the time and memory a run is allowed; "
                           f"{label} limits.allow_large=true to run it anyway)")
    return Scenario(data=data, source=source)


LIMITS = {"candidates": 10_000, "samples": 2_000_000, "steps": 10_000_000}


def _sizes(data: dict):
    """What a run of the scenario costs, estimated before it starts: the sweep's candidates, a
    pattern's samples, a co-simulation's physics steps (each key path that sets it)."""
    g, f, p = data["gait"], data["filter"], data["plant"]
    per_side = math.floor(g["step_length"] / 2 / f["resolution"] + 1e-9) + 1
    from .model.pattern import walk_duration

    duration = walk_duration(g)
    yield ("filter", "resolution"), "the sweep's candidates", float(per_side) ** 2, LIMITS["candidates"]
    yield ("gait", "sample_rate"), "a pattern's samples (gait.cycles x cycle_time x sample_rate)", \
        duration * g["sample_rate"], LIMITS["samples"]
    yield ("plant", "time_step"), "a co-simulation's physics steps (the pattern's duration / plant.time_step)", \
        duration / p["time_step"], LIMITS["steps"]
    yield ("filter", "torque_time_step"), "a torque run's physics steps", duration / f["torque_time_step"], LIMITS["steps"]
    yield ("filter", "standalone_step"), "an actuator's communication steps", duration / f["standalone_step"], \
        LIMITS["steps"]


def load(path: str | Path, overrides: list[str] = (), label: str = "--set") -> Scenario:
    """Read, override, validate.  Only PyYAML's safe loader is used (no tags, no code), reading
    numbers as YAML 1.2 does (``_Loader``).  ``path`` is a
    file, or the name of a shipped scenario (``paper``, see ``cosim scenarios``); ``label`` is how
    a message names an override (``--set`` on the command line, ``override`` from Python)."""
    from .fmi.bundled import shipped_scenarios

    path = Path(path)
    shipped = shipped_scenarios()
    if not path.exists() and len(path.parts) == 1 and path.suffix == "" and path.name in shipped:
        path = shipped[path.name]
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioNotFound(f"{path}: scenario file not found (shipped scenarios, by name: "
                            f"{', '.join(shipped) or 'none'})") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario ({exc.strerror})") from None
    try:
        try:
            tree = yaml.compose(text, Loader=_Loader)
        except RecursionError:
            raise ScenarioError(f"{path}: the YAML is nested too deep to read (a scenario nests at most "
                                f"{MAX_DEPTH} levels)") from None
        depth = _depth(tree)
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{path}: the YAML is nested more than {MAX_DEPTH} levels deep (a scenario "
                                "nests 4): not a scenario")
        size = _expanded_size(tree) if tree is not None else 0
        if size > MAX_VALUES:
            raise ScenarioError(f"{path}: the YAML expands to {size} values through its aliases "
                                f"(at most {MAX_VALUES}): not a scenario")
        data = _yaml(text)
        lines = _key_lines(tree)
    except _DuplicateKey as exc:
        raise ScenarioError(f"{path}:{exc.again}: {'.'.join(map(str, exc.path))}: given twice (first at line "
                            f"{exc.first}); a scenario names each key once") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        problem = getattr(exc, "problem", None) or "malformed YAML"
        raise ScenarioError(f"{where}: malformed YAML: {problem}") from None
    if data is None:
        data = {}
    overridden = set()
    if isinstance(data, dict):
        for text_override in overrides:
            parts, value = parse_override(text_override, label)
            apply_override(data, parts, value, label)
            overridden.add(tuple(parts))
    scenario = validate(data, str(path), lines, frozenset(overridden), label)
    resolve_fmus(scenario.data, path.resolve().parent, overridden, str(path), lines, label)
    return scenario


def resolve_fmus(data: dict, folder: Path, overridden: set, source: str, lines: dict, label: str = "--set") -> None:
    """Every FMU path of the scenario made absolute (``fmi/bundled.py``'s rule: relative to the
    scenario file, ``--set`` values relative to the working directory, the project's own FMUs by
    name); a path found nowhere is an error naming the key and every place tried."""
    from .fmi.bundled import resolve_fmu

    for joint, entry in data.get("actuators", {}).items():
        for key in ("fmu", "standalone_fmu"):
            value = entry.get(key)
            if not value:
                continue
            where = ("actuators", joint, key)
            base = None if where in overridden else folder
            resolved, tried = resolve_fmu(value, base)
            if not resolved.is_file():
                prefix = f"{label} {'.'.join(where)}" if where in overridden else (
                    f"{source}:{lines[where]}" if where in lines else source) + f": {'.'.join(where)}"
                raise ScenarioError(f"{prefix}: {value}: no such FMU (tried {', '.join(map(str, tried))})")
            entry[key] = str(resolved)
