"""The benchmark tables of the READMEs are what `benchmarks.tables` writes from `benchmarks/results/*.json`.

Text only: nothing here times anything (speed lives in `benchmarks/`).
"""

from __future__ import annotations

import json

import pytest

from benchmarks import tables as T

PROVENANCE = {
    "commit": "0123456789abcdef0123456789abcdef01234567+dirty", "dirty_files": ["benchmarks/bench_core.py"],
    "device": {"cpu": "Test CPU 9000", "cores": 2, "backend": "cpu", "accelerator": None},
    "versions": {"python": "3.12.0", "jax": "0.0.1", "numpy": "9.9.9"},
    "command": "python -m benchmarks.bench_core --json x.json", "date": "2000-01-01",
}


def test_readme_tables_are_generated_from_their_json():
    """Every block of README.md and benchmarks/README.md equals its rendering; fix: `python -m benchmarks.tables`."""
    assert T.stale() == [], "README tables differ from benchmarks/results/*.json; run `python -m benchmarks.tables`"


def test_every_block_has_its_results_file():
    """Except a block marked `pending` (not yet measured), which must say how to measure it and be unmarked once
    its file is kept."""
    missing = [f"{name}: {f}" for name, spec in T.BLOCKS.items() for f in spec.files
               if not spec.pending and not (T.RESULTS / f).is_file()]
    assert missing == []
    kept = [name for name, spec in T.BLOCKS.items() if spec.pending and any((T.RESULTS / f).is_file()
                                                                             for f in spec.files)]
    assert kept == [], "results kept for blocks still marked pending: set pending=False in benchmarks/tables.py"
    assert all(spec.to_measure for spec in T.BLOCKS.values() if spec.pending)


def test_renderer_on_a_tiny_json(tmp_path):
    """Peer 10 ms, ours 2 ms: the ratio column says 5.00x (ours faster), never 0.20x; the block names the commit
    and the device; the stored ratio is not what the column shows (it is computed from the two times)."""
    rows = [{"task": "MVDR weights", "measured": "SCMs [257, 16, 16] x 2", "table": "mvdr", "ours_s": 0.002,
             "peer": "loop reference", "peer_s": 0.010, "ratio": 0.2, "compile_s": 1.25},
            {"task": "the two SCMs alone", "measured": "[257, 16, T]", "table": "mvdr", "ours_s": 0.030,
             "peer": "BLAS", "peer_s": 0.015, "ratio": 0.5}]
    (tmp_path / "core_cpu.json").write_text(json.dumps({"benchmark": "core", **PROVENANCE, "rows": rows}))
    block = T.render("core-cpu", tmp_path)
    lines = block.splitlines()
    assert lines[0].startswith("Measured on **Test CPU 9000, 2 cores (cpu)**; jax 0.0.1, numpy 9.9.9; commit "
                               "`0123456+dirty` (uncommitted changes in `benchmarks/`); 2000-01-01;")
    assert "| MVDR weights | loop reference | 10.0 ms | 2.00 ms | **5.00x** | 1.2 s |  |" in lines
    assert "| the two SCMs alone | BLAS | 15.0 ms | 30.0 ms | **0.50x** |  |  |" in lines
    assert "0.20x" not in block


def test_cost_columns_are_ours_over_the_peer(tmp_path):
    """gradient / forward is the gradient's time over the forward pass's (ours_s / peer_s)."""
    rows = [{"task": "RIRs, order 6", "measured": "-", "table": "gradient", "ours_s": 0.006, "peer": "forward",
             "peer_s": 0.002}]
    (tmp_path / "room_cpu.json").write_text(json.dumps({"benchmark": "room", **PROVENANCE, "rows": rows}))
    assert "| RIRs, order 6 | 2.00 ms | 6.00 ms | **3.00x** |" in T.render("room-cpu", tmp_path)


def test_gpu_figures_without_json_are_listed_not_given(tmp_path):
    """A block whose file is missing says so and gives no figure; its GPU commands are still listed."""
    block = T.render("core-gpu", tmp_path)
    assert block.startswith("No results yet (`benchmarks/results/core_gpu_h100.json`).")
    assert "To be measured on the GPU" in block and "python -m benchmarks.bench_core" in block
    assert " ms |" not in block


def test_a_block_without_markers_is_an_error():
    with pytest.raises(ValueError, match="bench:core-cpu"):
        T.replace_block("# README\n\nno markers\n", "core-cpu", "table")
    text = T.replace_block("a\n<!-- bench:core-cpu -->\nold\n<!-- /bench:core-cpu -->\nb\n", "core-cpu", "new")
    assert text == "a\n<!-- bench:core-cpu -->\nnew\n<!-- /bench:core-cpu -->\nb\n"
