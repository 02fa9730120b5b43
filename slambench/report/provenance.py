"""What made a folder's numbers, said under every report: when its runs ran, with which slambench and method
versions, on which machines at what calibration. A table copied from the report into a paper keeps this line."""

from __future__ import annotations

import pandas as pd


def provenance_lines(runs: pd.DataFrame, folder_name: str) -> list[str]:
    """The report's provenance section (Markdown lines) from the stored run rows (the grid's name from them, else
    the folder's)."""
    lines = ["## Provenance", ""]
    names = sorted(runs["name"].dropna().astype(str).unique()) if "name" in runs else []
    grid_name = ", ".join(names) or folder_name
    created = pd.to_datetime(runs["created_at"], utc=True, errors="coerce").dropna() if "created_at" in runs else None
    when = (
        f"from {created.min():%Y-%m-%d %H:%M} to {created.max():%Y-%m-%d %H:%M} UTC"
        if created is not None and len(created)
        else "at unrecorded times"
    )
    versions = sorted(runs["slambench_version"].dropna().astype(str).unique()) if "slambench_version" in runs else []
    lines.append(f"- Grid `{grid_name}`: {len(runs)} runs made {when}, slambench {', '.join(versions) or 'unknown'}.")
    calibration = runs.get("machine_calibration_s", pd.Series(dtype=float)).astype(float).dropna()
    if len(calibration):
        lines.append(
            f"- Machine calibration (CPU seconds of the reference workload, per process): median "
            f"{calibration.median():.3g} s, {calibration.min():.3g} to {calibration.max():.3g} s over "
            f"{len(calibration)} runs."
        )
    if "algorithm_version" in runs and "algorithm_name" in runs:
        pairs = runs[["algorithm", "algorithm_name", "algorithm_version"]].drop_duplicates().astype(str)
        described = [
            f"{row.algorithm} ({row.algorithm_name} v{row.algorithm_version})"
            if row.algorithm != row.algorithm_name
            else f"{row.algorithm} v{row.algorithm_version}"
            for row in pairs.sort_values(["algorithm", "algorithm_version"]).itertuples()
        ]
        lines.append(f"- Method versions: {', '.join(described)}.")
    return lines + [""]
