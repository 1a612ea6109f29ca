"""Training reuse: a session whose training inputs equal a training already done in the
same run folder gets that training's model instead of training again.

A sweep that varies only settings the training does not read (the screen scale, the
force field's strength) would otherwise train the same M and B at every point. The
trainer the demo hands the engine (``ReusingTrainer``, a wrapper of
``server.training.SessionTrainer``) computes the training's key (``_reuse_key``: the
dataset by content, the ``[training]`` table and settings, the BLAS threads, the code)
and looks it up in a ``TrainingStore`` folder (a sweep's ``<out>/trainings/``, a demo's
``<out>/demo/trainings/``):

- found: the stored model, with this session's dataset path in its ``dataset`` record
  and a ``reused`` record (the training's digest, the session and participant that
  trained it, that session's dataset path); otherwise equal to what training here
  would give, bit for bit (tests/demo/test_reuse.py). The runtime's Training activity
  stores it as it stores a trained model; the progress it records with the model
  (``info.progress``) carries the same ``reused`` record.
- not found: trained here, then stored under the digest (with the key and the
  session that trained it), unchanged for this session.

Two processes (two Dask workers) that need the same key at once: the second waits on
an ``flock`` of ``<digest>.lock`` while the first trains, then reuses its model; the
operating system releases the lock of a process that dies, so a killed worker blocks
nobody. An entry is written to a private file and linked into place (the first one
stays, later writers keep their own model for their own session), so a reader never
sees a partial entry.
"""

from __future__ import annotations

import contextlib
import copy
import fcntl
import json
import os
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from server.modelfile import dumps
from server.protocol import Protocol
from server.training import BSettings, MSettings, TrainingDataset, load_dataset

from ._reuse_key import key_digest, training_key

ENTRY_VERSION = 1
Report = Callable[[dict[str, Any]], None]


