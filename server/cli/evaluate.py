"""``impedance-lab evaluate``: offline evaluation of trained models on a dataset.

    impedance-lab evaluate --model MODEL.json [--model MODEL2.json ...] --dataset DIR
                           [--plot F.png] [--plot-controller F2.png] [--json OUT.json]

Prints the RMSE of q_f and q_r on the training and validation trials of the split
recorded in the (first) model, the trivial predictor's, and the smoothness of q_f.
``--plot``: tracking of every model against the ground truth; ``--plot-controller``:
the three conditions of the "importance of the impedance controller" figure (needs
an M model trained on q_f and one trained on q_r).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="offline evaluation of trained M/B models on a dataset (RMSE, figures)",
        description="Evaluate model files on a training dataset, split as recorded.",
    )
    p.add_argument(
        "--model", required=True, type=Path, action="append", help="model JSON (repeat for several)"
    )
    p.add_argument("--dataset", required=True, type=Path, help="session or export folder")
    p.add_argument("--plot", type=Path, help="PNG: tracking against the ground truth")
    p.add_argument(
        "--plot-controller",
        type=Path,
        help="PNG: importance of the impedance controller (M q_f and M q_r models)",
    )
    p.add_argument("--json", type=Path, help="write the evaluation summary as JSON")
    p.set_defaults(func=run)


def _label(doc: dict, path: Path) -> str:
    if doc["method"] == "M":
        return f"M (trained on {doc.get('signal', 'q_f')}) [{path.name}]"
    return f"B ({doc.get('gains', {}).get('damping', 'paper')} damping) [{path.name}]"


def run(args: argparse.Namespace) -> int:
    from server.modelfile import check_channel_map
    from server.training import (
        impedance_b,
        impedance_m,
        load_b,
        load_dataset,
        load_m,
        predict_b,
        predict_m,
        read_model,
        summarize,
        trivial_rmse,
        write_model,
    )

    docs = [(p, read_model(p)) for p in args.model]
    loaded = []
    for path, doc in docs:  # validate every file before any work
        loaded.append(load_m(doc, str(path)) if doc["method"] == "M" else load_b(doc, str(path)))
    split = docs[0][1].get("dataset", {}).get("split", {})
    ds = load_dataset(
        args.dataset,
        train_fraction=float(split.get("train_fraction", 0.6)),
        split_seed=int(split.get("seed", 0)),
    )
    for path, doc in docs:  # each model reads the channels it was trained on
        check_channel_map(doc, ds.channels, str(path), f"the dataset ({ds.channels_source})")
    triv = trivial_rmse(ds)
    print(
        f"dataset {ds.path} (sha256 {ds.sha256[:12]}): {len(ds.trials)} trials, split seed "
        f"{ds.split.seed}"
    )
    print(
        f"{'model':58s} {'q_f train':>10s} {'q_f val':>10s} {'q_r train':>10s} "
        f"{'q_r val':>10s} {'SPARC q_f':>10s}"
    )
    summary: dict = {"dataset": ds.sha256, "trivial": triv, "models": {}}
    preds_by: dict[str, list] = {}
    for (path, doc), (model, norm) in zip(docs, loaded, strict=True):
        if doc.get("dataset", {}).get("sha256") not in (None, ds.sha256):
            print(f"note: {path} was trained on another dataset", file=sys.stderr)
        if doc["method"] == "M":
            preds = predict_m(model, ds, norm)
            s = {**summarize(preds), "impedance": impedance_m(model, ds, norm)}
        else:
            preds = predict_b(model, ds, norm)
            s = {**summarize(preds), "impedance": impedance_b(model)}
        label = _label(doc, path)
        preds_by[label] = preds
        summary["models"][str(path)] = {
            "label": label,
            "method": doc["method"],
            "signal": doc.get("signal"),
            **s,
        }
        tr, va, sm = s["train"], s["validation"], s["smoothness"]
        sp = sm["sparc_q_f_mean"]
        print(
            f"{label:58s} {tr['rmse_q_f_rad']:10.4f} {va['rmse_q_f_rad']:10.4f} "
            f"{tr['rmse_q_r_rad']:10.4f} {va['rmse_q_r_rad']:10.4f} "
            f"{sp if sp is not None else float('nan'):10.3f}"
        )
    print(
        f"{'trivial (training-mean angle)':58s} {triv['train']['rmse_rad']:10.4f} "
        f"{triv['validation']['rmse_rad']:10.4f}   [rad]"
    )
    print("controller: zeta = D / (2 sqrt((K + dg/dq) M)); a 5 N·m, 0.1 s pulse mid-trial")
    for rec in summary["models"].values():
        imp = rec["impedance"]
        if rec["method"] == "B":
            print(f"  {rec['label']}: zeta {imp['zeta']:.3f} (constant PD gains)")
            continue
        pert = imp["perturbation"]
        z = imp["zeta_median"]
        print(
            f"  {rec['label']}: zeta median {z if z is not None else float('nan'):.3f}, "
            f"unstable steps {imp['unstable_step_fraction'] or 0.0:.4f}, pulse peak |q_f - q_r| "
            f"{pert['peak_abs_q_f_minus_q_r_rad'] or float('nan'):.4f} rad, sign changes "
            f"{pert['sign_changes_in_window'] or 0:.1f} in {pert['window_s']:g} s"
        )
    if args.plot:
        from server.viz.figures_training import plot_tracking

        plot_tracking(preds_by, args.plot, title=f"offline tracking, dataset {ds.sha256[:12]}")
        print(f"figure: {args.plot}")
    if args.plot_controller:
        from server.viz.figures_training import plot_controller_importance

        by_signal = {
            d.get("signal"): lab
            for (p, d), lab in zip(docs, preds_by, strict=True)
            if d["method"] == "M"
        }
        if "q_f" not in by_signal or "q_r" not in by_signal:
            raise ValueError("--plot-controller: needs an M model trained on q_f and one on q_r")
        plot_controller_importance(
            preds_by[by_signal["q_f"]], preds_by[by_signal["q_r"]], args.plot_controller
        )
        print(f"figure: {args.plot_controller}")
    if args.json:
        write_model(summary, args.json)
        print(f"summary: {args.json}")
    return 0
