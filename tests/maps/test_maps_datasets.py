"""The standard datasets built in: the registry against the files, gzip logs, datasets as maps, local and fetched."""

from __future__ import annotations

import functools
import gzip
import hashlib
import http.server
import re
import shutil
import threading

import numpy as np
import pytest
import yaml
from support.carmen_logs import lap_poses, write_log
from typer.testing import CliRunner

from slambench.cli import app
from slambench.errors import InputError
from slambench.maps import datasets, load_map, parse_entry
from slambench.maps.suites import capacity, instances

runner = CliRunner()


def test_the_registry_names_the_nine_files_with_their_hashes_sizes_and_scans(carmen):
    sums = dict(reversed(line.split()) for line in (carmen / "SHA256SUMS").read_text().splitlines() if line.strip())
    assert {entry.filename: entry.sha256 for entry in datasets.DATASETS.values()} == sums
    readme = (carmen / "README.md").read_text()
    assert datasets.COMMIT in readme and datasets.REPOSITORY in readme
    for entry in datasets.DATASETS.values():
        path = carmen / entry.filename
        assert entry.size == path.stat().st_size
        assert hashlib.sha256(path.read_bytes()).hexdigest() == entry.sha256
        text = gzip.decompress(path.read_bytes()).decode()
        assert entry.flaser == sum(line.startswith("FLASER ") for line in text.splitlines())
        assert f"| {entry.filename} | {entry.building} | {entry.flaser} |" in readme
        assert entry.url.endswith(f"/{datasets.COMMIT}/data/carmen/{entry.filename}")


def test_a_gzip_log_is_read_by_its_content_whatever_its_name(tmp_path):
    plain = write_log(tmp_path, lap_poses())
    packed = tmp_path / "ring-compressed.log"  # no .gz: the magic bytes tell
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    entry = {"name": "ring", "scan": 30, "frame": "log"}
    expected, found = load_map({**entry, "log": str(plain)}), load_map({**entry, "log": str(packed)})
    np.testing.assert_array_equal(found.map_points, expected.map_points)
    np.testing.assert_array_equal(found.scan_points, expected.scan_points)
    np.testing.assert_array_equal(found.truth, expected.truth)
    suite = {"name": "ring", "queries": 3}
    assert [i.id for i in instances({**suite, "log": str(packed)})] == [
        i.id for i in instances({**suite, "log": str(plain)})
    ]
    broken = tmp_path / "broken.log.gz"
    broken.write_bytes(packed.read_bytes()[:200])
    with pytest.raises(InputError, match=r"broken.log.gz: cannot read the file \(EOFError\)"):
        load_map({**entry, "log": str(broken)})


def test_a_distributed_log_gz_reads_as_a_log_entry(carmen):
    data = load_map({"name": "aces", "log": str(carmen / "aces-corrected.log.gz"), "scan": 100})
    assert len(data.map_points) > 200 and len(data.scan_points) >= 60
    assert "aces-corrected.log.gz, scan 100" in data.description


def test_a_dataset_is_a_built_in_map_with_the_instances_of_its_log(carmen):
    log = str(carmen / "intel-corrected.log.gz")
    suite = instances({"name": "intel", "queries": 4, "query_seed": 2})
    assert suite == instances({"name": "intel", "queries": 4, "query_seed": 2})
    as_log = instances({"name": "intel", "log": log, "queries": 4, "query_seed": 2})
    assert [i.id for i in suite] == [i.id for i in as_log]
    for instance in suite:
        # The instance entry names no file: its runs do not depend on where the data lives.
        assert instance.entry == {"name": "intel", "scan": instance.entry["scan"], "holdout": "pass"}
    first = load_map(suite[0].entry)
    same = load_map(as_log[0].entry)
    np.testing.assert_array_equal(first.map_points, same.map_points)
    np.testing.assert_array_equal(first.truth, same.truth)
    assert first.name == "intel"
    # real's options work on a dataset.
    wide = load_map({"name": "intel", "scan": suite[0].entry["scan"], "region": 30.0, "frame": "log"})
    assert len(wide.map_points) > len(first.map_points)
    assert parse_entry("intel").source_version.endswith(datasets.DATASETS["intel"].sha256[:16])


