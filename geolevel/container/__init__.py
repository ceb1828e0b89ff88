"""Container geometry: outer solid, inner cavity, liquid volumes, contact curves, ray hits.

Submodules imported on demand: `geolevel.container.cad` (containers from CAD meshes) and
`geolevel.container.preview` (a side-profile image with fill marks).

Examples
--------
>>> from geolevel.container import cylinder
>>> tube = cylinder("tube", outer_radius=0.015, height=0.115, wall=0.001, bottom=0.015)
>>> round(tube.capacity() * 1e6, 2)
61.58
"""

from .meshes import BOTTOM, SIDE, TOP
from .model import UPRIGHT, ContactCurve, Container, check_placements
from .solids import BoxSolid, FrustumSolid, MeshSolid, RayHits, Section
from .spec import box, check_volume_table, cylinder, from_mesh, from_spec, frustum, height_volume_table, to_spec, volume_table_entry

__all__ = [
    "BOTTOM", "SIDE", "TOP", "UPRIGHT", "BoxSolid", "ContactCurve", "Container", "FrustumSolid",
    "MeshSolid", "RayHits", "Section", "box", "check_placements", "check_volume_table", "cylinder", "from_mesh", "from_spec", "frustum",
    "height_volume_table", "to_spec", "volume_table_entry",
]
