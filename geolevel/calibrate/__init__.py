"""Calibration: a camera's intrinsics and distortion from images of a ChArUco board.

Examples
--------
>>> from geolevel.calibrate import CalibrationOptions
>>> CalibrationOptions().max_blur
1.5
"""

from .camera import CalibrationOptions, CameraCalibration, ImageFit, Rejection, calibrate_camera, corner_blur

__all__ = ["CalibrationOptions", "CameraCalibration", "ImageFit", "Rejection", "calibrate_camera", "corner_blur"]
