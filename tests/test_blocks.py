"""The edges' file helpers (`armear_jax._blocks`)."""

import pytest

from armear_jax._blocks import replace_block, write_atomic


def test_replace_block_keeps_everything_outside_the_markers_and_refuses_ambiguity():
    """Kills: the markers dropped, text after the end marker lost, a second block silently ignored."""
    text = "title\n<!-- a -->\nold\n<!-- /a -->\ntail\n"
    assert replace_block(text, "<!-- a -->", "<!-- /a -->", "new") == "title\n<!-- a -->\nnew\n<!-- /a -->\ntail\n"
    assert replace_block("no markers", "<!-- a -->", "<!-- /a -->", "new") is None
    with pytest.raises(ValueError, match="expected one"):
        replace_block(text + text, "<!-- a -->", "<!-- /a -->", "new")
    with pytest.raises(ValueError, match="expected one"):
        replace_block("<!-- /a -->\n<!-- a -->", "<!-- a -->", "<!-- /a -->", "new")


def test_write_atomic_leaves_no_temporary_and_reports_a_change(tmp_path):
    """Kills: the temporary file left behind, an unchanged file rewritten (its time stamp moved)."""
    path = tmp_path / "README.md"
    assert write_atomic(path, "one") and path.read_text() == "one"
    assert not write_atomic(path, "one")
    assert write_atomic(path, "two") and path.read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md"]
