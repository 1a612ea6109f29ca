"""``_fused_read.pack_read_state``: the fused read's never-replaced arrays live in two
packed vectors, and every owner keeps a view of its own part, so that the kernel's
views (``_views``) and the Python paths work on the same memory. (That the fused read
gives the reference path's numbers is ``tests/runtime/test_frontend_fused.py``.)"""

from __future__ import annotations

import itertools

import numpy as np

from server.participants import VirtualParticipantSource, get_profile, make_individual
from server.participants import _reach_kernel as rk
from server.participants._fused_read import _views


def _started(seed: int = 3) -> VirtualParticipantSource:
    clock = [0.0]
    ind = make_individual(get_profile("able"), seed)
    src = VirtualParticipantSource(ind, lambda: (0.0, 0.3), clock=lambda: clock[0])
    src.start()
    return src


def _owned(src: VirtualParticipantSource) -> dict[str, np.ndarray]:
    p = src.policy
    S, bring, P, _ = src._body.kernel_arrays()
    F, C, _, _, _, mix, mix2, forms = src._emg.kernel_args()[:8]
    return {
        "V": src._V, "SP": p.SP, "PS": p.PS, "S": S, "P": P, "F": F, "bring": bring,
        "mring": src._mring, "mix": mix, "mix2": mix2, "cnt": src._cnt, "PI": p.PI, "C": C,
        "forms": forms,
    }  # fmt: skip


def test_every_owner_holds_a_view_of_its_own_part() -> None:
    src = _started()
    owned = _owned(src)
    FA, IA = src._FA, src._IA
    views = dict(zip(owned, _views(FA, IA), strict=True))
    for name, a in owned.items():
        packed = IA if a.dtype == np.int64 else FA
        assert np.shares_memory(a, packed), name
        assert a.flags.c_contiguous, name
        v = views[name]
        assert v.shape == a.shape and v.dtype == a.dtype, name
        assert v.__array_interface__["data"][0] == a.__array_interface__["data"][0], name
    for (n1, a1), (n2, a2) in itertools.combinations(owned.items(), 2):
        assert not np.shares_memory(a1, a2), (n1, n2)


def test_packing_keeps_the_values() -> None:
    src = _started()
    ind = src.participant
    assert src._V[rk.V_T0] == 0.0 and src._V[rk.V_DT] == src.dt_s
    assert src._V[rk.V_MOCAP_SD] == ind.mocap_noise_rad
    assert src.true_angle == (src.start_rad, 0.0)  # the body's S, through its own view
    F = src._emg.kernel_args()[0]
    assert F.tolist() == _started()._emg.kernel_args()[0].tolist()
    assert float(F.max()) > 0.0  # gain, rails, rates: copied in, not left at zero


def test_the_compiled_read_advances_the_owners_arrays() -> None:
    clock = [0.0]
    ind = make_individual(get_profile("able"), 3)
    src = VirtualParticipantSource(ind, lambda: (0.0, 0.3), clock=lambda: clock[0])
    src.start()
    for k in range(1, 30):
        clock[0] = 0.016 * k
        src.read()
    assert int(src._cnt[rk.C_K]) == src._k > 400  # cnt is IA's view: the kernel wrote it
    assert src.true_angle[0] != src.start_rad  # the body moved, in FA's view
    assert src.measured_angle is not None
