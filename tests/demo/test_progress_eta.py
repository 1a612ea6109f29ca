"""The demo's training ETA waits for a measured rate (fake clock).

The first progress message comes after one evaluation, which also paid for compiling
the cost kernel: the trainer's own estimate from it (here 22.9 s x 999 = 381 min, the
figure a real demo printed) is not shown. The printer measures the rate between its
own messages instead.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from server.demo import DemoConfig, ProgressPrinter, participant_specs


class FakeClock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


def _printer(tmp_path: Path) -> tuple[ProgressPrinter, list[str], FakeClock]:
    specs = participant_specs(DemoConfig(out=tmp_path, participants=1, amputee=False))
    lines: list[str] = []
    clock = FakeClock()
    return ProgressPrinter(specs, 8, 1, lines.append, clock=clock), lines, clock


def _training(ev: int | None, mx: int | None, eta_s: float | None, method: str = "M") -> dict:
    return {"kind": "training", "code": "VA01", "method": method, "evaluations": ev,
            "max_evaluations": mx, "best_cost": 0.5, "eta_s": eta_s}  # fmt: skip


def test_first_training_eta_waits_for_a_measured_rate(tmp_path: Path) -> None:
    p, lines, clock = _printer(tmp_path)
    clock.t_s += 22.9  # the first evaluation, compile included
    p(_training(1, 1000, 22.9 * 999))
    assert lines[-1].endswith("training M 1/1000, best cost 0.5 rad, ETA after the next report")
    assert "381" not in lines[-1]
    clock.t_s += 10.0  # 50 evaluations in the next 10 s: 5 per second
    p(_training(51, 1000, 123456.0))
    assert p.training_eta_s("VA01", "M", 51, 1000, clock.t_s) == pytest.approx(949 / 5.0)
    assert lines[-1].endswith("ETA 3 min 09 s")  # 189.8 s at the measured rate
    clock.t_s += 10.0  # slower now: 50 more in 10 s, still 5/s overall since the first
    p(_training(101, 1000, 0.0))
    assert lines[-1].endswith("ETA 2 min 59 s")  # 899 / 5 = 179.8 s


def test_training_eta_is_per_participant_and_method(tmp_path: Path) -> None:
    p, lines, clock = _printer(tmp_path)
    p(_training(1, 100, 1.0, "M"))
    clock.t_s += 4.0
    p(_training(1, 100, 1.0, "B"))  # B's first report: no rate of its own yet
    assert lines[-1].endswith("ETA after the next report")
    p(_training(None, None, None, "B"))  # B's fitting stage counts no evaluations
    assert lines[-1].endswith("ETA after the next report")
    p(_training(41, 100, 1.0, "M"))
    assert lines[-1].endswith("ETA 6 s")  # 40 in 4 s: 10/s, 59 left


def test_a_continued_session_counts_its_finished_trials_once(tmp_path: Path) -> None:
    # A participant rerun after its worker died reports its session again, with the
    # trials the dead worker finished: the count is set from it, not added to.
    p, lines, _clock = _printer(tmp_path)
    p({"kind": "session", "code": "VA01", "session_id": "S", "resumed": False, "trials_done": 0})
    for i in range(3):
        p({"kind": "trial", "code": "VA01", "block_index": 0, "trial_index": i})
    assert p.trials["VA01"] == 3
    p({"kind": "session", "code": "VA01", "session_id": "S", "resumed": True, "trials_done": 2})
    assert p.trials["VA01"] == 2  # the third was cut off by the kill and runs again
    assert lines[-1].endswith("session S continuing")
