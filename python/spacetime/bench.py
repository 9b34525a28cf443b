"""What a call from Python costs next to the command line, on the Table 1
terrain walk.

    python -m spacetime.bench [--cli PATH] [--runs N] [--json]

The clip is the Table 1 benchmark's (``spacetime bench``'s default: the
built-in example walk, 14 steps), walked over the random terrain of
``--seed`` and ``--amplitude`` (``spacetime bench``'s 1 and 0.1). Timed,
each the median of ``--runs`` runs after one warm-up run:

- ``spacetime.terrain(clip, ...)`` from Python, per call, and the part of
  it spent in the library (the report's ``seconds``, measured inside the
  extension with the GIL released): their difference is the bindings'
  per-call overhead (converting the arguments, building the options,
  wrapping the clip, the report as a dict);
- the command ``spacetime terrain walk.bvh ... -o out.bvh --json`` as a
  process, and ``spacetime convert walk.bvh out.bvh`` (process start, read
  and write, no fit) beside it: their difference is the command's own time
  for the same edit (it also measures the one-line quality summary it
  prints, which the Python call does not);
- the fit time both reports give (preprocessing and levels), which is the
  same computation.

The command line is ``--cli``, else ``$SPACETIME_CLI``, else
``target/release/spacetime`` of the checkout this package was built from,
else ``spacetime`` on the ``PATH``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import spacetime


def find_cli(given: Optional[str]) -> Optional[Path]:
    """The ``spacetime`` binary to compare against, if any."""
    if given:
        return Path(given)
    env = os.environ.get("SPACETIME_CLI")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "target" / "release" / "spacetime"
        if candidate.is_file():
            return candidate
    which = shutil.which("spacetime")
    return Path(which) if which else None


def median_ms(samples: List[float]) -> float:
    return 1e3 * statistics.median(samples)


def fit_seconds(fit: Dict[str, Any]) -> float:
    """A fit report's time: preprocessing and every level."""
    return fit["preprocessing_seconds"] + sum(l["seconds"] for l in fit["levels"])


def run(cli: Optional[Path], runs: int, seed: int, amplitude: float, steps: int) -> Dict[str, Any]:
    """Times the Python call and the command line, interleaved run by run
    (so that a change of the machine's load falls on both), on the same
    file: the Python side reads the BVH file the command reads."""
    made = spacetime.example_walk(steps=steps)
    result: Dict[str, Any] = {
        "clip": f"built-in example walk ({steps} steps)",
        "frames": made.frame_count,
        "joints": made.joint_count,
        "seed": seed,
        "amplitude": amplitude,
        "runs": runs,
    }
    samples: Dict[str, List[float]] = {
        k: [] for k in ("call", "library", "fit", "whole", "terrain", "convert", "cli_fit")
    }
    with tempfile.TemporaryDirectory() as tmp:
        walk = Path(tmp) / "walk.bvh"
        out = Path(tmp) / "out.bvh"
        made.write_bvh(walk)
        clip = spacetime.read_bvh(walk)
        have_cli = cli is not None and cli.is_file()

        def call() -> None:
            t = time.perf_counter()
            _, report = spacetime.terrain(clip, seed=seed, amplitude=amplitude)
            samples["call"].append(time.perf_counter() - t)
            samples["library"].append(report["seconds"])
            samples["fit"].append(fit_seconds(report["fit"]))

        def whole() -> None:
            t = time.perf_counter()
            c = spacetime.read_bvh(walk)
            e, _ = spacetime.terrain(c, seed=seed, amplitude=amplitude)
            e.write_bvh(out)
            samples["whole"].append(time.perf_counter() - t)

        def terrain_cmd() -> None:
            t = time.perf_counter()
            p = subprocess.run(
                [str(cli), "terrain", str(walk), "--seed", str(seed), "--amplitude",
                 str(amplitude), "-o", str(out), "--force", "--json"],
                capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL,
            )
            samples["terrain"].append(time.perf_counter() - t)
            samples["cli_fit"].append(fit_seconds(json.loads(p.stdout)["fit"]))

        def convert_cmd() -> None:
            t = time.perf_counter()
            subprocess.run(
                [str(cli), "convert", str(walk), str(out), "--force"],
                capture_output=True, check=True, stdin=subprocess.DEVNULL,
            )
            samples["convert"].append(time.perf_counter() - t)

        one_run = [call, whole] + ([terrain_cmd, convert_cmd] if have_cli else [])
        for f in one_run:  # warm-up
            f()
        for v in samples.values():
            v.clear()
        for _ in range(runs):
            for f in one_run:
                f()
    overhead = [c - i for c, i in zip(samples["call"], samples["library"])]
    py = {
        "call_ms": median_ms(samples["call"]),
        "library_ms": median_ms(samples["library"]),
        "overhead_ms": median_ms(overhead),
        "overhead_percent": 100.0
        * statistics.median(o / i for o, i in zip(overhead, samples["library"])),
        "fit_ms": median_ms(samples["fit"]),
        "read_terrain_write_ms": median_ms(samples["whole"]),
    }
    result["python"] = py
    if not have_cli:
        result["cli"] = None
        return result
    work = [t - c for t, c in zip(samples["terrain"], samples["convert"])]
    result["cli"] = {
        "path": str(cli),
        "terrain_process_ms": median_ms(samples["terrain"]),
        "convert_process_ms": median_ms(samples["convert"]),
        "work_ms": median_ms(work),
        "fit_ms": median_ms(samples["cli_fit"]),
        "python_call_vs_work_percent": 100.0 * (py["call_ms"] / median_ms(work) - 1.0),
        "python_whole_vs_process_percent": 100.0
        * (py["read_terrain_write_ms"] / median_ms(samples["terrain"]) - 1.0),
    }
    return result


