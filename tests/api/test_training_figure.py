"""The tracking figure of a trained model, rendered by the server for the clinician
(issue 14, defect 9: training ended with "done" and no figure)."""

from __future__ import annotations

import pytest

from server.storage import DataRoot, Model
from server.training import BSettings, load_dataset, train_b
from tests.training._synth import write_tiny_dataset

from .conftest import Env


@pytest.fixture
def trained(env: Env) -> str:
    sid = "TINY1"
    root: DataRoot = env.svc.data_root
    folder = write_tiny_dataset(root.path / sid)
    doc = train_b(load_dataset(folder), BSettings(hidden_layer_sizes=(8,), max_iter=50))
    store = root.open_session(sid)
    with store.writer() as w:
        w.append_model(Model(kind="B", parameters=doc, name="B-tiny"), wait=True)
    return sid


def test_the_tracking_figure_is_a_png_for_the_clinician(env: Env, trained: str) -> None:
    url = f"/api/sessions/{trained}/training/B.png"
    assert env.client.get(url).status_code == 401  # clinicians only
    env.login()
    resp = env.client.get(url)
    assert resp.status_code == 200 and resp.headers["content-type"] == "image/png"
    assert resp.content[:8] == b"\x89PNG\r\n\x1a\n" and len(resp.content) > 10_000
    missing = env.client.get(f"/api/sessions/{trained}/training/M.png")
    assert missing.status_code == 404 and "no M model" in missing.json()["detail"]


def test_an_unknown_session_is_a_404_not_a_500(env: Env) -> None:
    # Found by the schema fuzzing: GET /api/sessions/00/training/B.png raised
    # SessionNotFoundError (a 500).
    env.login()
    resp = env.client.get("/api/sessions/00/training/B.png")
    assert resp.status_code == 404 and "no session 00" in resp.json()["detail"]
