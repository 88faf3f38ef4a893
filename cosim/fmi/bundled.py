"""What the project ships: its FMUs (FMI 2.0 in ``fmus/``, FMI 3.0 in ``fmus/fmi3/``), the
Modelica sources they are built from, and the shipped scenarios.  In a checkout (or an editable
install) they are the repository's own folders; in an installed wheel, ``cosim/bundle/``.

FMU paths in a scenario resolve like SSP's and libcosim's OspSystemStructure's: relative to the
scenario file.  A path given on the command line (``--set``) resolves against the working
directory.  A path that names one of the project's FMUs (``fmus/SMAJointActuator.fmu``,
``SMAJointActuator.fmu``, ``fmus/fmi3/DCMotorJoint.fmu``) and is found in neither place is the
bundled one, so shipped scenarios run from anywhere.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGED = Path(__file__).resolve().parents[1] / "bundle"
_CHECKOUT = Path(__file__).resolve().parents[2]


def _root(name: str) -> Path:
    packaged = _PACKAGED / name
    return packaged if packaged.is_dir() else _CHECKOUT / name


FMU_DIR = _root("fmus")
MODELICA_DIR = _root("modelica")
SCENARIO_DIR = _root("scenarios")


def bundled_fmu(name: str) -> Path:
    """The path of one of the project's own FMUs, e.g. ``bundled_fmu("SMAJointStandalone.fmu")``."""
    return FMU_DIR / name


def _bundled_name(path: Path) -> Path | None:
    """The bundled FMU a relative path names: ``[fmus/][fmi3/]<Model>.fmu``."""
    parts = list(path.parts)
    if parts and parts[0] == "fmus":
        parts = parts[1:]
    if not parts or len(parts) > 2 or (len(parts) == 2 and parts[0] != "fmi3") or path.suffix != ".fmu":
        return None
    candidate = FMU_DIR.joinpath(*parts)
    return candidate if candidate.is_file() else None


def resolve_fmu(value: str, base: Path | None) -> tuple[Path, list[Path]]:
    """The file an FMU path in a scenario names, and the places tried: absolute as given; else
    relative to ``base`` (the scenario's folder, or the working directory for ``--set``); else a
    bundled FMU of that name.  Not found: the first place tried, and all of them (for the error)."""
    path = Path(value).expanduser()
    if path.is_absolute():
        return path, [path]
    tried = [((base or Path.cwd()) / path).resolve()]
    if tried[0].is_file():
        return tried[0], tried
    bundled = _bundled_name(path)
    if bundled is not None:
        return bundled, tried + [bundled]
    return tried[0], tried


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenarios by name (the file's stem)."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.yaml"))}
