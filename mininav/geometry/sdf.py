"""Gazebo SDF worlds as obstacle sets: the static models' collision geometry, in the plane.

:func:`read_sdf_world` reads a ``.world`` / ``.sdf`` file (SDF 1.4 to 1.11) and returns what a
ground robot must avoid, seen from above:

* ``<cylinder>`` (upright), ``<sphere>`` and ``<capsule>`` (upright) give exact circles
  (:class:`~mininav.Circles`: their distance is the exact distance to the solid's footprint);
* ``<box>`` gives its rotated rectangle, or, tilted, the exact shadow of its eight corners
  (:class:`~mininav.Polygons`); ``<polyline>`` gives its polygon;
* a ``<plane>`` lying flat (a ground plane) is not an obstacle;
* kinds that mix give their union (``circles | polygons``).

The model, nested model, link and collision ``<pose>`` are composed in 3-D (roll, pitch and yaw,
in radians or ``degrees="true"``, or a quaternion ``rotation_format="quat_xyzw"``), each relative
to its parent (``relative_to`` / ``frame`` may be empty, the parent, or ``"world"``).  Only static
models count (``<static>true</static>``, or inside a static model); their height is ignored (a
shape above the robot still counts: conservative).  ``<include>`` is resolved as Gazebo resolves it
(``model://NAME`` in the world's folder, its ``models/``, ``model_path=`` and the
``GAZEBO_MODEL_PATH``, ``SDF_PATH`` and ``GZ_SIM_RESOURCE_PATH`` folders), with its ``<pose>``,
``<name>`` and ``<static>`` overriding the model's.  A Gazebo ``<state>`` snapshot is not read
(it repeats the static models' poses).

The XML is parsed with ``defusedxml`` (the ``maps`` extra): a file that declares entities (the
"billion laughs" bomb) or loads external ones is refused.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path as _FsPath
from typing import Any

import numpy as np

from ..errors import ExtraNotInstalledError, InvalidArgumentError, MapFileError, MininavWarning
from .circles import Circles
from .obstacles import Obstacles
from .polygons import Polygons

__all__ = ["read_sdf_world", "SDF_ENV_PATHS"]

#: Environment variables whose folders (``os.pathsep``-separated) ``model://`` URIs are looked up in.
SDF_ENV_PATHS = ("GAZEBO_MODEL_PATH", "SDF_PATH", "GZ_SIM_RESOURCE_PATH", "IGN_GAZEBO_RESOURCE_PATH")
#: Geometry kinds with no planar obstacle of their own: an error, or skipped with ``unsupported="skip"``.
_UNSUPPORTED = ("mesh", "heightmap", "ellipsoid", "image", "cone")
#: How far ``<include>`` may nest.
_MAX_DEPTH = 16
#: |cos| of the tilt below which a cylinder or capsule is not upright.
_UPRIGHT = 1.0 - 1e-9


def _parser():
    try:
        from defusedxml import ElementTree as SafeET
        from defusedxml.common import DefusedXmlException
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ExtraNotInstalledError(
            f"reading SDF worlds needs defusedxml (safe XML parsing): pip install 'mininav[maps]' ({exc})"
        ) from exc
    return SafeET, DefusedXmlException


def _where(elem, src: str) -> str:
    name = elem.get("name")
    return f"<{elem.tag}{'' if name is None else f' name={name!r}'}> in {src}"


def _floats(elem, src: str, count: int | tuple[int, ...]) -> list[float]:
    counts = (count,) if isinstance(count, int) else count
    try:
        vals = [float(v) for v in (elem.text or "").split()]
    except ValueError:
        vals = []
    if len(vals) not in counts or not all(math.isfinite(v) for v in vals):
        raise InvalidArgumentError(
            f"{_where(elem, src)}: expected {' or '.join(map(str, counts))} finite numbers, "
            f"got {(elem.text or '').strip()!r}"
        )
    return vals


def _scalar(parent, tag: str, src: str, positive: bool = True) -> float:
    elem = parent.find(tag)
    if elem is None:
        raise InvalidArgumentError(f"{_where(parent, src)}: has no <{tag}>")
    (v,) = _floats(elem, src, 1)
    if positive and v <= 0:
        raise InvalidArgumentError(f"{_where(elem, src)} must be > 0, got {v:g}")
    return v


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _pose(elem, src: str, parent: np.ndarray, world: np.ndarray) -> np.ndarray:
    """The 4x4 transform of ``elem``'s ``<pose>`` (identity if none), composed with its frame's."""
    pe = elem.find("pose")
    if pe is None:
        return parent
    frame = pe.get("relative_to", pe.get("frame", ""))
    if frame not in ("", "world"):
        raise InvalidArgumentError(
            f"{_where(elem, src)}: <pose> relative to the frame {frame!r} is not supported "
            "(accepted: empty, the parent, or 'world')"
        )
    base = world if frame == "world" else parent
    fmt = pe.get("rotation_format", "euler_rpy")
    T = np.eye(4)
    if fmt == "quat_xyzw":
        x, y, z, qx, qy, qz, qw = _floats(pe, src, 7)
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if n == 0:
            raise InvalidArgumentError(f"{_where(pe, src)}: the quaternion is zero")
        qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
        T[:3, :3] = [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
        ]
    elif fmt == "euler_rpy":
        v = _floats(pe, src, (6, 3))
        x, y, z = v[:3]
        r, p, w = v[3:] if len(v) == 6 else (0.0, 0.0, 0.0)
        if pe.get("degrees", "false").strip().lower() in ("true", "1"):
            r, p, w = math.radians(r), math.radians(p), math.radians(w)
        T[:3, :3] = _rotation(r, p, w)
    else:
        raise InvalidArgumentError(
            f"{_where(pe, src)}: rotation_format={fmt!r} is not supported (accepted: euler_rpy, quat_xyzw)"
        )
    T[:3, 3] = (x, y, z)
    return base @ T


def _truthy(elem) -> bool:
    return elem is not None and (elem.text or "").strip().lower() in ("1", "true")


class _Reader:
    """One read: the shapes found so far, and where ``<include>`` looks."""

    def __init__(self, model_path, unsupported: str) -> None:
        self.circles: list[tuple[float, float, float]] = []
        self.polygons: list[np.ndarray] = []
        self.skipped: list[str] = []
        self.models = 0
        self.unsupported = unsupported
        if model_path is None:
            dirs = []
        elif isinstance(model_path, (str, os.PathLike)):
            dirs = [model_path]
        else:
            dirs = list(model_path)
        for var in SDF_ENV_PATHS:
            dirs += [d for d in os.environ.get(var, "").split(os.pathsep) if d]
        self.model_path = [_FsPath(d) for d in dirs]

    # ------------------------------------------------------------------ files
    def parse(self, file: _FsPath, what: str):
        SafeET, Defused = _parser()
        src = os.fspath(file)
        if not file.is_file():
            raise MapFileError(2, f"{what} not found: {src!r}", src)
        try:
            return SafeET.parse(src).getroot()
        except Defused as exc:
            raise InvalidArgumentError(
                f"{src}: refused to parse: the file declares or loads XML entities ({type(exc).__name__}); "
                "an SDF file needs none"
            ) from None
        except SafeET.ParseError as exc:
            raise InvalidArgumentError(f"{src}: malformed XML: {exc}") from None

    def resolve(self, include, src: str, here: _FsPath) -> _FsPath:
        uri_e = include.find("uri")
        uri = (uri_e.text or "").strip() if uri_e is not None else ""
        if not uri:
            raise InvalidArgumentError(f"{_where(include, src)}: has no <uri>")
        tried: list[_FsPath] = []
        if uri.startswith("model://"):
            rel = uri[len("model://") :]
            cands = [d / rel for d in (here, here / "models", *self.model_path)]
        elif uri.startswith("file://"):
            cands = [_FsPath(uri[len("file://") :])]
        elif "://" in uri:
            cands = []  # a Fuel or web URI: nothing is downloaded
        else:
            cands = [here / uri]
        for c in cands:
            tried.append(c)
            if c.is_file():
                return c
            if c.is_dir():
                found = self.model_file(c, src)
                if found is not None:
                    return found
        where = (
            ", ".join(os.fspath(t) for t in tried)
            or "nowhere: only model://, file:// and relative URIs are read"
        )
        raise InvalidArgumentError(
            f"{_where(include, src)}: cannot resolve <uri>{uri}</uri> (looked in {where}); give the models' "
            f"folder as model_path= or in one of {', '.join(SDF_ENV_PATHS)}"
        )

    def model_file(self, folder: _FsPath, src: str) -> _FsPath | None:
        config = folder / "model.config"
        if config.is_file():
            for sdf in self.parse(config, "model.config").iter("sdf"):
                if (sdf.text or "").strip() and (folder / sdf.text.strip()).is_file():
                    return folder / sdf.text.strip()
        return folder / "model.sdf" if (folder / "model.sdf").is_file() else None

    # ----------------------------------------------------------------- models
    def world(self, root, src: str, here: _FsPath) -> None:
        world = root if root.tag == "world" else root.find("world")
        if world is None:
            raise InvalidArgumentError(f"{src}: no <world> element under <{root.tag}>")
        for child in world:
            if child.tag == "model":
                self.model(child, src, here, np.eye(4), False, 0)
            elif child.tag == "include":
                self.include(child, src, here, np.eye(4), False, 0)

    def include(self, inc, src: str, here: _FsPath, parent: np.ndarray, static: bool, depth: int) -> None:
        if depth >= _MAX_DEPTH:
            raise InvalidArgumentError(f"{_where(inc, src)}: <include> nests deeper than {_MAX_DEPTH} levels")
        file = self.resolve(inc, src, here)
        root = self.parse(file, "included model")
        model = root if root.tag == "model" else root.find("model")
        if model is None:
            raise InvalidArgumentError(f"{_where(inc, src)}: {os.fspath(file)} has no <model>")
        if inc.find("placement_frame") is not None:
            raise InvalidArgumentError(f"{_where(inc, src)}: <placement_frame> is not supported")
        # The include's <pose> and <static> replace the model's own.
        own = inc.find("pose") is None
        T = parent if own else _pose(inc, src, parent, np.eye(4))
        st = inc.find("static")
        static = static or (_truthy(model.find("static")) if st is None else _truthy(st))
        self.model(model, os.fspath(file), file.parent, T, static, depth + 1, own_pose=own)

    def model(self, model, src, here, parent, static, depth, own_pose: bool = True) -> None:
        self.models += 1
        if model.get("placement_frame"):
            raise InvalidArgumentError(f"{_where(model, src)}: placement_frame is not supported")
        T = _pose(model, src, parent, np.eye(4)) if own_pose else parent
        static = static or _truthy(model.find("static"))
        for child in model:
            if child.tag == "model":
                self.model(child, src, here, T, static, depth)
            elif child.tag == "include":
                self.include(child, src, here, T, static, depth)
            elif child.tag == "link" and static:
                TL = _pose(child, src, T, np.eye(4))
                for col in child.findall("collision"):
                    self.collision(col, src, _pose(col, src, TL, np.eye(4)))

    def collision(self, col, src: str, T: np.ndarray) -> None:
        geom = col.find("geometry")
        if geom is None:
            raise InvalidArgumentError(f"{_where(col, src)}: has no <geometry>")
        for g in geom:
            kind = g.tag
            R, c = T[:3, :3], T[:3, 3]
            upright = abs(R[2, 2]) >= _UPRIGHT
            if kind in ("cylinder", "capsule"):
                if not upright:
                    raise InvalidArgumentError(
                        f"<{kind}> of {_where(col, src)} is tilted (its axis is not vertical): a tilted "
                        f"{kind} has no exact planar footprint here"
                    )
                self.circles.append((c[0], c[1], _scalar(g, "radius", src)))
            elif kind == "sphere":
                self.circles.append((c[0], c[1], _scalar(g, "radius", src)))
            elif kind == "box":
                size_e = g.find("size")
                if size_e is None:
                    raise InvalidArgumentError(f"<box> of {_where(col, src)}: has no <size>")
                sx, sy, sz = _floats(size_e, src, 3)
                if min(sx, sy, sz) <= 0:
                    raise InvalidArgumentError(
                        f"<box> of {_where(col, src)}: <size> must be > 0, got {sx, sy, sz}"
                    )
                corners = np.array([[a, b, e] for a in (-sx, sx) for b in (-sy, sy) for e in (-sz, sz)]) / 2
                self.polygons.append(_hull((corners @ R.T + c)[:, :2]))
            elif kind == "polyline":
                pts = np.array([_floats(p, src, 2) for p in g.findall("point")]).reshape(-1, 2)
                if len(pts) < 3:
                    raise InvalidArgumentError(f"<polyline> of {_where(col, src)}: needs 3 or more <point>")
                if not upright:
                    raise InvalidArgumentError(f"<polyline> of {_where(col, src)} is tilted")
                P3 = np.column_stack([pts, np.zeros(len(pts))]) @ R.T + c
                self.polygons.append(P3[:, :2])
            elif kind == "plane":
                normal = g.find("normal")
                nv = np.array(_floats(normal, src, 3)) if normal is not None else np.array([0.0, 0.0, 1.0])
                nw = R @ nv
                if abs(nw[2]) < _UPRIGHT * float(np.linalg.norm(nw)):
                    raise InvalidArgumentError(
                        f"<plane> of {_where(col, src)} is not horizontal: an infinite wall is not supported"
                    )
            elif kind == "empty":
                continue
            elif kind in _UNSUPPORTED:
                what = f"<{kind}> of {_where(col, src)}"
                if self.unsupported == "skip":
                    self.skipped.append(what)
                    continue
                raise InvalidArgumentError(
                    f"{what}: this geometry has no planar obstacle here (supported: cylinder, sphere, "
                    "capsule, box, polyline, plane); unsupported='skip' leaves them out, with a warning"
                )
            else:
                raise InvalidArgumentError(f"{_where(col, src)}: unknown geometry <{kind}>")


def _hull(P: np.ndarray) -> np.ndarray:
    """The convex hull of planar points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.round(P, 12).tolist())))
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Any] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Any] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def read_sdf_world(path, *, model_path=None, unsupported: str = "error") -> Obstacles:
    """The static collision geometry of a Gazebo SDF world, as one planar obstacle set.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.world`` (or ``.sdf``) file: ``<sdf><world>...</world></sdf>``.
    model_path : str, os.PathLike or sequence of them, optional
        Folders where ``<include><uri>model://NAME</uri></include>`` is looked up, before the
        environment's (:data:`SDF_ENV_PATHS`); the world's folder and its ``models/`` come first.
    unsupported : {"error", "skip"}
        What a ``<mesh>``, ``<heightmap>`` or other shape with no planar obstacle here does:
        raise (default), or be left out with a :class:`~mininav.MininavWarning` naming each.

    Returns
    -------
    Obstacles
        :class:`~mininav.Circles` (cylinders, spheres, capsules: exact), :class:`~mininav.Polygons`
        (boxes, polylines), or their union when both occur.

    Raises
    ------
    MapFileError
        The file (or an included model's file) does not exist.
    InvalidArgumentError
        Malformed XML, XML entities (refused), no ``<world>``, an ``<include>`` that cannot be
        resolved, a pose or shape that cannot be read, or a world with no static collision
        geometry; the message names the file and the element.
    ExtraNotInstalledError
        defusedxml is missing (``pip install 'mininav[maps]'``).
    """
    if unsupported not in ("error", "skip"):
        raise InvalidArgumentError(f"unsupported must be 'error' or 'skip', got {unsupported!r}")
    file = _FsPath(os.fspath(path))
    reader = _Reader(model_path, unsupported)
    root = reader.parse(file, "SDF world")
    reader.world(root, os.fspath(file), file.parent)
    if reader.skipped:
        warnings.warn(
            f"{os.fspath(file)}: left out {len(reader.skipped)} shape(s) with no planar obstacle: "
            + "; ".join(reader.skipped[:5])
            + (" ..." if len(reader.skipped) > 5 else ""),
            MininavWarning,
            stacklevel=2,
        )
    parts: list[Obstacles] = []
    if reader.circles:
        C = np.array(reader.circles)
        parts.append(Circles(C[:, :2], C[:, 2]))
    if reader.polygons:
        parts.append(Polygons(reader.polygons))
    if not parts:
        raise InvalidArgumentError(
            f"{os.fspath(file)}: <world> has no static collision geometry ({reader.models} model(s) read; "
            "a ground <plane> is not an obstacle, and only <static> models count)"
        )
    return parts[0] if len(parts) == 1 else parts[0] | parts[1]
