import numpy as np
import pytest

from geolevel.errors import DTypeError, GeolevelError, InputError, ShapeError
from geolevel.validate import as_direction, as_image, as_int, as_matrix, as_points, as_scalar, choice


@pytest.mark.parametrize("n", [0, 1, 5])
def test_as_points_shapes(n):
    out = as_points("xy_in_image", np.ones((n, 2), dtype=np.int32), 2)
    assert out.shape == (n, 2) and out.dtype == np.float64


def test_as_points_copies():
    src = np.zeros((2, 3))
    out = as_points("p", src, 3)
    out[0, 0] = 1.0
    assert src[0, 0] == 0.0


@pytest.mark.parametrize(
    "value, message",
    [
        ([1.0, 2.0], r"`xy_in_image` must be an \(N, 2\) array, got shape \(2,\)"),
        (np.zeros((3, 3)), r"`xy_in_image` must be an \(N, 2\) array, got shape \(3, 3\)"),
        (np.zeros((1, 2, 2)), r"`xy_in_image` must be an \(N, 2\) array"),
    ],
)
def test_as_points_wrong_shape(value, message):
    with pytest.raises(ShapeError, match=message):
        as_points("xy_in_image", value, 2)


def test_as_points_non_finite_and_opt_out():
    bad = np.array([[0.0, np.nan], [np.inf, 1.0]])
    with pytest.raises(InputError, match=r"`xy_in_image` must be finite, got 2 non-finite values"):
        as_points("xy_in_image", bad, 2)
    assert np.isnan(as_points("xy_in_image", bad, 2, finite=False)[0, 1])


@pytest.mark.parametrize("value", ["1, 2", None, b"ab", [["a", "b"]], {"x": 1}])
def test_as_points_not_numeric(value):
    with pytest.raises(DTypeError, match="`pts` must be a numeric array"):
        as_points("pts", value, 2)


def test_errors_are_builtin_too():
    with pytest.raises(ValueError):
        as_points("p", [1, 2], 2)
    with pytest.raises(TypeError):
        as_points("p", "x", 2)
    with pytest.raises(GeolevelError):
        as_scalar("h", float("nan"))


def test_as_matrix():
    out = as_matrix("K", [[1, 0, 0], [0, 1, 0], [0, 0, 1]], (3, 3))
    assert out.dtype == np.float64
    with pytest.raises(ShapeError, match=r"`K` must be a \(3, 3\) array, got \(3, 4\)"):
        as_matrix("K", np.zeros((3, 4)), (3, 3))
    with pytest.raises(InputError, match="`K` must be finite"):
        as_matrix("K", np.diag([1.0, np.nan, 1.0]), (3, 3))
    src = np.eye(3)
    as_matrix("K", src, (3, 3))[0, 0] = 5.0
    assert src[0, 0] == 1.0


def test_as_scalar():
    assert as_scalar("height", 2) == 2.0 and type(as_scalar("height", np.float32(2.5))) is float
    assert as_scalar("height", np.int64(3)) == 3.0
    assert as_scalar("h", 0.0, nonnegative=True) == 0.0
    with pytest.raises(InputError, match=r"`height` must be > 0, got 0.0"):
        as_scalar("height", 0.0, positive=True)
    with pytest.raises(InputError, match=r"`height` must be >= 0, got -1e-09"):
        as_scalar("height", -1e-9, nonnegative=True)
    with pytest.raises(InputError, match=r"`height` must be finite, got inf"):
        as_scalar("height", float("inf"))
    for bad in (True, "1.0", None, [1.0], np.array([1.0])):
        with pytest.raises(DTypeError, match="`height` must be a real number"):
            as_scalar("height", bad)


def test_as_int():
    assert as_int("width", np.int16(640), minimum=1) == 640
    with pytest.raises(InputError, match=r"`width` must be >= 1, got 0"):
        as_int("width", 0, minimum=1)
    for bad in (1.0, True, "3", None):
        with pytest.raises(DTypeError, match="`width` must be an integer"):
            as_int("width", bad)


def test_as_direction():
    np.testing.assert_array_equal(as_direction("up", [0, 0, 2]), [0.0, 0.0, 1.0])
    v = as_direction("up", [1e-3, 2e-3, -3e-3])
    assert np.linalg.norm(v) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(InputError, match=r"`up` must be a non-zero direction"):
        as_direction("up", [0, 0, 0])
    with pytest.raises(ShapeError, match=r"`up` must be a \(3,\) vector, got shape \(1, 3\)"):
        as_direction("up", [[0, 0, 1]])
    with pytest.raises(InputError, match="`up` must be finite"):
        as_direction("up", [0, np.nan, 1])


def test_as_image():
    img = np.zeros((4, 5, 3), np.uint8)
    assert as_image("image", img) is img  # not copied
    for dt in (np.uint8, np.uint16, np.float32, np.float64):
        as_image("image", np.zeros((2, 3), dt))
    with pytest.raises(DTypeError, match="`image` must be a numpy array, got list"):
        as_image("image", [[0]])
    with pytest.raises(ShapeError, match=r"`image` must be an \(H, W\) or \(H, W, 3\) array, got shape \(4, 5, 4\)"):
        as_image("image", np.zeros((4, 5, 4), np.uint8))
    with pytest.raises(ShapeError, match=r"got shape \(4,\)"):
        as_image("image", np.zeros(4, np.uint8))
    with pytest.raises(DTypeError, match="`image` must be uint8, uint16, float32 or float64, got int64"):
        as_image("image", np.zeros((2, 2), np.int64))
    with pytest.raises(ShapeError, match="`image` must have at least one pixel"):
        as_image("image", np.zeros((0, 5), np.uint8))


def test_a_float_image_must_be_finite_and_in_unit_range():
    as_image("image", np.ones((2, 3), np.float32))
    with pytest.raises(InputError, match=r"`image` as float32 must hold values in \[0, 1\], got 0 to 255; pass uint8, or divide by 255"):
        as_image("image", np.array([[0.0, 255.0]], np.float32))
    with pytest.raises(InputError, match=r"`image` as float64 must hold values in \[0, 1\], got -0.5 to 1$"):
        as_image("image", np.array([[-0.5, 1.0]]))
    as_image("image", np.array([[-0.011, 1.011]]))  # a cubic resize's overshoot
    with pytest.raises(InputError, match="`image` must be finite, got 1 non-finite pixel values"):
        as_image("image", np.array([[0.5, np.nan]]))


def test_choice():
    assert choice("mode", "dtld", ("strict", "dtld")) == "dtld"
    with pytest.raises(InputError, match=r"`mode` must be one of \['dtld', 'strict'\], got 'lax'"):
        choice("mode", "lax", ("strict", "dtld"))


def test_as_items_takes_collections_and_arrays_of_the_given_dimensions():
    from geolevel.validate import as_items

    assert as_items("xs", (x for x in "ab"), "letters") == ["a", "b"]
    assert as_items("xs", {3}, "numbers") == [3]
    assert len(as_items("poses", np.zeros((2, 4, 4)), "poses", array_ndim=(3,))) == 2
    for bad, got in ((None, "NoneType"), ("ab", "str"), ({"a": 1}, "dict"), (5, "int"), (np.zeros((2, 4)), "a 2-d array")):
        with pytest.raises(DTypeError, match=f"`xs` must be a sequence .* got {got}"):
            as_items("xs", bad, "things", array_ndim=(3,))
