"""The container catalog: one JSON entry (mm) per container, bundled and per user.

Names resolve user-first: the user's catalog folder (``$GEOLEVEL_CATALOG``, else
``~/.config/geolevel/calib``) shadows the bundled one (``calib/`` of the source tree, or
``<prefix>/share/geolevel/calib`` when installed). A file ``NAME.json`` holds one entry whose
``name`` is ``NAME``, in the ``containers.json`` form of `geolevel.container.spec`, plus
``source`` (where the dimensions come from) and ``description``.

Examples
--------
>>> flask = load("t75-flask")
>>> flask.kind, flask.material
('box', 'polystyrene')
>>> "beaker-250ml" in names()
True
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from .container import Container, from_spec
from .errors import CatalogError
from .jsonfile import read_json


@dataclass(frozen=True)
class CatalogEntry:
    """One catalog file: its name, path, where it lives (``"user"`` or ``"bundled"``), its entry."""

    name: str
    path: Path
    origin: str
    spec: dict

    def container(self) -> Container:
        """The container this entry describes."""
        return from_spec(self.spec, base_dir=self.path.parent, source=str(self.path))


def bundled_dir() -> Path:
    """Folder of the bundled catalog (source tree first, then the installed copy)."""
    here = Path(__file__).resolve().parent.parent / "calib"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "geolevel" / "calib"


def user_dir() -> Path:
    """Folder of the user's catalog: ``$GEOLEVEL_CATALOG`` or ``~/.config/geolevel/calib``."""
    env = os.environ.get("GEOLEVEL_CATALOG")
    if env:
        if Path(env).exists() and not Path(env).is_dir():
            raise CatalogError(f"$GEOLEVEL_CATALOG is {env}, a file: it must name the folder of the user's catalog")
        return Path(env)
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(base) / "geolevel" / "calib"


def read_entry(path, origin: str = "file") -> CatalogEntry:
    """Read and check one catalog file.

    Raises
    ------
    MissingFileError, CatalogError
        The file is missing, not JSON, not an object, or its ``name`` differs from its file name.
    """
    path = Path(path)
    spec = read_json(path, what="catalog file", error=CatalogError)
    if not isinstance(spec, dict):
        raise CatalogError(f"{path}: a catalog entry must be a JSON object")
    if spec.get("name") != path.stem:
        raise CatalogError(f"{path}: `name` must equal the file name {path.stem!r}, got {spec.get('name')!r}")
    return CatalogEntry(path.stem, path, origin, spec)


def entries() -> list[CatalogEntry]:
    """All entries, user entries shadowing bundled ones of the same name, sorted by name."""
    found: dict[str, CatalogEntry] = {}
    for origin, folder in (("bundled", bundled_dir()), ("user", user_dir())):
        if folder.is_dir():
            for path in sorted(folder.glob("*.json")):
                found[path.stem] = read_entry(path, origin)
    return [found[k] for k in sorted(found)]


def names() -> list[str]:
    """Names of all catalog entries."""
    return [e.name for e in entries()]


def find(name: str) -> CatalogEntry:
    """The entry called ``name`` (user first).

    Examples
    --------
    >>> find("no-such-container")
    Traceback (most recent call last):
    ...
    geolevel.errors.CatalogError: no container 'no-such-container' in the catalog; known: beaker-250ml, beaker-600ml, ...
    """
    if not isinstance(name, str) or any(ch in name for ch in ("/", "\\")) or name.startswith("."):
        raise CatalogError(f"no container {name!r} in the catalog: a name has no path in it; give an entry file as PATH.json")
    for origin, folder in (("user", user_dir()), ("bundled", bundled_dir())):
        path = folder / f"{name}.json"
        if path.is_file():
            return read_entry(path, origin)
    known = names()
    shown = ", ".join(known[:2]) + (", ..." if len(known) > 2 else "")
    raise CatalogError(f"no container {name!r} in the catalog; known: {shown}")


