"""The farm: wall time for 48 frames of a corpus animation at 256x256, 16 spp with 1 and 2
workers, its overhead over the pure per-frame render times, and worker memory over many frames.

    .venv/bin/python bench/farm.py [--frames 48] [--memory-frames 500]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "swing.bsdl3"


def run(frames: int, workers: int, size: int, spp: int, extra: list[str] | None = None) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as tmp:
        args = [sys.executable, "-m", "renderfarm.cli", str(SCENE), "--frames", f"0:{frames / 2!r}:0.5",
                "--resolution", f"{size}x{size}", "--spp", str(spp), "--workers", str(workers), "--out",
                str(Path(tmp) / "out"), "--no-movie", "--log-json", *(extra or [])]
        t = time.perf_counter()
        r = subprocess.run(args, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
    events = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    return wall, [e for e in events if e["event"] == "frame"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--memory-frames", type=int, default=500)
    args = ap.parse_args()
    print(f"{'workers':>7} {'frames':>6} {'wall s':>8} {'sum of frame s':>15} {'ideal s':>8} {'overhead':>9}")
    for workers in (1, 2):
        wall, frames = run(args.frames, workers, 256, 16)
        total = sum(f["seconds"] for f in frames)
        ideal = total / workers
        print(f"{workers:7d} {len(frames):6d} {wall:8.2f} {total:15.2f} {ideal:8.2f} {100 * (wall - ideal) / ideal:+8.1f}%")
    wall, frames = run(args.memory_frames, 2, 64, 4, ["--recycle-after", str(args.memory_frames + 1)])
    by_pid: dict[int, list[int]] = defaultdict(list)
    for f in frames:
        by_pid[f["pid"]].append(f["rss"])
    print(f"memory over {len(frames)} frames at 64x64 (2 workers, no recycling), RSS in MB:")
    for pid, rss in by_pid.items():
        marks = [rss[i] >> 20 for i in range(0, len(rss), max(1, len(rss) // 8))] + [rss[-1] >> 20]
        print(f"  worker {pid}: {len(rss)} frames, RSS " + " -> ".join(map(str, marks)))


if __name__ == "__main__":
    main()
