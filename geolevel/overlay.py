"""Drawing on images for people to look at: contact lines, outlines, labels (OpenCV, RGB).

Examples
--------
>>> import numpy as np
>>> img = np.zeros((48, 64, 3), np.uint8)
>>> out = draw_polyline(img, np.array([[2.0, 10.0], [60.0, 12.0]]), GREEN)
>>> int(out[11, 30, 1]) > 0, int(img.sum())   # the input is not modified
(True, 0)
"""

from __future__ import annotations

import numpy as np

from .tolerances import RASTER_MAX_PX

GREEN = (40, 220, 40)
RED = (230, 40, 40)
BLUE = (40, 120, 255)
YELLOW = (240, 220, 30)
WHITE = (255, 255, 255)


def draw_polyline(image, xy, color, thickness: int = 1, closed: bool = False):
    """A copy of ``image`` with a polyline through ``(N, 2)`` pixels (sub-pixel, anti-aliased)."""
    import cv2

    out = np.ascontiguousarray(image).copy()
    xy = np.asarray(xy, dtype=np.float64)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) >= 2 and np.abs(xy).max() <= RASTER_MAX_PX:
        pts = np.round(xy * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(out, [pts], closed, color, thickness, lineType=cv2.LINE_AA, shift=4)
    elif len(xy) >= 2:
        # Beyond OpenCV's range: segment by segment, each clipped to the image and a margin
        # first (a segment as a two-point polygon).
        from .projection import clip_polygon

        pad = thickness + 2.0
        win = (-pad, -pad, out.shape[1] + pad, out.shape[0] + pad)
        ends = np.concatenate([xy, xy[:1]]) if closed else xy
        segs = [clip_polygon(ends[k:k + 2], win) for k in range(len(ends) - 1)]
        pts = [np.round(sg[:2] * 16).astype(np.int32).reshape(-1, 1, 2) for sg in segs if len(sg) >= 2]
        if pts:
            cv2.polylines(out, pts, False, color, thickness, lineType=cv2.LINE_AA, shift=4)
    return out


def draw_mask_outline(image, mask, color, thickness: int = 1):
    """A copy of ``image`` with the outline of a bool ``(H, W)`` mask."""
    import cv2

    out = np.ascontiguousarray(image).copy()
    contours, _ = cv2.findContours(np.asarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, contours, -1, color, thickness)
    return out


def draw_text(image, text: str, xy, color=WHITE, scale: float = 0.5):
    """A copy of ``image`` with ``text`` at pixel ``xy`` (bottom-left), on a dark box for contrast."""
    import cv2

    out = np.ascontiguousarray(image).copy()
    x, y = int(round(xy[0])), int(round(xy[1]))
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x = int(np.clip(x, 0, max(0, out.shape[1] - w - 2)))
    y = int(np.clip(y, h + 2, out.shape[0] - base - 1))
    cv2.rectangle(out, (x - 1, y - h - 2), (x + w + 1, y + base), (0, 0, 0), -1)
    cv2.putText(out, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)
    return out
