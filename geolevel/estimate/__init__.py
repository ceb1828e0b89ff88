"""The level estimator: contact line, liquid height, volume and confidence from one posed image.

Examples
--------
>>> from geolevel.estimate import EstimatorOptions
>>> EstimatorOptions(rectify=False).rectify
False
"""

from .api import PreparedLevel, estimate_level, estimate_levels, level_from_line, prepare_level, prepare_levels, read_level
from .options import BezierOptions, EstimatorOptions
from .result import LevelEstimate

__all__ = ["BezierOptions", "EstimatorOptions", "LevelEstimate", "PreparedLevel", "estimate_level", "estimate_levels",
           "level_from_line", "prepare_level", "prepare_levels", "read_level"]
