"""Walk every clip of a folder over rough terrain, in parallel processes.

    python python/examples/batch.py IN_DIR OUT_DIR [--workers N] [--seed S] [--amplitude A]

Each ``*.bvh`` of ``IN_DIR`` is read, walked over the random terrain of
``--seed`` (``spacetime.terrain``, the ``spacetime terrain`` command's
defaults otherwise) and written to ``OUT_DIR`` under its own name; a
clip that fails (no legs, a malformed file) is named with its reason and
the run goes on, as ``spacetime terrain --batch`` does. Each clip is
independent of the others, so the work is a plain map over files: here
over a ``ProcessPoolExecutor`` (one process per core by default; each
fit also uses the cores of its process, so ``--workers`` above the core
count buys nothing). The same function maps over a cluster unchanged,
because it takes and returns only paths and plain values:

    # Dask (dask.distributed): one task per file.
    futures = client.map(edit_one, paths, out_dir=out_dir, seed=7)
    results = client.gather(futures)

    # Ray: the function as a remote task.
    edit_remote = ray.remote(edit_one)
    results = ray.get([edit_remote.remote(p, out_dir, 7) for p in paths])

(the package must be installed on the workers, ``pip install ./python``,
and the folders on a file system they all see).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Dict

import spacetime


def edit_one(path: str, out_dir: str, seed: int = 1, amplitude: float = 0.15) -> Dict[str, Any]:
    """Walks one clip over the terrain; what happened, as plain values
    (picklable, for any executor)."""
    start = time.perf_counter()
    try:
        clip = spacetime.read_bvh(path)
        edited, report = spacetime.terrain(clip, seed=seed, amplitude=amplitude)
        out = Path(out_dir) / Path(path).name
        edited.write_bvh(out)
    except (ValueError, OSError) as e:
        return {"input": path, "error": str(e)}
    levels = report["fit"]["levels"]
    return {
        "input": path,
        "output": str(out),
        "frames": clip.frame_count,
        "max_error_percent": levels[-1]["max_error_percent"] if levels else None,
        "seconds": time.perf_counter() - start,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("in_dir", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--amplitude", type=float, default=0.15)
    args = ap.parse_args(argv)
    paths = sorted(str(p) for p in args.in_dir.glob("*.bvh"))
    if not paths:
        print(f"no .bvh files in {args.in_dir}", file=sys.stderr)
        return 1
    args.out_dir.mkdir(parents=True, exist_ok=True)
    failed = 0
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        jobs = [pool.submit(edit_one, p, str(args.out_dir), args.seed, args.amplitude) for p in paths]
        for job in as_completed(jobs):
            r = job.result()
            name = Path(r["input"]).name
            if "error" in r:
                failed += 1
                print(f"FAILED {name}: {r['error']}", file=sys.stderr)
            else:
                err = r["max_error_percent"]
                shown = "n/a" if err is None else f"{err:.3f} % of the height"
                print(f"{name}: {r['frames']} frames, max error {shown}, {r['seconds']:.2f} s")
    print(
        f"{len(paths) - failed} of {len(paths)} clips walked over the terrain into "
        f"{args.out_dir} in {time.perf_counter() - start:.2f} s with {args.workers} workers",
        file=sys.stderr,
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
