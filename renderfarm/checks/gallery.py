"""A contact sheet of scenes rendered small (`make gallery`): the quickest way to see that the
corpus looks like what the original drew.

    python -m renderfarm.checks.gallery [SCENE_OR_FOLDER ...] [--size 160] [--spp 16] [--out gallery.png]
                                        [--view srgb|booga]

Each tile is shown through the view its frame records (the render's default) unless --view says.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from bsdl.errors import BSDLError
from bsdl.parser import parse
from bsdl.pose import pose
from renderfarm.frame.render import render_frame
from renderfarm.io.exr import read_exr
from renderfarm.io.tonemap import to_display8, write_png
from renderfarm.io.views import VIEWS, header_view
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

DEFAULT_CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"  # beside the checkout


def _scenes(args: list[str]) -> list[Path]:
    roots = [Path(a) for a in args] or [DEFAULT_CORPUS]
    out: list[Path] = []
    for root in roots:
        out.extend(sorted(root.rglob("*.bsdl3")) if root.is_dir() else [root])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--frame", type=float, default=0.0)
    ap.add_argument("--out", default="gallery.png")
    ap.add_argument("--view", choices=VIEWS, default=None)
    args = ap.parse_args(argv)
    choice = backend.choose("auto")
    mi = backend.activate(choice)
    tiles: list[np.ndarray] = []
    names: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in _scenes(args.scenes):
            try:
                scene = parse(path)
                if pose(scene, args.frame).camera is None:
                    continue
                result = render_frame(scene, args.frame, RenderSettings(spp=args.spp, resolution=(args.size, args.size)),
                                      Path(tmp) / "frame.exr", mi, variant=choice.variant)
            except BSDLError:
                continue  # fragments for #include
            image, header = read_exr(result.path)
            tiles.append(to_display8(image[..., :3], args.view or header_view(header, result.path)))
            names.append(str(path))
    if not tiles:
        print("no renderable scenes", file=sys.stderr)
        return 1
    cols = math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / cols)
    gap = 2
    sheet = np.full((rows * (args.size + gap), cols * (args.size + gap), 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * (args.size + gap): r * (args.size + gap) + args.size,
              c * (args.size + gap): c * (args.size + gap) + args.size] = tile
    write_png(args.out, sheet)
    index = Path(args.out).with_suffix(".txt")
    index.write_text("".join(f"{i // cols + 1},{i % cols + 1}\t{name}\n" for i, name in enumerate(names)))
    print(f"{args.out}: {len(tiles)} scenes ({variant_text(choice.variant)}); index in {index}")
    return 0


def variant_text(variant: str) -> str:
    return f"variant {variant}"


if __name__ == "__main__":
    sys.exit(main())
