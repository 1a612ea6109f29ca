"""Training reuse (``server.demo._reuse``): a training whose key equals a stored one's
is not run again, and the model handed out equals a fresh training's bit for bit; a
changed training setting trains anew; two trainers of one key at once train once; a
second write of an entry keeps the first.

One tiny synthesised dataset (2 + 1 cue repetitions) and a copy of it in another
folder (same content, other path); M with 20 evaluations, B with 10 MLP iterations.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import threading
from pathlib import Path
from typing import Any

import pytest
from threadpoolctl import threadpool_limits

from server.demo import DemoConfig, Sweep, demo_protocol
from server.demo._reuse import ReusingTrainer, TrainingStore
from server.demo._reuse_key import key_digest, training_key, training_packages
from server.modelfile import dumps
from server.participants import synthesize_dataset
from server.protocol import Protocol
from server.training import SessionTrainer, TrainingDataset, load_dataset, training_settings

HANG_GUARD_S = 120.0  # only so that a broken lock fails the test instead of hanging it


def tiny_config(out: Path, **kw: Any) -> DemoConfig:
    return DemoConfig(
        out=out,
        participants=1,
        amputee=False,
        trials_per_block=4,
        evaluations=kw.pop("evaluations", 20),
        b_max_iter=10,
        acquisition={"fe_repetitions": 2, "urd_repetitions": 1, "move_s": 3.0, "hold_s": 0.5},
        workers=1,
        **kw,
    )


def load(folder: Path, protocol: Protocol) -> TrainingDataset:
    t = protocol.training
    return load_dataset(folder, train_fraction=t.train_fraction, split_seed=t.split_seed)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("reuse")
    protocol = demo_protocol(tiny_config(root))
    first = root / "a" / "VA01"
    synthesize_dataset(first, 1, "able", protocol)
    second = root / "b" / "VA01"
    shutil.copytree(first, second)
    return {"protocol": protocol, "ds1": load(first, protocol), "ds2": load(second, protocol)}


class Counting:
    """A trainer that counts its calls (``real``: trains for real, else a stand-in)."""

    def __init__(self, real: SessionTrainer | None = None) -> None:
        self.real, self.calls = real, 0

    def train(self, method: str, ds: Any, progress_cb: Any) -> dict[str, Any]:
        self.calls += 1
        if self.real is not None:
            return self.real.train(method, ds, progress_cb)
        return {"method": method, "call": self.calls, "dataset": {"path": ds.path}}


def reusing(store: TrainingStore, protocol: Protocol, inner: Any, **kw: Any) -> ReusingTrainer:
    ms, bs = training_settings(protocol, 1)
    return ReusingTrainer(inner, store, protocol, ms, bs, **kw)


def real_trainer(protocol: Protocol, threads: int = 1) -> SessionTrainer:
    ms, bs = training_settings(protocol, threads)
    return SessionTrainer(protocol.training.m.bounds, ms, bs)


def without(doc: dict[str, Any], *keys: str) -> str:
    """The model's canonical text without ``keys`` (``wall_time_s`` is a measured time)."""
    return dumps({k: v for k, v in doc.items() if k not in keys})


@pytest.mark.parametrize("method", ["M", "B"])
def test_reused_model_equals_a_fresh_training(
    data: dict[str, Any], tmp_path: Path, method: str
) -> None:
    protocol, store = data["protocol"], TrainingStore(tmp_path / "trainings")
    first = reusing(store, protocol, Counting(real_trainer(protocol)), participant="VA01")
    first.session_folder = tmp_path / "points" / "p01" / "seed-0" / "VA01-1"
    trained = first.train(method, data["ds1"], lambda info: None)
    assert first.outcomes == {method: "trained"} and "reused" not in trained

    inner = Counting(real_trainer(protocol))
    progress: list[dict[str, Any]] = []
    second = reusing(store, protocol, inner, participant="VA01")
    got = second.train(method, data["ds2"], progress.append)
    assert inner.calls == 0 and second.outcomes == {method: "reused"}

    fresh = real_trainer(protocol).train(method, data["ds2"], lambda info: None)
    assert without(got, "wall_time_s", "reused") == without(fresh, "wall_time_s")
    assert got["dataset"]["path"] == data["ds2"].path  # this session's data, same content
    rec = got["reused"]
    assert rec["training"] == first.digests[method] == second.digests[method]
    assert rec["session_folder"] == "points/p01/seed-0/VA01-1"
    assert rec["dataset_path"] == data["ds1"].path
    assert rec["text"] == (
        f"reused from training {rec['training'][:16]} of session points/p01/seed-0/VA01-1"
    )
    assert progress[-1]["reused"] == rec  # what the Training activity stores with the model


