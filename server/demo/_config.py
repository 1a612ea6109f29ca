"""Settings of the in-silico study and its participants.

Participants: ``participants`` able-bodied virtual participants ``VA01``..``VAnn``
and, with ``amputee``, one amputee-like ``VT01``. Participant ``i`` (1-based; the
amputee is number ``participants + 1``) is drawn with individual seed
``1000 * seed + i``. Reaching strategies (``server.participants``): with
``strategy = "mixed"`` the odd-numbered able-bodied participants and the amputee
adapt their impedance (raise co-contraction when the cursor does not follow) and the
even-numbered ones keep it low, like the two kinds of users the paper describes.

Protocols: the able-bodied participants run the study protocol ``demo-study.toml``;
the amputee runs ``demo-study-amputee.toml``, the same study as the paper ran it
with its amputee (Ferrante et al. 2022, §4.2): no ulnar-radial deviation in the
training data (``amputee_acquisition``, default ``urd_repetitions = 0``) and the
questionnaire every 10 trials instead of after each block
(``amputee_questionnaire_every_n_trials``). See ``_protocol.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.cluster import default_workers
from server.protocol import Protocol

Strategy = Literal["mixed", "adapts_impedance", "keeps_low"]

# The paper's training budget for M: with the protocols' 8 ms training step it takes
# about 75 s of CPU per participant (docs/training.md §4), so the demo runs it.
DEFAULT_EVALUATIONS = 5000
# The screen scale the demo starts from [CSS px / deg] (the paper does not give its
# scale; paper.toml reads 10). The acceptance sweep (docs/analysis.md, 2026-12-24: 1.5,
# 2, 3, 4 and 10 px/deg x fields of 20, 50, 80 % x 4 participants) found the shipped
# virtual participants separate the methods most at 1.5 (free-space SR: M 87.5 %, B 19 %,
# p = 0.014) and neither succeeds once at 10. ``--paper-settings`` gives the base
# protocol's own scale back.
DEFAULT_PX_PER_DEG = 1.5
# The force field the demo starts from [% of the training's peak |tau_f|] (paper.toml:
# 80). In the acceptance sweep neither method succeeds once at 20-80 % on the shipped
# virtual participants; the weak-field sweep (docs/analysis.md, 2026-12-24, 1.5 px/deg)
# gave SR in the field of M 78 / 37.5 / 3 % against B 16 / 9 / 0 % at 2 / 5 / 10 %: 5 %
# is where the field still leaves room to tell the methods apart without deciding it
# for them. ``--paper-settings`` gives the base protocol's own field back.
DEFAULT_FIELD_PERCENT = 5.0
DEFAULT_TICK_HZ = 62.5

# File names in <out>/demo/protocols/ (the engine loads protocols by file name).
PROTOCOL_FILE = "demo-study.toml"
AMPUTEE_PROTOCOL_FILE = "demo-study-amputee.toml"
# The paper's amputee: flexion-extension only (it "is not asked to perform ulnar-radial
# deviations") and the questionnaire "after every 10 trials".
AMPUTEE_ACQUISITION: dict[str, Any] = {"urd_repetitions": 0}
AMPUTEE_QUESTIONNAIRE_EVERY_N_TRIALS = 10


class DemoConfig(BaseModel):
    """Everything that determines a demo run (stored as ``<out>/demo/config.json``).

    out: the data root (sessions are stored there); trials_per_block: trials of each
    free-space and force-field block (a multiple of the protocol's targets);
    evaluations: the training budget of M; b_max_iter: MLP iterations of B (None: the
    protocol's); task / acquisition: overrides of the protocol's ``[task]`` and
    ``[acquisition]`` (tests: shorter trials); px_per_deg: the screen scale [CSS px /
    deg] of the study protocols' ``[screen]`` (default ``DEFAULT_PX_PER_DEG``; None: the
    base protocol's, the paper does not give its scale), which sets the contact distance
    the task and the participants use; field_percent: the force field's
    ``magnitude_percent`` in every force-field block [% of the training's peak |tau_f|]
    (default ``DEFAULT_FIELD_PERCENT``; None: the base protocol's, the paper's 80 %);
    amputee_acquisition: overrides of the amputee's
    ``[acquisition]``, layered over ``acquisition`` (default: no ulnar-radial
    repetitions, as the paper's amputee);
    amputee_questionnaire_every_n_trials: the amputee's questionnaires follow every N
    trials of each block (the paper: 10; capped at the block's trials, when it means
    after the block; None: as for the able-bodied, the study protocol's schedule);
    tick_hz: the engine's loop rate (the participant sees the screen once per tick;
    62.5 Hz ~ a 60 Hz display); workers: worker processes of the embedded Dask cluster
    (default: the cores; 1: everything in this process); scheduler: the address of a
    running Dask scheduler to use instead (its workers must see ``out`` at the same
    path); overrides: protocol settings by dotted key path over the study protocol,
    applied last (``_keys.py``: e.g. ``{"screen.px_per_deg": 2.0}``; the sweep's);
    reuse_training: a session whose training inputs equal a training already stored in
    ``training_store`` (None: ``<out>/demo/trainings``; a sweep's: ``<sweep
    out>/trainings``) gets that model instead of training again (``_reuse.py``; exact,
    so neither is part of the identity).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    out: Path
    participants: Annotated[int, Field(ge=1, le=99)] = 8
    amputee: bool = True
    seed: Annotated[int, Field(ge=0)] = 0
    trials_per_block: Annotated[int, Field(ge=1, le=400)] = 40
    evaluations: Annotated[int, Field(ge=1)] = DEFAULT_EVALUATIONS
    b_max_iter: Annotated[int, Field(ge=1)] | None = None
    strategy: Strategy = "mixed"
    base_protocol: Path = Path(__file__).resolve().parents[2] / "protocols" / "paper.toml"
    task: dict[str, float] = Field(default_factory=dict)
    acquisition: dict[str, Any] = Field(default_factory=dict)
    px_per_deg: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = DEFAULT_PX_PER_DEG
    field_percent: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = DEFAULT_FIELD_PERCENT
    amputee_acquisition: dict[str, Any] = Field(default_factory=lambda: dict(AMPUTEE_ACQUISITION))
    amputee_questionnaire_every_n_trials: Annotated[int, Field(ge=1)] | None = (
        AMPUTEE_QUESTIONNAIRE_EVERY_N_TRIALS
    )
    tick_hz: Annotated[float, Field(gt=0)] = DEFAULT_TICK_HZ
    workers: Annotated[int, Field(ge=1, le=256, default_factory=default_workers)]
    scheduler: str | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    mi_stride: Annotated[int, Field(ge=1)] = 10
    analyze: bool = True
    reuse_training: bool = True
    training_store: Path | None = None

    def identity(self) -> dict[str, Any]:
        """The settings that must match when a demo continues in the same ``out``
        (everything that shapes a protocol or a participant, the amputee's included)."""
        d = self.model_dump(
            mode="json",
            exclude={
                "out",
                "workers",
                "scheduler",
                "analyze",
                "mi_stride",
                "reuse_training",
                "training_store",
            },
        )
        d["base_protocol"] = Path(d["base_protocol"]).name
        if not d["overrides"]:
            del d["overrides"]  # as a demo written before overrides existed
        if d["field_percent"] is None or d["field_percent"] == self._base_field_percent():
            # The base protocol's field, as a demo written before the setting: such a demo
            # continues with --paper-settings or with --field-percent at the base's value.
            del d["field_percent"]
        return d

    def _base_field_percent(self) -> float | None:
        """The base protocol's force field [%] if every force-field block has the same
        one (paper.toml: 80), else None."""
        from server.protocol import load_protocol

        try:
            base = load_protocol(self.base_protocol)
        except (OSError, ValueError):
            return None  # refused with its own error where the protocol is built
        fields = {b.force_field.magnitude_percent for b in base.blocks if b.force_field}
        return fields.pop() if len(fields) == 1 else None


@dataclass(frozen=True, slots=True)
class ParticipantSpec:
    """One virtual participant of the study."""

    number: int  # 1-based
    code: str
    profile: str
    seed: int
    strategy: str
    protocol_file: str = PROTOCOL_FILE  # in <out>/demo/protocols/

    def source_settings(self, protocol: Protocol) -> dict[str, Any]:
        """Settings of the runtime's source kind "virtual" for a session of ``protocol``.

        The participant's idea of "in the target" (``contact_deg``: the centre distance at
        which the cursor and target circles touch) and its rest position (``start_deg``)
        come from the protocol's screen and task, so they match the task's own test
        whatever the protocol's pixel scale and radii."""
        return {
            "profile": self.profile,
            "seed": self.seed,
            "strategy": self.strategy,
            "contact_deg": protocol.screen.contact_distance_deg,
            "start_deg": protocol.task.start_deg,
        }


def participant_specs(cfg: DemoConfig) -> list[ParticipantSpec]:
    """The study's participants in order: able-bodied ``VA01``.. then the amputee."""
    out = []
    for i in range(1, cfg.participants + 1):
        strat = cfg.strategy
        if strat == "mixed":
            strat = "adapts_impedance" if i % 2 else "keeps_low"
        out.append(ParticipantSpec(i, f"VA{i:02d}", "able", 1000 * cfg.seed + i, strat))
    if cfg.amputee:
        i = cfg.participants + 1
        strat = "adapts_impedance" if cfg.strategy == "mixed" else cfg.strategy
        out.append(
            ParticipantSpec(i, "VT01", "amputee", 1000 * cfg.seed + i, strat, AMPUTEE_PROTOCOL_FILE)
        )
    return out
