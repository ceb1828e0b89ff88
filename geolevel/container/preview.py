"""A preview image of a container: its side profile, walls shaded, with labelled fill marks.

The profile is the section of the outer solid and of the cavity by the plane ``y = 0`` of the
container frame (through the axis; along the width of a box), drawn with +z up. Each fill mark
is the level surface holding a fraction of the upright brimful volume, labelled with its height
above the inner bottom (mm) and its volume (mL). Drawn with OpenCV; the result is an RGB array.

Examples
--------
>>> from geolevel.container import cylinder
>>> beaker = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
>>> image = preview_image(beaker, height_px=300)
>>> image.shape, image.dtype
((300, 452, 3), dtype('uint8'))
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..conventions import ML_PER_M3, MM_PER_M
from ..errors import GeometryError, InputError
from ..validate import as_image, as_int
from . import meshes
from .model import UPRIGHT, Container

#: Default fill marks, as fractions of the upright brimful volume.
FILL_FRACTIONS = (0.25, 0.5, 0.75, 1.0)

#: Colours (RGB).
BACKGROUND = (255, 255, 255)
WALL = (190, 205, 220)
OUTLINE = (40, 40, 40)
MARK = (20, 90, 200)
TEXT = (20, 20, 20)

_SHIFT = 4  # sub-pixel bits of OpenCV's drawing
_FONT_SCALE = 0.45
_LABEL_WIDTH_PX = 230


def fill_marks(container: Container, fractions=FILL_FRACTIONS) -> np.ndarray:
    """Rows ``(fraction, height mm, volume mL)`` of the upright fill marks at ``fractions`` of the brim.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> fill_marks(c, (0.5, 1.0)).round(3)
    array([[  0.5  ,  49.   ,  55.572],
           [  1.   ,  98.   , 111.143]])
    """
    fr = np.asarray(fractions, dtype=np.float64).reshape(-1)
    if len(fr) == 0 or not np.all(np.isfinite(fr)) or np.any(fr <= 0) or np.any(fr > 1):
        raise InputError(f"`fractions` must be one or more numbers in (0, 1], got {fr.tolist()}")
    capacity = container.capacity(UPRIGHT)
    rows = []
    for f in fr:
        h = container.height_for_volume(f * capacity, UPRIGHT)
        rows.append((f, h * MM_PER_M, f * capacity * ML_PER_M3))
    return np.asarray(rows, dtype=np.float64)


def preview_image(container: Container, fractions=FILL_FRACTIONS, *, height_px: int = 480, segments: int = 256) -> np.ndarray:
    """The side profile of ``container`` with fill marks: an ``(H, W, 3)`` uint8 RGB image.

    Parameters
    ----------
    container : Container
    fractions : sequence of float
        Fill marks as fractions of the upright brimful volume, each in (0, 1].
    height_px : int
        Image height (px), >= 120; the width follows the container's proportions plus the labels.
    segments : int
        Segments of the meshes of round solids, >= 16.

    Returns
    -------
    (H, W, 3) uint8 array
        RGB: walls shaded, outlines dark, the opening left open, fill marks in blue with labels
        ``"50%  49.0 mm  55.6 mL"`` to the right.

    Raises
    ------
    GeometryError
        The plane through the z axis misses the container (its meshes are off the axis).

    Examples
    --------
    >>> from geolevel.container import box
    >>> flask = box("t25", width=0.045, depth=0.022, height=0.059, wall=0.003, bottom=0.008)
    >>> img = preview_image(flask, (0.5,), height_px=200)
    >>> img.shape
    (200, 382, 3)
    >>> bool((img == WALL).all(axis=2).any())  # the wall is shaded
    True
    """
    import cv2

    H = as_int("height_px", height_px, minimum=120)
    segments = as_int("segments", segments, minimum=16)
    marks = fill_marks(container, fractions)
    normal = np.array([0.0, 1.0, 0.0])
    outer = [p[:, [0, 2]] for p, _ in meshes.plane_section(*container.outer_mesh(segments), normal, 0.0)]
    cavity = [p[:, [0, 2]] for p, _ in meshes.plane_section(*container.cavity_mesh(segments), normal, 0.0)]
    if not outer or not cavity:
        raise GeometryError(
            f"{container.name!r}: the plane y = 0 of the container frame misses its meshes; "
            "is its axis the z axis (`geolevel.container.cad.to_container_frame`)?"
        )
    everything = np.concatenate(outer + cavity)
    x_lo, z_lo = everything.min(axis=0)
    x_hi, z_hi = everything.max(axis=0)
    margin = 24
    top_margin = 40  # room for the title
    scale = (H - margin - top_margin) / max(z_hi - z_lo, np.finfo(float).tiny)
    body_w = int(np.ceil((x_hi - x_lo) * scale))
    W = margin + body_w + margin + _LABEL_WIDTH_PX
    image = np.full((H, W, 3), BACKGROUND, dtype=np.uint8)

    def px(points_xz):
        u = margin + (points_xz[:, 0] - x_lo) * scale
        v = (H - margin) - (points_xz[:, 1] - z_lo) * scale
        return np.round(np.stack([u, v], axis=1) * (1 << _SHIFT)).astype(np.int32)

    cv2.fillPoly(image, [px(p) for p in outer], WALL, cv2.LINE_AA, _SHIFT)
    cv2.fillPoly(image, [px(p) for p in cavity], BACKGROUND, cv2.LINE_AA, _SHIFT)
    cv2.polylines(image, [px(p) for p in outer], True, OUTLINE, 1, cv2.LINE_AA, _SHIFT)
    # The cavity's edges, except where it meets the outer's top: that is the opening.
    rim = z_hi - 1e-9 * max(1.0, abs(z_hi))
    for p in cavity:
        q = np.vstack([p, p[:1]])
        for a, b in zip(q[:-1], q[1:]):
            if a[1] < rim or b[1] < rim:
                cv2.line(image, tuple(px(a[None])[0]), tuple(px(b[None])[0]), OUTLINE, 1, cv2.LINE_AA, _SHIFT)

    base = container.inner_bottom(UPRIGHT)
    label_x = margin + body_w + margin
    for fraction, h_mm, v_ml in marks:
        z = base + h_mm / MM_PER_M
        xs = _crossings(cavity, z)
        left, right = (xs.min(), xs.max()) if len(xs) else (x_lo, x_hi)
        ends = px(np.array([[left, z], [right, z]]))
        cv2.line(image, tuple(ends[0]), tuple(ends[1]), MARK, 2, cv2.LINE_AA, _SHIFT)
        y = int(round(ends[0][1] / (1 << _SHIFT)))
        cv2.line(image, (int(ends[1][0]) >> _SHIFT, y), (label_x - 4, y), MARK, 1, cv2.LINE_AA)
        text = f"{100 * fraction:.0f}%  {h_mm:.1f} mm  {v_ml:.1f} mL"
        cv2.putText(image, text, (label_x, y + 5), cv2.FONT_HERSHEY_SIMPLEX, _FONT_SCALE, TEXT, 1, cv2.LINE_AA)
    title = f"{container.name} ({container.kind}): brim {container.capacity(UPRIGHT) * ML_PER_M3:.1f} mL"
    cv2.putText(image, title, (margin, 22), cv2.FONT_HERSHEY_SIMPLEX, _FONT_SCALE, TEXT, 1, cv2.LINE_AA)
    return image


def write_png(path, image) -> Path:
    """Write an RGB (or grey) image as PNG; returns the path.

    Raises
    ------
    InputError
        The path does not end in ``.png`` or OpenCV cannot write it (no such folder...).

    Examples
    --------
    >>> import tempfile
    >>> p = write_png(Path(tempfile.mkdtemp()) / "x.png", np.zeros((4, 5, 3), np.uint8))
    >>> p.name
    'x.png'
    """
    import cv2

    img = as_image("image", image)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"`path` must end in .png, got {str(path)!r}")
    out = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
    if not path.parent.is_dir() or not cv2.imwrite(str(path), out):
        raise InputError(f"cannot write the image {path}: does its folder exist and is it writable?")
    return path


def _crossings(loops, z) -> np.ndarray:
    """x where the closed polygons (x, z) cross the horizontal line at height ``z``."""
    xs = []
    for p in loops:
        a, b = p, np.roll(p, -1, axis=0)
        cross = (a[:, 1] - z) * (b[:, 1] - z) <= 0
        cross &= a[:, 1] != b[:, 1]
        t = (z - a[cross, 1]) / (b[cross, 1] - a[cross, 1])
        xs.append(a[cross, 0] + t * (b[cross, 0] - a[cross, 0]))
    return np.concatenate(xs) if xs else np.zeros(0)


__all__ = ["FILL_FRACTIONS", "fill_marks", "preview_image", "write_png"]
