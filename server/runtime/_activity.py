"""Base of the session runner's activities (signal check, calibration, acquisition,
training, instructions, trials, questionnaire) and the per-tick context they get.

An activity runs on the loop thread, one ``on_tick`` per tick, and must return in
well under a millisecond. It talks to the world only through the context: ``emit``
(event: stored durably and published on "events"), ``progress`` (published on
"progress", kept for snapshots) and the session's writer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from server.runtime._frontend import FrontEndOutput
    from server.runtime._session import LiveSession


Screen = tuple[float | None, float | None, tuple[float, float] | None, str | None]
BLANK_SCREEN: Screen = (None, None, None, None)


class CommandRefusedError(RuntimeError):
    """A command that does not apply now; the message says why (shown to the clinician)."""


class QuestionnaireClosedError(ValueError):
    """Answers for a questionnaire that is no longer open (skipped or declined a moment
    before they arrived): nothing was stored; the message says so, for the participant."""


class TickContext(NamedTuple):
    """One tick as an activity sees it (session time, seconds).

    ``t_s`` session time of the tick's deadline; ``step_t_s`` (n,) times of the fixed
    1 ms simulation steps this tick covers, the last equal to ``t_s``; ``rows_norm``
    (k, c) new normalised feature rows (None before calibration); ``rows_raw`` (k, c)
    new raw RMS rows; ``fe`` the front end's output (None without a source).

    A named tuple (immutable, read by name): the ticker makes one per tick, and a
    frozen dataclass cost about twice as much to build.
    """

    t_s: float
    step_t_s: np.ndarray
    rows_raw: np.ndarray
    rows_norm: np.ndarray | None
    fe: FrontEndOutput | None
    session: LiveSession


class Activity:
    """One step of the protocol in progress. Subclasses override what they support."""

    phase: str = "ready"
    #: plan step index this activity executes (None for ad-hoc ones)
    step_index: int | None = None
    #: the normaliser of the features while this activity runs (None: the session's
    #: calibration one); a block uses its model's, the one it was trained with
    normalizer: Any = None

    def __init__(self) -> None:
        self.done = False
        self.paused = False
        self.outcome: str = ""

    def start(self, t_s: float, session: LiveSession) -> None:
        """Called once on the loop thread (under the engine lock) before the first tick."""

    def on_tick(self, ctx: TickContext) -> None:
        """Advance by one tick."""

    def pause(self, t_s: float, session: LiveSession, reason: str = "clinician") -> None:
        """Pause; ``reason``: "clinician" (the command), "source_lost" or
        "answers_not_stored" (the engine's own pauses)."""
        raise CommandRefusedError(f"cannot pause during {self.phase}")

    def resume(self, t_s: float, session: LiveSession) -> None:
        raise CommandRefusedError(f"cannot resume during {self.phase}")

    def redo(self, t_s: float, session: LiveSession) -> None:
        raise CommandRefusedError(f"nothing to redo during {self.phase}")

    def ready(self, t_s: float, session: LiveSession) -> None:
        raise CommandRefusedError(f"not waiting for the participant during {self.phase}")

    def abort(self, t_s: float, session: LiveSession) -> None:
        """Stop now; the runner returns to "ready". Default: just end."""
        self.done = True
        self.outcome = "aborted"

    def frame(self, t_s: float) -> dict[str, Any]:
        """Fields this activity adds to the live "state" frame."""
        return {}

    def screen(self) -> Screen:
        """What the participant's screen shows now: (cursor_rad, target_rad, cue (fe, urd)
        rad, instruction); None where nothing is shown (fed to a virtual participant)."""
        return BLANK_SCREEN

    def describe(self) -> dict[str, Any]:
        """For snapshots: what is going on."""
        return {"phase": self.phase, "step_index": self.step_index, "paused": self.paused}
