"""Tests of geolevel.pose_file: pose files in, pose files out."""

import json

import numpy as np
import pytest

from geolevel.errors import DatasetError
from geolevel.pose_file import load_pose


def test_a_pose_file_with_a_wrong_count_says_how_many_numbers_it_needs(tmp_path):
    p = tmp_path / "pose.json"
    p.write_text(json.dumps({"camera_from_container": [1.0, 2.0, 3.0]}))
    with pytest.raises(DatasetError, match=r"pose.json: `camera_from_container` must be 16 numbers \(a 4x4 matrix, row-major, mm\), got 3"):
        load_pose(p)
    p.write_text(json.dumps({"camera_from_container": np.eye(4).ravel().tolist()}))
    T, up = load_pose(p)
    assert np.allclose(T, np.eye(4)) and up is None
