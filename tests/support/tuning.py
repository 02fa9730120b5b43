"""A small tuning file on the artificial scene: a split of one suite into training and test instances."""

from __future__ import annotations


def tuning_data(**section) -> dict:
    return {
        "name": "tiny-tuning",
        "seeds": 1,
        "budget": 150,  # 5 generations: enough for trials to score differently
        "population": 30,
        "optimum": False,
        "problems": ["local"],
        "maps": [{"name": "artificial", "queries": 2}],
        "algorithms": ["pso", "qiga"],
        "tuning": {
            "trials": 3,
            "startup_trials": 2,
            "sweep_points": 2,
            "min_trials_per_dimension": 1,
            "train": {"maps": [{"name": "artificial", "queries": 3, "query_skip": 2}]},
            "test": {"maps": [{"name": "artificial", "queries": 2}]},
            **section,
        },
    }
