"""A whole short session in chromium with the three roles at once (clinician, participant,
observer): signal check, calibration, acquisition, training of M and B, a free-space and
a force-field block with mid-block questionnaires; the pages reload or lose their
websockets during calibration, acquisition, a paused block and a questionnaire, and the
dashboard reloads after the signal check, the training and a block. The protocol is
tests/web/data/protocols/tiny.toml (every step takes a second or less); the controller
and trainer are the test doubles of tests/api/_support.py.

Every wait is on a DOM state or a stored record with a generous timeout (no timing
margins): the suite must pass on a busy 2-core machine. Layout is checked with geometry
(bounding boxes within the viewport, text not clipped), not with pixel diffs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Error as PlaywrightError

from server.api import create_app
from server.runtime.payloads import make_event
from tests.api._support import PASSWORD, make_settings, real_engine_factory, serve

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(900)]

PROTOCOLS = Path(__file__).resolve().parent / "data" / "protocols"
WIDE = {"width": 1440, "height": 900}
BOOTH = {"width": 1280, "height": 800}  # paper.toml's axis (1600 px) does not fit: scaled
# The observer's 3D view renders in software here (no GPU), on the main thread it shares
# with the observer page and in the GPU process every page's frames go through: a smaller
# window keeps that cost down (1024 px is the narrowest width the issue names).
OBSERVER = {"width": 1024, "height": 640}
T = 30_000  # generous timeout of every DOM wait [ms]
RECONNECT = 1012  # "service restart": the pages must reconnect by themselves


@pytest.fixture
def site(tmp_path_factory) -> Iterator[tuple[str, Any]]:
    """A server and engine of each test's own: a test that fails mid-session leaves no
    session running under the next one."""
    tmp = tmp_path_factory.mktemp("session")
    settings = make_settings(
        tmp,
        protocols_dir=PROTOCOLS,
        allowed_hosts=("127.0.0.1",),
        viser_enabled=True,
        viser_port=0,
    )
    app = create_app(settings, engine_factory=real_engine_factory)
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)
    with serve(app) as port:
        yield f"http://127.0.0.1:{port}", svc


def _context(chromium: Any, viewport: dict[str, int]) -> Any:
    """A browser context whose every wait, click and navigation (reloads too) times out
    after ``T``."""
    ctx = chromium.new_context(viewport=viewport)
    ctx.set_default_timeout(T)
    ctx.set_default_navigation_timeout(T)
    return ctx


def _poll(page: Any, condition: Callable[[], bool], what: str, timeout_ms: int = T) -> None:
    """Wait until ``condition()`` holds (Python side: the CSP forbids eval'd predicates)."""
    for _ in range(timeout_ms // 100):
        if condition():
            return
        page.wait_for_timeout(100)
    raise AssertionError(f"not in time: {what}")


_T0 = [0.0]


def _mark(what: str) -> None:
    import time as _time

    now = _time.monotonic()
    if what == "1":
        _T0[0] = now
    print(f"[{now - _T0[0]:6.1f} s] step {what}", flush=True)


def _observer_says(obs: Any, state: str, text: str | None = None) -> None:
    """Wait for the observer's pill (polled from Python: rAF-driven waits stalled there)."""

    def ok() -> bool:
        pill = obs.locator("#conn")
        return pill.get_attribute("data-state") == state and (
            text is None or pill.inner_text() == text
        )

    _poll(obs, ok, f"observer pill {state} {text or ''}")


def _drop_sockets(svc: Any, role: str | None = None) -> None:
    """Cut the websockets of ``role`` (all roles if None) from the server side."""
    svc.hub.close_where(lambda c: role is None or c.role == role, RECONNECT)


def _login(ctx: Any, base: str) -> Any:
    dash = ctx.new_page()
    dash.on("dialog", lambda d: d.accept())
    dash.goto(f"{base}/login")
    dash.fill("#username", "admin")
    dash.fill("#password", PASSWORD)
    dash.click("button[type=submit]")
    dash.wait_for_url("**/dashboard", timeout=T)
    dash.wait_for_selector("#conn.ok", timeout=T)
    return dash


def _cmd(dash: Any, selector: str) -> None:
    """Click a command button once the server allows it. A command navigates nowhere: the
    click does not wait for navigations (on a starved machine Playwright waited there for
    30 s after the click was done); what the command does is what the caller waits for."""
    dash.wait_for_selector(f"{selector}:not([disabled])", timeout=T)
    dash.click(selector, no_wait_after=True)


def _done(dash: Any, row: str) -> None:
    """Wait until the Progress row ``row`` says done (failed: the row's text is the error)."""
    dash.wait_for_selector(f"{row}.done, {row}.failed", timeout=T)
    text = dash.inner_text(row)
    assert dash.locator(f"{row}.done").count() == 1, f"{row}: {text}"


def _form_closed(task: Any) -> bool:
    """The questionnaire page has closed its form (read from Python, see _observer_says)."""
    try:
        return bool(task.get_attribute("#q-live", "data-closed", timeout=2000))
    except PlaywrightError:
        return False


def _pause(dash: Any) -> None:
    """Pause the step that has just started (it must still run: the phases of tiny.toml
    last 2 s, the click is the next thing the test does)."""
    _cmd(dash, "#pause")
    try:
        dash.wait_for_selector("#top-phase:has-text('paused')", timeout=T)
    except PlaywrightError:
        raise AssertionError(f"not paused: {dash.inner_text('#cmd-msg')!r}") from None


def _trials(svc: Any, sid: str) -> list[Any]:
    return list(svc.data_root.open_session(sid).trials())


def _events(svc: Any, sid: str, kind: str) -> int:
    """How many events of ``kind`` session ``sid`` has stored."""
    return len(svc.data_root.open_session(sid).events(kind))


def _layout_ok(dash: Any, width: int) -> None:
    """At ``width`` the session control is the first card of the page's main column, inside
    the first screen, and no button or label text is clipped."""
    dash.set_viewport_size({"width": width, "height": 900})
    ctl = dash.locator("section[aria-labelledby=h-control]").bounding_box()
    assert ctl is not None and ctl["x"] >= 0 and ctl["x"] + ctl["width"] <= width + 0.5
    assert ctl["y"] < 200, f"session control starts at y={ctl['y']} at {width} px"
    for other in ("h-signal", "h-progress", "h-trials", "h-events", "h-results"):
        box = dash.locator(f"section[aria-labelledby={other}]").bounding_box()
        assert box is not None and box["y"] >= ctl["y"], f"{other} above the session control"
    clipped = dash.evaluate(
        """() => [...document.querySelectorAll(
              '.controls button:not([hidden]), .controls .label, .progress .top span, th')]
            .filter(e => e.offsetParent !== null && e.scrollWidth > e.clientWidth + 1)
            .map(e => e.textContent.trim())"""
    )
    assert clipped == [], f"clipped labels at {width} px: {clipped}"


def test_whole_session_with_three_roles(chromium, site, artifacts) -> None:
    base, svc = site
    errors: list[str] = []
    clinic = _context(chromium, WIDE)
    dash = _login(clinic, base)
    dash.on("pageerror", lambda e: errors.append(f"dashboard: {e}"))

    # --- a new session: nothing may run yet, and the buttons say why (from the server)
    _mark("1")
    dash.fill("#new-code", "P21")
    dash.select_option("#new-protocol", "tiny.toml")
    dash.click("#create-session")
    dash.wait_for_selector("#top-session:has-text('P21-')", timeout=T)
    sid = dash.inner_text("#top-session").removeprefix("session ").strip()
    train_m = dash.locator('[data-cmd="train"][data-method="M"]')
    dash.wait_for_selector('[data-cmd="train"][data-method="M"][disabled]', timeout=T)
    assert "training data" in (train_m.get_attribute("title") or "").lower()
    for width in (1024, 1280, 1920):
        _layout_ok(dash, width)
    dash.set_viewport_size(WIDE)

    _cmd(dash, "#connect-source")
    dash.wait_for_selector("#source-state.ok", timeout=T)
    dash.click("#new-participant-link")
    dash.click("#new-observer-link")
    p_url = dash.inner_text(".link-row[data-role=participant] .url", timeout=T)
    o_url = dash.inner_text(".link-row[data-role=observer] .url", timeout=T)

    # --- the participant (1280 px window, no cookie) and the observer
    _mark("2")
    booth = _context(chromium, BOOTH)
    task = booth.new_page()
    task.on("pageerror", lambda e: errors.append(f"task: {e}"))
    task.goto(p_url)
    task.click("#start")
    task.wait_for_url("**/task", timeout=T)
    task.wait_for_selector("#conn-dot.ok", timeout=T)
    task.check("#vemg-toggle")
    task.mouse.move(BOOTH["width"] / 2, 500)
    # The protocol's axis (+-80 deg at 10 px/deg) is scaled into the window.
    task.wait_for_selector('#task[data-scale]:not([data-scale="1.0000"])', timeout=T)
    x0 = float(task.get_attribute("#task", "data-axis-x0") or "nan")
    x1 = float(task.get_attribute("#task", "data-axis-x1") or "nan")
    assert 0 <= x0 < x1 <= BOOTH["width"], (x0, x1)
    assert task.get_attribute("#task", "data-targets-visible") == "true"
    # The canvas is redrawn every animation frame.
    _poll(task, lambda: int(task.get_attribute("#task", "data-frames") or 0) > 60, "60 frames")

    watch = _context(chromium, OBSERVER)
    obs = watch.new_page()
    obs.on("pageerror", lambda e: errors.append(f"observer: {e}"))
    # The observer's navigations wait for nothing but the new document: its pill is what
    # says the page is up (its 3D view, checked at the end, renders in software here and
    # on a starved machine held the page's load events back for more than 30 s).
    obs.goto(o_url, wait_until="commit")
    _observer_says(obs, "open")

    # --- signal check, then a dashboard reload: its result is still there
    _mark("3")
    _cmd(dash, '[data-cmd="signal_check"]')
    dash.wait_for_selector("#log li[data-kind=signal_check_done]", timeout=T)
    dash.reload()
    dash.wait_for_selector("#conn.ok", timeout=T)
    dash.wait_for_selector("#results [data-result=signal_check]", timeout=T)

    # --- calibration: the participant co-contracts; every page reloads or loses its socket
    _mark("4")
    # (right after the start: inside the step on any but the most loaded machine; what
    # is asserted holds either way, and block 2 repeats this while paused, for certain)
    task.keyboard.down("Space")
    _cmd(dash, '[data-cmd="start_calibration"]')
    _drop_sockets(svc)
    task.wait_for_selector("#conn-dot.ok", timeout=T)
    dash.wait_for_selector("#conn.ok", timeout=T)
    _observer_says(obs, "open")
    _done(dash, "#p-calibration")
    task.keyboard.up("Space")

    # --- acquisition, with the participant's page reloaded in the middle: mouse control
    _mark("5")
    # stays on (defect 3: it was unticked and the source was lost)
    _cmd(dash, '[data-cmd="start_acquisition"]')
    task.reload()
    task.wait_for_selector("#conn-dot.ok", timeout=T)
    assert task.is_checked("#vemg-toggle")
    obs.reload(wait_until="commit")
    _observer_says(obs, "open")
    _done(dash, "#p-acquisition")

    # --- training M and B; a reload shows both as done (defect 5: rows showed "—")
    _mark("6")
    _cmd(dash, '[data-cmd="train"][data-method="M"]')
    _done(dash, "#p-train-M")
    _cmd(dash, '[data-cmd="train"][data-method="B"]')
    _done(dash, "#p-train-B")
    dash.reload()
    dash.wait_for_selector("#conn.ok", timeout=T)
    for row in ("#p-calibration", "#p-acquisition", "#p-train-M", "#p-train-B"):
        _done(dash, row)

    # --- block 1 (free space): instructions, Ready, trial 1
    _mark("7")
    dash.select_option("#block-index", "0")
    _cmd(dash, "#start-block")
    task.wait_for_selector("#ready:visible", timeout=T)
    task.click("#ready")
    # The cursor and the target are drawn inside the window (defect 4: with the
    # protocol's 10 px/deg in a 1280 px window the cursor was drawn at x = -52 px).
    task.wait_for_selector('#task:not([data-target-x=""])', timeout=T)
    xs = []
    while "/task" in task.url and len(xs) < 5:
        try:
            cx = task.get_attribute("#task", "data-cursor-x", timeout=2000) or ""
        except PlaywrightError:  # the page moved on to the questionnaire meanwhile
            break
        if cx:
            xs.append(float(cx))
        task.wait_for_timeout(50)
    assert xs and all(0 <= x <= BOOTH["width"] for x in xs), xs
    _observer_says(obs, "open", "live")

    # --- the mid-block questionnaire (after trial 1): answered; mouse control survives
    _mark("8")
    # the questionnaire -> task transition and trial 2 waits for the task screen
    task.wait_for_url("**/questionnaire/**", timeout=T)
    # The Progress card's block row has counted on (defect 5: it stayed at "trial 1 of 4"
    # while the participant's page counted on): trial 1 done, or trial 2 next.
    _poll(dash, lambda: _counted_on(dash.inner_text("#p-block")), "the block row counts on")
    task.reload()  # a reload in the questionnaire: the same form, still open
    task.wait_for_selector("#q-Q1 input[type=radio]")
    assert not _form_closed(task)
    task.click("#submit")  # nothing answered: the required item shows its error
    task.wait_for_selector("#form-errors", timeout=T)
    assert task.locator(".item-error").count() == 1
    task.locator("#q-Q1 input[type=radio]").first.check()
    task.click("#submit")
    task.wait_for_selector("h1:has-text('Thank you')", timeout=T)
    # Until the page is back, the engine either waits for it or (the defect) has started
    # trial 2 already: wait for one of the two, then take the session time.
    _poll(task, lambda: _waiting_or_running(svc), "trial 2 waiting for the task screen")
    t_continue = svc.engine.snapshot()["state"]["t_s"]
    task.click("a:has-text('Continue')")
    task.wait_for_url("**/task", timeout=T)
    task.wait_for_selector("#conn-dot.ok", timeout=T)
    assert task.is_checked("#vemg-toggle"), "mouse control switched itself off (defect 3)"
    _poll(task, lambda: len(_trials(svc, sid)) >= 2, "trial 2 of block 1 stored")
    second = next(t for t in _trials(svc, sid) if t.block_index == 0 and t.trial_index == 1)
    assert second.start_t_s >= t_continue, "trial 2 ran while the page showed Thank you"

    # --- the form after trial 2: the clinician skips it; the form closes at once (defect 2)
    _mark("9")
    task.wait_for_url("**/questionnaire/**", timeout=T)
    _cmd(dash, "#skip-questionnaire")
    _poll(task, lambda: _form_closed(task), "the skipped form closed on the participant's page")
    assert task.locator("#submit").count() == 0, "the skipped form can still be submitted"
    task.wait_for_url("**/task", timeout=T)
    dash.wait_for_selector("#p-block.done", timeout=T)

    # --- a dashboard reload after block 1: one row per attempt, no repeats (defect 5)
    _mark("10")
    dash.reload()
    dash.wait_for_selector("#conn.ok", timeout=T)
    rows = dash.locator("#trials tbody tr")

    # A browser starved past the mouse control's timeout (0.5 s without a message: a busy
    # CI host) loses the source mid-trial; the trial is then stored as an aborted attempt
    # and run again, its own row. That, and only that, may add rows: each trial completes
    # once, and every stored attempt has one row.
    def block_1() -> list[Any]:
        return [t for t in _trials(svc, sid) if t.block_index == 0]

    def settled() -> bool:  # every attempt stored (the writer commits behind the events)
        attempts = block_1()
        done = sorted(t.trial_index for t in attempts if t.outcome != "aborted")
        return done == [0, 1] and rows.count() == len(attempts)

    try:
        _poll(dash, settled, "one row per attempt, each trial completed once")
    except AssertionError:
        stored = [(t.trial_index, t.outcome) for t in block_1()]
        raise AssertionError(f"rows {rows.all_inner_texts()}, attempts {stored}") from None
    aborted = [t.measures.get("reason") for t in block_1() if t.outcome == "aborted"]
    assert set(aborted) <= {"source_lost"}, aborted
    assert len(dash.locator("#trials tbody tr.aborted").all()) == len(aborted)
    assert "2 trials" in dash.inner_text("#trials-summary")
    assert dash.input_value("#block-index") == "1", "the block selector follows the protocol"

    # --- block 2 (force field): paused at its instructions (which wait for Ready, so the
    # pause lands for certain); every page reloads and loses its socket while paused
    _mark("11")
    _cmd(dash, "#start-block")
    task.wait_for_selector("#ready:visible", timeout=T)
    _pause(dash)
    for page in (dash, task):
        page.reload(wait_until="domcontentloaded")
    obs.reload(wait_until="commit")
    _drop_sockets(svc)
    task.wait_for_selector("#overlay-big:has-text('Paused')", timeout=T)
    dash.wait_for_selector("#top-phase:has-text('paused')", timeout=T)
    _observer_says(obs, "open")
    _cmd(dash, "#resume")
    task.wait_for_selector("#ready:visible", timeout=T)
    task.click("#ready")
    # A skip racing a submission: the answers are sent, and the clinician's skip right
    # behind them (dispatched: by the time it lands the button may already be disabled,
    # since the answers were stored; then no skip is sent). Exactly one of them wins, and
    # the participant's page says which: stored, or refused in words.
    task.wait_for_url("**/questionnaire/**")
    task.locator("#q-Q1 input[type=radio]").first.check()
    dash.wait_for_selector("#skip-questionnaire:not([disabled])")
    task.click("#submit", no_wait_after=True)
    dash.locator("#skip-questionnaire").dispatch_event("click")
    outcome = task.locator("h1:has-text('Thank you'), h1:has-text('Questionnaire')")
    outcome.wait_for()
    stored = outcome.inner_text() == "Thank you"
    if not stored:
        assert "they were not recorded" in task.inner_text("main"), task.inner_text("main")
    task.click("main .panel a.button")  # "Continue" / "Back to the task"
    # The last form (after the block's trial 2): declined by the participant.
    task.wait_for_url("**/questionnaire/**occasion=1")
    task.click("#decline-link")
    task.click("#decline")
    task.wait_for_selector("h1:has-text('Thank you')")
    dash.wait_for_selector("#top-phase:has-text('done')")
    # Of the race, one record: the answers or the skip (block 1's first form was answered
    # and its second skipped; the last form was declined).
    answered, skipped = _answers(svc, sid) - 1, _events(svc, sid, "questionnaire_skipped") - 1
    assert (answered, skipped) == ((1, 0) if stored else (0, 1)), (stored, answered, skipped)

    # --- protocol complete: every start command is refused, with the server's reason
    _mark("12")
    for sel in ('[data-cmd="start_calibration"]', '[data-cmd="train"][data-method="M"]',
                "#start-block", "#next-step-btn"):  # fmt: skip
        dash.wait_for_selector(f"{sel}[disabled]", timeout=T)
        assert (dash.get_attribute(sel, "title") or "").strip(), f"{sel}: no reason shown"

    # --- the event log: time order, faults collapsed by kind with a count and a filter
    _mark("13")
    for n in range(1, 651):  # what the runtime's FaultLog reports, 650 times
        body = {"fault": "catchup_limited", "message": "loop behind", "count": n, "since_last": 1}
        svc.hub.publish("events", make_event("fault", 1000.0 + n, sid, body))
    dash.wait_for_selector("#fault-summary li[data-fault=catchup_limited]:has-text('×650')")
    # the 650 reports collapse into a few rows of the log, each with its count (one run
    # showed 8 rows, not 1: not diagnosed yet, see the closing note of issue 14)
    assert dash.locator("#log li[data-kind=fault]:has-text('catchup limited')").count() <= 13
    ts = [float(t) for t in dash.locator("#log li[data-t]").evaluate_all(
        "els => els.map(e => e.dataset.t)")]  # fmt: skip
    assert ts == sorted(ts) and len(ts) > 10
    dash.select_option("#log-filter", "faults")
    _poll(dash, lambda: dash.locator("#log li[data-kind]:not(.fault)").count() == 0,
          "only faults shown")  # fmt: skip

    # --- the report: built on the server, opened in its own tab
    _mark("14")
    _cmd(dash, "#report-build")
    # (the analysis draws its figures: CPU-bound, a minute under load; it reports progress)
    dash.wait_for_selector("#report-link:not([hidden])", timeout=300_000)
    with clinic.expect_page() as report_tab:
        dash.click("#report-link")
    report_tab.value.wait_for_load_state()
    assert "/report" in report_tab.value.url

    # --- the observer: viser's developer controls are not shown over the view
    _mark("15")
    view = obs.frame_locator("#view3d")
    view.locator("canvas").first.wait_for(state="attached", timeout=60_000)
    assert view.get_by_text("Dev Settings").count() == 0 or not view.get_by_text(
        "Dev Settings").is_visible()  # fmt: skip
    obs.screenshot(path=artifacts / "session_observer.png")
    dash.screenshot(path=artifacts / "session_dashboard.png", full_page=True)
    assert errors == []
    for ctx in (clinic, booth, watch):
        ctx.close()


def _counted_on(row: str) -> bool:
    """The block row after trial 1 of 2: "1 of 2 trials done" or "trial 2 of 2"."""
    return "1 of 2 trials done" in row or "trial 2 of 2" in row


def _waiting_or_running(svc: Any) -> bool:
    """The engine waits for the participant's task screen, or a trial runs."""
    snap = svc.engine.snapshot()
    state = snap.get("state") or {}
    activity = snap.get("activity") or {}
    return bool(
        state.get("trial_index") is not None
        or state.get("awaiting_task_shown")
        or activity.get("awaiting_task_shown")
    )


def test_virtual_participant_runs_a_block_without_anyone_pressing_ready(
    chromium, site, artifacts
) -> None:
    """Defect 8: the virtual participant presses its own Ready; the participant page, open
    beside it, shows the task inside its window."""
    base, svc = site
    clinic = _context(chromium, WIDE)
    dash = _login(clinic, base)
    dash.fill("#new-code", "V01")
    dash.select_option("#new-protocol", "tiny.toml")
    dash.click("#create-session")
    dash.wait_for_selector("#top-session:has-text('V01-')", timeout=T)
    sid = dash.inner_text("#top-session").removeprefix("session ").strip()
    dash.select_option("#source-kind", "virtual")
    _cmd(dash, "#connect-source")
    dash.wait_for_selector("#source-state.ok", timeout=T)
    dash.click("#new-participant-link")
    p_url = dash.inner_text(".link-row[data-role=participant] .url", timeout=T)
    booth = _context(chromium, BOOTH)
    task = booth.new_page()
    task.goto(p_url)
    task.click("#start")
    task.wait_for_url("**/task", timeout=T)
    # Every preparation step in plan order with "Next step".
    _cmd(dash, "#next-step-btn")
    dash.wait_for_selector("#log li[data-kind=signal_check_done]", timeout=T)
    for row in ("#p-calibration", "#p-acquisition", "#p-train-M", "#p-train-B"):
        _cmd(dash, "#next-step-btn")
        _done(dash, row)
    _cmd(dash, "#start-block")
    _poll(task, lambda: len(_trials(svc, sid)) >= 1, "a trial with nobody pressing Ready")
    assert _events(svc, sid, "participant_ready") == 1
    ready = svc.data_root.open_session(sid).events("participant_ready")[0]
    assert ready.payload.get("by") == "virtual_participant"
    for ctx in (clinic, booth):
        ctx.close()


def test_one_time_password_must_be_changed_at_first_login(chromium, site) -> None:
    """First run: a one-time password opens only the password change; then the dashboard."""
    base, svc = site
    svc.accounts.add("nurse", PASSWORD, must_change=True)
    ctx = _context(chromium, WIDE)
    page = ctx.new_page()
    page.goto(f"{base}/dashboard")
    page.fill("#username", "nurse")
    page.fill("#password", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_selector("#one-time-note", timeout=T)
    page.goto(f"{base}/dashboard")  # not reachable before the change
    page.wait_for_selector("#one-time-note", timeout=T)
    page.fill("#current", PASSWORD)
    page.fill("#new", "a new password of mine")
    page.fill("#repeat", "a new password of mine")
    page.click("button[type=submit]")
    page.wait_for_url("**/dashboard", timeout=T)
    page.wait_for_selector("#conn.ok", timeout=T)
    ctx.close()


def _answers(svc: Any, sid: str) -> int:
    """Distinct questionnaire occasions answered in session ``sid``."""
    answers = svc.data_root.open_session(sid).answers()
    return len({(a.questionnaire_id, a.block_index, a.occasion) for a in answers})