def test_m_threads_do_not_change_the_model(data: dict[str, Any]) -> None:
    # Why M's key leaves out its threads (the sweep's workers use 1, a demo in-process 2).
    one = real_trainer(data["protocol"], 1).train("M", data["ds1"], lambda info: None)
    two = real_trainer(data["protocol"], 2).train("M", data["ds1"], lambda info: None)
    assert (one["optimiser"]["threads"], two["optimiser"]["threads"]) == (1, 2)
    for doc in (one, two):
        doc["optimiser"] = {k: v for k, v in doc["optimiser"].items() if k != "threads"}
    assert without(one, "wall_time_s") == without(two, "wall_time_s")


def test_blas_threads_are_part_of_the_key(data: dict[str, Any]) -> None:
    # B's MLP differs in its last bits between 1 and 2 BLAS threads (measured), so a
    # process with other BLAS threads must not take another's B.
    _ms, bs = training_settings(data["protocol"], 1)
    with threadpool_limits(1):
        one = training_key("B", data["ds1"], data["protocol"], bs)
    with threadpool_limits(2):
        two = training_key("B", data["ds1"], data["protocol"], bs)
    assert one["blas_threads"] == [1] and two["blas_threads"] == [2]
    assert key_digest(one) != key_digest(two)


def test_the_dataset_is_keyed_by_content_not_by_name(data: dict[str, Any]) -> None:
    protocol = data["protocol"]
    ms, _bs = training_settings(protocol, 1)
    k1 = training_key("M", data["ds1"], protocol, ms)
    assert k1 == training_key("M", data["ds2"], protocol, ms)  # other folder, same data
    other = dataclasses.replace(data["ds1"], sha256="0" * 64)  # other samples, same name
    assert key_digest(training_key("M", other, protocol, ms)) != key_digest(k1)


def _keys(cfg: DemoConfig, ds: TrainingDataset) -> dict[str, str]:
    protocol = demo_protocol(cfg)
    ms, bs = training_settings(protocol, 1)
    return {
        "M": key_digest(training_key("M", ds, protocol, ms)),
        "B": key_digest(training_key("B", ds, protocol, bs)),
    }


def test_points_that_change_a_training_setting_train_anew(
    data: dict[str, Any], tmp_path: Path
) -> None:
    """Through the sweep's own point settings: evaluations and training.m.seed change
    M's key only, training.b.seed B's only, the screen scale neither."""
    base = tiny_config(tmp_path / "sweep")
    grid = {
        "evaluations": (20, 21),
        "training.m.seed": (0, 7),
        "training.b.seed": (0, 3),
        "screen.px_per_deg": (2.0, 10.0),
    }
    sweep = Sweep(grid, (0,), base)
    keys = {
        tuple(p.values.values()): _keys(sweep.config(p, 0), data["ds1"]) for p in sweep.points()
    }
    ref = keys[(20, 0, 0, 2.0)]
    assert keys[(20, 0, 0, 10.0)] == ref
    assert keys[(21, 0, 0, 2.0)]["M"] != ref["M"] and keys[(21, 0, 0, 2.0)]["B"] == ref["B"]
    assert keys[(20, 7, 0, 2.0)]["M"] != ref["M"] and keys[(20, 7, 0, 2.0)]["B"] == ref["B"]
    assert keys[(20, 0, 3, 2.0)]["B"] != ref["B"] and keys[(20, 0, 3, 2.0)]["M"] == ref["M"]
    # ... and a store holding the reference point's models trains the changed one anew.
    store = TrainingStore(tmp_path / "trainings")
    p_ref = demo_protocol(sweep.config(sweep.points()[0], 0))
    reusing(store, p_ref, Counting()).train("M", data["ds1"], lambda info: None)
    changed = next(p for p in sweep.points() if p.values["training.m.seed"] == 7)
    inner = Counting()
    trainer = reusing(store, demo_protocol(sweep.config(changed, 0)), inner)
    trainer.train("M", data["ds2"], lambda info: None)
    assert inner.calls == 1 and trainer.outcomes == {"M": "trained"}


