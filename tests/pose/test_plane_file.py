"""Plane files: round trip and errors naming the file."""

import json

import pytest

from geolevel.errors import DatasetError
from geolevel.pose import Plane
from geolevel.pose.plane_file import load_plane, save_plane


def test_round_trip(tmp_path):
    save_plane(tmp_path / "p.json", Plane([0.0, -1.0, 0.0], 0.123))
    p = load_plane(tmp_path / "p.json")
    assert p.normal.tolist() == [0.0, -1.0, 0.0] and p.offset == pytest.approx(0.123)


@pytest.mark.parametrize("data, match", [({"normal": [0, 0, 1]}, "exactly `normal`"), ([1, 2], "exactly `normal`"),
                                         ({"normal": [0, 0, 0], "offset_mm": 1}, "normal"),
                                         ({"normal": [0, 0, 1], "offset_mm": "x"}, "p.json")])
def test_bad_files_name_the_file(tmp_path, data, match):
    (tmp_path / "p.json").write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=match):
        load_plane(tmp_path / "p.json")