def test_dataset_entries_refuse_what_they_cannot_use(carmen):
    with pytest.raises(InputError, match="maps.intel: the dataset 'intel' needs 'scan:'"):
        load_map({"name": "intel"})
    with pytest.raises(InputError, match="maps.intel: unknown option\\(s\\) file"):
        load_map({"name": "intel", "file": "x.g2o", "scan": 3})
    with pytest.raises(InputError, match="maps.intel.queries: asked for 500 queries, but the rule finds only"):
        instances({"name": "intel", "queries": 500})


def test_a_file_with_another_hash_is_not_the_dataset(tmp_path, monkeypatch, carmen):
    shutil.copy(carmen / "aces-corrected.log.gz", tmp_path / "intel-corrected.log.gz")
    monkeypatch.setenv("SLAMBENCH_DATA", str(tmp_path))
    with pytest.raises(InputError, match=r"intel-corrected.log.gz: sha256 5434d4438416\.\.\. is not the registered"):
        load_map({"name": "intel", "scan": 10})


def test_a_dataset_neither_local_nor_downloadable_is_one_line_exit_2(tmp_path, monkeypatch):
    monkeypatch.setenv("SLAMBENCH_DATA", str(tmp_path))
    monkeypatch.setattr(datasets, "BASE_URL", "http://127.0.0.1:9/nowhere/")  # the discard port: refused
    url = "http://127.0.0.1:9/nowhere/fhw-corrected.log.gz"
    result = runner.invoke(app, ["data", "fetch", "fhw"])
    assert result.exit_code == 2
    expected = (
        f"slambench: error: maps.fhw: dataset 'fhw' is not local and cannot be downloaded from {url} "
        "(ConnectionError); put fhw-corrected.log.gz in a folder and name it with SLAMBENCH_DATA=DIR\n"
    )
    assert result.stderr == expected
    grid = tmp_path / "grid.yaml"
    grid.write_text(yaml.safe_dump(_tiny_grid({"name": "fhw", "queries": 2})))
    result = runner.invoke(app, ["run", str(grid), "--out", str(tmp_path / "out"), "--workers", "1"])
    assert result.exit_code == 2 and url in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()
    unknown = runner.invoke(app, ["data", "fetch", "nope"])
    assert unknown.exit_code == 2 and unknown.stderr.startswith("slambench: error: unknown dataset 'nope'; registered")


class _Counting(http.server.SimpleHTTPRequestHandler):
    requests: list[str] = []

    def do_GET(self):  # noqa: N802 - http.server's name
        type(self).requests.append(self.path)
        super().do_GET()

    def log_message(self, *args):
        pass


@pytest.fixture
def server(tmp_path):
    """A local HTTP server of tmp_path/served: the only kind of download a test makes."""
    served = tmp_path / "served"
    served.mkdir()
    _Counting.requests = []
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Counting, directory=str(served)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield served, f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    httpd.server_close()


def test_fetch_downloads_once_checks_the_hash_and_keeps_nothing_wrong(server, monkeypatch, carmen):
    served, url = server
    monkeypatch.delenv("SLAMBENCH_DATA")
    monkeypatch.setattr(datasets, "BASE_URL", url)
    shutil.copy(carmen / "aces-corrected.log.gz", served / "aces-corrected.log.gz")
    assert datasets.local_path("aces") is None
    result = runner.invoke(app, ["data", "fetch", "aces"])
    assert result.exit_code == 0, result.output
    fetched = datasets.download_folder() / "aces-corrected.log.gz"
    assert result.stdout == f"aces: {fetched}\n"
    assert fetched.read_bytes() == (carmen / "aces-corrected.log.gz").read_bytes()
    assert datasets.local_path("aces") == fetched
    assert runner.invoke(app, ["data", "fetch", "aces"]).exit_code == 0
    assert _Counting.requests == ["/aces-corrected.log.gz"]  # the second fetch found it local
    # A served file that is not the registered one is refused and not kept.
    shutil.copy(carmen / "aces-corrected.log.gz", served / "csail-corrected.log.gz")
    result = runner.invoke(app, ["data", "fetch", "csail"])
    assert result.exit_code == 2 and "(its sha256 is not the registered one)" in result.stderr
    assert not (datasets.download_folder() / "csail-corrected.log.gz").exists()
    # The downloaded file serves a map without SLAMBENCH_DATA.
    assert load_map({"name": "aces", "scan": 100}).name == "aces"


