"""Trim, steady turns and course changes of the flight core (issue 2 acceptance).

    python -m experiments.trim_and_turn --out DIR [--quick]

Cases (aerosonde4, no wind, start at 100 m):

* ``trim_<V>``: level flight at V = 8, 10, 12, 15 m/s, started 5 m below the
  commanded altitude and 2 m/s off the commanded speed; after settling, altitude
  within +-1 m and airspeed within +-0.3 m/s over 60 s (20 s with --quick);
  angle of attack below the stall angle (the alpha of the model's CL_max).
* ``turn_<V>_<phi>``: a commanded turn rate g tan(phi)/V at V = 10, 15 m/s and
  phi = 20, 30, 45 deg.  Measured over the window after settling: bank flown
  (mean roll), turn rate (slope of the unwrapped course), radius (least-squares
  circle through the ground track); the references are thesis eq. 7.1,
  R = V^2/(g tan phi) and omega = g tan(phi)/V with phi the bank actually flown
  and V the mean airspeed; within 5 %.  Altitude within +-2 m, |beta| < 3 deg.
* ``course_<V>_<limit>``: a 90-deg course change at V = 8, 15 m/s with bank
  limits 30 and 45 deg (roll-rate limit 30 deg/s): the bank never exceeds the
  limit by more than 1 deg, the roll rate stays within the limit (tolerance
  max(1 deg/s, 5 %), the log samples the rate at 50 Hz), and the course settles
  within 3 deg of the new course (every sample of the last 5 s).

Writes DIR/results.json, DIR/<case>/trajectory.csv, DIR/table.csv, DIR/table.md
and DIR/ground_tracks.png, DIR/bank.png, DIR/altitude.png.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from experiments.report import finish, study_parser
from experiments.results import Check, write_results
from sensors.shapes.reconstruction import fit_circle
from uavsim.flight.airframe import GRAVITY_MPS2, load_airframe
from uavsim.flight.command import Command
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.runner import Runner

AIRFRAME = "aerosonde4"
SEED = 0
Z0 = 100.0
TRIM_SPEEDS = (8.0, 10.0, 12.0, 15.0)
TURN_SPEEDS = (10.0, 15.0)
TURN_BANKS_DEG = (20.0, 30.0, 45.0)
COURSE_SPEEDS = (8.0, 15.0)
COURSE_LIMITS_DEG = (30.0, 45.0)
ROLL_RATE_LIMIT_DPS = 30.0


def _fly(scenario: FlightScenario, out_dir: Path, case: str) -> dict[str, np.ndarray]:
    runner = Runner(scenario)
    log = runner.run()
    log.write_csv(out_dir / case / "trajectory.csv")
    return log.as_dict()


def _window(a: dict[str, np.ndarray], t_from: float) -> dict[str, np.ndarray]:
    m = a["t_s"] >= t_from - 1e-9
    return {k: v[m] for k, v in a.items()}


def run(out_dir: str | Path, quick: bool = False) -> dict:
    """Fly every case, write the outputs, return the results.json document as a dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    af = load_airframe(AIRFRAME)
    stall_alpha_deg = math.degrees(af.stall_alpha_rad())
    settle_s = 10.0 if quick else 20.0
    trim_window_s = 20.0 if quick else 60.0
    turn_window_s = 15.0 if quick else 40.0
    course_duration_s = 25.0 if quick else 40.0
    checks: list[Check] = []
    rows: list[dict] = []
    series: dict[str, dict[str, np.ndarray]] = {}

    # ---- level trim
    for V in TRIM_SPEEDS:
        case = f"trim_{V:g}"
        # start off the trim (5 m low, 2 m/s off the speed) so that the autopilot has to capture it
        v0 = V + 2.0 if V < 12.0 else V - 2.0
        sc = FlightScenario(airframe=AIRFRAME, initial_position_m=(0.0, 0.0, Z0 - 5.0), initial_airspeed_mps=v0,
                            initial_course_deg=0.0, bank_max_deg=45.0, roll_rate_limit_dps=ROLL_RATE_LIMIT_DPS,
                            duration_s=settle_s + trim_window_s, seed=SEED,
                            commands=((0.0, Command(airspeed_mps=V, course_rad=0.0, altitude_m=Z0)),))
        a = _fly(sc, out, case)
        series[case] = a
        w = _window(a, settle_s)
        dz = float(np.max(np.abs(w["z_m"] - Z0)))
        dv = float(np.max(np.abs(w["airspeed_mps"] - V)))
        amax = float(np.max(a["alpha_deg"]))
        checks += [
            Check(f"{case}: max |altitude error| over {trim_window_s:g} s", dz, "<= 1", "m", dz <= 1.0),
            Check(f"{case}: max |airspeed error| over {trim_window_s:g} s", dv, "<= 0.3", "m/s", dv <= 0.3),
            Check(f"{case}: max angle of attack", amax, f"< stall {stall_alpha_deg:.1f}", "deg", amax < stall_alpha_deg),
        ]
        rows.append({"case": case, "airspeed_mps": V, "alpha_deg": float(np.mean(w["alpha_deg"])),
                     "elevator_deg": float(np.mean(w["elevator_deg"])), "throttle": float(np.mean(w["throttle"])),
                     "max_alt_err_m": dz, "max_airspeed_err_mps": dv})

    # ---- steady turns (commanded turn rate g tan(phi) / V)
    for V in TURN_SPEEDS:
        for phi_deg in TURN_BANKS_DEG:
            case = f"turn_{V:g}_{phi_deg:g}"
            omega_c = GRAVITY_MPS2 * math.tan(math.radians(phi_deg)) / V
            sc = FlightScenario(airframe=AIRFRAME, initial_position_m=(0.0, 0.0, Z0), initial_airspeed_mps=V,
                                bank_max_deg=60.0, roll_rate_limit_dps=ROLL_RATE_LIMIT_DPS,
                                duration_s=settle_s + turn_window_s, seed=SEED,
                                commands=((2.0, Command(airspeed_mps=V, turn_rate_radps=omega_c, altitude_m=Z0)),))
            a = _fly(sc, out, case)
            series[case] = a
            w = _window(a, settle_s)
            phi = math.radians(float(np.mean(w["roll_deg"])))
            v_mean = float(np.mean(w["airspeed_mps"]))
            course = np.unwrap(np.radians(w["course_deg"]))
            rate = float(np.polyfit(w["t_s"], course, 1)[0])
            _, radius = fit_circle(np.column_stack([w["x_m"], w["y_m"]]))
            r_ref = v_mean ** 2 / (GRAVITY_MPS2 * math.tan(phi))
            w_ref = GRAVITY_MPS2 * math.tan(phi) / v_mean
            r_err = radius / r_ref - 1.0
            w_err = rate / w_ref - 1.0
            dz = float(np.max(np.abs(w["z_m"] - Z0)))
            bmax = float(np.max(np.abs(w["beta_deg"])))
            checks += [
                Check(f"{case}: turn radius / (V^2 / (g tan phi_flown)) - 1", 100 * r_err, "within +-5", "%", abs(r_err) <= 0.05),
                Check(f"{case}: turn rate / (g tan phi_flown / V) - 1", 100 * w_err, "within +-5", "%", abs(w_err) <= 0.05),
                Check(f"{case}: max |altitude error|", dz, "<= 2", "m", dz <= 2.0),
                Check(f"{case}: max |sideslip|", bmax, "< 3", "deg", bmax < 3.0),
            ]
            rows.append({"case": case, "airspeed_mps": v_mean, "bank_flown_deg": math.degrees(phi),
                         "radius_m": radius, "radius_ref_m": r_ref, "rate_dps": math.degrees(rate),
                         "rate_ref_dps": math.degrees(w_ref), "max_alt_err_m": dz, "max_abs_beta_deg": bmax,
                         "alpha_deg": float(np.mean(w["alpha_deg"])), "elevator_deg": float(np.mean(w["elevator_deg"]))})

    # ---- 90-deg course changes
    for V in COURSE_SPEEDS:
        for lim in COURSE_LIMITS_DEG:
            case = f"course_{V:g}_{lim:g}"
            sc = FlightScenario(airframe=AIRFRAME, initial_position_m=(0.0, 0.0, Z0), initial_airspeed_mps=V,
                                bank_max_deg=lim, roll_rate_limit_dps=ROLL_RATE_LIMIT_DPS,
                                duration_s=course_duration_s, seed=SEED,
                                commands=((2.0, Command(airspeed_mps=V, course_rad=math.radians(90.0), altitude_m=Z0)),))
            a = _fly(sc, out, case)
            series[case] = a
            bank_max = float(np.max(np.abs(a["roll_deg"])))
            rr_max = float(np.max(np.abs(a["roll_rate_dps"])))
            rr_tol = max(1.0, 0.05 * ROLL_RATE_LIMIT_DPS)
            last = a["t_s"] >= a["t_s"][-1] - 5.0
            c_err = float(np.max(np.abs((a["course_deg"][last] - 90.0 + 180.0) % 360.0 - 180.0)))
            crossed = np.flatnonzero(np.abs((a["course_deg"] - 90.0 + 180.0) % 360.0 - 180.0) <= 3.0)
            t_settle = float(a["t_s"][crossed[0]] - 2.0) if crossed.size else math.nan
            checks += [
                Check(f"{case}: max |bank| - limit", bank_max - lim, "<= 1", "deg", bank_max <= lim + 1.0),
                Check(f"{case}: max |roll rate|", rr_max, f"<= {ROLL_RATE_LIMIT_DPS:g} + {rr_tol:g}", "deg/s",
                      rr_max <= ROLL_RATE_LIMIT_DPS + rr_tol),
                Check(f"{case}: max |course error| over the last 5 s", c_err, "<= 3", "deg", c_err <= 3.0),
            ]
            rows.append({"case": case, "airspeed_mps": V, "bank_max_deg": lim, "max_bank_deg": bank_max,
                         "max_roll_rate_dps": rr_max, "final_course_err_deg": c_err,
                         "time_to_3deg_s": t_settle, "max_alt_err_m": float(np.max(np.abs(a["z_m"] - Z0))),
                         "max_abs_beta_deg": float(np.max(np.abs(a["beta_deg"])))})

    _write_table(out, rows)
    _plots(out, series)
    inputs = {"seed": SEED, "airframe": AIRFRAME, "quick": quick, "initial_altitude_m": Z0,
              "physics_dt_s": FlightScenario().physics_dt_s, "control_rate_hz": FlightScenario().control_rate_hz,
              "roll_rate_limit_dps": ROLL_RATE_LIMIT_DPS, "settle_s": settle_s, "trim_window_s": trim_window_s,
              "turn_window_s": turn_window_s, "course_duration_s": course_duration_s,
              "stall_alpha_deg": stall_alpha_deg}
    figures = {"cases": rows, "n_checks": len(checks), "n_passed": sum(c.passed for c in checks)}
    path = write_results(out, "trim_and_turn", inputs, figures, checks)
    import json
    return json.loads(path.read_text())


