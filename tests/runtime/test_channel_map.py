"""One channel map, end to end, with a map that is not the paper's (extensor 3, flexor 6,
baseline 1 2 3 6; 1-based as the protocol states it): ``dataset synth`` with that
protocol -> training of M and B (small budgets) -> a live block through the runtime on
the fake clock, whose controller reads those channels and whose stored ``u_ext`` /
``u_flex`` come from them; and the refusal of a model trained with another map."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.acquisition import SyntheticEmgConfig, SyntheticSource
from server.kernels import MController
from server.modelfile import ModelFileError, check_channel_map, make_controller
from server.participants import synthesize_dataset
from server.protocol import Channels, load_bounds, load_protocol
from server.runtime import Engine, FakeClock, Role, parse_command
from server.runtime._config import EngineConfig
from server.storage import DataRoot
from server.training import BSettings, MSettings, load_dataset, m_rows, train_b, train_m
from tests.runtime._doubles import FakeTrainer, Recorder

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"
MAP = "extensor = 3\nflexor = 6\nbaseline = [1, 2, 3, 6]\n"
PAPER_MAP = "extensor = 4\nflexor = 8\nbaseline = [1, 2, 3, 4, 5, 6, 7, 8]\n"


def _protocols(folder: Path) -> Path:
    """protocols/ with demo.toml's [channels] replaced by ``MAP``."""
    shutil.copytree(PROTOCOLS, folder)
    demo = folder / "demo.toml"
    text = demo.read_text()
    assert PAPER_MAP in text  # the file this test edits still has the paper's map
    demo.write_text(text.replace(PAPER_MAP, MAP))
    return folder


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("chmap")
    protocols = _protocols(root / "protocols")
    protocol = load_protocol(protocols / "demo.toml")
    assert protocol.channels == Channels(extensor=3, flexor=6, baseline=(1, 2, 3, 6))
    synthesize_dataset(root / "ds", seed=7, profile="able", protocol=protocol)
    ds = load_dataset(root / "ds")
    m = train_m(
        ds,
        load_bounds(PROTOCOLS / "mtu_bounds.toml"),
        MSettings(anneal=MSettings().anneal.model_copy(update={"max_evaluations": 4})),
    )
    b = train_b(ds, BSettings(hidden_layer_sizes=(8,), max_iter=50))
    return {"root": root, "protocols": protocols, "ds": ds, "M": m, "B": b}


def test_the_dataset_and_the_training_use_the_protocols_map(trained) -> None:
    ds = trained["ds"]
    assert ds.channels == Channels(extensor=3, flexor=6, baseline=(1, 2, 3, 6))
    assert ds.describe()["channel_map"]["from"] == "protocol of the session"
    # The virtual participant's electrodes sit on channels 3 and 6: those carry the
    # muscles' EMG (crosstalk gives a neighbour 0.3 of it), not the paper's 4 and 8.
    rms = np.sqrt(np.mean(ds.emg**2, axis=0))
    assert rms[2] > 2 * rms[3] and rms[5] > 2 * rms[4] and rms[5] > 2 * rms[7]
    rows = m_rows(ds, "train")
    np.testing.assert_array_equal(rows.e, ds.rows("train").e[:, [2, 5]])  # extensor, flexor
    assert trained["M"]["channel_map"] == {"extensor": 3, "flexor": 6}
    assert trained["B"]["channel_map"] == {"baseline": [1, 2, 3, 6]}
    assert "channels" not in trained["M"] and "channels" not in trained["B"]
    assert trained["B"]["mlp"]["x_mean"].__len__() == 4  # one input per baseline channel


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_an_export_trains_on_the_sessions_map(trained, tmp_path: Path, fmt: str) -> None:
    """An export carries the session's protocol (its ``protocol`` table), so training
    from the export folder uses the same map as training from the session."""
    from server.storage.export import export_session

    export_session(trained["root"] / "ds", fmt, tmp_path / fmt)
    ds = load_dataset(tmp_path / fmt)
    assert ds.channels == trained["ds"].channels
    assert ds.describe()["channel_map"]["from"] == "protocol of the session"
    np.testing.assert_array_equal(m_rows(ds, "train").e, m_rows(trained["ds"], "train").e)


def test_the_controllers_read_the_recorded_channels(trained) -> None:
    m = make_controller(trained["M"])
    assert isinstance(m, MController) and m.channels == (2, 5)
    b = make_controller(trained["B"])
    row = np.linspace(0.1, 0.8, 8)
    b.on_features(row)
    other = row.copy()
    other[[3, 4, 6, 7]] = 0.005  # channels outside the baseline change nothing
    b2 = make_controller(trained["B"])
    b2.on_features(other)
    assert b.state.q_r_rad == b2.state.q_r_rad  # type: ignore[attr-defined]
    other[2] = 0.9  # channel 3 is an input
    b3 = make_controller(trained["B"])
    b3.on_features(other)
    assert b3.state.q_r_rad != b.state.q_r_rad  # type: ignore[attr-defined]


