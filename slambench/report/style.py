"""What every figure shares: one fixed colour and order per algorithm label, and how a figure is saved."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from matplotlib import rc_context
from matplotlib.figure import Figure

from slambench.store.atomic import atomic_path

DPI = 150  # PNG pixels = size in inches x DPI: 1200 x 720 for curves, 1500 x 720 for box plots

# The paper's five algorithms and the built-in reference methods keep fixed, distinct colours (a benchmark
# figure shows them all at once); other labels get one from FALLBACK_COLORS chosen by a hash of the label
# (hashlib, not Python's salted hash()), so a label has the same colour in every figure and every process.
PAPER_COLORS = {"icp": "#000000", "sga": "#1f77b4", "pso": "#2ca02c", "qiga": "#d62728", "gaqpr": "#9467bd"}
REFERENCE_COLORS = {
    "bnb": "#8c564b",
    "hybrid": "#e377c2",
    "multistart-icp": "#17becf",
    "cmaes": "#ff7f0e",
    "de": "#bcbd22",
    "random": "#7f7f7f",
}
# The field's own localisers, each a colour of its own, distinct from the above and the fallbacks.
FIELD_COLORS = {
    "csm": "#393b79",
    "plicp": "#637939",
    "mcl": "#8c6d31",
    "open3d-ransac": "#843c39",
    "open3d-fgr": "#7b4173",
    "gicp": "#3182bd",
    "vgicp": "#6baed6",
    "karto": "#e6550d",
    "amcl": "#31a354",
}
# The sequential methods, and the labels configs/sequences.yaml gives its composites and its second mcl-seq.
SEQUENTIAL_COLORS = {
    "mcl-seq": "#bd9e39",
    "mcl-seq-a02": "#e7ba52",
    "amcl-seq": "#74c476",
    "relocalise-track": "#636363",
    "bnb-plicp": "#ad494a",
    "csm-csm": "#5254a3",
    "pso-icp": "#a55194",
}
KNOWN_COLORS = {**PAPER_COLORS, **REFERENCE_COLORS, **FIELD_COLORS, **SEQUENTIAL_COLORS}
FALLBACK_COLORS = ("#aec7e8", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5", "#ffbb78")
KNOWN_ORDER = tuple(PAPER_COLORS)


def algorithm_color(label: str) -> str:
    if label in KNOWN_COLORS:
        return KNOWN_COLORS[label]
    digest = hashlib.sha256(label.encode("utf-8")).digest()
    return FALLBACK_COLORS[int.from_bytes(digest[:4], "big") % len(FALLBACK_COLORS)]


def algorithm_order(labels) -> list[str]:
    """The paper's algorithms in the paper's order, then any other labels alphabetically."""
    labels = set(labels)
    return [label for label in KNOWN_ORDER if label in labels] + sorted(labels - set(KNOWN_ORDER))


def save_figure(figure: Figure, path: Path) -> Path:
    """Save through a temporary file and os.replace; no timestamps in SVG/PDF, so the same folder gives the
    same bytes."""
    fmt = path.suffix.lstrip(".")
    metadata = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    # A fixed salt for the SVG element ids (random by default), for the same reason.
    with atomic_path(path) as temporary, rc_context({"svg.hashsalt": "slambench"}):
        figure.savefig(temporary, format=fmt, dpi=DPI, metadata=metadata)
    return path


def file_slug(name: str) -> str:
    # Map entries and labels may hold characters that are not safe in file names.
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name))
