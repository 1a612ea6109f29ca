"""Start files of M's annealing (server.protocol.MtuStart): loading, errors, inlining."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from server.protocol import MTU_PARAMETER_NAMES, ProtocolError, load_protocol, load_start

from .conftest import PROTOCOLS

Write = Callable[..., Path]


def _text(**extensor_changes: str) -> str:
    lines = ['source = "a test"', "", "[extensor]"]
    ext = {n: "1.0" for n in MTU_PARAMETER_NAMES} | extensor_changes
    lines += [f"{k} = {v}" for k, v in ext.items() if v != "DROP"]
    lines += ["", "[flexor]"] + [f"{n} = 1.0" for n in MTU_PARAMETER_NAMES]
    return "\n".join(lines) + "\n"


def test_the_shipped_start_file_loads_with_its_provenance() -> None:
    start = load_start(PROTOCOLS / "mtu_start.toml")
    assert "impedance-lab train" in start.source and len(start.dataset_sha256) == 64
    for mtu in (start.extensor, start.flexor):
        assert tuple(mtu) == MTU_PARAMETER_NAMES
        assert all(math.isfinite(v) for v in mtu.values())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"F_max": "DROP"}, "extensor: missing parameter(s) ['F_max']"),
        ({"G_max": "3.0"}, "extensor: unknown parameter(s) ['G_max']"),
        ({"D_se": "nan"}, "extensor: non-finite value(s) for ['D_se']"),
    ],
)
def test_a_bad_start_file_names_the_file_and_the_field(
    tmp_path: Path, change: dict[str, str], message: str
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(_text(**change))
    with pytest.raises(ProtocolError) as exc:
        load_start(path)
    assert str(exc.value).startswith(f"{path}: ") and message in str(exc.value)


def test_a_start_file_without_source_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(_text().replace('source = "a test"', ""))
    with pytest.raises(ProtocolError, match="source"):
        load_start(path)


def test_a_protocol_inlines_its_start_file(write_protocol: Write, proto_dir: Path) -> None:
    (proto_dir / "start.toml").write_text(_text(F_max="4000.0"))
    path = write_protocol(
        'bounds = "mtu_bounds.toml"', 'bounds = "mtu_bounds.toml"\nstart = "start.toml"'
    )
    start = load_protocol(path).training.m.start
    assert start is not None and start.extensor["F_max"] == 4000.0 and start.source == "a test"
    assert load_protocol(write_protocol()).training.m.start is None  # optional


def test_a_protocol_with_a_missing_or_bad_start_file_names_the_reference(
    write_protocol: Write, proto_dir: Path
) -> None:
    ref = 'bounds = "mtu_bounds.toml"\nstart = "start.toml"'
    with pytest.raises(ProtocolError, match=r"training\.m\.start: file not found"):
        load_protocol(write_protocol('bounds = "mtu_bounds.toml"', ref))
    (proto_dir / "start.toml").write_text(_text(F_max="DROP"))
    with pytest.raises(ProtocolError) as exc:
        load_protocol(write_protocol('bounds = "mtu_bounds.toml"', ref))
    assert "missing parameter(s) ['F_max']" in str(exc.value)
    assert "referenced by" in str(exc.value) and "training.m.start" in str(exc.value)


def test_the_paper_protocol_names_the_shipped_start_file() -> None:
    proto = load_protocol(PROTOCOLS / "paper.toml")
    assert proto.training.m.start == load_start(PROTOCOLS / "mtu_start.toml")
