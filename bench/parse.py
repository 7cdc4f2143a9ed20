"""Parse speed, end to end (preprocess + lex + LALR parse + build): MB/s on the largest corpus
scenes, on a generated 2 MB scene and on two generated one-line scenes (50,000 specifiers; 8,000
specifiers with two warnings each), where per-line or per-warning work would be quadratic
(tests/bsdl/test_fuzz.py only checks that they end). Figures go into bench/README.md; nothing
here asserts.

    .venv/bin/python bench/parse.py [--repeat N] [--pcpp]
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import time
from pathlib import Path

import bsdl

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
OUT = ROOT / "bench" / "out"


def generated_scene(path: Path, target_bytes: int = 2_000_000, seed: int = 1) -> Path:
    """A scene like the big ones of the original distribution: defines, lists, many primitives
    with transforms and textures, comments and an #include guard."""
    rng = random.Random(seed)
    lines = ["/* generated benchmark scene */", "#ifndef _BENCH", "#define _BENCH", "using 3D;",
             "camera { perspective { eye [0,-80,40]; lookat [0,0,0]; resolution (256,256); } }",
             "pointLight (1, [1,1,1]) { position [0,0,100]; }",
             "define red matte { diffuse [.8,.2,.2]; }", "define shiny phong { diffuse [.2,.2,.8]; specular [1,1,1]; specpow 20; }",
             "define unit box ([-1,-1,-1],[1,1,1]);"]
    size = sum(len(x) + 1 for x in lines)
    i = 0
    while size < target_bytes:
        kind = i % 4
        x, y, z = rng.uniform(-40, 40), rng.uniform(-40, 40), rng.uniform(0, 10)
        if kind == 0:
            line = f"sphere ({rng.uniform(.1, 2):.3f}, [{x:.3f}, {y:.3f}, {z:.3f}]) {{ red; }};  // ball {i}"
        elif kind == 1:
            line = (f"list {{ unit {{ shiny; scale [{rng.uniform(.2, 1):.2f},.5,.5]; rotate ({rng.uniform(0, 360):.1f}, [0,0,1]); "
                    f"translate [{x:.3f},{y:.3f},{z:.3f}]; }}; }};")
        elif kind == 2:
            line = (f"triangle ([{x:.2f},{y:.2f},0], [{x + 1:.2f},{y:.2f},0], [{x:.2f},{y + 1:.2f},{z:.2f}]) {{ red; }};")
        else:
            line = f"cylinder (.1, [{x:.2f},{y:.2f},0], [{x:.2f},{y:.2f},{z + 1:.2f}]) {{ shiny; translate [0, 0, 2*{z:.2f}]; }}"
        lines.append(line)
        size += len(line) + 1
        i += 1
    lines.append("#endif")
    path.write_text("\n".join(lines) + "\n")
    return path


def one_line_scene(path: Path, specifier: str, count: int) -> Path:
    """`count` copies of `specifier` on one line (a list, so that the scene is one object)."""
    path.write_text("using 3D; list { " + (specifier + " ") * count + "};")
    return path


def measure(path: Path, repeat: int, preprocessor: str) -> tuple[float, float, int]:
    times = []
    objects = 0
    for _ in range(repeat):
        t = time.perf_counter()
        scene = bsdl.parse(path, preprocessor=preprocessor)
        times.append(time.perf_counter() - t)
        objects = len(scene.objects)
    mb = os.path.getsize(path) / 1e6
    best = min(times)
    return mb, best, objects


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pcpp", action="store_true", help="also measure the pure-Python preprocessor")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    files = sorted((p for p in CORPUS.rglob("*.bsdl3") if p.stat().st_size > 5000), key=lambda p: -p.stat().st_size)[:4]
    files.append(generated_scene(OUT / "generated-2MB.bsdl3"))
    files.append(one_line_scene(OUT / "one-line-1MB.bsdl3", "sphere(1, [0,0,0]);", 50_000))
    files.append(one_line_scene(OUT / "one-line-warnings.bsdl3", "sphere(1e5, [0,0,0]);", 8_000))
    engines = ["cpp"] + (["pcpp"] if args.pcpp else [])
    print(f"{'scene':<44} {'engine':<6} {'MB':>6} {'best s':>8} {'MB/s':>7} {'objects':>8}")
    rates = []
    for path in files:
        for engine in engines:
            mb, best, objects = measure(path, args.repeat, engine)
            rates.append(mb / best)
            name = str(path.relative_to(CORPUS)) if CORPUS in path.parents else path.name
            print(f"{name:<44} {engine:<6} {mb:6.3f} {best:8.3f} {mb / best:7.2f} {objects:8d}")
    print(f"median MB/s: {statistics.median(rates):.2f}")


if __name__ == "__main__":
    main()
