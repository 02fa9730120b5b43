"""The analysis layer: numbers from a results folder.

Owns: loading (load), mean curves (curves), the paper's final-E table (final_error), targets, hitting times,
ERT and fixed budgets (targets), the ranking and pairwise tests (ranking), statistics (stats), the ceiling of
each kernel (ceiling), the cells of a folder under several kernels (kernel_cells), every table of the report
computed once (tables), and the paper's claims (claims).

May import: store, and the shared leaves. Nothing here draws or formats; report/ does.
"""
