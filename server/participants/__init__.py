"""Virtual participants: hardware-free sessions, synthetic training data, closed-loop reaching.

A virtual participant is drawn from a profile ("able", "amputee") with a seed:
its own wrist (rigid-tendon Hill muscle pair with short-range stiffness, hand
inertia, passive tissue), a neural controller (feedforward inverse model +
delayed proprioceptive feedback, signal-dependent motor noise), raw 8-channel
EMG through the synthetic EMG model, and a virtual motion-capture system.

- :func:`synthesize_dataset` / ``impedance-lab dataset synth``: a training
  dataset (DESIGN §3.10) stored like a recorded acquisition block;
- :class:`VirtualParticipantSource`: an ``EmgSource`` that reaches for targets
  on the screen with :class:`ReachingPolicy` (or follows the cue), so any
  decoder runs on it like on a person;
- :func:`make_virtual_source`: the factory the runtime calls for source kind "virtual".

See docs/participants.md for the equations, parameter values and limitations.
"""

from __future__ import annotations

import math
from typing import Any

from server.acquisition import Clock

from ._acquisition import AcquisitionRun, simulate_acquisition
from ._body import BodyState, VirtualBody
from ._dataset import (
    SYNTHETIC_UTC,
    DatasetSummary,
    dataset_streams,
    emg_channel_names,
    synthesize_dataset,
    write_dataset,
)
from ._individual import Individual, Muscle, make_individual, participant_rng, with_electrodes
from ._minjerk import Submovement, plan_submovement
from ._policy import ReachingPolicy
from ._profile import (
    EmgSpec,
    FollowSpec,
    MocapSpec,
    MuscleSpec,
    NeuralSpec,
    ParticipantProfile,
    ProfileError,
    VariationSpec,
    WristSpec,
)
from ._profiles import PROFILES, get_profile
from ._schedule import RepSpan, Timeline, acquisition_timeline
from ._screen import ScreenFn, ScreenView
from ._source import PAPER_CONTACT_RAD, VirtualParticipantSource
from ._strategy import ADAPTS_IMPEDANCE, KEEPS_LOW, STRATEGIES, ReachingStrategy, get_strategy

_SOURCE_SETTINGS = (
    "profile",
    "seed",
    "strategy",
    "contact_deg",
    "start_deg",
    "dt_s",
    "source_channels",
)


def make_virtual_source(
    settings: dict[str, Any], *, clock: Clock | None = None
) -> VirtualParticipantSource:
    """A (not started) virtual participant source from JSON-able ``settings``.

    Keys (all optional): ``profile`` ("able"), ``seed`` (0), ``strategy`` (a preset
    name or a ReachingStrategy dict; "keeps_low"), ``contact_deg`` (on-screen
    contact distance of cursor and target, 1.4), ``start_deg`` (0), ``dt_s`` (0.001),
    ``source_channels`` (0-based [extensor, flexor] electrode channels; without it or
    None the profile's, channels 4 and 8: the runtime passes its protocol's map).
    Attach the screen with ``source.attach_screen(fn)``.
    """
    unknown = sorted(set(settings) - set(_SOURCE_SETTINGS))
    if unknown:
        raise ProfileError(f"settings: unknown field(s) {unknown}; allowed: {_SOURCE_SETTINGS}")
    try:
        seed = int(settings.get("seed", 0))
        contact = math.radians(float(settings.get("contact_deg", math.degrees(PAPER_CONTACT_RAD))))
        start = math.radians(float(settings.get("start_deg", 0.0)))
        dt_s = float(settings.get("dt_s", 0.001))
    except (TypeError, ValueError) as exc:
        raise ProfileError(
            f"settings: seed/contact_deg/start_deg/dt_s must be numbers ({exc})"
        ) from None
    prof = settings.get("profile", "able")
    profile = (
        get_profile(prof) if isinstance(prof, str) else ParticipantProfile.model_validate(prof)
    )
    strat = settings.get("strategy", "keeps_low")
    strategy = (
        get_strategy(strat) if isinstance(strat, str) else ReachingStrategy.model_validate(strat)
    )
    ind = make_individual(profile, seed)
    chans = settings.get("source_channels")
    if chans is not None:
        if not isinstance(chans, list | tuple) or len(chans) != 2:
            raise ProfileError(f"settings.source_channels: need [extensor, flexor], got {chans!r}")
        try:
            ind = with_electrodes(ind, int(chans[0]), int(chans[1]))
        except (TypeError, ValueError) as exc:
            raise ProfileError(f"settings.source_channels: {exc}") from None
    return VirtualParticipantSource(
        ind,
        strategy=strategy,
        clock=clock,
        dt_s=dt_s,
        contact_rad=contact,
        start_rad=start,
    )


__all__ = [
    "ADAPTS_IMPEDANCE",
    "KEEPS_LOW",
    "PAPER_CONTACT_RAD",
    "PROFILES",
    "STRATEGIES",
    "SYNTHETIC_UTC",
    "AcquisitionRun",
    "BodyState",
    "DatasetSummary",
    "EmgSpec",
    "FollowSpec",
    "Individual",
    "MocapSpec",
    "Muscle",
    "MuscleSpec",
    "NeuralSpec",
    "ParticipantProfile",
    "ProfileError",
    "ReachingPolicy",
    "ReachingStrategy",
    "RepSpan",
    "ScreenFn",
    "ScreenView",
    "Submovement",
    "Timeline",
    "VariationSpec",
    "VirtualBody",
    "VirtualParticipantSource",
    "WristSpec",
    "acquisition_timeline",
    "dataset_streams",
    "emg_channel_names",
    "get_profile",
    "get_strategy",
    "make_individual",
    "make_virtual_source",
    "participant_rng",
    "plan_submovement",
    "simulate_acquisition",
    "synthesize_dataset",
    "write_dataset",
]
