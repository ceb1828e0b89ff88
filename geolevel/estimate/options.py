"""Typed options of the level estimator, with documented defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import DTypeError, InputError
from ..validate import as_bool, as_int, as_scalar

#: Widest band (px) around the container's own edges that `EstimatorOptions.structure_px` may ignore.
MAX_STRUCTURE_PX = 50.0
#: Narrowest `BezierOptions.search_px`: the edge profile is sampled every 0.5 px and its peak
#: needs a sample on each side of the line (3 samples).
MIN_BEZIER_SEARCH_PX = 0.5
#: Widest `BezierOptions.search_px`: a wider band reaches the rim and bottom edges, and its cost
#: (samples per curve point) grows with it.
MAX_BEZIER_SEARCH_PX = 50.0
#: Finest grid step (m) of level hypotheses: 10 um, a hundredth of a millimetre, below what any
#: camera resolves; a finer one only costs memory and time (1 nm asked for 44 GB).
MIN_HEIGHT_STEP = 1e-5


@dataclass(frozen=True)
class BezierOptions:
    """The free-form contact line: a cubic Bezier fit by RANSAC to edge points.

    Attributes
    ----------
    search_px : float
        Edge points are searched this far (px) on each side of the geometric contact line (4);
        `MIN_BEZIER_SEARCH_PX` to `MAX_BEZIER_SEARCH_PX`.
    threshold_px : float
        RANSAC inlier distance (px) (1.5); > 0.
    max_trials : int
        RANSAC trials (12: with 70 % inliers, 96 % chance of a clean sample); >= 1.

    Examples
    --------
    >>> BezierOptions(search_px=6).search_px
    6
    >>> BezierOptions(search_px=0)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `search_px` must be 0.5 to 50 px, got 0
    """

    search_px: float = 4.0
    threshold_px: float = 1.5
    max_trials: int = 12

    def __post_init__(self):
        if not MIN_BEZIER_SEARCH_PX <= as_scalar("search_px", self.search_px) <= MAX_BEZIER_SEARCH_PX:
            raise InputError(f"`search_px` must be {MIN_BEZIER_SEARCH_PX:g} to {MAX_BEZIER_SEARCH_PX:g} px, got {self.search_px}")
        as_scalar("threshold_px", self.threshold_px, positive=True)
        as_int("max_trials", self.max_trials, minimum=1)


@dataclass(frozen=True)
class EstimatorOptions:
    """How the level is estimated. Each switch is an ablation of the DTLD-style table.

    Attributes
    ----------
    height_step : float
        Grid step (m) of the coarse level hypotheses (1 mm); at least `MIN_HEIGHT_STEP`.
    fine_step : float
        Grid step (m) of the fine pass around the coarse peak (0.1 mm); with ``subpixel``. At
        least `MIN_HEIGHT_STEP`, at most ``height_step``.
    generators : int
        Points around the wall per hypothesis (64).
    rectify : bool
        Colour rectification of the region (True).
    subpixel : bool
        Refine the level below the grid step (True).
    refraction : bool
        Model the shift of the contact line seen through the front wall (True).
    meniscus : bool
        Model the meniscus: the line seen is where the liquid climbs the wall (True).
    back_weight : float
        Weight of the back half of the contact curve, seen through the liquid or the air (0.5).
    both_halves : bool
        Where the back half of a level's curve is seen, the hypothesis must show on both halves
        (weighted geometric mean of their scores) rather than on their sum (True).
    contrast_weight : float
        Weight of the appearance change across the curve relative to the edge term (0.25). The
        region split also weighs how unlike liquid and air look, over the whole container;
        0.5 -> 0.25 lowered MAPE on each of five rendered sets but one (equal there): 0.309 ->
        0.285 pooled, F1@0.5 0.775 -> 0.784 (`benchmarks/compare_options.py`).
    contrast_px : float
        Distance (px) on each side of the curve at which appearance is compared (3).
    silhouette_margin_px : float
        Curve points closer than this to the container's outline are ignored: there the wall is
        seen at grazing angles and its own edges dominate (4).
    min_points : int
        Fewest visible curve points (of ``generators``) for an estimate (6). A thin or distant
        container shows few: a 15 mL tube 40 px wide keeps 7 or 8 of its 32 front points clear
        of the silhouette margin. Few points also lower the confidence (its coverage factor).
    region_weight : float
        In [0, 1]: how much the region split (liquid below vs air above, by colour) weighs on the
        edge score; 0 switches it off (0.85).
    region_power : float
        Exponent of the normalised region split in the weight (1).
    continuation_weight : float
        How much an edge that continues outside the container's outline (a background edge seen
        through it) is discounted: the score is multiplied by ``1 - w * outside / inside`` (0.5).
    structure_px : float
        Edge evidence within this distance (px) of the container's own rim and bottom edges,
        front and back halves, is ignored: those edges are there full or empty (2.5); 0 keeps it.
    background_px : int
        Width (px) of the band of background beside the container that the reported level's
        air part is compared with, row by row (12); 0 skips the check (`background`).
    background_agreement : float
        In (0, 1]: the background check's agreement at and above which the confidence is kept
        whole; below it the confidence shrinks in proportion (0.5).
    liquid_delta_e : float
        A liquid column changes how the background looks through it (tint, refraction): where
        the part a level calls liquid differs from the background beside it by less than this
        (CIE Delta E, median over its pixels), the confidence shrinks in proportion (8); an empty
        container read at some edge looks like that. 0 switches it off.
    tophat_window : float
        Half width (m) of the running median subtracted from the score profile (4 mm): broad
        responses (texture seen through the liquid) are removed, sharp lines kept.
    end_margin : float
        No level hypothesis lies closer than this (m) to the inner bottom, whose edges every
        container shows (1.5 mm): a thinner layer is reported as not found.
    top_margin : float
        Likewise below the opening (1.5 mm): the rim shows edges in every container, so a
        brimful container is reported as not found or read lower (a known limitation).
    height_range : (float, float) or None
        Search the level only between these heights (m, above the inner bottom), when the
        caller knows roughly where it is (a robot that dispensed a volume, a fill calibration);
        None searches the whole container (default).
    bezier : BezierOptions or None
        The free-form contact line's fit (`BezierOptions()`); None skips it (the result then has
        no ``bezier``, ``height_from_bezier`` or ``curve_agreement_px``): the level is the same,
        a read about a fifth faster, for a device that needs only the level.
    """

    height_step: float = 1e-3
    fine_step: float = 0.1e-3
    generators: int = 64
    rectify: bool = True
    subpixel: bool = True
    refraction: bool = True
    meniscus: bool = True
    back_weight: float = 0.5
    both_halves: bool = True
    contrast_weight: float = 0.25
    contrast_px: float = 3.0
    silhouette_margin_px: float = 4.0
    min_points: int = 6
    region_weight: float = 0.85
    region_power: float = 1.0
    continuation_weight: float = 0.5
    structure_px: float = 2.5
    background_px: int = 12
    background_agreement: float = 0.5
    liquid_delta_e: float = 8.0
    tophat_window: float = 4e-3
    end_margin: float = 1.5e-3
    top_margin: float = 1.5e-3
    height_range: tuple[float, float] | None = None
    bezier: BezierOptions | None = field(default_factory=BezierOptions)

    def __post_init__(self):
        if self.bezier is not None and not isinstance(self.bezier, BezierOptions):
            raise DTypeError(f"`bezier` must be a BezierOptions or None, got {type(self.bezier).__name__}")
        for name in ("height_step", "fine_step"):
            if not as_scalar(name, getattr(self, name), positive=True) >= MIN_HEIGHT_STEP:
                raise InputError(f"`{name}` must be at least {MIN_HEIGHT_STEP * 1e3:g} mm (m in the library: 1e-3 for 1 mm), "
                                 f"got {getattr(self, name)!r}")
        if self.fine_step > self.height_step:
            # The fine pass spans one coarse step each side of the peak: a coarser step lands on its ends.
            raise InputError(f"`fine_step` ({self.fine_step:g} m) must be at most `height_step` ({self.height_step:g} m)")
        if not 8 <= as_int("generators", self.generators) <= 2048:
            raise InputError(f"`generators` must be 8 to 2048, got {self.generators}")
        for name in ("rectify", "subpixel", "refraction", "meniscus", "both_halves"):
            as_bool(name, getattr(self, name))
        if not 0 < as_scalar("background_agreement", self.background_agreement) <= 1:
            raise InputError(f"`background_agreement` must be in (0, 1], got {self.background_agreement}")
        as_scalar("liquid_delta_e", self.liquid_delta_e, nonnegative=True)
        as_int("background_px", self.background_px, minimum=0)
        if as_scalar("structure_px", self.structure_px, nonnegative=True) > MAX_STRUCTURE_PX:
            raise InputError(f"`structure_px` must be at most {MAX_STRUCTURE_PX:g} px (a band that wide hides the container), "
                             f"got {self.structure_px}")
        if as_int("min_points", self.min_points, minimum=1) > self.generators:
            raise InputError(f"`min_points` ({self.min_points}) must be at most `generators` ({self.generators}), "
                             "the points each level's line has")
        if not 0 <= as_scalar("region_weight", self.region_weight) <= 1:
            raise InputError(f"`region_weight` must be in [0, 1], got {self.region_weight}")
        if self.height_range is not None:
            try:
                lo, hi = (float(v) for v in self.height_range)
            except (TypeError, ValueError):
                raise InputError(f"`height_range` must be (low, high) in metres, got {self.height_range!r}") from None
            if not (0.0 <= lo < hi and hi < float("inf")):
                raise InputError(f"`height_range` must satisfy 0 <= low < high, got {self.height_range!r}")
            object.__setattr__(self, "height_range", (lo, hi))
        for name in ("back_weight", "contrast_weight", "contrast_px", "silhouette_margin_px", "tophat_window", "end_margin",
                     "top_margin", "region_power", "continuation_weight"):
            as_scalar(name, getattr(self, name), nonnegative=True)
