"""The EMG of a source whose drives come per tick, one compiled call per read.

``synthesize_emg_stream`` is pure: per chunk it validates, draws its normals and
builds a new state, a dozen small steps that cost more than the arithmetic for the
engine's chunks of 2-4 samples. :class:`TickEmgSynth` is its mutable twin for a
source that owns its Generator (the virtual participant): the state lives in arrays
updated in place, the normals are drawn in blocks, and a read is one call of
``_synth_kernel.tick_emg_into`` (nearest-tick drives, check, carrier, mixing, noise),
written to preallocated output blocks whose rows are handed out as the chunk's arrays
(views, never written again: a full block is replaced by a new one, not reused).
The samples are the very ones of ``synthesize_emg_stream`` fed the same drives:

- the normals: numpy fills ``standard_normal(k)`` element by element, so a block
  holds the numbers the per-chunk ``standard_normal((n, m))`` draws would give, in
  order (the Generator runs ahead by at most one block, and is the source's own);
- the warm-up of ``initial_synth_state`` is drawn at the first chunk, before the
  first block, as the pure function draws it before the first chunk's normals;
- the two mixing sums: numpy's matmul (OpenBLAS) computes an inner dimension of 2 as
  one fused multiply-add in an order of its own, so a plain loop differs in the last
  bit. ``mixing_forms`` measures, on this machine, which of the two fused orders
  (``_synth_kernel.mix_two``) equals numpy's matmul for each chunk size; a size with
  none (another BLAS) and configs with other than two sources take the numpy path,
  with the same normals.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ._synth_kernel import (
    C_J,
    C_K0,
    C_NDRIVES,
    C_OUT,
    C_PACKET,
    C_QUANT,
    C_STARTED,
    C_ZPOS,
    F_FLOOR,
    F_FS,
    F_FS_DT,
    F_GAIN,
    F_HI,
    F_LO,
    F_SCALE,
    F_SIG_NOISE,
    F_T0,
    N_C,
    N_F,
    TICK_NORMALS,
    TICK_ROOM,
    TICK_START,
    mix_two,
    squared_drives,
    tick_drives,
    tick_emg_into,
)
from ._synth_model import (
    INT8_RAILS,
    SyntheticEmgConfig,
    SynthState,
    initial_synth_state,
    mix_chunk,
    synth_plan,
)

MAX_FUSED_SAMPLES = 16  # chunk sizes checked by mixing_forms (the engine's are 2-8)
BLOCK_CHUNKS = 256  # normals drawn per block: this many chunks of 4 samples
OUT_BLOCK = 4096  # samples per output block (about 20 s at 200 Hz)
_PROBE_ROUNDS = 64


@lru_cache(maxsize=32)
def _forms_for(mix_t_bytes: bytes, mix2_t_bytes: bytes, nc: int) -> tuple[int, ...]:
    mix_t = np.frombuffer(mix_t_bytes).reshape(nc, 2).T  # the plan's transposed layout
    mix2_t = np.frombuffer(mix2_t_bytes).reshape(nc, 2).T
    mix_c, mix2_c = np.ascontiguousarray(mix_t), np.ascontiguousarray(mix2_t)
    rng = np.random.default_rng(20261224)  # the probe's own numbers, no source's
    forms = [-1]
    for n in range(1, MAX_FUSED_SAMPLES + 1):
        found = -1
        for form in (0, 1):
            ok = True
            for _ in range(_PROBE_ROUNDS):
                p = rng.standard_normal((n, 2)) * rng.uniform(0.0, 200.0)
                dd = rng.uniform(0.0, 1.0, (n, 2)) ** 2
                if not (
                    np.array_equal(p @ mix_t, mix_two(p, mix_c, form))
                    and np.array_equal(dd @ mix2_t, mix_two(dd, mix2_c, form))
                ):
                    ok = False
                    break
            if ok:
                found = form
                break
        forms.append(found)
    return tuple(forms)


def mixing_forms(config: SyntheticEmgConfig) -> np.ndarray:
    """Per chunk size n (index 0 .. MAX_FUSED_SAMPLES): the ``mix_two`` form that gives
    numpy's matmul of the mixing bit for bit here (0 or 1), or -1 (none: numpy path).
    Measured once per process and crosstalk matrix; all -1 unless two sources."""
    plan = synth_plan(config)
    if config.n_sources != 2:
        return np.full(MAX_FUSED_SAMPLES + 1, -1, dtype=np.int64)
    mix = np.ascontiguousarray(plan.mix_t.T)  # M (nc, 2), C order
    mix2 = np.ascontiguousarray(plan.mix2_t.T)
    return np.array(_forms_for(mix.tobytes(), mix2.tobytes(), config.n_channels), np.int64)


class TickEmgSynth:
    """Raw EMG at ``config.fs_hz`` from drives (extensor, flexor) recorded every
    ``dt_s`` from ``t0_s``, delivered in packets of ``packet_samples`` (see module doc).

    ``read(now_s, drives, n_drives)`` -> ``(t (n,) [s], x (n, nc) [counts])``: the
    samples due by ``now_s``; ``drives`` (cap, 2) holds the ticks not yet consumed in
    its first ``n_drives`` rows, and the leading ones no later sample needs are dropped
    from it in place: ``n_drives`` tells how many are left, also after a read that
    raised (drives out of [0, 1]: dropped like those of a read that succeeded).

    The returned arrays are rows of the output blocks (views), never written again: they
    stay valid for as long as the caller keeps them. A source that calls
    ``tick_emg_into`` from a compiled read of its own passes :meth:`kernel_args` and
    gives the call's result to :meth:`take` (>= 0) or :meth:`handle` (< 0)."""

    def __init__(
        self,
        config: SyntheticEmgConfig,
        rng: np.random.Generator,
        *,
        t0_s: float,
        dt_s: float,
        packet_samples: int,
        forms: np.ndarray | None = None,
    ) -> None:
        if config.n_sources != 2:
            raise ValueError(f"config: needs 2 sources (extensor, flexor), got {config.n_sources}")
        self.config = config
        self._rng = rng
        self._plan = synth_plan(config)
        self._m = 2 + 2 * config.n_channels  # normals per sample
        fs = float(config.fs_hz)
        F = np.zeros(N_F)
        F[F_T0], F[F_FS], F[F_FS_DT] = t0_s, fs, fs * dt_s
        F[F_GAIN], F[F_SIG_NOISE], F[F_FLOOR] = config.gain, config.signal_noise, config.noise_floor
        F[F_LO], F[F_HI] = INT8_RAILS
        self._F = F
        self._C = np.zeros(N_C, dtype=np.int64)
        self._C[C_PACKET] = packet_samples
        self._C[C_QUANT] = int(config.quantize_int8)
        self._z = np.zeros(0)
        self._sos = np.zeros((0, 6))
        self._zi = np.zeros((0, 2, 2))
        self._mix = np.ascontiguousarray(self._plan.mix_t)
        self._mix2 = np.ascontiguousarray(self._plan.mix2_t)
        self._forms = mixing_forms(config) if forms is None else np.asarray(forms, np.int64)
        self._scale = 1.0
        self._tout = np.empty(0)  # output blocks, allocated at the first samples
        self._xout = np.empty((0, config.n_channels))
        self._o = 0  # == C[C_OUT]: the next row of the output blocks
        self._no_t = self._tout  # size 0: safe to share
        self._no_x = self._xout

    @property
    def state(self) -> SynthState | None:
        """The carrier filter state as ``synthesize_emg_stream`` would hold it (a copy),
        or None before the first sample."""
        if not self._C[C_STARTED]:
            return None
        return SynthState(self._sos, self._scale, self._zi.copy(), self._plan)

    def _start(self) -> None:
        s = initial_synth_state(self.config, self._rng)  # the warm-up draws
        self._sos, self._scale = s.sos, s.scale
        self._zi = np.array(s.zi, dtype=np.float64, order="C")
        self._F[F_SCALE] = s.scale
        self._C[C_STARTED] = 1

    def _refill(self, need: int) -> None:
        """Keep the unused normals and draw the next block after them."""
        pos = int(self._C[C_ZPOS])
        block = max(need, BLOCK_CHUNKS * 4 * self._m)
        self._z = np.concatenate([self._z[pos:], self._rng.standard_normal(block)])
        self._C[C_ZPOS] = 0

    @property
    def n_drives(self) -> int:
        """Rows of the caller's drives not consumed yet (after the last read)."""
        return int(self._C[C_NDRIVES])

    @n_drives.setter
    def n_drives(self, n: int) -> None:
        """For a caller that appends drives between compiled reads (``kernel_args``)."""
        self._C[C_NDRIVES] = n

    def place_state(self, F: np.ndarray, C: np.ndarray, mix: np.ndarray, mix2: np.ndarray,
                    forms: np.ndarray) -> None:  # fmt: skip
        """Keep the scalars F (N_F,), counters C (N_C,) and the mixing constants (shapes as
        in :meth:`kernel_args`) in the caller's arrays from now on (views of a caller's
        packed arrays: fewer arguments per compiled call); their values are copied in.
        Take :meth:`kernel_args` again after it."""
        F[:], C[:], mix[:], mix2[:], forms[:] = self._F, self._C, self._mix, self._mix2, self._forms
        self._F, self._C, self._mix, self._mix2, self._forms = F, C, mix, mix2, forms

    def kernel_args(
        self,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
               np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """(F, C, z, sos, zi, mix, mix2, forms, tout, xout): ``tick_emg_into``'s arguments
        but ``now_s`` and ``drives``, in its order. :meth:`handle` replaces some of them:
        take them again after it."""
        return (self._F, self._C, self._z, self._sos, self._zi, self._mix, self._mix2,
                self._forms, self._tout, self._xout)  # fmt: skip

    def read(
        self, now_s: float, drives: np.ndarray, n_drives: int
    ) -> tuple[np.ndarray, np.ndarray]:
        C = self._C
        C[C_NDRIVES] = n_drives
        F = self._F
        while True:
            r = tick_emg_into(
                now_s, F, C, drives, self._z, self._sos, self._zi,
                self._mix, self._mix2, self._forms, self._tout, self._xout,
            )  # fmt: skip
            if r >= 0:
                return self.take(r)
            out = self.handle(-r, now_s, drives)
            if out is not None:
                return out

    def take(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``n`` rows ``tick_emg_into`` just wrote: (t (n,) [s], x (n, nc) [counts])."""
        if not n:
            return self._no_t, self._no_x
        o = self._o
        self._o = o + n
        return self._tout[o : o + n], self._xout[o : o + n]

    def handle(
        self, status: int, now_s: float, drives: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Python's part of a ``tick_emg_into`` status (returned as ``-status``): None
        when the call is to be made again, or the read itself (``TICK_UNFUSED``: the
        numpy path)."""
        if status == TICK_START:
            self._start()
        elif status == TICK_NORMALS:
            self._refill(self._need(now_s))
        elif status == TICK_ROOM:
            self._new_blocks(self._n_new(now_s))
        else:
            return self._unfused(now_s, drives)
        return None

    def _new_blocks(self, n: int) -> None:
        """Fresh output blocks (the old ones stay with the rows handed out)."""
        size = max(n, OUT_BLOCK)
        self._tout = np.empty(size)
        self._xout = np.empty((size, self.config.n_channels))
        self._o = 0
        self._C[C_OUT] = 0

    def _n_new(self, now_s: float) -> int:
        F, C = self._F, self._C
        n_due = int(np.floor((now_s - F[F_T0]) * F[F_FS] + 1e-9)) + 1
        ps = int(C[C_PACKET])
        return ((n_due - int(C[C_J])) // ps) * ps

    def _need(self, now_s: float) -> int:
        return self._n_new(now_s) * self._m

    def _unfused(self, now_s: float, drives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A chunk size without a verified fused form: the same steps with numpy's
        matmuls (``mix_chunk``), on the same block of normals."""
        F, C = self._F, self._C
        n = self._n_new(now_s)
        t, d, keep = tick_drives(
            int(C[C_J]), n, F[F_FS], F[F_FS_DT], F[F_T0], int(C[C_K0]), drives,
            int(C[C_NDRIVES]),
        )  # fmt: skip
        C[C_J] += n
        C[C_K0] += keep
        C[C_NDRIVES] -= keep
        z0 = int(C[C_ZPOS])
        z = self._z[z0 : z0 + n * self._m].reshape(n, self._m)
        state = SynthState(self._sos, self._scale, self._zi, self._plan)
        x, zi = mix_chunk(d, squared_drives(d), z, self.config, state, self._plan)
        C[C_ZPOS] = z0 + n * self._m
        self._zi[:] = zi
        return t, x
