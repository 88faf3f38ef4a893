"""Opening an FMU: its interface, read once and checked, with errors that name the FMU.

Any FMI 2.0 or 3.0 FMU is accepted, ours or a user's; FMPy parses the modelDescription (it is
the reference Python implementation of the standard, so foreign FMUs are read as any tool
would).  What the project needs on top: a check that the archive is whole, that a binary for
this platform is inside, and a way to ask for a variable that fails with the FMU's and the
variable's names.
"""

from __future__ import annotations

import hashlib
import math
import platform
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from ..errors import UserError

SUPPORTED_FMI = ("2.0", "3.0")


class FmuError(UserError, ValueError):
    """An FMU that cannot be used as asked: unreadable, unsupported, or missing a variable."""


@dataclass(frozen=True)
class FmuVariable:
    name: str
    value_reference: int
    type: str          # Real / Integer / Boolean (FMI 2) or Float64 / Int32 / ... (FMI 3)
    causality: str
    variability: str
    start: object
    unit: str
    description: str
    min: float = -math.inf  # the modelDescription's bounds (-inf, inf where it states none)
    max: float = math.inf

    @property
    def is_real(self) -> bool:
        return self.type in ("Real", "Float64", "Float32")

    def out_of_range(self, value: float) -> str:
        """Why ``value`` is outside the declared min/max, or "" if it is inside."""
        if value != value:  # NaN passes every comparison
            return "nan is not a number"
        if value < self.min:
            if value <= 0 < self.min:  # a strictly positive quantity (e.g. min 1e-60, Modelica.Constants.small)
                return f"{value!r} is not positive (its min is {self.min!r})"
            return f"{value!r} is below its min {self.min!r}"
        if value > self.max:
            return f"{value!r} is above its max {self.max!r}"
        return ""


def _bound(v, which: str, default: float) -> float:
    """A variable's min or max, its declared type's if it has none itself (FMPy keeps them as text)."""
    text = getattr(v, which, None)
    if text is None:
        text = getattr(v.declaredType, which, None) if getattr(v, "declaredType", None) else None
    try:
        return default if text is None else float(text)
    except (TypeError, ValueError):
        return default


def binary_dir(fmi_version: str) -> str:
    machine = platform.machine().lower()
    bits64 = machine in ("x86_64", "amd64", "aarch64", "arm64")
    if fmi_version == "2.0":
        return f"binaries/{'linux64' if bits64 else 'linux32'}"
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    return f"binaries/{arch}-linux"


@dataclass(frozen=True)
class FmuInterface:
    """What a master needs to know about an FMU before it instantiates it."""

    path: Path
    fmi_version: str
    model_name: str
    token: str
    co_simulation: str | None    # model identifier of the Co-Simulation interface, if any
    model_exchange: str | None   # ... of the Model Exchange interface
    variables: dict[str, FmuVariable]
    number_of_states: int
    model_description: object    # fmpy's ModelDescription, for FMPy's classes
    sha256: str = ""             # of the archive: what the interface was read from
    derivatives: frozenset = frozenset()  # the kinds ("cs", "me") that provide directional derivatives

    def variable(self, name: str, causality: tuple[str, ...] | None = None, purpose: str = "") -> FmuVariable:
        """The variable ``name``; an FmuError naming the FMU and the variable if it is not there."""
        why = f" ({purpose})" if purpose else ""
        var = self.variables.get(name)
        if var is None:
            raise FmuError(f"{self.path}: has no variable '{name}'{why}; its inputs are "
                           f"{', '.join(self.names('input')) or 'none'}, its outputs "
                           f"{', '.join(self.names('output')) or 'none'}")
        if causality and var.causality not in causality:
            raise FmuError(f"{self.path}: variable '{name}' is {_article(var.causality)}, not "
                           f"{' or '.join(map(_article, causality))}{why}")
        if not var.is_real:
            raise FmuError(f"{self.path}: variable '{name}' is {var.type}, cosim exchanges only real values{why}")
        return var

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.causality == causality]

    def has(self, name: str, causality: str) -> bool:
        """Whether the FMU declares ``name`` with that causality (an optional output or parameter)."""
        var = self.variables.get(name)
        return var is not None and var.causality == causality

    def recorded(self) -> list[str]:
        """What a run reads back and records of this FMU: its real-valued outputs, then its
        calculated parameters (Eq 17's time constant, say), which are fixed once it is initialised.
        Outputs of other types (a foreign FMU's Int8 or Boolean status, say) are not exchanged and,
        unmapped, not recorded."""
        return [name for name in self.names("output") + self.names("calculatedParameter")
                if self.variables[name].is_real]

    def identifier(self, kind: str) -> str:
        """The model identifier for ``kind`` ("cs" or "me"); an FmuError if the FMU lacks that interface
        (open_fmu has already checked that the binary of each interface is inside)."""
        ident = self.co_simulation if kind == "cs" else self.model_exchange
        label = "Co-Simulation" if kind == "cs" else "Model Exchange"
        if ident is None:
            raise FmuError(f"{self.path}: offers no {label} interface")
        return ident


