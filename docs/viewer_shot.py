"""The README's screenshot of `render-anim view` (docs/viewer.png): renders twelve frames of the swing
at 128x128 with one failing (the farm's test hook kills its worker), opens the viewer in a headless
Chromium (renderfarm.viewer.headless), selects the failed frame and its neighbour, and saves the
window as a palette PNG (< 200 KB).

    .venv/bin/python docs/viewer_shot.py [--out docs/viewer.png]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def render(out: Path) -> None:
    shutil.rmtree(out, ignore_errors=True)
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "7"}
    subprocess.run([sys.executable, "-m", "renderfarm.cli", str(ROOT / "scenes" / "swing.bsdl3"), "--frames", "0:12",
                    "--resolution", "128x128", "--spp", "8", "--quality", "preview", "--out", str(out),
                    "--retries", "0", "--no-movie", "-q"], env=env, check=False, capture_output=True)


def shoot(folder: Path, png: Path) -> None:
    import io

    from PIL import Image
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    from renderfarm.viewer import headless
    from renderfarm.viewer.server import start

    server, thread = start(folder)
    with tempfile.TemporaryDirectory(prefix="render-anim-chromium-") as profile:
        driver = headless.chromium(Path(profile), 1200, 1160)
        try:
            # The page's size exactly (a window size includes whatever the browser keeps for itself).
            driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                                   {"width": 1200, "height": 1110, "deviceScaleFactor": 1, "mobile": False})
            headless.grant_clipboard(driver, server.url)
            driver.get(server.url)
            headless.wait_for(driver, "document.body.dataset.ready")
            headless.wait_for(driver, "document.body.dataset.thumbs == '11'")
            cells = driver.find_elements(By.CSS_SELECTOR, "#sheet .cell")
            cells[6].click()
            ActionChains(driver).key_down(Keys.SHIFT).click(cells[7]).key_up(Keys.SHIFT).perform()
            headless.wait_for(driver, "document.getElementById('copied').textContent")
            cells[7].click()  # the failed frame in the player: its error in the provenance
            ActionChains(driver).key_down(Keys.SHIFT).click(cells[6]).key_up(Keys.SHIFT).perform()
            headless.wait_for(driver, "document.getElementById('command').dataset.frames == '6,7'")
            driver.execute_script("window.scrollTo(0, 0)")
            shot = Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")
        finally:
            driver.quit()
            server.shutdown()
            server.server_close()
            thread.join(10)
    png.parent.mkdir(parents=True, exist_ok=True)
    shot.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    print(f"{png}: {shot.width}x{shot.height}, {png.stat().st_size // 1024} KB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "viewer.png")
    args = parser.parse_args()
    folder = Path(tempfile.gettempdir()) / "render-anim-viewer" / "swing"
    render(folder)
    shoot(folder, args.out)


if __name__ == "__main__":
    main()
