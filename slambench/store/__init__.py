"""The store layer: the results folder's format, and nothing of the science.

Owns: the folder behind one object (folder.ResultsFolder), the Parquet schemas and the folder's names (schema),
a run's encoding (encoding), segment files (segments), tidying after a kill (repair), the layouts of earlier
versions (legacy), the one-writer lock (lock), atomic writes (atomic), the target columns and the first hitting
times they hold (targets, hitting), and the content-addressed disk cache of derived arrays (cache).

May import: nothing of slambench but errors and the package's version. Every other layer may import it.
"""
