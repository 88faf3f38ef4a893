"""The project's FMU build: Modelica -> pymoca -> CasADi C code -> our FMI layer -> gcc -> .fmu.

One model of ``modelica/`` becomes two FMUs, ``fmus/<Model>.fmu`` (FMI 2.0) and
``fmus/fmi3/<Model>.fmu`` (FMI 3.0), each with Model Exchange and Co-Simulation in one binary.
The C sources of the FMI layer (``c/``) are generic; the build generates only ``model.c``
(sizes, names, start values) and CasADi generates the equations.  ``fmus/manifest.json``
records the hash of everything an FMU is made from and the tools' versions, so that
``cosim fmus check`` can tell when an FMU is stale.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca

from ..errors import UserError
from .description import model_description
from .frontend import ExplicitModel, ModelError, load_model

PACKAGE = "SMAActuators"
FMI_VERSIONS = ("2.0", "3.0")
C_DIR = Path(__file__).parent / "c"
CFLAGS = ["-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99", "-Wall", "-Werror=implicit-function-declaration", "-DCASADI_SYMBOL_EXPORT="]
PLATFORM_DIR = {"2.0": "linux64", "3.0": "x86_64-linux"}
MANIFEST = "manifest.json"


class BuildError(UserError):
    """The FMU build failed (compiler missing, model rejected, ...)."""


def fmu_path(fmus: Path, model: str, fmi_version: str) -> Path:
    return fmus / f"{model}.fmu" if fmi_version == "2.0" else fmus / "fmi3" / f"{model}.fmu"


# ---------------------------------------------------------------- what an FMU is made from

def source_files(modelica: Path) -> list[Path]:
    """Every file whose content determines the FMUs: the Modelica, the C layer, this build."""
    files = sorted(modelica.glob("*.mo"))
    files += sorted(C_DIR.rglob("*.[ch]"))
    files += [Path(__file__), Path(__file__).with_name("frontend.py"), Path(__file__).with_name("description.py")]
    return files


def source_hash(modelica: Path) -> str:
    h = hashlib.sha256()
    for f in source_files(modelica):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def tool_versions() -> dict[str, str]:
    import pymoca

    from .. import __version__

    try:
        gcc = subprocess.run(["gcc", "-dumpfullversion"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        gcc = "missing"
    return {"cosim": __version__, "pymoca": pymoca.__version__, "casadi": ca.__version__, "gcc": gcc,
            "python": platform.python_version()}


def file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ---------------------------------------------------------------- C generation

def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_array(ctype: str, name: str, items: list[str]) -> str:
    body = ", ".join(items) if items else ("0" if "char" not in ctype else "NULL")
    return f"static {ctype} {name}[] = {{{body}}};\n"


def generate_c(model: ExplicitModel, identifier: str, token: str, folder: Path) -> list[Path]:
    """CasADi's C code of the equations plus the model.c that describes them to the core."""
    nx, nu, np_, nd = len(model.states), len(model.inputs), len(model.parameters), model.number_of_delays
    x, u, p, d = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", np_), ca.SX.sym("d", nd)
    # expand to SX: straight-line C without the MX virtual machine (faster doStep); then common
    # subexpressions evaluated once (ca.cse): the front end substitutes every algebraic variable
    # into its users, so expanded, the SMA joint's derivatives were 17 815 instructions, and with
    # CSE 349 (its outputs 837 -> 223, its Jacobians 21 157 -> 1 137)
    xdot, y = model.ode.expand()(x, u, p, d), model.out.expand()(x, u, p, d)
    ode = ca.Function(f"{identifier}_ode", [x, u, p, d], [ca.cse(xdot)])
    out = ca.Function(f"{identifier}_out", [x, u, p, d], [ca.cse(y)])
    dly = ca.Function(f"{identifier}_dly", [x, u, p], ca.cse(list(model.delays.expand()(x, u, p))))
    # the exact Jacobians of the outputs and derivatives in the states and inputs, dense (column
    # major), for fmi2/3GetDirectionalDerivative; a delayed value depends on no current input
    jac = ca.Function(f"{identifier}_jac", [x, u, p, d],
                      ca.cse([ca.densify(ca.jacobian(e, v)) for e in (y, xdot) for v in (x, u)]))
    lim = ca.Function(f"{identifier}_lim", [p], ca.cse(list(model.ranges.expand()(p))))
    gen = ca.CodeGenerator(f"{identifier}_equations.c", {"with_header": False, "casadi_int": "long long int",
                                                           "casadi_real": "double"})
    for f in (ode, out, dly, jac, lim):
        gen.add(f)
    gen.generate(str(folder) + os.sep)
    sizes = {k: max(getattr(f, k)() for f in (ode, out, dly, jac, lim)) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    number = lambda v: repr(float(v.start))  # noqa: E731  (repr keeps all 17 digits)
    name = lambda v: _c_string(v.name)  # noqa: E731
    text = (
        "/* Generated by cosim.fmubuild.build from the Modelica model " + model.name + ". Do not edit. */\n"
        '#include "model.h"\n\n'
        f"int {identifier}_ode(const double** arg, double** res, model_int* iw, double* w, int mem);\n"
        f"int {identifier}_out(const double** arg, double** res, model_int* iw, double* w, int mem);\n"
        f"int {identifier}_dly(const double** arg, double** res, model_int* iw, double* w, int mem);\n"
        f"int {identifier}_jac(const double** arg, double** res, model_int* iw, double* w, int mem);\n"
        f"int {identifier}_lim(const double** arg, double** res, model_int* iw, double* w, int mem);\n\n"
        + _c_array("const double", "x_start", [number(v) for v in model.states])
        + _c_array("const double", "u_start", [number(v) for v in model.inputs])
        + _c_array("const double", "p_start", [number(v) for v in model.parameters])
        + _c_array("const char* const", "x_names", [name(v) for v in model.states])
        + _c_array("const char* const", "u_names", [name(v) for v in model.inputs])
        + _c_array("const char* const", "y_names", [name(v) for v in model.outputs])
        + _c_array("const char* const", "p_names", [name(v) for v in model.parameters])
        + "\nconst ModelDescription MODEL = {\n"
        f"    {_c_string(identifier)}, {_c_string(token)},\n"
        f"    {nx}, {nu}, {len(model.outputs)}, {np_}, {nd},\n"
        "    x_start, u_start, p_start, x_names, u_names, y_names, p_names,\n"
        f"    {identifier}_ode, {identifier}_out, {identifier}_dly, {identifier}_jac, {identifier}_lim,\n"
        f"    {sizes['sz_arg']}, {sizes['sz_res']}, {sizes['sz_iw']}, {sizes['sz_w']},\n"
        "};\n"
    )
    model_c = folder / "model.c"
    model_c.write_text(text)
    return [folder / f"{identifier}_equations.c", model_c]


def layer_sources(fmi_version: str) -> tuple[list[Path], list[Path]]:
    """The generic C of one FMI version: the files to compile, and the headers they include."""
    major = fmi_version[0]
    compiled = [C_DIR / "core.c", C_DIR / f"fmi{major}.c"]
    headers = [C_DIR / "core.h", C_DIR / "model.h", *sorted((C_DIR / "include").glob(f"fmi{major}*.h"))]
    return compiled, headers


def source_members(identifier: str, generated: list[Path], fmi_version: str) -> tuple[dict[str, bytes], list[str]]:
    """``sources/`` of an FMU: everything its binary is compiled from, in one flat folder, so
    that any C99 compiler builds it with that folder on the include path and ``-lm`` (FMI 3:
    with its buildDescription.xml); and the names of the files to compile (FMI 2's SourceFiles)."""
    layer, headers = layer_sources(fmi_version)
    compiled = [*generated, *layer]
    members = {f"sources/{f.name}": f.read_bytes() for f in [*compiled, *headers]}
    names = [f.name for f in compiled]
    if fmi_version == "3.0":
        members["sources/buildDescription.xml"] = build_description(identifier, names)
    return members, names


def build_description(identifier: str, files: list[str]) -> bytes:
    """FMI 3.0's ``sources/buildDescription.xml`` (FMI 3.0 section 2.5.1)."""
    from xml.etree import ElementTree as ET

    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": identifier})
    fileset = ET.SubElement(config, "SourceFileSet", {"language": "C99"})
    for name in files:
        ET.SubElement(fileset, "SourceFile", {"name": name})
    ET.SubElement(config, "Library", {"name": "m", "description": "the C maths library (libm)"})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def compile_library(sources: list[Path], fmi_version: str, target: Path, defines: tuple[str, ...] = ()) -> None:
    compiled, _ = layer_sources(fmi_version)
    cmd = ["gcc", *CFLAGS, *(f"-D{d}" for d in defines), f"-I{C_DIR}", f"-I{C_DIR / 'include'}", *map(str, sources),
           *map(str, compiled), "-o", str(target), "-lm"]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"cannot run gcc: {exc}") from None
    if run.returncode != 0:
        raise BuildError(f"gcc failed on {target.name} (FMI {fmi_version}): {run.stderr.strip().splitlines()[-1]}")


