"""Which normaliser a reaching block uses: its model's, else the calibration's, else none
(refused with what is missing). Fake clock, protocols/demo.toml."""

from __future__ import annotations

import numpy as np

from server.features import Normalizer
from server.runtime import Role
from server.storage import DataRoot

MODEL_MAX = 100.0  # the model's training maxima (feature units), unlike any calibration


def _uncalibrated(rig, model_normalizer: bool) -> None:
    """A session with a source and an M model, but no calibration."""
    rig.cmd(type="create_session", participant_code="P11", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    s = rig.runner.session
    model = rig.trainer.train("M", None, lambda info: None)
    if model_normalizer:
        model["normalizer"] = Normalizer(max_per_channel=(MODEL_MAX,) * 8).model_dump(mode="json")
    s.models["M"] = model
    assert s.normalizer is None


def test_without_calibration_the_block_runs_on_the_models_normaliser(rig) -> None:
    _uncalibrated(rig, model_normalizer=True)
    s = rig.runner.session
    rig.cmd(type="start_block", index=0)
    assert rig.engine.snapshot()["activity"]["normalizer_source"] == "model"
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    t_block = s.t_sim_s
    rig.run(1.5)
    assert rig.controllers[-1].features > 20  # the controller got normalised features
    (seg,) = rig.rec.of("events", "block_segment_start")
    assert seg["normalizer"]["source"] == "model"
    assert seg["normalizer"]["max_per_channel"] == [MODEL_MAX] * 8
    rig.engine.stop()
    store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
    (stored,) = store.events("block_segment_start")
    assert stored.payload["normalizer"]["source"] == "model"
    t_raw, raw = store.read_stream("rms", t0=t_block)
    t_norm, norm = store.read_stream("features", t0=t_block)
    assert len(t_norm) == len(t_raw) > 20
    expected = np.clip(raw["rms_7"] / MODEL_MAX, 0.005, 1.0)
    assert np.allclose(norm["rms_7"], expected, rtol=1e-12)


def test_with_neither_normaliser_the_block_is_refused_naming_what_is_missing(rig) -> None:
    _uncalibrated(rig, model_normalizer=False)
    res = rig.cmd(type="start_block", index=0, ok=False)
    assert "no calibration" in res.message
    assert "M model carries none" in res.message
    assert rig.phase == "ready" and rig.rec.of("events", "block_segment_start") == []
    rig.runner.session.models.clear()
    res = rig.cmd(type="start_block", index=0, ok=False)
    assert "Train M first" in res.message and "calibrate" in res.message


def test_a_model_without_normaliser_uses_the_calibration_and_says_so(rig) -> None:
    rig.quick_blocks()  # calibrated; the FakeTrainer's models carry no normaliser
    s = rig.runner.session
    rig.cmd(type="start_block", index=0)
    (seg,) = rig.rec.of("events", "block_segment_start")
    assert seg["normalizer"]["source"] == "calibration"
    assert seg["normalizer"]["max_per_channel"] == list(s.normalizer.max_per_channel)
    assert rig.runner.normalizer() is s.normalizer
