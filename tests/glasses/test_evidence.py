"""Tests of geolevel.glasses.evidence: what the lifting is given, checked where it is made."""

import numpy as np
import pytest

from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.glasses.evidence import GlassEvidence


def test_evidence_keeps_missing_keypoints_and_its_fields():
    kp = np.full((5, 2), np.nan)
    kp[0] = [10.0, 20.0]
    ev = GlassEvidence(kp, bbox=[1, 2, 30, 40], score=0.5)
    assert ev.has_keypoint.tolist() == [True, False, False, False, False]
    assert ev.bbox.tolist() == [1.0, 2.0, 30.0, 40.0] and ev.score == 0.5
    assert GlassEvidence.from_keypoints({"top_left": [3, 4]}).keypoint("top_left").tolist() == [3.0, 4.0]


@pytest.mark.parametrize("kwargs, error, match", [
    ({"keypoints": "abc"}, DTypeError, "`keypoints` must be a numeric array"),
    ({"keypoints": np.zeros((4, 2))}, ShapeError, r"`keypoints` must be a \(5, 2\) array, got \(4, 2\)"),
    ({"keypoints": np.full((5, 2), np.inf)}, InputError, "`keypoints` must be finite or NaN"),
    ({"bbox": "abcd"}, DTypeError, "`bbox` must be a numeric array"),
    ({"bbox": [np.nan, 1, 2, 3]}, InputError, "`bbox` must be finite"),
    ({"score": "high"}, DTypeError, "`score` must be a real number"),
    ({"score": 5.0}, InputError, r"`score` must be in \[0, 1\], got 5.0"),
])
def test_bad_evidence_is_named(kwargs, error, match):
    args = {"keypoints": np.zeros((5, 2)), **kwargs}
    with pytest.raises(error, match=match):
        GlassEvidence(**args)


def test_bad_named_keypoints_are_named():
    with pytest.raises(ShapeError, match=r"`keypoints\['bottom_front'\]` must be an \(x, y\) pair, got shape \(3,\)"):
        GlassEvidence.from_keypoints({"bottom_front": [1, 2, 3]})
    with pytest.raises(DTypeError, match=r"`keypoints\['bottom_front'\]` must be an \(x, y\) pair, got str"):
        GlassEvidence.from_keypoints({"bottom_front": "ab"})
    # NaN is a missing keypoint in both forms.
    assert not GlassEvidence.from_keypoints({"bottom_front": [np.nan, np.nan]}).has_keypoint.any()
