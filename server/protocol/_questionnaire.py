"""Questionnaire schema (DESIGN §3.12), its loader and answer validation.

A questionnaire is a list of items shown in file order. A ``choice`` item has
two or more options, each with a stable ``id`` (stored as the answer, so that
analysis does not depend on the wording) and a ``label`` (shown). A ``text``
item takes free text up to ``max_length`` characters.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from ._base import StrictModel, field_error, read_toml, validate_file

ItemId = Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=32)]

# Key of answer errors that belong to no item (unknown item ids).
FORM_ERROR_KEY = "_form"


class ChoiceOption(StrictModel):
    """One option of a choice item: ``id`` is stored, ``label`` is shown."""

    id: ItemId
    label: Annotated[str, Field(min_length=1)]


class QuestionnaireItem(StrictModel):
    """One question. ``options`` only for ``choice``; ``max_length`` only for ``text``."""

    id: ItemId
    kind: Literal["choice", "text"]
    prompt: Annotated[str, Field(min_length=1)]
    required: bool = True
    hint: str = ""
    options: tuple[ChoiceOption, ...] = ()
    max_length: Annotated[int, Field(gt=0, le=20_000)] | None = None

    @model_validator(mode="after")
    def _check_kind(self) -> QuestionnaireItem:
        if self.kind == "choice":
            if len(self.options) < 2:
                raise field_error("options", "a choice item needs at least two options")
            ids = [o.id for o in self.options]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise field_error("options", f"duplicate option id(s): {', '.join(dup)}")
            if self.max_length is not None:
                raise field_error("max_length", "only text items have a max_length")
        elif self.options:
            raise field_error("options", "a text item has no options")
        return self

    @property
    def text_limit(self) -> int:
        """Maximum number of characters of a text answer (default 2000)."""
        return self.max_length if self.max_length is not None else 2000


class Questionnaire(StrictModel):
    """A form of items, shown in order; ``id`` and ``version`` identify it in storage."""

    id: ItemId
    version: Annotated[int, Field(ge=1)] = 1
    title: Annotated[str, Field(min_length=1)]
    intro: str = ""
    # The intro shown when the form comes in the middle of a block (every N trials):
    # "the block you have just finished" would be wrong there. Empty: ``intro``.
    intro_mid_block: str = ""
    items: Annotated[tuple[QuestionnaireItem, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _unique_ids(self) -> Questionnaire:
        seen: set[str] = set()
        for i, item in enumerate(self.items):
            if item.id in seen:
                raise field_error(f"items[{i}].id", f"duplicate item id '{item.id}'")
            seen.add(item.id)
        return self

    def item(self, item_id: str) -> QuestionnaireItem:
        """The item with this id (KeyError if absent)."""
        for it in self.items:
            if it.id == item_id:
                return it
        raise KeyError(item_id)


def load_questionnaire(path: str | Path) -> Questionnaire:
    """Read and validate a questionnaire TOML file; errors name the file and field."""
    return validate_file(Questionnaire, read_toml(path), path)


def validate_answers(questionnaire: Questionnaire, answers: Mapping[str, object]) -> dict[str, str]:
    """Per-item error messages for a submitted form; empty when the answers are valid.

    ``answers`` maps item id to the submitted value (the option id of a choice
    item, the text of a text item); pass only item fields (no CSRF token).
    Blank or whitespace-only values count as unanswered. Errors of keys that
    match no item are reported together under ``FORM_ERROR_KEY``. Duplicate
    submissions are the server's concern, not this function's. Pure: the input
    is not modified.
    """
    errors: dict[str, str] = {}
    for item in questionnaire.items:
        value = answers.get(item.id)
        if value is None or (isinstance(value, str) and not value.strip()):
            if item.required:
                errors[item.id] = "please answer this question"
            continue
        if not isinstance(value, str):
            errors[item.id] = "the answer must be text"
            continue
        if item.kind == "choice":
            allowed = [o.id for o in item.options]
            if value not in allowed:
                errors[item.id] = f"'{value}' is not one of the options ({', '.join(allowed)})"
        elif len(value) > item.text_limit:
            errors[item.id] = (
                f"the answer is too long ({len(value)} characters; at most {item.text_limit})"
            )
    known = {it.id for it in questionnaire.items}
    unknown = sorted(str(k) for k in answers if k not in known)
    if unknown:
        errors[FORM_ERROR_KEY] = f"unknown question id(s): {', '.join(unknown)}"
    return errors
