"""The participant's pages, reached only through their link ``/p/<token>``.

    GET  /p/<token>                      confirmation page (nothing starts before it)
    POST /p/<token>/start                confirm (form with CSRF token)
    GET  /p/<token>/task                 full-screen task page (after confirming)
    GET  /p/<token>/questionnaire/<id>   the form due now (server-rendered)
    POST /p/<token>/questionnaire/<id>   submit it
    GET  /p/<token>/questionnaire/<id>/decline   "skip these questions?" (confirm)
    POST /p/<token>/questionnaire/<id>/decline   decline it: the session goes on

A link reaches only its own session. Forms carry a CSRF token derived from the
link (HMAC with the server's key). The pages never name the method (M/B) or the
block: only the protocol's screen geometry and instructions.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from server.api._deps import CSRF_FIELD, ParticipantLink, Svc
from server.api._links import Link
from server.api._questionnaires import Due as DueForm
from server.api._questionnaires import (
    QuestionnaireUnavailableError,
    already_answered,
    decline,
    due,
    intro_for,
    questionnaire_of,
    submit,
    utc_now,
)
from server.api._security import check_signature, sign
from server.protocol import Questionnaire, Screen

router = APIRouter(prefix="/p/{token}", tags=["participant"])

ITEM_PREFIX = "item_"
QidPath = Annotated[str, Path(min_length=1, max_length=64)]


def _csrf(svc: Svc, link: Link) -> str:
    return sign(svc.secret, "link", link.token)


def _page(
    svc: Svc, request: Request, name: str, ctx: dict[str, Any], status: int = 200
) -> Response:
    return svc.templates.TemplateResponse(request, name, ctx, status_code=status)


def _bad_csrf(svc: Svc, request: Request, link: Link) -> Response:
    return _page(
        svc,
        request,
        "message.html",
        {
            "title": "Please try again",
            "text": "The form expired. Go back and try again.",
            "back": f"/p/{link.token}/task",
        },
        status=403,
    )


@router.get("", response_class=HTMLResponse)
def confirm_page(request: Request, svc: Svc, link: ParticipantLink) -> Response:
    """Ask the participant to confirm before the task page opens."""
    if link.confirmed_utc is not None:
        return RedirectResponse(f"/p/{link.token}/task", status_code=303)
    return _page(
        svc,
        request,
        "participant_confirm.html",
        {"token": link.token, "csrf": _csrf(svc, link), "csrf_field": CSRF_FIELD},
    )


@router.post("/start", response_class=HTMLResponse)
async def confirm(request: Request, svc: Svc, link: ParticipantLink) -> Response:
    form = await request.form()
    if not check_signature(svc.secret, "link", link.token, form.get(CSRF_FIELD)):
        return _bad_csrf(svc, request, link)
    await run_in_threadpool(svc.links.confirm, link.token)
    return RedirectResponse(f"/p/{link.token}/task", status_code=303)


def _screen(svc: Svc, session_id: str) -> Screen:
    protocol = svc.data_root.open_session(session_id).protocol() or {}
    return Screen.model_validate(protocol.get("screen") or {})


@router.get("/task", response_class=HTMLResponse)
def task_page(request: Request, svc: Svc, link: ParticipantLink) -> Response:
    """The full-screen task page (canvas) with the protocol's screen geometry."""
    if link.confirmed_utc is None:
        return RedirectResponse(f"/p/{link.token}", status_code=303)
    assert link.session_id is not None
    return _page(
        svc,
        request,
        "participant_task.html",
        {"token": link.token, "screen": _screen(svc, link.session_id)},
    )


def _form_ctx(
    svc: Svc,
    link: Link,
    q: Questionnaire,
    d: DueForm,
    shown_at: str,
    values: dict[str, str] | None = None,
    errors: dict[str, str] | None = None,
) -> dict[str, Any]:
    return {
        "token": link.token,
        "q": q,
        "due": d,
        "csrf": _csrf(svc, link),
        "csrf_field": CSRF_FIELD,
        "shown_at": shown_at,
        "shown_sig": sign(
            svc.secret, "shown", f"{link.token}|{q.id}|{d.block_index}|{d.occasion}|{shown_at}"
        ),
        "values": values or {},
        "errors": errors or {},
        "prefix": ITEM_PREFIX,
        # the protocol's wording for a form in the middle of a block ("the trials you
        # have just done"), else its intro
        "intro": intro_for(svc, link.session_id or "", q),
    }


def _message(
    svc: Svc, request: Request, link: Link, title: str, text: str, label: str, status: int
) -> Response:
    ctx = {"title": title, "text": text, "back": f"/p/{link.token}/task", "back_label": label}
    return _page(svc, request, "message.html", ctx, status)


def _done(svc: Svc, request: Request, link: Link, text: str, status: int = 200) -> Response:
    return _message(svc, request, link, "Thank you", text, "Continue", status)


def _unavailable(svc: Svc, request: Request, link: Link, text: str, status: int) -> Response:
    return _message(svc, request, link, "Questionnaire", text, "Back to the task", status)


def _load(svc: Svc, link: Link, questionnaire_id: str) -> Questionnaire | None:
    assert link.session_id is not None
    try:
        return questionnaire_of(svc, link.session_id, questionnaire_id)
    except QuestionnaireUnavailableError:
        return None


BlockQ = Annotated[int, Query(ge=0, le=1000)]
OccasionQ = Annotated[int, Query(ge=0, le=10_000)]


