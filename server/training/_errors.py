"""Errors of the training package: bad datasets and bad settings, named clearly."""

from __future__ import annotations


class DatasetError(ValueError):
    """A training dataset that cannot be used (the message names the file, stream or trial)."""


class TrainingSettingsError(ValueError):
    """Training settings or bounds that cannot be used (the message names the field)."""


class TrainingCancelled(RuntimeError):  # noqa: N818 - reads as what happened
    """The progress callback asked the training to stop."""
