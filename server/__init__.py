"""impedance-lab: sEMG-driven Hill-type muscle models commanding a variable impedance controller.

The package is split in two layers (DESIGN.md §2): a pure numerical core
(``mtu``, ``dynamics``, ``control``, ``intent``, ``kernels``, ``features``,
``task``, ``metrics``, ``training``) and a thin async shell (``acquisition``,
``runtime``, ``storage``, ``api``, ``viz``, ``cli``).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

__version__ = "0.1.0"

# Packages whose modules hold numba-compiled code or values compiled into it (layouts,
# constants). numba stamps a cached kernel with the file that defines it only, so a
# kernel that inlines another module's code kept running the old machine code after
# that module changed, and tests that demand bit-identical numbers checked stale code.
_COMPILED_PACKAGES = (
    "acquisition", "control", "dynamics", "features", "intent", "kernels", "mtu",
    "participants",
)  # fmt: skip


def _compiled_sources_digest(root: Path) -> str:
    """sha256 (16 hex) over the path and bytes of every module of ``_COMPILED_PACKAGES``."""
    h = hashlib.sha256()
    for pkg in _COMPILED_PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return os.access(folder, os.W_OK)
    except OSError:
        return False


def _use_numba_cache_per_source() -> None:
    """Point numba's on-disk cache at a folder named for the compiled sources' digest:
    ``$NUMBA_CACHE_DIR`` (or ``.numba-cache`` beside the package, or the temp folder if
    that is read-only) ``/<digest>``. Any edit of a compiled package compiles afresh;
    going back to a version reuses its folder. Runs before any kernel module is
    imported (the kernels choose their cache place when they are decorated)."""
    root = Path(__file__).resolve().parent
    try:
        digest = _compiled_sources_digest(root)
    except OSError:
        return  # sources not readable as files (a zip import): numba's own default
    base = os.environ.get("IMPEDANCE_LAB_NUMBA_BASE") or os.environ.get("NUMBA_CACHE_DIR")
    candidates = [Path(base)] if base else []
    candidates += [
        root.parent / ".numba-cache",
        Path(tempfile.gettempdir()) / "impedance-lab-numba",
    ]
    for folder in candidates:
        if _writable(folder / digest):
            # Children (Dask workers, spawned processes) derive the same folder again.
            os.environ.setdefault("IMPEDANCE_LAB_NUMBA_BASE", str(folder))
            os.environ["NUMBA_CACHE_DIR"] = str(folder / digest)
            numba_config = sys.modules.get("numba.core.config")
            if numba_config is not None:  # numba was imported first: tell it as well
                numba_config.CACHE_DIR = str(folder / digest)  # type: ignore[attr-defined]
            return


_use_numba_cache_per_source()
