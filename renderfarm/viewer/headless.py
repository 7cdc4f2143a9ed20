"""A headless Chromium driven by Selenium, to look at the viewer's page as a user's browser does:
its browser test (tests/renderfarm/test_viewer.py) and the README's screenshot (docs/viewer_shot.py).

Debian's packages (`apt-get install chromium chromium-driver`): /usr/bin/chromium and
/usr/bin/chromedriver, found on PATH. Selenium is given the driver's path, so its Selenium Manager
never tries to download one. The flags keep Chromium off the network it would otherwise call at
start (updates, sync, field trials, QUIC): on a closed network those calls are refused and the
browser's own connections, to the viewer on 127.0.0.1 too, were refused with them.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage")
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def missing() -> str | None:
    """Why no headless browser can be driven here (None when one can): what to install."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    if not any(shutil.which(name) for name in CHROMIUM_NAMES):
        return "no chromium on PATH (Debian: apt-get install chromium chromium-driver)"
    if not shutil.which("chromedriver"):
        return "no chromedriver on PATH (Debian: apt-get install chromium-driver)"
    return None


def chromium(profile: Path, width: int = 1280, height: int = 900) -> Any:
    """A headless Chromium (a selenium WebDriver) with a fresh profile in `profile` and a window
    of `width` x `height` pixels; quit() it when done."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    why = missing()
    if why:
        from renderfarm.errors import RenderError

        raise RenderError(f"cannot start a headless browser: {why}")
    options = webdriver.ChromeOptions()
    options.binary_location = next(shutil.which(n) for n in CHROMIUM_NAMES if shutil.which(n))
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(executable_path=shutil.which("chromedriver")))


def grant_clipboard(driver: Any, url: str) -> None:
    """Let the page at `url` read and write the clipboard without asking (DevTools protocol)."""
    origin = url.split("/", 3)
    driver.execute_cdp_cmd("Browser.grantPermissions", {"origin": "/".join(origin[:3]),
                                                        "permissions": ["clipboardReadWrite", "clipboardSanitizedWrite"]})


def wait_for(driver: Any, script: str, timeout: float = 20.0) -> Any:
    """The first truthy value of the JavaScript expression `script` (e.g. "document.body.dataset.ready"),
    polled; a TimeoutException after `timeout` seconds."""
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(lambda d: d.execute_script(f"return {script}"))
