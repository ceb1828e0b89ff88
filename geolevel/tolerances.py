"""Named numerical tolerances, each with the reason for its value. Nothing else hard-codes one."""

from __future__ import annotations

#: Max deviation of R^T R from I (and of det R from 1) for a pose to count as rigid: poses read
#: from JSON with 9 printed digits are orthonormal to ~1e-8; 1e-6 accepts them and rejects scale.
RIGID_ATOL = 1e-6

#: Relative precision of exact volume integrals of parametric cavities (adaptive Gauss-Kronrod
#: on an analytic integrand between its breakpoints reaches ~1e-12; ask for 1e-11).
VOLUME_RTOL = 1e-11

#: Absolute floor of those integrals, as a fraction of the solid's volume: a sliver thinner than
#: the float resolution of the plane's offset (~1e-19 m) has no 1e-11 relative precision to reach.
VOLUME_ATOL_FRACTION = 1e-17

#: Smallest volume (m^3) taken as meant: 1 uL, below a 1536-well plate's 5-10 uL wells. A new
#: entry holding less, or a known volume under it, is a unit mistake (m for mm, m^3 for mL).
MIN_VOLUME_M3 = 1e-9

#: Largest pixel coordinate (in magnitude) handed to OpenCV's drawing functions as it is: they
#: hold points in fixed point with 16 fractional bits in int32, so 2^15 px is their range. Farther
#: polygons are clipped first (`geolevel.projection.clip_polygon`); nearer ones are drawn
#: unclipped, raster for raster as before (a clipped edge rasterises about a pixel apart).
RASTER_MAX_PX = float(2 ** 15)

#: Height (m) to which the volume->height inverse is solved: 1e-9 m = 1 nm, far below any
#: camera's resolution, cheap for Brent's method.
HEIGHT_XTOL_M = 1e-9

#: Smallest horizontal component of "up" in the container frame below which the liquid plane is
#: treated as perpendicular to the axis (closed-form upright branch): sin(1e-12 rad).
UPRIGHT_EPS = 1e-12

#: Vector norms below this are treated as zero when normalising directions (m or unitless).
NORM_EPS = 1e-12

#: Ray parameter (m) below which a hit is at the ray origin and ignored (self-intersection guard
#: for rays starting on a surface, e.g. refracted rays).
RAY_T_MIN_M = 1e-9

#: Distance (m) under which two section-segment endpoints of a mesh are the same point when
#: chaining a plane section into polylines: meshes in mm carry ~1e-9 m of float noise.
MESH_WELD_M = 1e-7

#: A point whose depth is below this (m) is on or behind the camera plane and cannot be projected.
MIN_DEPTH_M = 1e-6

#: Max iterations and tolerance (px) of the iterative undistortion of pixel coordinates.
UNDISTORT_ITERS = 50
UNDISTORT_TOL_PX = 1e-10

#: depth_scale values at or below this are read as metres per unit, above as mm per unit:
#: a 16-bit depth PNG at <= 0.01 mm per unit would cap at 655 mm, implausible for any sensor.
DEPTH_SCALE_M_MAX = 0.01

#: Largest angle between up and a container's axis for fill calibration's upright volume model:
#: a cylinder's volume below a plane through a given axis point does not depend on the tilt
#: (until the plane meets the bottom); a 10-degree frustum's changes by < 0.1 % at 2 degrees.
FILL_MAX_TILT_RAD = 0.035

#: Largest disagreement of a stored table with the geometry, as a fraction of the brimful volume:
#: tables are written to 1e-6 mm and 1e-6 mL (~1e-8 of a 10 mL tube), while a dimension edited
#: by 0.01 mm moves the volumes of any catalog container by more than 1e-5 of its capacity.
VOLUME_TABLE_RTOL = 1e-6

#: Flat-face tolerance, as a fraction of the voxel pitch: faces of the top (or bottom) plane of a
#: mesh read from float32 STL in mm scatter by ~1e-8 m; 1e-3 of a 1 mm voxel accepts them.
FLAT_TOL_FRACTION = 1e-3

#: A face is horizontal when its unit normal's z is beyond this (cos 2.6 degrees).
HORIZONTAL_NZ = 0.999

#: Two board images are the same view when every corner they share lies within this (px) of
#: each other: a camera and board that did not move (corner noise is ~0.1 px); such a copy adds
#: no constraint to a calibration but is counted as one, and OpenCV's std shrinks as if it did.
SAME_VIEW_PX = 1.0
