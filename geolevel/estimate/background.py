"""The background check: above the level a container lets the background through unchanged.

Two thin walls barely deflect or dim the rays through an air-filled part, so, row by row, it
looks like the background just beside the container; liquid changes that (a tint absorbs, a
filled round wall acts as a lens). A reported level whose "air" differs from the background as
much as its "liquid" does is doubtful: the part above may be liquid too (a brimful container
read low), or the part below may be air (an empty container, or a background edge read as the
line).

Examples
--------
>>> lab = np.zeros((40, 30, 3), np.float32); lab[..., 0] = 60.0
>>> lab[25:, 10:20, 1] = 30.0                   # a tint in the lower part of the container
>>> usable = np.zeros((40, 30), bool); usable[5:38, 10:20] = True
>>> beside = np.zeros((40, 30), bool); beside[:, 2:6] = beside[:, 24:28] = True
>>> env = np.full(30, np.nan); env[10:20] = 25.0  # the level's top row per column
>>> chk = background_check(lab, beside, usable, env)
>>> round(chk.delta_e_liquid, 1), round(chk.delta_e_air, 1), round(chk.agreement, 2)
(30.0, 0.0, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .evidence import channel_sum, median

#: Delta E (CIELAB) below which two colours count as the same under sensor noise: the contrast
#: the check asks of the liquid is taken as at least this.
DELTA_E_FLOOR = 5.0
#: Fewest pixels of the background beside a row for it to give that row's background.
MIN_BESIDE_PER_ROW = 3
#: Fewest pixels in each of the air and liquid parts for a check.
MIN_PART_PIXELS = 20


@dataclass(frozen=True)
class BackgroundCheck:
    """How the parts above and below a level compare with the background beside the container.

    Attributes
    ----------
    delta_e_liquid, delta_e_air : float
        Median Delta E between the pixels below (above) the level and the background beside
        them on the same image row.
    agreement : float
        In [0, 1]: ``(dE_liquid - dE_air) / max(dE_liquid, DELTA_E_FLOOR)``; 1 when the air
        looks like the background and the liquid does not, 0 when the air differs as much.
    """

    delta_e_liquid: float
    delta_e_air: float
    agreement: float


@dataclass(frozen=True)
class BesideIndex:
    """Which background pixels give each crop row its background: the image-free part of `row_background`.

    Attributes
    ----------
    rows : (R,) int array
        Crop rows with at least `MIN_BESIDE_PER_ROW` beside pixels.
    cols : (R, m) int array
        Per such row, the columns taken (evenly spaced over its beside pixels; padding where
        ``valid`` is False).
    valid : (R, m) bool array
    count : (R,) int array
        Columns taken per row.
    height : int
        Crop rows in all.
    """

    rows: np.ndarray
    cols: np.ndarray
    valid: np.ndarray
    count: np.ndarray
    height: int


def beside_index(beside: np.ndarray, max_per_row: int = 64) -> BesideIndex | None:
    """The `BesideIndex` of a beside mask ``(h, w)``; None when no row has enough pixels.

    A row with more than ``max_per_row`` beside pixels takes that many, evenly spaced.
    """
    count = beside.sum(axis=1)
    rows = np.flatnonzero(count >= MIN_BESIDE_PER_ROW)
    if len(rows) == 0:
        return None
    # Per row, the beside pixels' columns first (stable: left to right), then a strided pick.
    order = np.argsort(~beside[rows], axis=1, kind="stable")
    k = count[rows]
    m = int(min(max_per_row, k.max()))
    pick = np.floor((np.arange(m)[None, :] + 0.5) * np.maximum(k, m)[:, None] / m).astype(np.int64)
    pick = np.minimum(pick, k[:, None] - 1)
    valid = np.arange(m)[None, :] < k[:, None]
    cols = np.take_along_axis(order, np.where(valid, pick, 0), axis=1)
    return BesideIndex(rows, cols, valid, np.minimum(k, m), beside.shape[0])


def _index(beside) -> BesideIndex | None:
    if beside is None or isinstance(beside, BesideIndex):
        return beside
    return beside_index(np.asarray(beside, dtype=bool))


def row_background(lab: np.ndarray, beside) -> np.ndarray | None:
    """``(h, 3)`` median colour of the background beside the container on each crop row.

    ``beside`` is the beside mask ``(h, w)`` or its `BesideIndex` (made once for a fixed
    region). Rows with too few beside pixels take the nearest rows' values (linear
    interpolation); None when no row has enough.

    Examples
    --------
    >>> lab = np.zeros((4, 10, 3), np.float32); lab[:, :, 0] = np.arange(10)
    >>> beside = np.zeros((4, 10), bool); beside[:, [0, 1, 8]] = True; beside[2] = False
    >>> row_background(lab, beside)[:, 0].tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    idx = _index(beside)
    if idx is None:
        return None
    lab = np.asarray(lab)
    h, w, C = lab.shape
    # The samples gathered channel by channel, (C, R, m): sorted along their last, contiguous
    # axis (sorting along the middle axis of an (R, m, C) array is several times slower).
    pix = idx.rows[:, None] * w + idx.cols
    vals = np.take(lab.reshape(-1), pix * C + np.arange(C)[:, None, None])
    np.copyto(vals, np.inf, where=~idx.valid)  # padding last
    vals.sort(axis=-1)
    n = idx.count
    r = np.arange(len(idx.rows))
    med = 0.5 * (vals[:, r, (n - 1) // 2].astype(np.float64) + vals[:, r, n // 2])  # (C, R)
    every = np.arange(h)
    out = np.empty((h, C))
    for c in range(C):
        out[:, c] = np.interp(every, idx.rows, med[c])
    return out


def background_check(lab: np.ndarray, beside, usable: np.ndarray, envelope: np.ndarray) -> BackgroundCheck | None:
    """Compare the parts of the container above and below a level with the background beside it.

    Parameters
    ----------
    lab : (h, w, 3) float array
        The crop in CIELAB.
    beside : (h, w) bool array, BesideIndex or None
        Background pixels next to the container (`Region.beside`), or their `beside_index`.
    usable : (h, w) bool array
        The container's own pixels that count.
    envelope : (w,) float array
        Per crop column, the row of the top of the liquid region (NaN where the level does not
        cover the column; see `upper_envelopes`).

    Returns
    -------
    BackgroundCheck or None
        None when there is no background beside, or either part has too few pixels.

    Examples
    --------
    >>> lab = np.zeros((40, 30, 3), np.float32); lab[..., 0] = 60.0
    >>> lab[:, 10:20, 1] = 30.0                      # the whole inside tinted: brimful, read at row 25
    >>> usable = np.zeros((40, 30), bool); usable[5:38, 10:20] = True
    >>> beside = np.zeros((40, 30), bool); beside[:, 2:6] = True
    >>> env = np.full(30, np.nan); env[10:20] = 25.0
    >>> background_check(lab, beside, usable, env).agreement
    0.0
    """
    bg = row_background(lab, beside)
    if bg is None:
        return None
    env = np.asarray(envelope)
    w = np.shape(lab)[1]
    # The container's pixels in the columns the level covers, as flat indices: Delta E is
    # needed at those alone. Below the envelope (row >= its top) they are liquid, above air.
    pix = np.flatnonzero(usable & np.isfinite(env)[None, :])
    rows = pix // w
    liquid = rows >= env[pix - rows * w]
    n_liquid = int(np.count_nonzero(liquid))
    if n_liquid < MIN_PART_PIXELS or len(pix) - n_liquid < MIN_PART_PIXELS:
        return None
    d = _delta_e(lab, bg, pix, rows)
    d_liq, d_air = float(median(d[liquid])), float(median(d[~liquid]))
    agree = float(np.clip((d_liq - d_air) / max(d_liq, DELTA_E_FLOOR), 0.0, 1.0))
    return BackgroundCheck(d_liq, d_air, agree)


def inside_delta_e(lab: np.ndarray, beside, usable: np.ndarray) -> float | None:
    """Median Delta E between the container's pixels and the background beside them, row by row.

    What tells an empty container (its inside looks like the background) from one full to the
    brim or with tinted walls, when no level line is seen; None without background beside.

    Examples
    --------
    >>> lab = np.zeros((20, 30, 3), np.float32); lab[..., 0] = 50.0; lab[:, 10:20, 1] = 25.0
    >>> usable = np.zeros((20, 30), bool); usable[:, 11:19] = True
    >>> beside = np.zeros((20, 30), bool); beside[:, 2:6] = True
    >>> inside_delta_e(lab, beside, usable)
    25.0
    """
    if not usable.any():
        return None
    bg = row_background(lab, beside)
    if bg is None:
        return None
    return float(median(_delta_e(lab, bg, np.flatnonzero(usable))))


def _delta_e(lab, bg, pix, rows=None):
    """``(K,)`` float32 Delta E to its row's background ``bg`` ``(h, C)`` of each pixel of ``lab``
    at the flat indices ``pix`` ``(K,)`` into its ``(h, w)`` grid (``rows``: their rows, if known).
    """
    lab = np.asarray(lab, dtype=np.float32)
    w, C = lab.shape[1], lab.shape[2]
    if rows is None:
        rows = pix // w
    # The pixels and their rows' background gathered as (K, C) rows (np.take is several times
    # faster than fancy indexing here), the channels summed as before by `channel_sum`.
    diff = np.take(lab.reshape(-1, C), pix, axis=0)
    diff -= np.take(bg.astype(np.float32), rows, axis=0)
    diff *= diff
    return np.sqrt(channel_sum(diff.reshape(-1, 1, C)).reshape(-1))


def no_line_hint(delta_e: float | None) -> str:
    """What a container without a visible level line may hold, from `inside_delta_e`.

    Examples
    --------
    >>> no_line_hint(2.0)
    'its inside looks like the background beside it (2 Delta E): empty, or a clear liquid whose line is not seen'
    """
    if delta_e is None:
        return ""
    if delta_e < DELTA_E_FLOOR:
        return f"its inside looks like the background beside it ({delta_e:.0f} Delta E): empty, or a clear liquid whose line is not seen"
    if delta_e > 3 * DELTA_E_FLOOR:
        return f"its inside differs from the background beside it ({delta_e:.0f} Delta E): full to the brim, tinted walls, or the line hidden"
    return f"its inside differs a little from the background beside it ({delta_e:.0f} Delta E)"
