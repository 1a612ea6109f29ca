"""``step_signals`` builds the same frozen ``StepSignals`` as its constructor."""

from __future__ import annotations

import dataclasses
import math

import pytest

from server.intent import StepSignals, step_signals

VALUES = (0.1, -0.2, 0.3, -0.4, 1.5, -2.5, 0.25, 12.0, 0.75)


@pytest.mark.parametrize("activations", [(), (0.01, 0.99)])
def test_same_fields_and_values_as_the_constructor(activations: tuple[float, ...]) -> None:
    names = [f.name for f in dataclasses.fields(StepSignals)]
    ref = StepSignals(*VALUES, activations)
    fast = step_signals(*VALUES, activations)
    assert type(fast) is StepSignals
    assert fast == ref
    for name in names:  # field by field, each in its own slot
        assert getattr(fast, name) == getattr(ref, name)
    assert [getattr(fast, n) for n in names] == [*VALUES, activations]


def test_default_activations_and_nan_kept() -> None:
    fast = step_signals(math.nan, *VALUES[1:])
    assert fast.activations == ()
    assert math.isnan(fast.q_r_rad)


def test_stays_frozen() -> None:
    fast = step_signals(*VALUES)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.q_f_rad = 1.0  # type: ignore[misc]
