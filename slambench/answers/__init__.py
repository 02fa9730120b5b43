"""The answer key of a benchmark instance: what a run is scored against, apart from how runs are made.

- `answers.optimum`: the certified global optimum E* of a problem (bnb run to completion) and its disk cache;
- `answers.truth`: the check of a log's pose against its data (the reference pose, its offset, the rule that
  refuses an instance and the instance check a `truth: checked` suite is built with);
- `answers.outcomes`: a run's outcome given E* (solved, optimum-elsewhere, not-converged).

The engine fills the run rows with them and the report counts with them, so both import this layer; the maps
layer builds suites and takes the instance check as an argument (it never imports this layer).

May import: algorithms, search, maps, store.
"""