def load(name_or_path) -> Container:
    """A container by catalog name, or from a JSON entry file when given a path.

    Examples
    --------
    >>> round(load("falcon-50ml-tube").capacity() * 1e6, 1)
    61.5
    """
    p = Path(str(name_or_path))
    if p.suffix == ".json":
        return from_spec(read_json(p, what="container file", error=CatalogError), base_dir=p.parent, source=str(p))
    return find(str(name_or_path)).container()


def bundled_path(name: str) -> Path | None:
    """The bundled entry file called ``name``, or None: a user entry of that name shadows it.

    Examples
    --------
    >>> bundled_path("beaker-250ml").name, bundled_path("my-own-jar")
    ('beaker-250ml.json', None)
    """
    path = bundled_dir() / f"{name}.json"
    return path if path.is_file() else None


#: Longest entry name: its files are ``<name>.json`` and ``<name>.outer.ply``, within the 255 bytes of a file name.
MAX_NAME_LENGTH = 200


def check_entry_name(name: str) -> str:
    """``name`` if it can name an entry's files in a catalog folder, else a `CatalogError`.

    The name becomes the file's: a path in it would write outside the folder.

    Examples
    --------
    >>> check_entry_name("jar-500ml")
    'jar-500ml'
    >>> check_entry_name("jar.json")
    Traceback (most recent call last):
    ...
    geolevel.errors.CatalogError: `name` 'jar.json' must be the entry's name without '.json' (its file is <name>.json)
    """
    if not isinstance(name, str) or not name.strip():
        raise CatalogError(f"`name` must be a non-empty string, got {name!r}")
    if any(ch in name for ch in ("/", "\\", "\0")) or name.startswith(".") or Path(name).is_absolute():
        raise CatalogError(f"`name` {name!r} must be a plain file name (no path separators, not starting with '.') "
                           "to be saved in a catalog folder")
    if name.lower().endswith(".json"):
        raise CatalogError(f"`name` {name!r} must be the entry's name without '.json' (its file is <name>.json)")
    if len(name.encode()) > MAX_NAME_LENGTH:
        raise CatalogError(f"`name` must be at most {MAX_NAME_LENGTH} bytes (it names files), got {len(name.encode())}")
    return name


def save(container_spec: dict, folder=None, *, overwrite: bool = True) -> Path:
    """Write an entry as ``<folder>/<name>.json`` (default: the user catalog); returns the path.

    The entry must build (`geolevel.container.from_spec`, with its mesh files, if any, already in
    ``folder``) and, with its ``volume_table``, agree with its geometry.

    Raises
    ------
    CatalogError
        ``overwrite`` is false and the file exists, the name is not a plain file name, or
        ``folder`` is a file.

    Examples
    --------
    >>> import tempfile
    >>> spec = {"name": "jar", "kind": "cylinder", "outer_radius": 40, "height": 80, "wall": 2, "bottom": 3}
    >>> folder = tempfile.mkdtemp()
    >>> save(spec, folder).name
    'jar.json'
    >>> save(spec, folder, overwrite=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.CatalogError: .../jar.json already exists; pass overwrite=True (--force) to replace it
    >>> save({**spec, "name": "../jar"}, folder)
    Traceback (most recent call last):
    ...
    geolevel.errors.CatalogError: `name` '../jar' must be a plain file name (no path separators, not starting with '.') to be saved in a catalog folder
    """
    folder = Path(folder) if folder is not None else user_dir()
    if folder.exists() and not folder.is_dir():
        raise CatalogError(f"{folder} is a file: give the catalog folder to write the entry in")
    from_spec(container_spec, base_dir=folder)  # refuse to write an entry that does not build
    name = check_entry_name(container_spec["name"])
    path = folder / f"{name}.json"
    if path.exists() and not overwrite:
        raise CatalogError(f"{path} already exists; pass overwrite=True (--force) to replace it")
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(container_spec, indent=2) + "\n")
    return path
