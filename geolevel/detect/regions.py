"""Classical detectors, no model needed: boxes the user gives, or posed containers' silhouettes.

They keep the pipeline working where onnxruntime is not installed, and follow the contract of
`geolevel.detect.base` (boxes ``[x, y, w, h]`` in the conventions' pixel frame, clipped to the
image, by descending score). Their score is 1: the box is known, not inferred.

- `RegionDetector`: fixed boxes (a camera over a rack, a region drawn once by the user).
- `SilhouetteDetector`: the bounding box of each container's projected outline under a rough
  pose (from markers, a previous frame, the robot's own placement), grown by a margin that
  covers the pose's error.
- `box_around`: the box of any image points (marker corners, keypoints), with a margin.

Examples
--------
>>> det = RegionDetector([[10, 10, 20, 30], [90, 0, 50, 20]], class_names=["beaker"])
>>> [d.box.tolist() for d in det.detect(np.zeros((48, 100, 3), np.uint8))]
[[10.0, 10.0, 20.0, 30.0], [90.0, 0.0, 9.5, 20.0]]
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..container import check_placements
from ..errors import InputError, ShapeError
from ..projection import silhouette_polygon
from ..validate import as_image, as_instance, as_int, as_points, as_scalar
from .base import Detection, as_boxes, as_class_names, clip_boxes, detections_from_arrays


def box_around(xy_in_image, margin: float = 0.0) -> np.ndarray:
    """The ``[x, y, w, h]`` box of ``(N, 2)`` image points, grown by ``margin`` pixels each side.

    Parameters
    ----------
    xy_in_image : (N, 2) float64 array
        Pixels, ``N >= 1``.
    margin : float
        Pixels added on every side, >= 0.

    Returns
    -------
    (4,) float64 array

    Examples
    --------
    >>> box_around(np.array([[10.0, 5.0], [20.0, 8.0]]), margin=2).tolist()
    [8.0, 3.0, 14.0, 7.0]
    """
    xy = as_points("xy_in_image", xy_in_image, 2)
    if len(xy) == 0:
        raise ShapeError("`xy_in_image` must hold at least one point, got (0, 2)")
    m = as_scalar("margin", margin, nonnegative=True)
    lo, hi = xy.min(axis=0) - m, xy.max(axis=0) + m
    return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])


def _keep_nonempty(boxes, class_ids, class_names):
    keep = (boxes[:, 2] > 0) & (boxes[:, 3] > 0)
    return detections_from_arrays(boxes[keep], np.ones(int(keep.sum())), class_ids[keep], class_names)


class RegionDetector:
    """Detections from boxes given by the user, clipped to each image.

    Parameters
    ----------
    boxes : (N, 4) float64 array
        ``[x, y, w, h]`` pixels (see `geolevel.detect.base`).
    class_ids : (N,) int array, optional
        Class of each box, indexing ``class_names`` (default: all 0).
    class_names : sequence of str
        ``("container",)`` by default.

    Examples
    --------
    >>> det = RegionDetector([[0, 0, 8, 8]], class_ids=[1], class_names=["beaker", "flask"])  # 4x4 image: clipped
    >>> d, = det.detect(np.zeros((4, 4), np.uint8))
    >>> d.class_name, d.box.tolist(), d.score
    ('flask', [0.0, 0.0, 3.5, 3.5], 1.0)
    """

    def __init__(self, boxes, class_ids=None, class_names=("container",)):
        self.boxes = as_boxes("boxes", boxes)
        self.boxes.setflags(write=False)
        self.class_names = as_class_names("class_names", class_names)
        ids = np.zeros(len(self.boxes), dtype=np.int64) if class_ids is None else np.asarray(class_ids)
        if ids.shape != (len(self.boxes),):
            raise ShapeError(f"`class_ids` must be a ({len(self.boxes)},) array like `boxes`, got shape {ids.shape}")
        if ids.size and (not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= len(self.class_names)):
            raise InputError(f"`class_ids` must be integers indexing `class_names` (0..{len(self.class_names) - 1}), got {ids.tolist()}")
        self.class_ids = ids.astype(np.int64)

    def __repr__(self) -> str:
        return f"RegionDetector({len(self.boxes)} boxes, class_names={list(self.class_names)!r})"

    def detect(self, image) -> list[Detection]:
        """The given boxes, clipped to ``image``; those outside it are dropped.

        Examples
        --------
        >>> RegionDetector([[50, 50, 5, 5]]).detect(np.zeros((10, 10), np.uint8))
        []
        """
        img = as_image("image", image)
        H, W = img.shape[:2]
        return _keep_nonempty(clip_boxes(self.boxes, W, H), self.class_ids, self.class_names)


class SilhouetteDetector:
    """Boxes of posed containers' projected outlines: a detector from rough poses.

    Detection ``i`` (if the container is in view) is placement ``i``; its class name is the
    container's name, its ``class_id`` the placement's index.

    Parameters
    ----------
    camera : Camera
        The camera of the images.
    placements : sequence of (Container, (4, 4) array)
        Each container with its rough ``camera_from_container`` (m), rigid.
    margin : float
        Pixels added on every side of each box, >= 0, for the poses' error (0).
    segments : int
        Polygon segments of the outline (64).

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.container import cylinder
    >>> cam = Camera.from_intrinsics(500, 500, 319.5, 239.5, 640, 480)
    >>> tube = cylinder("tube", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> T = np.eye(4); T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]; T[:3, 3] = [0, 0.05, 0.5]  # upright, 0.5 m ahead
    >>> d, = SilhouetteDetector(cam, [(tube, T)]).detect(np.zeros((480, 640, 3), np.uint8))
    >>> d.class_name, d.box.round(1).tolist()
    ('tube', [299.5, 187.4, 40.0, 104.2])
    """

    def __init__(self, camera: Camera, placements, margin: float = 0.0, segments: int = 64):
        self.camera = as_instance("camera", camera, Camera, "geolevel Camera")
        self.placements = check_placements(placements)
        if not self.placements:
            raise InputError("`placements` must hold at least one (container, camera_from_container), got none")
        self.class_names = tuple(c.name for c, _ in self.placements)
        self.margin = as_scalar("margin", margin, nonnegative=True)
        self.segments = as_int("segments", segments, minimum=3)

    def __repr__(self) -> str:
        return f"SilhouetteDetector({list(self.class_names)!r}, margin={self.margin})"

    def detect(self, image) -> list[Detection]:
        """The box of each container's silhouette in ``image`` (the camera's size), clipped.

        Containers behind the camera or out of the image are left out.

        Examples
        --------
        >>> from geolevel import Camera
        >>> from geolevel.container import cylinder
        >>> cam = Camera.from_intrinsics(500, 500, 31.5, 23.5, 64, 48)
        >>> tube = cylinder("tube", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> behind = np.eye(4); behind[2, 3] = -1.0
        >>> SilhouetteDetector(cam, [(tube, behind)]).detect(np.zeros((48, 64), np.uint8))
        []
        """
        img = as_image("image", image)
        cam = self.camera
        if img.shape[:2] != (cam.height, cam.width):
            raise ShapeError(f"`image` must be {cam.height}x{cam.width} like the camera, got {img.shape[:2]}")
        boxes, ids = [], []
        for i, (container, T) in enumerate(self.placements):
            outline = silhouette_polygon(cam, T, container, self.segments)
            if len(outline):
                boxes.append(box_around(outline, self.margin))
                ids.append(i)
        if not boxes:
            return []
        clipped = clip_boxes(np.array(boxes), cam.width, cam.height)
        return _keep_nonempty(clipped, np.array(ids, dtype=np.int64), self.class_names)
