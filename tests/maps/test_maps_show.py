"""`draw_map` writes a PNG of map, scan at the truth, the pose and both boxes."""

from __future__ import annotations

from slambench.report.maps import draw_map


def test_draw_map_writes_a_png(tmp_path):
    written = draw_map("artificial", tmp_path / "sub" / "artificial.png")
    assert written == tmp_path / "sub" / "artificial.png"
    assert written.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert written.stat().st_size > 20_000  # a real picture, not an empty canvas
