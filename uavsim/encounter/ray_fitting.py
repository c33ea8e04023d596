"""Safe shape fits of the tracks from the beam sensors' rays as cast (``[shape_fitting] fitter = "rays"``).

The closed loop's ``fitter = "points"`` fits each track's range returns as points
(``sensors.shapes.fitting.fit_superellipsoid``). With ``"rays"`` the fitter is
``sensors.shapes.safe_fit.fit_rays``: it takes the rays as cast, hits and misses,
and returns a shape that holds the obstacle (each semi-axis observed / bounded /
unbounded). This module keeps the rays and fits them per track:

- **Rays kept** (last ``WINDOW_S``): the hits of the beam sensors (single-ray
  rangefinders and lidars; ``is_beam_sensor``) from their detections (origin =
  sensor position, direction and range of the measured point, so the hits are
  the points the ``"points"`` fitter uses) and their misses, given by the
  devices' ``miss_sink`` (``LaserGroupHook``, ``Lidar``): each ray cast that
  found no return within the sensor's reach, with its origin and direction in
  the world frame. The laser rays the group's exact cull drops (they enter no
  geom's bounding sphere within reach) are misses too, and given: a near miss
  is free space just beside the obstacle (a ball's bounding sphere is the
  ball). The compiled loop gives them as the laser group's own tick would
  (``LaserGroupHook.give_miss_rows``), in the same order. Radar returns are not
  rays with a known beam (their angle error, degrees, would make the ray up to
  the return a wrong free-space constraint): they are not fitted here, and a
  track only a radar sees keeps the closed loop's point fit. Rangefinders with a cone
  beam or latency give no misses (fewer constraints, never a wrong one).
- **Association** (each fitting tick): a point tracker splits a large or
  densely scanned obstacle into several tracks, the young ones with large
  velocity errors. The tracks within ``max_range_m`` of the aircraft are
  taken in order of their credible velocity std (below), smallest first;
  each takes the hits
  not yet taken whose point lies within ``association_radius_m`` of its
  position extrapolated to the hit's time, moves them to the fit time with its
  velocity and splits them into obstacles by single linkage (``LINK_M``,
  ``sensors.shapes.clustering.euclidean_clusters``); each group of at least
  ``min_points`` hits is fitted with the misses whose segment (origin to
  origin + max range x direction) passes within ``association_radius_m`` +
  the group's radius of the group's centre at the ray's time. Then every
  track takes the fit of the nearest obstacle fitted in the tick (within
  ``association_radius_m`` of its hits): a fragment track holds the whole
  obstacle, fitted with the most credible velocity near it, not only the
  returns nearest to it (the points fitter gives each return to its nearest
  track). Two obstacles closer than ``LINK_M`` are one group: one
  superellipsoid need not hold both.
- **Motion**: each ray is moved to the fit time with the track velocity
  (origin and hit alike), so a moving obstacle's rays are those of one shape.
  The velocity's own error moves an old ray by sigma_v x age. sigma_v is the
  *credible* std (``credible_sigma_v``): the filter's largest velocity std,
  but at least D / (track age), D = 2 ``max_semi_axis_m`` (the aircraft
  class's largest extent). A point filter on an extended obstacle follows a
  return that slides over its surface (a scan line over a face, a laser
  spot over a ball), up to D over the track's age, so its velocity can be
  off by D / age whatever its covariance says: in the closed loop, tracks
  0.2-0.9 s old were 7-40 m/s off with filter stds of 0.4-0.8 m/s, and
  their rays, moved 0.5 s, lay metres off the obstacle. Rays are kept up to
  the age where sigma_v x age reaches ``MOTION_SIGMA_MAX_M`` (at most
  ``WINDOW_S``); where that window holds fewer than ``min_points`` hits,
  the newest ``min_points`` hits of the filter's own window are taken
  instead, and their motion error beyond ``MOTION_SIGMA_MAX_M`` is carried
  by the planner's sphere (``RayFit.motion_m`` = ``MOTION_K`` x the excess,
  added to its radius: the shape cannot hold an obstacle its rays were moved
  off). The fit's range sigma is sqrt(sigma_r^2 + min(sigma_v x age_max,
  ``MOTION_SIGMA_MAX_M``)^2) (the misses' tolerance and the margins grow with
  it: a wrong free-space constraint would cut into the obstacle, a larger
  tolerance only lets the shape grow).
- **Scans** (``fit_rays`` takes each scan's silhouette between its misses and
  hits, as one beam grid): keyed on the sensor's own sweep, a lidar's sweep
  index k // rays_per_sweep of its ray number k = round(t rate_hz) (a sweep
  lasts 20 ms at 50 sweeps/s), and each cast of a single-ray rangefinder
  its own scan (its consecutive rays leave from points metres apart along
  the flight path: the gap between a hit and a miss is the aircraft's
  travel, not an angle of one grid, so they carry no silhouette). A fit
  takes whole scans: the newest scans whose hits number at most
  ``max_points`` (at least the newest one). A scan cut by a count would
  leave a miss next to the gap of its removed hits, whose "silhouette"
  then lies inside the obstacle.
- **Size prior per class**: a track whose speed is at most
  ``stationary_speed_mps`` is a structure, whose hidden axes may reach
  ``max_semi_axis_stationary_m``; a faster one an aircraft
  (``max_semi_axis_m``). A structure is fitted with the aircraft prior
  first; where an axis then ends at that prior, it is refitted with its own,
  kept if that fit holds ``HOLDS_MIN`` of the first (growing one hidden
  axis to a large prior first can let free space stop the others short of
  the obstacle); else the shape is the first fit's and the planner's sphere
  the one holding both fits' spheres (``enclosing_sphere``: a structure the
  aircraft prior cannot hold, a tower, stays held). ``RayFit.prior_class``
  says which prior was used ("moving", "stationary", "either": both).
- **Budget**: the points fitter's (``ShapeFittingConfig``): at most one fit per
  track and tick, within ``max_range_m``, with >= ``min_points`` hits, a refit
  only with enough new hits; the newest whole scans of at most
  ``max_points`` hits and the newest ``MAX_MISSES`` misses. Each refit is warm-started from the previous
  estimate carried along by the track velocity (``SafeFit.estimate``), with the
  along-beam polish of ``OnlineRayFitter`` when that fit's depth was observed.
  The range sigma is the beam sensors' largest; misses are free space up to
  the smallest reach (a conservative length).

The planner gets a sphere (``uavsim.encounter.perception``), as it gets the
point fit's: the safe shape's bounding sphere, or, where a semi-axis across
the rays is bounded only by the size prior, the sphere that holds the shape
wherever along that axis it would still hold the hits (``planner_sphere``: the
rays of a scan plane cutting a ball above or below its centre are the same), radius
+ ``RayFit.motion_m``. A track with no ray fit keeps its point fit
(``uavsim.encounter.closed_loop``): in the loop, at the ray fits' times,
the point fit of the same track held the obstacle less often than the ray
fit's sphere, and the ``prior_radius_m`` sphere at the track never (notes
of issue 19), so a ray fit is given whenever one is made. The tracks sharing
one ray fit are one obstacle for the planner, moving with the velocity its
rays were moved with (``RayFit.velocity_mps``, ``RayFit.track_id``): a young
fragment track's own velocity can be tens of m/s off, and moved with it the
shared sphere became a phantom obstacle crossing the aircraft's path.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from sensors.detection import Detection
from sensors.devices.laser_group import miss_rows_as_rays
from sensors.devices.lidar import Lidar
from sensors.devices.rangefinder import Rangefinder
from sensors.frames import detection_point_world
from sensors.shapes.clustering import euclidean_clusters
from sensors.shapes.fitting import FitConfig
from sensors.shapes.safe_fit import SafeFit, SafetyConfig, fit_rays
from sensors.shapes.scoring import sample_interior

__all__ = ["WINDOW_S", "MAX_MISSES", "MOTION_SIGMA_MAX_M", "MOTION_K", "LINK_M", "HOLDS_MIN", "ACROSS_COS", "RayFit",
           "RayFitting", "credible_sigma_v", "enclosing_sphere", "is_beam_sensor", "planner_sphere", "whole_scans",
           "holds"]

WINDOW_S = 3.0  # rays kept [s] (the points fitter's window)
MAX_MISSES = 1500  # newest misses per track and fit
LINK_M = 2.0  # hits (moved to the fit time) closer than this are of one obstacle (single linkage)
MOTION_SIGMA_MAX_M = 0.5  # rays older than this / sigma_v [s] are not used (their motion error)
HOLDS_MIN = 0.75  # a structure's fit with its larger prior is taken if it holds this share of the aircraft-prior fit


MOTION_K = 3.0  # the planner's sphere takes the rays' motion error beyond MOTION_SIGMA_MAX_M at this many sigma


def credible_sigma_v(sigma_v: float, age_s: float, extent_m: float) -> float:
    """The velocity std [m/s] a track's rays are moved with: its filter's ``sigma_v``, but at least
    ``extent_m`` / ``age_s`` (a point filter on an extended obstacle follows a return that slides over its
    surface, up to its extent over the track's age: a velocity error its covariance does not hold)."""
    return max(float(sigma_v), float(extent_m) / max(float(age_s), 1e-3))


def is_beam_sensor(sensor: Any) -> bool:
    """A sensor whose rays are known as cast: a single-ray rangefinder or a lidar."""
    return isinstance(sensor, Lidar) or (isinstance(sensor, Rangefinder) and sensor.single_ray)


@dataclass
class RayFit:
    """One track's fit as the planner reads it (``center_m``, ``t_ref_s``, ``bounding_radius_m``: the
    planner's sphere, ``planner_sphere``) and the safe fit itself (``safe``; ``shape`` is its safe shape)."""

    center_m: np.ndarray
    t_ref_s: float
    bounding_radius_m: float
    shape: Any
    safe: SafeFit
    n_hits: int
    n_misses: int
    range_sigma_m: float  # the fit's range sigma: the sensors' with the motion error (module docstring)
    hits_m: np.ndarray  # the hit points fitted, moved to t_ref_s with the track velocity (n_hits, 3) [m]
    prior_class: str  # "stationary", "moving" or "either": whose size prior bounded the hidden axes (module docstring)
    mirrored: tuple[int, ...] = ()  # the semi-axes the planner's sphere holds on both sides of the hits
    motion_m: float = 0.0  # the rays' motion error beyond MOTION_SIGMA_MAX_M, added to the planner's radius [m]
    velocity_mps: np.ndarray | None = None  # the velocity the rays were moved with: the obstacle's for the planner
    track_id: int | None = None  # the track whose velocity that is (the planner's one obstacle for the fit)


NCOL = 12  # a ray's row: time, sensor index, origin (3), direction (3), range (inf: miss), 2 unused, scan key


class _Buffer:
    """Growing arrays of rays (rows of ``NCOL``: time, sensor index, origin (3), direction (3), range (inf:
    miss) in columns 0-8, the scan key in the last)."""

    def __init__(self) -> None:
        self._rows: list[np.ndarray] = []
        self.data = np.zeros((0, NCOL))

    def add(self, rows: np.ndarray) -> None:
        self._rows.append(rows)

    def pack(self, t_cut: float) -> np.ndarray:
        if self._rows:
            self.data = np.vstack([self.data, *self._rows])
            self._rows = []
        self.data = self.data[self.data[:, 0] >= t_cut]
        return self.data


class RayFitting:
    """The ray store and the per-track safe fits of one closed loop (see the module docstring)."""

    def __init__(self, sf, sensors: Sequence[Any], hooks: Sequence[Any], seed: int) -> None:
        self.sf = sf
        beams = [s for s in sensors if is_beam_sensor(s)]
        self._index = {s.sensor_id: k for k, s in enumerate(beams)}
        # scan keys: a lidar's rate and rays per sweep (its sweep index); a single-ray rangefinder's none
        self._sweep = [(float(s.config.rate_hz), int(s.config.rays_per_sweep)) if isinstance(s, Lidar) else None
                       for s in beams]
        self.max_range_m = min((float(s.config.max_range_m) for s in beams), default=1.0)
        sigma = max((float(s.config.sigma_range_m) for s in beams), default=0.1)
        self.config = FitConfig(range_sigma_m=sigma, max_points=sf.max_points, max_nfev=sf.max_nfev)
        fam = sf.exponent_family
        self.safety = SafetyConfig(max_semi_axis_m=sf.max_semi_axis_m, exponent_family=fam)   # the aircraft class's prior
        self.safety_stationary = SafetyConfig(max_semi_axis_m=sf.max_semi_axis_stationary_m, exponent_family=fam)
        self.seed = int(seed)
        self.hits, self.misses = _Buffer(), _Buffer()
        self._raw_misses: list[tuple] = []   # (sensor id or ids, t (n,), origins (n, 3), directions (n, 3)) as given
        self.fits: dict[int, RayFit] = {}
        self._fit_n: dict[int, tuple[float, int]] = {}
        self.n_bad_fits = 0
        for hook in hooks:   # the laser groups give their misses; a lidar's own hook calls Lidar.measure
            if hasattr(hook, "miss_sink"):
                hook.miss_sink = self._miss
                hook.miss_block_sink = self._miss_block
            for h in getattr(hook, "hooks", ()):
                if isinstance(h.sensor, Lidar):
                    h.sensor.miss_sink = self._miss

    # ------------------------------------------------------------ rays in
    def scan_key(self, k: int, t_s: np.ndarray) -> np.ndarray:
        """The scan key of sensor k's rays cast at ``t_s`` (module docstring): a lidar's sweep index, a
        single-ray rangefinder's cast time (each cast its own scan)."""
        t = np.asarray(t_s, dtype=float)
        sw = self._sweep[k]
        if sw is None:
            return t.copy()
        rate, per = sw
        return np.floor_divide(np.rint(t * rate), float(per))

    def _miss(self, sensor_id: str | Sequence[str], t_s: np.ndarray, origins: np.ndarray,
              directions: np.ndarray) -> None:
        """The devices' miss sink: rays cast at ``t_s`` (n,) that found nothing, by one sensor or by one
        sensor per ray (a sequence of ids: ``LaserGroupHook.give_miss_rows``). Kept as given, in order, and
        made into rows when a fit needs them (``_rows_of_misses``): the sink is called at hundreds of Hz."""
        self._raw_misses.append((sensor_id, t_s, origins, directions))

    def _miss_block(self, member_ids: tuple[str, ...], rows: np.ndarray) -> None:
        """A laser group's block of misses (``LaserGroupHook.give_miss_rows``): (k, 1 + 6 m) rows of a tick
        each, its time and each member's origin and direction; the rays in tick, then member order."""
        self._raw_misses.append((member_ids, rows, None, None))

    def _rows_of_misses(self) -> None:
        """The misses given since the last fit as rows of ``self.misses``, in the order given."""
        raw, self._raw_misses = self._raw_misses, []
        if not raw:
            return
        raw = [miss_rows_as_rays(sid, t) if o is None else (sid, t, o, d) for sid, t, o, d in raw]   # blocks
        index = self._index
        ks: list[int] = []
        for sid, t, _, _ in raw:
            if isinstance(sid, str):
                ks.extend([index.get(sid, -1)] * len(t))
            else:
                ks.extend(index.get(s, -1) for s in sid)
        k = np.array(ks, dtype=int)
        t = np.concatenate([r[1] for r in raw])
        o = np.concatenate([r[2] for r in raw])
        d = np.concatenate([r[3] for r in raw])
        keep = k >= 0
        if not np.all(keep):
            k, t, o, d = k[keep], t[keep], o[keep], d[keep]
        rows = np.empty((len(t), NCOL))
        rows[:, 0], rows[:, 1], rows[:, 2:5], rows[:, 5:8] = t, k, o, d
        rows[:, 8:11] = np.inf
        for j in np.unique(k).tolist():
            at = k == j
            rows[at, 11] = self.scan_key(j, t[at])
        self.misses.add(rows)

    def take(self, d: Detection) -> None:
        """One range detection (a hit if its sensor is a beam sensor; others are ignored)."""
        k = self._index.get(d.sensor_id)
        if k is None:
            return
        o = np.asarray(d.sensor_position_m, dtype=float)
        p = detection_point_world(d)
        u = p - o
        r = float(np.linalg.norm(u))
        if not r > 0.0:
            return
        row = np.empty((1, NCOL))
        row[0, 0], row[0, 1], row[0, 2:5], row[0, 5:8], row[0, 8:11] = d.t_s, k, o, u / r, r
        row[0, 11] = self.scan_key(k, np.array([d.t_s]))[0]
        self.hits.add(row)

    # ------------------------------------------------------------ fitting
    def fit_tick(self, t_s: float, tracks, own_position: np.ndarray) -> dict[int, RayFit]:
        """Refit the tracks due at ``t_s``; returns the fits made in this tick (track id -> RayFit)."""
        sf = self.sf
        live = {tr.track_id for tr in tracks}
        for tid in [k for k in self.fits if k not in live]:
            del self.fits[tid]
            self._fit_n.pop(tid, None)
        cut = t_s - WINDOW_S
        self._rows_of_misses()
        H, M = self.hits.pack(cut), self.misses.pack(cut)
        made: dict[int, RayFit] = {}
        if not tracks or not len(H):
            return made
        pos = np.array([tr.position_m for tr in tracks])
        vel = np.array([tr.velocity_mps for tr in tracks])
        tref = np.array([tr.t_s for tr in tracks])
        th = H[:, 0]
        pts = H[:, 2:5] + H[:, 5:8] * H[:, 8:9]
        now = pos + vel * (t_s - tref)[:, None]
        sig_v = np.array([math.sqrt(max(float(np.max(np.diag(tr.covariance)[3:6])), 0.0)) for tr in tracks])
        live_near = np.linalg.norm(now - own_position, axis=1) <= sf.max_range_m  # far tracks are not fitted
        taken = np.zeros(len(th), dtype=bool)
        groups_made: list[tuple[np.ndarray, RayFit]] = []
        # each track's velocity std as credible (credible_sigma_v), then the tracks in its order, smallest first
        near_all, sv_all = {}, sig_v.copy()
        for j in np.flatnonzero(live_near).tolist():
            pred = pos[j][None, :] + vel[j][None, :] * (th - tref[j])[:, None]
            near_all[j] = np.linalg.norm(pts - pred, axis=1) <= sf.association_radius_m
            sv_all[j] = credible_sigma_v(sig_v[j], float(getattr(tracks[j], "age_s", math.inf)),
                                         2.0 * sf.max_semi_axis_m)   # the aircraft class's largest extent
        for j in np.argsort(sv_all, kind="stable").tolist():
            if not live_near[j]:
                continue
            tr = tracks[j]
            near = ~taken & near_all[j]
            sv = float(sv_all[j])
            age_max = WINDOW_S if sv * WINDOW_S <= MOTION_SIGMA_MAX_M else MOTION_SIGMA_MAX_M / sv
            sel = near & (th >= t_s - age_max)
            if int(np.sum(sel)) < sf.min_points:
                # too few hits within the credible window: the newest min_points hits of the track's own window
                # (its filter's std), their motion error beyond MOTION_SIGMA_MAX_M carried by the planner's sphere
                a_f = WINDOW_S if sig_v[j] * WINDOW_S <= MOTION_SIGMA_MAX_M else MOTION_SIGMA_MAX_M / sig_v[j]
                own = near & (th >= t_s - a_f)
                if int(np.sum(own)) >= sf.min_points:
                    t_k = float(np.sort(th[own])[-sf.min_points])
                    age_max = t_s - t_k
                    sel = near & (th >= t_k)
            taken |= sel   # the hits are this track's to fit (a less certain track near it gets its fits)
            n_sel = int(np.sum(sel))
            t_last, n_last = self._fit_n.get(tr.track_id, (-math.inf, 0))
            n_new = int(np.sum(sel & (th > t_last)))
            if n_sel < sf.min_points or n_new < max(sf.min_points, sf.min_new_fraction * n_last):
                continue
            self._fit_n[tr.track_id] = (float(np.max(th[sel])), min(n_sel, sf.max_points))
            fresh = M[M[:, 0] >= t_s - age_max]
            idx = np.flatnonzero(sel)
            moved = pts[idx] + vel[j][None, :] * (t_s - th[idx])[:, None]
            stationary = float(np.linalg.norm(vel[j])) <= sf.stationary_speed_mps
            for g in euclidean_clusters(moved, LINK_M, min_points=sf.min_points):
                g = np.asarray(g)[whole_scans(H[idx[g]], sf.max_points)]
                hits = H[idx[g]]
                centre = moved[g].mean(axis=0)
                reach = sf.association_radius_m + float(np.max(np.linalg.norm(moved[g] - centre, axis=1)))
                misses = fresh[self._near_segment(fresh, centre, vel[j], t_s, reach)][-MAX_MISSES:]
                motion = sv * min(age_max, t_s - float(hits[0, 0]))   # the velocity's error over the rays' age [m]
                sigma = math.hypot(self.config.range_sigma_m, min(motion, MOTION_SIGMA_MAX_M))
                fit = self._fit(t_s, tr.track_id, vel[j], hits, misses, sigma, moved[g], stationary,
                                MOTION_K * max(motion - MOTION_SIGMA_MAX_M, 0.0))
                if fit is not None:
                    groups_made.append((moved[g], fit))
        if not groups_made:
            return made
        # every track near the aircraft takes the fit of the nearest obstacle fitted now (within the radius)
        for k in np.flatnonzero(live_near).tolist():
            gap = [float(np.min(np.linalg.norm(P - now[k], axis=1))) for P, _ in groups_made]
            g = int(np.argmin(gap))
            if gap[g] <= sf.association_radius_m:
                self.fits[tracks[k].track_id] = made[tracks[k].track_id] = groups_made[g][1]
        return made

    def _near_segment(self, M: np.ndarray, p: np.ndarray, v: np.ndarray, t_ref: float, radius_m: float) -> np.ndarray:
        """Which misses' segments pass within ``radius_m`` of p + v (t - t_ref) at their time t."""
        c = p[None, :] + v[None, :] * (M[:, 0:1] - t_ref)
        s = np.clip(np.sum((c - M[:, 2:5]) * M[:, 5:8], axis=1), 0.0, self.max_range_m)
        return np.linalg.norm(M[:, 2:5] + M[:, 5:8] * s[:, None] - c, axis=1) <= radius_m

    def _fit(self, t_s: float, track_id: int, v: np.ndarray, hits: np.ndarray, misses: np.ndarray,
             sigma_m: float, moved: np.ndarray, stationary: bool = False, motion_m: float = 0.0) -> RayFit | None:
        """The safe fit of one obstacle's rays, moved to ``t_s`` with velocity ``v`` (``moved``: its hit points
        so moved), warm-started from the track's last fit if that lies on these hits; None if it fails."""
        rays = np.vstack([hits, misses])
        shift = v[None, :] * (t_s - rays[:, 0])[:, None]
        _, scan_ids = np.unique(rays[:, [1, NCOL - 1]], axis=0, return_inverse=True)
        prev = self.fits.get(track_id)
        init, mode = None, None
        if prev is not None and float(np.min(np.linalg.norm(
                moved - (prev.center_m + v * (t_s - prev.t_ref_s)), axis=1))) <= prev.bounding_radius_m + LINK_M:
            est = prev.safe.estimate
            c = np.asarray(est.center_m) + v * (t_s - prev.t_ref_s)
            init = dataclasses.replace(est, center_m=tuple(c))
            if not prev.safe.fit.safe_depth_used and self.config.polish_residual:
                mode = self.config.polish_residual
        cfg = dataclasses.replace(self.config, range_sigma_m=sigma_m)
        args = (rays[:, 2:5] + shift, rays[:, 5:8], rays[:, 8], self.max_range_m, cfg)
        kw = dict(init=init, seed=self.seed + track_id, scan_ids=scan_ids.reshape(-1), hit_residual=mode)
        try:
            safe = fit_rays(*args, self.safety, **kw)
        except ValueError:
            return None
        prior_class = "moving"
        if stationary and any(a.status == "unbounded" or a.source == "prior" for a in safe.axes):
            # a structure: the data bound an axis only by the aircraft's prior; the structures' prior is taken
            # if its fit holds the aircraft-prior fit (growing one hidden axis to a large prior first can let
            # free space stop the others short of the obstacle: then the larger prior is no safer)
            try:
                big = fit_rays(*args, self.safety_stationary, **kw)
            except ValueError:
                big = None
            if big is not None and holds(big.shape, safe.shape, self.seed + track_id) >= HOLDS_MIN:
                safe, prior_class = big, "stationary"
            elif big is not None:
                other, prior_class = big, "either"
        sh = safe.shape
        h = np.isfinite(rays[:, 8])
        origin = np.mean(rays[h, 2:5] + shift[h], axis=0)
        centre, radius, mirrored = planner_sphere(sh, safe.axes, moved, origin)
        if prior_class == "either":   # a structure or not: the sphere that holds both fits' spheres
            c2, r2, _ = planner_sphere(other.shape, other.axes, moved, origin)
            centre, radius = enclosing_sphere(centre, radius, c2, r2)
        radius += motion_m
        if not (math.isfinite(radius) and radius <= self.sf.max_fit_radius_m and np.all(np.isfinite(centre))):
            self.n_bad_fits += 1
            return None
        return RayFit(centre, t_s, radius, sh, safe, len(hits), len(misses), sigma_m, moved, prior_class, mirrored,
                      motion_m, np.array(v, dtype=float), int(track_id))


ACROSS_COS = 0.5  # an axis more than 60 deg off the line of sight runs across the rays


def planner_sphere(shape, axes, hits: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, float, tuple[int, ...]]:
    """The sphere the planner is given for a safe shape: (centre [m], radius [m], mirrored axes).

    Its bounding sphere, unless a semi-axis that runs across the rays (more than 60 deg off the line
    of sight from ``origin``, the mean sensor position) is bounded only by the size prior (status
    "unbounded" or source "prior" / "size bound"): the rays then cannot tell on which side of the hits the
    obstacle lies (a scan plane cutting a ball above or below its centre), and the safe fitter may have
    grown that axis on the wrong side, or (grown symmetric about them) the obstacle may reach up to twice its
    semi-axis s_e on one side. The sphere then holds the shape at every place along each such axis e where
    it still holds the hits' plane: its centre within s_e of the hits' mean along e (its mirror images
    across the hits among them) and where it lies. Centre c' = c moved by d_e = mean(hits . e) - c . e along
    each e, radius R + |(max(s_e, |d_e|))_e| (R: the shape's bounding radius; every such centre lies within
    that of c'). An axis along the view (a hidden depth) is not mirrored: the hit rays bound its near side.
    """
    c = np.asarray(shape.center_m, dtype=float)
    frame = shape.rotation.T   # rows: the shape's axes in the world frame
    view = np.asarray(origin, dtype=float) - c
    view = view / max(float(np.linalg.norm(view)), 1e-9)
    new = c.copy()
    reach = np.zeros(3)
    mirrored = []
    for i, a in enumerate(axes):
        if (a.status == "unbounded" or a.source in ("prior", "size bound")) and abs(float(frame[i] @ view)) < ACROSS_COS:
            off = float(np.mean(hits @ frame[i])) - float(c @ frame[i])
            new += frame[i] * off
            reach[i] = max(float(shape.sizes_m[i]), abs(off))  # the shape itself too, wherever it lies
            mirrored.append(i)
    return new, float(shape.bounding_radius_m) + float(np.linalg.norm(reach)), tuple(mirrored)


def enclosing_sphere(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> tuple[np.ndarray, float]:
    """The smallest sphere (centre [m], radius [m]) holding the spheres (c1, r1) and (c2, r2)."""
    c1, c2 = np.asarray(c1, dtype=float), np.asarray(c2, dtype=float)
    d = float(np.linalg.norm(c2 - c1))
    if d + r2 <= r1:
        return c1.copy(), float(r1)
    if d + r1 <= r2:
        return c2.copy(), float(r2)
    r = 0.5 * (d + r1 + r2)
    return c1 + (c2 - c1) * ((r - r1) / d), r


def holds(outer, inner, seed: int, n: int = 2000) -> float:
    """Share of ``inner``'s volume inside ``outer`` (``n`` points uniform in ``inner``, seeded)."""
    return float(np.mean(outer.contains(sample_interior(inner, n, np.random.default_rng(seed)))))


def whole_scans(rays: np.ndarray, max_hits: int) -> np.ndarray:
    """Indices (ascending) of the rows of ``rays`` (rows of ``NCOL``) in the newest whole scans (sensor index,
    scan key) whose rows number at most ``max_hits``; at least the newest scan."""
    _, scan, counts = np.unique(rays[:, [1, NCOL - 1]], axis=0, return_inverse=True, return_counts=True)
    scan = scan.reshape(-1)
    newest = np.full(len(counts), -np.inf)
    np.maximum.at(newest, scan, rays[:, 0])
    order = np.argsort(-newest, kind="stable")
    keep = np.cumsum(counts[order]) <= max_hits
    keep[0] = True
    return np.flatnonzero(np.isin(scan, order[keep]))