def table(r: Dict[str, Any]) -> str:
    py, cli = r["python"], r["cli"]
    rows = [
        f"Table 1 terrain walk: {r['clip']}, {r['frames']} frames, {r['joints']} joints; "
        f"seed {r['seed']}, amplitude {r['amplitude']}; medians of {r['runs']} runs (ms)",
        "",
        f"  spacetime.terrain(clip) per call            {py['call_ms']:9.3f}",
        f"    of which the library (report 'seconds')   {py['library_ms']:9.3f}",
        f"    per-call overhead of the bindings         {py['overhead_ms']:9.3f}"
        f"  ({py['overhead_percent']:.2f} % of the library call)",
        f"  fit time in the report (Python)             {py['fit_ms']:9.3f}",
        f"  Python read_bvh + terrain + write_bvh       {py['read_terrain_write_ms']:9.3f}",
    ]
    if cli is None:
        rows.append("  (no spacetime binary found: pass --cli PATH or set SPACETIME_CLI)")
    else:
        rows += [
            f"  CLI `spacetime terrain` process             {cli['terrain_process_ms']:9.3f}",
            f"  CLI `spacetime convert` (start, read, write){cli['convert_process_ms']:9.3f}",
            f"  CLI work for the edit (terrain - convert)   {cli['work_ms']:9.3f}",
            f"  fit time in the report (CLI)                {cli['fit_ms']:9.3f}",
            "",
            f"  Python call vs the CLI's work for the edit  {cli['python_call_vs_work_percent']:+8.1f} %",
            f"  Python read+terrain+write vs the CLI process{cli['python_whole_vs_process_percent']:+8.1f} %",
        ]
    return "\n".join(rows)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spacetime.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cli", help="the spacetime binary (default: $SPACETIME_CLI, target/release/spacetime, PATH)")
    ap.add_argument("--runs", type=int, default=9, help="timed runs of each (median; default 9)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--amplitude", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=14, help="steps of the example walk (default 14, Table 1's)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    r = run(find_cli(args.cli), args.runs, args.seed, args.amplitude, args.steps)
    print(json.dumps(r, indent=2) if args.json else table(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
