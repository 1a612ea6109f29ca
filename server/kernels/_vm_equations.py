"""The shared equations recompiled with the branch-free math of ``_vmath``.

The model's equations exist once, as the ``register_jitable`` functions of
``server.mtu`` (and the kernels' ``init_state``). ``vm(fn)`` returns a copy of such a
function whose global ``math`` is ``VMATH`` (``exp``, ``log``, ``expm1``, ``sin``,
``cos`` from ``_vmath``; ``sqrt``, ``isfinite`` and the constants from ``math``), and
whose references to other functions of ``server`` are copied the same way
(recursively; a referenced module such as ``server.mtu.equations`` is replaced by a
module of copies). The code objects are the originals: only the names ``math.exp``
and friends resolve to other functions. So the lock-step kernel (``_lockstep``) runs
the same equations, in the same order, as ``step_m``; only the transcendental
functions differ (a few 1e-16 relative, tests/kernels/test_vmath.py).

Limits: a copy sees the globals as they were when it was made (module constants
are constants anyway); functions reached through attributes of objects other than
modules are not copied (none of the equations does that).
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from typing import Any

from numba.extending import register_jitable

from . import _vmath

VMATH = types.ModuleType("server.kernels.vmath_namespace")
VMATH.__dict__.update(
    {
        "exp": _vmath.vexp,
        "expm1": _vmath.vexpm1,
        "log": _vmath.vlog,
        "sin": _vmath.vsin,
        "cos": _vmath.vcos,
        "sqrt": math.sqrt,  # a vector instruction already (llvm.sqrt)
        "isfinite": math.isfinite,
        "inf": math.inf,
        "nan": math.nan,
        "pi": math.pi,
    }
)
_MATH_USED = {"exp", "expm1", "log", "sin", "cos", "sqrt", "isfinite", "inf", "nan", "pi"}

_memo: dict[tuple[int, bool], Any] = {}


def _is_ours(obj: object) -> bool:
    return str(getattr(obj, "__module__", "") or getattr(obj, "__name__", "")).startswith("server.")


def _module_copy(mod: types.ModuleType, inline: bool) -> types.ModuleType:
    key = (id(mod), inline)
    if key in _memo:
        return _memo[key]
    out = types.ModuleType(mod.__name__ + "[vmath]")
    _memo[key] = out
    for name, obj in vars(mod).items():
        if isinstance(obj, types.FunctionType) and _is_ours(obj):
            out.__dict__[name] = vm(obj, inline)
        else:
            out.__dict__[name] = obj
    return out


def _names(code: types.CodeType) -> set[str]:
    out = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            out |= _names(c)
    return out


def vm(fn: Callable[..., Any], inline: bool = False) -> Callable[..., Any]:
    """A ``register_jitable`` copy of ``fn`` (a plain function, or the ``py_func`` of an
    ``njit`` dispatcher) that uses ``VMATH`` for ``math``; memoised per flavour.

    ``inline=True``: the copy and every function it reaches are inlined into the
    caller's numba IR (``inline="always"``), so that a loop over lanes that calls it
    is one body without calls: LLVM's inliner declines the larger equations, and a
    call in a loop body stops its vectorisation. Costs compile time: use it only for
    what the vectorised loops call."""
    py = getattr(fn, "py_func", fn)
    key = (id(py), inline)
    if key in _memo:
        return _memo[key]
    if not isinstance(py, types.FunctionType):
        raise TypeError(f"vm: {fn!r} is not a Python function")
    g = dict(py.__globals__)
    clone = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    clone.__qualname__ = py.__qualname__ + ("[vmath-inline]" if inline else "[vmath]")
    clone.__doc__ = py.__doc__
    _memo[key] = clone  # before the recursion: functions may refer to each other
    for name in _names(py.__code__):
        obj = g.get(name)
        if obj is math:
            missing = {n for n in _names(py.__code__) if n in dir(math)} - _MATH_USED
            if missing:
                raise TypeError(f"vm: {py.__qualname__} uses math.{sorted(missing)}")
            g[name] = VMATH
        elif isinstance(obj, types.ModuleType) and obj.__name__.startswith("server."):
            g[name] = _module_copy(obj, inline)
        elif _is_ours(obj) and isinstance(getattr(obj, "py_func", obj), types.FunctionType):
            g[name] = vm(obj, inline)
    out = register_jitable(inline="always")(clone) if inline else register_jitable(clone)
    _memo[key] = out
    return out
