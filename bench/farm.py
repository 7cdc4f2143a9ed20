"""The farm: wall time for 48 frames of a corpus animation at 256x256, 16 spp with 1 and 2
workers, its overhead over the pure per-frame render times and over plain Mitsuba script
processes rendering the same frames (start-up included on both sides), where the time goes
(start-up, the frames, the end), and worker memory over many frames.

    .venv/bin/python bench/farm.py [--scene swing] [--frames 48] [--repeats 3] [--memory-frames 500]

Each configuration runs --repeats times, ours and the plain script interleaved (so that the
machine's drift hits both alike); the tables give medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus" / "animation"


@dataclass
class Timeline:
    """One run seen from outside: wall time from the command to its exit, the frames' own
    seconds (pose to EXR, as the worker measured them), when the first frame started and when
    the last one was reported (seconds after the command), the frames each process rendered."""

    wall: float
    seconds: list[float]
    first_start: float
    last_end: float
    per_process: dict[int, list[tuple[float, float, int]]]  # pid -> (reported at, seconds, RSS) per frame

    @property
    def startup(self) -> float:
        return self.first_start

    @property
    def ending(self) -> float:
        return self.wall - self.last_end

    def steady_overhead(self) -> float:
        """Per process, the time from its first frame's start to its last frame's report against
        the sum of its frames' seconds: what the farm adds per frame once running."""
        span = sum(fr[-1][0] - (fr[0][0] - fr[0][1]) for fr in self.per_process.values())
        work = sum(f[1] for fr in self.per_process.values() for f in fr)
        return span / work - 1.0