class _Rig:
    """The runtime on the fake clock with the real controller factory."""

    def __init__(self, tmp_path: Path, protocols: Path, *, real_sources: bool = False) -> None:
        self.rec = Recorder()
        self.controllers: list[Any] = []
        self.seq = 0  # keyboard/mouse messages sent
        cfg = EngineConfig(protocols_dir=protocols, synchronous_publish=True, inline_training=True)
        self.engine = Engine(
            cfg,
            tmp_path / "data",
            self.rec,
            FakeClock(t0_s=100.0),
            controller_factory=self._controller,
            trainer=FakeTrainer(),
            dataset_builder=lambda s: {"session_id": s.session_id},
            # real_sources: the engine's own factory (make_source) builds every kind.
            source_factory=None if real_sources else self._source,
        )

    @staticmethod
    def _source(kind: str, settings: dict[str, Any], clock_fn: Any, data_dir: Path) -> Any:
        """Synthetic EMG with the muscles on the protocol's channels 3 and 6 (noise and
        crosstalk make every channel's features differ)."""
        config = SyntheticEmgConfig(source_channels=(2, 5))

        def drives(t_s: np.ndarray) -> np.ndarray:
            phase = np.sin(2.0 * np.pi * np.asarray(t_s) / 2.0)
            return np.stack([0.3 - 0.2 * phase, 0.3 + 0.2 * phase], axis=-1)

        return SyntheticSource(config, drives, seed=3, clock=clock_fn)

    def _controller(self, model: dict[str, Any]) -> Any:
        c = make_controller(model)
        self.controllers.append(c)
        return c

    def cmd(self, ok: bool = True, role: Role = Role.CLINICIAN, **data: Any) -> Any:
        res = self.engine.handle(parse_command(data), role)
        assert res.ok is ok, res.message
        return res

    def run(self, seconds: float) -> None:
        """``seconds`` of fake time; the task page's ``task_shown`` as the browser sends it
        (the EMG is the synthetic source's own: no hand drives it)."""
        for _ in range(round(seconds * self.engine.config.tick_hz) // 5):
            self.engine.run_ticks(5)
            s = self.engine.runner.session
            if s.source_kind == "keyboard":  # a held co-contraction key: both muscles on
                self.seq += 1
                msg = {"type": "virtual_emg", "wrist": 0.0, "cocontraction": 0.5}
                self.engine.virtual_input(s.session_id, {**msg, "seq": self.seq})
            act = self.engine.runner.activity
            if getattr(act, "awaiting_task_shown", False):
                self.cmd(type="task_shown", trial_index=act.trial_index, role=Role.PARTICIPANT)
        self.engine.runner.session.writer.flush()

    def calibrated_session(
        self, models: dict[str, Any], kind: str = "virtual", settings: dict[str, Any] | None = None
    ) -> Any:
        self.cmd(type="create_session", participant_code="P31", protocol="demo.toml")
        self.cmd(type="select_source", kind=kind, settings=settings or {})
        self.cmd(type="start_calibration")
        waited = 0.0
        while self.engine.runner.phase != "ready":
            assert waited < 10, "calibration did not finish"
            self.run(0.5)
            waited += 0.5
        s = self.engine.runner.session
        for method, doc in models.items():
            s.models[method] = doc
            s.tau_f_max_nm[method] = 20.0
        return s


def test_a_live_block_feeds_and_stores_the_protocols_channels(trained, tmp_path: Path) -> None:
    rig = _Rig(tmp_path, trained["protocols"])
    try:
        s = rig.calibrated_session({"M": trained["M"], "B": trained["B"]})
        assert s.protocol.channels.extensor == 3
        rig.cmd(type="start_block", index=0)  # demo.toml's block 0 runs method M
        rig.cmd(type="ready", role=Role.PARTICIPANT)
        t_block = s.t_sim_s
        rig.run(1.0)
        (ctrl,) = rig.controllers
        assert isinstance(ctrl, MController) and ctrl.channels == (2, 5)
        rig.engine.stop()
        store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
        _, feats = store.read_stream("features", t0=t_block)
        _, state = store.read_stream("state", t0=t_block)
        u_ext, u_flex = state["u_ext"], state["u_flex"]
        assert len(u_ext) > 500 and np.isfinite(u_ext[-1])
        # Every stored u is the newest normalised feature of its channel (ext = ch3 =
        # rms_2, flex = ch6 = rms_5), none that of the paper's channels 4 and 8.
        for u, col, wrong in ((u_ext, "rms_2", "rms_3"), (u_flex, "rms_5", "rms_7")):
            held = set(np.round(u[np.isfinite(u)], 12))
            assert len(held) > 5  # the features vary (not all at the floor)
            assert held <= set(np.round(feats[col], 12)), col
            assert not held & set(np.round(feats[wrong], 12)), wrong
    finally:
        rig.engine.stop()


# Settings that keep both simulated muscles busy through a block: the synthetic
# alternation is fast (one flexion + extension per second), the virtual participant
# co-contracts (its reaching alone keeps the drives near its noise floor), and the
# keyboard rig holds a co-contraction key (``_Rig.run``).
_BUSY = {
    "synthetic": {"period_s": 1.0},
    "virtual": {"strategy": {"name": "busy", "baseline_cocontraction": 0.3}},
    "keyboard": {},
}


@pytest.mark.parametrize("kind", sorted(_BUSY))
def test_a_simulated_source_puts_its_muscles_on_the_protocols_channels(
    trained, tmp_path: Path, kind: str
) -> None:
    rig = _Rig(tmp_path, trained["protocols"], real_sources=True)
    try:
        s = rig.calibrated_session({"M": trained["M"], "B": trained["B"]}, kind, _BUSY[kind])
        (selected,) = rig.rec.of("events", "source_selected")
        assert selected["muscle_channels"] == {
            "extensor": 3,
            "flexor": 6,
            "from": "protocol",
        }
        rig.cmd(type="start_block", index=0)
        rig.cmd(type="ready", role=Role.PARTICIPANT)
        t_block = s.t_sim_s
        rig.run(2.0)
        rig.engine.stop()
        store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
        _, emg = store.read_stream("emg", t0=t_block)
        x = np.column_stack([emg[f"emg_{k}"] for k in range(8)])
        assert len(x) > 300  # 2 s at 200 Hz
        rms = np.sqrt(np.mean(x**2, axis=0))
        # The muscles are on channels 3 and 6 (0-based 2, 5): they carry the most. Every
        # other channel carries crosstalk (0.3 of a muscle one channel away, 0.09 two
        # away: at most ~0.32 of the stronger muscle) and the noise floor. Before the
        # engine placed them, channels 4 and 8 carried them whatever the protocol said.
        assert set(np.argsort(rms)[-2:]) == {2, 5}, np.round(rms, 2)
        others = np.delete(rms, [2, 5])
        assert others.max() < 0.5 * max(rms[2], rms[5]), np.round(rms, 2)
    finally:
        rig.engine.stop()


def test_a_model_of_another_map_is_refused_naming_both(trained, tmp_path: Path) -> None:
    with pytest.raises(ModelFileError) as err:
        check_channel_map(trained["M"], Channels(), "model", "the protocol")
    msg = str(err.value)
    assert "extensor 3, flexor 6" in msg and "extensor 4, flexor 8" in msg
    # In the runtime: the paper's map in the session's protocol, the model's map is 3/6.
    rig = _Rig(tmp_path, PROTOCOLS)
    try:
        rig.calibrated_session({"M": trained["M"], "B": trained["B"]})
        res = rig.cmd(type="start_block", index=0, ok=False)
        assert "this session's protocol maps" in res.message
        assert "step " in res.message and "the M model was trained" in res.message
        assert "extensor 3, flexor 6" in res.message and "extensor 4, flexor 8" in res.message
        assert rig.rec.of("events", "block_segment_start") == []
    finally:
        rig.engine.stop()


def test_files_without_a_recorded_map_are_read_as_their_writer_wrote_them() -> None:
    from server.modelfile import model_channel_map

    assert model_channel_map({"method": "M", "channels": [3, 7]}) == {"extensor": 4, "flexor": 8}
    assert model_channel_map({"method": "M", "channels": [2, 5]}) == {"extensor": 3, "flexor": 6}
    assert model_channel_map({"method": "M"}) == {"extensor": 4, "flexor": 8}
    b = {"method": "B", "normalizer": {"max_per_channel": [1.0] * 8}}
    assert model_channel_map(b) == {"baseline": [1, 2, 3, 4, 5, 6, 7, 8]}
    with pytest.raises(ModelFileError, match="channel_map"):
        model_channel_map({"method": "M", "channel_map": {"extensor": 3}})
    with pytest.raises(ModelFileError, match="both 3"):
        model_channel_map({"method": "M", "channel_map": {"extensor": 3, "flexor": 3}})
