"""EMG features (DESIGN §3.1): band-pass, full-wave rectification, moving-window RMS,
normalisation, channel selection and signal-quality handling.

Pure numerical core: state goes in and comes out explicitly. Typical live use::

    q = QualityState.initial(QualityConfig(fs_hz=200), 8)
    f = FeatureState.initial(FeatureConfig(fs_hz=200), 8)
    clean, q = check_quality(chunk.t_s, chunk.samples, q)
    rows, t_s, f = features_stream(clean.samples, f, t_s=clean.t_s)
    u = normalizer.apply(rows)[:, [ext - 1, flex - 1]]  # the protocol's [channels], 1-based

``LivePipeline(q, f).process(t_s, samples)`` is the same chain with its states kept
between reads (one compiled call per clean chunk; the runtime's front end uses it).
"""

from ._bandpass import NYQUIST_FRACTION, BandpassDesign, design_bandpass
from ._batch import features_batch
from ._config import FeatureConfig
from ._errors import BandClampWarning, FeatureInputError
from ._kernel import LIVE_NOT_CLEAN, LIVE_TOO_LONG, live_step, live_views
from ._live import LivePipeline
from ._normalize import (
    DEFAULT_FLOOR,
    Normalizer,
    channels_from_one_based,
    select_channels,
)
from ._quality import (
    FLAG_AFTER_GAP,
    FLAG_BACKWARDS,
    FLAG_FILLED,
    FLAG_NAN,
    FLAG_SATURATED,
    QualityConfig,
    QualityReport,
    QualityResult,
    QualityState,
    check_quality,
)
from ._stream import FeatureState, features_stream

__all__ = [
    "DEFAULT_FLOOR",
    "FLAG_AFTER_GAP",
    "FLAG_BACKWARDS",
    "FLAG_FILLED",
    "FLAG_NAN",
    "FLAG_SATURATED",
    "LIVE_NOT_CLEAN",
    "LIVE_TOO_LONG",
    "NYQUIST_FRACTION",
    "BandClampWarning",
    "BandpassDesign",
    "FeatureConfig",
    "FeatureInputError",
    "FeatureState",
    "LivePipeline",
    "Normalizer",
    "QualityConfig",
    "QualityReport",
    "QualityResult",
    "QualityState",
    "channels_from_one_based",
    "check_quality",
    "design_bandpass",
    "features_batch",
    "features_stream",
    "live_step",
    "live_views",
    "select_channels",
]
