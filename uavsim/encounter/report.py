"""The text ``uavsim run`` prints for one encounter: the verdict first, then the metrics."""

from __future__ import annotations

import math
from typing import Any


def _fmt(v: Any, unit: str = "", nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, float):
        if math.isinf(v):
            return "never"
        return f"{v:.{nd}f}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def format_report(result: Any, path: str = "") -> str:
    """The text ``uavsim run`` prints: verdict first, then the metrics."""
    m = result.metrics
    s = result.scenario
    rtf = result.sim_time_s / result.wall_time_s if result.wall_time_s > 0 else math.inf
    names = [o.name or f"obstacle {i}" for i, o in enumerate(s.obstacles)]
    closest = names[m.closest_obstacle] if 0 <= m.closest_obstacle < len(names) else "-"
    z = s.zones
    rows = [
        ("min separation to a true surface",
         f"{_fmt(m.min_separation_m, 'm')}  ({closest}, t = {_fmt(m.t_min_separation_s, 's', 1)})"),
        (f"time in collision zone (surface + {z.collision_margin_m:g} m)", _fmt(m.time_in_collision_zone_s, "s")),
        (f"time in safety zone (surface + {z.safety_margin_m:g} m)", _fmt(m.time_in_safety_zone_s, "s")),
        (f"time in action zone (surface + {z.action_margin_m:g} m)", _fmt(m.time_in_action_zone_s, "s")),
        ("fitness, thesis eq. 8.1", f"{m.fitness}  (instants of {m.instant_s * 1000:g} ms)"),
        ("max bank used", f"{_fmt(m.max_bank_deg, 'deg', 1)}  (limit {s.aircraft.bank_max_deg:g} deg)"),
        ("path deviation max / mean", f"{_fmt(m.max_path_deviation_m, 'm', 1)} / {_fmt(m.mean_path_deviation_m, 'm', 1)}"),
        ("returned to path (within 5 m)",
         f"{'yes' if m.returned_to_path else 'NO'}  (time to return {_fmt(m.time_to_return_s, 's', 1)})"),
        ("first detection (true range)", _fmt(m.first_detection_range_m, "m", 1)),
        ("detections / tracks", f"{result.n_detections} / {result.n_tracks}"),
    ]
    if m.collision:
        rows.insert(1, ("first collision", f"t = {_fmt(m.t_first_collision_s, 's', 2)}  (max bank counted up to it)"))
    width = max(len(k) for k, _ in rows) + 3
    lines = [
        f"scenario   {s.name}{f' ({path})' if path else ''}  seed {s.seed}",
        f"simulated  {result.sim_time_s:.1f} s in {result.wall_time_s:.2f} s wall ({rtf:.0f}x real time)",
        "",
        f"VERDICT    {m.verdict()}",
        "",
    ] + [f"  {k:<{width}}{v}" for k, v in rows]
    if result.terminated:
        lines.append(f"  run stopped early: {result.terminated}")
    return "\n".join(lines)
