"""Unknown glassware (SPILL's job, classically): keypoints, tapered-cylinder lifting, fill and volume.

- `detect_keypoints`: the five SPILL keypoints and outline evidence inside a glass's box.
- `lift_glass`: the tapered cylinder on the support plane from that evidence (CasADi), with
  the liquid height, the volume and what the evidence cannot tell.
- `measure_wall`, `measure_bottom`: the wall and bottom thickness, from the rim's inner edge and
  the solid base's edge (`with_thickness` puts them into an estimate; the lift assumes them).
- `estimate_glass`: all of these, for one box of an image.
- `image_height_fraction`: the fill of the outer height from the image alone (a cross-ratio,
  a cylinder assumed; `geolevel.glasses.image_fill`).
- `read_glasses_in_the_wild`: Glasses-in-the-Wild's COCO keypoints, to score the keypoints.
- `geolevel.glasses.onnx_keypoints.OnnxKeypointModel`: SPILL's keypoint network behind the
  same interface (the ``onnx`` extra).

Examples
--------
>>> from geolevel.glasses import KEYPOINT_NAMES
>>> KEYPOINT_NAMES[0]
'bottom_front'
"""

from .coco import CocoGlass, read_glasses_in_the_wild, score_keypoints
from .evidence import GlassEvidence
from .image_fill import height_fraction, image_height_fraction
from .keypoints import KeypointOptions, detect_keypoints, is_stemmed
from .keypoints_gt import instance_keypoints, truth_keypoints
from .lifting import LiftOptions, glass_keypoints, glass_pose, lift_glass
from .model import KEYPOINT_NAMES, keypoints_3d, outline_points, spill_keypoints
from .pipeline import estimate_glass
from .result import GlassEstimate
from .thickness import BottomOptions, ThicknessReading, WallOptions, measure_bottom, measure_wall, with_thickness

__all__ = ["BottomOptions", "CocoGlass", "GlassEstimate", "GlassEvidence", "KEYPOINT_NAMES", "KeypointOptions",
           "LiftOptions", "ThicknessReading", "WallOptions", "detect_keypoints", "estimate_glass", "glass_keypoints",
           "glass_pose", "height_fraction", "image_height_fraction", "instance_keypoints", "is_stemmed",
           "keypoints_3d", "lift_glass", "measure_bottom", "measure_wall", "outline_points",
           "read_glasses_in_the_wild", "score_keypoints", "spill_keypoints", "truth_keypoints", "with_thickness"]
