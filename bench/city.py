"""The city of Bern (shared/corpus/city/bern.bsdl3: 652 buildings) against the swing: parse and
building expansion (time and peak memory, in fresh processes, the scene cache off and on), and
a frame at 512x512 with the draft and final presets' samples, depth and denoising, rendered as
the CLI renders (farm.job.run_job, in process, one thread, a job of several frames per scene).

    .venv/bin/python bench/city.py [--frames 3] [--repeat 3] [--scene PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BERN = ROOT.parent / "shared" / "corpus" / "city" / "bern.bsdl3"
SWING = ROOT / "scenes" / "swing.bsdl3"

_PARSE = """
import json, resource, sys, time
started = time.perf_counter()
import bsdl
imported = time.perf_counter()
scene = bsdl.parse(sys.argv[1], cache=sys.argv[2] == "on")
done = time.perf_counter()
print(json.dumps({"import": imported - started, "parse": done - imported,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def parse_figures(path: Path, repeat: int) -> None:
    """Parse (+ expansion) in fresh processes: cache off, then a cold and warm cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {"RENDER_ANIM_CACHE_DIR": cache, "PATH": "/usr/bin:/bin"}
        for label, mode in (("no cache", "off"), ("cache, first run", "on"), ("cache, warm", "on")):
            runs = []
            for _ in range(repeat if label != "cache, first run" else 1):
                out = subprocess.run([sys.executable, "-c", _PARSE, str(path), mode], capture_output=True, text=True,
                                     check=True, env=env, cwd=ROOT)
                runs.append(json.loads(out.stdout))
            parse = statistics.median(r["parse"] for r in runs)
            imports = statistics.median(r["import"] for r in runs)
            rss = max(r["rss_mb"] for r in runs)
            print(f"{path.name:<16} {label:<18} import {imports:6.3f} s  parse+expand {parse:6.3f} s  peak RSS {rss:6.0f} MB")


def frame_figures(frames: int) -> None:
    """Seconds per frame at 512x512, draft and final presets' settings, bern against swing: one
    job of 1 + `frames` frames per scene and preset, as a farm worker renders them (its caches
    kept across frames: the first frame translates the scene, later ones reuse what did not
    move); the first frame is reported apart."""
    from bsdl import parse
    from renderfarm.farm.job import InProcess, RenderJob, run_job
    from renderfarm.frame.quality import resolve_quality
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings

    backend.prefer_compatible_llvm()
    choice = backend.choose("auto")
    mi = backend.activate(choice, 1)
    scenes = {path.name: parse(path) for path in (BERN, SWING)}
    for preset_name in ("draft", "final"):
        preset = resolve_quality(preset_name, resolution_given=True)
        settings = RenderSettings(spp=preset.spp, max_depth=preset.max_depth, resolution=(512, 512),
                                  denoise=preset.denoise, denoise_quality=preset.denoise_quality)
        first: dict[str, float] = {}
        steady: dict[str, float] = {}
        with tempfile.TemporaryDirectory() as tmp:
            for name, scene in scenes.items():
                got: list[float] = []
                job = RenderJob(scene, Path(scene.path), tuple(float(k) for k in range(frames + 1)), Path(tmp) / name,
                                settings, choice.variant, force=True, executor=InProcess(mi), movie=None)
                run_job(job, lambda kind, data, got=got: got.append(data["seconds"]) if kind == "frame" else None)
                first[name], steady[name] = got[0], statistics.median(got[1:])
        b, s = steady[BERN.name], steady[SWING.name]
        print(f"{preset_name:<6} 512x512 {preset.spp} spp depth {preset.max_depth} denoise {preset.denoise}: "
              f"bern {b:6.3f} s  swing {s:6.3f} s  ratio {b / s:5.2f}; first frame bern {first[BERN.name]:6.3f} s "
              f"swing {first[SWING.name]:6.3f} s  ({choice.variant}, 1 thread)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scene", type=Path, default=BERN)
    args = ap.parse_args()
    parse_figures(args.scene, args.repeat)
    parse_figures(SWING, args.repeat)
    frame_figures(args.frames)


if __name__ == "__main__":
    main()
