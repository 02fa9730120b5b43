"""Maps and scans from files: the paper's comma-separated text formats, CSV and .npy point arrays.

- map, text/CSV: one `x, y` point per line (metres, world frame); a first line that is not numeric
  is taken as a CSV header. `.npy`: an (m, 2) array. `.yaml` / `.yml`: a ROS map_server map (maps.ros).
- scan, the paper's text format: line 1 the ground-truth pose `x, y, alpha`, line 2 the point count N,
  then N lines `x, y` (robot frame). A scan given as `.npy` or `.csv` (points only) needs the entry's
  `truth: [x, y, alpha]`.
Every problem is reported as an InputError naming the file and the line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError, read_text
from slambench.maps.base import MapData
from slambench.maps.ros import is_ros_map, read_ros_map

FILE_OPTIONS = {"map", "scan", "truth"}


def load_file_map(name: str, options: dict[str, Any], base_dir: Path) -> MapData:
    unknown = set(options) - FILE_OPTIONS
    if unknown:
        raise InputError(
            f"unknown option(s) {', '.join(sorted(unknown))} for a file map; known: "
            + ", ".join(sorted(FILE_OPTIONS | {"box", "local_box", "start"})),
            key=f"maps.{name}",
        )
    if "scan" not in options:
        raise InputError("a file map needs 'scan:' (the query scan file) beside 'map:'", key=f"maps.{name}")
    map_path = _resolve(options["map"], base_dir, name, "map")
    scan_path = _resolve(options["scan"], base_dir, name, "scan")
    map_points = read_ros_map(map_path) if is_ros_map(map_path) else read_points(map_path)
    if "truth" in options:
        truth = np.asarray(options["truth"], dtype=float)
        if truth.shape != (3,) or not np.all(np.isfinite(truth)):
            raise InputError("'truth' must be three finite numbers [x, y, alpha]", key=f"maps.{name}.truth")
        scan_points = read_points(scan_path)
    else:
        if scan_path.suffix.lower() in (".npy", ".csv"):
            raise InputError("a scan of bare points needs the entry's 'truth: [x, y, alpha]'", key=f"maps.{name}.truth")
        truth, scan_points = read_scan(scan_path)
    return MapData(
        name=name,
        map_points=map_points,
        scan_points=scan_points,
        truth=truth,
        description=f"map {map_path.name}, scan {scan_path.name}",
        options={"map": str(map_path), "scan": str(scan_path)},
    )


def _resolve(value: Any, base_dir: Path, name: str, key: str) -> Path:
    if not isinstance(value, str | Path):
        raise InputError(f"'{key}' must be a file path", key=f"maps.{name}.{key}")
    path = Path(value).expanduser()
    if not path.is_absolute():
        path = base_dir / path
    if path.is_dir():
        raise InputError("is a folder, not a file", source=path, key=f"maps.{name}.{key}")
    if not path.is_file():
        raise InputError("file not found", source=path, key=f"maps.{name}.{key}")
    return path


def read_points(path: Path) -> np.ndarray:
    """An (m, 2) array of finite points from a text/CSV or .npy file."""
    if path.suffix.lower() == ".npy":
        return _read_npy(path)
    lines = _read_lines(path)
    start = 0
    if lines and not _is_numeric(lines[0][1]):
        start = 1  # a CSV header
    points = np.array([_parse_row(path, number, text, 2) for number, text in lines[start:]])
    if points.size == 0:
        raise InputError("no points in the file", source=path)
    return points.reshape(-1, 2)


def read_scan(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(truth pose (3,), scan points (k, 2)) from a scan in the paper's text format."""
    lines = _read_lines(path)
    if not lines:
        raise InputError("empty scan file: expected a pose line, a count line and the points", source=path)
    pose_number, pose_text = lines[0]
    truth = np.array(_parse_row(path, pose_number, pose_text, 3))
    if len(lines) < 2:
        raise InputError("missing the point-count line after the pose", source=path, line=pose_number + 1)
    count_number, count_text = lines[1]
    try:
        count = int(count_text.strip())
    except ValueError:
        raise InputError(
            f"expected the point count (an integer), found {count_text.strip()!r}",
            source=path,
            line=count_number,
        ) from None
    if count <= 0:
        raise InputError("empty scan: the point count is 0", source=path, line=count_number)
    rows = lines[2:]
    if len(rows) != count:
        raise InputError(
            f"the count line says {count} points but the file has {len(rows)}", source=path, line=count_number
        )
    points = np.array([_parse_row(path, number, text, 2) for number, text in rows]).reshape(-1, 2)
    return truth, points


def _read_npy(path: Path) -> np.ndarray:
    try:
        array = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as error:
        raise InputError(f"not a readable .npy array ({error})", source=path) from None
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] == 0:
        raise InputError(f"expected an (m, 2) array of points, found shape {array.shape}", source=path)
    array = np.asarray(array, dtype=float)
    bad = ~np.all(np.isfinite(array), axis=1)
    if bad.any():
        raise InputError(f"non-finite value in row {int(np.argmax(bad))}", source=path)
    return array


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-blank lines with their 1-based numbers."""
    text = read_text(path)
    return [(number, line) for number, line in enumerate(text.splitlines(), start=1) if line.strip()]


def _is_numeric(text: str) -> bool:
    try:
        [float(field) for field in text.split(",")]
    except ValueError:
        return False
    return True


def _parse_row(path: Path, number: int, text: str, width: int) -> list[float]:
    fields = [field.strip() for field in text.replace(";", ",").split(",")]
    if len(fields) == 1:
        fields = text.split()
    if len(fields) != width:
        raise InputError(f"expected {width} comma-separated numbers, found {text.strip()!r}", source=path, line=number)
    try:
        values = [float(field) for field in fields]
    except ValueError:
        raise InputError(f"not a number in {text.strip()!r}", source=path, line=number) from None
    if not all(np.isfinite(values)):
        raise InputError(f"non-finite value (NaN or inf) in {text.strip()!r}", source=path, line=number)
    return values
