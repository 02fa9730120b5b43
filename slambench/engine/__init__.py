"""The engine layer: a grid into a results folder.

Owns: the grid file and the run specs (config, sweeps), the generation loop (loop), one run as a pure function
(one_run), the certified optimum of an instance (optimum: bnb run to completion, so it sits above the
algorithms), the executors (in-process, pool, Dask), progress display, `slambench status` (status) and
run_grid (runner).

May import: algorithms, search, maps, store, and the shared leaves.
"""
