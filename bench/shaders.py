"""What a BSL shader program costs: each corpus shader scene against the same scene with a plain
`phong` in place of every `shader` texture, rendered side by side in one run, in both
integrators, and whether a program's kernels are compiled once (drjit's kernel history: the
kernels of every frame after the first must all be cache hits).

    .venv/bin/python bench/shaders.py [--frames 6] [--repeats 3] [--size N] [--spp 8] [--scenes a,b]
                                      [--integrators whitted,path]

Frames are rendered at each scene's own resolution (200x200, planet 500x500), or --size N x N.

whitted: --compat booga, 1 sample per pixel (the original's picture); path: the path tracer at
--spp samples, no denoising. Times are the median per frame over the repeats, after one warm-up
frame (which compiles the kernels); the ratio is shaded / plain. The CPU time of the process per
frame (time.process_time, one render thread) is printed too: on a machine shared with other work
it varies much less than the wall-clock time.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus" / "shader"
SCENES = ["marbleSphere", "planet", "checkers", "rgbCube"]
PLAIN = "phong { ambient [.1,.1,.1]; diffuse [.6,.8,.9]; specular [.6,.6,.6]; specpow 14; }"
# A shader texture: `shader("x.bsl", ...)` with an optional block of its own transforms.
_SHADER = re.compile(r'shader\s*\([^;]*?\)\s*(\{[^{}]*\})?\s*;?')


def plain_variant(text: str) -> str:
    """The scene with every shader texture replaced by one plain phong (the first of an object's
    textures; the others dropped)."""
    text = re.sub(r"//[^\n]*", "", text)  # commented-out shaders stay out
    out, last = [], 0
    for match in _SHADER.finditer(text):
        out.append(text[last:match.start()])
        # Only the first shader of a run of textures becomes the phong (planet has two).
        preceding = "".join(out).rstrip()
        out.append("" if preceding.endswith(PLAIN) else PLAIN)
        last = match.end()
    out.append(text[last:])
    return "".join(out)


def _frames(scene_path: Path, settings, mi, frames: int, history: bool) -> tuple[float, float, int]:  # noqa: ANN001
    """(median seconds per frame, median CPU seconds per frame, kernels compiled after the first frame)."""
    import drjit as dr

    import bsdl
    from bsdl.pose import pose
    from renderfarm.frame.render import render_posed

    scene = bsdl.parse(scene_path)
    render_posed(pose(scene, 0.0, compat=settings.compat), settings, mi)  # warm-up: compiles
    times, cpu, compiled = [], [], 0
    if history:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
    for f in range(1, frames + 1):
        posed = pose(scene, float(f), compat=settings.compat)
        started, started_cpu = time.perf_counter(), time.process_time()
        render_posed(posed, settings, mi)
        times.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    if history:
        compiled = sum(1 for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT and not k.get("cache_hit"))
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return statistics.median(times), statistics.median(cpu), compiled


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size", type=int, default=0, help="square size; 0: each scene's own resolution")
    parser.add_argument("--spp", type=int, default=8)
    parser.add_argument("--integrators", default="whitted,path")
    parser.add_argument("--scenes", default=",".join(SCENES), help="comma-separated corpus shader scenes")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings

    choice = backend.choose("auto")
    mi = backend.activate(choice, 1)
    size = f"{args.size}x{args.size}" if args.size else "each scene's own resolution"
    print(f"variant {choice.variant}, 1 render thread, {size}, {args.frames} frames x {args.repeats}")
    resolution = (args.size, args.size) if args.size else None
    settings_of = {
        "whitted": RenderSettings(spp=1, resolution=resolution, compat="booga", integrator="whitted"),
        "path": RenderSettings(spp=args.spp, resolution=resolution, denoise=False),
    }
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenes.split(","):
            shaded = CORPUS / f"{name}.bsdl3"
            plain = Path(tmp) / f"{name}-plain.bsdl3"
            plain.write_text(plain_variant(shaded.read_text()))
            for integrator in args.integrators.split(","):
                settings = settings_of[integrator]
                rows: dict[str, list[float]] = {"shaded": [], "plain": [], "shaded_cpu": [], "plain_cpu": []}
                compiled = 0
                for repeat in range(args.repeats):  # interleaved: both see the same machine state
                    seconds, cpu, kernels = _frames(shaded, settings, mi, args.frames, history=repeat == 0)
                    rows["shaded"].append(seconds)
                    rows["shaded_cpu"].append(cpu)
                    compiled = max(compiled, kernels)
                    seconds, cpu, _ = _frames(plain, settings, mi, args.frames, history=False)
                    rows["plain"].append(seconds)
                    rows["plain_cpu"].append(cpu)
                s, p = statistics.median(rows["shaded"]), statistics.median(rows["plain"])
                sc, pc = statistics.median(rows["shaded_cpu"]), statistics.median(rows["plain_cpu"])
                print(f"{name:<13} {integrator:<8} shaded {s * 1000:7.1f} ms/frame  plain {p * 1000:7.1f} ms/frame  "
                      f"ratio {s / p:4.2f}x  (CPU {sc * 1000:.1f} / {pc * 1000:.1f} ms: {sc / pc:4.2f}x)  "
                      f"kernels compiled after the first frame: {compiled}")


if __name__ == "__main__":
    main()
