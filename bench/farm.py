"""The farm: wall time for 48 frames of a corpus animation at 256x256, 16 spp with 1 and 2
workers, its overhead over the pure per-frame render times and over plain Mitsuba script
processes rendering the same frames (start-up included on both sides), and worker memory over
many frames.

    .venv/bin/python bench/farm.py [--frames 48] [--memory-frames 500]
"""

from __future__ import annotations

import argparse
import json
import os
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
                str(Path(tmp) / "out"), "--no-movie", "--no-denoise", "--log-json", *(extra or [])]
        t = time.perf_counter()
        r = subprocess.run(args, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
    events = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    return wall, [e for e in events if e["event"] == "frame"]


# A plain Mitsuba script: the frames' scene dicts are prepared beforehand (pickled), the script
# itself only imports Mitsuba (plus our BSDF plugins), sets the variant single-threaded, and per
# frame builds the meshes, loads, renders and writes the EXR: what a user's own loop would cost.
PLAIN = r"""
import pickle, sys, numpy as np
import drjit as dr, mitsuba as mi, OpenEXR
mi.set_variant("llvm_ad_rgb"); dr.set_thread_count(1)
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
"""


def plain(frames: int, workers: int, size: int, spp: int) -> float:
    """Wall time of `workers` plain Mitsuba script processes rendering the frames between them."""
    import pickle

    from bsdl.parser import parse
    from bsdl.pose import pose
    from renderfarm.render import frame_seed
    from renderfarm.translate import RenderSettings, translate

    scene = parse(SCENE)
    settings = RenderSettings(spp=spp, resolution=(size, size))
    values = [i * 0.5 for i in range(frames)]
    with tempfile.TemporaryDirectory() as tmp:
        procs, t = [], 0.0
        for w in range(workers):
            jobs = []
            for f in values[w::workers]:
                desc = {k: v for k, v in translate(pose(scene, f), settings).items() if not k.startswith("__")}
                desc["sensor"] = {k: v for k, v in desc["sensor"].items() if k != "__resample__"}
                desc["sensor"]["to_world"] = desc["sensor"]["to_world"].tolist()
                jobs.append((desc, frame_seed(SCENE.stem, f), spp))
            with open(f"{tmp}/jobs{w}.pkl", "wb") as fh:
                pickle.dump(jobs, fh)
        from renderfarm import backend

        llvm = backend.choose("llvm_ad_rgb").llvm_path
        env = {**os.environ, **({"DRJIT_LIBLLVM_PATH": llvm} if llvm else {}), "PYTHONPATH": str(ROOT)}
        t = time.perf_counter()
        for w in range(workers):
            procs.append(subprocess.Popen([sys.executable, "-c", PLAIN, f"{tmp}/jobs{w}.pkl", tmp], cwd=ROOT, env=env))
        for p in procs:
            if p.wait():
                raise SystemExit("the plain script failed")
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--memory-frames", type=int, default=500)
    args = ap.parse_args()
    print(f"{'workers':>7} {'frames':>6} {'wall s':>8} {'sum of frame s':>15} {'ideal s':>8} {'overhead':>9} "
          f"{'plain script s':>15} {'vs plain':>9}")
    for workers in (1, 2):
        wall, frames = run(args.frames, workers, 256, 16)
        total = sum(f["seconds"] for f in frames)
        ideal = total / workers
        base = plain(args.frames, workers, 256, 16)
        print(f"{workers:7d} {len(frames):6d} {wall:8.2f} {total:15.2f} {ideal:8.2f} {100 * (wall - ideal) / ideal:+8.1f}% "
              f"{base:15.2f} {100 * (wall - base) / base:+8.1f}%")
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
