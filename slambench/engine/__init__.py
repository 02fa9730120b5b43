"""The engine layer: a grid into a results folder.

Owns: the grid file and the run specs (config, sweeps), the generation loop (loop), one run as a pure function
(one_run, which fills the rows' optimum, outcome and truth-offset columns from the answers layer), the executors
(in-process, pool, Dask), progress display, `slambench status` (status) and run_grid (runner).

May import: answers, algorithms, search, maps, store, and the shared leaves.
"""
