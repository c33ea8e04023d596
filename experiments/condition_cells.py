"""The range and field-of-view studies' cells under the conditions of ``experiments.conditions``.

A cell is one tuple of the study's parameters (e.g. speed and radar range); under each condition it
is flown ``encounters`` times (seeds seed .. seed + encounters - 1). The perfect condition's runs are
the study's own (the shipped study, unchanged); the others are extra sweep runs labelled with the
condition. Per (condition, cell): collisions and R_s breaches with 95 % Wilson intervals.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from experiments.conditions import apply, condition
from experiments.intervals import wilson
from experiments.report import pyplot, save_figure
from experiments.results import Check, Finding
from uavsim.sweep import RunSpec


def condition_runs(specs: Sequence[tuple], make_config: Callable[..., dict[str, Any]], label_keys: Sequence[str],
                   conditions: Sequence[str], encounters: int, seed: int) -> list[RunSpec]:
    """The runs of every cell under every condition but ``perfect`` (``make_config(*cell, seed)``)."""
    runs = []
    for name in conditions:
        condition(name)
        if name == "perfect":
            continue
        for spec in specs:
            for k in range(encounters):
                runs.append(RunSpec(apply(make_config(*spec, seed + k), name),
                                    {**dict(zip(label_keys, spec)), "k": k, "condition": name}))
    return runs


def cell_rates(metrics: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Collision and R_s-breach (collision or close call) rates of one cell's runs, Wilson 95 %."""
    n = len(metrics)
    col = sum(bool(m["collision"]) for m in metrics)
    rs = sum(bool(m["collision"] or m["close_call"]) for m in metrics)
    return {"encounters": n, "collisions": col, "collision_rate": col / n, "collision_ci": list(wilson(col, n)),
            "rs_breaches": rs, "rs_breach_rate": rs / n, "rs_breach_ci": list(wilson(rs, n)),
            "min_separation_median_m": float(np.median([m["min_separation_m"] for m in metrics])),
            "max_bank_median_deg": float(np.median([m["max_bank_deg"] for m in metrics]))}


def condition_rows(specs: Sequence[tuple], label_keys: Sequence[str], perfect_metrics: dict[tuple, list],
                   runs: Sequence[RunSpec], recs: Sequence[dict[str, Any]],
                   conditions: Sequence[str]) -> list[dict[str, Any]]:
    """One row per (condition, cell): the cell's parameters and ``cell_rates``. ``perfect_metrics``:
    the study's own runs' metrics per cell; ``recs``: the records of ``runs`` (same order)."""
    by: dict[tuple, list] = {}
    for r, rec in zip(runs, recs):
        if rec["result"].get("status", "ok") != "ok":
            raise RuntimeError(f"run {r.label} was refused: {rec['result'].get('message')}")
        cell = tuple(r.label[k] for k in label_keys)
        by.setdefault((r.label["condition"], cell), []).append(rec["result"]["metrics"])
    rows = []
    for name in conditions:
        for spec in specs:
            ms = perfect_metrics[tuple(spec)] if name == "perfect" else by.get((name, tuple(spec)), [])
            if not ms:
                raise RuntimeError(f"condition {name!r}, cell {spec}: no finished runs")
            rows.append({"condition": name, "condition_label": condition(name).label,
                         **dict(zip(label_keys, spec)), **cell_rates(ms)})
    return rows


def flat(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows with each interval as two columns (CSV)."""
    out = []
    for r in rows:
        f = {k: v for k, v in r.items() if not k.endswith("_ci")}
        for k in ("collision", "rs_breach"):
            f[f"{k}_ci_lo"], f[f"{k}_ci_hi"] = r[f"{k}_ci"]
        out.append(f)
    return out


def plot_rates(path: str | Path, rows: Sequence[dict[str, Any]], x_key: str, panel_key: str, xlabel: str,
               title: str, series_key: str = "condition") -> Path:
    """R_s-breach rate with its Wilson interval against ``x_key``, one line per condition, one panel per
    ``panel_key`` value (e.g. the aircraft's speed)."""
    plt = pyplot()
    panels = sorted({r[panel_key] for r in rows})
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2), squeeze=False, sharey=True)
    names = list(dict.fromkeys(r[series_key] for r in rows))
    for ax, p in zip(axes[0], panels):
        for j, name in enumerate(names):
            sel = sorted((r for r in rows if r[panel_key] == p and r[series_key] == name), key=lambda r: r[x_key])
            x = np.array([r[x_key] for r in sel], dtype=float) + (j - (len(names) - 1) / 2) * 0.004 * (
                max(r[x_key] for r in rows) - min(r[x_key] for r in rows) or 1.0)
            y = np.array([100 * r["rs_breach_rate"] for r in sel])
            lo = np.array([100 * r["rs_breach_ci"][0] for r in sel])
            hi = np.array([100 * r["rs_breach_ci"][1] for r in sel])
            ax.errorbar(x, y, yerr=[y - lo, hi - y], marker="o", capsize=3, label=name)
        ax.set_title(f"{panel_key} = {p:g}")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("R_s breached [% of encounters], 95 % CI")
    axes[0][-1].legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def _pct(rate: float, ci: Sequence[float]) -> str:
    return f"{100 * rate:.0f} [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


