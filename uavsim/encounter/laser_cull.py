"""Which single-ray lasers take the laser group's fast path, and what their rays can hit (the exact cull's
geometry)."""

from __future__ import annotations

from typing import Any

from uavsim.encounter.laser_kernel import CULL_EPS_M
from uavsim.world.assembly import World


def is_simple_laser(sensor: Any) -> bool:
    """A single-ray rangefinder without latency (the laser group hook's fast path applies)."""
    from sensors.devices.rangefinder import Rangefinder

    return isinstance(sensor, Rangefinder) and sensor.single_ray and sensor.config.latency_s == 0.0


_CULL_MAX_SPHERES = 1024  # above this many geoms the laser rays go straight to the ray cast


def cull_geometry(world: World) -> tuple[bool, list, list, list | None]:
    """What a laser ray can hit, for the exact cull of ``uavsim.encounter.laser_kernel.segment_may_hit``.

    (cull possible, planes [(c, n)], static bounding spheres [(c, r + eps)],
    linear movers [(a, v, r + eps)] or None). The geoms are those the
    raycaster sees (its static group, without the airframe body); movers are
    the raycaster's straight-line movers (any other motion: no cull). mj_ray
    culls by the same ``geom_rbound`` spheres, so a ray that enters none of
    them within max_range_m, and crosses no plane, is a miss.
    """
    import mujoco

    rc, model, data = world.raycaster, world.model, world.data
    mask = rc.static_geomgroup if rc.static_geomgroup is not None else rc.geomgroup
    planes, spheres = [], []
    for g in range(model.ngeom):
        grp = int(model.geom_group[g])
        if grp > 5 or not mask[grp] or int(model.geom_bodyid[g]) == rc.bodyexclude or rc.mover_start <= g < rc.mover_stop:
            continue
        c = tuple(float(v) for v in data.geom_xpos[g])
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE):
            planes.append(c + tuple(float(v) for v in data.geom_xmat[g].reshape(3, 3)[:, 2]))
        elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_HFIELD) or not model.geom_rbound[g] > 0:
            return False, [], [], None
        else:
            spheres.append(c + (float(model.geom_rbound[g]) + CULL_EPS_M,))
    linear = rc.linear_mover_spheres() if rc.n_movers else None
    if rc.n_movers and (rc.static_geomgroup is None or linear is None):
        return False, [], [], None
    movers = [r[:6] + (r[6] + CULL_EPS_M,) for r in linear] if rc.n_movers else None
    if len(spheres) + (len(movers) if movers else 0) > _CULL_MAX_SPHERES:
        return False, [], [], None  # very many geoms: the cull loop would cost more than mj_ray's own culling
    return True, planes, spheres, movers
