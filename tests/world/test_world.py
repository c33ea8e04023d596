"""World building: airframe attachment, geom groups, truth in MJCF, mocap movers."""

import numpy as np
import pytest
from world_support import make_world, standin_airframe

from uavsim.paths import models_dir
from uavsim.world.assembly import build_world, load_obstacles, write_world
from uavsim.world.obstacles import Linear, Obstacle, Shape, Static, Waypoints

OBS = [Obstacle("tower", Shape.BOX, (2, 2, 20), Static((40, 0, 20))),
       Obstacle("plane", Shape.ELLIPSOID, (2, 1, 0.5), Linear((100, 10, 60), (-15, 0, 1)), cooperative=True),
       Obstacle("bird", Shape.SPHERE, (0.3,), Waypoints(((0, 50, 40), (20, 60, 45)), 8.0))]


def test_attach_airframe_prefix_groups_and_freejoint():
    w = make_world(OBS)
    assert w.airframe_prefix == "standin/"
    assert w.model.njnt == 1 and w.model.jnt_type[0] == 0  # one freejoint, on the attachment frame
    assert (w.world_group, w.mover_group) == (0, 1)
    assert w.raycaster.geomgroup.tolist() == [1, 1, 0, 0, 0, 0]
    assert w.raycaster.static_geomgroup.tolist() == [1, 0, 0, 0, 0, 0]
    assert [int(w.model.geom_group[w.obstacle_geom_ids[i]]) for i in range(3)] == [0, 1, 1]
    air = [g for g in range(w.model.ngeom) if w.model.geom(g).name.startswith("standin/")]
    assert air and all(w.model.geom_group[g] in (2, 3) for g in air)
    assert np.allclose(w.aircraft_pose()[0], [0, 0, 50])
    p, R = w.site_offset("radar_nose")
    assert np.allclose(p, [0.6, 0, 0]) and np.allclose(R, np.eye(3))
    with pytest.raises(ValueError, match=r"Mount.site = 'radar_tail'.*must be one of"):
        w.site_offset("radar_tail")


def test_real_airframe_attaches():
    w = make_world(OBS, airframe="real")
    assert w.airframe_prefix == "aerosonde4/"
    for site in ("radar_nose", "laser_left", "laser_right", "lidar_nose", "adsb_top"):
        w.site_offset(site)
    assert np.allclose(w.aircraft_pose()[0], [0, 0, 50])


def test_movers_follow_truth_through_mocap():
    w = make_world(OBS)
    assert w.mover_indices.tolist() == [1, 2]
    import mujoco
    for t in (0.0, 1.7, 4.0):
        w.set_time(t)
        mujoco.mj_kinematics(w.model, w.data)
        for i in (1, 2):
            assert np.allclose(w.data.geom_xpos[w.obstacle_geom_ids[i]], OBS[i].position_at(t), atol=1e-12)
    pos, vel = w.obstacle_states(1.0)
    assert np.allclose(vel[1], [-15, 0, 1]) and np.allclose(pos[0], [40, 0, 20])


def test_world_file_round_trip(tmp_path):
    se = Obstacle("rock", Shape.SUPERELLIPSOID, (3, 2, 2), Static((0, -40, 5)), exponents=(1.5, 1.5, 3))
    path = write_world(OBS + [se], tmp_path / "demo.xml")
    assert load_obstacles(path) == tuple(OBS + [se])
    w = build_world(world_xml=path, airframe=standin_airframe())
    assert w.obstacles == tuple(OBS + [se]) and w.chord_error_m[3] > 0
    assert w.model.geom("rock").type == 7  # mjGEOM_MESH
    assert [int(w.model.geom_group[w.model.geom(o.name).id]) for o in OBS] == [w.world_group, w.mover_group, w.mover_group]


def test_example_worlds_load():
    files = sorted((models_dir() / "worlds").glob("*.xml"))
    assert len(files) >= 3
    for f in files:
        w = build_world(world_xml=f, airframe=standin_airframe())
        assert len(w.obstacles) > 0


def test_repeated_builds_share_the_assembled_xml_and_fly_identically():
    """build_world caches the assembled MJCF by its inputs (not the compiled model): a second build of
    the same world is a fresh MjModel/MjData from the same XML, and the same encounter flies bit for bit."""
    import json
    from pathlib import Path

    import uavsim.world.assembly as w
    from uavsim.encounter.closed_loop import run_encounter
    from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict, set_path

    s = load_scenario(Path(__file__).resolve().parents[2] / "uavsim" / "scenarios" / "standard.toml")
    s = scenario_from_dict(set_path(scenario_to_dict(s), "duration_s", 8.0))
    w._ASSEMBLED.clear()
    a = run_encounter(s, record=False)
    assert len(w._ASSEMBLED) == 1
    b = run_encounter(s, record=False)
    assert len(w._ASSEMBLED) == 1  # served from the cache
    for k in a.trajectory:
        np.testing.assert_array_equal(a.trajectory[k], b.trajectory[k])
    assert json.dumps(a.metrics.as_dict()) == json.dumps(b.metrics.as_dict())
    other = scenario_from_dict(set_path(scenario_to_dict(s), "obstacles[0].position_m", [0.0, 310.0, 100.0]))
    run_encounter(other, record=False)
    assert len(w._ASSEMBLED) == 2  # another world, another entry


def test_a_bad_world_file_is_a_clear_error_naming_the_file(tmp_path):
    path = write_world(OBS, tmp_path / "w.xml")
    text = path.read_text()
    (tmp_path / "truncated.xml").write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match=r"world file .*truncated\.xml.*not a readable MJCF world"):
        load_obstacles(tmp_path / "truncated.xml")
    import json
    import re

    m = re.search(r'data="([^"]*)"', text)
    import html

    truth = json.loads(html.unescape(m.group(1)))
    del truth[1]["motion"]
    bad = text.replace(m.group(1), html.escape(json.dumps(truth), quote=True))
    (tmp_path / "nomotion.xml").write_text(bad)
    with pytest.raises(ValueError, match=r"nomotion\.xml.*obstacle truth \[1\]: missing 'motion'"):
        load_obstacles(tmp_path / "nomotion.xml")
    with pytest.raises(ValueError, match="no such file"):
        load_obstacles(tmp_path / "missing.xml")
