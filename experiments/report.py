"""Writing a study's outputs: CSV tables, PNG plots (matplotlib Agg) and report.md.

A study builds a :class:`Report` (headings, prose, markdown tables -- the
thesis's next to ours -- images and the checks of results.json) and writes it
with :meth:`Report.write`. Nothing here knows about any particular study.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.results import Check


def format_value(value: Any, digits: int = 3) -> str:
    """A cell's text: None as '-', bools as yes/no, integral floats as integers,
    other floats with ``digits`` decimals (``digits`` significant figures below 1),
    trailing zeros dropped."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if value == int(value) and abs(value) < 1e15:
            return str(int(value))
        text = f"{value:.{digits}f}" if abs(value) >= 1 else f"{value:.{digits}g}"
        return text.rstrip("0").rstrip(".") if "." in text and "e" not in text else text
    return str(value)


def markdown_table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[str] | None = None,
    headers: Sequence[str] | None = None,
    digits: int = 3,
) -> str:
    """A GitHub-flavoured markdown table of ``rows`` (dicts), one column per key."""
    if not rows:
        raise ValueError("markdown_table.rows = []: must hold at least one row")
    cols = list(columns) if columns is not None else list(rows[0].keys())
    heads = list(headers) if headers is not None else cols
    if len(heads) != len(cols):
        raise ValueError(f"markdown_table.headers = {heads!r}: must have one header per column ({len(cols)})")
    lines = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(format_value(row.get(c), digits) for c in cols) + " |")
    return "\n".join(lines)


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` (dicts) as CSV with a header line; returns the path."""
    if not rows:
        raise ValueError(f"write_csv.rows = []: nothing to write to {path}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = list(columns) if columns is not None else list(rows[0].keys())
    with p.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({c: row.get(c) for c in cols})
    return p


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (safe headless and in workers)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save a matplotlib figure as PNG and close it."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110, bbox_inches="tight")
    pyplot().close(fig)
    return p


def plot_series(
    path: str | Path,
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str = "",
    markers: bool = True,
) -> Path:
    """Lines (x, y) by label, one axis: e.g. the 3-D bank needed beside Table 7.1's."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, (x, y) in series.items():
        ax.plot(x, y, marker="o" if markers else None, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return save_figure(fig, path)


def plot_convergence(path: str | Path, histories: Mapping[str, Sequence[Mapping[str, Any]]], title: str = "") -> Path:
    """Best and mean fitness per generation (thesis Figs 8.1a-8.3a), one colour per run.

    ``histories`` maps a label to the list of per-generation dicts of
    ``OptimizationResult.as_dict()['history']``.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for k, (label, hist) in enumerate(histories.items()):
        g = [h["generation"] for h in hist]
        colour = f"C{k}"
        ax.plot(g, [h["best_fitness"] for h in hist], "-o", color=colour, ms=3, label=f"{label} best")
        ax.plot(g, [h["mean_fitness"] for h in hist], "--", color=colour, label=f"{label} mean")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    values = [v for hist in histories.values() for h in hist for v in (h["best_fitness"], h["mean_fitness"])]
    if values and max(values) > 100.0 * max(min(values), 1.0):
        ax.set_yscale("symlog", linthresh=1.0)  # best and mean differ by orders of magnitude; 0 stays visible
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (eq. 8.1)")
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_trajectories(
    path: str | Path,
    trajectories: Mapping[str, Sequence[Sequence[float]]],
    circles: Iterable[tuple[float, float, float, str]] = (),
    title: str = "",
) -> Path:
    """Top view (x east, y north, metres) of trajectories, with circles (x, y, radius, label).

    The thesis's Figs 7.4-7.7 are such top views.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    for label, xy in trajectories.items():
        pts = list(xy)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], label=label)
    for x, y, r, label in circles:
        ax.add_patch(plt.Circle((x, y), r, fill=False, ls="--", label=label))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


class Report:
    """report.md in pieces: headings, paragraphs, tables, images, the checks."""

    def __init__(self, title: str) -> None:
        self._parts: list[str] = [f"# {title}"]

    def heading(self, text: str, level: int = 2) -> Report:
        self._parts.append("#" * level + " " + text)
        return self

    def paragraph(self, text: str) -> Report:
        self._parts.append(text.strip())
        return self

    def bullets(self, items: Iterable[str]) -> Report:
        self._parts.append("\n".join(f"- {i}" for i in items))
        return self

    def table(
        self,
        rows: Sequence[Mapping[str, Any]],
        columns: Sequence[str] | None = None,
        headers: Sequence[str] | None = None,
        caption: str = "",
        digits: int = 3,
    ) -> Report:
        text = markdown_table(rows, columns, headers, digits)
        self._parts.append((f"**{caption}**\n\n" if caption else "") + text)
        return self

    def image(self, file_name: str, alt: str) -> Report:
        """An image beside report.md (a relative path)."""
        self._parts.append(f"![{alt}]({file_name})")
        return self

    def checks(self, checks: Sequence[Check]) -> Report:
        """The checks (must hold) and the findings (compared with the thesis), in two tables side by side."""
        rows = [{"check": c.name, "value": float(c.value), "target": c.target, "unit": c.unit, "passed": c.passed}
                for c in checks if not c.finding]
        found = [{"finding": c.name, "value": float(c.value), "thesis or target": c.target, "unit": c.unit,
                  "agrees": c.passed} for c in checks if c.finding]
        if rows:
            self.heading("Checks (must hold: a failure is a defect)")
            self.table(rows, ["check", "value", "target", "unit", "passed"])
        if found:
            self.heading("Findings (3-D results beside the thesis and the targets: agree or differ)")
            self.table(found, ["finding", "value", "thesis or target", "unit", "agrees"])
        return self

    def text(self) -> str:
        return "\n\n".join(self._parts) + "\n"

    def write(self, out_dir: str | Path) -> Path:
        p = Path(out_dir) / "report.md"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(self.text())
        return p


def study_main(run: Callable[..., dict], prog: str, description: str, argv: list[str] | None = None,
               show: Callable[[dict], object] | None = None, encounters: bool = False,
               conditions: bool = False) -> int:
    """The command line every closed-loop study shares: ``--out DIR [--quick] [--seed N] [--workers N]``
    (and ``--encounters N`` with ``encounters``: seeded encounters per cell, for rates with intervals;
    ``--conditions a,b`` with ``conditions``: experiments.conditions names, the perfect case always in).

    Calls ``run(out, quick=, seed=, workers=[, encounters=][, conditions=])`` and prints ``show(result)``
    (default: the checks) as JSON.
    """
    import json

    ap = study_parser(prog, description, workers=True)
    if encounters:
        ap.add_argument("--encounters", type=int, default=1,
                        help="seeded encounters per cell (default 1: the thesis's single encounter)")
    if conditions:
        from experiments.conditions import CONDITIONS, parse_conditions

        ap.add_argument("--conditions", type=parse_conditions, default=("perfect",),
                        help=f"comma-separated sensing/air conditions, of {', '.join(CONDITIONS)} "
                             "(default perfect; e.g. perfect,cluttered_moderate)")
    args = ap.parse_args(argv)
    kw = {"encounters": args.encounters} if encounters else {}
    if conditions:
        kw["conditions"] = args.conditions
    res = run(args.out, quick=args.quick, seed=args.seed, workers=args.workers, **kw)
    if show:
        print(json.dumps(show(res), indent=2, default=str))
    return finish(res, args.out)


def study_parser(prog: str, description: str, *, out: str = "required", quick: str | None = "small sizes "
                 "(seconds to minutes)", seed: int | None = 0, workers: bool = False):
    """The command line every study and benchmark shares: ``--out DIR`` (``out`` "required", "optional" or
    "none"), ``--quick`` (its help; None: no quick mode), ``--seed N`` (its default; None: no seed) and
    ``--workers N``; a module adds its own options to the parser it returns."""
    import argparse

    ap = argparse.ArgumentParser(prog=prog, description=description)
    if out != "none":
        ap.add_argument("--out", required=out == "required", default=None, metavar="DIR",
                        help="output folder (results.json, report.md, CSV and PNG files)")
    if quick is not None:
        ap.add_argument("--quick", action="store_true", help=quick)
    if seed is not None:
        ap.add_argument("--seed", type=int, default=seed, help=f"root seed (default {seed})")
    if workers:
        ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    return ap


def finish(res: dict, out: str | Path | None = None) -> int:
    """Print a study's checks (PASS / FAIL) and findings (agrees / differs); the exit status: 1 if a check
    failed (a defect), else 0 (findings never fail)."""
    for c in res.get("checks", []):
        print(f"{'PASS' if c['passed'] else 'FAIL'}  {c['name']}: {format_value(c['value'])} {c['unit']} "
              f"(target {c['target']})")
    for f in res.get("findings", []):
        print(f"{'agrees' if f['agrees'] else 'differs'}  {f['name']}: {format_value(f['value'])} {f['unit']} "
              f"(thesis or target {f['target']})")
    failed = [c for c in res.get("checks", []) if not c["passed"]]
    where = f"; results in {Path(out) / 'results.json'}" if out else ""
    print(f"{len(res.get('checks', [])) - len(failed)}/{len(res.get('checks', []))} checks passed, "
          f"{sum(f['agrees'] for f in res.get('findings', []))}/{len(res.get('findings', []))} findings agree{where}")
    return 1 if failed else 0
