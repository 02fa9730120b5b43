"""The ceiling section of the report (from analysis.ceiling): its notes, and the formatted rows of its two
tables over every (map, problem, kernel) cell, shared by the Markdown and the HTML page.

- The ceiling table: per (map, problem, kernel), how many instances have their certified optimum E* within the
  success thresholds of the truth, the share (the ceiling) and its Wilson 95% interval.
- The reach table: per (map, problem, kernel, algorithm), the success next to the cell's ceiling, the success
  within reach (on the instances where the ceiling holds) and the outcome counts.
"""

from __future__ import annotations

import pandas as pd

from slambench.store.schema import OUTCOMES

CEILING_NOTES = """\
Under each kernel E is a different objective, with its own certified optimum E*
(bnb's, per instance). The ceiling says how often that optimum is the truth, apart from how close each method
comes to it:
- **ceiling**: the instances whose E* pose is within {success} of the ground truth, out of the instances
  with a certified optimum, with a Wilson 95% interval. No optimizer of that objective succeeds more often,
  except by stopping away from the objective's minimum (then it succeeds by luck, not by optimising).
- **success**: the method's successes out of its ok runs on those instances (failed runs and runs without a
  certified optimum are not counted here, unlike the ranking).
- **within reach**: its successes out of its runs on the instances where the ceiling holds (E* at the truth):
  how well it optimises where optimising is enough. Blank: no such instance.
- **outcomes**: solved / optimum-elsewhere (reached E* within 1%, but E*'s pose is not at the truth) /
  not-converged, of those runs.
"""

CEILING_HEADERS = ("map", "problem", "kernel", "instances", "E* at the truth", "ceiling", "95% CI")
REACH_HEADERS = (
    "map", "problem", "kernel", "algorithm", "ceiling", "success", "95% CI", "within reach", "95% CI",
    "outcomes: solved / elsewhere / not conv.",
)  # fmt: skip


def ceiling_rows(ceiling: pd.DataFrame) -> list[list[str]]:
    """The formatted rows of the ceiling table (analysis.ceiling.ceiling)."""
    return [
        [
            str(row["map"]),
            str(row["problem"]),
            str(row["kernel"]),
            str(row["instances"]),
            str(row["reachable"]),
            f"{row['ceiling']:.2f}",
            _interval(row["low"], row["high"]),
        ]  # fmt: skip
        for _, row in ceiling.iterrows()
    ]


def reach_rows(ceiling: pd.DataFrame, within_reach: pd.DataFrame) -> list[list[str]]:
    """The formatted rows of the reach table (analysis.ceiling.success_within_reach: by cell, then label)."""
    cells = ceiling.set_index(["map", "problem", "kernel"])
    rows = []
    for _, row in within_reach.iterrows():
        cell = cells.loc[(row["map"], row["problem"], row["kernel"])]
        within = "" if pd.isna(row["within_reach"]) else f"{row['successes_in_reach']}/{row['runs_in_reach']}"
        rows.append(
            [
                str(row["map"]),
                str(row["problem"]),
                str(row["kernel"]),
                str(row["algorithm"]),
                f"{cell['ceiling']:.2f}",
                f"{row['successes']}/{row['runs']}",
                _interval(row["low"], row["high"]),
                within,
                _interval(row["within_low"], row["within_high"]) if within else "",
                " / ".join(str(row[outcome]) for outcome in OUTCOMES),
            ]  # fmt: skip
        )
    return rows


def _interval(low: float, high: float) -> str:
    return "" if pd.isna(low) or pd.isna(high) else f"[{low:.2f}, {high:.2f}]"
