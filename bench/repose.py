"""Re-posing a loaded Mitsuba scene through its parameters against loading each frame afresh:
per frame, the moved meshes' vertices and the moved ellipsoids' data are written into the
loaded scene (mi.traverse, params.update) and rendered, and the same frame is loaded from its
description and rendered; the two images are compared bit for bit.

    .venv/bin/python bench/repose.py [--size 256] [--spp 16] [--frames 10]

The farm loads every frame (renderfarm/frame/render.py): see bench/README.md for why.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CORPUS = ROOT.parent / "shared" / "corpus" / "animation"


def update_in_place(mi, params, desc: dict) -> bool:  # noqa: ANN001
    """Write a frame's moved geometry into a loaded scene; False where it cannot (new shapes,
    other vertex counts, anything but positions, normals and ellipsoid data changed)."""
    for key, value in desc.items():
        if not isinstance(value, dict):
            continue
        if value.get("type") == "render_anim_mesh":
            if params.get(f"{key}.vertex_positions") is None or len(params[f"{key}.vertex_positions"]) != value["positions"].size:
                return False
            params[f"{key}.vertex_positions"] = mi.Float(np.ascontiguousarray(value["positions"], np.float32).ravel())
            if value["normals"] is not None:
                params[f"{key}.vertex_normals"] = mi.Float(np.ascontiguousarray(value["normals"], np.float32).ravel())
        elif value.get("type") == "ellipsoids":
            data = np.concatenate([value["centers"], value["scales"], value["quaternions"]], axis=1)
            if params.get(f"{key}.data") is None or len(params[f"{key}.data"]) != data.size:
                return False
            params[f"{key}.data"] = mi.Float(data.astype(np.float32).ravel())
    params.update()
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--frames", type=int, default=10, help="timed frames after two warm-up frames")
    args = parser.parse_args()

    import bsdl
    from bsdl.pose import pose
    from renderfarm.scene import backend
    from renderfarm.scene.translate import RenderSettings, load, translate

    choice = backend.choose("auto")
    mi = backend.activate(choice, 1)
    settings = RenderSettings(spp=args.spp, resolution=(args.size, args.size))
    print(f"{choice.variant}, 1 thread, {args.size}x{args.size}, {args.spp} spp; medians of {args.frames} frames\n")
    print("| scene | update + render s | load + render s | difference | images |")
    print("|---|---|---|---|---|")
    for name in ("action", "windmill", "swing"):
        scene = bsdl.parse(CORPUS / f"{name}.bsdl3")
        loaded = load(translate(pose(scene, 0.0), settings), mi)
        params = mi.traverse(loaded)
        updated_times, loaded_times, identical = [], [], True
        for i in range(1, args.frames + 3):
            desc = translate(pose(scene, i * 0.5), settings)
            t = time.perf_counter()
            if not update_in_place(mi, params, desc):
                raise SystemExit(f"{name}: frame {i * 0.5} cannot be updated in place")
            updated = np.array(mi.render(loaded, seed=i, spp=args.spp))
            t1 = time.perf_counter()
            fresh = np.array(mi.render(load(desc, mi), seed=i, spp=args.spp))
            t2 = time.perf_counter()
            identical &= bool(np.array_equal(updated, fresh))
            if i > 2:  # the first frames compile kernels
                updated_times.append(t1 - t)
                loaded_times.append(t2 - t1)
        u, r = statistics.median(updated_times), statistics.median(loaded_times)
        print(f"| {name} | {u:.3f} | {r:.3f} | {100 * (u - r) / r:+.1f} % | {'bit-identical' if identical else 'differ'} |")


if __name__ == "__main__":
    main()
