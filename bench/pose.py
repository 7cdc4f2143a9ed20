"""Posing speed: milliseconds per frame for the largest animated corpus scene and for generated
scenes with 1,000 / 10,000 animated objects (to show linear growth). Nothing here asserts.

    .venv/bin/python bench/pose.py
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import bsdl
from bsdl.pose import pose

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
OUT = ROOT / "bench" / "out"


def animated_scene(path: Path, count: int) -> Path:
    """`count` turning, moving and growing objects (one animation each) on a grid."""
    kinds = [
        'turn {{ action (0, 24, 0) {{ axis [0,0,1]; alpha (360, "id"); }} sphere (.4, [{x},{y},0]) {{ red; }} }}',
        'move {{ action (0, 12, 0, 12) {{ direction ([0,0,2], "sin", 0, .05); }} box ([{x},{y},0],[{x1},{y1},1]) {{ red; }} }}',
        'grow {{ action (0, 24) {{ scalefactor ([1,1,3], "smoothstep"); }} cylinder (.3, [{x},{y},0],[{x},{y},1]) {{ red; }} }}',
    ]
    lines = ["using 3D;", "camera { perspective { eye [0,-200,120]; lookat [0,0,0]; resolution (256,256); } }",
             "pointLight (1, [1,1,1]) { position [0,0,500]; }", "define red matte { diffuse [.8,.2,.2]; }"]
    side = int(count ** 0.5) + 1
    for i in range(count):
        x, y = (i % side) * 2 - side, (i // side) * 2 - side
        lines.append(kinds[i % 3].format(x=x, y=y, x1=x + 1, y1=y + 1))
    path.write_text("\n".join(lines) + "\n")
    return path


def ms_per_frame(scene: bsdl.Scene, frames: list[float]) -> float:
    cache: dict = {}
    pose(scene, frames[0], cache=cache)  # warm the per-scene cache (validated actions)
    times = []
    for f in frames:
        t = time.perf_counter()
        pose(scene, f, cache=cache)
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1000


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    frames = [k * 0.5 for k in range(20)]
    animated = [p for p in CORPUS.rglob("*.bsdl3") if "animation" in p.parts]
    largest = max(animated, key=lambda p: p.stat().st_size)
    rows = [(str(largest.relative_to(CORPUS)), bsdl.parse(largest))]
    for count in (1000, 10000):
        path = animated_scene(OUT / f"animated-{count}.bsdl3", count)
        rows.append((f"generated, {count} animated objects", bsdl.parse(path)))
    print(f"{'scene':<40} {'shapes':>7} {'ms/frame':>9} {'us/shape':>9}")
    for name, scene in rows:
        ms = ms_per_frame(scene, frames)
        shapes = len(pose(scene, 0.0).shapes)
        print(f"{name:<40} {shapes:7d} {ms:9.2f} {1000 * ms / max(shapes, 1):9.1f}")


if __name__ == "__main__":
    main()
