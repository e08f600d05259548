"""ROS ``map_server`` map files (a YAML and a PGM/PNG image), read and written exactly.

The YAML names the ``image`` (relative to the YAML, or absolute), the
``resolution`` [m/pixel], the ``origin`` (x, y, yaw: the pose of the
lower-left pixel), ``occupied_thresh``, ``free_thresh``, ``negate`` and,
optionally, ``mode`` (``trinary``, the default, ``scale`` or ``raw``).  Each
pixel becomes what map_server would publish:

* ``trinary`` and ``scale``: the pixel's channels are averaged (in trinary,
  map_server averages the alpha channel in too; in scale it does not), then
  ``p = (255 - avg) / 255`` (``p = avg / 255`` with ``negate``).  ``p >
  occupied_thresh`` gives 100 (occupied), ``p < free_thresh`` gives 0 (free),
  anything else -1 (trinary) or a value in 1..99 (scale; a transparent pixel
  gives -1).  The thresholds decide, never a grey value.
* ``raw``: the value is the (negated) channel average itself; 0 is free, 100
  is occupied, and any other value is neither.

A cell is free only where map_server would write 0 and occupied where it
would write 100.  Every other cell is *unknown* and follows ``unknown=`` of
:meth:`mininav.OccupancyGrid.from_ros` (occupied by default: a navigation library
must not drive into the unknown).
Image row 0 is the top of the map.  Reading needs the ``maps`` extra
(PyYAML and Pillow): ``pip install 'mininav[maps]'``.
"""

from __future__ import annotations

import errno
import math
import os
from pathlib import Path as _FsPath
from typing import NamedTuple

import numpy as np

from ..errors import InvalidArgumentError, MapFileError

__all__ = ["RosMap", "read_ros", "write_ros", "ros_values"]

_MODES = ("trinary", "scale", "raw")


def _need(module: str):
    try:
        if module == "yaml":
            import yaml

            return yaml
        from PIL import Image

        return Image
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"reading ROS maps needs PyYAML and Pillow: pip install 'mininav[maps]' ({exc})"
        ) from exc


def _missing(path: _FsPath, what: str) -> MapFileError:
    """Prints as ``[Errno 2] {what} not found: '{path}'``: the path once (``FileNotFoundError`` adds it)."""
    return MapFileError(errno.ENOENT, f"{what} not found", os.fspath(path))


