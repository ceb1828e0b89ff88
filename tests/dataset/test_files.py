import numpy as np
import pytest

from geolevel.dataset.files import (
    output_path,
    read_depth_raw,
    read_json,
    read_mask,
    read_rgb,
    write_depth_raw,
    write_json,
    write_mask,
    write_rgb,
)
from geolevel.errors import DatasetError, MissingFileError


def test_json_round_trip_full_precision(tmp_path):
    data = {"1": [0.1 + 0.2, 1e-17, -123456.789012345678], "x": {"y": [1, 2]}}
    path = tmp_path / "a" / "b.json"  # folders are created
    write_json(path, data)
    assert read_json(path) == data


def test_read_json_errors(tmp_path):
    with pytest.raises(MissingFileError, match=r"nope.json does not exist"):
        read_json(tmp_path / "nope.json")
    assert read_json(tmp_path / "nope.json", required=False) is None
    bad = tmp_path / "bad.json"
    bad.write_text('{"a": ')
    with pytest.raises(DatasetError, match=r"bad.json: not valid JSON"):
        read_json(bad)
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DatasetError, match=r"bad.json: not valid JSON"):
        read_json(bad)


def test_rgb_round_trip_is_rgb_not_bgr(tmp_path, rng):
    rgb = rng.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    rgb[0, 0] = [255, 0, 0]
    write_rgb(tmp_path / "im" / "x.png", rgb)
    back = read_rgb(tmp_path / "im" / "x.png")
    np.testing.assert_array_equal(back, rgb)
    assert back[0, 0].tolist() == [255, 0, 0]


def test_rgb_errors(tmp_path):
    with pytest.raises(DatasetError, match=r"x.png: rgb must be an \(H, W, 3\) uint8 array, got float64 \(2, 2, 3\)"):
        write_rgb(tmp_path / "x.png", np.zeros((2, 2, 3)))
    with pytest.raises(DatasetError, match=r"rgb must be an \(H, W, 3\) uint8 array, got uint8 \(2, 2\)"):
        write_rgb(tmp_path / "x.png", np.zeros((2, 2), np.uint8))
    with pytest.raises(MissingFileError, match="image .*y.png does not exist"):
        read_rgb(tmp_path / "y.png")


def test_depth_round_trip_and_errors(tmp_path):
    raw = np.array([[0, 1, 65535], [300, 4000, 12]], dtype=np.uint16)
    write_depth_raw(tmp_path / "d.png", raw)
    back = read_depth_raw(tmp_path / "d.png")
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, raw)
    with pytest.raises(DatasetError, match=r"d2.png: depth must be an \(H, W\) uint16 array, got int32"):
        write_depth_raw(tmp_path / "d2.png", raw.astype(np.int32))
    write_mask(tmp_path / "m.png", raw > 100)  # an 8-bit PNG is not a depth image
    with pytest.raises(DatasetError, match=r"m.png: depth must be a single-channel 16-bit PNG, got uint8"):
        read_depth_raw(tmp_path / "m.png")
    with pytest.raises(DatasetError, match=r"none.png: not a readable depth image"):
        read_depth_raw(tmp_path / "none.png")


def test_mask_round_trip(tmp_path, rng):
    mask = rng.random((6, 9)) > 0.5
    write_mask(tmp_path / "mask" / "000000_000000.png", mask)
    back = read_mask(tmp_path / "mask" / "000000_000000.png")
    assert back.dtype == bool
    np.testing.assert_array_equal(back, mask)
    with pytest.raises(DatasetError, match="nothing.png: not a readable mask image"):
        read_mask(tmp_path / "nothing.png")


def test_output_path_creates_folders_and_names_what_is_in_the_way(tmp_path):
    assert output_path(tmp_path / "a" / "b" / "x.json") == tmp_path / "a" / "b" / "x.json"
    assert (tmp_path / "a" / "b").is_dir()
    with pytest.raises(DatasetError, match="is a folder: give a file path"):
        output_path(tmp_path / "a")
    (tmp_path / "f").write_text("")
    with pytest.raises(DatasetError, match=r"f/x.json: .*f is a file, not a folder"):
        output_path(tmp_path / "f" / "x.json")


def test_a_folder_that_cannot_be_made_names_the_path_and_the_reason(tmp_path, monkeypatch):
    # /proc refuses new folders, for root too.
    with pytest.raises(DatasetError, match=r"/proc/nope/x.json: cannot create the folder /proc/nope: No such file or directory"):
        output_path("/proc/nope/x.json")

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(type(tmp_path), "mkdir", refuse)
    out = tmp_path / "locked" / "x.png"
    for write in (lambda: output_path(out), lambda: write_json(out, {}), lambda: write_mask(out, np.zeros((2, 2), bool)),
                  lambda: write_depth_raw(out, np.zeros((2, 2), np.uint16)), lambda: write_rgb(out, np.zeros((2, 2, 3), np.uint8))):
        with pytest.raises(DatasetError, match=r"locked/x.png: cannot create the folder .*locked: Permission denied"):
            write()
