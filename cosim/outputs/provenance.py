"""What every ``summary.json`` records of where its numbers came from: cosim's version and git
commit (where it runs from a checkout), Python's and the libraries' versions, and the SHA-256 of
each FMU the scenario names."""

from __future__ import annotations

import hashlib
import platform
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "scipy", "pandas", "fmpy", "pybullet", "PyYAML", "jsonschema")


@lru_cache(maxsize=1)
def _commit() -> str | None:
    """The checkout's commit (with ``+changes`` when its tracked files differ), or None outside one."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


@lru_cache(maxsize=64)
def _sha256(path: str, size: int, mtime: float) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def provenance(scenario_data: dict) -> dict:
    from .. import __version__

    fmus = {}
    for entry in scenario_data.get("actuators", {}).values():
        for key in ("fmu", "standalone_fmu"):
            if entry.get(key) and Path(entry[key]).is_file():
                p = Path(entry[key])
                stat = p.stat()
                fmus[str(p)] = _sha256(str(p), stat.st_size, stat.st_mtime)
    return {"cosim_version": __version__, "git_commit": _commit(), "python": platform.python_version(),
            "packages": {name: _version(name) for name in PACKAGES}, "fmus_sha256": dict(sorted(fmus.items()))}
