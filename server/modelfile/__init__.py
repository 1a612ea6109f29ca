"""Trained-model files (JSON, never pickle) and the live controller of a stored model.

Sits between the methods (``server.intent``, ``server.kernels``) and their training
(``server.training``, which writes these files): the runtime, the demo and the CLI
read a model without importing the training, and nothing below imports upwards.

- on disk: :func:`write_model` (atomic), :func:`read_model`, :func:`dumps`,
  :func:`jsonable`, :data:`FORMAT_VERSION`, :func:`versions`;
- the models: :func:`load_m` -> (``MModel``, ``Normalizer``), :func:`load_b` ->
  (``BModel``, ``Normalizer``), :func:`b_model_from`;
- the channel map (the protocol's ``[channels]``, 1-based) a model was trained with:
  :func:`channel_map` (what a model records), :func:`model_channel_map` (what a file
  records; files without a map read explicitly), :func:`check_channel_map` (refuses a
  model whose map differs from a protocol's, naming both);
- :func:`make_controller`: the ``IntentController`` of a model file's JSON;
- :class:`ModelFileError` (a ``ValueError`` naming the file and the field).

See docs/training.md (result files).
"""

from ._channels import channel_map, check_channel_map, describe_map, model_channel_map
from ._controller import make_controller
from ._errors import ModelFileError
from ._format import FORMAT_VERSION, dumps, jsonable, read_model, versions, write_model
from ._load import b_model_from, load_b, load_m

__all__ = [
    "FORMAT_VERSION",
    "ModelFileError",
    "b_model_from",
    "channel_map",
    "check_channel_map",
    "describe_map",
    "dumps",
    "jsonable",
    "load_b",
    "load_m",
    "make_controller",
    "model_channel_map",
    "read_model",
    "versions",
    "write_model",
]
