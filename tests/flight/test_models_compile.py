"""Every MJCF under models/ compiles and steps without MuJoCo warnings; the airframe attaches into a world."""

import os

import mujoco
import numpy as np
import pytest

from uavsim.paths import models_dir

os.environ.setdefault("MUJOCO_GL", "disable")

SCENES = sorted(str(p.relative_to(models_dir())) for p in models_dir().glob("aircraft/*/*.xml")) + sorted(
    str(p.relative_to(models_dir())) for p in models_dir().glob("worlds/*.xml"))


def _warnings(data):
    return {mujoco.mjtWarning(i).name: int(n) for i, n in enumerate(data.warning.number) if n}


@pytest.mark.parametrize("rel", SCENES)
def test_scene_compiles_and_steps_without_warnings(rel):
    model = mujoco.MjModel.from_xml_path(str(models_dir() / rel))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert _warnings(data) == {}
    assert model.opt.density == 0.0, "MuJoCo's fluid drag must stay off (aerodynamics are applied explicitly)"


def test_airframe_model_conventions():
    model = mujoco.MjModel.from_xml_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "airframe")
    assert bid > 0 and model.body_mass[bid] == pytest.approx(4.0)
    assert model.jnt_type[model.body_jntadr[bid]] == mujoco.mjtJoint.mjJNT_FREE
    # principal moments obey the triangle inequality
    i1, i2, i3 = sorted(model.body_inertia[bid])
    assert i1 + i2 > i3
    for site in ("radar_nose", "laser_nose", "laser_left", "laser_right", "lidar_nose", "camera_nose",
                 "ultrasonic_nose", "adsb_top"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) >= 0, site
    groups = {int(model.geom_group[g]) for g in range(model.ngeom) if model.geom_bodyid[g] == bid}
    assert groups == {2, 3}
    for g in range(model.ngeom):
        if model.geom_group[g] == 2:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0


def test_airframe_attaches_into_a_world_with_a_prefix():
    from dm_control import mjcf

    from uavsim.flight.flight_scenario import FlightScenario
    from uavsim.flight.runner import Runner

    arena = mjcf.RootElement(model="world")
    arena.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 1])
    aircraft = mjcf.from_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    aircraft.find("joint", "root").remove()
    frame = arena.worldbody.attach(aircraft)
    frame.add("freejoint")
    model = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    data = mujoco.MjData(model)
    runner = Runner(FlightScenario(duration_s=3.0), model, data)
    assert runner.prefix == "aerosonde4/"
    assert runner.site_id("radar_nose") == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "aerosonde4/radar_nose")
    log = runner.run()
    assert abs(log.column("z_m")[-1] - 100.0) < 0.5
    assert abs(log.column("airspeed_mps")[-1] - 12.0) < 0.2
    assert _warnings(data) == {}
