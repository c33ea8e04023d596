"""Shared types: Detection validation and the results.json shape."""

import json

import numpy as np
import pytest

from experiments.results import Check, read_results, write_results
from sensors.detection import Detection, Frame, frame_dimension


def test_detection_accepts_matching_shapes_and_rejects_others():
    d = Detection(t_s=1.0, sensor_id="radar_nose", frame=Frame.SPHERICAL,
                  value=[10.0, 0.1, -0.05], covariance=np.eye(3))
    assert d.value.shape == (3,) and d.covariance.shape == (3, 3)
    with pytest.raises(ValueError, match="Detection.value"):
        Detection(1.0, "x", Frame.IMAGE, [1.0, 2.0, 3.0], np.eye(2))
    with pytest.raises(ValueError, match="finite"):
        Detection(1.0, "x", Frame.WORLD, [np.nan, 0.0, 0.0], np.eye(3))
    with pytest.raises(ValueError, match="covariance"):
        Detection(1.0, "x", Frame.WORLD, [0.0, 0.0, 0.0], np.eye(2))
    assert frame_dimension(Frame.WORLD_STATE) == 6


def test_results_json_has_the_documented_shape(tmp_path):
    path = write_results(tmp_path, "demo", {"seed": 3}, {"rmse_m": np.float64(0.5)},
                         [Check("rmse", 0.5, "<= 1", "m", True)])
    doc = read_results(tmp_path)
    assert set(doc) == {"experiment", "provenance", "inputs", "figures", "checks", "findings"}
    assert doc["inputs"]["seed"] == 3 and "mujoco" in doc["inputs"]["versions"]
    import mujoco

    prov = doc["provenance"]
    assert prov["packages"]["mujoco"] == mujoco.__version__ and prov["seed"] == 3 and len(prov["config_hash"]) == 16
    assert doc["checks"][0] == {"name": "rmse", "value": 0.5, "target": "<= 1", "unit": "m", "passed": True}
    assert json.loads(path.read_text())["figures"]["rmse_m"] == 0.5
    with pytest.raises(ValueError, match="seed"):
        write_results(tmp_path, "demo", {}, {}, [])