_OPENED: dict[tuple[str, str], FmuInterface] = {}


def open_fmu(path: str | Path) -> FmuInterface:
    """Read and check the FMU at ``path`` (FMI 2.0 or 3.0, with a binary for this machine).

    Cached by path and content: a candidate asks for the same FMUs many times, and checking
    the archive and parsing its modelDescription is the expensive part; an FMU replaced at the
    same path is read again."""
    path = Path(path)
    if not path.is_file():
        raise FmuError(f"{path}: no such FMU")
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise FmuError(f"{path}: cannot read the FMU ({exc.strerror})") from None
    key = (str(path), digest)
    if key not in _OPENED:
        _OPENED[key] = _read_fmu(path, digest)
    return _OPENED[key]


def _read_fmu(path: Path, digest: str) -> FmuInterface:
    import fmpy

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            _check_sizes(path, z.infolist())  # from the archive's directory, before anything is unpacked
            bad = z.testzip()
            if "modelDescription.xml" in names:
                _check_xml(path, z.read("modelDescription.xml"))
    except (zipfile.BadZipFile, OSError) as exc:
        raise FmuError(f"{path}: not a readable FMU archive (corrupt zip: {exc})") from None
    if bad is not None:
        raise FmuError(f"{path}: corrupt archive, member {bad} fails its CRC check")
    if "modelDescription.xml" not in names:
        raise FmuError(f"{path}: no modelDescription.xml in the archive")
    try:
        with zipfile.ZipFile(path) as z, z.open("modelDescription.xml") as xml:
            version = _fmi_version(xml)
    except Exception as exc:  # noqa: BLE001
        raise FmuError(f"{path}: cannot read modelDescription.xml: {exc}") from None
    if version not in SUPPORTED_FMI:
        raise FmuError(f"{path}: FMI version {version or 'unknown'} is not supported (cosim runs FMI 2.0 and 3.0)")
    try:
        md = fmpy.read_model_description(str(path), validate=True)
    except Exception as exc:  # noqa: BLE001  (fmpy raises plain Exceptions for invalid files)
        raise FmuError(f"{path}: invalid modelDescription.xml: {str(exc).splitlines()[0]}") from None
    cs = md.coSimulation.modelIdentifier if md.coSimulation else None
    me = md.modelExchange.modelIdentifier if md.modelExchange else None
    folder = binary_dir(version)
    for ident in {i for i in (cs, me) if i}:
        if f"{folder}/{ident}.so" not in names:
            raise FmuError(f"{path}: no binary for this platform ({folder}/{ident}.so is missing)")
    variables = {
        v.name: FmuVariable(name=v.name, value_reference=int(v.valueReference), type=v.type,
                            causality=v.causality, variability=v.variability, start=v.start,
                            unit=v.unit or getattr(v.declaredType, "unit", None) or "",
                            description=v.description or "", min=_bound(v, "min", -math.inf),
                            max=_bound(v, "max", math.inf))
        for v in md.modelVariables
    }
    token = getattr(md, "instantiationToken", None) or md.guid
    with zipfile.ZipFile(path) as z, z.open("modelDescription.xml") as xml:
        derivatives = _derivative_kinds(xml, version)
    return FmuInterface(path=path, fmi_version=version, model_name=md.modelName, token=token,
                        co_simulation=cs, model_exchange=me, variables=variables,
                        number_of_states=len(md.derivatives), model_description=md, sha256=digest,
                        derivatives=derivatives)


MAX_UNPACKED = 512 * 2 ** 20  # bytes: an actuator FMU unpacks to a few MB; past this, refused
MAX_RATIO = 1000                # unpacked / packed size of one member: a zip bomb's is far above
MAX_XML = 16 * 2 ** 20          # bytes of modelDescription.xml


