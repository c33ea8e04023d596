"""Shared helpers for the world/sensor tests (no tests here)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from dm_control import mjcf  # noqa: E402

from uavsim.paths import model_path  # noqa: E402
from uavsim.world.assembly import build_world  # noqa: E402


def standin_airframe() -> mjcf.RootElement:
    """A small airframe body: box fuselage (group 2), wing (group 3), the standard mount sites."""
    air = mjcf.RootElement(model="standin")
    b = air.worldbody.add("body", name="airframe", pos=[0, 0, 10])
    b.add("freejoint", name="root")
    b.add("geom", name="fuselage", type="box", size=[0.6, 0.08, 0.08], group=2, mass=3.0)
    b.add("geom", name="wing", type="box", size=[0.12, 1.0, 0.01], group=3, mass=1.0)
    for name, pos in [("radar_nose", (0.6, 0, 0)), ("laser_nose", (0.6, 0, -0.03)), ("laser_left", (0, 1.0, 0)),
                      ("laser_right", (0, -1.0, 0)), ("lidar_nose", (0.6, 0, 0.03)), ("camera_nose", (0.6, 0, -0.05)),
                      ("ultrasonic_nose", (0.6, 0, -0.06)), ("adsb_top", (0, 0, 0.1))]:
        b.add("site", name=name, pos=list(pos))
    return air


def real_airframe_path():
    return model_path("aircraft/aerosonde4/aerosonde4.xml")


def make_world(obstacles, airframe="standin", position=(0.0, 0.0, 50.0), **kw):
    air = standin_airframe() if airframe == "standin" else (real_airframe_path() if airframe == "real" else airframe)
    return build_world(obstacles, airframe=air, initial_position_m=position, **kw)
