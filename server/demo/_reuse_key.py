"""The key of a training: everything a training of M or B reads, and its digest.

Two trainings with equal keys give the same model, bit for bit (the training is
deterministic for a given dataset and seed), so a run may store the first and hand
it to the second (``_reuse.py``). The key holds:

- ``dataset``: the loaded dataset as the training reads it, by content, not by name
  (``TrainingDataset.describe()`` without its ``path``: the digest of the EMG, angle
  and trial arrays, the channel map, the feature settings and band, every trial, the
  split and the normaliser);
- ``training``: the protocol's whole ``[training]`` table except the other method's
  sub-table (M's key has ``[training.m]`` with its bounds, B's ``[training.b]``; the
  shared split settings are in both), so a setting added there later is in the key
  without a change here; and the settings object the trainer was built with
  (``MSettings`` / ``BSettings``: also the code's defaults, e.g. penalties) without
  M's ``threads``, which do not change M's answer (checked by a test in
  tests/demo/test_reuse.py);
- ``blas_threads``: the BLAS thread counts of this process, which do change B's MLP in
  its last bits (measured 2026-12-23: 1 and 2 threads give different weights); kept
  for M too, where they are equal in every run, so a key never depends on a claim
  about a library;
- ``code``: the model format version, the package versions a model records
  (``server.modelfile.versions``), the machine and the host CPU the numba kernels are
  compiled for, and a digest of the source of every ``server`` package the training
  imports (found by reading the imports, so a changed kernel or loader makes a new
  key even when the version string is the same).
"""

from __future__ import annotations

import ast
import hashlib
import json
import platform
from functools import lru_cache
from pathlib import Path
from typing import Any

from server.modelfile import FORMAT_VERSION, jsonable, versions
from server.protocol import Protocol

KEY_VERSION = "impedance-lab training key v1"
_SERVER = Path(__file__).resolve().parents[1]  # the ``server`` package folder
_OTHER = {"M": "b", "B": "m"}


def _imported_packages(pkg: str) -> set[str]:
    """The ``server`` sub-packages (or top-level modules) that ``pkg``'s files import."""
    base = _SERVER / pkg
    files = sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]
    out: set[str] = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            out |= {n.split(".")[1] for n in names if n.startswith("server.")}
    return out


def training_packages() -> list[str]:
    """``server`` packages the training depends on: ``training`` and, transitively,
    every ``server.X`` its files import (deferred imports too: all are read)."""
    seen: set[str] = set()
    todo = ["training"]
    while todo:
        pkg = todo.pop()
        if pkg in seen:
            continue
        seen.add(pkg)
        todo += sorted(_imported_packages(pkg) - seen)
    return sorted(seen)


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 over the source files of ``training_packages()`` and ``server/__init__``."""
    h = hashlib.sha256()
    files = [_SERVER / "__init__.py"]
    for pkg in training_packages():
        base = _SERVER / pkg
        files += sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]
    for f in files:
        h.update(str(f.relative_to(_SERVER)).encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


@lru_cache(maxsize=1)
def _host() -> dict[str, str]:
    import llvmlite.binding as llvm

    return {"machine": platform.machine(), "cpu": str(llvm.get_host_cpu_name())}


def blas_threads() -> list[int]:
    """The distinct thread counts of the BLAS libraries loaded in this process."""
    from threadpoolctl import threadpool_info  # type: ignore[import-untyped]

    return sorted({int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"})


def training_key(method: str, dataset: Any, protocol: Protocol, settings: Any) -> dict[str, Any]:
    """The key of training ``method`` ("M"/"B") on ``dataset`` (a ``TrainingDataset``)
    under ``protocol``'s ``[training]`` with ``settings`` (its ``MSettings`` or
    ``BSettings``); JSON values only (module docstring)."""
    if method not in _OTHER:
        raise ValueError(f"method: expected 'M' or 'B', got {method!r}")
    ds = {k: v for k, v in dataset.describe().items() if k != "path"}
    table = protocol.training.model_dump(mode="json")
    table.pop(_OTHER[method], None)
    exclude = {"threads"} if method == "M" else set()
    key: dict[str, Any] = jsonable(
        {
            "key": KEY_VERSION,
            "method": method,
            "dataset": ds,
            "training": table,
            "settings": settings.model_dump(mode="json", exclude=exclude),
            "blas_threads": blas_threads(),
            "code": {
                "format_version": FORMAT_VERSION,
                "versions": versions(),
                "sources_sha256": code_digest(),
                **_host(),
            },
        }
    )
    return key


def key_digest(key: dict[str, Any]) -> str:
    """SHA-256 (hex) of the key's canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()
