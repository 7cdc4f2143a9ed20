"""The contact sheet (`render-anim sheet`, renderfarm.io.sheet) of a real tiny render with a failed
and a missing frame, and its thumbnail cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from renderfarm.cli import main
from renderfarm.farm.status import job_status
from renderfarm.io.sheet import BACKGROUND, MARKS, THUMBNAIL_DIR, layout_for, thumbnail

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "swing.bsdl3"


def render_with_gaps(out: Path) -> Path:
    """Frames 0-4 of the swing at 48x48: frame 2 fails (its worker is killed, the farm's test hook)
    and frame 3's file is deleted afterwards (missing)."""
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "2"}
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(SCENE), "--frames", "0:5", "--resolution", "48x48",
                        "--spp", "2", "--quality", "preview", "--out", str(out), "--retries", "0", "--no-movie",
                        "--workers", "1"], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 1, r.stderr
    frame3 = next(f for f in job_status(out, check_current=False).frames if f.frame == 3.0)
    (out / frame3.file).unlink()
    return out


@pytest.fixture(scope="module")
def job(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return render_with_gaps(tmp_path_factory.mktemp("sheet") / "swing")


pytestmark = pytest.mark.integration


def test_sheet_grid_size_and_marks(job: Path) -> None:
    r = CliRunner().invoke(main, ["sheet", str(job), "--columns", "3"])
    assert r.exit_code == 0, r.output
    path = job.parent / "swing-sheet.png"  # the default: beside the folder
    assert f"sheet: {path} (3 x 2 frames: 3 done, 1 failed, 1 missing)" in r.output
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    layout = layout_for(5, 160, 3)
    assert (image.shape[1], image.shape[0]) == layout.size == (8 + 3 * 168, 28 + 8 + 2 * (160 + 30 + 8))

    def box(i: int) -> np.ndarray:
        left, top, right, bottom = layout.box(i)
        return image[top:bottom, left:right]

    for i in (0, 1, 4):  # done: a real picture in the box (the swing's green ground, many colours)
        inner = box(i)[10:-10, 10:-10]
        assert len(np.unique(inner.reshape(-1, 3), axis=0)) > 20
        assert (np.abs(inner - BACKGROUND).sum(axis=-1) > 30).mean() > 0.5
    failed, missing = box(2), box(3)
    red, grey = MARKS["failed"][0], MARKS["missing"][0]
    assert (failed[:, 0] == red).all() and (failed[0] == red).all()  # a red border all round...
    assert (missing[:, 0] == grey).all()
    assert len(np.unique(missing[20:-20, 20:60].reshape(-1, 3), axis=0)) <= 6  # ...and no picture, a cross
    # The word under the failed frame is drawn in the mark's colour; none under a done one.
    left, _, right, bottom = layout.box(2)
    caption = image[bottom:bottom + layout.caption, left:right]
    assert (np.abs(caption - red).sum(axis=-1) < 60).sum() > 20
    left, _, right, bottom = layout.box(0)
    caption = image[bottom:bottom + layout.caption, left:right]
    assert (np.abs(caption - red).sum(axis=-1) < 60).sum() == 0


def test_sheet_output_option_and_a_folder_without_a_job_file(job: Path, tmp_path: Path) -> None:
    legacy = tmp_path / "legacy"
    shutil.copytree(job, legacy, ignore=shutil.ignore_patterns(THUMBNAIL_DIR))
    (legacy / "job.json").unlink()  # as folders rendered before job files: the manifest alone
    r = CliRunner().invoke(main, ["sheet", str(legacy), "-o", str(tmp_path / "mail.png"), "--size", "64"])
    assert r.exit_code == 0, r.output
    assert Image.open(tmp_path / "mail.png").size == layout_for(5, 64).size  # the plan: the recorded frames
    assert "3 done, 1 failed, 1 missing" in r.output


def test_sheet_of_a_folder_that_is_no_render_is_one_error(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["sheet", str(tmp_path)])
    assert r.exit_code == 2
    assert "not a render folder" in r.output and "Traceback" not in r.output


def test_thumbnails_are_cached_until_the_frame_changes(job: Path) -> None:
    exr = next(job.glob("*.exr"))
    first = thumbnail(exr, 32)
    assert first.parent == job / THUMBNAIL_DIR and Image.open(first).size == (24, 24)  # 48 / 2: whole blocks
    made = first.stat().st_ino, first.stat().st_mtime_ns
    assert thumbnail(exr, 32) == first and (first.stat().st_ino, first.stat().st_mtime_ns) == made  # not made again
    stat = exr.stat()
    os.utime(exr, ns=(stat.st_atime_ns, stat.st_mtime_ns + 5_000_000_000))  # re-rendered: a new file time
    assert thumbnail(exr, 32) == first
    assert first.stat().st_ino != made[0] and first.stat().st_mtime_ns == exr.stat().st_mtime_ns


def test_the_sheet_is_written_in_the_format_its_suffix_names(job: Path, tmp_path: Path) -> None:
    """QA: `sheet DIR -o s.jpg` wrote PNG bytes under a .jpg name. Each suffix Pillow writes gets its
    format; a suffix that names none is refused before anything is made or written."""
    for name, fmt in (("s.jpg", "JPEG"), ("s.JPEG", "JPEG"), ("s.webp", "WEBP"), ("s.png", "PNG")):
        r = CliRunner().invoke(main, ["sheet", str(job), "-o", str(tmp_path / name), "--size", "64"])
        assert r.exit_code == 0, r.output
        with Image.open(tmp_path / name) as image:
            assert image.format == fmt and image.size == layout_for(5, 64).size, name
    for name in ("s.xyz", "sheet"):
        r = CliRunner().invoke(main, ["sheet", str(job), "-o", str(tmp_path / name)])
        assert r.exit_code == 2 and "cannot tell which image format to write" in r.output, r.output
        assert "name it .png, .jpg or .webp" in r.output and "Traceback" not in r.output
        assert not (tmp_path / name).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.JPEG", "s.jpg", "s.png", "s.webp"]  # no temporary left


def test_an_emptied_frame_is_no_done_frame_on_the_sheet(job: Path, tmp_path: Path) -> None:
    """QA: an emptied EXR (`: > frame.exr`) counted as done and current. It is missing, drawn as a
    gap (no thumbnail: it has no picture)."""
    damaged = tmp_path / "damaged"
    shutil.copytree(job, damaged, ignore=shutil.ignore_patterns(THUMBNAIL_DIR))
    frame1 = next(f for f in job_status(damaged, check_current=False).frames if f.frame == 1.0)
    (damaged / frame1.file).write_bytes(b"")
    r = CliRunner().invoke(main, ["sheet", str(damaged), "--columns", "5", "-o", str(tmp_path / "s.png")])
    assert r.exit_code == 0, r.output
    assert "(5 x 1 frames: 2 done, 1 failed, 2 missing)" in r.output
    image = np.asarray(Image.open(tmp_path / "s.png").convert("RGB")).astype(int)
    left, top, right, bottom = layout_for(5, 160, 5).box(1)
    cell = image[top:bottom, left:right]
    assert (cell[:, 0] == MARKS["missing"][0]).all()  # the missing frame's border...
    assert len(np.unique(cell[20:-20, 20:60].reshape(-1, 3), axis=0)) <= 6  # ...and a cross, no picture
    assert not (damaged / THUMBNAIL_DIR / f"{Path(frame1.file).stem}.160.png").exists()
