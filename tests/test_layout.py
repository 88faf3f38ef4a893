"""The library's layering, read from its source: only the command layer imports the commands, and
no module sets another module's globals (seams are parameters or public functions)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cosim"
# a standard library global that is the documented way to set its behaviour
ALLOWED = {("tempfile", "tempdir")}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, ast.parse(path.read_text(), str(path))


def test_only_the_command_layer_imports_the_commands():
    offenders = []
    for path, tree in _modules():
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == "commands" or rel.name == "cli.py":
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and "commands" in node.module.split("."):
                offenders.append(f"{rel}:{node.lineno}")
            if isinstance(node, ast.Import) and any("commands" in a.name.split(".") for a in node.names):
                offenders.append(f"{rel}:{node.lineno}")
    assert offenders == []


def test_no_module_assigns_another_modules_global():
    """No ``module.NAME = ...`` nor ``ImportedClass.attr = ...`` (the watched workers' call trail
    and the trace's spill file were set so; they are a function and a parameter now)."""
    offenders = []
    for path, tree in _modules():
        imported = set()  # names this file binds by importing (modules, classes, functions)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imported |= {(a.asname or a.name).split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                imported |= {a.asname or a.name for a in node.names}
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
                targets = [node.target]
            else:
                continue
            for t in targets:
                if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id in imported \
                        and (t.value.id, t.attr) not in ALLOWED:
                    offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {t.value.id}.{t.attr}")
    assert offenders == []
