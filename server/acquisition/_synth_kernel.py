"""Compiled per-chunk arithmetic of the EMG synthesiser (numba).

A live chunk has 1-4 samples: numpy's per-call overhead (a dozen tiny array
operations, ``scipy.signal.sosfilt``'s validation and axis moves) was ~90 % of
the synthesiser's cost. These kernels do the element-wise work in one pass each
and reproduce today's arithmetic operation for operation (the same products in
the same order, no fused multiply-add: numba compiles without fastmath), so the
samples are bit for bit those of the numpy version (tested against it).

The two source-to-channel sums stay numpy matmuls in ``_synth_model``: BLAS may
sum (and fuse) in another order than a hand loop, and int8 rounding would turn
such last-bit differences into rare count flips. The fused read of a two-source
stream (``tick_emg_into``, for ``_synth_stream.TickEmgSynth``) computes them as one fused
multiply-add per entry (``mix_two``) only in an order measured at run time to equal
numpy's matmul for that chunk size.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@numba.njit(cache=True)
def squared_drives(d: np.ndarray) -> np.ndarray:
    """``d * d`` (n, ns) for drives ``d`` (n, ns), raising ValueError unless every
    value is finite and in [0, 1] (a NaN fails both comparisons)."""
    n, ns = d.shape
    dd = np.empty((n, ns))
    for i in range(n):
        for j in range(ns):
            v = d[i, j]
            if not (v >= 0.0 and v <= 1.0):
                raise ValueError("drives: values must be finite and in [0, 1]")
            dd[i, j] = v * v
    return dd


@numba.njit(cache=True)
def carrier_products(
    d: np.ndarray, z: np.ndarray, sos: np.ndarray, zi: np.ndarray, scale: float, gain: float
) -> tuple[np.ndarray, np.ndarray]:
    """Band-limited carriers times drives: ``(p (n, ns), zi_out (n_sections, 2, ns))``.

    The carrier of source j is ``z[:, j]`` (the first ns columns of the chunk's
    white noise z (n, >= ns)) through the SOS cascade ``sos`` (n_sections, 6)
    from state ``zi`` (n_sections, 2, ns) (not modified), direct form II
    transposed as in ``scipy.signal.sosfilt``, times ``scale``; ``p = (gain * d)
    * carrier`` as numpy evaluates ``gain * d * carrier``.
    """
    n, ns = d.shape
    n_sec = sos.shape[0]
    zo = np.empty((n_sec, 2, ns))
    for s in range(n_sec):
        for j in range(ns):
            zo[s, 0, j] = zi[s, 0, j]
            zo[s, 1, j] = zi[s, 1, j]
    p = np.empty((n, ns))
    for j in range(ns):
        for i in range(n):
            v = z[i, j]
            for s in range(n_sec):
                y = sos[s, 0] * v + zo[s, 0, j]
                zo[s, 0, j] = sos[s, 1] * v - sos[s, 4] * y + zo[s, 1, j]
                zo[s, 1, j] = sos[s, 2] * v - sos[s, 5] * y
                v = y
            p[i, j] = (gain * d[i, j]) * (v * scale)
    return p, zo


@numba.njit(cache=True)
def add_noise_and_quantize(
    x: np.ndarray,
    dd_mix2: np.ndarray,
    z: np.ndarray,
    ns: int,
    gain: float,
    signal_noise: float,
    noise_floor: float,
    quantize: bool,
    lo: float,
    hi: float,
) -> None:
    """In place on ``x`` (n, nc), the mixed signal: add the signal-dependent noise
    ``(signal_noise * gain * sqrt(dd_mix2)) * z[:, ns:ns+nc]`` and the floor
    ``noise_floor * z[:, ns+nc:]``, then (``quantize``) round half to even and
    clip to [lo, hi], in the order the numpy version does it."""
    n, nc = x.shape
    for i in range(n):
        for k in range(nc):
            envelope = gain * np.sqrt(dd_mix2[i, k])
            v = x[i, k] + (signal_noise * envelope) * z[i, ns + k]
            v = v + noise_floor * z[i, ns + nc + k]
            if quantize:
                v = np.rint(v)
                if v < lo:
                    v = lo
                elif v > hi:
                    v = hi
            x[i, k] = v


@intrinsic
def _fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a * b + c rounded once (LLVM's fma: the hardware instruction, or libm's exact one)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()] * 3)
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.fma.f64")  # type: ignore[no-untyped-call]
        return builder.call(fn, args)

    return sig, codegen


@numba.njit(cache=True)
def mix_two(p: np.ndarray, mix: np.ndarray, form: int) -> np.ndarray:
    """``p @ mix`` for p (n, 2), mix (2, nc) as one fused multiply-add per entry:
    form 0 ``fma(p1, m1, p0 * m0)``, form 1 ``fma(p0, m0, p1 * m1)``. These are the
    two orders a BLAS kernel uses for an inner dimension of 2; which one numpy's
    matmul takes for a given n is measured at run time (``_synth_stream``), never
    assumed."""
    n = p.shape[0]
    nc = mix.shape[1]
    x = np.empty((n, nc))
    for i in range(n):
        a, b = p[i, 0], p[i, 1]
        for k in range(nc):
            if form == 0:
                x[i, k] = _fma(b, mix[1, k], a * mix[0, k])  # type: ignore[call-arg]
            else:
                x[i, k] = _fma(a, mix[0, k], b * mix[1, k])  # type: ignore[call-arg]
    return x


# Slots of the fused read's packed arguments (``tick_emg_into``): floats F, counters C.
F_T0, F_FS, F_FS_DT, F_SCALE, F_GAIN, F_SIG_NOISE, F_FLOOR, F_LO, F_HI = range(9)
N_F = 9
C_J, C_K0, C_NDRIVES, C_ZPOS, C_PACKET, C_QUANT, C_STARTED, C_OUT = range(8)
N_C = 8
TICK_START, TICK_NORMALS, TICK_UNFUSED, TICK_ROOM = 1, 2, 3, 4


@numba.njit(cache=True)
def tick_drives(
    j0: int, n: int, fs_hz: float, fs_dt: float, t0_s: float, k0: int,
    drives: np.ndarray, n_drives: int,
) -> tuple[np.ndarray, np.ndarray, int]:  # fmt: skip
    """The EMG samples ``j0 .. j0 + n - 1`` of drives given per tick of ``dt``: their
    times [s] (n,), the drives (n, 2) of the tick nearest to each (``drives`` holds
    ticks ``k0 ..`` in its first ``n_drives`` rows) and how many leading ticks no later
    sample needs; those rows are dropped from ``drives`` in place. Per element:
    t = t0 + j / fs, tick = rint(j / (fs dt)) - k0, clipped to the rows."""
    t = np.empty(n)
    out = np.empty((n, 2))
    k = 0
    for i in range(n):
        j = j0 + i
        t[i] = t0_s + j / fs_hz
        k = int(np.rint(j / fs_dt)) - k0
        if k < 0:
            k = 0
        if k > n_drives - 1:
            k = n_drives - 1
        out[i, 0], out[i, 1] = drives[k, 0], drives[k, 1]
    for r in range(n_drives - k):
        drives[r, 0], drives[r, 1] = drives[k + r, 0], drives[k + r, 1]
    return t, out, k


@numba.njit(cache=True, nogil=True)
def tick_emg_pending(C: np.ndarray) -> int:
    """Drives (rows of the caller's buffer) not consumed yet, for a compiled caller of
    ``tick_emg_into`` that appends drives before the EMG (counters ``C``)."""
    return int(C[C_NDRIVES])


@numba.njit(cache=True, nogil=True)
def tick_emg_set_pending(C: np.ndarray, n: int) -> None:
    """Set the drives not consumed yet to ``n`` (after appending to the buffer)."""
    C[C_NDRIVES] = n


@numba.njit(cache=True, nogil=True)
def tick_emg_out(C: np.ndarray) -> int:
    """The next free row of the output blocks: the ``n`` samples a ``tick_emg_into``
    returning ``n`` just wrote are rows ``tick_emg_out(C) - n ..`` (counters ``C``)."""
    return int(C[C_OUT])


@numba.njit(cache=True, nogil=True)
def tick_emg_into(
    now_s: float, F: np.ndarray, C: np.ndarray, drives: np.ndarray, z: np.ndarray,
    sos: np.ndarray, zi: np.ndarray, mix: np.ndarray, mix2: np.ndarray, forms: np.ndarray,
    tout: np.ndarray, xout: np.ndarray,
) -> int:  # fmt: skip
    """One read of a two-source stream whose drives come per tick, in one call: the
    samples due by ``now_s`` in whole packets go to rows ``C[C_OUT] ..`` of the output
    blocks ``tout`` (cap,) [s] and ``xout`` (cap, nc) [counts]; returns how many (>= 0),
    and ``C[C_OUT]`` moves past them (the caller hands out those rows, never rewritten).

    ``tick_drives``, the drives check (``squared_drives``), ``carrier_products`` (its
    state ``zi`` then updated in place), the two mixing sums (``mix_two`` in the form
    ``forms[n]``) and ``add_noise_and_quantize``, on the chunk's normals taken from the
    pre-drawn block ``z`` (flat, from ``C[C_ZPOS]``: the numbers ``standard_normal((n,
    m))`` would give). Returns minus a status before touching anything when Python must
    act first: ``TICK_START`` (the synthesiser's warm-up has not been drawn),
    ``TICK_NORMALS`` (the block is short), ``TICK_UNFUSED`` (``forms[n]`` < 0: no
    verified form for n), ``TICK_ROOM`` (the output blocks are full)."""
    fs = F[F_FS]
    n_due = int(np.floor((now_s - F[F_T0]) * fs + 1e-9)) + 1
    ps = C[C_PACKET]
    n = ((n_due - C[C_J]) // ps) * ps
    nc = mix.shape[1]
    if n <= 0:
        return 0
    if C[C_STARTED] == 0:
        return -TICK_START
    m = 2 + 2 * nc
    if C[C_ZPOS] + n * m > z.shape[0]:
        return -TICK_NORMALS
    if n >= forms.shape[0] or forms[n] < 0:
        return -TICK_UNFUSED
    o = C[C_OUT]
    if o + n > tout.shape[0]:
        return -TICK_ROOM
    t, d, keep = tick_drives(C[C_J], n, fs, F[F_FS_DT], F[F_T0], C[C_K0], drives, C[C_NDRIVES])
    C[C_J] += n
    C[C_K0] += keep
    C[C_NDRIVES] -= keep
    dd = squared_drives(d)
    z0 = C[C_ZPOS]
    zc = z[z0 : z0 + n * m].reshape((n, m))
    C[C_ZPOS] = z0 + n * m
    p, zo = carrier_products(d, zc, sos, zi, F[F_SCALE], F[F_GAIN])
    zi[:] = zo
    form = forms[n]
    x = mix_two(p, mix, form)
    add_noise_and_quantize(
        x, mix_two(dd, mix2, form), zc, 2, F[F_GAIN], F[F_SIG_NOISE], F[F_FLOOR],
        C[C_QUANT] != 0, F[F_LO], F[F_HI],
    )  # fmt: skip
    for i in range(n):
        tout[o + i] = t[i]
        for k in range(nc):
            xout[o + i, k] = x[i, k]
    C[C_OUT] = o + n
    return int(n)
