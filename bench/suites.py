"""How long a suite takes to build, cold (empty disk cache) and warm (cache filled), fields included.

    .venv/bin/python bench/suites.py [--queries N]      (50)

For each suite ({name: real, queries: N} and {name: artificial, queries: N}) a fresh process builds it
twice in one new temporary SLAMBENCH_CACHE, once empty (cold) and once filled by the first (warm):
`instances(entry)` and then, for every instance, its map, its distance field (the field objective) and
its degeneracy, i.e. everything a grid's workers load before their first run. Each figure is measured
inside the child process (imports and interpreter start excluded, printed apart). The machine is shared:
the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def build(entry: dict) -> dict:
    """In this process: the suite and each instance's map, field and degeneracy; seconds taken."""
    started = time.perf_counter()
    from slambench.maps import load_map
    from slambench.maps.suites import instances
    from slambench.search.problem import Backends

    imported = time.perf_counter()
    suite = instances(entry)
    listed = time.perf_counter()
    fields_loaded = 0
    for instance in suite:
        backends = Backends.of(load_map(instance.entry), "field")
        fields_loaded += backends.objective.loaded_from_cache
    done = time.perf_counter()
    return {
        "instances": len(suite),
        "imports_s": imported - started,
        "list_s": listed - imported,
        "maps_fields_s": done - listed,
        "total_s": done - imported,
        "fields_from_cache": fields_loaded,
    }


def child(entry: dict, cache: str) -> dict:
    code = f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); from bench.suites import build; "
    code += "print(json.dumps(build(json.loads(sys.argv[1]))))"
    environment = {**os.environ, "SLAMBENCH_CACHE": cache, "PYTHONPATH": str(ROOT)}
    output = subprocess.run(
        [sys.executable, "-c", code, json.dumps(entry)], env=environment, capture_output=True, text=True, check=True
    )
    return json.loads(output.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=50)
    arguments = parser.parse_args()
    print(f"load average (1, 5, 15 min) before: {os.getloadavg()}   cores: {os.cpu_count()}")
    for name in ("real", "artificial"):
        entry = {"name": name, "queries": arguments.queries, "query_seed": 0}
        with tempfile.TemporaryDirectory(prefix="slambench-bench-suites-") as cache:
            cold = child(entry, cache)
            warm = child(entry, cache)
        for label, figures in (("cold", cold), ("warm", warm)):
            print(
                f"{name:10s} {label}: {figures['instances']} instances in {figures['total_s']:.2f} s "
                f"(list {figures['list_s']:.2f} s, maps + fields + degeneracy {figures['maps_fields_s']:.2f} s, "
                f"{figures['fields_from_cache']} fields from the cache; imports {figures['imports_s']:.2f} s apart)"
            )
    print(f"load average (1, 5, 15 min) after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
