"""The session report, built on the server while the session stays open.

The clinician's ``report`` command starts ``ReportJob``: the session's writer is
flushed, then the analysis (``server.analysis.analyze``: measures per trial, the
statistics, ``report.html`` in the session folder) runs in a daemon thread. The loop
only drains the job's messages, publishes them as progress (kind ``"report"``) and,
when it ends, a ``report_done`` event with the route of the report
(``/sessions/<id>/report``, opened by the dashboard in a new tab) or
``report_failed`` with the reason. Nothing of the live session waits for it.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

_log = logging.getLogger(__name__)

# (session folder, say(message)) -> the report file written
Reporter = Callable[[Path, Callable[[str], None]], Path]


def analysis_reporter(folder: Path, say: Callable[[str], None]) -> Path:
    """The default reporter: the analysis of this one session; its ``report.html`` is
    written into the session folder (the study-level output goes to ``analysis/``)."""
    from server.analysis import analyze

    analyze([folder], folder / "analysis", session_reports=True, progress=say)
    return folder / "report.html"


class ReportJob:
    """One run of ``reporter`` in a daemon thread; messages and the end are polled."""

    def __init__(self, reporter: Reporter, folder: Path) -> None:
        self.messages: deque[str] = deque(maxlen=100)
        self.path: Path | None = None
        self.error: str | None = None
        self._done = threading.Event()
        self._reporter = reporter
        self._folder = folder
        self._thread = threading.Thread(target=self._run, name="impedance-report", daemon=True)

    def start(self, inline: bool = False) -> None:
        """``inline`` runs it in the calling thread (fake-clock tests)."""
        if inline:
            self._run()
        else:
            self._thread.start()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def _run(self) -> None:
        try:
            self.path = self._reporter(self._folder, self.messages.append)
        except Exception as exc:  # shown to the clinician in words; details in the log
            _log.exception("the report of %s failed", self._folder.name)
            self.error = str(exc).replace(str(self._folder), "the session") or type(exc).__name__
        finally:
            self._done.set()


def report_url(session_id: str) -> str:
    return f"/sessions/{session_id}/report"


def poll(job: ReportJob, session: Any, t_s: float) -> bool:
    """Publish the job's news; True when it has ended (its end is published too)."""
    msg = None
    while job.messages:
        msg = job.messages.popleft()
    done = job.done
    if done:
        while job.messages:
            msg = job.messages.popleft()
        if job.error is None:
            url = report_url(session.session_id)
            result = {"report_url": url}
            session.results["report"] = {"title": "Report", **result}
            session.set_progress("report", {"state": "done", "message": msg, "url": url})
            session.emit("report_done", t_s, {"result": result})
        else:
            session.set_progress("report", {"state": "failed", "error": job.error})
            session.emit("report_failed", t_s, {"error": job.error})
    elif msg is not None:
        session.set_progress("report", {"state": "running", "message": msg})
    return done
