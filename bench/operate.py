"""Operating a job: what `render-anim status` costs on a long plan, how close `--dry-run`'s
estimate comes to the render it describes, and what the job file adds to a run that renders
nothing (every frame current), all through the real command line.

    .venv/bin/python bench/operate.py [--plan 1000] [--frames 48] [--size 128] [--repeats 3]

1. status: a job of --plan frames of the swing (a tenth of them rendered at 16x16, the rest
   planned), `render-anim status OUT --json` timed; the frames' fingerprints are what it costs.
2. dry run against the real run: `--dry-run` of --frames frames at --size, then the render
   itself, into a fresh folder each repeat; the estimate and the real wall time side by side.
3. a re-run that finds every frame current (the job file read, fingerprints, the movie found
   unchanged and not encoded again): its wall time.
Medians of --repeats; nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWING = ROOT / "scenes" / "swing.bsdl3"


def cli(*args: str) -> tuple[float, subprocess.CompletedProcess]:
    """(wall seconds, the finished process) of one render-anim command."""
    started = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True, cwd=ROOT)
    if r.returncode not in (0, 1):
        raise SystemExit(f"render-anim {' '.join(args)} failed:\n{r.stderr}")
    return time.perf_counter() - started, r


def bench_status(plan: int, repeats: int, tmp: Path) -> dict:
    out = tmp / "long"
    cli(str(SWING), "-f", f"0-{plan - 1}", "--resolution", "16x16", "--spp", "1", "--quality", "preview", "-o",
        str(out), "--no-movie", "-q", "--dry-run")  # the plan alone: nothing written
    rendered = max(1, plan // 10)
    cli(str(SWING), "-f", f"0-{rendered - 1}", "--resolution", "16x16", "--spp", "1", "--quality", "preview",
        "-o", str(out), "--no-movie", "-q")
    # The plan grows to --plan frames without rendering them: the job file's plan is what status reads.
    job = json.loads((out / "job.json").read_text())
    job["frames"].append(f"0-{plan - 1}")
    (out / "job.json").write_text(json.dumps(job))
    times = []
    for _ in range(repeats):
        seconds, r = cli("status", str(out), "--json")
        times.append(seconds)
    counts = json.loads(r.stdout)["counts"]
    return {"plan": plan, "counts": counts, "seconds": statistics.median(times)}


def bench_dry_run(frames: int, size: int, repeats: int, tmp: Path) -> dict:
    estimates, reals, reruns = [], [], []
    for k in range(repeats):
        out = tmp / f"shot{k}"
        args = [str(SWING), "-f", f"0:{frames}", "--resolution", f"{size}x{size}", "-o", str(out), "-q"]
        _, r = cli(*args, "--dry-run", "--log-json")
        estimates.append(json.loads(r.stdout.splitlines()[-1])["estimate_seconds"])
        real, _ = cli(*args)
        reals.append(real)
        again, r = cli(*args)
        reruns.append(again)
    return {"frames": frames, "size": size, "estimate": statistics.median(estimates),
            "real": statistics.median(reals), "rerun": statistics.median(reruns)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plan", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        status = bench_status(a.plan, a.repeats, Path(tmp))
        dry = bench_dry_run(a.frames, a.size, a.repeats, Path(tmp))
    done = status["counts"]["done"]
    print(f"status of a {status['plan']}-frame plan ({status['counts']}): {status['seconds']:.2f} s, the command's "
          f"start-up included (the {done} done frames are fingerprinted to tell current from stale)")
    print(f"dry run of {dry['frames']} frames at {dry['size']}x{dry['size']}: estimate {dry['estimate']:.1f} s, "
          f"real run {dry['real']:.1f} s (estimate / real {dry['estimate'] / dry['real']:.2f}); "
          f"a re-run with every frame current: {dry['rerun']:.2f} s")


if __name__ == "__main__":
    main()
