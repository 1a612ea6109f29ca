"""The hot path's builders of frozen states: ``step_signals`` (``StepSignals``) and
B's ``with_plant`` (``BState``) give what their constructors give."""

from __future__ import annotations

import dataclasses
import math

import pytest

from server.intent import BState, StepSignals, step_signals
from server.intent._b import with_plant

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


def test_with_plant_is_the_constructor_with_two_fields_new() -> None:
    history = ((0.1, 0.2), (0.3, 0.4))
    st = BState(0.3, -0.5, 0.1, 0.2, 0.01, history)
    new = with_plant(st, -0.7, 1.25)
    ref = BState(st.q_r_rad, st.dq_r_rad_s, -0.7, 1.25, st.deriv_z, st.history)
    assert type(new) is BState and new == ref
    assert [getattr(new, f.name) for f in dataclasses.fields(BState)] == [
        0.3, -0.5, -0.7, 1.25, 0.01, history,
    ]  # fmt: skip
    assert st.q_f_rad == 0.1  # the old state is untouched
    with pytest.raises(dataclasses.FrozenInstanceError):
        new.q_f_rad = 1.0  # type: ignore[misc]
