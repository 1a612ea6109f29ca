"""The participant's websocket drops during a running trial (keyboard/mouse source),
through the server with the real Engine (issue 14: dropped sockets in every phase, a
trial included).

Real uvicorn, the real ``Engine`` and the scripted participant of ``test_e2e_engine``.
The socket is closed right after the first trial starts: the page's virtual_emg
messages stop, the source is lost (after its 0.5 s silence timeout, far inside the
trial's 5 s), the block pauses by itself and the trial is closed as aborted with reason
"source_lost". A new socket (the page reconnected) sends again: the block resumes by
itself, the same trial runs again as a new attempt and the block finishes.
"""

from __future__ import annotations

import asyncio
import json
import re

import httpx
import pytest
import websockets

from server.api import create_app

from ._support import PASSWORD, make_settings, real_engine_factory, serve
from .test_e2e_engine import ANSWERS, Clinician, VirtualParticipant, open_keyboard_session

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]


def _of(clin: Clinician, kind: str) -> list[dict]:
    return [e for e in clin.events if e["kind"] == kind]


def test_a_socket_dropped_mid_trial_pauses_repeats_the_trial_and_resumes(tmp_path) -> None:
    app = create_app(
        make_settings(tmp_path, allowed_hosts=("127.0.0.1",)), engine_factory=real_engine_factory
    )
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)

    async def participant(port: int, base: str, tok: str) -> tuple[VirtualParticipant, list]:
        ws = await websockets.connect(f"ws://127.0.0.1:{port}/ws/participant/{tok}", origin=base)
        vp = VirtualParticipant(ws)
        return vp, [asyncio.create_task(vp.read_loop()), asyncio.create_task(vp.send_loop())]

    async def main(port: int) -> tuple[str, Clinician]:
        base = f"http://127.0.0.1:{port}"
        async with httpx.AsyncClient(base_url=base) as http:
            clin, tasks, sid, tok = await open_keyboard_session(http, port, base)
            vp, vp_tasks = await participant(port, base, tok)

            await clin.command(type="signal_check", session_id=sid)
            await clin.wait(lambda: clin.saw("signal_check_done"))
            vp.cocontraction = 1.0
            await clin.command(type="start_calibration", session_id=sid)
            await clin.wait(lambda: clin.saw("calibration_done"))
            vp.cocontraction = 0.0
            await clin.command(type="start_acquisition", session_id=sid)
            await clin.wait(lambda: clin.saw("acquisition_end"))
            await clin.command(type="train", method="M", session_id=sid)
            await clin.wait(lambda: clin.saw("training_done"))
            await clin.command(type="start_block", index=0, session_id=sid)
            await clin.wait(lambda: vp.session.get("phase") == "instructions", 60)
            await vp.ws.send(
                json.dumps({"type": "command", "id": "r", "command": {"type": "ready"}})
            )
            await vp.ws.send(json.dumps({"type": "task_shown", "id": "t", "trial": 0}))
            await clin.wait(lambda: clin.saw("trial_start"), 60)

            # The socket drops mid-trial: the page's messages stop.
            for t in vp_tasks:
                t.cancel()
            await vp.ws.close()
            await clin.wait(lambda: clin.saw("paused") and clin.saw("trial_aborted"), 60)
            await clin.wait(lambda: clin.phase == "paused", 5)  # the session message
            assert not clin.saw("trial_start", 2)  # nothing starts while the source is lost

            # The page reconnects and sends again: the block resumes by itself.
            vp, vp_tasks = await participant(port, base, tok)
            await clin.wait(lambda: clin.saw("resumed"), 60)
            await clin.wait(lambda: clin.saw("trial_end", 2), 40)
            await clin.wait(
                lambda: (vp.session.get("questionnaire") or {}).get("id") == "paper", 60
            )
            q = vp.session["questionnaire"]
            url = f"/p/{tok}/questionnaire/paper?block_index={q['block_index']}&occasion=0"
            form = (await http.get(url)).text
            hidden = dict(
                re.findall(r'<input type="hidden" name="([a-z_]+)" value="([^"]*)"', form)
            )
            data = {**hidden, **{f"item_{k}": v for k, v in ANSWERS.items()}}
            assert (await http.post(url, data=data)).status_code == 200
            await clin.wait(lambda: clin.phase == "done", 60)
            for t in tasks + vp_tasks:
                t.cancel()
            await vp.ws.close()
            await clin.ws.close()
            return sid, clin

    with serve(app) as port:
        sid, clin = asyncio.run(main(port))
    (paused,) = _of(clin, "paused")
    assert paused["reason"] == "source_lost"
    (aborted,) = _of(clin, "trial_aborted")
    assert (aborted["trial_index"], aborted["reason"]) == (0, "source_lost")
    (resumed,) = _of(clin, "resumed")
    assert resumed["by"] == "source"
    assert [e["trial_index"] for e in _of(clin, "trial_start")] == [0, 0, 1]
    assert any(e["kind"] == "source_lost" for e in clin.events)
    store = svc.data_root.open_session(sid)
    trials = store.trials()
    assert (trials[0].trial_index, trials[0].outcome) == (0, "aborted")
    assert [t.trial_index for t in trials[1:]] == [0, 1]
    assert all(t.outcome in ("success", "timeout") for t in trials[1:])