def _write_table(out: Path, rows: list[dict]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(out / "table.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=keys)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (f"{r[k]:.4g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in keys})
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{r[k]:.4g}" if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")


def _plots(out: Path, series: dict[str, dict[str, np.ndarray]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {"trim": [k for k in series if k.startswith("trim")],
              "turn": [k for k in series if k.startswith("turn")],
              "course": [k for k in series if k.startswith("course")]}
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.5))
    for ax, (g, cases) in zip(axes, groups.items()):
        for c in cases:
            ax.plot(series[c]["x_m"], series[c]["y_m"], label=c, lw=1)
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.set_title(f"ground track: {g}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ground_tracks.png", dpi=110)
    plt.close(fig)
    for col, fname, ylabel in (("roll_deg", "bank.png", "bank (roll) [deg]"), ("z_m", "altitude.png", "altitude z [m]")):
        fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=False)
        for ax, (g, cases) in zip(axes, groups.items()):
            for c in cases:
                ax.plot(series[c]["t_s"], series[c][col], label=c, lw=1)
                if col == "roll_deg" and g == "course":
                    ax.plot(series[c]["t_s"], series[c]["bank_cmd_deg"], ls="--", lw=0.8, color="grey")
            ax.set_ylabel(ylabel)
            if g == "trim":   # level flight: show the +-1 (deg or m) band, not the 1e-13 noise
                centre = 0.0 if col == "roll_deg" else float(np.mean(series[cases[0]][col]))
                ax.set_ylim(centre - 1.5, centre + 1.5)
            ax.set_title(g)
            ax.legend(fontsize=7, ncol=2)
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = study_parser("python -m experiments.trim_and_turn", __doc__.splitlines()[0],
                        quick="shorter windows (same criteria)", seed=None).parse_args(argv)
    return finish(run(args.out, quick=args.quick), args.out)


if __name__ == "__main__":
    raise SystemExit(main())
