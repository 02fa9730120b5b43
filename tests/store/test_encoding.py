"""The Parquet encoding of a run (store.encoding): tables assembled from buffers read back as the values given."""

from __future__ import annotations

import io
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from slambench.store import encoding, schema

CELL = {"run_id": "r", "map": "m", "problem": "global", "algorithm": "a", "seed": 9}


def no_generations():
    return encoding.generations_table(CELL, {name: [] for name in schema.GENERATION_SCHEMA.names if name not in CELL})


def run_row(**overrides):
    row = {field.name: None for field in schema.RUN_SCHEMA}
    row.update(run_id="0123456789abcdef", name="grid", map="wall – ü", problem="local", algorithm="pso")
    row.update(algorithm_name="pso", seed=3, params='{"w":0.5}', objective="field", population=30, generations=130)
    row.update(generations_run=0, status="failed", message="", success=False, evaluations=0, elapsed_s=0.25)
    row.update(slambench_version="1", python_version="3", numpy_version="2")
    row.update(created_at=datetime(2024, 5, 6, 7, 8, 9, 123456, tzinfo=UTC))
    row.update(overrides)
    return row


def read(data: bytes):
    return pq.read_table(io.BytesIO(data)).to_pylist()


def test_a_run_row_with_nulls_unicode_and_a_timestamp_reads_back_equal():
    for row in (run_row(), run_row(status="ok", best_error=1.5, x=-0.0, success=True, message="é\n")):
        encoded = encoding.encode_run(row, no_generations())
        assert encoded.generations is None
        assert read(encoded.run) == [row]
        assert pq.read_schema(io.BytesIO(encoded.run)) == schema.RUN_SCHEMA


def test_generations_repeat_the_cell_columns():
    cell = CELL
    names = [name for name in schema.GENERATION_SCHEMA.names if name not in cell]
    columns = {name: [index + 0.5 * generation for generation in range(3)] for index, name in enumerate(names)}
    columns["generation"], columns["evaluations"] = [1, 2, 3], [30, 60, 90]
    table = encoding.generations_table(cell, columns)
    rows = read(encoding.encode_run(run_row(), table).generations)
    assert [row["generation"] for row in rows] == [1, 2, 3] and all(row.items() >= cell.items() for row in rows)
    assert [row["best_alpha"] for row in rows] == columns["best_alpha"]


def test_a_row_that_misses_a_column_is_refused():
    row = run_row()
    del row["seed"]
    with pytest.raises(ValueError, match=r"missing \['seed'\]"):
        encoding.run_table(row)


def test_encoding_and_writing_do_not_import_pandas(tmp_path):
    code = (
        "import sys\n"
        "from slambench.store import encoding\n"
        "from slambench.store.folder import ResultsFolder\n"
        "from test_encoding import no_generations, run_row\n"
        f"ResultsFolder({str(tmp_path)!r}).add_run(encoding.encode_run(run_row(), no_generations()))\n"
        "assert 'pandas' not in sys.modules, 'pandas was imported'\n"
    )
    here = Path(__file__).parent
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=here)
    assert completed.returncode == 0, completed.stderr
    assert read((tmp_path / schema.PENDING_DIR / schema.RUNS_DIR / "0123456789abcdef.parquet").read_bytes()) == [
        run_row()
    ]
