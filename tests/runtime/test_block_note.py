"""The per-block results say in words when a block's trials (all, or most) timed out
(issue 14, defect 9: "20 of 20 trials timed out" with no word on whether that is
expected). The server composes the sentence; the dashboard shows it as a field."""

from __future__ import annotations

from server.runtime._session import block_result


def _rows(n_timeout: int, n_success: int) -> list[tuple[str, float | None, int | None]]:
    return [("timeout", None, 0)] * n_timeout + [("success", 1.5, 1)] * n_success


def test_a_block_whose_every_trial_timed_out_says_so_and_what_to_check() -> None:
    r = block_result(_rows(20, 0), 20)
    assert (r["timeouts"], r["trials_done"]) == (20, 20)
    note = r["note"]
    assert note.startswith("all 20 trials timed out")
    assert "screen scale" in note and "check the signal and the training result" in note


def test_most_trials_timed_out_so_far_says_so() -> None:
    r = block_result(_rows(7, 1), 20)
    assert r["note"].startswith("7 of the 8 trials so far timed out")


def test_a_block_with_a_few_timeouts_has_no_note() -> None:
    assert "note" not in block_result(_rows(2, 6), 8)
    assert "note" not in block_result([], 8)
    # one timed-out trial of one is too few to call "all" a pattern
    assert "note" not in block_result(_rows(1, 0), 8)
