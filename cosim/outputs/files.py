"""Writing run outputs: atomically (temporary file in the same folder, then rename), so a
reader never sees a half-written file and an interrupted run leaves no partial output."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Callable, Iterator

from ..errors import UserError

import numpy as np
import pandas as pd


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary path beside ``path``, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def jsonable(value):
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_json(path: Path, data: dict) -> Path:
    return write_text(path, json.dumps(jsonable(data), indent=2, sort_keys=False) + "\n")


def _field_type(dtype) -> str:
    """The Table Schema type of a column of ``dtype`` (what pandas writes for it)."""
    if pd.api.types.is_bool_dtype(dtype):
        return "boolean"
    if pd.api.types.is_integer_dtype(dtype):
        return "integer"
    if pd.api.types.is_numeric_dtype(dtype):
        return "number"
    return "string"


def csv_resource(path: Path, frame: pd.DataFrame, fmu_columns: dict[str, dict] | None = None) -> dict:
    """The CSV's sidecar: a Frictionless Tabular Data Resource (https://specs.frictionlessdata.io),
    so that other tools read the table with its types; each field carries its SI ``unit``,
    ``description`` and ``source`` (``outputs/columns.py``; FMU outputs from ``fmu_columns``, their
    modelDescriptions').  A missing value is an empty cell (NaN: a quantity not defined there)."""
    from .columns import describe

    described = describe(frame.columns, fmu_columns)
    name = re.sub(r"[^a-z0-9._-]", "-", Path(path).stem.lower())
    fields = [{"name": str(c), "type": _field_type(frame[c].dtype), **described[c]} for c in frame.columns]
    return {"profile": "tabular-data-resource", "name": name, "path": Path(path).name, "format": "csv",
            "mediatype": "text/csv", "encoding": "utf-8",
            "schema": {"fields": fields, "missingValues": [""]}}


def write_csv(path: Path, frame: pd.DataFrame, fmu_columns: dict[str, dict] | None = None) -> Path:
    """The CSV (full double precision, so that other toolchains read back exactly what was
    computed) and, beside it, ``<name>.columns.json``, its Frictionless Tabular Data Resource
    (``csv_resource``): each column's type, unit, description and source."""
    sidecar = csv_resource(path, frame, fmu_columns)
    written = atomic_write(path, lambda tmp: frame.to_csv(tmp, index=False, float_format="%.10g"))
    write_json(Path(path).with_name(Path(path).stem + ".columns.json"), sidecar)
    return written


def write_figure(path: Path, figure) -> Path:
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda tmp: figure.savefig(tmp, format="png", dpi=110))
    finally:
        plt.close(figure)


@contextlib.contextmanager
def output_folder(out: Path) -> Iterator[Path]:
    """Claim ``out`` for one run: refused if it is a file, the filesystem root or the home
    folder, or if another cosim is writing there (an advisory lock on ``out/.cosim.lock``, which
    the system releases when its holder dies, so a crashed run leaves no stale lock).  A folder
    made here and left empty (bad input stopped the run) is removed again."""
    out = Path(out)
    resolved = out.resolve()
    if resolved == Path(resolved.anchor) or resolved == Path.home().resolve():
        raise UserError(f"--out {out}: refusing to write into {resolved} (choose a folder of its own)")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file, not a folder")
    parent = resolved.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise UserError(f"--out {out}: {parent} is not writable")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    lock_path = out / ".cosim.lock"
    lock = open(lock_path, "a")
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"--out {out}: another cosim run is writing there now") from None
        yield out
    finally:
        lock.close()
        if created and [p.name for p in out.iterdir()] == [lock_path.name]:
            lock_path.unlink()
            out.rmdir()
