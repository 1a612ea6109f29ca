"""numba's on-disk cache is chosen per version of the compiled sources (server/__init__).

numba stamps a cached kernel with its own file only: a kernel inlining another module's
code kept the old machine code after that module changed. The cache folder is named for
a digest of every module of the compiled packages, so any edit there compiles afresh."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import server
from server import _COMPILED_PACKAGES, _compiled_sources_digest

ROOT = Path(server.__file__).resolve().parent


def _tree(tmp: Path) -> Path:
    root = tmp / "server"
    for pkg in _COMPILED_PACKAGES:
        (root / pkg).mkdir(parents=True)
        (root / pkg / "__init__.py").write_text(f"# {pkg}\n")
    (root / "kernels" / "_layout.py").write_text("O_T = 0\n")
    (root / "api").mkdir()
    (root / "api" / "_app.py").write_text("x = 1\n")
    return root


def test_the_digest_follows_every_compiled_module_and_only_those(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    d0 = _compiled_sources_digest(root)
    layout = root / "kernels" / "_layout.py"
    layout.write_text("O_T = 1\n")  # a constant compiled into the kernels
    d1 = _compiled_sources_digest(root)
    assert d1 != d0
    layout.write_text("O_T = 0\n")
    assert _compiled_sources_digest(root) == d0  # back to a version: its folder again
    (root / "api" / "_app.py").write_text("x = 2\n")  # no compiled code there
    assert _compiled_sources_digest(root) == d0


def _cache_dir(env: dict[str, str]) -> tuple[str, str]:
    code = (
        "import os, server, numba; "
        "print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    return out[0], out[1]


def test_numba_caches_in_the_folder_of_this_digest_also_in_child_processes(
    tmp_path: Path,
) -> None:
    drop = ("NUMBA_CACHE_DIR", "IMPEDANCE_LAB_NUMBA_BASE")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    digest = _compiled_sources_digest(ROOT)
    env_dir, numba_dir = _cache_dir(env)
    assert env_dir == numba_dir == str(tmp_path / "cache" / digest)
    # A child inherits NUMBA_CACHE_DIR (already the digest's folder) and the base: it
    # must land in the same folder, not in a folder nested one digest deeper.
    child = dict(env, NUMBA_CACHE_DIR=env_dir, IMPEDANCE_LAB_NUMBA_BASE=str(tmp_path / "cache"))
    assert _cache_dir(child) == (env_dir, env_dir)