# ---------------------------------------------------------------- the build

def _zip(target: Path, members: dict[str, bytes]) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))  # reproducible archives
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    os.replace(tmp, target)


def documentation_html(model: ExplicitModel, modelica_text: str) -> bytes:
    """documentation/index.html: the package's Modelica Documentation annotation (its sources and
    data), then this model's variables with their units and descriptions."""
    import html
    import re

    infos = re.findall(r'Documentation\(info\s*=\s*"(.*?)"\)', modelica_text, flags=re.S)
    body = infos[-1] if infos else "<p>(no documentation)</p>"
    body = re.sub(r"^\s*<html>|</html>\s*$", "", body.strip())
    rows = []
    for kind, group in (("state", model.states), ("input", model.inputs), ("output", model.outputs),
                        ("parameter", model.parameters)):
        for v in group:
            rows.append(f"<tr><td>{html.escape(v.name)}</td><td>{kind}</td><td>{html.escape(v.unit or '1')}</td>"
                        f"<td>{html.escape(repr(v.start))}</td><td>{html.escape(v.description)}</td></tr>")
    page = (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{html.escape(model.name)}</title></head><body>\n"
            f"<h1>{html.escape(model.name)}</h1>\n<h2>The package</h2>\n{body}\n<h2>Variables</h2>\n"
            "<table><tr><th>name</th><th>kind</th><th>unit</th><th>start</th><th>description</th></tr>\n"
            + "\n".join(rows) + "\n</table>\n</body></html>\n")
    return page.encode("utf-8")


