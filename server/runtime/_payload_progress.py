"""The ``"progress"`` topic: acquisition and calibration progress (the participant sees
them) and the staff-only progress of everything else."""

from collections.abc import Mapping
from typing import Annotated, ClassVar

from server.runtime._payload_base import PARTICIPANT, STAFF, Detailed, Payload, Visibility


class AcquisitionProgress(Payload, kw_only=True):
    """ "repetition X of Y" of the training-data acquisition."""

    kind: Annotated[str, PARTICIPANT] = "acquisition"
    session_id: Annotated[str | None, PARTICIPANT] = None
    repetition: Annotated[int, PARTICIPANT] = 0
    of: Annotated[int, PARTICIPANT] = 0
    n_repetitions: Annotated[int, PARTICIPANT] = 0
    text: Annotated[str, PARTICIPANT] = ""
    axis: Annotated[str | None, PARTICIPANT] = None
    cocontraction: Annotated[str | None, PARTICIPANT] = None
    running: Annotated[bool, PARTICIPANT] = False
    can_redo: Annotated[bool, STAFF] = False
    t_s: Annotated[float | None, STAFF] = None


class CalibrationProgress(Payload, kw_only=True):
    """The calibration's current contraction or rest."""

    kind: Annotated[str, PARTICIPANT] = "calibration"
    session_id: Annotated[str | None, PARTICIPANT] = None
    contraction: Annotated[str, PARTICIPANT] = ""
    index: Annotated[int, PARTICIPANT] = 0
    number: Annotated[int, PARTICIPANT] = 0
    of: Annotated[int, PARTICIPANT] = 0
    count: Annotated[int, PARTICIPANT] = 0
    contracting: Annotated[bool, PARTICIPANT] = False
    phase_s: Annotated[float, PARTICIPANT] = 0.0
    remaining_s: Annotated[float, PARTICIPANT] = 0.0
    instruction: Annotated[str | None, STAFF] = None
    t_s: Annotated[float | None, STAFF] = None


class StaffProgress(Detailed, kw_only=True):
    """Progress the participant does not see (training, signal check, reports ...)."""

    audience: ClassVar[Visibility] = STAFF
    kind: Annotated[str, STAFF]
    session_id: Annotated[str | None, STAFF] = None


Progress = AcquisitionProgress | CalibrationProgress | StaffProgress


def make_progress(kind: str, session_id: str | None, info: Mapping[str, object]) -> Progress:
    """The typed progress message of ``kind`` (unknown fields raise ``TypeError``)."""
    if kind == "acquisition":
        return AcquisitionProgress(session_id=session_id, **info)  # type: ignore[arg-type]
    if kind == "calibration":
        return CalibrationProgress(session_id=session_id, **info)  # type: ignore[arg-type]
    return StaffProgress(kind=kind, session_id=session_id, detail=dict(info))