def test_sweep_points_share_the_sweep_store(tmp_path: Path) -> None:
    sweep = Sweep({"screen.px_per_deg": (2.0, 10.0)}, (0, 1), tiny_config(tmp_path))
    stores = {sweep.config(p, s).training_store for p in sweep.points() for s in (0, 1)}
    assert stores == {tmp_path / "trainings"}


def test_two_trainers_of_one_key_at_once_train_once(data: dict[str, Any], tmp_path: Path) -> None:
    protocol, store = data["protocol"], TrainingStore(tmp_path / "trainings")
    entered, release, waiting = threading.Event(), threading.Event(), threading.Event()

    class Gated(Counting):
        def train(self, method: str, ds: Any, progress_cb: Any) -> dict[str, Any]:
            entered.set()
            assert release.wait(HANG_GUARD_S)
            return super().train(method, ds, progress_cb)

    first_inner, second_inner = Gated(), Counting()
    first = reusing(store, protocol, first_inner)
    second = reusing(store, protocol, second_inner, on_wait=waiting.set)
    results: dict[str, dict[str, Any]] = {}
    t1 = threading.Thread(
        target=lambda: results.update(a=first.train("M", data["ds1"], lambda i: None))
    )
    t2 = threading.Thread(
        target=lambda: results.update(b=second.train("M", data["ds2"], lambda i: None))
    )
    t1.start()
    assert entered.wait(HANG_GUARD_S)  # the first holds the key's lock, training
    t2.start()
    assert waiting.wait(HANG_GUARD_S)  # the second waits for it instead of training
    release.set()
    t1.join(HANG_GUARD_S)
    t2.join(HANG_GUARD_S)
    assert (first_inner.calls, second_inner.calls) == (1, 0)
    assert (first.outcomes, second.outcomes) == ({"M": "trained"}, {"M": "reused"})
    assert results["b"]["call"] == results["a"]["call"] == 1


def test_a_second_write_of_an_entry_keeps_the_first(tmp_path: Path) -> None:
    store = TrainingStore(tmp_path)
    digest = "ab" * 32

    def entry(n: int) -> dict[str, Any]:
        return {"entry": 1, "digest": digest, "key": {"k": 1}, "origin": {}, "model": {"n": n}}

    assert store.put(digest, entry(1))["model"] == {"n": 1}
    assert store.put(digest, entry(2))["model"] == {"n": 1}  # the later writer keeps its own
    assert store.get(digest, {"k": 1})["model"] == {"n": 1}  # type: ignore[index]
    assert store.get(digest, {"k": 2}) is None  # another key under this digest: not used
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{digest}.json"]  # no partials
    store.path(digest).write_text('{"entry": 1, "dig')  # a torn file (not by put)
    assert store.get(digest) is None
    assert store.put(digest, entry(3))["model"] == {"n": 3}  # replaced, then kept
    assert json.loads(store.path(digest).read_text())["model"] == {"n": 3}


def test_the_code_digest_covers_every_package_the_training_imports() -> None:
    # The training reads features (the dataset), modelfile (its format), kernels and
    # intent (M's simulation): a change in any of them must make a new key.
    assert {"training", "features", "modelfile", "kernels", "intent", "protocol"} <= set(
        training_packages()
    )
    assert "demo" not in training_packages() and "runtime" not in training_packages()


def test_a_demo_store_names_sessions_relative_to_the_demo_out(
    data: dict[str, Any], tmp_path: Path
) -> None:
    # A demo keeps its store in <out>/demo/trainings, its sessions in <out>/<id>.
    store = TrainingStore(tmp_path / "demo" / "trainings", root=tmp_path)
    first = reusing(store, data["protocol"], Counting(), participant="VA01")
    first.session_folder = tmp_path / "VA01-1"
    first.train("B", data["ds1"], lambda i: None)
    got = reusing(store, data["protocol"], Counting()).train("B", data["ds2"], lambda i: None)
    assert got["reused"]["session_folder"] == "VA01-1"
    assert got["reused"]["file"] == f"demo/trainings/{got['reused']['training']}.json"
