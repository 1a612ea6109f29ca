"""One seeded virtual participant drawn from a profile (individual differences).

Every random number of a participant comes from numpy PCG64 streams derived
from ``(seed, crc32(profile name))`` with a fixed stream id per purpose
(:func:`participant_rng`), so the same seed and profile always give the same
participant and data, and adding draws to one purpose never shifts another.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from server.acquisition import SyntheticEmgConfig

from ._profile import FollowSpec, MuscleSpec, ParticipantProfile

# Random stream ids (never renumber: data of a seed would change).
STREAM_INDIVIDUAL = 0
STREAM_MOTOR = 1
STREAM_EMG = 2
STREAM_MOCAP = 3
STREAM_FOLLOW = 4
STREAM_POLICY = 5
STREAM_PROPRIO = 6


def participant_rng(seed: int, profile: str, stream: int) -> np.random.Generator:
    """The independent random stream ``stream`` of participant (``seed``, ``profile``)."""
    if not 0 <= int(seed) < 2**32:
        raise ValueError(f"seed: must be in [0, 2**32), got {seed}")
    ss = np.random.SeedSequence([int(seed), zlib.crc32(profile.encode())], spawn_key=(stream,))
    return np.random.default_rng(ss)


@dataclass(frozen=True, slots=True)
class Muscle:
    """A realised muscle group: sign +1 flexor, -1 extensor; SI units."""

    sign: float
    f_max_n: float
    l_opt_m: float
    r_m: float
    lambda0: float
    v_max_m_s: float

    def lam(self, q_rad: float) -> float:
        """Normalised fibre length at joint angle ``q_rad``."""
        return self.lambda0 - self.sign * self.r_m * q_rad / self.l_opt_m

    def v_norm(self, omega_rad_s: float) -> float:
        """Normalised fibre velocity (< 0 shortening) at joint velocity ``omega_rad_s``."""
        return -self.sign * self.r_m * omega_rad_s / self.v_max_m_s


@dataclass(frozen=True, slots=True)
class Individual:
    """A realised virtual participant (true body, internal model, neural and sensor values).

    ``model_*`` is what the participant's nervous system believes about its
    wrist (the feedforward inverse model): the truth times per-seed errors.
    """

    profile: str
    seed: int
    angle_source: str
    inertia_kg_m2: float
    stiffness_nm_rad: float
    damping_nm_s_rad: float
    neutral_rad: float
    flexion_limit_rad: float
    extension_limit_rad: float
    limit_stiffness_nm_rad: float
    flexor: Muscle
    extensor: Muscle
    tau_act_s: float
    tau_deact_s: float
    srs_gamma: float
    srs_range: float
    srs_tau_s: float
    urd_omega_rad_s: float
    urd_zeta: float
    model_inertia_kg_m2: float
    model_stiffness_nm_rad: float
    model_damping_nm_s_rad: float
    model_flexor: Muscle
    model_extensor: Muscle
    feedback_delay_s: float
    feedforward_lead_s: float
    k_fb_nm_rad: float
    k_fb_cocontraction_nm_rad: float
    b_fb_nm_s_rad: float
    proprioceptive_noise_rad: float
    sdn_fraction: float
    noise_floor: float
    noise_tau_s: float
    coupling: float
    max_drive: float
    urd_cocontraction_per_rad: float
    follow: FollowSpec
    lag_mean_s: float
    mocap_fs_hz: float
    mocap_noise_rad: float
    urd_leak: float
    emg: SyntheticEmgConfig

    def describe(self) -> dict[str, Any]:
        """JSON-able realised parameters (stored in a dataset's meta)."""
        out = asdict(self)
        out["follow"] = self.follow.model_dump(mode="json")
        out["emg"] = self.emg.model_dump(mode="json")
        return out


def _muscle(spec: MuscleSpec, sign: float, f: float, r: float, lo: float, dl: float) -> Muscle:
    l_opt = spec.l_opt_m * lo
    return Muscle(
        sign=sign,
        f_max_n=spec.f_max_n * f,
        l_opt_m=l_opt,
        r_m=spec.moment_arm_m * r,
        lambda0=spec.lambda0 + dl,
        v_max_m_s=spec.v_max_lopt_s * l_opt,
    )


def _believed(m: Muscle, rng: np.random.Generator, sd: float) -> Muscle:
    f, r = np.exp(sd * rng.standard_normal(2))
    return Muscle(m.sign, m.f_max_n * float(f), m.l_opt_m, m.r_m * float(r), m.lambda0, m.v_max_m_s)


def make_individual(profile: ParticipantProfile, seed: int) -> Individual:
    """Draw participant ``seed`` from ``profile`` (deterministic)."""
    rng = participant_rng(seed, profile.name, STREAM_INDIVIDUAL)
    v, w, n = profile.variation, profile.wrist, profile.neural

    def logn(sd: float, size: int | None = None) -> Any:
        return np.exp(sd * rng.standard_normal(size))

    inertia = float(rng.uniform(*v.inertia_range_kg_m2))
    k_pass, b_pass = (float(x) for x in logn(v.passive_sd, 2))
    fl = _muscle(
        w.flexor,
        1.0,
        float(logn(v.f_max_sd)),
        float(logn(v.moment_arm_sd)),
        float(logn(v.l_opt_sd)),
        float(v.lambda0_sd * rng.standard_normal()),
    )
    ex = _muscle(
        w.extensor,
        -1.0,
        float(logn(v.f_max_sd)),
        float(logn(v.moment_arm_sd)),
        float(logn(v.l_opt_sd)),
        float(v.lambda0_sd * rng.standard_normal()),
    )
    sdn = n.sdn_fraction * float(logn(v.sdn_sd))
    lag = float(
        np.clip(
            profile.follow.lag_mean_s + v.lag_mean_sd_s * rng.standard_normal(),
            *profile.follow.lag_range_s,
        )
    )
    mocap_noise = math.radians(float(rng.uniform(*profile.mocap.noise_range_deg)))
    leak = float(rng.uniform(*profile.mocap.urd_leak_range))
    e = profile.emg
    emg = SyntheticEmgConfig(
        fs_hz=e.fs_hz,
        gain=e.gain_counts * float(logn(v.emg_gain_sd)),
        noise_floor=e.noise_floor_counts,
        signal_noise=e.signal_noise,
        crosstalk=float(np.clip(e.crosstalk + v.crosstalk_sd * rng.standard_normal(), 0.0, 0.9)),
    )
    # The internal model: the truth seen through per-seed errors (drawn last, so the
    # body of a participant does not depend on internal_model_sd).
    sd = n.internal_model_sd
    i_m, k_m, b_m = (float(x) for x in logn(sd, 3))
    model_fl, model_ex = _believed(fl, rng, sd), _believed(ex, rng, sd)
    return Individual(
        profile=profile.name,
        seed=int(seed),
        angle_source=profile.angle_source,
        inertia_kg_m2=inertia,
        stiffness_nm_rad=w.stiffness_nm_rad * k_pass,
        damping_nm_s_rad=w.damping_nm_s_rad * b_pass,
        neutral_rad=w.neutral_rad,
        flexion_limit_rad=w.flexion_limit_rad,
        extension_limit_rad=w.extension_limit_rad,
        limit_stiffness_nm_rad=w.limit_stiffness_nm_rad,
        flexor=fl,
        extensor=ex,
        tau_act_s=w.tau_act_s,
        tau_deact_s=w.tau_deact_s,
        srs_gamma=w.srs_gamma,
        srs_range=w.srs_range,
        srs_tau_s=w.srs_tau_s,
        urd_omega_rad_s=2.0 * math.pi * w.urd_natural_hz,
        urd_zeta=w.urd_damping_ratio,
        model_inertia_kg_m2=inertia * i_m,
        model_stiffness_nm_rad=w.stiffness_nm_rad * k_pass * k_m,
        model_damping_nm_s_rad=w.damping_nm_s_rad * b_pass * b_m,
        model_flexor=model_fl,
        model_extensor=model_ex,
        feedback_delay_s=n.feedback_delay_s,
        feedforward_lead_s=n.feedforward_lead_s,
        k_fb_nm_rad=n.k_fb_nm_rad,
        k_fb_cocontraction_nm_rad=n.k_fb_cocontraction_nm_rad,
        b_fb_nm_s_rad=n.b_fb_nm_s_rad,
        proprioceptive_noise_rad=n.proprioceptive_noise_rad,
        sdn_fraction=sdn,
        noise_floor=n.noise_floor,
        noise_tau_s=n.noise_tau_s,
        coupling=n.coupling,
        max_drive=n.max_drive,
        urd_cocontraction_per_rad=n.urd_cocontraction_per_rad,
        follow=profile.follow,
        lag_mean_s=lag,
        mocap_fs_hz=profile.mocap.fs_hz,
        mocap_noise_rad=mocap_noise,
        urd_leak=leak,
        emg=emg,
    )


def with_electrodes(ind: Individual, extensor: int, flexor: int) -> Individual:
    """``ind`` with the electrodes over its extensor and flexor on the 0-based EMG
    channels ``extensor`` and ``flexor`` (the armband put on as a protocol's map says).
    Raises ValueError (from SyntheticEmgConfig) naming ``source_channels`` when a
    channel is out of range or both are the same."""
    emg = {**ind.emg.model_dump(), "source_channels": (extensor, flexor)}
    return replace(ind, emg=SyntheticEmgConfig.model_validate(emg))
