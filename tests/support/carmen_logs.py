"""A CARMEN log simulated in the artificial way: a ring corridor, laps of its centre line, FLASER lines cast from
the true poses (or written with other poses), and the distance of points to its walls. The maps tests read such
logs; the truth check's tests move one written pose by a known amount and find the true pose back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slambench.maps.laser import cast_rays, polygon_segments

# A ring corridor 8 m wide around a 44 x 44 m block; the robot drives its centre line twice.
WALLS = np.concatenate(
    [
        polygon_segments(np.array([[0.0, 0.0], [60.0, 0.0], [60.0, 60.0], [0.0, 60.0]])),
        polygon_segments(np.array([[8.0, 8.0], [52.0, 8.0], [52.0, 52.0], [8.0, 52.0]])),
    ]
)


def lap_poses(laps: int = 2) -> np.ndarray:
    corners = np.array([[4.0, 4.0], [56.0, 4.0], [56.0, 56.0], [4.0, 56.0], [4.0, 4.0]])
    poses = []
    for _ in range(laps):
        for start, end in zip(corners[:-1], corners[1:], strict=True):
            steps = np.arange(0.0, np.linalg.norm(end - start), 1.0)[:, None] / np.linalg.norm(end - start)
            heading = np.arctan2(*(end - start)[::-1])
            poses += [[*(start + t * (end - start)), heading] for t in steps[:, 0]]
    return np.array(poses)


def flaser_line(pose: np.ndarray, count: int = 180, written_pose: np.ndarray | None = None) -> str:
    resolution = np.pi / count if count % 2 == 0 else np.pi / (count - 1)
    angles = pose[2] - np.pi / 2 + resolution * np.arange(count)
    ranges = cast_rays(pose[:2], angles, WALLS)
    ranges[~np.isfinite(ranges)] = 81.91
    x, y, theta = pose if written_pose is None else written_pose
    readings = " ".join(f"{r:.4f}" for r in ranges)
    return f"FLASER {count} {readings} {x:.6f} {y:.6f} {theta:.6f} {x:.6f} {y:.6f} {theta:.6f} 12.5 host 12.6"


def write_log(folder: Path, poses: np.ndarray, written: np.ndarray | None = None, name: str = "ring.log") -> Path:
    lines = ["# a CARMEN log", "PARAM robot_length 0.5 host 0", "ODOM 0 0 0 0 0 0 1 host 1"]
    for index, pose in enumerate(poses):
        lines.append(flaser_line(pose, written_pose=None if written is None else written[index]))
    path = folder / name
    path.write_text("\n".join(lines) + "\n")
    return path


def wall_distance(points: np.ndarray) -> np.ndarray:
    start, edge = WALLS[:, :2], WALLS[:, 2:] - WALLS[:, :2]
    t = np.clip(np.einsum("nsj,sj->ns", points[:, None] - start, edge) / np.einsum("sj,sj->s", edge, edge), 0, 1)
    return np.hypot(*np.moveaxis(points[:, None] - start - t[..., None] * edge, -1, 0)).min(axis=1)
