"""Per-frame render time: our whole pipeline (pose, translate, load, render, EXR) against a plain
Mitsuba script that loads and renders the same translated dict; llvm against scalar. "job" is
the same frame rendered as the CLI and the golden checks render it, through farm.job.run_job
(in this process: fingerprint, manifest record, folder lock on top of the frame).

    .venv/bin/python bench/render.py [--variant llvm_ad_rgb|scalar_rgb] [--threads 1] [--frames 8] [--size 256] [--spp 16]

--threads is drjit's render thread count: 1 is how farm workers render (one single-threaded worker
per core, the default), 2 a single process using both cores. Without --variant it runs itself in
a fresh process (one variant per process) for llvm with 1 and 2 threads and for scalar with 1.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenEXR

ROOT = Path(__file__).resolve().parents[1]
SCENES = [ROOT / "scenes" / "swing.bsdl3", ROOT.parent / "shared" / "corpus" / "animation" / "action.bsdl3",
          ROOT.parent / "shared" / "corpus" / "molecules" / "benzen.bsdl3"]


def run(variant: str, threads: int, frames: int, size: int, spp: int) -> None:
    from bsdl.parser import parse
    from bsdl.pose import pose
    from renderfarm.farm.job import InProcess, RenderJob, run_job
    from renderfarm.frame.render import frame_seed, render_frame
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings, load, translate

    choice = backend.choose(variant)
    mi = backend.activate(choice, threads)
    settings = RenderSettings(spp=spp, resolution=(size, size), python_plugins=variant != "scalar_rgb")
    for path in SCENES:
        if not path.exists():
            continue
        scene = parse(path)
        values = [i * 0.5 for i in range(frames)]
        ours, plain, jobs = [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            cache: dict = {}
            render_frame(scene, values[0], settings, Path(tmp) / "frame.exr", mi, variant=choice.variant, cache=cache)  # warm-up
            writes = []
            # Interleaved, frame by frame, so that drift in the machine's load hits both sides alike.
            for f in values:
                t = time.perf_counter()
                render_frame(scene, f, settings, Path(tmp) / "frame.exr", mi, variant=choice.variant, cache=cache)
                ours.append(time.perf_counter() - t)
                job = RenderJob(scene, path, (f,), Path(tmp) / "job", settings, choice.variant, force=True,
                                executor=InProcess(mi), movie=None)
                t = time.perf_counter()
                run_job(job)
                jobs.append(time.perf_counter() - t)
                desc = translate(pose(scene, f, cache=cache), settings)
                t = time.perf_counter()
                img = np.array(mi.render(load(desc, mi), seed=frame_seed(path.stem, f), spp=spp), dtype=np.float32)
                plain.append(time.perf_counter() - t)
                # A plain script also writes its image: the same OpenEXR call, ZIP, float RGBA.
                t = time.perf_counter()
                with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                                  {"RGBA": img}) as fh:
                    fh.write(str(Path(tmp) / "plain.exr"))
                writes.append(time.perf_counter() - t)
        o, p, w = statistics.median(ours), statistics.median(plain), statistics.median(writes)
        j = statistics.median(jobs)
        print(f"{choice.variant:<12} {threads} thr {path.name:<16} ours {o:7.3f} s  job {j:7.3f} s  plain render "
              f"{p:7.3f} s  + EXR write {p + w:7.3f} s  overhead vs render+write {100 * (o - p - w) / (p + w):+6.1f} %  "
              f"vs render alone {100 * (o - p) / p:+6.1f} %  job vs ours {100 * (j - o) / o:+6.1f} %")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variant")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args()
    if args.variant:
        run(args.variant, args.threads, args.frames, args.size, args.spp)
        return
    for variant, threads in (("llvm_ad_rgb", 1), ("llvm_ad_rgb", 2), ("scalar_rgb", 1)):
        subprocess.run([sys.executable, __file__, "--variant", variant, "--threads", str(threads), "--frames",
                        str(args.frames), "--size", str(args.size), "--spp", str(args.spp)], check=False)


if __name__ == "__main__":
    main()
