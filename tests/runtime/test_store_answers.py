"""Engine.store_answers: the public way to store a questionnaire submission."""

from __future__ import annotations

import pytest

from server.runtime import QuestionnaireClosedError
from server.storage import Answer, DataRoot
from tests.runtime.test_trial_agreement import FF_BLOCK, _at_mid_block_questionnaire


def _answers(block_index: int = 0, occasion: int = 0) -> list[Answer]:
    return [
        Answer(
            questionnaire_id="paper",
            block_index=block_index,
            item_id=f"Q{i + 1}",
            value=f"v{i}",
            shown_order=i,
            shown_at_utc="2025-01-01T10:00:00+00:00",
            answered_at_utc="2025-01-01T10:01:00+00:00",
            occasion=occasion,
        )
        for i in range(3)
    ]


def test_open_session_answers_go_through_its_writer_once(rig) -> None:
    _at_mid_block_questionnaire(rig)  # the form the answers belong to is waiting
    s = rig.runner.session
    writer_calls: list[int] = []
    append = s.writer.append_answers

    def spy(answers, **kw):
        writer_calls.append(len(answers))
        return append(answers, **kw)

    s.writer.append_answers = spy
    assert rig.engine.store_answers(s.session_id, _answers(FF_BLOCK)) == 3
    assert writer_calls == [3]  # the open session's own writer, not a second one
    # Committed when it returns: a separate reader sees every item, in order.
    stored = DataRoot(rig.engine.data_root.path).open_session(s.session_id).answers()
    assert [(a.item_id, a.value, a.shown_order) for a in stored] == [
        ("Q1", "v0", 0),
        ("Q2", "v1", 1),
        ("Q3", "v2", 2),
    ]
    # Storing closed the form: the same submission again is refused, nothing written.
    with pytest.raises(QuestionnaireClosedError):
        rig.engine.store_answers(s.session_id, _answers(FF_BLOCK))
    assert writer_calls == [3]
    assert len(DataRoot(rig.engine.data_root.path).open_session(s.session_id).answers()) == 3


def test_open_session_answers_without_a_waiting_form_are_refused(rig) -> None:
    rig.cmd(type="create_session", participant_code="P12", protocol="demo.toml")
    s = rig.runner.session
    with pytest.raises(QuestionnaireClosedError):
        rig.engine.store_answers(s.session_id, _answers())
    s.writer.flush()
    assert DataRoot(rig.engine.data_root.path).open_session(s.session_id).answers() == []


def test_answers_of_a_session_that_is_not_open_are_stored_too(rig) -> None:
    rig.cmd(type="create_session", participant_code="P13", protocol="demo.toml")
    first = rig.runner.session.session_id
    rig.cmd(type="create_session", participant_code="P14", protocol="demo.toml")
    assert rig.runner.session.session_id != first
    assert rig.engine.store_answers(first, _answers(block_index=1)) == 3
    stored = DataRoot(rig.engine.data_root.path).open_session(first).answers()
    assert {a.block_index for a in stored} == {1} and len(stored) == 3