def _check_sizes(path: Path, members: list) -> None:
    """Refuse an archive that would unpack beyond ``MAX_UNPACKED`` or has a member compressed more
    than ``MAX_RATIO`` times, naming both numbers (read from the zip's directory: nothing is
    unpacked to find out)."""
    total = sum(m.file_size for m in members)
    if total > MAX_UNPACKED:
        raise FmuError(f"{path}: the archive would unpack to {total / 2 ** 20:.0f} MiB (at most "
                       f"{MAX_UNPACKED / 2 ** 20:.0f} MiB): refused before unpacking")
    for m in members:
        if m.file_size > 2 ** 20 and m.file_size > MAX_RATIO * max(m.compress_size, 1):
            raise FmuError(f"{path}: member {m.filename} unpacks {m.file_size / max(m.compress_size, 1):.0f} times its "
                           f"packed size ({m.compress_size} -> {m.file_size} bytes; at most {MAX_RATIO} times): "
                           "refused before unpacking")
    xml = next((m for m in members if m.filename == "modelDescription.xml"), None)
    if xml is not None and xml.file_size > MAX_XML:
        raise FmuError(f"{path}: modelDescription.xml is {xml.file_size / 2 ** 20:.0f} MiB (at most "
                       f"{MAX_XML / 2 ** 20:.0f} MiB)")


def _check_xml(path: Path, text: bytes) -> None:
    """Refuse a modelDescription.xml with a DOCTYPE or entity declarations (FMI's schema has none;
    they are how an entity-expansion bomb or an external entity gets in)."""
    upper = text.upper()
    for marker, what in ((b"<!DOCTYPE", "a DOCTYPE"), (b"<!ENTITY", "entity declarations")):
        if marker in upper:
            raise FmuError(f"{path}: modelDescription.xml holds {what}, which FMI does not use (an XML "
                           "entity bomb or external entity): refused")


def _derivative_kinds(xml, version: str) -> frozenset:
    """Which interfaces declare directional derivatives, read from the XML itself: FMI 3.0 names
    the attribute providesDirectionalDerivatives, which FMPy 0.3.32 does not read (it keeps the
    FMI 2.0 name, and reports False for every FMI 3.0 FMU)."""
    from xml.etree.ElementTree import parse

    attribute = "providesDirectionalDerivatives" if version.startswith("3") else "providesDirectionalDerivative"
    root = parse(xml).getroot()
    return frozenset(kind for kind, tag in (("cs", "CoSimulation"), ("me", "ModelExchange"))
                     if any(e.get(attribute) in ("true", "1") for e in root.findall(tag)))


def _fmi_version(xml) -> str | None:
    """The fmiVersion attribute of the XML's root element, whatever comments or declarations
    precede it (the first element is read; the rest of the file is not)."""
    from xml.etree.ElementTree import ParseError, iterparse

    try:
        for _, element in iterparse(xml, events=("start",)):
            return element.get("fmiVersion")
    except ParseError:
        return None
    return None


def describe(interface: FmuInterface) -> str:
    """The text `cosim fmus info` prints: kinds, then variables grouped by causality."""
    kinds = [k for k, i in (("Co-Simulation", interface.co_simulation), ("Model Exchange", interface.model_exchange)) if i]
    lines = [f"{interface.path}", f"  model        {interface.model_name}", f"  FMI          {interface.fmi_version}",
             f"  interfaces   {', '.join(kinds)}", f"  states       {interface.number_of_states}"]
    for causality in ("input", "output", "parameter", "calculatedParameter"):
        group = [v for v in interface.variables.values() if v.causality == causality]
        if not group:
            continue
        lines.append(f"  {causality}s:")
        for v in group:
            start = "" if v.start is None else f" = {v.start}"
            unit = f" [{v.unit}]" if v.unit else ""
            desc = f"  {v.description}" if v.description else ""
            lines.append(f"    {v.name}{unit}{start}{desc}")
    return "\n".join(lines)


def _article(causality: str) -> str:
    """'an input', 'an output', 'a parameter' (FMI's causalities, in an error message)."""
    return f"{'an' if causality[:1] in 'aeiou' else 'a'} {causality}"


def start_values(interface: FmuInterface, parameters: Mapping[str, object], owner: str) -> dict:
    """``parameters`` as start values of ``interface``'s variables, checked: each names a
    parameter, an input or a continuous state with a start value (e.g. a joint's start angle),
    and is a number within the variable's declared min and max (FMI leaves that check to the
    importer; the FMU would take the value and compute nonsense).  ``owner`` (an instance, or the
    scenario's key) is named in the one-line error.  Returns name -> (variable, value)."""
    checked = {}
    for key, value in parameters.items():
        var = interface.variables.get(key)
        if var is None or not (var.causality in ("parameter", "input") or
                               (var.variability == "continuous" and var.start is not None)):
            raise FmuError(f"{interface.path}: has no parameter '{key}' (start value of {owner}); "
                           f"its parameters are {', '.join(interface.names('parameter')) or 'none'}")
        try:
            checked[key] = (var, float(value))
        except (TypeError, ValueError):
            raise FmuError(f"{interface.path}: parameter '{key}' of {owner} needs a number, not {value!r}") from None
        why = var.out_of_range(checked[key][1])
        if why:
            raise FmuError(f"{interface.path}: parameter '{key}' of {owner}: {why}")
    return checked
