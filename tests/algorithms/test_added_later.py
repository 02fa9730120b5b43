"""Options added to a method after its runs were stored stay out of run ids at their default (AlgorithmParams)."""

from __future__ import annotations

from typing import ClassVar

from slambench.algorithms.base import AlgorithmParams, canonical_params


class Params(AlgorithmParams):
    added_later: ClassVar[tuple[str, ...]] = ("mode",)
    steps: int = 3
    mode: str = "old"


def test_an_added_option_at_its_default_is_left_out_and_any_other_value_written():
    assert Params().model_dump(mode="json") == {"steps": 3}
    assert Params(mode="new").model_dump(mode="json") == {"steps": 3, "mode": "new"}
    assert Params(steps=4).model_dump(mode="json") == {"steps": 4}


def test_the_methods_new_options_keep_the_canonical_parameters_of_their_old_runs():
    # mcl and plicp gained options; a grid that does not name them hashes the parameters it always did.
    assert not {"init", "estimate", "resample"} & set(canonical_params("mcl", {}))
    assert canonical_params("mcl", {"init": "free"})["init"] == "free"
    assert canonical_params("plicp", {}) == {"tolerance": 0.0005}
    assert canonical_params("plicp", {"outliers": "censi"})["outliers"] == "censi"
