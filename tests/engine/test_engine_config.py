"""Grid loading and expansion: defaults, order, stable content-hash ids, seeding from the run's identity."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.engine import write_room

from slambench.engine.grid import Grid
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.errors import InputError

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_expansion_is_map_problem_algorithm_seed(make_grid, doubles):
    grid = load_grid(make_grid(seeds=[5, 7]))
    specs = expand(grid)
    cells = [(s.map_label, s.problem, s.label, s.seed) for s in specs]
    assert cells == [
        ("room", problem, label, seed)
        for problem in ("local", "global")
        for label in ("engine-walk", "walk-slow")
        for seed in (5, 7)
    ]
    assert len({s.run_id for s in specs}) == len(specs)
    assert all(len(s.run_id) == 16 and int(s.run_id, 16) >= 0 for s in specs)


def test_defaults_and_resolution(make_grid, doubles, room):
    grid = load_grid(make_grid(seeds=3, objective="field", success={"rotation_deg": 1.0}))
    assert grid.seeds == [0, 1, 2]
    assert grid.success.translation_m == 0.2 and grid.success.rotation_deg == 1.0
    assert grid.algorithms[0].label == "engine-walk" and grid.algorithms[0].params == {}
    assert grid.maps[0]["map"] == str((room / "room.txt").resolve())  # relative to the grid file
    resolved = grid.resolved()
    assert resolved["seeds"] == [0, 1, 2] and resolved["algorithms"][1]["label"] == "walk-slow"


def test_run_ids_are_stable_across_folders_and_loads(make_grid, doubles, tmp_path_factory):
    first = expand(load_grid(make_grid()))
    assert [s.run_id for s in first] == [s.run_id for s in expand(load_grid(make_grid()))]
    # The same files elsewhere (another machine, another checkout): same ids, though the paths differ.
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    write_room(elsewhere)
    shutil.copy(make_grid(), elsewhere / "grid.yaml")
    moved = expand(load_grid(elsewhere / "grid.yaml"))
    assert moved[0].map_entry["map"] != first[0].map_entry["map"]
    assert [s.run_id for s in moved] == [s.run_id for s in first]


def test_ids_change_with_content_and_streams_with_computation(make_grid, doubles, room):
    base = expand(load_grid(make_grid()))[0]

    def first_spec(**overrides):
        return expand(load_grid(make_grid(**overrides)))[0]

    params = first_spec(algorithms=[{"name": "engine-walk", "params": {"delay_s": 0.001}}])
    relabelled = first_spec(algorithms=[{"name": "engine-walk", "label": "walk"}])
    longer = first_spec(generations=9)
    stricter = first_spec(success={"translation_m": 0.1})
    renamed = first_spec(name="other")
    defaults_written_out = first_spec(algorithms=[{"name": "engine-walk", "params": {"delay_s": 0.0}}])
    for changed in (params, relabelled, longer, stricter):
        assert changed.run_id != base.run_id
    assert renamed.run_id == base.run_id  # the grid's name is not part of a run's identity
    # The defaults written out are the same run as `{}`: same id, same stream.
    assert (defaults_written_out.run_id, defaults_written_out.stream_key) == (base.run_id, base.stream_key)
    # Label, thresholds and length do not change the computation, so not its random stream.
    assert relabelled.stream_key == longer.stream_key == stricter.stream_key == base.stream_key
    assert params.stream_key != base.stream_key
    # Editing the map file changes the identity of every run on it.
    (room / "room.txt").write_text((room / "room.txt").read_text() + "20.0, 20.0\n")
    assert first_spec().run_id != base.run_id


def test_rng_is_derived_from_seed_and_identity(make_grid, doubles):
    specs = expand(load_grid(make_grid(seeds=2)))
    draws = [s.rng().random(4) for s in specs]
    assert np.array_equal(draws[0], specs[0].rng().random(4))  # reproducible
    assert len({d.tobytes() for d in draws}) == len(specs)  # distinct across seeds and cells


def test_grid_name_is_a_folder_name(make_grid, doubles):
    with pytest.raises(InputError, match="name"):
        load_grid(make_grid(name="../escape"))


@pytest.mark.parametrize(
    ("config", "runs", "problems"),
    [("paper", 200, ["local", "global"]), ("local", 100, ["local"]), ("global", 100, ["global"]), ("smoke", 12, None)],
)
def test_the_shipped_grids_load(config, runs, problems):
    grid = load_grid(Path(__file__).resolve().parents[2] / "configs" / f"{config}.yaml")
    assert grid.name == config and len(expand(grid)) == runs
    if problems is not None:
        assert grid.problems == problems and [m["name"] for m in grid.maps] == ["artificial", "real"]
        assert [a.name for a in grid.algorithms] == ["icp", "sga", "pso", "qiga", "gaqpr"]
        assert (len(grid.seeds), grid.generations, grid.population) == (10, 130, 30)


def test_a_budget_sets_the_generations_and_its_grid_file_loads_again(make_grid, doubles, room):
    grid = load_grid(make_grid(generations=None, budget=90, population=10, seeds=1))
    assert grid.generations == 9  # 90 / 10
    assert all(spec.budget == 90 and spec.generations == 9 for spec in expand(grid))
    stored = room / "stored.yaml"
    stored.write_text(grid.to_yaml())
    again = load_grid(stored)
    assert (again.budget, again.generations) == (90, 9)
    assert [s.run_id for s in expand(again)] == [s.run_id for s in expand(grid)]


def test_a_budget_changes_the_run_ids_and_streams_and_generations_alone_keep_them(make_grid, doubles):
    by_generations = expand(load_grid(make_grid(generations=10, population=10, seeds=1)))
    by_budget = expand(load_grid(make_grid(generations=None, budget=100, population=10, seeds=1)))
    assert {s.run_id for s in by_generations}.isdisjoint(s.run_id for s in by_budget)
    assert {s.stream_key for s in by_generations}.isdisjoint(s.stream_key for s in by_budget)


def test_a_budget_that_is_not_whole_populations_is_refused_in_one_line(make_grid, doubles):
    with pytest.raises(InputError) as caught:
        load_grid(make_grid(generations=None, budget=100, population=30, seeds=1))
    message = str(caught.value)
    assert caught.value.key == "budget" and "\n" not in message
    assert "budget 100 is not a multiple of the population 30" in message and "give 90 or 120" in message


def _names_a_dataset(config: str) -> bool:
    from slambench.maps.datasets import DATASETS

    entries = yaml.safe_load((CONFIGS / config).read_text())["maps"]
    return any((entry if isinstance(entry, str) else entry.get("name")) in DATASETS for entry in entries)


@pytest.mark.parametrize("config", sorted(p.name for p in CONFIGS.glob("*.yaml")))
def test_every_shipped_grid_has_a_budget_of_whole_populations(config, doubles):
    if _names_a_dataset(config):
        # Loading it would fetch the nine logs and check every candidate's truth (minutes): its model and
        # budget are checked here; the datasets' suites are tested in tests/maps, and `make buildings` loads it whole.
        data = yaml.safe_load((CONFIGS / config).read_text())
        grid = Grid.model_validate(data)
    else:
        grid = load_grid(CONFIGS / config)  # the refusal above never fires on a shipped grid
    assert grid.budget is None or grid.budget % grid.population == 0


@pytest.mark.parametrize(
    ("overrides", "key"),
    [({"generations": None}, "generations"), ({"generations": 5, "budget": 50}, "budget")],
)
def test_generations_or_budget_exactly_one(make_grid, doubles, overrides, key):
    with pytest.raises(InputError, match=key) as caught:
        load_grid(make_grid(**overrides))
    assert caught.value.key == key


def test_an_algorithms_own_seeds_replace_the_grids(make_grid, doubles):
    algorithms = ["engine-walk", {"name": "engine-walk", "label": "once", "params": {"delay_s": 0.001}, "seeds": [3]}]
    specs = expand(load_grid(make_grid(seeds=4, algorithms=algorithms)))
    seeds = {label: sorted({s.seed for s in specs if s.label == label}) for label in ("engine-walk", "once")}
    assert seeds == {"engine-walk": [0, 1, 2, 3], "once": [3]}
