"""The identity file of a run folder: what a demo or a sweep was started with.

Running the same command again continues a stopped run; other settings in the same
folder are refused, naming the keys that differ, so that two runs never mix sessions.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ._protocol import DemoSettingsError


def check_identity_file(path: Path, ident: dict[str, Any], out: Path, what: str) -> None:
    """Write ``ident`` to ``path`` (JSON) on the first run; on a later run refuse, with a
    ``DemoSettingsError`` naming the differing keys, unless the stored identity equals it.

    ``out``: the run's ``--out`` folder and ``what``: "a demo" or "a sweep" (the message).
    """
    if path.is_file():
        old = json.loads(path.read_text())
        if old != ident:
            diff = sorted(k for k in set(old) | set(ident) if old.get(k) != ident.get(k))
            raise DemoSettingsError(
                f"--out {out}: holds {what} with other settings ({', '.join(diff)});"
                " use a new --out or the same settings to continue it"
            )
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(ident, indent=2, sort_keys=True))
