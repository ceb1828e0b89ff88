"""Calibration: a camera from ChArUco board images (`camera`), a container entry from images of
known volumes (`fill`, `fill_inputs`).

Examples
--------
>>> from geolevel.calibrate import CalibrationOptions, FillCalibrationOptions
>>> CalibrationOptions().max_blur, FillCalibrationOptions().parameters
(1.5, ('bottom', 'wall', 'scale'))
"""

from .camera import CalibrationOptions, CameraCalibration, ImageFit, Rejection, calibrate_camera, corner_blur
from .fill import (
    FillCalibration,
    FillCalibrationOptions,
    FillImage,
    FillSample,
    calibrate_fill,
    check_consistent,
    expected_level,
    fit_fill,
    level_on_axis,
    observe,
)
from .fill_inputs import images_from_dataset, images_from_samples_file

__all__ = [
    "CalibrationOptions", "CameraCalibration", "FillCalibration", "FillCalibrationOptions", "FillImage", "FillSample",
    "ImageFit", "Rejection", "calibrate_camera", "calibrate_fill", "check_consistent", "corner_blur", "expected_level",
    "fit_fill", "images_from_dataset", "images_from_samples_file", "level_on_axis", "observe",
]