def test_data_list_names_the_nine_datasets_and_where_they_are(tmp_path, monkeypatch, carmen):
    folder = tmp_path / "some"
    folder.mkdir()
    shutil.copy(carmen / "csail-corrected.log.gz", folder)
    monkeypatch.setenv("SLAMBENCH_DATA", str(folder))
    result = runner.invoke(app, ["data", "list"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert [line.split()[0] for line in lines] == list(datasets.DATASETS)
    assert all(line.endswith("not local") for line in lines if not line.startswith("csail "))
    csail = next(line for line in lines if line.startswith("csail "))
    assert re.search(r"MIT CSAIL building +0\.22 MB +406 scans +local: .*csail-corrected\.log\.gz$", csail)
    fetched = runner.invoke(app, ["data", "fetch", "csail"])
    assert fetched.exit_code == 0 and fetched.stdout == f"csail: {folder / 'csail-corrected.log.gz'}\n"


def test_maps_lists_a_local_datasets_suite_size_and_the_others_as_not_local(tmp_path, monkeypatch, carmen):
    folder = tmp_path / "some"
    folder.mkdir()
    shutil.copy(carmen / "freiburg-101-corrected.log.gz", folder)
    monkeypatch.setenv("SLAMBENCH_DATA", str(folder))
    largest = capacity({"name": "freiburg-101"})
    asked: list[str] = []

    def counted(entry, *args):
        asked.append(entry["name"])
        return None if entry["name"] == "artificial" else capacity(entry) if entry["name"] != "real" else 91

    monkeypatch.setattr("slambench.maps.suites.capacity", counted)  # real's own size is tested elsewhere
    result = runner.invoke(app, ["maps"])
    assert result.exit_code == 0, result.output
    assert "University of Freiburg, building 101 (freiburg-101-corrected.log.gz, 292 FLASER scans)" in result.stdout
    assert f"suite {{name: freiburg-101, queries: N, query_seed: S}}: N up to {largest} (usable" in result.stdout
    assert "suite {name: intel, queries: N, query_seed: S}: not local (`slambench data fetch intel`" in result.stdout
    assert sorted(asked) == ["artificial", "freiburg-101", "real"]  # nothing is downloaded to be listed
    # The size is exact: that many instances can be drawn, one more cannot.
    assert len(instances({"name": "freiburg-101", "queries": largest})) == largest
    with pytest.raises(InputError, match=f"asked for {largest + 1} queries, but the rule finds only {largest}"):
        instances({"name": "freiburg-101", "queries": largest + 1})


def _tiny_grid(entry: dict) -> dict:
    return {
        "name": "tiny",
        "seeds": 1,
        "generations": 2,
        "population": 6,
        "objective": "field",
        "maps": [entry],
        "problems": ["local"],
        "algorithms": ["icp", "pso"],
    }


@pytest.mark.slow
def test_a_dataset_suite_runs_offline_through_slambench_run(tmp_path, carmen):
    grid = tmp_path / "grid.yaml"
    grid.write_text(yaml.safe_dump(_tiny_grid({"name": "intel", "queries": 4})))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(grid), "--out", str(out), "--workers", "1", "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().endswith("8 runs done, 0 skipped (already stored), 0 failed of 8"), result.stdout


def test_log_truth_checks_every_candidate_of_a_dataset_and_counts_the_refused_one(carmen, monkeypatch):
    # What `slambench maps --truth` lists: a refused candidate is counted, not skipped as a dataset's default
    # checked suite skips it. The rule's capacity is cut to 4 and the check refuses the first candidate by its
    # offset (the real offset plus 0.35 m), so that 4 solves make the test.
    import dataclasses

    from slambench.answers import truth
    from slambench.maps import suites

    monkeypatch.setattr(suites, "capacity", lambda entry, base_dir=".": 4)
    monkeypatch.setattr(truth, "capacity", suites.capacity, raising=False)  # where truth imports it by name
    first = suites.instances({"name": "aces", "queries": 4, "truth": "log"})[0].entry["scan"]
    real_check = truth.check_instance

    def check(entry, base_dir="."):
        found = real_check(entry, base_dir)
        return dataclasses.replace(found, offset_m=found.offset_m + 0.35) if entry["scan"] == first else found

    monkeypatch.setattr(truth, "check_instance", check)
    found = truth.log_truth({"name": "aces"})
    assert (found.checked, found.refused) == (4, 1)
