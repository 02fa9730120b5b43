"""The problem kinds a grid may name: single-scan (`local`, `global`) and sequential (`tracking`, `kidnapped`).

Named here, in the engine's vocabulary, so that a grid's models and one run's dispatch agree without loading the
search layer (listing a grid's run ids must stay cheap).
"""

from __future__ import annotations

SINGLE_SCAN_KINDS = ("local", "global")
SEQUENCE_KINDS = ("tracking", "kidnapped")
PROBLEM_KINDS = SINGLE_SCAN_KINDS + SEQUENCE_KINDS
