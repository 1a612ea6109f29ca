"""``impedance-lab dataset synth --out DIR --seed N [--profile able|amputee] [--protocol P]
[--fe-repetitions N] [--urd-repetitions N]``.

Writes a synthetic training dataset (a session folder, stored exactly like a
recorded acquisition block) performed by a seeded virtual participant, and
prints a summary. See docs/participants.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from server.protocol import Protocol


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "dataset", help="training datasets (synthesise one with a virtual participant)"
    )
    dsub = p.add_subparsers(dest="dataset_command", metavar="ACTION")
    s = dsub.add_parser("synth", help="synthesise a training dataset with a virtual participant")
    s.add_argument(
        "--out", type=Path, required=True, help="session folder to create (must not exist)"
    )
    s.add_argument("--seed", type=int, required=True, help="participant seed (0 <= N < 2**32)")
    s.add_argument("--profile", default="able", help="participant profile: able | amputee")
    s.add_argument(
        "--protocol", type=Path, default=Path("protocols/paper.toml"), help="protocol TOML file"
    )
    for axis, what in (("fe", "flexion-extension"), ("urd", "ulnar-radial deviation")):
        s.add_argument(
            f"--{axis}-repetitions",
            type=int,
            default=None,
            metavar="N",
            help=f"{what} repetitions (default: the protocol's; the paper's amputee "
            "performed no ulnar-radial ones: --urd-repetitions 0)",
        )
    s.set_defaults(func=run_synth)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def run_synth(args: argparse.Namespace) -> int:
    from server.participants import PROFILES, synthesize_dataset

    if not 0 <= args.seed < 2**32:
        raise ValueError(f"--seed: must be in [0, 2**32), got {args.seed}")
    if args.profile not in PROFILES:
        raise ValueError(
            f"--profile: unknown profile {args.profile!r}; known: {', '.join(PROFILES)}"
        )
    if not args.protocol.is_file():
        raise FileNotFoundError(f"--protocol: no such file: {args.protocol}")
    protocol = _with_repetitions(args.protocol, args.fe_repetitions, args.urd_repetitions)
    t0 = time.perf_counter()
    s = synthesize_dataset(args.out, args.seed, args.profile, protocol)
    elapsed = time.perf_counter() - t0
    print(f"dataset: {s.folder} (virtual participant: profile {s.profile}, seed {s.seed})")
    print(f"  repetitions: {s.n_fe} flexion-extension + {s.n_urd} ulnar-radial deviation")
    print(
        f"  duration: {s.duration_s:.1f} s; rows: "
        + ", ".join(f"{k} {v}" for k, v in s.rows.items())
    )
    print(
        f"  angle source: {s.angle_source}; FE angle range "
        f"{s.fe_range_deg[0]:.1f} .. {s.fe_range_deg[1]:.1f} deg; mean cue lag of the intent "
        f"{1000 * s.mean_lag_s:.0f} ms"
    )
    ext, flex = protocol.channels.extensor, protocol.channels.flexor
    for level, (e, f) in s.emg_rms_by_level.items():
        print(
            f"  EMG RMS during {level:8s} repetitions: extensor ch{ext} {e:5.1f}, "
            f"flexor ch{flex} {f:5.1f} counts"
        )
    print(f"  written in {elapsed:.1f} s")
    return 0


def _with_repetitions(path: Path, fe: int | None, urd: int | None) -> Protocol:
    """The protocol at ``path`` with the acquisition's repetition counts overridden."""
    from server.protocol import Protocol, load_protocol

    protocol = load_protocol(path)
    update = {k: v for k, v in (("fe_repetitions", fe), ("urd_repetitions", urd)) if v is not None}
    if not update:
        return protocol
    doc = protocol.resolved()
    doc["acquisition"] = {**doc["acquisition"], **update}
    try:
        protocol = Protocol.model_validate(doc)
    except ValueError as exc:
        names = ", ".join(f"--{k.replace('_', '-')}" for k in update)
        raise ValueError(f"{names}: {exc}") from None
    if protocol.acquisition.fe_repetitions + protocol.acquisition.urd_repetitions == 0:
        raise ValueError("--fe-repetitions, --urd-repetitions: at least one repetition needed")
    return protocol
