"""The Dask path's per-frame overhead: wall time for small frames (default 24 frames at 64x64,
4 spp) rendered with `--cluster local:2` against the local farm with `--workers 2`, and the
difference per frame (start-up included, since that is what a user waits for).

    .venv/bin/python bench/cluster.py [--frames 24] [--size 64] [--spp 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "swing.bsdl3"


def run(frames: int, size: int, spp: int, extra: list[str]) -> tuple[float, float]:
    """(wall s, sum of the per-frame render s) for one fresh run."""
    with tempfile.TemporaryDirectory() as tmp:
        args = [sys.executable, "-m", "renderfarm.cli", str(SCENE), "--frames", f"0:{frames / 2!r}:0.5",
                "--resolution", f"{size}x{size}", "--spp", str(spp), "--out", str(Path(tmp) / "out"),
                "--no-movie", "--log-json", *extra]
        t = time.perf_counter()
        r = subprocess.run(args, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
    events = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    done = [e for e in events if e["event"] == "frame"]
    assert len(done) == frames, f"{len(done)} of {frames} frames rendered"
    return wall, sum(e["seconds"] for e in done)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    paths = {"local --workers 2": ["--workers", "2"], "dask --cluster local:2": ["--cluster", "local:2"]}
    results = {}
    print(f"{args.frames} frames at {args.size}x{args.size}, {args.spp} spp; median of {args.repeat} runs")
    print(f"{'path':<24} {'wall s':>8} {'render s':>9} {'wall/frame ms':>14}")
    for name, extra in paths.items():
        runs = [run(args.frames, args.size, args.spp, extra) for _ in range(args.repeat)]
        wall = statistics.median(r[0] for r in runs)
        render = statistics.median(r[1] for r in runs)
        results[name] = wall
        print(f"{name:<24} {wall:8.2f} {render:9.2f} {1000 * wall / args.frames:14.1f}")
    local, dask = results.values()
    print(f"difference: {dask - local:+.2f} s in all, {1000 * (dask - local) / args.frames:+.1f} ms per frame")


if __name__ == "__main__":
    main()
