"""The sweep's outputs: one table, a figure of SR against each setting, the HTML report.

``sweep.csv``: one row per point x condition (free, field): the point, its settings,
the tested participants (n), then per measure (SR, TR, NM, PE, SPARC, MI(tau_f; q_r))
the median over the tested participants of M and of B (each participant's
``statistic`` of its trials, as in ``analyze``) and the one-tailed Mann-Whitney U
test of M against B (``p``, ``r`` the rank-biserial correlation, ``test`` exact /
asymptotic / none), all from ``server.analysis.aggregate``. Numbers are written with
``repr``, NaN as ``nan``.

``sweep_sr.png``: one panel per swept setting, SR of M and B (free space solid, force
field dashed) against the setting's values; with more than one setting, each value's
SR is the mean over the points with that value (the other settings varied).

``report.html``: self-contained (no scripts, figure as a data: PNG): the grid, the
table, the figure and links to each point's own analysis report.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.metrics import MEASURE_BY_NAME

if TYPE_CHECKING:
    from ._sweep import PointResult, Sweep

SWEEP_MEASURES = ("sr_pct", "tr_s", "nm", "pe_pct", "sparc", "mi_tauf_qr_nat")
CONDITIONS = ("free", "field")
TABLE_NAME, FIGURE_NAME, REPORT_NAME = "sweep.csv", "sweep_sr.png", "report.html"


def sweep_rows(sweep: Sweep, results: Sequence[PointResult]) -> list[dict[str, Any]]:
    """The table's rows (dicts in column order)."""
    rows = []
    for res in results:
        groups = {(g.method, g.condition, g.measure): g for g in res.study.groups}
        tests = {(t.condition, t.measure): t.result for t in res.study.tests}
        for cond in CONDITIONS:
            row: dict[str, Any] = {"point": res.point.name, **res.point.values}
            row["condition"] = cond
            row["n_tested"] = len(res.study.tested)
            for m in SWEEP_MEASURES:
                for meth in ("M", "B"):
                    g = groups.get((meth, cond, m))
                    row[f"{m}_{meth}"] = math.nan if g is None else g.median
                t = tests.get((cond, m))
                row[f"{m}_p"] = math.nan if t is None else t.p
                row[f"{m}_r"] = math.nan if t is None else t.rank_biserial
                row[f"{m}_test"] = "none" if t is None else t.method
            rows.append(row)
    return rows


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_table(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(list(rows[0]))
        for r in rows:
            w.writerow([_cell(v) for v in r.values()])
    return path


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def sr_curves(
    sweep: Sweep, rows: Sequence[dict[str, Any]], key: str
) -> dict[tuple[str, str], list[float]]:
    """(method, condition) -> SR [%] at each of ``key``'s values (mean over the points
    with that value; NaN where none has a value)."""
    out: dict[tuple[str, str], list[float]] = {}
    for meth in ("M", "B"):
        for cond in CONDITIONS:
            ys = []
            for v in sweep.settings[key]:
                sel = [
                    r[f"sr_pct_{meth}"]
                    for r in rows
                    if r[key] == v
                    and r["condition"] == cond
                    and not math.isnan(r[f"sr_pct_{meth}"])
                ]
                ys.append(sum(sel) / len(sel) if sel else math.nan)
            out[(meth, cond)] = ys
    return out


def draw_sr_figure(sweep: Sweep, rows: Sequence[dict[str, Any]]) -> bytes:
    """PNG bytes of SR against each swept setting (module docstring)."""
    from matplotlib.figure import Figure

    keys = list(sweep.settings)
    fig = Figure(figsize=(4.2 * len(keys), 3.4), layout="constrained")
    axes = fig.subplots(1, len(keys), squeeze=False)[0]
    colours = {"M": "tab:blue", "B": "tab:orange"}
    for ax, key in zip(axes, keys, strict=True):
        values = sweep.settings[key]
        xs = list(values) if _numeric(values) else list(range(len(values)))
        for (meth, cond), ys in sr_curves(sweep, rows, key).items():
            where = "free space" if cond == "free" else "force field"
            style = "-" if cond == "free" else "--"
            ax.plot(
                xs, ys, marker="o", color=colours[meth], linestyle=style, label=f"{meth} {where}"
            )
        if not _numeric(values):
            ax.set_xticks(xs, [str(v) for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel("SR [%]")
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    if len(keys) > 1:
        fig.suptitle("SR against each setting (mean over the other settings)", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.3g}"
    return html.escape(str(v))


def render_sweep_report(
    sweep: Sweep, results: Sequence[PointResult], rows: Sequence[dict[str, Any]], png: bytes,
    out_dir: Path,
) -> str:  # fmt: skip
    keys = list(sweep.settings)
    head = ["point", *keys, "condition", "n"]
    for m in SWEEP_MEASURES:
        spec = MEASURE_BY_NAME[m]
        head += [f"{spec.label} M", f"{spec.label} B", f"{spec.label} p"]
    body = []
    for r in rows:
        cells = [r["point"], *(r[k] for k in keys), r["condition"], r["n_tested"]]
        for m in SWEEP_MEASURES:
            cells += [r[f"{m}_M"], r[f"{m}_B"], r[f"{m}_p"]]
        shade = any(isinstance(r[f"{m}_p"], float) and r[f"{m}_p"] < 0.05 for m in SWEEP_MEASURES)
        tds = "".join(f"<td>{_fmt(c)}</td>" for c in cells)
        body.append(f"<tr{' class=sig' if shade else ''}>{tds}</tr>")
    links = []
    for res in results:
        if res.report_html is not None:
            rel = res.report_html.relative_to(out_dir).as_posix()
            links.append(f'<li><a href="{html.escape(rel)}">{res.point.name}</a>: '
                         f"{html.escape(res.point.label())}</li>")  # fmt: skip
        else:
            links.append(f"<li>{res.point.name}: {html.escape(res.point.label())}</li>")
    base = sweep.base
    grid = "".join(
        f"<li><code>{html.escape(k)}</code>: {', '.join(html.escape(str(v)) for v in vs)}</li>"
        for k, vs in sweep.settings.items()
    )
    units = ", ".join(
        f"{MEASURE_BY_NAME[m].label} [{MEASURE_BY_NAME[m].unit}]" for m in SWEEP_MEASURES
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Sweep</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:90em}}
table{{border-collapse:collapse;font-size:0.85em}}td,th{{border:1px solid #ccc;padding:2px 6px;
text-align:right}}tr.sig{{background:#eef6ee}}img{{max-width:100%}}</style></head><body>
<h1>In-silico sweep: {len(results)} point(s) x {len(sweep.seeds)} seed(s)</h1>
<p>Grid:</p><ul>{grid}</ul>
<p>Seeds {", ".join(str(s) for s in sweep.seeds)}; {base.participants} able-bodied virtual
participant(s){" and one amputee-like (reported, not tested)" if base.amputee else ""} per
seed; {base.trials_per_block} trials per block and {base.evaluations} evaluations of M unless
swept. Values: medians over the tested participants of each one's mean; p: one-tailed
Mann-Whitney U of M against B (rows with any p &lt; 0.05 shaded). Units: {units}.</p>
<table><tr>{"".join(f"<th>{html.escape(h)}</th>" for h in head)}</tr>
{"".join(body)}</table>
<h2>SR against each setting</h2>
<img alt="SR of M and B against each swept setting"
src="data:image/png;base64,{base64.b64encode(png).decode()}">
<h2>Points</h2><ul>{"".join(links)}</ul>
</body></html>
"""


def write_sweep_outputs(sweep: Sweep, results: Sequence[PointResult]) -> tuple[Path, Path, Path]:
    """Write ``sweep.csv``, ``sweep_sr.png`` and ``report.html`` into the sweep's folder."""
    out = sweep.base.out
    rows = sweep_rows(sweep, results)
    table = write_table(rows, out / TABLE_NAME)
    png = draw_sr_figure(sweep, rows)
    figure = out / FIGURE_NAME
    figure.write_bytes(png)
    report = out / REPORT_NAME
    report.write_text(render_sweep_report(sweep, results, rows, png, out), encoding="utf-8")
    return table, figure, report