def _number(src, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise InvalidArgumentError(f"{src}: {key} must be a finite number, got {value!r}")
    return float(value)


def ros_values(
    pixels: np.ndarray,
    *,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str = "trinary",
    has_alpha: bool = False,
) -> np.ndarray:
    """What map_server publishes for each pixel: 100 occupied, 0 free, -1 unknown, 1..99 (scale), or raw.

    ``pixels`` is ``(H, W)`` or ``(H, W, channels)`` of 8-bit values, with the
    alpha channel last when ``has_alpha``.  Rows are as in the image (row 0
    at the top).  Raw values are returned as they are (0..255).
    """
    px = np.asarray(pixels, dtype=np.float64)
    if px.ndim == 2:
        px = px[..., None]
    n = px.shape[-1]
    avg_channels = n if (mode == "trinary" or not has_alpha) else n - 1
    avg = px[..., :avg_channels].sum(axis=-1) / avg_channels
    if mode == "raw":
        value = np.floor(255.0 - avg if negate else avg)
        return value.astype(np.int16)
    occ = avg / 255.0 if negate else (255.0 - avg) / 255.0
    out = np.full(avg.shape, -1, dtype=np.int16)
    if mode == "scale":
        ratio = (occ - free_thresh) / (occupied_thresh - free_thresh)
        scaled = (1 + 98 * ratio).astype(np.int16)
        opaque = px[..., -1] >= 1.0 if has_alpha else np.ones(avg.shape, bool)
        out = np.where(opaque, scaled, -1).astype(np.int16)
    out[occ < free_thresh] = 0
    out[occ > occupied_thresh] = 100
    return out


class RosMap(NamedTuple):
    """A map file as map_server publishes it.

    Attributes
    ----------
    values : ndarray (rows, cols) of int16
        100 occupied, 0 free, anything else neither (-1 unknown, 1..99 in scale mode, raw values);
        row 0 at the bottom (the image's last row).
    resolution : float
        The side of a cell, in metres.
    origin : ndarray (2,)
        The lower-left corner of cell (0, 0), in metres.
    source : str
        The YAML's path.
    """

    values: np.ndarray
    resolution: float
    origin: np.ndarray
    source: str


def read_ros(yaml_path) -> RosMap:
    """Read a ROS map_server map (YAML + PGM/PNG): what map_server would publish for each cell.

    :meth:`mininav.OccupancyGrid.from_ros` builds the grid from it.

    Raises
    ------
    MapFileError
        The YAML or the image does not exist (a ``FileNotFoundError`` and a ``ValueError``).
    InvalidArgumentError
        A missing or bad field (thresholds outside [0, 1] or not ``free < occupied``,
        an unknown mode, a non-zero yaw, a bad resolution), or an unreadable image;
        the message names the file.
    """
    src = _FsPath(os.fspath(yaml_path))
    if not src.is_file():
        raise _missing(src, "map YAML file")
    yaml = _need("yaml")
    try:
        meta = yaml.safe_load(src.read_text())
    except yaml.YAMLError as exc:
        raise InvalidArgumentError(f"{src}: not valid YAML ({exc})") from None
    if not isinstance(meta, dict):
        raise InvalidArgumentError(
            f"{src}: a map YAML must be a mapping of fields, got {type(meta).__name__}"
        )
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise InvalidArgumentError(f"{src}: the map YAML has no {key!r} field (map_server requires it)")
    resolution = _number(src, "resolution", meta["resolution"])
    if resolution <= 0:
        raise InvalidArgumentError(f"{src}: resolution must be > 0 [m/pixel], got {resolution!r}")
    origin = meta["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise InvalidArgumentError(f"{src}: origin must be [x, y, yaw], got {origin!r}")
    ox, oy, yaw = (_number(src, f"origin[{k}]", v) for k, v in enumerate(origin))
    if yaw != 0.0:
        raise InvalidArgumentError(
            f"{src}: origin yaw = {yaw!r}: a rotated map is not supported; rotate the image so that "
            "yaw is 0, or express your coordinates in the map frame"
        )
    occ_th = _number(src, "occupied_thresh", meta["occupied_thresh"])
    free_th = _number(src, "free_thresh", meta["free_thresh"])
    if not (0.0 <= free_th < occ_th <= 1.0):
        raise InvalidArgumentError(
            f"{src}: bad thresholds: need 0 <= free_thresh < occupied_thresh <= 1, got "
            f"free_thresh = {free_th!r}, occupied_thresh = {occ_th!r}"
        )
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or (isinstance(negate, float)):
        raise InvalidArgumentError(f"{src}: negate must be 0 or 1 (or false/true), got {negate!r}")
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise InvalidArgumentError(f"{src}: mode must be one of {', '.join(_MODES)}, got {mode!r}")
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise InvalidArgumentError(f"{src}: image must be a file name, got {image!r}")
    img_path = _FsPath(image) if os.path.isabs(image) else src.parent / image
    if not img_path.is_file():
        named = "the image" if os.path.isabs(image) else f"the image {image!r}"
        raise _missing(img_path, f"{named} named by {os.fspath(src)!r}")
    Image = _need("PIL")
    try:
        with Image.open(img_path) as im:
            im.load()
            if im.mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif im.mode == "1":
                im = im.convert("L")
            elif im.mode not in ("L", "LA", "RGB", "RGBA"):
                raise InvalidArgumentError(
                    f"{img_path}: image mode {im.mode!r} is not an 8-bit grey or colour image "
                    "(map_server reads 8 bits per channel)"
                )
            has_alpha = im.mode in ("LA", "RGBA")
            pixels = np.asarray(im)
    except InvalidArgumentError:
        raise
    except Exception as exc:  # Pillow raises its own types (UnidentifiedImageError, OSError)
        raise InvalidArgumentError(f"{img_path}: cannot read the image named by {src} ({exc})") from None
    values = ros_values(
        pixels,
        negate=bool(negate),
        occupied_thresh=occ_th,
        free_thresh=free_th,
        mode=mode,
        has_alpha=has_alpha,
    )[::-1]  # image row 0 is the top; grid row 0 is the bottom
    return RosMap(np.ascontiguousarray(values), resolution, np.array([ox, oy]), os.fspath(src))


def write_ros(yaml_path, cells, resolution: float, origin=(0.0, 0.0), *, image: str | None = None) -> _FsPath:
    """Write a map as map_saver does: a YAML and a PGM (free 254, occupied 0, unknown 205).

    Parameters
    ----------
    yaml_path : str or path-like
        The YAML to write; the image goes beside it (``image``, default: the
        YAML's name with ``.pgm``; a ``.png`` name writes a PNG).
    cells : array (rows, cols)
        Bool (True occupied) or ROS values (0 free, 100 occupied, -1 unknown),
        row 0 at the bottom.
    resolution, origin
        As in :class:`mininav.OccupancyGrid`.

    Returns
    -------
    pathlib.Path
        The YAML written.  ``occupied_thresh`` is 0.65, ``free_thresh`` 0.196, ``negate`` 0.
    """
    Image = _need("PIL")
    vals = np.asarray(cells)
    if vals.ndim != 2:
        raise InvalidArgumentError(f"cells must be a 2-D array, got shape {vals.shape}")
    if vals.dtype == bool:
        vals = np.where(vals, 100, 0)
    if not np.all(np.isin(vals, (0, 100, -1))):
        raise InvalidArgumentError(
            "cells must be boolean or hold only 0 (free), 100 (occupied) and -1 (unknown)"
        )
    grey = np.where(vals == 100, 0, np.where(vals == 0, 254, 205)).astype(np.uint8)[::-1]
    dst = _FsPath(os.fspath(yaml_path))
    name = image or dst.with_suffix(".pgm").name
    Image.fromarray(grey).save(dst.parent / name)
    ox, oy = (float(v) for v in origin)
    dst.write_text(
        f"image: {name}\nresolution: {float(resolution)!r}\norigin: [{ox!r}, {oy!r}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return dst
