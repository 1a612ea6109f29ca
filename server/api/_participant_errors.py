"""What a participant is told when something they sent is not accepted.

The engine's refusals are written for the clinician: they may name the open session
(``session S1 is not the open session (S2)``: another participant's session, and so
their code), the phase of the protocol, storage paths or exception text. None of that
may reach a participant, so their websocket answers carry fixed texts from this
module, never an engine or exception message; the participant's page only needs to
know "not now, wait".
"""

from __future__ import annotations

from typing import Any

from server.runtime.commands import CommandResult

REFUSED = "Not possible right now. Please wait for the experimenter."
ACCEPTED = "OK"
NO_SUCH_QUESTIONNAIRE = "There is no such questionnaire."
INPUT_NOT_ACCEPTED = "Your input is not used right now. Please wait for the experimenter."


def participant_result(msg_id: Any, result: CommandResult) -> dict[str, Any]:
    """The ``result`` message for a participant's command: ok or not, and a fixed text."""
    return {
        "type": "result",
        "id": msg_id,
        "ok": bool(result.ok),
        "message": ACCEPTED if result.ok else REFUSED,
        "data": {},
    }