def build_model(modelica: Path, fmus: Path, name: str, digest: str, tools: dict[str, str],
                work: Path, defines: tuple[str, ...] = (), versions: tuple[str, ...] = FMI_VERSIONS,
                package: str = PACKAGE) -> list[dict]:
    model = load_model(modelica, f"{package}.{name}" if package else name)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"cosim:{name}:{digest}")) + "}"
    folder = work / name
    folder.mkdir()
    sources = generate_c(model, name, token, folder)
    generation_tool = f"cosim {tools['cosim']} (pymoca {tools['pymoca']}, CasADi {tools['casadi']}, gcc {tools['gcc']})"
    documentation = (modelica / f"{package or name}.mo").read_bytes()  # the package's file (a user's: its copy)
    records = []

    def one(fmi_version: str) -> dict:
        library = folder / f"fmi{fmi_version[0]}" / f"{name}.so"
        library.parent.mkdir()
        compile_library(sources, fmi_version, library, defines)
        target = fmu_path(fmus, name, fmi_version)
        # the sources travel with the binary (a hostile build's would not say what it is)
        members, compiled = ({}, []) if defines else source_members(name, sources, fmi_version)
        _zip(target, {
            "modelDescription.xml": model_description(model, name, token, fmi_version, generation_tool,
                                                      source_files=compiled),
            f"binaries/{PLATFORM_DIR[fmi_version]}/{name}.so": library.read_bytes(),
            f"documentation/{PACKAGE}.mo": documentation,
            "documentation/index.html": documentation_html(model, documentation.decode("utf-8")),
            **members,
        })
        return {"file": str(target.relative_to(fmus)), "model": model.name, "fmi_version": fmi_version,
                "source_sha256": digest, "fmu_sha256": file_hash(target)}

    with ThreadPoolExecutor(max_workers=len(versions)) as pool:
        records = list(pool.map(one, versions))
    return records


