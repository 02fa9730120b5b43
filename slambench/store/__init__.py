"""The store layer: the results folder's format, and nothing of the science.

Owns: the Parquet schemas and the folder's names (schema), atomic writes (atomic), the run files and the grid
file (run_files), the one-writer lock (lock), and the content-addressed disk cache of derived arrays (cache).

May import: nothing of slambench but errors and the package's version. Every other layer may import it.
"""
