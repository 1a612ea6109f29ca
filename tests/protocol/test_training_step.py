"""[training.m] step_ms: the training's integration step, validated on load."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from server.protocol import ProtocolError, load_protocol

Write = Callable[..., Path]
STEP = 'bounds = "mtu_bounds.toml"'


def test_default_is_the_live_1_ms(write_protocol: Write) -> None:
    assert load_protocol(write_protocol()).training.m.step_ms == 1.0


@pytest.mark.parametrize("value", ["4", "5.0", "8", "10", "2", "1"])
def test_steps_that_divide_the_feature_period(write_protocol: Write, value: str) -> None:
    p = load_protocol(write_protocol(STEP, f"{STEP}\nstep_ms = {value}"))
    assert p.training.m.step_ms == float(value)


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("0", "must be a time > 0 in ms"),
        ("-4", "must be a time > 0 in ms"),
        ("nan", "must be a time > 0 in ms"),
        ("3", "must divide the 40 ms feature period (got 3 ms: 13.3 steps per feature row)"),
        ("2.5", "must be a whole number of the model's 1 ms steps"),
        ("20", "must be at most 10 ms"),
    ],
)
def test_bad_steps_name_the_field(write_protocol: Write, value: str, why: str) -> None:
    path = write_protocol(STEP, f"{STEP}\nstep_ms = {value}")
    with pytest.raises(ProtocolError) as info:
        load_protocol(path)
    ((field, message),) = info.value.issues
    assert field == "training.m.step_ms"
    assert message.startswith(why), message
    assert str(info.value).startswith(f"{path}: training.m.step_ms: ")