def condition_findings(rows: Sequence[dict[str, Any]], x_key: str, x_value: float, what: str) -> list[Check]:
    """Per condition other than perfect, a finding: R_s breaches of the cells at ``x_key == x_value``
    (``what``: e.g. "the 120 m radar"), summed over speeds, against none (the perfect sensors' verdict)."""
    out = []
    for name in dict.fromkeys(r["condition"] for r in rows):
        if name == "perfect":
            continue
        sel = [r for r in rows if r["condition"] == name and r[x_key] == x_value]
        k, n = sum(r["rs_breaches"] for r in sel), sum(r["encounters"] for r in sel)
        out.append(Finding(f"{condition(name).label}: R_s breaches with {what} (all speeds, {n} encounters)",
                           k, "== 0", "encounters", k == 0))
    return out


def condition_report(rep: Any, rows: Sequence[dict[str, Any]], x_key: str, x_header: str, png: str) -> None:
    """The report section of the condition rows: a table with intervals and the figure."""
    rep.heading("Under imperfect sensors and turbulence (experiments.conditions)")
    rep.paragraph("Each cell flown under each condition over its seeded encounters; rates in % with 95 % "
                  "Wilson intervals. perfect = the thesis's sensors in still air.")
    timing = "timing" in rows[0]
    table = [{"condition": r["condition"], "speed_mps": r["speed_mps"], x_key: r[x_key], "timing": r.get("timing"),
              "n": r["encounters"], "rs": _pct(r["rs_breach_rate"], r["rs_breach_ci"]),
              "col": _pct(r["collision_rate"], r["collision_ci"]), "sep": r["min_separation_median_m"]} for r in rows]
    cols = ["condition", "speed_mps", x_key] + (["timing"] if timing else []) + ["n", "rs", "col", "sep"]
    heads = ["condition", "V (m/s)", x_header] + (["lidar timing"] if timing else []) + [
        "encounters", "R_s breached %", "collisions %", "median least separation (m)"]
    rep.table(table, cols, heads, caption="R_s breaches and collisions by condition", digits=2)
    rep.image(png, "R_s breaches by condition")


def baseline_runs(speeds: Sequence[float], make_config: Callable[[float, int], dict[str, Any]],
                  conditions: Sequence[str], encounters: int, seed: int) -> list[RunSpec]:
    """The same encounters without avoidance (``[planner] kind = "none"``), per speed and per turbulence
    level of ``conditions`` (sensors do not matter without an avoider): how often the air alone turns a
    collision course into a miss. ``make_config(speed, seed)``."""
    levels = list(dict.fromkeys(condition(c).turbulence for c in conditions))
    runs = []
    for level in levels:
        name = "perfect" if level == "none" else level
        for v in speeds:
            for k in range(encounters):
                cfg = apply(make_config(v, seed + k), name)
                cfg.setdefault("planner", {})["kind"] = "none"
                runs.append(RunSpec(cfg, {"speed_mps": v, "k": k, "baseline": level}))
    return runs


def baseline_rows(runs: Sequence[RunSpec], recs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (turbulence, speed) of ``baseline_runs``: collision and R_s-breach rates without avoidance."""
    by: dict[tuple, list] = {}
    for r, rec in zip(runs, recs):
        by.setdefault((r.label["baseline"], r.label["speed_mps"]), []).append(rec["result"]["metrics"])
    return [{"turbulence": level, "speed_mps": v, **cell_rates(ms)} for (level, v), ms in by.items()]


def baseline_report(rep: Any, rows: Sequence[dict[str, Any]]) -> None:
    """The report's table of ``baseline_rows``."""
    table = [{"turbulence": r["turbulence"], "speed_mps": r["speed_mps"], "n": r["encounters"],
              "col": _pct(r["collision_rate"], r["collision_ci"]), "rs": _pct(r["rs_breach_rate"], r["rs_breach_ci"]),
              "sep": r["min_separation_median_m"]} for r in rows]
    rep.table(table, ["turbulence", "speed_mps", "n", "col", "rs", "sep"],
              ["turbulence", "V (m/s)", "encounters", "collisions %", "R_s breached %", "median least separation (m)"],
              caption="The same encounters without avoidance (planner none): what the air alone does", digits=2)
