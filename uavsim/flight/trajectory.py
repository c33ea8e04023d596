"""The flight log: a preallocated float64 table and its trajectory.csv.

Columns (world frame x east, y north, z up; aviation angles in degrees;
``nan`` where a set-point is not in use, e.g. course_cmd_deg in turn-rate
mode):

    t_s, x_m, y_m, z_m, vx_mps, vy_mps, vz_mps, roll_deg, pitch_deg, yaw_deg,
    airspeed_mps, alpha_deg, beta_deg, bank_cmd_deg, course_cmd_deg,
    course_deg, roll_rate_dps (d roll/dt), p_dps, q_dps, r_dps (FRD body rates),
    throttle, elevator_deg, aileron_deg, rudder_deg (source sign conventions),
    altitude_cmd_m, climb_cmd_mps, airspeed_cmd_mps, bank_demand_deg

``yaw_deg`` is the heading (clockwise from north); ``bank_cmd_deg`` is the
rate-limited bank command the roll loop flies and ``bank_demand_deg`` the
course loop's saturated demand before the rate limiter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLUMNS: tuple[str, ...] = (
    "t_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "roll_deg", "pitch_deg", "yaw_deg",
    "airspeed_mps", "alpha_deg", "beta_deg", "bank_cmd_deg", "course_cmd_deg",
    "course_deg", "roll_rate_dps", "p_dps", "q_dps", "r_dps",
    "throttle", "elevator_deg", "aileron_deg", "rudder_deg",
    "altitude_cmd_m", "climb_cmd_mps", "airspeed_cmd_mps", "bank_demand_deg",
)
INDEX = {name: i for i, name in enumerate(COLUMNS)}


class TrajectoryLog:
    """Append-only table with a fixed capacity that grows by doubling if exceeded."""

    def __init__(self, capacity: int = 1024) -> None:
        self._data = np.empty((max(int(capacity), 1), len(COLUMNS)), dtype=np.float64)
        self._n = 0

    def append(self, row) -> None:
        if self._n == self._data.shape[0]:
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self._n] = row
        self._n += 1

    def __len__(self) -> int:
        return self._n

    @property
    def array(self) -> np.ndarray:
        """The rows so far, shape (n, len(COLUMNS)) (a view; copy before keeping)."""
        return self._data[: self._n]

    def column(self, name: str) -> np.ndarray:
        if name not in INDEX:
            raise ValueError(f"TrajectoryLog.column = {name!r}: must be one of {list(COLUMNS)}")
        return self._data[: self._n, INDEX[name]]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self.column(name).copy() for name in COLUMNS}

    def write_csv(self, path: str | Path) -> Path:
        """Write trajectory.csv (header + one row per log sample, repr-exact 17 significant digits)."""
        path = Path(path)
        if path.is_dir() or path.suffix == "":
            path = path / "trajectory.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(path, self.array, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.17g")
        return path


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trajectory.csv back into column arrays."""
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    header = Path(path).read_text().splitlines()[0].split(",")
    return {name: arr[:, i] for i, name in enumerate(header)}