HOSTILE_MODES = {"abort": 1, "segfault": 2, "hang": 3, "nan": 4, "instantiate": 5, "step_error": 6}


def build_hostile(modelica: Path, folder: Path, name: str, mode: str, at_time: float = 0.05) -> Path:
    """An FMI 2.0 FMU of ``name`` built with ``-DCOSIM_HOSTILE`` (core.c): it aborts, segfaults,
    hangs, outputs NaN, refuses instantiation or fails a doStep (``mode``) once its time reaches
    ``at_time``.  For the test suite only; written to ``folder/<name>.fmu``."""
    with tempfile.TemporaryDirectory(prefix="cosim-hostile-") as tmp:
        build_model(modelica, Path(folder), name, f"hostile-{mode}", tool_versions(), Path(tmp),
                    defines=(f"COSIM_HOSTILE={HOSTILE_MODES[mode]}", f"COSIM_HOSTILE_TIME={at_time!r}"),
                    versions=("2.0",))
    return fmu_path(Path(folder), name, "2.0")


def _parse(source: Path):
    """pymoca's syntax tree of a Modelica file; one that does not parse is a one-line BuildError."""
    from pymoca import parser

    try:
        return parser.parse(source.read_text())
    except Exception as exc:  # pymoca's parser raises bare exceptions
        raise BuildError(f"{source}: the Modelica does not parse: {str(exc).splitlines()[0] if str(exc) else exc!r}") from None


def _classes(source: Path) -> dict[str, list[str]]:
    """The packages of a Modelica file and the models in each ("": the models outside any package)."""
    tree = _parse(source)
    out = {name: sorted(n for n, c in cls.classes.items() if c.type == "model" and not c.partial)
           for name, cls in tree.classes.items() if cls.type == "package"}
    top = sorted(n for n, c in tree.classes.items() if c.type == "model" and not c.partial)
    if top:
        out[""] = top  # models outside any package
    return out


def package_models(modelica: Path) -> list[str]:
    """The FMUs the project builds: every model of ``modelica/<PACKAGE>.mo`` that is neither partial
    nor a component of another class (``DrivenWire``, the wire pair's part, is not an FMU), in the
    file's order.  Read from the package, so a model added to it is built with the others."""
    package = _parse(modelica / f"{PACKAGE}.mo").classes[PACKAGE]
    parts = {str(sym.type).split(".")[-1] for cls in package.classes.values() for sym in cls.symbols.values()}
    return [name for name, cls in package.classes.items() if cls.type == "model" and not cls.partial and name not in parts]


