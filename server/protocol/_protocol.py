"""The experimental protocol: one TOML file, validated, with its references resolved.

``load_protocol`` reads the file, loads the files it references (questionnaires,
MTU bounds; paths relative to the protocol file) into the model, and validates
the whole. The result is self-contained: ``resolved()`` is the JSON form stored
with each session, and ``Protocol.model_validate(p.resolved()) == p``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from ._base import ProtocolError, StrictModel, field_error, read_toml, validate_file
from ._blocks import Block
from ._bounds import MtuBounds, load_bounds
from ._questionnaire import Questionnaire, load_questionnaire
from ._setup import (
    Acquisition,
    Calibration,
    Channels,
    EmgSource,
    Name,
    Screen,
    SignalCheck,
    Target,
    TaskTiming,
)
from ._start import load_start
from ._training import Training


class Protocol(StrictModel):
    """A whole experimental protocol (see docs/protocols.md for every field)."""

    schema_version: Literal[1] = 1
    name: Name
    description: str = ""
    screen: Screen = Screen()
    task: TaskTiming = TaskTiming()
    targets: Annotated[tuple[Target, ...], Field(min_length=1, max_length=16)]
    emg: EmgSource = EmgSource()
    channels: Channels = Channels()
    signal_check: SignalCheck = SignalCheck()
    calibration: Calibration = Calibration()
    acquisition: Acquisition = Acquisition()
    training: Training
    questionnaires: dict[str, Questionnaire] = Field(default_factory=dict)
    blocks: Annotated[tuple[Block, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _check_targets(self) -> Protocol:
        limit = self.screen.axis_limit_deg
        contact = self.screen.contact_distance_deg
        start = self.task.start_deg
        if abs(start) >= limit:
            raise field_error("task.start_deg", f"must lie inside ±{limit:g} deg")
        seen: set[str] = set()
        for i, t in enumerate(self.targets):
            if t.name in seen:
                raise field_error(f"targets[{i}].name", f"duplicate target name '{t.name}'")
            seen.add(t.name)
            if abs(t.deg) >= limit:
                raise field_error(f"targets[{i}].deg", f"must lie inside ±{limit:g} deg")
            if abs(t.deg - start) <= contact:
                raise field_error(
                    f"targets[{i}].deg",
                    f"touches the start position (centres closer than {contact:.3g} deg)",
                )
        for name in ("fe_amplitude_deg", "urd_amplitude_deg"):
            if getattr(self.acquisition, name) >= limit:
                raise field_error(f"acquisition.{name}", f"must be < {limit:g} deg")
        return self

    @model_validator(mode="after")
    def _check_channels(self) -> Protocol:
        n = self.emg.n_channels
        ch = self.channels
        for name, value in (("extensor", ch.extensor), ("flexor", ch.flexor)):
            if value > n:
                raise field_error(f"channels.{name}", f"must be <= emg.n_channels ({n})")
        for i, value in enumerate(ch.baseline):
            if value > n:
                raise field_error(f"channels.baseline[{i}]", f"must be <= emg.n_channels ({n})")
        return self

    @model_validator(mode="after")
    def _check_blocks(self) -> Protocol:
        n_targets = len(self.targets)
        seen: set[str] = set()
        for i, b in enumerate(self.blocks):
            if b.name in seen:
                raise field_error(f"blocks[{i}].name", f"duplicate block name '{b.name}'")
            seen.add(b.name)
            if b.trials is not None and b.trials % n_targets:
                raise field_error(
                    f"blocks[{i}].trials",
                    f"{b.trials} is not a multiple of the {n_targets} targets;"
                    " use repetitions_per_target",
                )
            q = b.questionnaire
            if q is None:
                continue
            if q.ref not in self.questionnaires:
                defined = ", ".join(sorted(self.questionnaires)) or "none"
                raise field_error(
                    f"blocks[{i}].questionnaire.ref",
                    f"unknown questionnaire '{q.ref}' (defined in [questionnaires]: {defined})",
                )
            if q.every_n_trials is not None and q.every_n_trials > b.n_trials(n_targets):
                raise field_error(
                    f"blocks[{i}].questionnaire.every_n_trials",
                    f"must be <= the block's {b.n_trials(n_targets)} trials",
                )
        return self

    @property
    def targets_deg(self) -> tuple[float, ...]:
        """Target positions [deg], in file order (T1 first)."""
        return tuple(t.deg for t in self.targets)

    def questionnaire_for(self, block: Block) -> Questionnaire | None:
        """The questionnaire a block shows, or None."""
        return None if block.questionnaire is None else self.questionnaires[block.questionnaire.ref]

    def resolved(self) -> dict[str, Any]:
        """JSON-ready dict of the whole protocol, references included (store it per session)."""
        return self.model_dump(mode="json")

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical JSON of ``resolved()``: equal protocols, equal digests."""
        text = json.dumps(self.resolved(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def load_protocol(path: str | Path) -> Protocol:
    """Read, resolve and validate a protocol TOML file.

    Raises ProtocolError naming the file and the field path of each problem
    (e.g. ``protocols/paper.toml: blocks[2].trials: must be > 0 (got 0)``); a
    problem inside a referenced file names that file and the reference.
    """
    raw = read_toml(path)
    base = Path(path).parent
    questionnaires = raw.get("questionnaires")
    if isinstance(questionnaires, dict):
        raw["questionnaires"] = {
            key: _load_ref(path, base, f"questionnaires.{key}", ref, load_questionnaire)
            for key, ref in questionnaires.items()
        }
    m = raw.get("training", {}).get("m") if isinstance(raw.get("training"), dict) else None
    if isinstance(m, dict) and "bounds" in m:
        m["bounds"] = _load_ref(path, base, "training.m.bounds", m["bounds"], load_bounds)
    if isinstance(m, dict) and "start" in m:
        m["start"] = _load_ref(path, base, "training.m.start", m["start"], load_start)
    return validate_file(Protocol, raw, path)


def _load_ref(
    path: str | Path, base: Path, field: str, ref: Any, loader: Any
) -> Questionnaire | MtuBounds | Any:
    """Load a referenced file when ``ref`` is a path; inline tables pass through."""
    if not isinstance(ref, str):
        return ref
    target = base / ref
    if not target.is_file():
        raise ProtocolError(path, [(field, f"file not found: {target}")])
    try:
        return loader(target)
    except ProtocolError as exc:
        raise ProtocolError(exc.path, exc.issues, note=f"referenced by {path}: {field}") from None
