"""The report layer: what a person reads.

Owns: figures (plots: curves and box plots; ecdf; poses; ceiling: each kernel's ceiling; maps: a map and its
suite drawn; sensitivity: a tuned method's parameter importances and sweeps, from the files `slambench tune`
writes), what they share (style: colours, order, saving), the Markdown report (markdown; its ceiling section's
rows: ceiling_tables), the files `slambench report` writes (summary), the HTML page (html_page) and the
IOHprofiler export (ioh).

May import: analysis, answers (the truth check's bounds it counts refusals with, and the instance check that
draws a checked suite's own instances), search and maps (a map drawn with its search box and degeneracy), store,
and the shared leaves.
"""
