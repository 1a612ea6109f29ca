"""The error of a model file that cannot be used."""

from __future__ import annotations


class ModelFileError(ValueError):
    """A malformed trained-model file (the message names the file and the field)."""
