"""The report layer: what a person reads.

Owns: figures (plots: curves and box plots; ecdf; poses; maps: a map and its suite drawn), what they share
(style: colours, order, saving), the Markdown report (markdown), the files `slambench report` writes
(summary), the HTML page (html_page) and the IOHprofiler export (ioh).

May import: analysis, search and maps (a map drawn with its search box and degeneracy), store, and the shared
leaves.
"""
