"""ROS map_server maps: a YAML file and its occupancy image (PGM, PNG, ...) as a point map.

The YAML keys are map_server's: `image` (the picture, relative to the YAML file), `resolution` (metres
per pixel), `origin` ([x, y, yaw]: the pose of the image's lower-left corner in the world), and
optionally `occupied_thresh` (0.65), `free_thresh` (0.196), `negate` (0) and `mode` (trinary, scale
or raw). As in map_server, a pixel's value v is the average of its colour channels (alpha left out);
with negate 0 its occupancy is (255 - v) / 255 (dark is occupied), with negate 1 it is v / 255; a pixel
is occupied when its occupancy exceeds occupied_thresh (in raw mode, when v exceeds occupied_thresh x
100). The map's points are the centres of the occupied pixels in the world frame: the image's first
row is its top (the largest y), so the pixel in row r and column c has its centre at
((c + 0.5) resolution, (height - r - 0.5) resolution) in the image's frame, turned by yaw and moved
to the origin. The image is read with Pillow.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slambench.errors import InputError, read_text

YAML_SUFFIXES = (".yaml", ".yml")
DEFAULTS = {"occupied_thresh": 0.65, "free_thresh": 0.196, "negate": 0, "mode": "trinary"}
MODES = ("trinary", "scale", "raw")


def is_ros_map(path: Path) -> bool:
    return path.suffix.lower() in YAML_SUFFIXES


def read_ros_map(path: Path) -> np.ndarray:
    """The (m, 2) world points of the occupied cells of the map_server map described by `path`."""
    meta = _read_meta(path)
    values = _pixel_values(path, path.parent / Path(meta["image"]).expanduser())
    if meta["mode"] == "raw":
        occupied = values > meta["occupied_thresh"] * 100.0
    else:
        occupancy = values / 255.0 if meta["negate"] else (255.0 - values) / 255.0
        occupied = occupancy > meta["occupied_thresh"]
    rows, columns = np.nonzero(occupied)
    if len(rows) == 0:
        raise InputError("the image has no occupied cell", source=path, key="image")
    resolution = meta["resolution"]
    local = np.column_stack([(columns + 0.5) * resolution, (values.shape[0] - rows - 0.5) * resolution])
    x, y, yaw = meta["origin"]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])


def _read_meta(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(read_text(path, "map YAML"))
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        raise InputError("YAML syntax error", source=path, line=None if mark is None else mark.line + 1) from None
    if not isinstance(data, Mapping):
        raise InputError("a map_server YAML is a mapping (image, resolution, origin, ...)", source=path)
    meta = {**DEFAULTS, **data}
    for key in ("image", "resolution", "origin"):
        if key not in data:
            raise InputError("required key missing", source=path, key=key)
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise InputError("must be the image's file name", source=path, key="image")
    for key, low, high in (("resolution", 0.0, np.inf), ("occupied_thresh", 0.0, 1.0), ("free_thresh", 0.0, 1.0)):
        value = meta[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            raise InputError(f"must be a number, not {value!r}", source=path, key=key)
        if not (low < value if key == "resolution" else low <= value <= high):
            raise InputError(f"out of range: {value!r}", source=path, key=key)
        meta[key] = float(value)
    origin = meta["origin"]
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in origin)
    ):
        raise InputError("must be three finite numbers [x, y, yaw]", source=path, key="origin")
    meta["origin"] = [float(v) for v in origin]
    if meta["negate"] not in (0, 1) or isinstance(meta["negate"], float):
        raise InputError(f"must be 0 or 1, not {meta['negate']!r}", source=path, key="negate")
    if meta["mode"] not in MODES:
        raise InputError(f"must be one of {', '.join(MODES)}, not {meta['mode']!r}", source=path, key="mode")
    return meta


def _pixel_values(yaml_path: Path, image_path: Path) -> np.ndarray:
    """(height, width) pixel values in [0, 255]: the average of the colour channels, alpha left out."""
    from PIL import Image, UnidentifiedImageError

    if not image_path.is_file():
        raise InputError(f"image file not found: {image_path}", source=yaml_path, key="image")
    try:
        with Image.open(image_path) as image:
            image.load()
            if image.mode in ("I", "I;16", "I;16B", "I;16L"):
                return np.asarray(image, dtype=float) * (255.0 / 65535.0)
            if image.mode in ("1", "L"):
                return np.asarray(image.convert("L"), dtype=float)
            if image.mode == "LA":
                return np.asarray(image, dtype=float)[..., 0]
            return np.asarray(image.convert("RGB"), dtype=float).mean(axis=2)
    except (UnidentifiedImageError, OSError, ValueError) as error:
        raise InputError(f"cannot read the image ({type(error).__name__})", source=image_path) from None
