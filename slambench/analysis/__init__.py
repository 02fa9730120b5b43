"""The analysis layer: numbers from a results folder.

Owns: loading (load), mean curves (curves), the paper's final-E table (final_error), targets, hitting times,
ERT and fixed budgets (targets), the ranking and pairwise tests (ranking), statistics (stats), every table of
the report computed once (tables), and the paper's claims (claims).

May import: store, and the shared leaves. Nothing here draws or formats; report/ does.
"""
