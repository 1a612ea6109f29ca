"""Training settings from a protocol's ``[training]`` section (the session's own numbers).

The live server (``server.api``) and the in-silico study (``server.demo``) train with
the protocol of the session, not with the CLI's presets, so both build their
:class:`MSettings` and :class:`BSettings` here.
"""

from __future__ import annotations

from server.protocol import Protocol

from ._anneal import AnnealSettings, preset
from ._train_b import BSettings
from ._train_m import MSettings


def training_settings(protocol: Protocol, threads: int) -> tuple[MSettings, BSettings]:
    """M and B settings from ``protocol.training`` (``threads`` >= 1 for M's trial groups).

    M: the annealing preset ``anneal_preset`` ("default": the CLI's tuned schedule;
    "paper": ``initial_temperature`` and ``reanneal_interval`` with the paper's mapping,
    visit 2.62, accept -5; docs/training.md §4) with ``max_evaluations``,
    ``max_iterations`` and ``seed`` as written, ``cost_signal``, and the ``start``
    point when the protocol names one (else the model's defaults), and the training
    step ``step_ms`` (the trained model runs at 1 ms whatever it is). B: the MLP
    settings, ``history_windows`` past windows (``n_lags = history_windows + 1``), the
    default PD gains. The split (``train_fraction``, ``split_seed``) and the bounds
    are passed to the loader and to the trainer by the caller.
    """
    m, b = protocol.training.m, protocol.training.b
    common = {"max_evaluations": m.max_evaluations, "max_iterations": m.max_iterations}
    if m.anneal_preset == "paper":
        anneal = AnnealSettings(
            **common,
            initial_temperature=m.initial_temperature,
            reanneal_interval=m.reanneal_interval,
            seed=m.seed,
        )
    else:
        anneal = preset("default").model_copy(update={**common, "seed": m.seed})
    ms = MSettings(
        signal=m.cost_signal, anneal=anneal, threads=threads, start=m.start, step_ms=m.step_ms
    )
    bs = BSettings(
        hidden_layer_sizes=b.hidden_layer_sizes,
        activation=b.activation,
        solver=b.solver,
        alpha=b.alpha,
        learning_rate_init=b.learning_rate_init,
        max_iter=b.max_iter,
        early_stopping=b.early_stopping,
        n_lags=b.history_windows + 1,
        seed=b.seed,
    )
    return ms, bs
