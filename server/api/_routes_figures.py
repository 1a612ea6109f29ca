"""Server-rendered figures for the clinician: the tracking of a trained model.

    GET /api/sessions/<id>/training/<M|B>.png

The session's last model of that method is run on the session's training data
(``server.training.predict_m`` / ``predict_b``, the split the model was trained
with) and drawn against the measured angle, trial by trial, validation trials
shaded (``server.viz.figures_training.plot_tracking``). The PNG is cached in the
session folder next to the model it shows (``training-<method>-<model id>.png``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException
from fastapi import Path as PathParam
from fastapi.responses import FileResponse

from server.api._deps import Clinician, SessionId, Svc
from server.storage import SessionIdError, SessionNotFoundError

router = APIRouter(tags=["clinician"])

Method = Annotated[str, PathParam(pattern="^[MB]$")]


def tracking_figure(folder: Path, model: Any, method: str) -> Path:
    """Render (or reuse) the tracking figure of ``model`` (a stored Model) on the
    session's training data; returns the PNG's path."""
    from server.training import load_b, load_dataset, load_m, predict_b, predict_m
    from server.viz.figures_training import plot_tracking

    out = folder / f"training-{method}-{model.id}.png"
    if out.is_file():
        return out
    doc = model.parameters
    split = (doc.get("dataset") or {}).get("split") or {}
    ds = load_dataset(
        folder,
        train_fraction=float(split.get("train_fraction", 0.6)),
        split_seed=int(split.get("seed", 0)),
    )
    if method == "M":
        m, norm = load_m(doc, f"model {model.id}")
        preds = predict_m(m, ds, norm)
    else:
        b, norm = load_b(doc, f"model {model.id}")
        preds = predict_b(b, ds, norm)
    tmp = out.with_suffix(".tmp.png")
    plot_tracking({f"method {method}": preds}, tmp, title=f"tracking of the {method} model")
    tmp.replace(out)
    return out


@router.get("/api/sessions/{session_id}/training/{method}.png", response_class=FileResponse)
def training_figure(svc: Svc, _: Clinician, session_id: SessionId, method: Method) -> FileResponse:
    """The tracking figure of the session's last ``method`` model (PNG)."""
    try:
        store = svc.data_root.open_session(session_id)
    except SessionNotFoundError:
        raise HTTPException(404, f"no session {session_id}") from None
    except SessionIdError as exc:
        raise HTTPException(400, str(exc)) from None
    models = [m for m in store.models() if m.kind == method]
    if not models:
        raise HTTPException(404, f"the session has no {method} model yet")
    try:
        path = tracking_figure(store.folder, models[-1], method)
    except (ValueError, OSError) as exc:  # no training data, a model the data cannot feed
        msg = str(exc).replace(str(store.folder), "the session")
        raise HTTPException(409, f"no tracking figure: {msg}") from None
    return FileResponse(path, media_type="image/png")
