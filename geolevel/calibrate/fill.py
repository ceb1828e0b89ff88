"""Fill calibration: correct a container's entry from images of it holding known volumes.

A new container's entry is rarely exact: the inner bottom sits a few mm higher than the
outside suggests, the wall is thicker than nominal, a drawing's scale is off. Each image of the
container holding a known (pipetted or weighed) volume gives one equation: the volume below
the level the estimator sees must equal the known one. The uncertain parameters

- ``bottom``: offset (m) added to the inner bottom's height,
- ``wall``: offset (m) added to the wall thickness,
- ``scale``: factor on every dimension,

are fitted with CasADi/IPOPT by weighted least squares, each with a Gaussian prior around the
entry (its sigma in `FillCalibrationOptions`). A parameter the images do not determine (its
posterior sigma near its prior's) is held at the entry and reported as not identifiable, the
least determined first, and the rest refitted: left free, it would drift with the noise and move
parts of the model the images never saw (a scale that lifts the rim, say).
Volumes below a level only see the cavity's cross-section and its bottom, so for a straight
cylinder ``wall`` and ``scale`` trade against each other: a cylinder's cross-section and bottom
are what calibration can pin.

The observation of an image is the liquid surface's height ``z`` (m) on the container's axis in
the container frame (origin at the outer bottom): it hardly depends on the uncertain
parameters (the front and back halves of the contact line move in opposite directions when the
radius changes), so the images are measured once with the entry, refitted, and measured again
with the updated entry until the parameters settle (``rounds``). The volume model is the
upright cavity's closed form, so the container must stand upright (``FILL_MAX_TILT_RAD``).

Examples
--------
>>> from geolevel.container import cylinder
>>> true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
>>> entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0015, bottom=0.0015)
>>> samples = [FillSample(f"img{i}", true.volume(h), 0.004 + h) for i, h in enumerate((0.02, 0.05, 0.08))]
>>> cal = fit_fill(entry, samples, FillCalibrationOptions(parameters=("bottom", "wall")))
>>> cal.ok, round(cal.parameters["bottom"] * 1e3, 1), round(cal.parameters["wall"] * 1e3, 1)
(True, 2.5, 0.5)
>>> round(float(cal.container.spec["bottom"]), 1), round(float(cal.container.spec["wall"]), 1)
(4.0, 2.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera
from ..container.model import Container
from ..container.spec import VOLUME_TABLE_KEY, from_spec, volume_table_entry
from ..conventions import ML_PER_M3, MM_PER_M
from ..errors import DTypeError, InputError, ShapeError
from ..tolerances import FILL_MAX_TILT_RAD, HEIGHT_XTOL_M, MIN_VOLUME_M3
from ..transforms import as_rigid
from ..validate import as_direction, as_image, as_instance, as_int, as_options, as_scalar, as_sequence

#: The parameters a fill calibration can fit, in this order.
PARAMETERS = ("bottom", "wall", "scale")

#: A fitted parameter this many prior sigmas from the entry means the images and the entry
#: disagree (wrong levels, wrong volumes or the wrong container), not that the entry is refined.
PRIOR_BOUND = 4.0

#: What a calibration that finds no clear line in most of its images tells the user. On the
#: rendered sets clear water reads worst (MAPE 0.62 on seed 12001, against 0.14-0.29 for tinted
#: liquids) and so do views within 10 degrees of the surface (median 2.1 mm against 0.3-0.7 above).
WEAK_LINE_HINT = ("The liquid's line is weak in these images: a tinted liquid (a drop of food colouring) "
                  "and a camera 20 degrees or more above the surface show it better")

#: Samples whose volume residual after the fit exceeds this many sigmas are named as outliers.
OUTLIER_SIGMAS = 3.0

#: Thinnest wall or bottom (m) a calibrated entry may have: thinner is no lab container.
MIN_WALL = 0.2e-3

_KINDS = ("cylinder", "frustum", "box")


@dataclass(frozen=True)
class FillCalibrationOptions:
    """How a fill calibration weighs its evidence; the defaults suit a lab container.

    Attributes
    ----------
    parameters : tuple of str
        Which of ``"bottom"``, ``"wall"``, ``"scale"`` to fit (default all three); the others
        stay at the entry.
    prior_bottom_sigma : float
        Prior sigma (m) of the bottom offset (default 5 mm: a moulded or blown base is rarely
        further off than that).
    prior_wall_sigma : float
        Prior sigma (m) of the wall offset (default 1.5 mm).
    prior_scale_sigma : float
        Prior sigma of the scale (default 0.03: a drawing or a ruler reading 3 % off).
    volume_sigma : float
        Relative sigma of the known volumes (default 0.01: a pipette or a balance).
    level_sigma : float
        Sigma (m) of the level the estimator reads (default 0.5 mm, its median error on rendered
        scenes with known pose).
    min_confidence : float
        Images whose estimate has a lower confidence are rejected with the reason (default 0.05:
        inside the search window a level rarely stands out as clearly as in a whole container).
    rounds : int
        Measure-and-refit rounds over the images (default 3); stops early when the parameters
        change by less than 0.01 mm.
    identifiable_ratio : float
        A parameter counts as determined by the images when its posterior sigma is below this
        fraction of its prior sigma (default 0.5).
    window_sigmas : float
        The level of each image is searched within this many sigmas of where the entry and its
        priors put the known volume (default 4): an edge far from any level the container
        could show for that volume (the rim, a shadow) is not taken for it.
    """

    parameters: tuple[str, ...] = PARAMETERS
    prior_bottom_sigma: float = 0.005
    prior_wall_sigma: float = 0.0015
    prior_scale_sigma: float = 0.03
    volume_sigma: float = 0.01
    level_sigma: float = 0.0005
    min_confidence: float = 0.05
    rounds: int = 3
    identifiable_ratio: float = 0.5
    window_sigmas: float = 4.0

    def __post_init__(self):
        if not isinstance(self.parameters, (tuple, list)):
            raise DTypeError(f"`parameters` must be a tuple of names among {list(PARAMETERS)}, "
                             f"got {type(self.parameters).__name__} {self.parameters!r}")
        params = tuple(self.parameters)
        bad = [p for p in params if p not in PARAMETERS]
        if bad or not params or len(set(params)) != len(params):
            raise InputError(f"`parameters` must be distinct names among {list(PARAMETERS)}, got {list(params)}")
        object.__setattr__(self, "parameters", params)
        for name in ("prior_bottom_sigma", "prior_wall_sigma", "prior_scale_sigma", "volume_sigma", "level_sigma"):
            if not as_scalar(name, getattr(self, name)) > 0:
                raise InputError(f"`{name}` must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= as_scalar("min_confidence", self.min_confidence) <= 1.0:
            raise InputError(f"`min_confidence` must be in [0, 1], got {self.min_confidence!r}")
        object.__setattr__(self, "rounds", as_int("rounds", self.rounds, minimum=1))
        if not as_scalar("window_sigmas", self.window_sigmas) > 0:
            raise InputError(f"`window_sigmas` must be > 0, got {self.window_sigmas!r}")
        if not 0.0 < as_scalar("identifiable_ratio", self.identifiable_ratio) < 1.0:
            raise InputError(f"`identifiable_ratio` must be in (0, 1), got {self.identifiable_ratio!r}")

    def prior_sigma(self, name: str) -> float:
        """The prior sigma of one parameter (m for offsets, unitless for the scale)."""
        return {"bottom": self.prior_bottom_sigma, "wall": self.prior_wall_sigma, "scale": self.prior_scale_sigma}[name]


@dataclass(frozen=True)
class FillSample:
    """One image's evidence: a known volume and the level seen.

    Attributes
    ----------
    name : str
        Which image (for messages and reports).
    volume : float
        Known liquid volume (m^3).
    level_z : float
        Height (m) of the liquid surface on the container's axis, in the container frame (from
        the outer bottom), as the estimator reads it.
    """

    name: str
    volume: float
    level_z: float

    def __post_init__(self):
        object.__setattr__(self, "volume", as_scalar("volume", self.volume, nonnegative=True))
        object.__setattr__(self, "level_z", as_scalar("level_z", self.level_z))


@dataclass(frozen=True)
class FillCalibration:
    """A fill calibration's outcome.

    Attributes
    ----------
    ok : bool
    reason : str
        Why not ok, or what was found not identifiable.
    container : Container
        The calibrated container (the entry's own when not ok).
    parameters : dict of str to float
        Fitted ``bottom`` / ``wall`` offsets (m) and ``scale``; fixed ones at 0 / 0 / 1.
    sigma : dict of str to float
        Posterior sigma of each fitted parameter (Gauss-Newton at the optimum).
    identifiable : dict of str to bool
        Whether the images determined each fitted parameter (see ``identifiable_ratio``).
    samples : tuple of FillSample
        The evidence used (last round's levels).
    rejected : tuple of (str, str)
        ``(image name, reason)`` of the images not used.
    volume_error_before, volume_error_after : (N,) float64 arrays
        Predicted minus known volume (m^3) per sample, with the entry and with the calibration.
    solver_status : str
        IPOPT's return status of the last fit.
    rounds : int
        Measure-and-refit rounds run.
    """

    ok: bool
    reason: str
    container: Container
    parameters: dict
    sigma: dict = field(default_factory=dict)
    identifiable: dict = field(default_factory=dict)
    samples: tuple = ()
    rejected: tuple = ()
    volume_error_before: np.ndarray = field(default_factory=lambda: np.zeros(0))
    volume_error_after: np.ndarray = field(default_factory=lambda: np.zeros(0))
    solver_status: str = ""
    rounds: int = 0

    def summary(self) -> dict:
        """Figures for people and JSON: offsets in mm, volume errors in mL."""
        def ml(a):
            return [round(float(v) * ML_PER_M3, 3) for v in a]

        return {
            "ok": self.ok, "reason": self.reason, "solver_status": self.solver_status, "rounds": self.rounds,
            "bottom_offset_mm": round(self.parameters.get("bottom", 0.0) * MM_PER_M, 3),
            "wall_offset_mm": round(self.parameters.get("wall", 0.0) * MM_PER_M, 3),
            "scale": round(self.parameters.get("scale", 1.0), 5),
            "sigma": {k: round(v * (1 if k == "scale" else MM_PER_M), 4) for k, v in self.sigma.items()},
            "identifiable": dict(self.identifiable),
            "samples": [s.name for s in self.samples], "rejected": [list(r) for r in self.rejected],
            "volume_error_before_ml": ml(self.volume_error_before), "volume_error_after_ml": ml(self.volume_error_after),
        }


def _check_container(container) -> Container:
    as_instance("container", container, Container, "geolevel Container")
    return container


def _check_options(options) -> FillCalibrationOptions:
    return as_options("options", options, FillCalibrationOptions)


def _check_sequence(name: str, value, of: type) -> tuple:
    """``value`` as a tuple of ``of`` objects, or an error naming ``name`` or the index of the first stranger."""
    items = as_sequence(name, value, of.__name__)
    for k, item in enumerate(items):
        if not isinstance(item, of):
            raise DTypeError(f"`{name}[{k}]` must be a {of.__name__}, got {type(item).__name__}")
    return items


def _dims_m(container: Container) -> dict:
    spec = container.spec
    if container.kind not in _KINDS:
        raise InputError(
            f"`container` {container.name!r} is a {container.kind!r} entry: fill calibration fits the dimensions of "
            f"{list(_KINDS)} entries only"
        )
    keys = {"cylinder": ("outer_radius", "height", "wall", "bottom"),
            "frustum": ("bottom_outer_radius", "top_outer_radius", "height", "wall", "bottom"),
            "box": ("width", "depth", "height", "wall", "bottom")}[container.kind]
    return {k: float(spec[k]) / MM_PER_M for k in keys}


def _volume_expr(kind: str, dims: dict, closed: bool, theta: dict, z):
    """Volume (m^3) below the plane at axis height ``z`` for the parameters ``theta`` (CasADi or float)."""
    import casadi as ca

    s, dw, db = theta["scale"], theta["wall"], theta["bottom"]
    H = s * dims["height"]
    w = s * dims["wall"] + dw
    b = s * dims["bottom"] + db
    top = H - w if closed else H
    L = ca.fmin(ca.fmax(z - b, 0.0), top - b)
    if kind == "box":
        return (s * dims["width"] - 2 * w) * (s * dims["depth"] - 2 * w) * L
    R0 = s * dims.get("bottom_outer_radius", dims.get("outer_radius"))
    R1 = s * dims.get("top_outer_radius", dims.get("outer_radius"))
    k = (R1 - R0) / H
    r_b = R0 + k * b - w * ca.sqrt(1 + k * k)
    return np.pi * (r_b * r_b * L + r_b * k * L * L + k * k * L * L * L / 3.0)


def _updated(container: Container, dims: dict, theta: dict, extra_fields: dict) -> Container:
    s = theta["scale"]
    spec = dict(container.spec)
    for key, v in dims.items():
        spec[key] = v * s
    spec["wall"] = dims["wall"] * s + theta["wall"]
    spec["bottom"] = dims["bottom"] * s + theta["bottom"]
    for key in dims:
        spec[key] = float(round(spec[key] * MM_PER_M, 4))
    spec.update(extra_fields)
    table = spec.pop(VOLUME_TABLE_KEY, None)
    calibrated = from_spec(spec, source=f"fill calibration of {container.name!r}")
    if table is None:
        return calibrated
    # The entry's height-to-volume table is derived data: it is redrawn for the new geometry.
    h = table.get("height_mm", [])
    step = float(h[1] - h[0]) if len(h) > 1 else 1.0
    spec[VOLUME_TABLE_KEY] = volume_table_entry(calibrated, step)
    return from_spec(spec, source=f"fill calibration of {container.name!r}")


def check_consistent(samples, options: FillCalibrationOptions | None = None) -> None:
    """Raise when the samples contradict each other: more liquid at a clearly lower level.

    "Clearly" is beyond the known volumes' and the levels' sigmas (3 sigma of each).

    Raises
    ------
    InputError
        Naming both images and their volumes and levels.

    Examples
    --------
    >>> check_consistent([FillSample("a.png", 100e-6, 0.05), FillSample("b.png", 150e-6, 0.03)])
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `samples` contradict each other: 'b.png' holds more liquid (150.0 mL) than 'a.png' (100.0 mL) at a lower level (30.00 vs 50.00 mm)
    """
    opt = _check_options(options)
    samples = _check_sequence("samples", samples, FillSample)
    for a in samples:
        for b in samples:
            more = b.volume > a.volume * (1 + 3 * opt.volume_sigma)
            lower = b.level_z < a.level_z - 3 * opt.level_sigma
            if more and lower:
                raise InputError(
                    f"`samples` contradict each other: {b.name!r} holds more liquid ({b.volume * ML_PER_M3:.1f} mL) than "
                    f"{a.name!r} ({a.volume * ML_PER_M3:.1f} mL) at a lower level "
                    f"({b.level_z * MM_PER_M:.2f} vs {a.level_z * MM_PER_M:.2f} mm)"
                )


def fit_fill(container: Container, samples, options: FillCalibrationOptions | None = None) -> FillCalibration:
    """Fit the uncertain parameters of an entry to known volumes at measured levels.

    Parameters
    ----------
    container : Container
        The entry to correct: a cylinder, frustum or box.
    samples : sequence of FillSample
        At least two, at least one with liquid.
    options : FillCalibrationOptions

    Returns
    -------
    FillCalibration
        ``ok`` False with the reason when IPOPT fails; the container then is the entry's.

    Raises
    ------
    InputError
        Too few samples, a sample above the brim, contradicting samples, an unsupported kind.

    Examples
    --------
    >>> from geolevel.container import box
    >>> true = box("f", width=0.06, depth=0.03, height=0.1, wall=0.0012, bottom=0.004)
    >>> entry = box("f", width=0.06, depth=0.03, height=0.1, wall=0.0012, bottom=0.0015)
    >>> s = [FillSample(str(h), true.volume(h), 0.004 + h) for h in (0.01, 0.04)]
    >>> cal = fit_fill(entry, s, FillCalibrationOptions(parameters=("bottom",)))
    >>> round(cal.parameters["bottom"] * 1e3, 1), cal.identifiable
    (2.5, {'bottom': True})
    """
    _check_container(container)
    samples = _check_sequence("samples", samples, FillSample)
    opt = _check_options(options)
    if len(samples) < 2:
        raise InputError(f"`samples` must hold at least 2 images with known volumes, got {len(samples)}")
    if not any(s.volume > 0 for s in samples):
        raise InputError("`samples` are all empty: at least one image must hold liquid")
    dims = _dims_m(container)
    closed = bool(container.spec.get("closed", False))
    for s in samples:
        # No fitted wall, bottom or scale puts liquid below the outer bottom or above the brim.
        if not -HEIGHT_XTOL_M <= s.level_z <= dims["height"] + HEIGHT_XTOL_M:
            raise InputError(f"{s.name}: `level_z` {s.level_z * 1e3:.2f} mm is outside {container.name!r} "
                             f"(its outer bottom is at 0, its brim at {dims['height'] * 1e3:.2f} mm)")
    check_consistent(samples, opt)

    theta = {"bottom": 0.0, "wall": 0.0, "scale": 1.0}
    before = _volume_errors(container, dims, closed, theta, samples)
    free, held, pinned = list(opt.parameters), [], []
    while True:
        fitted, ratio, status, success, pinned = _solve(container, dims, closed, samples, tuple(free), opt)
        if not success:
            return FillCalibration(False, f"IPOPT did not converge ({status})", container, dict(theta),
                                   samples=samples, volume_error_before=before, volume_error_after=before, solver_status=status)
        if pinned and held:
            # A wall or bottom driven to its physical minimum: what was held takes the rest after all.
            free, held = list(opt.parameters), []
            fitted, ratio, status, success, pinned = _solve(container, dims, closed, samples, tuple(free), opt)
            if not success:
                return FillCalibration(False, f"IPOPT did not converge ({status})", container, dict(theta), samples=samples,
                                       volume_error_before=before, volume_error_after=before, solver_status=status)
            break
        worst = int(np.argmax(ratio))
        if ratio[worst] < opt.identifiable_ratio or len(free) == 1:
            break
        # Not determined by the images: held at the entry rather than left to drift with the noise.
        held.append(free.pop(worst))
    sigma = {p: float(ratio[i] * opt.prior_sigma(p)) for i, p in enumerate(free)}
    ident = {p: bool(ratio[i] < opt.identifiable_ratio) for i, p in enumerate(free)}
    ident.update({p: False for p in held})
    after = _volume_errors(container, dims, closed, fitted, samples)
    base = {"bottom": 0.0, "wall": 0.0, "scale": 1.0}
    at_bound = [p for p in free if abs(fitted[p] - base[p]) >= (PRIOR_BOUND - 1e-3) * opt.prior_sigma(p)]
    if at_bound:
        return FillCalibration(False, f"{', '.join(at_bound)} would move more than {PRIOR_BOUND:g} prior sigmas from the "
                                      f"entry: the levels read and the known volumes disagree with it (check the images, "
                                      f"the volumes and the container)", container, fitted, sigma, ident, samples, (),
                               before, after, status)
    record = {"method": "fill", "samples": [s.name for s in samples],
              "bottom_offset_mm": round(fitted["bottom"] * MM_PER_M, 4), "wall_offset_mm": round(fitted["wall"] * MM_PER_M, 4),
              "scale": round(fitted["scale"], 6), "fitted": list(free), "held_at_entry": held,
              "volume_rms_ml_before": round(float(np.sqrt(np.mean(before ** 2))) * ML_PER_M3, 3),
              "volume_rms_ml_after": round(float(np.sqrt(np.mean(after ** 2))) * ML_PER_M3, 3)}
    try:
        calibrated = _updated(container, dims, fitted, {"calibration": record})
    except InputError as err:
        return FillCalibration(False, f"the fitted parameters give no valid container: {err}", container, fitted,
                               sigma, ident, samples, (), before, before, status)
    notes = []
    if pinned:
        notes.append(f"{' and '.join(pinned)} at the physical minimum ({MIN_WALL * MM_PER_M:g} mm): the images ask for a larger "
                     f"cavity than the entry's outside allows, so the weakly determined parameters took the rest")
    sig = np.array([_volume_sigma(container, dims, closed, smp, opt) for smp in samples])
    outliers = [f"{smp.name} ({e / sg:+.1f} sigma)" for smp, e, sg in zip(samples, after, sig) if abs(e) > OUTLIER_SIGMAS * sg]
    if 2 * len(outliers) > len(samples):
        # No entry of this shape explains most readings: they, not the entry, are off.
        return FillCalibration(False, f"the readings do not fit one entry of this shape: {len(outliers)} of {len(samples)} are "
                                      f"beyond {OUTLIER_SIGMAS:g} sigma after the fit ({', '.join(outliers)}); the levels were "
                                      f"probably misread: check the images", container, fitted, sigma, ident, samples, (),
                               before, after, status)
    if outliers:
        notes.append(f"residuals beyond {OUTLIER_SIGMAS:g} sigma, check these readings: {', '.join(outliers)}")
    if held:
        notes.append(f"not identifiable from these images, held at the entry: {', '.join(held)}")
    weak = [p for p in free if not ident[p]]
    if weak:
        notes.append(f"weakly determined (near its prior): {', '.join(weak)}")
    return FillCalibration(True, "; ".join(notes), calibrated, fitted, sigma, ident, samples, (), before, after, status)


def _solve(container, dims, closed, samples, free, opt):
    """One weighted least-squares fit of the ``free`` parameters: (values, posterior/prior sigma, status, ok)."""
    import casadi as ca

    x = ca.SX.sym("x", len(free))
    theta = {"bottom": 0.0, "wall": 0.0, "scale": 1.0}
    sym = dict(theta)
    for i, p in enumerate(free):
        sym[p] = theta[p] + x[i] * opt.prior_sigma(p)   # x is each parameter in prior sigmas
    residuals = [(_volume_expr(container.kind, dims, closed, sym, s.level_z) - s.volume) / _volume_sigma(container, dims, closed, s, opt)
                 for s in samples]
    r = ca.vertcat(*residuals, x)
    J = ca.Function("J", [x], [ca.jacobian(r, x)])
    # The container must stay one: a wall and a bottom at least MIN_WALL thick (mm-scaled rows).
    walls = ca.vertcat(sym["scale"] * dims["wall"] + sym["wall"], sym["scale"] * dims["bottom"] + sym["bottom"]) * MM_PER_M
    solver = ca.nlpsol("fill", "ipopt", {"x": x, "f": 0.5 * ca.dot(r, r), "g": walls},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
                        "ipopt.max_iter": 200})
    # Bounded at PRIOR_BOUND sigmas: beyond, the images contradict the entry rather than refine it.
    sol = solver(x0=np.zeros(len(free)), lbx=-PRIOR_BOUND, ubx=PRIOR_BOUND, lbg=MIN_WALL * MM_PER_M, ubg=np.inf)
    stats = solver.stats()
    xs = np.asarray(sol["x"], dtype=np.float64).ravel()
    fitted = dict(theta)
    for i, p in enumerate(free):
        fitted[p] = float(theta[p] + xs[i] * opt.prior_sigma(p))
    Jx = np.asarray(J(xs), dtype=np.float64)
    ratio = np.sqrt(np.clip(np.diag(np.linalg.pinv(Jx.T @ Jx)), 0.0, None))
    g = np.asarray(sol["g"], dtype=np.float64).ravel() / MM_PER_M
    at_minimum = [name for name, v in zip(("wall", "bottom"), g) if v <= MIN_WALL * (1 + 1e-6)]
    return fitted, ratio, str(stats["return_status"]), bool(stats["success"]), at_minimum


def _volume_sigma(container, dims, closed, sample, opt) -> float:
    """Sigma (m^3) of one sample's volume equation: the known volume's and the level's."""
    area = _area(container, dims, closed, sample.level_z)
    return float(np.hypot(opt.volume_sigma * sample.volume, area * opt.level_sigma)) + 1e-12


def _area(container, dims, closed, z) -> float:
    """Cross-section (m^2) of the entry's cavity at axis height z: dV/dz, for the level's sigma."""
    t = {"bottom": 0.0, "wall": 0.0, "scale": 1.0}
    dz = 1e-4
    v1 = float(_volume_expr(container.kind, dims, closed, t, z + dz))
    v0 = float(_volume_expr(container.kind, dims, closed, t, z - dz))
    return max((v1 - v0) / (2 * dz), 0.0)


def _volume_errors(container, dims, closed, theta, samples) -> np.ndarray:
    return np.array([float(_volume_expr(container.kind, dims, closed, theta, s.level_z)) - s.volume for s in samples])


def expected_level(container: Container, volume: float, options: FillCalibrationOptions | None = None) -> tuple[float, float]:
    """Where the entry puts a known volume: ``(height above the inner bottom, sigma)`` (m).

    The sigma propagates the priors of the parameters being fitted and the level's own sigma
    through the upright volume model (``dz = -dV/dtheta / dV/dz``).

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    >>> h, s = expected_level(c, 100e-6)
    >>> round(h * 1e3, 2), round(s * 1e3, 2)
    (28.03, 5.84)
    """
    opt = _check_options(options)
    # More than the outside encloses is a unit mistake or the wrong entry.
    return _expected_level(_check_container(container), _check_volume(container, volume, opt.volume_sigma), opt)


def _expected_level(container: Container, volume: float, opt: FillCalibrationOptions) -> tuple[float, float]:
    """`expected_level` of a checked volume, also for the entries a calibration refits.

    More than the cavity holds is evidence of a too-thick wall: the level sits at the brim. A
    refit entry (scale fitted a little low) may enclose less than a volume checked against the
    original one; it is clamped the same way, not refused mid-calibration.
    """
    dims = _dims_m(container)
    closed = bool(container.spec.get("closed", False))
    v = min(volume, container.capacity())
    h = container.height_for_volume(v)
    z = container.inner_bottom() + h
    area = max(_area(container, dims, closed, z), 1e-12)
    var = opt.level_sigma ** 2
    base = {"bottom": 0.0, "wall": 0.0, "scale": 1.0}
    for p in opt.parameters:
        step = 1e-3 * opt.prior_sigma(p)
        t = dict(base)
        t[p] += step
        dv = (float(_volume_expr(container.kind, dims, closed, t, z)) - v) / step
        var += (dv / area * opt.prior_sigma(p)) ** 2
    return float(h), float(np.sqrt(var))


def level_on_axis(container: Container, height: float, up_in_container) -> float:
    """Where a liquid plane at ``height`` above the inner bottom crosses the axis: z (m), container frame.

    Raises
    ------
    InputError
        ``up_in_container`` more than `FILL_MAX_TILT_RAD` from the axis.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    >>> round(level_on_axis(c, 0.03, [0, 0, 1]), 6)
    0.034
    """
    _check_container(container)
    u = as_direction("up_in_container", up_in_container)
    h = as_scalar("height", height, nonnegative=True)
    # The tilt first: a container on its side or upside down has no brim height to compare with.
    tilt = float(np.arccos(np.clip(u[2], -1.0, 1.0)))
    if tilt > FILL_MAX_TILT_RAD:
        raise InputError(
            f"`up_in_container` is {np.degrees(tilt):.1f} deg from the container's axis: fill calibration needs the "
            f"container upright (within {np.degrees(FILL_MAX_TILT_RAD):.1f} deg)"
        )
    hmax = container.max_height(u)
    if h > hmax + HEIGHT_XTOL_M:
        raise InputError(f"`height` {h * 1e3:.2f} mm is above the brim of {container.name!r} ({hmax * 1e3:.2f} mm for this up)")
    _, offset = container.liquid_plane(h, u)
    return float(offset / u[2])


@dataclass(frozen=True)
class FillImage:
    """One calibration image: the container holding a known volume, and its pose.

    Attributes
    ----------
    name : str
        For messages (the file name).
    image : (H, W, 3) uint8 array
    camera : Camera
    camera_from_container : (4, 4) float64 array
    volume : float
        Known volume (m^3).
    up_in_camera : (3,) float64 array or None
        Default: the container's axis.
    placements : sequence of (Container, camera_from_container)
        Other containers in the image (occluders), if any.
    """

    name: str
    image: np.ndarray
    camera: object
    camera_from_container: np.ndarray
    volume: float
    up_in_camera: np.ndarray | None = None
    placements: tuple = ()


def _check_image(item, where: str) -> None:
    """Raise unless ``item`` is a FillImage `observe` can measure; messages start with ``where``.

    Not in ``FillImage.__post_init__``: `check_volumes` reads only names and volumes, of images
    that may not be loaded yet.
    """
    if not isinstance(item, FillImage):
        raise DTypeError(f"`{where}` must be a FillImage, got {type(item).__name__}")
    try:
        image = as_image("image", item.image)
        camera = item.camera
        as_instance("camera", camera, Camera, "geolevel Camera")
        if image.shape[:2] != (camera.height, camera.width):
            raise ShapeError(f"`image` must be {camera.width}x{camera.height} as its camera, "
                             f"got {image.shape[1]}x{image.shape[0]}")
        as_rigid("camera_from_container", item.camera_from_container)
        as_scalar("volume", item.volume, nonnegative=True)
        if item.up_in_camera is not None:
            as_direction("up_in_camera", item.up_in_camera)
        from ..container import check_placements

        check_placements(item.placements)
    except (ValueError, TypeError) as err:
        raise type(err)(f"`{where}` ({item.name}): {err}") from err


def _check_estimator_options(estimator_options):
    from ..estimate.options import EstimatorOptions

    return as_options("estimator_options", estimator_options, EstimatorOptions)


def observe(container: Container, item: FillImage, options: FillCalibrationOptions | None = None,
            estimator_options=None) -> tuple[FillSample | None, str]:
    """The level one image shows, as a `FillSample`; or ``(None, reason)`` when there is none.

    The level is searched within ``window_sigmas`` of where the entry puts the known volume
    (`expected_level`).

    Examples
    --------
    >>> from geolevel import catalog
    >>> from geolevel.calibrate import images_from_dataset
    >>> from geolevel.dataset import Dataset
    >>> item = images_from_dataset(Dataset("data/calibration/beaker-250ml"), "val", "beaker-250ml")[2]
    >>> sample, why = observe(catalog.load("beaker-250ml"), item)
    >>> round(sample.volume * 1e6), round(sample.level_z * 1e3, 1), why
    (100, 29.6, '')

    Raises
    ------
    InputError
        The container is not upright in the image.
    DTypeError, ShapeError, InputError
        ``item`` is not a FillImage, or a field of it is not what `FillImage` says: an image
        not of its camera's size, a transform that is not rigid, a negative volume...
        (the message names the field).
    """
    _check_container(container)
    _check_image(item, "item")
    opt = _check_options(options)
    _check_volume(container, item.volume, opt.volume_sigma, f"`item` ({item.name}): ")
    sample, why, _ = _observe(container, item, opt, _check_estimator_options(estimator_options))
    return sample, why


def _observe(container: Container, item: FillImage, opt: FillCalibrationOptions, estimator_options):
    """`observe` on checked arguments, and whether a rejection is for a weak line.

    A weak line: the estimator saw no level stand out of its profile (its refusal carries the
    profile's prominence, ``diagnostics["snr"]``), or the level it saw is not sure enough.
    """
    from dataclasses import replace

    from ..estimate.api import estimate_levels
    from ..estimate.result import NO_EDGE

    T = np.asarray(item.camera_from_container, dtype=np.float64)
    placements = [(container, T), *item.placements]
    h0, sigma = _expected_level(container, item.volume, opt)
    window = (max(0.0, h0 - opt.window_sigmas * sigma), h0 + opt.window_sigmas * sigma)
    est_opt = replace(estimator_options, height_range=window)
    est = estimate_levels(item.image, item.camera, placements, item.up_in_camera, est_opt)[0]
    if not est.ok:
        return None, f"no estimate ({est.status}: {est.reason})", est.status == NO_EDGE and "snr" in (est.diagnostics or {})
    if est.confidence < opt.min_confidence:
        return None, f"confidence {est.confidence:.2f} below {opt.min_confidence:.2f}", True
    up_c = T[:3, 2] if item.up_in_camera is None else as_direction("up_in_camera", item.up_in_camera)
    try:
        z = level_on_axis(container, est.height, T[:3, :3].T @ up_c)
    except InputError as err:
        raise InputError(f"{item.name}: {err}") from None
    return FillSample(item.name, item.volume, z), "", False


def check_volumes(container: Container, images, volume_sigma: float) -> None:
    """Refuse known volumes no entry of this outside could hold; accept the rest.

    More than the entry's cavity holds is what a too-thick wall or bottom predicts, and is
    evidence for the fit; more than its outer solid encloses (3 ``volume_sigma`` allowed) no wall
    or bottom can explain: a typo or the wrong container.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> thick = cylinder("b", outer_radius=0.035, height=0.095, wall=0.008, bottom=0.02)
    >>> item = FillImage("a.png", None, None, None, 230e-6)   # more than its 172 mL cavity
    >>> check_volumes(thick, [item], 0.01)                    # accepted: the fit will widen it
    >>> check_volumes(thick, [FillImage("b.png", None, None, None, 400e-6)], 0.01)
    Traceback (most recent call last):
        ...
    geolevel.errors.InputError: b.png: `volume` 400.0 mL is more than the entry 'b' encloses even with no wall (365.6 mL outer volume)
    """
    _check_container(container)
    volume_sigma = as_scalar("volume_sigma", volume_sigma, nonnegative=True)
    for item in _check_sequence("images", images, FillImage):
        _check_volume(container, item.volume, volume_sigma, f"{item.name}: ")


def _check_volume(container: Container, volume, volume_sigma: float, where: str = "") -> float:
    """``volume`` (m^3) if this outside could hold it (`check_volumes`), else an error starting with ``where``."""
    v = as_scalar(f"{where}volume", volume, nonnegative=True)
    if 0.0 < v < MIN_VOLUME_M3:
        raise InputError(f"{where}`volume` {v * ML_PER_M3:.3g} mL is under a microlitre: volumes are m^3 in the library "
                         "and mL in files (`volume_ml`); 0 for an empty container")
    outer = float(container.outer.volume) if hasattr(container.outer, "volume") else container.capacity()
    if v > outer * (1 + 3 * volume_sigma):
        raise InputError(f"{where}`volume` {v * ML_PER_M3:.1f} mL is more than the entry "
                         f"{container.name!r} encloses even with no wall ({outer * ML_PER_M3:.1f} mL outer volume)")
    return v


def calibrate_fill(container: Container, images, options: FillCalibrationOptions | None = None,
                   estimator_options=None) -> FillCalibration:
    """Calibrate an entry from images of the container holding known volumes.

    Measures each image's level with the estimator, fits (`fit_fill`), and measures again with
    the updated entry, ``options.rounds`` times at most. Images without a usable estimate are
    listed in ``rejected`` with their reasons, never dropped silently.

    Parameters
    ----------
    container : Container
        The entry to correct.
    images : sequence of FillImage
    options : FillCalibrationOptions
    estimator_options : EstimatorOptions, optional

    Returns
    -------
    FillCalibration
        ``volume_error_before`` is the entry's error on the first round's levels.

    Raises
    ------
    InputError
        Fewer than two usable images (naming the rejected ones and why), contradicting volumes.
    DTypeError, ShapeError, InputError
        ``images`` not a sequence of FillImage, or a field of one not what `FillImage` says
        (the message names its index and the field).

    Examples
    --------
    >>> from geolevel.calibrate import images_from_dataset
    >>> from geolevel.container import cylinder
    >>> from geolevel.dataset import Dataset
    >>> images = images_from_dataset(Dataset("data/calibration/beaker-250ml"), "val", "beaker-250ml")
    >>> guess = cylinder("beaker-250ml", outer_radius=0.035, height=0.095, wall=0.0028, bottom=0.0045)
    >>> cal = calibrate_fill(guess, sorted(images, key=lambda i: i.volume)[::5])
    >>> cal.ok, cal.identifiable, round(cal.container.spec["bottom"], 1)
    (True, {'bottom': True, 'wall': True, 'scale': False}, 1.7)
    """
    _check_container(container)
    opt = _check_options(options)
    images = _check_sequence("images", images, FillImage)
    if len(images) < 2:
        raise InputError(f"`images` must hold at least 2 images with known volumes, got {len(images)}")
    for k, item in enumerate(images):
        _check_image(item, f"images[{k}]")
    estimator_options = _check_estimator_options(estimator_options)
    check_volumes(container, images, opt.volume_sigma)
    current, first_before, cal, rounds = container, None, None, 0
    for _ in range(opt.rounds):
        samples, rejected, weak = [], [], 0
        for item in images:
            s, why, weak_line = _observe(current, item, opt, estimator_options)
            (samples.append(s) if s is not None else rejected.append((item.name, why)))
            weak += weak_line
        if len(samples) < 2:
            detail = "; ".join(f"{n}: {w}" for n, w in rejected)
            hint = (f". {WEAK_LINE_HINT}" if rejected and 2 * weak >= len(rejected) else "")
            raise InputError(f"`images`: only {len(samples)} of {len(images)} images give a level ({detail}){hint}")
        new = fit_fill(container, samples, opt)
        rounds += 1
        if first_before is None:
            first_before = new.volume_error_before
        moved = cal is None or max(abs(new.parameters[p] - cal.parameters[p]) * (1 if p == "scale" else MM_PER_M)
                                    for p in opt.parameters) > 0.01
        cal = FillCalibration(new.ok, new.reason, new.container, new.parameters, new.sigma, new.identifiable,
                              new.samples, tuple(rejected), first_before, new.volume_error_after, new.solver_status, rounds)
        if not new.ok or not moved:
            break
        current = new.container
    return cal
