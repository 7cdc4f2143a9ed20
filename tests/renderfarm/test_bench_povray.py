"""bench/povray.py at a tiny size: POV-Ray and render-anim side by side in one run, a configuration
that cannot run reported as unavailable instead of ending the run (timings are not asserted)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from bench.povray import frame_spec, integrator_args, parse_config, pov_png  # noqa: E402


def test_configurations_name_their_integrator_and_reference_options() -> None:
    assert parse_config("final=--quality final") == ("final", ["--quality", "final"])
    assert integrator_args(["--quality", "final"]) == ("path", [])
    assert integrator_args(["--integrator", "whitted", "--spp", "4"]) == ("whitted", ["--integrator", "whitted"])
    assert integrator_args(["--compat", "booga"]) == ("whitted", ["--compat", "booga"])
    assert integrator_args(["--compat", "booga", "--integrator", "path"]) == (
        "path", ["--compat", "booga", "--integrator", "path"])
    assert frame_spec(48) == "0:24.0:0.5"
    assert pov_png(Path("p"), 3, 48).name == "swing_pov_03.png"
    with pytest.raises(Exception, match="NAME=OPTIONS"):
        parse_config("--spp 4")


@pytest.mark.integration
@pytest.mark.skipif(shutil.which("povray") is None, reason="povray is not installed")
def test_a_tiny_side_by_side_run_reports_every_configuration(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "bench/povray.py", "--frames", "2", "--size", "16", "--no-larger",
                        "--ref-dir", str(tmp_path), "--config", "raw=--spp 2 --no-denoise",
                        "--config", "nosuch=--integrator nosuch --spp 1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    table = {line.split("|")[1].strip(): line for line in r.stdout.splitlines() if line.startswith("| ")}
    pov = next(line for name, line in table.items() if name.startswith("POV-Ray"))
    assert "1.00x" in pov
    cells = [c.strip() for c in table["raw"].split("|")]
    assert cells[2] == "path 1024 spp" and float(cells[3]) > 0 and cells[4].endswith("x") and 0 <= float(cells[5]) < 1
    assert "2 spp, depth 6, raw" in table["raw"]
    assert "unavailable" in table["nosuch"] and "Traceback" not in r.stdout + r.stderr
