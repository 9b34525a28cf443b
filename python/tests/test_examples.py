"""The batch example and the benchmark run (no timing is asserted: the
benchmark's figures are for reading, python -m spacetime.bench)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import spacetime
import spacetime.bench

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_batch_example_walks_each_clip_and_names_the_bad_ones(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    spacetime.example_walk().write_bvh(src / "a.bvh")
    spacetime.example_walk(frames=200, fps=30).write_bvh(src / "b.bvh")
    (src / "bad.bvh").write_text("HIERARCHY\nROOT x\n")
    p = subprocess.run(
        [sys.executable, str(EXAMPLES / "batch.py"), str(src), str(tmp_path / "out"),
         "--workers", "2", "--seed", "4"],
        capture_output=True, text=True, stdin=subprocess.DEVNULL,
    )
    assert p.returncode == 1, p.stderr
    assert "FAILED bad.bvh: " in p.stderr and "bad.bvh:3:1:" in p.stderr
    assert "2 of 3 clips" in p.stderr
    for name in ("a.bvh", "b.bvh"):
        expected, _ = spacetime.terrain(spacetime.read_bvh(src / name), seed=4)
        assert (tmp_path / "out" / name).read_text() == expected.to_bvh()


def test_bench_runs(cli, capsys):
    assert spacetime.bench.main(["--runs", "1", "--steps", "2", "--json", "--cli", str(cli.path)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["python"]["call_ms"] >= r["python"]["library_ms"] > 0
    assert r["cli"]["fit_ms"] > 0
    assert spacetime.bench.main(["--runs", "1", "--steps", "2"]) == 0
    assert "per-call overhead of the bindings" in capsys.readouterr().out
