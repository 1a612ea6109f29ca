"""The demo's protocols: the paper's, reduced to what the in-silico study runs.

From ``DemoConfig.base_protocol`` (``protocols/paper.toml``): the free-space and
force-field blocks of both methods in their order (M free, M field, B free, B field),
each with ``trials_per_block`` trials; familiarisation blocks are dropped (a virtual
participant does not learn); questionnaires stay as in the paper (they are shown and
left unanswered). ``training.m.max_evaluations`` is the demo's budget; ``[task]`` and
``[acquisition]`` take the config's overrides, ``[screen] px_per_deg`` the config's
``px_per_deg``, each force-field block's ``magnitude_percent`` the config's
``field_percent``, then ``overrides`` set any setting by dotted key (``_keys.py``). The
result is written as ``<out>/demo/protocols/demo-study.toml``
(self-contained: questionnaires and bounds inline), because the engine loads
protocols by file name; the able-bodied participants run it.

The amputee runs ``demo-study-amputee.toml``: the study protocol with the two
changes the paper made for its amputee (Ferrante et al. 2022, §4.2 and Fig. 4-C):
the training data has no ulnar-radial deviation ("the amputee is not asked to
perform ulnar-radial deviations"; ``amputee_acquisition`` over the study's
``[acquisition]``, default ``urd_repetitions = 0``) and the questionnaire is asked
"after every 10 trials" of a block instead of once after it
(``amputee_questionnaire_every_n_trials``). Everything else (blocks, trial orders,
task, screen, training) is the study's, so the populations differ only there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from server.protocol import Protocol, ProtocolError, load_protocol

from ._config import AMPUTEE_PROTOCOL_FILE, PROTOCOL_FILE, DemoConfig
from ._keys import UnknownKeyError, apply_overrides
from ._toml import dumps

STUDY_KINDS = ("free_space", "force_field")


class DemoSettingsError(ValueError):
    """A demo option the protocol cannot take (the message names the option)."""


def demo_protocol(cfg: DemoConfig) -> Protocol:
    """The study protocol of ``cfg`` (the able-bodied participants'; module docstring)."""
    base = load_protocol(cfg.base_protocol)
    n_targets = len(base.targets)
    if cfg.trials_per_block % n_targets:
        raise DemoSettingsError(
            f"--trials-per-block: {cfg.trials_per_block} is not a multiple of the"
            f" {n_targets} targets of {cfg.base_protocol.name}"
        )
    reps = cfg.trials_per_block // n_targets
    doc = base.resolved()
    blocks = []
    for b in doc["blocks"]:
        if b["kind"] not in STUDY_KINDS:
            continue
        blocks.append({**b, "trials": None, "repetitions_per_target": reps})
    kinds = {(b["method"], b["kind"]) for b in blocks}
    missing = {(m, k) for m in "MB" for k in STUDY_KINDS} - kinds
    if missing:
        raise DemoSettingsError(f"{cfg.base_protocol}: no block for {sorted(missing)}")
    doc["blocks"] = blocks
    doc["name"] = "demo-study"
    doc["description"] = (
        f"In-silico study from {cfg.base_protocol.name}: free-space and force-field blocks"
        f" of M and B, {cfg.trials_per_block} trials each; M trained with"
        f" {cfg.evaluations} evaluations."
    )
    doc["training"]["m"]["max_evaluations"] = cfg.evaluations
    if cfg.b_max_iter is not None:
        doc["training"]["b"]["max_iter"] = cfg.b_max_iter
    doc["task"] = {**doc["task"], **cfg.task}
    doc["acquisition"] = {**doc["acquisition"], **cfg.acquisition}
    if cfg.px_per_deg is not None:
        doc["screen"] = {**doc["screen"], "px_per_deg": cfg.px_per_deg}
    if cfg.field_percent is not None:
        for b in doc["blocks"]:
            if b.get("force_field") is not None:
                b["force_field"] = {**b["force_field"], "magnitude_percent": cfg.field_percent}
    try:
        apply_overrides(doc, cfg.overrides)
    except UnknownKeyError as exc:
        raise DemoSettingsError(str(exc)) from None
    return _validate(doc, "demo protocol")


def amputee_protocol(cfg: DemoConfig, study: Protocol | None = None) -> Protocol:
    """The amputee's protocol: ``study`` (default ``demo_protocol(cfg)``) with
    ``cfg.amputee_acquisition`` over its ``[acquisition]`` and, unless
    ``cfg.amputee_questionnaire_every_n_trials`` is None, each block's questionnaire
    every N trials (N capped at the block's trials: the protocol refuses a larger N,
    and the form then follows the block's last trial, as the paper's would)."""
    study = demo_protocol(cfg) if study is None else study
    every = cfg.amputee_questionnaire_every_n_trials
    doc = study.resolved()
    doc["name"] = "demo-study-amputee"
    doc["description"] = (
        f"{study.description} Amputee-like participant, as the paper's amputee:"
        f" acquisition {_kv(cfg.amputee_acquisition) or 'as for the able-bodied'};"
        " questionnaire "
        + ("as for the able-bodied." if every is None else f"every {every} trials of each block.")
    )
    doc["acquisition"] = {**doc["acquisition"], **cfg.amputee_acquisition}
    if every is not None:
        n_targets = len(study.targets)
        for b, block in zip(doc["blocks"], study.blocks, strict=True):
            if block.questionnaire is None:
                continue
            b["questionnaire"] = {
                "ref": block.questionnaire.ref,
                "when": "every_n_trials",
                "every_n_trials": min(every, block.n_trials(n_targets)),
            }
    return _validate(doc, "amputee protocol")


def demo_protocols(cfg: DemoConfig) -> dict[str, Protocol]:
    """File name -> protocol of every participant of ``cfg`` (the study's first; the
    amputee's only with ``cfg.amputee``)."""
    study = demo_protocol(cfg)
    out = {PROTOCOL_FILE: study}
    if cfg.amputee:
        out[AMPUTEE_PROTOCOL_FILE] = amputee_protocol(cfg, study)
    return out


def _kv(d: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in d.items())


def _validate(doc: dict[str, Any], what: str) -> Protocol:
    try:
        return Protocol.model_validate(doc)
    except ValueError as exc:
        raise DemoSettingsError(f"{what}: {exc}") from None


def write_protocol(protocol: Protocol, folder: Path, name: str = PROTOCOL_FILE) -> Path:
    """Write ``protocol`` as ``folder/name`` and check it reads back equal."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(dumps(protocol.resolved(), header=__doc__.splitlines()[0]), encoding="utf-8")
    try:
        back = load_protocol(path)
    except ProtocolError as exc:
        raise DemoSettingsError(f"{path}: written protocol does not load: {exc}") from None
    if back != protocol:
        raise DemoSettingsError(f"{path}: written protocol differs from the one meant")
    return path


def study_blocks(protocol: Protocol) -> list[int]:
    """Indices of the study's blocks, in protocol order."""
    return [i for i, b in enumerate(protocol.blocks) if b.kind in STUDY_KINDS]
