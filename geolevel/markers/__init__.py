"""Fiducials: ChArUco boards (print, detect, pose) and single ArUco markers on racks or containers.

Examples
--------
>>> from geolevel.markers import BoardSpec, board_image, detect_board
>>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
>>> detect_board(board_image(spec, square_px=30), spec).n_corners
12
"""

from .board import BoardDetection, BoardSpec, board_image, check_dictionary, detect_board, dictionary_names, dictionary_size
from .pose import BoardPose, MarkerPose, board_pose, marker_image, marker_pose

__all__ = ["BoardDetection", "BoardPose", "BoardSpec", "MarkerPose", "board_image", "board_pose", "check_dictionary",
           "detect_board", "dictionary_names", "dictionary_size", "marker_image", "marker_pose"]
