"""SPARC: spectral arc length smoothness of a speed profile (Balasubramanian et al. 2015).

Implemented from the definition in Balasubramanian, Melendez-Calderon, Roby-Brami &
Burdet (2015), "On the analysis of movement smoothness", J NeuroEng Rehabil 12:112,
with the parameters of the authors' reference (padlevel=4, fc=10 Hz, amp_th=0.05):

1. zero-pad the speed to nfft = 2**(ceil(log2 N) + padlevel) samples and take the
   magnitude of its DFT at f_k = k fs / nfft, normalised by the maximum magnitude;
2. keep the bins with f <= fc, and of these the contiguous band from the first to
   the last bin whose normalised magnitude is >= amp_th;
3. SPARC = - sum over the band of sqrt((df / (f_last - f_first))**2 + dM**2).

SPARC is <= 0; smoother movements have values closer to 0 (a single bell-shaped
speed profile gives about -1.4). It is invariant to the amplitude and the duration
of the movement.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike

from ._errors import MeasureUndefinedWarning, MetricsInputError
from ._validate import as_finite_1d, positive_finite


def sparc(
    speed: ArrayLike,
    fs_hz: float,
    padlevel: int = 4,
    fc_hz: float = 10.0,
    amp_th: float = 0.05,
) -> float:
    """Spectral arc length of a speed profile.

    Args:
        speed: speed samples |dq/dt| (any unit; SPARC is amplitude invariant), shape (n,),
            n >= 2, uniformly sampled. Pass the speed, not the signed velocity.
        fs_hz: sampling rate [Hz].
        padlevel: extra powers of two of zero padding (>= 0).
        fc_hz: upper cut-off of the spectrum considered [Hz].
        amp_th: normalised magnitude threshold that bounds the band, in [0, 1]. 0 applies
            no threshold (the band is every bin up to fc_hz), as the authors' code allows.

    Returns:
        SPARC (dimensionless, <= 0). NaN with a `MeasureUndefinedWarning` when the speed
        is zero everywhere (no spectrum to normalise) or when the band holds a single
        frequency bin (fc_hz below the frequency step fs/nfft).

    Raises:
        MetricsInputError: bad shape, non-finite samples or parameters.
    """
    v = as_finite_1d(speed, "speed", min_len=2)
    fs = positive_finite(fs_hz, "fs_hz")
    fc = positive_finite(fc_hz, "fc_hz")
    if isinstance(padlevel, bool) or int(padlevel) != padlevel or padlevel < 0:
        raise MetricsInputError(f"padlevel: must be an integer >= 0, got {padlevel!r}")
    th = float(amp_th)
    if not (0.0 <= th <= 1.0):
        raise MetricsInputError(f"amp_th: must lie in [0, 1], got {amp_th!r}")

    n = v.shape[0]
    # ceil(log2(n)) computed exactly in integers.
    nfft = 1 << ((n - 1).bit_length() + int(padlevel))
    mag = np.abs(np.fft.fft(v, nfft))
    peak = float(mag.max())
    if peak == 0.0:
        warnings.warn(
            "sparc: the speed profile is zero everywhere (no movement), so its spectrum "
            "cannot be normalised and SPARC is undefined; returning NaN",
            MeasureUndefinedWarning,
            stacklevel=2,
        )
        return float("nan")
    mag /= peak
    freq = np.arange(nfft, dtype=np.float64) * (fs / nfft)

    low = freq <= fc
    f_sel = freq[low]
    m_sel = mag[low]
    above = np.flatnonzero(m_sel >= th)
    # The DC bin of a non-negative speed is the maximum, so `above` is never empty
    # for a speed; a signed input may have its peak above fc, hence the guard.
    if above.size == 0:
        warnings.warn(
            f"sparc: no frequency bin at or below fc_hz={fc} reaches amp_th={th}; "
            "SPARC is undefined; returning NaN (was a signed velocity passed?)",
            MeasureUndefinedWarning,
            stacklevel=2,
        )
        return float("nan")
    f_band = f_sel[above[0] : above[-1] + 1]
    m_band = m_sel[above[0] : above[-1] + 1]
    width = f_band[-1] - f_band[0]
    if width <= 0.0:
        warnings.warn(
            f"sparc: the band holds a single frequency bin (step fs/nfft = {fs / nfft:g} Hz, "
            f"fc_hz = {fc:g} Hz), so the normalised arc length is undefined; returning NaN",
            MeasureUndefinedWarning,
            stacklevel=2,
        )
        return float("nan")
    arc = np.sqrt((np.diff(f_band) / width) ** 2 + np.diff(m_band) ** 2)
    return -float(arc.sum())
