"""ROS map_server maps: occupied cells' centres in the world frame, negate and row order honoured, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from slambench.errors import InputError
from slambench.maps import load_map
from slambench.maps.ros import read_ros_map

FREE, OCCUPIED = 254, 0  # map_saver's grey levels (negate 0)


def square_room(size: int = 6) -> np.ndarray:
    """A size x size image: a one-pixel wall around the border, free inside, plus one occupied pixel at row 1, col 2."""
    image = np.full((size, size + 2), FREE, dtype=np.uint8)  # wider than tall: rows and columns cannot be swapped
    image[0, :] = image[-1, :] = image[:, 0] = image[:, -1] = OCCUPIED
    image[1, 2] = OCCUPIED
    return image


def write_map(folder: Path, image: np.ndarray, suffix: str = ".pgm", **meta) -> Path:
    Image.fromarray(image).save(folder / f"room{suffix}")
    data = {"image": f"room{suffix}", "resolution": 0.5, "origin": [-1.0, 2.0, 0.0], "negate": 0, **meta}
    path = folder / "room.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def expected_points(occupied: np.ndarray, resolution: float, origin: list[float]) -> np.ndarray:
    rows, columns = np.nonzero(occupied)
    height = occupied.shape[0]
    x = origin[0] + (columns + 0.5) * resolution
    y = origin[1] + (height - 1 - rows + 0.5) * resolution  # row 0 is the top of the map
    return np.column_stack([x, y])


def as_set(points: np.ndarray) -> set[tuple[float, float]]:
    return {(round(x, 9), round(y, 9)) for x, y in points}


@pytest.mark.parametrize("suffix", [".pgm", ".png"])
def test_the_points_are_the_occupied_cells_centres_in_the_world_frame(tmp_path, suffix):
    image = square_room()
    points = read_ros_map(write_map(tmp_path, image, suffix))
    expected = expected_points(image == OCCUPIED, 0.5, [-1.0, 2.0, 0.0])
    assert len(points) == int((image == OCCUPIED).sum()) == len(expected)
    assert as_set(points) == as_set(expected)
    # The lone pixel in row 1 (second from the top), column 2: x = -1 + 2.5 * 0.5, y = 2 + (6 - 1.5) * 0.5.
    assert (0.25, 4.25) in as_set(points)
    assert (-0.75, 2.25) in as_set(points)  # the bottom-left pixel's centre: origin + half a cell


def test_negate_swaps_dark_and_light(tmp_path):
    image = 255 - square_room()  # walls white, free space black
    points = read_ros_map(write_map(tmp_path, image, negate=1))
    assert as_set(points) == as_set(expected_points(image == 255, 0.5, [-1.0, 2.0, 0.0]))
    # The same picture read without negate: the free cells are the occupied ones.
    inverted = read_ros_map(write_map(tmp_path, image, negate=0))
    assert as_set(inverted) == as_set(expected_points(image != 255, 0.5, [-1.0, 2.0, 0.0]))


def test_occupied_thresh_and_the_origin_yaw(tmp_path):
    image = square_room()
    image[2, 3] = 100  # occupancy (255 - 100) / 255 = 0.61: free at 0.65, occupied at 0.5
    base = read_ros_map(write_map(tmp_path, image))
    assert len(read_ros_map(write_map(tmp_path, image, occupied_thresh=0.5))) == len(base) + 1
    turned = read_ros_map(write_map(tmp_path, image, origin=[-1.0, 2.0, np.pi / 2]))
    local = base - [-1.0, 2.0]
    assert as_set(turned) == as_set(np.column_stack([-local[:, 1], local[:, 0]]) + [-1.0, 2.0])


def test_a_ros_map_is_a_file_map_with_a_scan(tmp_path):
    path = write_map(tmp_path, square_room())
    (tmp_path / "scan.txt").write_text("0.5, 3.0, 0\n2\n1.0, 0.0\n0.0, 1.0\n")
    data = load_map({"name": "ros", "map": str(path), "scan": str(tmp_path / "scan.txt")})
    assert len(data.map_points) == int((square_room() == OCCUPIED).sum())


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda folder, path: (folder / "room.pgm").unlink(), "room.yaml: image: image file not found"),
        (lambda folder, path: path.write_text("image: room.pgm\norigin: [0, 0, 0]\n"), "room.yaml: resolution:"),
        (lambda folder, path: path.write_text("image: room.pgm\nresolution: 0.1\n"), "room.yaml: origin:"),
        (lambda folder, path: path.write_text("resolution: 0.1\norigin: [0, 0, 0]\n"), "room.yaml: image:"),
        (
            lambda folder, path: path.write_text("image: room.pgm\nresolution: -1\norigin: [0, 0, 0]\n"),
            "resolution: out of range",
        ),
        (
            lambda folder, path: path.write_text("image: room.pgm\nresolution: 1\norigin: [0, 0]\n"),
            "origin: must be three",
        ),
        (lambda folder, path: (folder / "room.pgm").write_bytes(b"P5 garbage"), "room.pgm: cannot read the image"),
        (lambda folder, path: path.write_text("image: [room\n"), "room.yaml:2: YAML syntax error"),
    ],
)
def test_bad_ros_maps_name_the_file_and_the_key(tmp_path, change, message):
    path = write_map(tmp_path, square_room())
    change(tmp_path, path)
    with pytest.raises(InputError, match=message):
        read_ros_map(path)


def test_an_image_without_occupied_cells_is_refused(tmp_path):
    with pytest.raises(InputError, match="no occupied cell"):
        read_ros_map(write_map(tmp_path, np.full((4, 4), FREE, dtype=np.uint8)))
