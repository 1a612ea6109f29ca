"""The payload base: who may see each field, the participant's view derived from
that marking alone, and the wire form (strict JSON).

The rules and how to add a field are in ``server.runtime.payloads`` (the public module).
"""

import enum
import typing
from typing import Annotated, Any, ClassVar

import msgspec


class Visibility(enum.Enum):
    """Who may receive a payload field."""

    PARTICIPANT = "participant"  # the participant's task page (and everyone else)
    STAFF = "staff"  # clinician and observers only


PARTICIPANT = Visibility.PARTICIPANT
STAFF = Visibility.STAFF

JsonDict = dict[str, Any]


def _holds_payload(hint: object) -> bool:
    if isinstance(hint, type):
        return issubclass(hint, Payload)
    return any(_holds_payload(arg) for arg in typing.get_args(hint))


def _marking(hint: object) -> Visibility | None:
    for meta in getattr(hint, "__metadata__", ()):
        if isinstance(meta, Visibility):
            return meta
    return None


class Payload(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of every live payload (see the module docstring)."""

    audience: ClassVar[Visibility] = PARTICIPANT
    participant_fields: ClassVar[tuple[str, ...]] = ()
    nested_fields: ClassVar[tuple[str, ...]] = ()  # participant fields that hold payloads

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # (msgspec sets __struct_fields__ only after this hook: read the annotations)
        hints = typing.get_type_hints(cls, include_extras=True)
        shown: list[str] = []
        for name, hint in hints.items():
            if typing.get_origin(hint) is ClassVar:
                continue
            mark = _marking(hint)
            if mark is None:
                raise TypeError(
                    f"{cls.__name__}.{name}: mark the field Annotated[..., PARTICIPANT] or "
                    "Annotated[..., STAFF] (who may see it)"
                )
            if mark is PARTICIPANT:
                shown.append(name)
        cls.participant_fields = tuple(shown)
        cls.nested_fields = tuple(n for n in shown if _holds_payload(hints[n]))

    def to_wire(self) -> JsonDict:
        """Everything, JSON-ready (clinician, observers)."""
        out: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        return out

    def participant(self) -> JsonDict | None:
        """The participant-visible fields (None: the participant gets nothing of it)."""
        if self.audience is not PARTICIPANT:
            return None
        # one conversion (numpy values as numbers); nested payloads below
        wire: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        out = {name: wire[name] for name in self.participant_fields}
        for name in self.nested_fields:
            out[name] = _shown(getattr(self, name))
        return out

    # Read access by wire name, for tools and tests (``frame["q_f_deg"]``).
    def __getitem__(self, key: str) -> Any:
        return self.to_wire()[key]

    def get(self, key: str, default: Any = None) -> Any:
        return self.to_wire().get(key, default)

    def keys(self) -> list[str]:
        return list(self.to_wire())


def _shown(value: object) -> object:
    if isinstance(value, Payload):
        return value.participant()
    if isinstance(value, list | tuple):
        return [_shown(v) for v in value]
    return msgspec.to_builtins(value, enc_hook=_enc_hook)


def participant_view(payload: Payload | None) -> JsonDict | None:
    """What the participant may receive of ``payload`` (None: nothing)."""
    return None if payload is None else payload.participant()


class Detailed(Payload, kw_only=True):
    """A payload whose ``detail`` mapping (staff only) is merged into the wire form."""

    detail: Annotated[JsonDict, STAFF] = {}

    def to_wire(self) -> JsonDict:
        out: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        detail = out.pop("detail", None) or {}
        return {**out, **{k: v for k, v in detail.items() if k not in out}}


# ----- JSON -----------------------------------------------------------------------------


def _enc_hook(obj: object) -> object:
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays
    if callable(tolist):
        return tolist()
    return str(obj)


_ENCODER = msgspec.json.Encoder(enc_hook=_enc_hook)


def encode_json(obj: object) -> bytes:
    """Strict JSON: payloads as ``to_wire``, non-finite floats as null, numpy as numbers."""
    if isinstance(obj, Payload):
        obj = obj.to_wire()
    return _ENCODER.encode(obj)
