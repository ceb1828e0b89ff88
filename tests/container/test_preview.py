import numpy as np
import pytest
import trimesh

from geolevel.container import box, cylinder, from_mesh, frustum
from geolevel.container.preview import BACKGROUND, MARK, WALL, fill_marks, preview_image, write_png
from geolevel.errors import DTypeError, GeometryError, InputError


@pytest.fixture
def cup():
    return frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.045, height=0.12, wall=0.003, bottom=0.008)


def test_fill_marks_hold_their_fraction(cup):
    marks = fill_marks(cup)
    assert marks.shape == (4, 3)
    np.testing.assert_array_equal(marks[:, 0], [0.25, 0.5, 0.75, 1.0])
    cap_ml = cup.capacity() * 1e6
    np.testing.assert_allclose(marks[:, 2], marks[:, 0] * cap_ml, rtol=1e-12)
    for _, h_mm, v_ml in marks:
        assert cup.volume(h_mm / 1000) * 1e6 == pytest.approx(v_ml, rel=1e-9)
    assert marks[-1, 1] == pytest.approx(cup.max_height() * 1000, abs=1e-9)
    assert np.all(np.diff(marks[:, 1]) > 0)
    assert fill_marks(cup, [0.5]).shape == (1, 3)


@pytest.mark.parametrize("fractions", [[], [0.0], [1.2], [-0.5], [float("nan")]])
def test_fill_marks_bad_fractions(cup, fractions):
    with pytest.raises(InputError, match=r"`fractions` must be one or more numbers in \(0, 1\]"):
        fill_marks(cup, fractions)


def test_preview_draws_walls_opening_and_marks(cup):
    img = preview_image(cup, height_px=400)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[0] == 400
    is_wall = (img == WALL).all(axis=2)
    is_mark = (img == MARK).all(axis=2)
    assert is_wall.sum() > 1000 and is_mark.sum() > 4 * 100
    # The mark rows: four distinct bands of blue, the lowest (25 %) lowest in the image.
    rows = np.nonzero(is_mark.sum(axis=1) > 50)[0]
    bands = np.split(rows, np.nonzero(np.diff(rows) > 1)[0] + 1)
    assert len(bands) == 4
    # Just under the rim, the middle of the profile is the (white) cavity, the sides are wall.
    y = int(bands[0].mean()) + 6
    mid = img.shape[1] // 2 - 115  # the body is left of the 230 px of labels
    assert tuple(img[y, mid]) == BACKGROUND
    assert is_wall[y].any()


def test_preview_of_every_kind():
    tube = cylinder("tube", outer_radius=0.015, height=0.115, wall=0.001, bottom=0.015)
    flask = box("flask", width=0.1, depth=0.04, height=0.15, wall=0.002, bottom=0.002, closed=True)
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    lift = [0.0, 0.0, 0.05]  # the container frame: origin at the centre of the outer bottom
    vessel = from_mesh("vessel", ball.vertices + lift, ball.faces, ball.vertices * 0.9 + lift, ball.faces)
    for c in (tube, flask, vessel):
        img = preview_image(c, (0.5, 1.0), height_px=200, segments=64)
        assert img.shape[0] == 200 and (img == MARK).all(axis=2).sum() > 20
    # Proportions follow the container: the tall thin tube makes a narrower image.
    assert preview_image(tube, height_px=200).shape[1] < preview_image(flask, height_px=200).shape[1]


def test_preview_of_a_container_off_its_axis():
    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    off = from_mesh("off", ball.vertices + 0.06, ball.faces, ball.vertices * 0.9 + 0.06, ball.faces)
    with pytest.raises(GeometryError, match=r"'off': the plane y = 0 of the container frame misses its meshes"):
        preview_image(off)


def test_preview_bad_arguments(cup):
    with pytest.raises(InputError, match="`height_px` must be >= 120, got 50"):
        preview_image(cup, height_px=50)
    with pytest.raises(DTypeError, match="`segments` must be an integer"):
        preview_image(cup, segments=12.5)


def test_write_png_round_trip(tmp_path, cup):
    import cv2

    img = preview_image(cup, height_px=150)
    path = write_png(tmp_path / "cup.png", img)
    back = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(back, img)  # PNG is lossless, and RGB stays RGB
    with pytest.raises(InputError, match=r"`path` must end in .png, got '.*cup.jpg'"):
        write_png(tmp_path / "cup.jpg", img)
    with pytest.raises(InputError, match=r"cannot write the image .*no-such-dir"):
        write_png(tmp_path / "no-such-dir" / "cup.png", img)
