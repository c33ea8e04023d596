"""The machine's reference speed: JSBSim's C172 flying alone with its own autopilot, in this process.

    python -m experiments.jsbsim_reference

Machines differ 2-3 x in speed, so the benchmarks report their real-time
factors beside this one, measured in the same run: JSBSim 1.3 (C++), the
``c172x`` model at 3000 ft and 100 kt, engine running, its altitude and
heading holds engaged (a 30 deg heading change), at JSBSim's default 120 Hz,
``fdm.run()`` called from a Python loop (about 1 us of the ~30 us per step).
JSBSim is an optional benchmark dependency (``pip install ".[bench]"``);
without it the reference is reported as missing, with the reason.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from typing import Any


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (JSBSim's start-up banner) for the block."""
    sys.stdout.flush()
    fd = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(fd, 1)
        os.close(fd)


def c172_flight(duration_s: float = 60.0, repeats: int = 3) -> dict[str, Any]:
    """Real-time factors (best of ``repeats``, wall and process CPU) of JSBSim's C172 with its autopilot.

    Returns ``{"available": False, "reason": ...}`` when JSBSim is not installed."""
    try:
        import jsbsim
    except ImportError as exc:
        return {"available": False, "reason": f"jsbsim not installed ({exc}); pip install '.[bench]'"}
    wall, cpu, final = [], [], {}
    for _ in range(repeats):
        with _quiet_stdout():
            fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
            fdm.set_debug_level(0)
            fdm.load_model("c172x")
            for key, value in {"ic/h-sl-ft": 3000.0, "ic/vc-kts": 100.0, "ic/psi-true-deg": 90.0,
                               "ic/gamma-deg": 0.0}.items():
                fdm[key] = value
            fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/throttle-cmd-norm"] = 0.8
        fdm["fcs/mixture-cmd-norm"] = 0.87
        fdm["ap/altitude_setpoint"] = 3000.0
        fdm["ap/altitude_hold"] = 1
        fdm["ap/heading_setpoint"] = 120.0
        fdm["ap/heading_hold"] = 1
        n = int(round(duration_s / fdm.get_delta_t()))
        step = fdm.run
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            step()
        w, c = time.perf_counter() - t0, time.process_time() - c0
        sim = fdm.get_sim_time()
        wall.append(sim / w)
        cpu.append(sim / c)
        final = {"altitude_ft": fdm["position/h-sl-ft"], "heading_deg": fdm["attitude/psi-deg"],
                 "airspeed_kt": fdm["velocities/vc-kts"]}
    return {"available": True, "version": jsbsim.__version__, "model": "c172x", "dt_s": 1.0 / 120.0,
            "duration_s": duration_s, "repeats": repeats, "rtf_best": max(wall), "rtf_cpu": max(cpu),
            "rtf_all": wall, "rtf_cpu_all": cpu, "final_state": final}


def describe(ref: dict[str, Any]) -> str:
    if not ref.get("available"):
        return f"JSBSim reference: not measured ({ref.get('reason')})"
    return (f"JSBSim {ref['version']} C172 with its autopilot, flight only, same process: "
            f"{ref['rtf_best']:.1f} x real time wall, {ref['rtf_cpu']:.1f} x CPU (best of {ref['repeats']})")


def ratio_line(label: str, rtf_wall: float, rtf_cpu: float, ref: dict[str, Any]) -> str:
    """'<label>: 0.52 x JSBSim (wall), 0.49 x (CPU)' or '' without the reference."""
    if not ref.get("available"):
        return ""
    return (f"{label}: {rtf_wall / ref['rtf_best']:.2f} x JSBSim's C172 (wall), "
            f"{rtf_cpu / ref['rtf_cpu']:.2f} x (CPU)")


ISSUE_MACHINE_RTF = 215.0  # JSBSim's C172 on the 2-core machine issues 18 and 19 were measured on (2026-12-20)


def on_issue_machine(ms: float, ref: dict[str, Any]) -> float | None:
    """A CPU time [ms] measured in this run, scaled to the issues' 2-core machine by JSBSim's CPU real-time
    factor in the same run (speed taken as proportional to it); None without the reference."""
    if not ref.get("available"):
        return None
    return ms * ref["rtf_cpu"] / ISSUE_MACHINE_RTF


def main() -> int:
    print(describe(c172_flight()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
