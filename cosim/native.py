"""The switch of cosim's optional C paths (``fmi/_batch.c``, the master's batched FMU calls, and
``plant/_coupling.c``, the implicit coupling's step): ``COSIM_NO_BATCH=1`` turns every one off, so
the Python and numpy paths beside them can be run and compared."""

from __future__ import annotations

import os


def enabled() -> bool:
    """Whether the compiled paths may be used (each still needs its extension built)."""
    return os.environ.get("COSIM_NO_BATCH", "") in ("", "0")