def build_user_model(source: Path, model: str | None, fmus: Path) -> list[dict]:
    """Build one model of the user's Modelica file ``source`` (``model``: ``Package.Model``, or
    ``Model`` if the file's packages hold only one of that name; None: the file's only model)
    with the project's build: ``fmus/<Model>.fmu`` (FMI 2.0) and ``fmus/fmi3/<Model>.fmu``.
    The model must be written as the project's are (explicit der() equations, if-expressions;
    see modelica/SMAActuators.mo); one that is not is refused with the equation named."""
    if shutil.which("gcc") is None:
        raise BuildError("gcc is not on PATH; the FMU build compiles C with gcc")
    if not source.is_file():
        raise BuildError(f"{source}: no such Modelica file")
    packages = _classes(source)
    found = [(p, m) for p, models in packages.items() for m in models]
    qualified = (lambda p, m: f"{p}.{m}" if p else m)  # noqa: E731
    if model is None:
        if len(found) != 1:
            raise BuildError(f"{source}: name the model to build with --model (the file has "
                             f"{', '.join(qualified(p, m) for p, m in found) or 'no model'})")
        package, name = found[0]
    elif "." in model:
        package, name = model.rsplit(".", 1)
        if name not in packages.get(package, []):
            raise BuildError(f"{source}: no model {model} (the file has {', '.join(qualified(p, m) for p, m in found) or 'none'})")
    else:
        matches = [(p, m) for p, m in found if m == model]
        if len(matches) != 1:
            raise BuildError(f"{source}: {'no' if not matches else 'more than one'} model {model} (the file has "
                             f"{', '.join(qualified(p, m) for p, m in found) or 'none'}; name it Package.Model)")
        package, name = matches[0]
    digest = file_hash(source)
    with tempfile.TemporaryDirectory(prefix="cosim-user-fmu-") as work:
        folder = Path(work) / "modelica"
        folder.mkdir()
        shutil.copyfile(source, folder / f"{package or name}.mo")  # alone: other files beside it are not read
        try:
            return build_model(folder, Path(fmus), name, digest, tool_versions(), Path(work), package=package)
        except ModelError as exc:
            raise BuildError(f"{source}: {exc}") from None


def build(modelica: Path, fmus: Path) -> dict:
    """Rebuild every FMU of ``fmus`` from ``modelica``; write and return the manifest."""
    if not (modelica / f"{PACKAGE}.mo").is_file():
        raise BuildError(f"{modelica}: no {PACKAGE}.mo here (run from the project root or pass --modelica)")
    if shutil.which("gcc") is None:
        raise BuildError("gcc is not on PATH; the FMU build compiles C with gcc")
    digest = source_hash(modelica)
    tools = tool_versions()
    fmus.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim-fmus-") as work:
        records = []
        for name in package_models(modelica):
            records += build_model(modelica, fmus, name, digest, tools, Path(work))
    manifest = {"source_sha256": digest, "sources": [str(f.name) for f in source_files(modelica)],
                "tools": tools, "fmus": records}
    tmp = fmus / (MANIFEST + ".part")
    tmp.write_text(json.dumps(manifest, indent=2) + "\n")
    os.replace(tmp, fmus / MANIFEST)
    return manifest


def check(modelica: Path, fmus: Path) -> list[str]:
    """Problems that make the FMUs of ``fmus`` differ from what a build of ``modelica`` gives."""
    manifest_path = fmus / MANIFEST
    if not manifest_path.is_file():
        return [f"{manifest_path}: missing; run `cosim fmus build`"]
    manifest = json.loads(manifest_path.read_text())
    digest = source_hash(modelica)
    problems = []
    recorded = {r["file"]: r for r in manifest.get("fmus", [])}
    for name in package_models(modelica):
        for version in FMI_VERSIONS:
            path = fmu_path(fmus, name, version)
            rel = str(path.relative_to(fmus))
            record = recorded.get(rel)
            if record is None or not path.is_file():
                problems.append(f"{path}: missing; run `cosim fmus build`")
            elif record["source_sha256"] != digest:
                problems.append(f"{path}: stale, built from sources {record['source_sha256'][:12]}, "
                                f"the sources now hash {digest[:12]}; run `cosim fmus build`")
            elif file_hash(path) != record["fmu_sha256"]:
                problems.append(f"{path}: differs from the build recorded in {MANIFEST}; run `cosim fmus build`")
    return problems
