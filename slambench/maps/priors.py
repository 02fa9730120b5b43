"""The prior rule: where an instance's local box (and a window's tracking box) is centred, never on the truth.

A prior is what the robot believes before it looks. The truth lies somewhere in it, not at its centre: a box
centred on the truth hands every method that reads the box's centre the answer (a method that answers the centre
would localise every instance in one evaluation). So every local box is centred on a *start* drawn by rule:

    start = truth + u * LOCAL_HALF_WIDTH,  u uniform in [-1, 1]^3, per axis

from `default_rng(SeedSequence([prior_seed, PRIOR_STREAM, *words(truth)]))`: `prior_seed` is the entry's (default
0) and `words(truth)` the sha256 of the truth rounded to the micrometre and microradian. The box is then the start
+- LOCAL_HALF_WIDTH, so the truth is uniform within the box and inside it. The draw depends on the instance alone
(its truth), not on the suite that picked it: an instance has one box in every suite (a larger suite extends a
smaller one, a `query_skip` split is a subset, the answer key is per instance) and on every machine. The heading
is not wrapped, so the truth lies inside the box as numbers, not only modulo a turn.

An entry's `prior:` says which rule applies: `drawn` (the default) or `truth`, the authors' boxes centred on the
truth, kept for reproducing the paper only: methods that take an initial estimate are refused there. `start:`
and `local_box:` written by a user keep their meaning (their box is theirs).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from slambench.errors import InputError

PRIOR_VERSION = "prior-1"  # bump when the rule changes: local runs get new ids
PRIOR_STREAM = 11  # the spawn key that separates the prior's draws from every other use of a seed
PRIOR_MODES = ("drawn", "truth")
LOCAL_HALF_WIDTH = np.array([0.3, 0.3, np.pi / 6])  # +-30 cm, +-30 degrees, as in the paper


def drawn_start(truth: np.ndarray, prior_seed: int = 0) -> np.ndarray:
    """The start of an instance whose truth is `truth` (3,): the centre of its local box, by the module's rule."""
    truth = np.asarray(truth, dtype=float)
    rounded = np.round(truth * 1e6).astype(np.int64)
    digest = hashlib.sha256(rounded.tobytes()).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence([int(prior_seed), PRIOR_STREAM, *words]))
    return truth + (2.0 * rng.random(3) - 1.0) * LOCAL_HALF_WIDTH


def prior_mode(entry: Mapping[str, Any]) -> str:
    """The entry's `prior:` (`drawn` or `truth`), checked; `drawn` when absent."""
    mode = entry.get("prior", "drawn")
    if mode not in PRIOR_MODES:
        raise InputError(
            f"'prior' must be one of {', '.join(PRIOR_MODES)}, not {mode!r}", key=f"maps.{entry.get('name')}.prior"
        )
    return str(mode)


def prior_seed(entry: Mapping[str, Any]) -> int:
    """The entry's `prior_seed:` (default 0), checked."""
    seed = entry.get("prior_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(
            f"'prior_seed' must be a non-negative integer, not {seed!r}", key=f"maps.{entry.get('name')}.prior_seed"
        )
    return seed


def prior_source(entry: Mapping[str, Any]) -> str:
    """Where the entry's local box comes from (MapData.prior): `truth` where the entry says its box is built around
    the truth (`prior: truth`: centred on it, or the authors' own `local_box`), else `box` or `start` (its own),
    else `drawn` (the rule's start)."""
    if prior_mode(entry) == "truth":
        return "truth"
    if entry.get("local_box") is not None:
        return "box"
    if entry.get("start") is not None:
        return "start"
    return "drawn"


def is_drawn(entry: Mapping[str, Any]) -> bool:
    """Whether the entry's local box is centred by the rule: `prior: drawn` and neither `start:` nor `local_box:`."""
    return prior_source(entry) == "drawn"


def prior_identity(entry: Mapping[str, Any]) -> dict[str, Any] | None:
    """What a local run's id knows of its box's rule: the rule's version and seed where the box is drawn, None
    where it is the entry's own (its `start:` or `local_box:`, hashed with the entry) or the truth-centred box (the
    ids of the runs made before the rule existed, whose boxes were centred on the truth)."""
    if not is_drawn(entry):
        return None
    return {"rule": PRIOR_VERSION, "seed": prior_seed(entry)}