class TrainingStore:
    """A folder of trained models by key digest: ``<digest>.json`` holds ``{"entry":
    1, "digest", "key", "origin": {...}, "model": {...}}``. ``root``: the run's folder
    (the sweep's or the demo's ``--out``; default the folder's parent), which the
    records' paths are relative to."""

    def __init__(self, folder: Path, root: Path | None = None) -> None:
        self.folder = Path(folder)
        self.root = Path(root) if root is not None else self.folder.parent

    def path(self, digest: str) -> Path:
        return self.folder / f"{digest}.json"

    def get(self, digest: str, key: dict[str, Any] | None = None) -> dict[str, Any] | None:
        """The entry of ``digest`` (None: none, unreadable, or stored for another key)."""
        try:
            entry = json.loads(self.path(digest).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(entry, dict) or entry.get("entry") != ENTRY_VERSION:
            return None
        if entry.get("digest") != digest or not isinstance(entry.get("model"), dict):
            return None
        if key is not None and entry.get("key") != key:
            return None
        return entry

    def put(self, digest: str, entry: dict[str, Any]) -> dict[str, Any]:
        """Store ``entry`` unless a valid one is there already; returns the one stored."""
        self.folder.mkdir(parents=True, exist_ok=True)
        final = self.path(digest)
        tmp = final.with_name(f"{final.name}.{os.getpid()}.{uuid.uuid4().hex}.partial")
        tmp.write_text(dumps(entry), encoding="utf-8")
        try:
            os.link(tmp, final)  # atomic, and refuses to replace: the first entry stays
        except FileExistsError:
            old = self.get(digest)
            if old is not None:
                return old
            os.replace(tmp, final)  # an unreadable entry: replaced by this one
        finally:
            tmp.unlink(missing_ok=True)
        return entry

    @contextlib.contextmanager
    def lock(self, digest: str, on_wait: Callable[[], None] | None = None) -> Iterator[None]:
        """Hold the exclusive lock of ``digest`` (``on_wait`` is called first if another
        holder makes this one wait)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        with (self.folder / f"{digest}.lock").open("a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if on_wait is not None:
                    on_wait()
                fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


def _rel(path: Path, root: Path) -> str:
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path)


class ReusingTrainer:
    """The runtime's ``Trainer`` port: ``inner`` (a ``SessionTrainer``, or a wrapper of
    one, built from ``protocol``'s ``[training]`` with ``m_settings`` and
    ``b_settings``) with reuse through ``store`` (module docstring).

    ``participant`` and ``session_folder`` (set once the session exists) are recorded
    with a model trained here; ``report`` gets a ``stage`` message naming where a
    reused model came from; ``on_wait`` is called when another process holds the key.
    ``outcomes``: method -> ``"trained"`` / ``"reused"``, for the caller and tests.
    """

    def __init__(
        self,
        inner: Any,
        store: TrainingStore,
        protocol: Protocol,
        m_settings: MSettings,
        b_settings: BSettings,
        *,
        participant: str = "",
        report: Report | None = None,
        on_wait: Callable[[], None] | None = None,
    ) -> None:
        self.inner, self.store, self.protocol = inner, store, protocol
        self.settings: dict[str, MSettings | BSettings] = {"M": m_settings, "B": b_settings}
        self.participant = participant
        self.session_folder: Path | None = None
        self.report = report
        self.on_wait = on_wait
        self.outcomes: dict[str, str] = {}
        self.digests: dict[str, str] = {}

    def key(self, method: str, dataset: TrainingDataset) -> dict[str, Any]:
        if method not in self.settings:
            raise ValueError(f"method: expected 'M' or 'B', got {method!r}")
        return training_key(method, dataset, self.protocol, self.settings[method])

    def dataset(self, dataset: TrainingDataset | str | Path) -> TrainingDataset:
        if isinstance(dataset, TrainingDataset):
            return dataset
        t = self.protocol.training
        return load_dataset(dataset, train_fraction=t.train_fraction, split_seed=t.split_seed)

    def train(
        self, method: str, dataset: Any, progress_cb: Callable[[dict[str, Any]], object]
    ) -> dict[str, Any]:
        ds = self.dataset(dataset)
        key = self.key(method, ds)
        digest = key_digest(key)
        self.digests[method] = digest
        with self.store.lock(digest, self.on_wait):
            entry = self.store.get(digest, key)
            if entry is None:
                doc: dict[str, Any] = self.inner.train(method, ds, progress_cb)
                self.store.put(digest, self._entry(digest, key, doc))
                self.outcomes[method] = "trained"
                return doc
        doc = self._reused(entry, ds)
        progress_cb(_progress(method, doc))
        self.outcomes[method] = "reused"
        if self.report is not None:
            self.report({"kind": "stage", "code": self.participant,
                         "stage": f"{method}: {doc['reused']['text']}"})  # fmt: skip
        return doc

    def _entry(self, digest: str, key: dict[str, Any], doc: dict[str, Any]) -> dict[str, Any]:
        folder = self.session_folder
        origin = {
            "participant": self.participant,
            "session_id": None if folder is None else folder.name,
            "session_folder": None if folder is None else _rel(folder, self.store.root),
            "dataset_path": _dataset_path(doc),
        }
        return {"entry": ENTRY_VERSION, "digest": digest, "key": key, "origin": origin,
                "model": doc}  # fmt: skip

    def _reused(self, entry: dict[str, Any], ds: TrainingDataset) -> dict[str, Any]:
        doc: dict[str, Any] = copy.deepcopy(entry["model"])
        origin = entry.get("origin") or {}
        if isinstance(doc.get("dataset"), dict):
            doc["dataset"]["path"] = ds.path  # the content is equal: the key says so
        digest = str(entry["digest"])
        where = origin.get("session_folder") or origin.get("session_id")
        text = (
            f"reused from training {digest[:16]} of session {where}"
            if where is not None
            else f"trained ahead for {origin.get('participant')} (training {digest[:16]})"
        )
        doc["reused"] = {
            "training": digest,
            "file": _rel(self.store.path(digest), self.store.root),
            "participant": origin.get("participant"),
            "session_id": origin.get("session_id"),
            "session_folder": origin.get("session_folder"),
            "dataset_path": origin.get("dataset_path"),
            "text": text,
        }
        return doc


def _dataset_path(doc: dict[str, Any]) -> str | None:
    ds = doc.get("dataset")
    return str(ds.get("path")) if isinstance(ds, dict) else None


def _progress(method: str, doc: dict[str, Any]) -> dict[str, Any]:
    """The one progress report of a reused model: its training's final counts."""
    opt = doc.get("optimiser") or {}
    n = opt.get("evaluations") if method == "M" else 1
    n_max = (opt.get("settings") or {}).get("max_evaluations") if method == "M" else 1
    best = (doc.get("history") or {}).get("best_cost") if method == "M" else None
    return {"method": method, "evaluations": n, "max_evaluations": n_max,
            "best_cost": float("nan") if best is None else float(best),
            "elapsed_s": 0.0, "eta_s": 0.0, "reused": doc["reused"]}  # fmt: skip