def _timeline(commands: list[list[str]], env: dict | None = None) -> Timeline:
    """Run commands at once that each print one JSON line per finished frame ({"event": "frame",
    "seconds", "pid"}) and time them together, each line stamped on arrival."""
    started = time.perf_counter()
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
             for args in commands]
    frames: list[tuple[float, dict]] = []

    def read(proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            if line.startswith("{"):
                event = json.loads(line)
                if event.get("event") == "frame":
                    frames.append((time.perf_counter() - started, event))

    readers = [threading.Thread(target=read, args=(p,)) for p in procs]
    for r in readers:
        r.start()
    for r, proc, args in zip(readers, procs, commands, strict=True):
        r.join()
        err = proc.stderr.read()
        if proc.wait():
            raise SystemExit(f"{args[:3]} failed:\n{err}")
    wall = time.perf_counter() - started
    per_process: dict[int, list[tuple[float, float, int]]] = defaultdict(list)
    for at, event in sorted(frames, key=lambda f: f[0]):
        per_process[event["pid"]].append((at, event["seconds"], event.get("rss", 0)))
    return Timeline(wall, [e["seconds"] for _, e in frames], min(at - e["seconds"] for at, e in frames),
                    max(at for at, _ in frames), dict(per_process))


def run(scene: Path, frames: int, workers: int, size: int, spp: int, extra: list[str] | None = None,
        threads: int = 1) -> Timeline:
    """render-anim itself, through its CLI."""
    with tempfile.TemporaryDirectory() as tmp:
        return _timeline([[sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", f"0:{frames / 2!r}:0.5",
                           "--resolution", f"{size}x{size}", "--spp", str(spp), "--workers", str(workers), "--threads", str(threads), "--out",
                           str(Path(tmp) / "out"), "--no-movie", "--no-denoise", "--log-json", *(extra or [])]])


# A plain Mitsuba script: the frames' scene dicts are prepared beforehand (pickled), the script
# itself only imports Mitsuba (plus our BSDF plugins), sets the variant single-threaded, and per
# frame builds the meshes, loads, renders and writes the EXR: what a user's own loop would cost.
PLAIN = r"""
import json, os, pickle, sys, time, numpy as np
import drjit as dr, mitsuba as mi, OpenEXR
mi.set_variant("llvm_ad_rgb"); dr.set_thread_count(int(sys.argv[3]))
from materials.plugins import register_plugins
register_plugins()
def mesh(name, spec):
    props = mi.Properties(); props["bsdf"] = mi.load_dict(spec["bsdf"])
    m = mi.Mesh(name, vertex_count=len(spec["positions"]), face_count=len(spec["faces"]), props=props,
                has_vertex_normals=True, has_vertex_texcoords=False)
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(spec["positions"].astype(np.float32).ravel())
    p["faces"] = mi.UInt(spec["faces"].ravel()); p["vertex_normals"] = mi.Float(spec["normals"].astype(np.float32).ravel())
    p.update(); return m
for i, (desc, seed, spp) in enumerate(pickle.load(open(sys.argv[1], "rb"))):
    t = time.perf_counter()
    d = {}
    for k, v in desc.items():
        if isinstance(v, dict) and v.get("type") == "render_anim_mesh":
            v = mesh(k, v)
        elif isinstance(v, dict) and v.get("type") == "ellipsoids":
            v = {**v, **{c: mi.TensorXf(v[c].astype(np.float32)) for c in ("centers", "scales", "quaternions")}}
        d[k] = v
    d["sensor"]["to_world"] = mi.ScalarTransform4f(d["sensor"]["to_world"])
    img = np.array(mi.render(mi.load_dict(d), seed=seed, spp=spp), dtype=np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGBA": img}) as f:
        f.write(f"{sys.argv[2]}/{i}.exr")
    print(json.dumps({"event": "frame", "seconds": time.perf_counter() - t, "pid": os.getpid()}), flush=True)
"""


def plain(scene_path: Path, frames: int, workers: int, size: int, spp: int, threads: int = 1) -> Timeline:
    """`workers` plain Mitsuba script processes of `threads` render threads rendering the frames
    between them."""
    import pickle

    from bsdl.parser import parse
    from bsdl.pose import pose
    from renderfarm.frame.render import frame_seed
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings, translate

    scene = parse(scene_path)
    settings = RenderSettings(spp=spp, resolution=(size, size))
    values = [i * 0.5 for i in range(frames)]
    with tempfile.TemporaryDirectory() as tmp:
        for w in range(workers):
            jobs = []
            for f in values[w::workers]:
                desc = {k: v for k, v in translate(pose(scene, f), settings).items() if not k.startswith("__")}
                desc["sensor"] = {k: v for k, v in desc["sensor"].items() if k != "__resample__"}
                desc["sensor"]["to_world"] = desc["sensor"]["to_world"].tolist()
                jobs.append((desc, frame_seed(scene_path.stem, f), spp))
            with open(f"{tmp}/jobs{w}.pkl", "wb") as fh:
                pickle.dump(jobs, fh)
        llvm = backend.choose("llvm_ad_rgb").llvm_path
        env = {**os.environ, **({"DRJIT_LIBLLVM_PATH": llvm} if llvm else {}), "PYTHONPATH": str(ROOT)}
        return _timeline([[sys.executable, "-c", PLAIN, f"{tmp}/jobs{w}.pkl", tmp, str(threads)] for w in range(workers)], env)


def _medians(runs: list[Timeline], workers: int) -> dict[str, float]:
    """Medians over runs: wall, the ideal (sum of frame seconds / workers), the overhead over it,
    start-up, steady-state overhead and the end."""

    def median(of) -> float:  # noqa: ANN001 - Timeline -> float
        return statistics.median(of(r) for r in runs)

    return {"wall": median(lambda r: r.wall), "ideal": median(lambda r: sum(r.seconds) / workers),
            "overhead": median(lambda r: r.wall / (sum(r.seconds) / workers) - 1.0),
            "startup": median(lambda r: r.startup), "steady": median(Timeline.steady_overhead),
            "ending": median(lambda r: r.ending)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="swing", help="a corpus animation (name without .bsdl3) or a path")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--memory-frames", type=int, default=500, help="0 skips the memory run")
    args = ap.parse_args()
    scene = Path(args.scene) if args.scene.endswith(".bsdl3") else CORPUS / f"{args.scene}.bsdl3"
    print(f"{scene.name}, {args.frames} frames at 256x256, 16 spp, medians of {args.repeats} runs (seconds)\n")
    print("| workers x threads | wall | frames / workers | overhead | start-up | steady | end "
          "| plain wall | plain frames / workers | plain overhead | plain start-up | vs plain |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for workers, threads in ((1, 1), (2, 1), (1, 2)):
        ours, base = [], []
        for _ in range(args.repeats):
            ours.append(run(scene, args.frames, workers, 256, 16, threads=threads))
            base.append(plain(scene, args.frames, workers, 256, 16, threads))

        o, b = _medians(ours, workers), _medians(base, workers)
        print(f"| {workers} x {threads} | {o['wall']:.2f} | {o['ideal']:.2f} | {100 * o['overhead']:+.1f} % | {o['startup']:.2f} "
              f"| {100 * o['steady']:+.2f} % | {o['ending']:.2f} | {b['wall']:.2f} | {b['ideal']:.2f} "
              f"| {100 * b['overhead']:+.1f} % | {b['startup']:.2f} | {100 * (o['wall'] / b['wall'] - 1):+.1f} % |")
        sys.stdout.flush()
    if args.memory_frames:
        memory = run(scene, args.memory_frames, 2, 64, 4, ["--recycle-after", str(args.memory_frames + 1)])
        print(f"\nmemory over {len(memory.seconds)} frames at 64x64 (2 workers, no recycling), RSS in MB:")
        for pid, fr in memory.per_process.items():
            rss = [f[2] for f in fr]
            marks = [rss[i] >> 20 for i in range(0, len(rss), max(1, len(rss) // 8))] + [rss[-1] >> 20]
            print(f"  worker {pid}: {len(rss)} frames, RSS " + " -> ".join(map(str, marks)))


if __name__ == "__main__":
    main()
