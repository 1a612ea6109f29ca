"""Protocol settings by dotted key path: parsing, checking against the schema, applying.

A key names a setting of the resolved protocol document (``Protocol.resolved()``):
``screen.px_per_deg``, ``task.dwell_s``, ``training.m.max_evaluations``,
``blocks.2.force_field.magnitude_percent``. A ``*`` part stands for every element of
a list that has the rest of the path: ``blocks.*.force_field.magnitude_percent`` is
the force field's scale of every force-field block (the others have no field).

Keys are checked against the schema (the protocol models' fields), not against the
values present, so a key is refused by name, with the fields it could have meant,
before anything runs; values are checked by validating the whole protocol.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

from server.protocol import Protocol


class UnknownKeyError(ValueError):
    """A dotted key names no protocol setting (the message names it and the choices)."""


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation can hold (through Optional, list, dict, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin is None:
        return []
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out += _models_in(arg)
    return out


def _is_sequence(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (list, tuple):
        return True
    if origin in (typing.Union, types.UnionType, typing.Annotated):
        return any(_is_sequence(a) for a in typing.get_args(annotation))
    return False


def _is_mapping(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (dict, Mapping):
        return True
    if origin in (typing.Union, types.UnionType, typing.Annotated):
        return any(_is_mapping(a) for a in typing.get_args(annotation))
    return False


def check_key(key: str) -> tuple[str, ...]:
    """The parts of ``key`` if it names a protocol setting, else UnknownKeyError."""
    parts = tuple(key.split("."))
    if not key or any(not p for p in parts):
        raise UnknownKeyError(f"{key!r}: not a dotted key path (e.g. screen.px_per_deg)")
    models: list[type[BaseModel]] = [Protocol]
    i = 0
    while i < len(parts):
        part = parts[i]
        fields = {name: f for m in models for name, f in m.model_fields.items()}
        if part not in fields:
            where = ".".join(parts[:i]) or "the protocol"
            raise UnknownKeyError(
                f"unknown protocol key {key!r}: {where} has no {part!r}"
                f" (it has: {', '.join(sorted(fields))})"
            )
        ann = fields[part].annotation
        i += 1
        if i < len(parts) and (_is_sequence(ann) or _is_mapping(ann)):
            nxt = parts[i]
            if _is_sequence(ann) and not (nxt == "*" or nxt.isdigit()):
                raise UnknownKeyError(
                    f"unknown protocol key {key!r}: {'.'.join(parts[:i])} is a list;"
                    " the next part is an index or *"
                )
            i += 1  # the index, or the mapping's key (checked on the document)
        models = _models_in(ann)
        if i < len(parts) and not models:
            raise UnknownKeyError(
                f"unknown protocol key {key!r}: {'.'.join(parts[:i])} is a value, not a table"
            )
    return parts


def _set(node: Any, parts: tuple[str, ...], value: Any, key: str) -> int:
    """Set ``parts`` under ``node`` to ``value``; returns how many places were set."""
    head, rest = parts[0], parts[1:]
    if isinstance(node, list):
        if head == "*":
            if not rest:
                raise UnknownKeyError(f"protocol key {key!r}: * must be followed by a field")
            return sum(_set(x, rest, value, key) for x in node)
        idx = int(head)
        if not 0 <= idx < len(node):
            raise UnknownKeyError(f"protocol key {key!r}: index {idx} outside 0..{len(node) - 1}")
        if not rest:
            node[idx] = value
            return 1
        return _set(node[idx], rest, value, key)
    if not isinstance(node, dict):
        return 0  # e.g. a block without a force field under *
    if not rest:
        node[head] = value
        return 1
    child = node.get(head)
    if child is None:
        return 0
    return _set(child, rest, value, key)


def apply_overrides(doc: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``doc`` (a resolved protocol, changed in place and returned) with each dotted
    key set to its value. A key that sets nothing (e.g. a field under ``*`` when no
    block has a field) is refused, so a sweep never runs a setting that did not apply."""
    for key, value in overrides.items():
        parts = check_key(key)
        if _set(doc, parts, value, key) == 0:
            raise UnknownKeyError(f"protocol key {key!r}: no such setting in this protocol")
    return doc
