"""The product as people use it, in chromium: dashboard, participant task, questionnaire,
observer 3D view. Screenshots go to tests/_artifacts/ (git-ignored)."""

from __future__ import annotations

import pytest
from playwright.sync_api import Error as PlaywrightError

from tests.api._support import PASSWORD

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(180)]

VIEW = {"width": 1440, "height": 1000}


def _attr(page, name: str) -> str:
    """A data attribute of the task canvas ("" once the page has left the task)."""
    if "/task" not in page.url:
        return ""
    try:
        return page.get_attribute("#task", name, timeout=1000) or ""
    except PlaywrightError:  # navigated to the questionnaire meanwhile
        return ""


def _poll(page, condition, timeout_ms: int = 10_000) -> None:
    """Wait until ``condition()`` (Python side; our CSP forbids Playwright's eval'd predicates)."""
    for _ in range(timeout_ms // 50):
        if condition():
            return
        page.wait_for_timeout(50)
    raise AssertionError("condition not met in time")


def test_session_from_login_to_questionnaire(chromium, server, artifacts) -> None:
    base, svc = server
    errors: list[str] = []
    clinic = chromium.new_context(viewport=VIEW)
    dash = clinic.new_page()
    dash.on("pageerror", lambda e: errors.append(f"dashboard: {e}"))

    # Log in.
    dash.goto(f"{base}/login")
    dash.screenshot(path=artifacts / "login.png")
    dash.fill("#username", "admin")
    dash.fill("#password", PASSWORD)
    dash.click("button[type=submit]")
    dash.wait_for_url("**/dashboard")
    dash.wait_for_selector("#conn.ok")

    # Create a session, connect the keyboard/mouse source, make the links.
    dash.fill("#new-code", "P07")
    dash.select_option("#new-protocol", "e2e.toml")
    dash.click("#create-session")
    dash.wait_for_selector("#top-session:has-text('P07-')")
    dash.wait_for_selector("#connect-source:not([disabled])")
    dash.click("#connect-source")
    dash.wait_for_selector("#source-state.ok")
    dash.click("#new-participant-link")
    dash.click("#new-observer-link")
    dash.wait_for_selector(".link-row[data-role=participant] .url")
    dash.wait_for_selector(".link-row[data-role=observer] .url")
    p_url = dash.inner_text(".link-row[data-role=participant] .url")
    o_url = dash.inner_text(".link-row[data-role=observer] .url")

    # The participant confirms on their own screen (another browser context: no cookie).
    booth = chromium.new_context(viewport=VIEW)
    task = booth.new_page()
    task.on("pageerror", lambda e: errors.append(f"task: {e}"))
    task.goto(p_url)
    task.screenshot(path=artifacts / "participant_confirm.png")
    task.click("#start")
    task.wait_for_url("**/task")
    _poll(task, lambda: int(_attr(task, "data-frames") or 0) > 30)
    task.check("#vemg-toggle")
    task.mouse.move(VIEW["width"] / 2, 500)

    # Preparation from the dashboard; the participant co-contracts for the calibration.
    dash.click('[data-cmd="signal_check"]')
    dash.wait_for_selector("#log li:has-text('signal check done')")
    task.keyboard.down("Space")
    dash.wait_for_selector('[data-cmd="start_calibration"]:not([disabled])')
    dash.click('[data-cmd="start_calibration"]')
    task.wait_for_selector("#overlay-big:has-text('Contract')", timeout=5000)
    task.screenshot(path=artifacts / "participant_calibration.png")
    dash.wait_for_selector("#log li:has-text('calibration done')")
    task.keyboard.up("Space")
    dash.wait_for_selector('[data-cmd="start_acquisition"]:not([disabled])')
    dash.click('[data-cmd="start_acquisition"]')
    task.wait_for_selector('#task:not([data-cue-x=""])')
    task.screenshot(path=artifacts / "participant_acquisition.png")
    dash.wait_for_selector("#log li:has-text('acquisition end')")
    dash.wait_for_selector('[data-cmd="train"][data-method="M"]:not([disabled])')
    dash.click('[data-cmd="train"][data-method="M"]')
    dash.wait_for_selector("#p-train-M.done")

    # Start the block; the participant reads the instructions and presses Ready.
    dash.wait_for_selector("#start-block:not([disabled])")
    dash.click("#start-block")
    task.wait_for_selector("#ready:visible")
    task.screenshot(path=artifacts / "participant_instructions.png")
    task.click("#ready")

    # The cursor (q_f) and the target are drawn and move: steer the mouse at the target.
    task.wait_for_selector('#task:not([data-target-x=""])')
    xs: list[float] = []
    wrist_x = VIEW["width"] / 2
    shot = False
    frames_seen = 0
    for _ in range(200):
        if "/task" not in task.url:
            break
        cx, tx = _attr(task, "data-cursor-x"), _attr(task, "data-target-x")
        frames_seen = max(frames_seen, int(_attr(task, "data-frames") or 0))
        if cx:
            xs.append(float(cx))
        if cx and tx:
            # A person watching the cursor: small integrating corrections (see the e2e test).
            wrist_x += 0.25 * (float(tx) - float(cx))
            wrist_x = min(max(wrist_x, 0.0), VIEW["width"] - 1.0)
            task.mouse.move(wrist_x, 500)
            if not shot and abs(float(tx) - float(cx)) < 30:
                task.screenshot(path=artifacts / "participant_block.png")
                shot = True
        if dash.locator("#trials tbody tr").count() >= 1 and len(xs) > 40:
            break
        task.wait_for_timeout(50)
    # The block is 2 trials with a 0.3 s dwell: on a fast host it can end (and the page
    # move on to the questionnaire) after ~1.5 s, so a few frames are all there may be.
    assert len(xs) >= 8 and max(xs) - min(xs) > 10, "the cursor moves on the participant page"
    assert frames_seen > 60, "the canvas is redrawn every animation frame"
    dash.wait_for_selector("#trials tbody tr", timeout=15000)
    dash.screenshot(path=artifacts / "dashboard_block.png", full_page=True)

    # The observer page: viser's 3D view loads inside the iframe (its canvas appears).
    watch = chromium.new_context(viewport=VIEW)
    obs = watch.new_page()
    obs.on("pageerror", lambda e: errors.append(f"observer: {e}"))
    obs.goto(o_url)
    obs.frame_locator("#view3d").locator("canvas").first.wait_for(timeout=30000)
    obs.wait_for_selector("#conn.ok")
    obs.wait_for_timeout(1500)
    obs.screenshot(path=artifacts / "observer.png")

    # After the block the participant's page opens the questionnaire by itself.
    task.wait_for_url("**/questionnaire/**", timeout=30000)
    task.click("#submit")  # nothing answered: every item shows its error
    task.wait_for_selector("#form-errors")
    assert task.locator(".item-error").count() == 6
    task.screenshot(path=artifacts / "questionnaire_errors.png", full_page=True)
    for item in ("Q1", "Q2", "Q3"):
        task.locator(f"#q-{item} input[type=radio]").first.check()
    for item in ("Q4", "Q5", "Q6"):
        task.fill(f"#in-{item}", "unsure")
    task.click("#submit")
    task.wait_for_selector("h1:has-text('Thank you')")
    task.screenshot(path=artifacts / "questionnaire_done.png")
    dash.wait_for_selector("#top-phase:has-text('done')", timeout=10000)
    dash.screenshot(path=artifacts / "dashboard_done.png", full_page=True)

    sid = dash.inner_text("#top-session").removeprefix("session ").strip()
    answers = svc.data_root.open_session(sid).answers()
    assert [a.value for a in answers][:3] == ["mostly_good"] * 3 and len(answers) == 6
    assert errors == []
    for ctx in (clinic, booth, watch):
        ctx.close()
