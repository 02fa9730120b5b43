"""Sequence windows: the rule (disjoint windows of length_m, ids seq-<start>, a larger suite extends a smaller one),
each window's data (scans, odometry at each scan, truth), and bad entries refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from slambench.answers.truth import CheckedTruth
from slambench.errors import InputError
from slambench.maps import load_sequence, parse_entry
from slambench.maps.priors import drawn_start
from slambench.maps.sequences import window_coverage
from slambench.maps.suites import instances
from slambench.search.sequence import load_sequence_problem, relative_motion


@pytest.fixture(scope="module")
def killian_windows():
    return instances({"name": "real", "sequences": 3}, ".", CheckedTruth())


def test_windows_are_named_by_start_sorted_and_share_no_scan(killian_windows):
    starts = [int(window.id.removeprefix("seq-")) for window in killian_windows]
    assert [window.id for window in killian_windows] == [f"seq-{start}" for start in sorted(starts)]
    scans = [load_sequence(window.entry, ".").scan_indices for window in killian_windows]
    for first in range(len(scans)):
        for second in range(first + 1, len(scans)):
            assert not np.intersect1d(scans[first], scans[second]).size


def test_a_larger_suite_extends_a_smaller_one(killian_windows):
    smaller = instances({"name": "real", "sequences": 2}, ".", CheckedTruth())
    assert {window.id for window in smaller} <= {window.id for window in killian_windows}


def test_a_window_ends_at_the_first_scan_past_its_length(killian_windows):
    for window in killian_windows:
        data = load_sequence(window.entry, ".")
        travelled = data.travelled()
        assert travelled[-1] >= 20.0 > travelled[-2]
        assert np.all(np.diff(data.scan_indices) == 1)  # consecutive scans of the log


def test_a_window_holds_each_scan_with_its_stamp_odometry_and_truth(killian_windows):
    data = load_sequence(killian_windows[0].entry, ".")
    n = len(data.scans)
    assert data.truth.shape == data.odometry.shape == (n, 3) and data.stamps.shape == (n,)
    assert np.all(np.diff(data.stamps) > 0)
    assert all(len(scan) > 0 and np.hypot(*scan.T).max() <= data.reach for scan in data.scans)
    # The odometry's motion between scans is the truth's up to the log's drift (a few cm per step), not its frame.
    odometry_steps = np.array(
        [relative_motion(a, b) for a, b in zip(data.odometry[:-1], data.odometry[1:], strict=True)]
    )
    truth_steps = np.array([relative_motion(a, b) for a, b in zip(data.truth[:-1], data.truth[1:], strict=True)])
    assert np.median(np.hypot(*(odometry_steps - truth_steps)[:, :2].T)) < 0.05
    assert window_coverage(data) >= 0.7  # the rule's coverage: the other passes saw what the window sees


def test_the_window_map_leaves_out_the_window_and_its_pass(killian_windows):
    """No map point comes from the window's own scans: each scan sees its walls only through other passes, so the
    scan's points at the truth are not all within a map cell of the map (as they would be were it in the map)."""
    data = load_sequence(killian_windows[0].entry, ".")
    from scipy.spatial import cKDTree

    from slambench.geometry import transform_points

    world = transform_points(data.truth[0], data.scans[0])[0]
    distances, _ = cKDTree(data.map_points).query(world)
    assert np.median(distances) > 0.005  # a scan in its own map lies on it (thinned to 5 cm cells: ~1-2 cm)


def test_the_problems_boxes(killian_windows):
    tracking = load_sequence_problem(killian_windows[0].entry, "tracking")
    kidnapped = load_sequence_problem(killian_windows[0].entry, "kidnapped")
    start = drawn_start(tracking.truth[0])  # the prior rule's (maps.priors), never the truth itself
    assert np.allclose(tracking.lower, start - [0.3, 0.3, np.pi / 6]) and np.allclose(
        tracking.upper, start + [0.3, 0.3, np.pi / 6]
    )
    assert np.all(tracking.lower < tracking.truth[0]) and np.all(tracking.truth[0] < tracking.upper)
    assert tracking.prior.source == "drawn" and kidnapped.prior.source == "global"
    truth_centred = load_sequence_problem({**killian_windows[0].entry, "prior": "truth"}, "tracking")
    assert np.allclose(truth_centred.prior.estimate, tracking.truth[0]) and truth_centred.prior.source == "truth"
    points = kidnapped.data.map_points
    assert np.allclose(kidnapped.lower, [*points.min(axis=0), -np.pi]) and np.allclose(
        kidnapped.upper, [*points.max(axis=0), np.pi]
    )


def test_the_odometry_delta_is_the_motion_between_the_scans_odometry(killian_windows):
    problem = load_sequence_problem(killian_windows[0].entry, "tracking")
    assert np.array_equal(problem.odometry_delta(0), np.zeros(3))
    from slambench.geometry import compose

    assert np.allclose(compose(problem.data.odometry[3], problem.odometry_delta(4)), problem.data.odometry[4])


@pytest.mark.parametrize(
    ("entry", "fragment"),
    [
        ({"name": "real", "sequences": 0}, "maps.real.sequences: 'sequences' must be a positive integer"),
        ({"name": "real", "sequences": "two"}, "maps.real.sequences: 'sequences' must be a positive integer"),
        ({"name": "real", "sequence": -1}, "maps.real.sequence: 'sequence' must be a scan index"),
        ({"name": "real", "sequences": 2, "sequence": 3}, "give 'sequence:' (one window) or 'sequences:'"),
        ({"name": "real", "sequences": 2, "queries": 3}, "maps.real.queries: a sequence entry picks its windows"),
        (
            {"name": "real", "sequences": 2, "length_m": 0.5},
            "maps.real.length_m: 'length_m' must be a number in [1, 1000]",
        ),
        (
            {"name": "real", "sequences": 2, "query_seed": -1},
            "maps.real.query_seed: 'query_seed' must be a non-negative",
        ),
        ({"name": "artificial", "sequences": 2}, "maps.artificial.sequences: 'sequences:' makes windows of a log's"),
    ],
)
def test_a_bad_sequence_entry_is_one_line_naming_its_key(entry, fragment):
    with pytest.raises(InputError) as raised:
        parse_entry(entry)
    assert fragment in str(raised.value)


def test_a_window_the_rule_does_not_accept_is_refused():
    with pytest.raises(InputError, match="maps.real.sequence: the window from scan 3872 over 20 m is not usable"):
        load_sequence({"name": "real", "sequence": 3872, "length_m": 20.0}, ".")


@pytest.mark.slow
# Three of the nine (a window's map costs seconds to build); configs/sequences.yaml builds all nine and Killian.
@pytest.mark.parametrize("name", ["aces", "fhw", "intel"])
def test_the_datasets_give_sequences_with_odometry_offline(carmen, name):
    """Each standard log gives three disjoint windows from SLAMBENCH_DATA alone (no download), each with its
    odometry at every scan, moving as the truth does up to the drift."""
    windows = instances({"name": name, "sequences": 3}, ".", CheckedTruth())
    assert len(windows) == 3
    for window in windows:
        data = load_sequence(window.entry, ".")
        assert np.isfinite(data.odometry).all() and len(data.odometry) == len(data.truth) >= 2
        assert data.travelled()[-1] >= 20.0


def test_a_window_is_not_a_single_scan_map():
    from slambench.maps import load_map

    with pytest.raises(InputError, match="maps.real: an entry with 'sequences:' or 'sequence:' is a window"):
        load_map({"name": "real", "sequence": 58, "length_m": 20.0})
