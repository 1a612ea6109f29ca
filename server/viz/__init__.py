"""The observer's 3D scene (``scene``, ``relay``), the report and training figures
(``figures_*``) and the websocket same-origin check (:func:`origin_matches_host`)."""

from ._origin import origin_matches_host

__all__ = ["origin_matches_host"]
