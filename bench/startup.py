"""What `slambench --help` and `import slambench` cost: wall time of fresh processes, and what they import.

    .venv/bin/python bench/startup.py [--repeat N]   (10)

Prints the median, minimum and maximum wall time of N `python -m slambench.cli --help` processes, the
cumulative import time of the `slambench` package (from `python -X importtime`), and whether scipy, numba
or pandas were imported by `import slambench` or by `--help` (neither should be).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy", "numba", "pandas", "matplotlib")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    help_command = [sys.executable, "-m", "slambench.cli", "--help"]
    times = []
    for _ in range(args.repeat):
        started = time.perf_counter()
        subprocess.run(help_command, env=env, cwd=ROOT, capture_output=True, check=True)
        times.append(time.perf_counter() - started)
    print(
        f"slambench --help: median {statistics.median(times):.3f} s, min {min(times):.3f} s, "
        f"max {max(times):.3f} s over {args.repeat} runs"
    )
    trace = [sys.executable, "-X", "importtime", *help_command[1:]]
    traced = subprocess.run(trace, env=env, cwd=ROOT, capture_output=True)
    modules = {line.rsplit("|", 1)[-1].strip(): line for line in traced.stderr.decode().splitlines() if "|" in line}
    cumulative = int(modules["slambench"].split("|")[1]) if "slambench" in modules else None
    print(f"import slambench (within --help): {cumulative / 1000:.1f} ms cumulative")
    print("--help imports: " + ", ".join(f"{name} {'yes' if name in modules else 'no'}" for name in HEAVY))
    probe = f"import sys, slambench; print(' '.join(m for m in {HEAVY!r} if m in sys.modules) or 'none')"
    loaded = subprocess.run([sys.executable, "-c", probe], env=env, cwd=ROOT, capture_output=True, text=True)
    print(f"import slambench loads: {loaded.stdout.strip()}")


if __name__ == "__main__":
    main()
