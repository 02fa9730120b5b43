"""The machine in every run row: CPU model, cores and a calibration measured once per process (engine.machine)."""

from __future__ import annotations

import os

import pytest

from slambench.engine import machine
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.store.schema import MACHINE_COLUMNS, RUN_SCHEMA, TIMING_COLUMNS


def test_the_cpu_model_is_read_from_cpuinfo_and_falls_back_to_the_platform(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: X\nmodel name\t: Some   CPU @ 2.0GHz\n\nprocessor\t: 1\n")
    assert machine.cpu_model(cpuinfo) == "Some CPU @ 2.0GHz"
    assert machine.cpu_model(tmp_path / "absent")  # the platform's word, or "unknown": never empty


def test_the_reference_workload_is_fixed_for_good():
    # A calibration compares machines only if every version of slambench times the same work: its E is pinned.
    assert machine.reference_workload() == pytest.approx(398224.96265600633, rel=1e-12)


def test_rows_name_the_machine_and_its_calibration_measured_once_per_process(make_grid, doubles, monkeypatch):
    calls = []
    monkeypatch.setattr(machine, "calibrate", lambda: calls.append(1) or 0.123)
    machine.this_machine.cache_clear()
    try:
        specs = expand(load_grid(make_grid(problems=["local"], algorithms=["engine-walk"], generations=2)))
        rows = [run_one(spec).run for spec in specs]
    finally:
        machine.this_machine.cache_clear()  # the next test measures the real machine again
    assert len(rows) == 2 and len(calls) == 1
    for row in rows:
        assert row["machine_cpu"] == machine.cpu_model() and row["machine_cores"] == os.cpu_count()
        assert row["machine_calibration_s"] == 0.123
    assert set(MACHINE_COLUMNS) <= set(RUN_SCHEMA.names) and set(MACHINE_COLUMNS) <= set(TIMING_COLUMNS)


def test_the_calibration_is_a_positive_time_of_the_reference_workload():
    assert 0.0 < machine.calibrate() < 60.0
