"""Where the container is, without ground truth: the support plane and the pose on it.

Examples
--------
>>> import numpy as np
>>> from geolevel.pose import Plane
>>> Plane.from_camera_from_world(np.eye(4)).normal.tolist()
[0.0, 0.0, 1.0]
"""

from .board_plane import BoardPlaneFit, plane_from_board
from .chain import pose_errors, poses_from_boxes
from .initial import (
    PlanePose,
    box_fit,
    box_start,
    pixel_on_plane,
    plane_frame,
    plane_motion,
    pose_from_box,
    pose_from_position,
    pose_on_plane,
    rest_rotation,
    rest_transform,
)
from .plane import Plane, PlaneFit, PlaneOptions, fit_plane_from_depth, fit_plane_ransac
from .plane_file import load_plane, save_plane
from .refine import EdgeEvidence, EdgeLevel, PoseRefinement, RefineOptions, edge_evidence, model_depths, refine_pose, refine_poses

__all__ = [
    "BoardPlaneFit", "plane_from_board", "pose_errors", "poses_from_boxes", "load_plane", "save_plane",
    "EdgeEvidence", "EdgeLevel", "Plane", "PlaneFit", "PlaneOptions", "PlanePose", "PoseRefinement", "RefineOptions",
    "box_fit", "box_start", "edge_evidence", "fit_plane_from_depth", "fit_plane_ransac", "model_depths", "pixel_on_plane", "plane_frame",
    "plane_motion", "pose_from_box", "pose_from_position", "pose_on_plane", "refine_pose", "refine_poses",
    "rest_rotation", "rest_transform",
]
