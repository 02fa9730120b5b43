"""The search layer: what an algorithm sees.

Owns: the objective E and its backends (objective: exact KD-tree; field: the precomputed distance field, laid
out in field_layout, built in field_build, read by field_energy), the bound grids of the branch and bound
(bound_grids) and the exact nearest-point searches through them (nearest), csm's probability grid and its
precomputation stack (probability_grid), the Problem (problem: map, scan, boxes, truth) and the scan's
degeneracy (degeneracy).

May import: maps, store, and the shared leaves (slambench.geometry, slambench.errors).
"""
