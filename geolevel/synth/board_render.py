"""Images of a ChArUco board (and optionally one ArUco marker) lying on a table, with ground truth.

Two generators share the same layout and camera sampling:

- `warp_views`: fast, exact-geometry images for unit tests. Each flat texture is mapped into
  a pinhole canvas by its homography (3x3 supersampled, box-filtered), then through the
  camera's distortion exactly as `geolevel.synth.render` distorts renders.
- `render_board_views`: physically based Mitsuba renders (extra ``render``): the board is a
  diffuse textured rectangle on a table under an area light; exposure, sRGB, distortion and
  sensor noise are applied by `geolevel.synth.render.postprocess`.

The world frame has +z up and the table top at z = 0 (as in `geolevel.synth.scene`). The board
lies face up with its squares' centre at the world origin and its top surface at
``BoardViewOptions.thickness``: board x = world x, board y = world -y, board z = world -z. A
marker (frame of `geolevel.markers.pose`) lies face up beside it: marker x, y, z = world x, y, z.

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.markers import BoardSpec, detect_board
>>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
>>> camera = Camera.from_intrinsics(300, 300, 159.5, 119.5, 320, 240)
>>> layout = board_layout(spec)
>>> camera_from_world = sample_cameras(layout, camera, 2, rng=0)
>>> images = warp_views(layout, camera, camera_from_world, rng=0)
>>> images[0].shape, detect_board(images[0], spec).n_corners
((240, 320, 3), 12)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..errors import DTypeError, InputError
from ..markers.board import BoardSpec, board_image
from ..markers.pose import marker_corners_in_marker, marker_image
from ..pose.plane import Plane
from ..transforms import as_rigid, invert, look_at, rotation_about
from ..validate import as_int, as_options, as_scalar

#: Reflectance of the printed black and of the paper (matte laser print on white paper).
INK_REFLECTANCE, PAPER_REFLECTANCE = 0.04, 0.85
#: Supersampling per axis of `warp_views` (3x3 box-filtered samples per pixel).
WARP_SUPERSAMPLE = 3


@dataclass(frozen=True)
class PlanarTexture:
    """A flat printed texture and where it sits on its object.

    Attributes
    ----------
    image : (H, W) float32 array
        Reflectance in [0, 1].
    pixel_size : float
        Side of one texture pixel (m).
    object_from_texture : (4, 4) float64 array
        The texture frame (origin at the image's top-left corner, x along columns, y along rows,
        z into the print) in the object's frame (board or marker).
    """

    image: np.ndarray
    pixel_size: float
    object_from_texture: np.ndarray


def _reflectance(img_u8: np.ndarray) -> np.ndarray:
    return (INK_REFLECTANCE + (PAPER_REFLECTANCE - INK_REFLECTANCE) * (img_u8.astype(np.float32) / 255.0)).astype(np.float32)


def board_texture(spec: BoardSpec, square_px: int = 48, margin: float = 0.01) -> PlanarTexture:
    """The board's print as a texture in the board frame, ``square_px`` pixels per square.

    Examples
    --------
    >>> t = board_texture(BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50"), square_px=20, margin=0.01)
    >>> t.image.shape, t.pixel_size, t.object_from_texture[:2, 3].tolist()
    ((90, 110), 0.002, [-0.01, -0.01])
    """
    img = board_image(spec, square_px=square_px, margin=margin)
    px = spec.square_length / square_px
    margin_px = (img.shape[1] - spec.squares_x * square_px) // 2
    T = np.eye(4)
    T[:2, 3] = -margin_px * px
    return PlanarTexture(_reflectance(img), px, T)


def marker_texture(marker_id: int, marker_length: float, dictionary: str, side_px: int = 96) -> PlanarTexture:
    """One marker's print (with a white margin of 1/4 of its side) as a texture in the marker frame.

    Examples
    --------
    >>> t = marker_texture(3, 0.04, "DICT_4X4_50", side_px=40)
    >>> t.image.shape, np.round(t.object_from_texture[:3, 3], 4).tolist()
    ((60, 60), [-0.03, 0.03, 0.0])
    """
    L = as_scalar("marker_length", marker_length, positive=True)
    side_px = as_int("side_px", side_px, minimum=8)
    margin_px = side_px // 4
    img = marker_image(marker_id, dictionary, side_px=side_px, margin_px=margin_px)
    px = L / side_px
    T = np.diag([1.0, -1.0, -1.0, 1.0])  # texture x, y, z = marker x, -y, -z
    T[:3, 3] = [-(L / 2 + margin_px * px), L / 2 + margin_px * px, 0.0]
    return PlanarTexture(_reflectance(img), px, T)


@dataclass(frozen=True)
class BoardViewOptions:
    """The layout on the table and how cameras are drawn around it.

    Attributes
    ----------
    thickness : float
        Board thickness (m): its top surface is this far above the table (default 2 mm).
    square_px : int
        Texture pixels per board square (default 48).
    marker_id : int or None
        Also lay one ArUco marker of the board's dictionary beside the board (default None).
    marker_length : float
        Its side (m) (default 40 mm).
    marker_gap : float
        Gap (m) between the board's right edge and the marker's white margin (default 10 mm).
    elevation_deg : (float, float)
        Camera elevation above the table, degrees (default 40 to 70: oblique views fix the
        focal length).
    fill : (float, float)
        Radius of the layout over half the image's shorter side (default 0.85 to 1.15).
    roll_deg : float
        Camera roll about its axis, uniform in +-roll_deg (default 180). A camera that always
        looks down with little roll tilts the board about one image axis only, which leaves the
        principal point and focal length ill-determined (1-5 % off where full roll gives 0.3 %).
    jitter : float
        The camera aims this share of the layout's radius off its centre, at most (default 0.3).
    margin_px : float
        Every board corner (and marker corner) at least this far inside the image (default 16).
    """

    thickness: float = 0.002
    square_px: int = 48
    marker_id: int | None = None
    marker_length: float = 0.04
    marker_gap: float = 0.01
    elevation_deg: tuple[float, float] = (40.0, 70.0)
    fill: tuple[float, float] = (0.85, 1.15)
    roll_deg: float = 180.0
    jitter: float = 0.3
    margin_px: float = 16.0

    def __post_init__(self):
        as_scalar("thickness", self.thickness, nonnegative=True)
        as_int("square_px", self.square_px, minimum=4)
        if self.marker_id is not None:
            as_int("marker_id", self.marker_id, minimum=0)
        as_scalar("marker_length", self.marker_length, positive=True)
        lo, hi = (as_scalar("elevation_deg", v) for v in self.elevation_deg)
        if not 0 < lo <= hi < 89:
            raise InputError(f"`elevation_deg` must be (low, high) with 0 < low <= high < 89, got {self.elevation_deg}")
        lo, hi = (as_scalar("fill", v, positive=True) for v in self.fill)
        if not lo <= hi:
            raise InputError(f"`fill` must be (low, high) with low <= high, got {self.fill}")


@dataclass(frozen=True, eq=False)
class BoardLayout:
    """A board (and maybe a marker) on the table: poses in the world and their textures.

    Attributes
    ----------
    spec : BoardSpec
    world_from_board : (4, 4) float64 array
    world_from_marker : (4, 4) float64 array or None
    textures : tuple of (world_from_object, PlanarTexture)
    points_in_world : (N, 3) float64 array
        Points that every view keeps in the image: the board's square corners and inner
        corners, and the marker's corners.
    options : BoardViewOptions
    """

    spec: BoardSpec
    world_from_board: np.ndarray
    world_from_marker: np.ndarray | None
    textures: tuple
    points_in_world: np.ndarray
    options: BoardViewOptions


def board_layout(spec: BoardSpec, options: BoardViewOptions | None = None) -> BoardLayout:
    """The board face up on the table, centred at the world origin, and the optional marker.

    Examples
    --------
    >>> lay = board_layout(BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50"), BoardViewOptions(marker_id=20))
    >>> lay.world_from_board[:3, 3].tolist(), np.round(lay.world_from_marker[:3, 3], 4).tolist()
    ([-0.1, 0.08, 0.002], [0.14, 0.0, 0.0005])
    """
    if not isinstance(spec, BoardSpec):
        raise DTypeError(f"`spec` must be a BoardSpec, got {type(spec).__name__}")
    opt = as_options("options", options, BoardViewOptions)
    w, h = spec.size
    world_from_board = np.diag([1.0, -1.0, -1.0, 1.0])
    world_from_board[:3, 3] = [-w / 2, h / 2, opt.thickness]
    board_tex = board_texture(spec, opt.square_px)
    outline = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]], float)
    pts = np.concatenate([outline, spec.corners_in_board]) @ world_from_board[:3, :3].T + world_from_board[:3, 3]
    textures = [(world_from_board, board_tex)]
    world_from_marker = None
    if opt.marker_id is not None:
        if opt.marker_id < spec.n_markers:
            raise InputError(f"`marker_id` {opt.marker_id} is on the board (ids 0-{spec.n_markers - 1}): pick another")
        mtex = marker_texture(opt.marker_id, opt.marker_length, spec.dictionary)
        L = opt.marker_length
        world_from_marker = np.eye(4)
        # Paper marker: 0.5 mm above the table so that it does not z-fight with it.
        world_from_marker[:3, 3] = [w / 2 + opt.marker_gap + 0.75 * L, 0.0, 5e-4]
        textures.append((world_from_marker, mtex))
        corners = marker_corners_in_marker(L) @ world_from_marker[:3, :3].T + world_from_marker[:3, 3]
        pts = np.concatenate([pts, corners])
    return BoardLayout(spec, world_from_board, world_from_marker, tuple(textures), pts, opt)


def sample_cameras(layout: BoardLayout, camera: Camera, n_views: int, rng=None, *, max_tries: int = 500) -> np.ndarray:
    """``(n_views, 4, 4)`` camera_from_world poses that keep the layout's points in the image.

    Raises
    ------
    InputError
        If no pose in ``max_tries`` draws keeps every point inside (a field of view too narrow
        for the ``fill`` asked, or too much distortion).

    Examples
    --------
    >>> from geolevel.markers import BoardSpec
    >>> cam = Camera.from_intrinsics(300, 300, 159.5, 119.5, 320, 240)
    >>> sample_cameras(board_layout(BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")), cam, 3, rng=1).shape
    (3, 4, 4)
    """
    if not isinstance(camera, Camera):
        raise DTypeError(f"`camera` must be a Camera, got {type(camera).__name__}")
    n_views = as_int("n_views", n_views, minimum=0)
    gen = np.random.default_rng(rng)
    opt = layout.options
    P = layout.points_in_world
    lo, hi = P.min(axis=0), P.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(P - centre, axis=1).max())
    f = float(np.sqrt(camera.K[0, 0] * camera.K[1, 1]))
    out = []
    for _ in range(n_views):
        for _ in range(max_tries):
            az = gen.uniform(0, 2 * np.pi)
            el = np.radians(gen.uniform(*opt.elevation_deg))
            fill = gen.uniform(*opt.fill)
            target = centre + np.append(gen.uniform(-1, 1, 2) * opt.jitter * radius, 0.0)
            dist = radius * f / (fill * min(camera.width, camera.height) / 2)
            eye = target + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
            world_from_camera = look_at(eye, target)
            world_from_camera[:3, :3] = world_from_camera[:3, :3] @ rotation_about([0, 0, 1], np.radians(gen.uniform(-1, 1) * opt.roll_deg))
            camera_from_world = invert(world_from_camera)
            xy = camera.project(P @ camera_from_world[:3, :3].T + camera_from_world[:3, 3])
            if np.all(camera.in_image(xy, margin=opt.margin_px)):
                out.append(camera_from_world)
                break
        else:
            raise InputError(f"no camera pose in {max_tries} draws keeps the layout {opt.margin_px} px inside the image: "
                             "lower `fill` or the camera's distortion")
    return np.array(out).reshape(-1, 4, 4)


def _homography(K, camera_from_texture, pixel_size):
    """Texture pixel (col, row) centres -> pinhole pixels."""
    A = np.array([[pixel_size, 0, 0.5 * pixel_size], [0, pixel_size, 0.5 * pixel_size], [0, 0, 1.0]])
    Rt = camera_from_texture[:3, [0, 1, 3]]
    return K @ Rt @ A


def warp_views(layout: BoardLayout, camera: Camera, camera_from_world, *, blur_sigma: float = 0.0, noise_sigma: float = 1.0,
               background: float = 0.35, rng=None) -> list:
    """Fast synthetic views of a layout: exact projective geometry, the camera's distortion, noise.

    Parameters
    ----------
    layout : BoardLayout
    camera : Camera
        Intrinsics and distortion of the images.
    camera_from_world : (N, 4, 4) array
        One pose per view, all textures in front of the camera.
    blur_sigma : float
        Gaussian blur (px) applied after distortion (default 0), to simulate defocus.
    noise_sigma : float
        Gaussian sensor noise (8-bit DN) (default 1).
    background : float
        Reflectance of the table (default 0.35).
    rng : numpy Generator, int or None
        The noise's generator.

    Returns
    -------
    list of (H, W, 3) uint8 arrays
        Gray sRGB images as RGB, exposed as the renderer exposes (`geolevel.synth.render`).

    Examples
    --------
    >>> from geolevel.markers import BoardSpec
    >>> cam = Camera.from_intrinsics(300, 300, 159.5, 119.5, 320, 240, dist=[-0.1, 0, 0, 0, 0])
    >>> lay = board_layout(BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50"))
    >>> len(warp_views(lay, cam, sample_cameras(lay, cam, 2, rng=0), rng=0))
    2
    """
    import cv2

    from .render import _canvas, _tonemap

    Ts = np.asarray(camera_from_world, dtype=np.float64).reshape(-1, 4, 4)
    blur_sigma = as_scalar("blur_sigma", blur_sigma, nonnegative=True)
    noise_sigma = as_scalar("noise_sigma", noise_sigma, nonnegative=True)
    gen = np.random.default_rng(rng)
    Kc, wc, hc, maps = _canvas(camera)
    s = WARP_SUPERSAMPLE
    S = np.array([[s, 0, (s - 1) / 2], [0, s, (s - 1) / 2], [0, 0, 1.0]])
    images = []
    for i, T in enumerate(Ts):
        T = as_rigid(f"camera_from_world[{i}]", T)
        canvas = np.full((hc * s, wc * s), background, np.float32)
        for world_from_object, tex in layout.textures:
            H = S @ _homography(Kc, T @ world_from_object @ tex.object_from_texture, tex.pixel_size)
            flags = {"flags": cv2.INTER_LINEAR, "borderMode": cv2.BORDER_CONSTANT, "borderValue": 0.0}
            # Premultiplied by the warped coverage, so the print's edges blend with what is under them.
            warped = cv2.warpPerspective(tex.image, H, (wc * s, hc * s), **flags)
            cover = cv2.warpPerspective(np.ones(tex.image.shape, np.float32), H, (wc * s, hc * s), **flags)
            canvas = warped + (1.0 - cover) * canvas
        img = cv2.resize(canvas, (wc, hc), interpolation=cv2.INTER_AREA)
        if maps is not None:
            img = cv2.remap(img, maps[0], maps[1], interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
        dn = _tonemap(np.repeat(img[..., None], 3, axis=2))[..., 0] * 255.0 + gen.normal(size=img.shape) * noise_sigma
        images.append(np.repeat(np.clip(np.round(dn), 0, 255).astype(np.uint8)[..., None], 3, axis=2))
    return images


@dataclass(frozen=True)
class BoardRenderOptions:
    """How `render_board_views` renders.

    Attributes
    ----------
    spp : int
        Samples per pixel (default 16: corners are found to ~0.05 px at 640x480).
    max_depth : int
        Path length (default 3: diffuse surfaces only).
    lighting : str
        A lighting of `geolevel.synth.textures.lighting` with an area light (default ``"lab"``).
    table : str
        A table texture of `geolevel.synth.textures.table` (default ``"wood"``).
    noise_sigma : (float, float)
        Sensor noise (DN) drawn per view in this range (default 0.5 to 2.0).
    """

    spp: int = 16
    max_depth: int = 3
    lighting: str = "lab"
    table: str = "wood"
    noise_sigma: tuple[float, float] = (0.5, 2.0)

    def __post_init__(self):
        as_int("spp", self.spp, minimum=1)
        as_int("max_depth", self.max_depth, minimum=2)


@dataclass(frozen=True, eq=False)
class BoardViews:
    """Rendered views and their ground truth.

    Attributes
    ----------
    images : tuple of (H, W, 3) uint8 arrays
    camera_gt : Camera
        The camera that made them.
    camera_from_world_gt : (N, 4, 4) float64 array
    camera_from_board_gt : (N, 4, 4) float64 array
    camera_from_marker_gt : (N, 4, 4) float64 array or None
    layout : BoardLayout
    """

    images: tuple
    camera_gt: Camera
    camera_from_world_gt: np.ndarray
    camera_from_board_gt: np.ndarray
    camera_from_marker_gt: np.ndarray | None
    layout: BoardLayout

    def board_plane_gt(self, view: int) -> Plane:
        """The board's top surface in view ``view``'s camera frame (normal up)."""
        T = self.camera_from_board_gt[view]
        n = -T[:3, 2]
        return Plane(n, -float(n @ T[:3, 3]))

    def table_plane_gt(self, view: int) -> Plane:
        """The table (world z = 0) in view ``view``'s camera frame."""
        return Plane.from_camera_from_world(self.camera_from_world_gt[view])


def _rect_to_world(world_from_texture, tex: PlanarTexture):
    """A Mitsuba rectangle's to_world (from [-1, 1]^2, uv = texture columns/rows) in metres."""
    h, w = tex.image.shape
    half_w, half_h = w * tex.pixel_size / 2, h * tex.pixel_size / 2
    M = world_from_texture.copy()
    M[:3, 3] = world_from_texture[:3, :3] @ [half_w, half_h, 0.0] + world_from_texture[:3, 3]
    return M @ np.diag([half_w, half_h, 1.0, 1.0])


def render_board_views(layout: BoardLayout, camera: Camera, n_views: int, rng=None,
                       options: BoardRenderOptions | None = None) -> BoardViews:
    """Render ``n_views`` views of a board layout on a table with Mitsuba (extra ``render``).

    Camera poses come from `sample_cameras`; each view gets its own noise level and light seed
    from ``rng``. The camera needs square pixels (fx == fy) and no skew.

    Returns
    -------
    BoardViews
        The images and the ground-truth camera and poses.

    Examples
    --------
    >>> from geolevel.markers import BoardSpec
    >>> cam = Camera.from_intrinsics(120, 120, 79.5, 59.5, 160, 120)
    >>> views = render_board_views(board_layout(BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")), cam, 1, rng=0,
    ...                            options=BoardRenderOptions(spp=2))
    >>> views.images[0].shape, views.camera_from_board_gt.shape
    ((120, 160, 3), (1, 4, 4))
    """
    from ..errors import require

    require("mitsuba", "render")
    from .mitsuba_scene import SCENE_UNITS_PER_M, init_mitsuba, scene_dict
    from .render import _canvas, postprocess
    from .scene import SceneSpec

    opt = as_options("options", options, BoardRenderOptions)
    gen = np.random.default_rng(rng)
    camera_from_world = sample_cameras(layout, camera, n_views, gen)
    mi = init_mitsuba()
    Kc, wc, hc, maps = _canvas(camera)
    scale = np.diag([SCENE_UNITS_PER_M] * 3 + [1.0])
    images = []
    for T in camera_from_world:
        seed = int(gen.integers(0, 2**31 - 1))
        world_from_camera = invert(T)
        elevation = float(np.degrees(np.arcsin(np.clip(-world_from_camera[2, 2], -1, 1))))
        spec = SceneSpec(camera=camera, camera_from_world=T, instances=(), clutter=(), lighting=opt.lighting, table=opt.table,
                         background="none", seed=seed, noise_sigma=float(gen.uniform(*opt.noise_sigma)), elevation_deg=elevation,
                         light_params={"azimuth": float(gen.uniform(0, 2 * np.pi)), "strength": 1.0, "hue": [1.0, 1.0, 1.0],
                                       "seed": seed})
        d = scene_dict(spec, width=wc, height=hc, K=Kc, spp=opt.spp, max_depth=opt.max_depth)
        for k, (world_from_object, tex) in enumerate(layout.textures):
            rgb = np.repeat(tex.image[..., None], 3, axis=2)
            M = scale @ _rect_to_world(world_from_object @ tex.object_from_texture, tex)
            d[f"print_{k}"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(M.tolist()),
                               "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {
                                   "type": "bitmap", "bitmap": mi.Bitmap(rgb), "filter_type": "bilinear", "wrap_mode": "clamp"}}}}
        linear = np.asarray(mi.render(mi.load_dict(d), spp=opt.spp, seed=seed), dtype=np.float32)[..., :3]
        images.append(postprocess(linear, spec, maps))
    board = camera_from_world @ layout.world_from_board
    marker = None if layout.world_from_marker is None else camera_from_world @ layout.world_from_marker
    return BoardViews(tuple(images), camera, camera_from_world, board, marker, layout)