def _open_form(
    svc: Svc, request: Request, link: Link, questionnaire_id: str, block_index: int, occasion: int
) -> tuple[Questionnaire, DueForm] | Response:
    """(questionnaire, due form) when that form is the one due now, else the page to show."""
    if link.confirmed_utc is None:
        return RedirectResponse(f"/p/{link.token}", status_code=303)
    q = _load(svc, link, questionnaire_id)
    if q is None:
        return _unavailable(svc, request, link, "There is no such questionnaire.", 404)
    d = DueForm(questionnaire_id, block_index, occasion)
    assert link.session_id is not None
    if already_answered(svc, link.session_id, d):
        return _done(svc, request, link, "Your answers were already recorded.", 409)
    if due(svc, link.session_id) != d:
        return _unavailable(svc, request, link, "This questionnaire is not open now.", 409)
    return q, d


@router.get("/questionnaire/{questionnaire_id}", response_class=HTMLResponse)
def questionnaire_form(
    request: Request,
    svc: Svc,
    link: ParticipantLink,
    questionnaire_id: QidPath,
    block_index: BlockQ = 0,
    occasion: OccasionQ = 0,
) -> Response:
    """The questionnaire form, if it is the one due now."""
    got = _open_form(svc, request, link, questionnaire_id, block_index, occasion)
    if isinstance(got, Response):
        return got
    q, d = got
    return _page(svc, request, "questionnaire.html", _form_ctx(svc, link, q, d, utc_now()))


@router.post("/questionnaire/{questionnaire_id}", response_class=HTMLResponse)
async def questionnaire_submit(
    request: Request,
    svc: Svc,
    link: ParticipantLink,
    questionnaire_id: QidPath,
    block_index: BlockQ = 0,
    occasion: OccasionQ = 0,
) -> Response:
    """Validate and store the answers; errors are shown next to their items."""
    form = await request.form(max_fields=200, max_files=0, max_part_size=64 * 1024)
    if not check_signature(svc.secret, "link", link.token, form.get(CSRF_FIELD)):
        return _bad_csrf(svc, request, link)
    q = _load(svc, link, questionnaire_id)
    if q is None or link.confirmed_utc is None:
        return _unavailable(svc, request, link, "There is no such questionnaire.", 404)
    d = DueForm(questionnaire_id, block_index, occasion)
    shown_at = str(form.get("shown_at") or "")
    sig_value = f"{link.token}|{q.id}|{d.block_index}|{d.occasion}|{shown_at}"
    if not check_signature(svc.secret, "shown", sig_value, form.get("shown_sig")):
        shown_at = utc_now()  # forged or missing: record the submission time instead
    values = {
        k[len(ITEM_PREFIX) :]: str(v)
        for k, v in form.multi_items()
        if k.startswith(ITEM_PREFIX) and isinstance(v, str)
    }
    assert link.session_id is not None
    result = await run_in_threadpool(
        submit, svc, link.session_id, q.id, d.block_index, d.occasion, values, shown_at
    )
    if result.status == "stored":
        return _done(svc, request, link, "Your answers have been recorded.")
    if result.status == "duplicate":
        return _done(svc, request, link, "Your answers were already recorded.", 409)
    if result.status == "not_due":
        return _unavailable(svc, request, link, result.message, 409)
    if result.status == "storage_failed":  # the form again, with the answers kept
        errors = {"_form": result.message}
        ctx = _form_ctx(svc, link, q, d, shown_at, values=values, errors=errors)
        return _page(svc, request, "questionnaire.html", ctx, status=503)
    ctx = _form_ctx(svc, link, q, d, shown_at, values=values, errors=result.errors)
    return _page(svc, request, "questionnaire.html", ctx, status=422)


@router.get("/questionnaire/{questionnaire_id}/decline", response_class=HTMLResponse)
def questionnaire_decline_page(
    request: Request,
    svc: Svc,
    link: ParticipantLink,
    questionnaire_id: QidPath,
    block_index: BlockQ = 0,
    occasion: OccasionQ = 0,
) -> Response:
    """Ask before declining: answering is voluntary, but a decline is final."""
    got = _open_form(svc, request, link, questionnaire_id, block_index, occasion)
    if isinstance(got, Response):
        return got
    q, d = got
    ctx = {"token": link.token, "q": q, "due": d, "csrf": _csrf(svc, link)}
    return _page(svc, request, "questionnaire_decline.html", {**ctx, "csrf_field": CSRF_FIELD})


@router.post("/questionnaire/{questionnaire_id}/decline", response_class=HTMLResponse)
async def questionnaire_decline(
    request: Request,
    svc: Svc,
    link: ParticipantLink,
    questionnaire_id: QidPath,
    block_index: BlockQ = 0,
    occasion: OccasionQ = 0,
) -> Response:
    """Decline the form due now: no answers are stored, the engine records the decline
    (``questionnaire_declined`` event) and the protocol goes on."""
    form = await request.form(max_fields=20, max_files=0, max_part_size=4 * 1024)
    if not check_signature(svc.secret, "link", link.token, form.get(CSRF_FIELD)):
        return _bad_csrf(svc, request, link)
    q = _load(svc, link, questionnaire_id)
    if q is None or link.confirmed_utc is None:
        return _unavailable(svc, request, link, "There is no such questionnaire.", 404)
    assert link.session_id is not None
    result = await run_in_threadpool(decline, svc, link.session_id, q.id, block_index, occasion)
    if result.status == "declined":
        return _done(svc, request, link, "No problem: these questions were skipped.")
    if result.status == "duplicate":
        return _done(svc, request, link, "Your answers were already recorded.", 409)
    return _unavailable(svc, request, link, result.message, 409)
