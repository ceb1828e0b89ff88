"""The evaluation report's plots, drawn with OpenCV (no plotting library on a lab device).

Height error against camera elevation and against fill fraction, one point per filled
instance; a miss (no estimate) is drawn in red at the top of the plot.

Examples
--------
>>> recs = [{"status": "ok", "liquid_h_mm": 10.5, "gt": {"liquid_h_mm": 10.0, "elevation_deg": 20.0, "fill_fraction": 0.3}},
...         {"status": "no_edge", "liquid_h_mm": None, "gt": {"liquid_h_mm": 40.0, "elevation_deg": 45.0, "fill_fraction": 0.8}}]
>>> plots = error_plots(recs)
>>> sorted(plots), plots["error_vs_elevation"].shape
(['error_vs_elevation', 'error_vs_fill'], (420, 640, 3))
"""

from __future__ import annotations

import numpy as np

from .evaluation import scored_records
from .validate import as_int

_BG, _AXIS, _GRID, _OK, _MISS = (255, 255, 255), (40, 40, 40), (225, 225, 225), (30, 90, 200), (220, 40, 40)


def scatter_plot(x, y, missed_x=(), *, x_label: str, y_label: str, title: str, x_range=None, y_range=(0.01, 100.0),
                 size=(640, 420)) -> np.ndarray:
    """An (H, W, 3) uint8 RGB scatter plot with a logarithmic y axis.

    Parameters
    ----------
    x, y : (N,) arrays
        Points; y > 0 (values below the range sit on its floor).
    missed_x : (M,) array
        x of the instances without a value, drawn as red marks above the plot area.
    x_range, y_range : (float, float)
        Axis limits; x defaults to the data's.

    Examples
    --------
    >>> img = scatter_plot([0, 10], [0.1, 1.0], x_label="x", y_label="y", title="t")
    >>> img.dtype, img.shape
    (dtype('uint8'), (420, 640, 3))
    """
    import cv2

    w, h = as_int("size[0]", size[0], minimum=160), as_int("size[1]", size[1], minimum=120)
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    mx = np.asarray(missed_x, dtype=np.float64).ravel()
    allx = np.concatenate([x, mx])
    if x_range is None:
        x_range = (float(allx.min()), float(allx.max())) if allx.size else (0.0, 1.0)
    x0, x1 = x_range
    if x1 <= x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    ly0, ly1 = np.log10(y_range[0]), np.log10(y_range[1])
    left, right, top, bottom = 70, w - 20, 50, h - 50
    img = np.full((h, w, 3), _BG, np.uint8)

    def px(xv, yv):
        xv, yv = np.broadcast_arrays(np.asarray(xv, dtype=np.float64), np.asarray(yv, dtype=np.float64))
        u = left + (xv - x0) / (x1 - x0) * (right - left)
        ly = np.log10(np.clip(yv, y_range[0], y_range[1]))
        v = bottom - (ly - ly0) / (ly1 - ly0) * (bottom - top)
        return np.stack([u, v], axis=-1)

    font = cv2.FONT_HERSHEY_SIMPLEX
    for e in range(int(np.ceil(ly0)), int(np.floor(ly1)) + 1):
        v = int(round(px(x0, 10.0 ** e)[1]))
        cv2.line(img, (left, v), (right, v), _GRID, 1)
        cv2.putText(img, f"{10.0 ** e:g}", (8, v + 4), font, 0.4, _AXIS, 1, cv2.LINE_AA)
    for xv in np.linspace(x0, x1, 6):
        u = int(round(px(xv, y_range[0])[0]))
        cv2.line(img, (u, top), (u, bottom), _GRID, 1)
        cv2.putText(img, f"{xv:.3g}", (u - 12, bottom + 16), font, 0.4, _AXIS, 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (right, bottom), _AXIS, 1)
    for p in px(x, y).reshape(-1, 2):
        cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 3, _OK, -1, cv2.LINE_AA)
    for u in px(mx, y_range[1])[..., 0].ravel():
        cv2.drawMarker(img, (int(round(u)), top - 10), _MISS, cv2.MARKER_TILTED_CROSS, 8, 2)
    cv2.putText(img, title, (left, 22), font, 0.55, _AXIS, 1, cv2.LINE_AA)
    cv2.putText(img, x_label, ((left + right) // 2 - 40, h - 12), font, 0.45, _AXIS, 1, cv2.LINE_AA)
    cv2.putText(img, y_label, (8, top - 18), font, 0.4, _AXIS, 1, cv2.LINE_AA)
    return img


def _decades(values):
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return None
    return float(np.floor(v.min() / 10.0) * 10.0), float(np.ceil(v.max() / 10.0) * 10.0)


def error_plots(records) -> dict:
    """``{"error_vs_elevation": image, "error_vs_fill": image}`` from evaluation records."""
    filled = [r for r in scored_records(records) if r["gt"]["liquid_h_mm"] > 0]
    out = {}
    for name, key, label in (("error_vs_elevation", "elevation_deg", "camera elevation above the surface (deg)"),
                             ("error_vs_fill", "fill_fraction", "fill fraction")):
        have = [r for r in filled if r["gt"].get(key) is not None]
        ok = [r for r in have if r["status"] == "ok"]
        miss = [r["gt"][key] for r in have if r["status"] != "ok"]
        err = [abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]) for r in ok]
        out[name] = scatter_plot([r["gt"][key] for r in ok], err, miss, x_label=label, y_label="|height error| mm",
                                 title=f"{len(ok)} estimates, {len(miss)} misses (red)", y_range=(0.01, 300.0),
                                 x_range=(0.0, 1.0) if key == "fill_fraction" else _decades([r["gt"][key] for r in have]))
    return out
