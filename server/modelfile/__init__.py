"""Trained-model files (JSON, never pickle) and the live controller of a stored model.

Sits between the methods (``server.intent``, ``server.kernels``) and their training
(``server.training``, which writes these files): the runtime, the demo and the CLI
read a model without importing the training, and nothing below imports upwards.

- on disk: :func:`write_model` (atomic), :func:`read_model`, :func:`dumps`,
  :func:`jsonable`, :data:`FORMAT_VERSION`, :func:`versions`;
- the models: :func:`load_m` -> (``MModel``, ``Normalizer``), :func:`load_b` ->
  (``BModel``, ``Normalizer``), :func:`b_model_from`;
- :func:`make_controller`: the ``IntentController`` of a model file's JSON;
- :class:`ModelFileError` (a ``ValueError`` naming the file and the field).

See docs/training.md (result files).
"""

from ._controller import make_controller
from ._errors import ModelFileError
from ._format import FORMAT_VERSION, dumps, jsonable, read_model, versions, write_model
from ._load import b_model_from, load_b, load_m

__all__ = [
    "FORMAT_VERSION",
    "ModelFileError",
    "b_model_from",
    "dumps",
    "jsonable",
    "load_b",
    "load_m",
    "make_controller",
    "read_model",
    "versions",
    "write_model",
]
