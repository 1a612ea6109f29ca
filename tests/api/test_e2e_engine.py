"""A whole block through the server with the real Engine (issue 6 §5).

Real uvicorn on an ephemeral port, the real ``Engine`` (loop thread, session runner,
storage), the keyboard/mouse source driven over the participant's websocket by a
scripted virtual participant that closes the loop on the ``q_f`` it sees (like a
person watching the cursor). The controller and trainer are the test doubles of
``_support`` (the web stack is under test here, not method M). Checked: every step
starts from the clinician's websocket, the trials are stored with outcomes, the
questionnaire is served, stored and lets the protocol finish.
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

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

ANSWERS = {
    "Q1": "mostly_good",
    "Q2": "good_some_low",
    "Q3": "poor",
    "Q4": "none",
    "Q5": "watched the cursor",
    "Q6": "unsure",
}


GAIN_PER_DEG = 0.00015  # wrist change per frame per degree: slow enough for the ~0.5 s loop lag


class VirtualParticipant:
    """Sends virtual_emg at 50 Hz; steers the wrist command toward the shown target.

    Like a person, it reacts to a smoothed view of the cursor (EMG makes q_f jittery)
    with an integrating correction of the wrist command.
    """

    def __init__(self, ws) -> None:
        self.ws = ws
        self.wrist = 0.0
        self.cocontraction = 0.0
        self.seq = 0
        self.frame: dict = {}
        self.session: dict = {}
        self.events: list[dict] = []
        self.q_seen: float | None = None

    async def send_loop(self) -> None:
        while True:
            self.seq += 1
            await self.ws.send(
                json.dumps(
                    {
                        "type": "virtual_emg",
                        "wrist": self.wrist,
                        "cocontraction": self.cocontraction,
                        "seq": self.seq,
                    }
                )
            )
            await asyncio.sleep(0.02)

    async def read_loop(self) -> None:
        async for raw in self.ws:
            m = json.loads(raw)
            if m["type"] == "ping":
                await self.ws.send(json.dumps({"type": "pong", "id": m["id"]}))
            elif m["type"] == "state":
                self.frame = m["data"]
                q, target = self.frame.get("q_f_deg"), self.frame.get("target_deg")
                if q is None:
                    continue
                self.q_seen = q if self.q_seen is None else self.q_seen + 0.3 * (q - self.q_seen)
                if target is not None:
                    err = target - self.q_seen
                    self.wrist = max(-1.0, min(1.0, self.wrist + GAIN_PER_DEG * err))
            elif m["type"] == "session":
                self.session = m["data"]
            elif m["type"] == "events":
                self.events.append(m["data"])


class Clinician:
    def __init__(self, ws) -> None:
        self.ws = ws
        self.n = 0
        self.phase = None
        self.events: list[dict] = []
        self.results: dict[str, dict] = {}
        self.new = asyncio.Event()

    async def read_loop(self) -> None:
        async for raw in self.ws:
            m = json.loads(raw)
            if m["type"] == "ping":
                await self.ws.send(json.dumps({"type": "pong", "id": m["id"]}))
            elif m["type"] == "result":
                self.results[m["id"]] = m
            elif m["type"] == "session":
                self.phase = m["data"]["phase"]
            elif m["type"] == "snapshot":
                self.phase = m["data"].get("phase")
            elif m["type"] == "events":
                self.events.append(m["data"])
            self.new.set()

    async def wait(
        self, pred, timeout_s: float = 60.0
    ) -> None:  # a hang guard: the wait ends when pred holds
        async def loop() -> None:
            while not pred():
                self.new.clear()
                await self.new.wait()

        await asyncio.wait_for(loop(), timeout_s)

    async def command(self, **cmd) -> dict:
        self.n += 1
        cid = f"c{self.n}"
        await self.ws.send(json.dumps({"type": "command", "id": cid, "command": cmd}))
        await self.wait(lambda: cid in self.results)
        result = self.results[cid]
        assert result["ok"], result
        return result

    def saw(self, kind: str, n: int = 1) -> bool:
        return sum(e["kind"] == kind for e in self.events) >= n


def _csrf(html: str) -> str:
    m = re.search(r'name="csrf_token" value="([^"]+)"', html)
    assert m is not None
    return m.group(1)


async def open_keyboard_session(
    http: httpx.AsyncClient, port: int, base: str
) -> tuple[Clinician, list[asyncio.Task], str, str]:
    """Log in as admin, open the clinician's websocket, create a session of e2e.toml on
    the keyboard/mouse source and confirm its participant link. Returns the clinician,
    its reader task, the session id and the participant token."""
    page = await http.get("/login")
    await http.post(
        "/login",
        data={"username": "admin", "password": PASSWORD, "csrf_token": _csrf(page.text)},
    )
    csrf = (await http.get("/api/me")).json()["csrf_token"]
    cookie = f"il_session={http.cookies['il_session']}"
    cws = await websockets.connect(
        f"ws://127.0.0.1:{port}/ws/clinician", origin=base, additional_headers={"Cookie": cookie}
    )
    clin = Clinician(cws)
    tasks = [asyncio.create_task(clin.read_loop())]
    res = await clin.command(type="create_session", participant_code="P01", protocol="e2e.toml")
    sid = res["data"]["session_id"]
    await clin.command(type="select_source", kind="keyboard", session_id=sid)
    link = (
        await http.post(
            "/api/links",
            json={"role": "participant", "session_id": sid},
            headers={"X-CSRF-Token": csrf},
        )
    ).json()
    tok = link["token"]
    confirm = await http.get(f"/p/{tok}")
    await http.post(f"/p/{tok}/start", data={"csrf_token": _csrf(confirm.text)})
    return clin, tasks, sid, tok


def test_block_run_by_a_virtual_participant_through_the_server(tmp_path) -> None:
    app = create_app(
        make_settings(tmp_path, allowed_hosts=("127.0.0.1",)), engine_factory=real_engine_factory
    )
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)

    async def main(port: int) -> tuple[str, list[dict]]:
        base = f"http://127.0.0.1:{port}"
        async with httpx.AsyncClient(base_url=base) as http:
            clin, tasks, sid, tok = await open_keyboard_session(http, port, base)
            pws = await websockets.connect(
                f"ws://127.0.0.1:{port}/ws/participant/{tok}", origin=base
            )
            vp = VirtualParticipant(pws)
            tasks += [asyncio.create_task(vp.read_loop()), asyncio.create_task(vp.send_loop())]

            await clin.command(type="signal_check", session_id=sid)
            await clin.wait(lambda: clin.saw("signal_check_done"))
            vp.cocontraction = 1.0  # maximal co-contraction for the calibration maxima
            await clin.command(type="start_calibration", session_id=sid)
            await clin.wait(lambda: clin.saw("calibration_done"))
            vp.cocontraction = 0.0
            await clin.command(type="start_acquisition", session_id=sid)
            await clin.wait(lambda: clin.saw("acquisition_end"))
            await clin.command(type="train", method="M", session_id=sid)
            await clin.wait(lambda: clin.saw("training_done"))
            await clin.command(type="start_block", index=0, session_id=sid)
            await clin.wait(lambda: vp.session.get("phase") == "instructions", 60)
            await pws.send(json.dumps({"type": "command", "id": "r", "command": {"type": "ready"}}))
            # The page then shows the task and says so: only now may the first trial start.
            await pws.send(json.dumps({"type": "task_shown", "id": "t", "trial": 0}))
            await clin.wait(lambda: clin.saw("trial_end", 2), 40)
            await clin.wait(lambda: clin.phase == "questionnaire", 60)
            # The participant is told on its own websocket (the clinician's frames keep
            # waking ``wait`` up, so this predicate is re-checked at 60 Hz).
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
            done = await http.post(url, data=data)
            assert done.status_code == 200, done.text
            await clin.wait(lambda: clin.phase == "done", 60)
            trials = (await http.get(f"/api/sessions/{sid}/trials")).json()
            for t in tasks:
                t.cancel()
            await pws.close()
            await clin.ws.close()
            # What the participant saw never named the method or the block.
            assert all("method" not in e and "block_name" not in e for e in vp.events)
            return sid, trials

    with serve(app) as port:
        sid, trials = asyncio.run(main(port))
    assert [t["trial_index"] for t in trials] == [0, 1]
    assert all(t["outcome"] in ("success", "timeout") for t in trials)
    assert any(t["outcome"] == "success" for t in trials)  # the loop through the server works
    store = svc.data_root.open_session(sid)
    assert [(a.item_id, a.value) for a in store.answers()] == list(ANSWERS.items())
    assert [t.outcome for t in store.trials()] == [t["outcome"] for t in trials]
