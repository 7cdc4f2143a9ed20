"""`render-anim view`: the server's routes against a real tiny render (a failed and a missing frame)
and a golden-check report beside it, the command's start and Ctrl-C, and the page in a real browser
(Debian's chromium, headless, driven by selenium through chromedriver)."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from renderfarm.checks.golden import CheckResult, FrameCheck, compare_images, write_report
from renderfarm.cli import main
from renderfarm.farm.folderlock import output_lock
from renderfarm.farm.jobfile import frames_spec, read_job, render_command, write_job
from renderfarm.farm.status import job_status
from renderfarm.viewer import headless
from renderfarm.viewer.server import start

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "swing.bsdl3"

pytestmark = pytest.mark.integration


def render_with_gaps(out: Path) -> Path:
    """Frames 0-4 of the swing at 48x48: frame 2 fails (its worker is killed, the farm's test hook),
    frame 3's file is deleted afterwards (missing)."""
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "2"}
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(SCENE), "--frames", "0:5", "--resolution", "48x48",
                        "--spp", "2", "--quality", "preview", "--out", str(out), "--retries", "0", "--no-movie",
                        "--workers", "1"], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 1, r.stderr
    (out / job_status(out, check_current=False).frames[3].file).unlink()
    return out


@pytest.fixture(scope="module")
def render_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """render/swing (the job) and render/check/swing (a failed check's report of the same scene),
    as `render-anim SCENE` and `render-anim check` lay them out."""
    render = tmp_path_factory.mktemp("viewer") / "render"
    render_with_gaps(render / "swing")
    golden = np.full((16, 16, 4), 0.5, np.float32)
    result = golden.copy()
    result[4:12, 4:12, :3] = 0.9  # a square the result has and the golden has not
    frame = FrameCheck(0.0, golden_rgba=golden, result_rgba=result, image=compare_images(golden, result))
    check = CheckResult("scenes/swing.bsdl3", "tests/golden/swing", "fail", [frame], variant="llvm_ad_rgb")
    write_report(check, render / "check" / "swing")
    return render


@pytest.fixture(scope="module")
def viewer(render_dir: Path):
    server, thread = start(render_dir / "swing")
    yield server
    server.shutdown()
    server.server_close()
    thread.join(10)


def get(server, path: str) -> tuple[int, str, bytes]:  # noqa: ANN001 - a ViewerServer
    try:
        with urllib.request.urlopen(server.url.rstrip("/") + path, timeout=30) as response:
            return response.status, response.headers["Content-Type"], response.read()
    except urllib.error.HTTPError as err:
        return err.code, err.headers["Content-Type"], err.read()


def test_routes(viewer, render_dir: Path) -> None:  # noqa: ANN001
    job = render_dir / "swing"
    assert viewer.url.startswith("http://127.0.0.1:")
    status, kind, body = get(viewer, "/api/job")
    data = json.loads(body)
    assert status == 200 and kind.startswith("application/json")
    assert data["kind"] == "job" and data["fps"] == 24.0 and data["variant"]
    assert [(f["label"], f["state"], f["has_file"]) for f in data["frames"]] == [
        ("0", "done", True), ("1", "done", True), ("2", "failed", False), ("3", "missing", False), ("4", "done", True)]
    assert "died" in data["frames"][2]["error"]
    assert data["reports"] == [{"name": "swing", "title": "render-anim check: scenes/swing.bsdl3"}]
    status, _, body = get(viewer, "/api/command?frames=2,3")
    assert json.loads(body) == {"command": render_command(str(SCENE), job.resolve(), [2.0, 3.0]), "spec": "2,3",
                                "current": 0, "force": False}
    name = data["frames"][0]["file"]
    status, kind, thumb = get(viewer, f"/thumb/{name}")
    assert status == 200 and kind == "image/png" and (job / ".thumbnails").is_dir()
    assert Image.open(io.BytesIO(thumb)).size == (48, 48)
    frames = [np.asarray(Image.open(io.BytesIO(get(viewer, f"/frame/{name}?exposure={s}")[2]))).mean() for s in (0, 2)]
    assert frames[1] > frames[0] * 1.2  # two stops brighter, from the float frame
    header = json.loads(get(viewer, f"/api/frame/{name}")[2])
    assert header["size"] == "48x48" and header["variant"] == data["variant"] and header["view"] == "srgb"
    assert get(viewer, "/sheet.png")[1] == "image/png"
    assert b"FAIL" in get(viewer, "/reports/swing/index.html")[2]
    for bad in ("/thumb/../swing/job.json", "/frame/%2e%2e/check/swing/index.html", f"/frame/{name}?exposure=nan",
                "/reports/../swing/index.html", "/static/../server.py", "/nothing"):
        status, kind, body = get(viewer, bad)
        assert status in (404, 422) and "error" in json.loads(body), bad
    # A request by another name for 127.0.0.1 (a DNS-rebinding page) gets nothing.
    request = urllib.request.Request(viewer.url + "api/job", headers={"Host": f"evil.example:{viewer.server_address[1]}"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=30)
    assert refused.value.code == 404


def test_a_check_report_folder_is_viewed_as_a_report(render_dir: Path) -> None:
    server, thread = start(render_dir / "check" / "swing")
    try:
        assert json.loads(get(server, "/api/job")[2]) == {"kind": "report", "name": "swing",
                                                          "title": "render-anim check: scenes/swing.bsdl3"}
        assert b"FAIL: scenes/swing.bsdl3" in get(server, "/report/index.html")[2]
        assert get(server, "/report/frame_+000000.000000_reference.png")[1] == "image/png"
        assert get(server, "/sheet.png")[0] == 404
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_view_prints_its_url_and_ctrl_c_ends_it(render_dir: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "renderfarm.cli", "view", str(render_dir / "swing"), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert url, line
        with urllib.request.urlopen(url.group(0) + "api/job", timeout=60) as response:
            assert json.loads(response.read())["kind"] == "job"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "viewer stopped" in out
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_view_refuses_what_it_cannot_show(tmp_path: Path, viewer) -> None:  # noqa: ANN001
    r = CliRunner().invoke(main, ["view", str(tmp_path), "--no-browser"])
    assert r.exit_code == 2 and "neither a render folder" in r.output and "Traceback" not in r.output
    port = viewer.server_address[1]
    r = CliRunner().invoke(main, ["view", str(viewer.folder), "--port", str(port), "--no-browser"])
    assert r.exit_code == 2 and f"cannot listen on 127.0.0.1:{port}: the port is in use" in r.output


# ---------------------------------------------------------------- in a real browser

@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory):
    why = headless.missing()
    if why:
        pytest.skip(f"no headless browser: {why}")
    driver = headless.chromium(tmp_path_factory.mktemp("chromium-profile"))
    yield driver
    driver.quit()


def element_pixels(driver, element) -> np.ndarray:  # noqa: ANN001 - selenium objects
    """The pixels of `element` in a screenshot of the window (scrolled into view first)."""
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", element)
    rect = driver.execute_script("const r = arguments[0].getBoundingClientRect(); "
                                 "return [r.left, r.top, r.right, r.bottom, window.devicePixelRatio];", element)
    shot = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")).astype(int)
    left, top, right, bottom = (round(v * rect[4]) for v in rect[:4])
    return shot[top:bottom, left:right]


def test_the_page_in_chromium(browser, viewer, render_dir: Path) -> None:  # noqa: ANN001
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    headless.grant_clipboard(browser, viewer.url)
    browser.get(viewer.url)
    assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
    assert headless.wait_for(browser, "document.body.dataset.thumbs == '3'")  # the three frames with files
    cells = browser.find_elements(By.CSS_SELECTOR, "#sheet .cell")
    assert [c.get_attribute("data-state") for c in cells] == ["done", "done", "failed", "missing", "done"]
    assert "2 failed" in cells[2].text and "3 missing" in cells[3].text

    # The thumbnails are really drawn: the swing's picture, not the page's background.
    pixels = element_pixels(browser, cells[0].find_element(By.TAG_NAME, "img"))
    assert pixels.shape[0] >= 150 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    assert (pixels[..., 1] > pixels[..., 0] + 40).mean() > 0.3  # the green ground
    background = element_pixels(browser, browser.find_element(By.TAG_NAME, "header"))[2, 2]
    assert (np.abs(pixels - background).sum(axis=-1) > 40).mean() > 0.5
    gap = element_pixels(browser, cells[3].find_element(By.CLASS_NAME, "placeholder"))
    assert (gap.max(axis=-1) - gap.min(axis=-1)).max() < 12  # a missing frame has no picture: greys only

    # Playing advances the shown frame, at the job's fps, through the gaps too.
    assert browser.find_element(By.ID, "fps").text == "24 fps"
    browser.find_element(By.ID, "play").click()
    seen = set()
    deadline = time.monotonic() + 20
    while len(seen) < 5 and time.monotonic() < deadline:
        seen.add(browser.execute_script("return document.body.dataset.frame"))
        time.sleep(0.01)
    assert seen == {"0", "1", "2", "3", "4"}
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script("return document.body.dataset.playing") == "0"

    # The exposure control asks the server for the frame at that exposure.
    browser.execute_script("const e = document.getElementById('exposure'); e.value = '1.5'; "
                           "e.dispatchEvent(new Event('input'));")
    browser.execute_script("window.scrollTo(0, 0)")
    ActionChains(browser).send_keys(Keys.HOME).perform()
    cells[0].click()
    assert "exposure=1.5" in browser.find_element(By.ID, "frame-img").get_attribute("src")
    assert headless.wait_for(browser, "document.getElementById('frame-img').naturalWidth") == 48
    assert not browser.find_element(By.ID, "gap").is_displayed()  # the picture, not a gap's notice
    assert headless.wait_for(browser, "document.querySelector('#provenance [data-field=\"recorded variant\"]')")
    provenance = browser.find_element(By.ID, "provenance").text
    assert "status done" in provenance and "seed" in provenance and "spp 2" in provenance

    # Two frames selected (a click, a shift-click): the exact command, on the page and in the clipboard.
    cells[2].click()
    assert browser.find_element(By.ID, "gap").text == "frame 2: failed"
    assert "worker" in browser.find_element(By.CSS_SELECTOR, "#provenance .error").text  # why it failed
    ActionChains(browser).key_down(Keys.SHIFT).click(cells[3]).key_up(Keys.SHIFT).perform()
    assert headless.wait_for(browser, "document.getElementById('command').dataset.frames == '2,3' && "
                                      "document.getElementById('copied').textContent")
    expected = render_command(str(SCENE), (render_dir / "swing").resolve(), [2.0, 3.0])
    assert browser.find_element(By.ID, "command").text == expected
    assert browser.find_element(By.ID, "selection-label").text == "2 frame(s) selected: re-render them with"
    assert "selected" in cells[2].get_attribute("class") and "selected" in cells[3].get_attribute("class")
    clipboard = browser.execute_async_script("const done = arguments[0]; "
                                             "navigator.clipboard.readText().then(done, (e) => done('error: ' + e));")
    assert clipboard == expected
    # A ctrl-click adds one more; the command follows.
    ActionChains(browser).key_down(Keys.CONTROL).click(cells[0]).key_up(Keys.CONTROL).perform()
    assert headless.wait_for(browser, "document.getElementById('command').dataset.frames == '0,2,3'")
    assert browser.find_element(By.ID, "command").text == render_command(
        str(SCENE), (render_dir / "swing").resolve(), [0.0, 2.0, 3.0], force=True)  # frame 0 is current
    assert browser.find_element(By.ID, "selection-label").text == (
        "3 frame(s) selected (1 of them done and current, which a run skips unless --force): re-render them with")
    assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]


def test_the_check_report_in_chromium(browser, viewer) -> None:  # noqa: ANN001
    from selenium.webdriver.common.by import By

    browser.get(viewer.url)
    assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
    link = browser.find_element(By.CSS_SELECTOR, "#reports a")
    assert link.text == "check report swing"
    link.click()
    assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
    assert browser.find_element(By.ID, "title").text == "render-anim check: scenes/swing.bsdl3"
    browser.switch_to.frame(browser.find_element(By.ID, "report-frame"))
    try:
        heading = headless.wait_for(browser, "document.querySelector('h1') && document.querySelector('h1').textContent")
        assert heading == "FAIL: scenes/swing.bsdl3"
        assert headless.wait_for(browser, "[...document.images].every((i) => i.complete && i.naturalWidth > 0)")
        assert len(browser.find_elements(By.TAG_NAME, "img")) >= 4
    finally:
        browser.switch_to.default_content()


def test_a_folder_without_a_job_file_in_chromium(browser, render_dir: Path, tmp_path: Path) -> None:  # noqa: ANN001
    """A folder rendered before job files (its manifest alone): the frames, marked, with the note why
    whether they are current is unknown."""
    import shutil

    from selenium.webdriver.common.by import By

    legacy = tmp_path / "legacy"
    shutil.copytree(render_dir / "swing", legacy, ignore=shutil.ignore_patterns(".thumbnails"))
    (legacy / "job.json").unlink()
    server, thread = start(legacy)
    try:
        browser.get(server.url)
        assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
        assert headless.wait_for(browser, "document.body.dataset.thumbs == '3'")
        assert "no job.json" in browser.find_element(By.ID, "problems").text
        states = [c.get_attribute("data-state") for c in browser.find_elements(By.CSS_SELECTOR, "#sheet .cell")]
        assert states == ["done", "done", "failed", "missing", "done"]
        assert "unknown" in browser.find_element(By.CSS_SELECTOR, "#provenance [data-field=current]").text
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_the_page_follows_a_render_that_goes_on(browser, tmp_path: Path) -> None:  # noqa: ANN001
    """A page opened while frames are still missing shows them once they are rendered, without a
    reload (it asks the server every 2 s), and keeps the frame the user looks at."""
    from selenium.webdriver.common.by import By

    out = tmp_path / "running"
    args = [sys.executable, "-m", "renderfarm.cli", str(SCENE), "--resolution", "32x32", "--spp", "1", "--quality",
            "preview", "--out", str(out), "--no-movie", "--workers", "1", "--retries", "0"]
    env = {**os.environ, "RENDER_ANIM_TEST_CRASH_FRAME": "2"}
    assert subprocess.run([*args, "--frames", "0:3"], capture_output=True, timeout=300, env=env).returncode == 1
    server, thread = start(out)
    try:
        browser.get(server.url)
        assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
        cells = browser.find_elements(By.CSS_SELECTOR, "#sheet .cell")
        assert [c.get_attribute("data-state") for c in cells] == ["done", "done", "failed"]
        cells[1].click()
        r = subprocess.run([*args, "--frames", "2"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert headless.wait_for(browser, "document.body.dataset.refreshed && [...document.querySelectorAll("
                                          "'#sheet .cell')].map((c) => c.dataset.state).join() == 'done,done,done'")
        assert headless.wait_for(browser, "document.body.dataset.thumbs == '3'")  # the new frame's picture too
        assert browser.execute_script("return document.body.dataset.frame") == "1"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_the_command_route_takes_a_frame_spec_of_the_job_s_frames(viewer, render_dir: Path) -> None:  # noqa: ANN001
    """QA: `?frames=0-5` answered "could not convert string to float: '0-5'", and `?frames=1e9` a
    command for a frame the job does not have. A frame spec is read as everywhere else; frames
    outside the job are refused (422), named."""
    job = (render_dir / "swing").resolve()
    status, _, body = get(viewer, "/api/command?frames=1-3")
    assert status == 200
    assert json.loads(body) == {"command": render_command(str(SCENE), job, [1.0, 2.0, 3.0], force=True),
                                "spec": "1-3", "current": 1, "force": True}
    status, _, body = get(viewer, "/api/command?frames=0:5:2")
    assert status == 200 and json.loads(body)["spec"] == "0-4x2"
    for query, said in (("0-5", "frame(s) 5 not in the job (its frames: 0-4)"),
                        ("1e9", "frame(s) 1e+09 not in the job"), ("2,3.5,7", "frame(s) 3.5,7 not in the job"),
                        ("abc", "frame spec 'abc'"), ("nan", "not a finite number")):
        status, _, body = get(viewer, f"/api/command?frames={query}")
        assert status == 422 and said in json.loads(body)["error"], (query, body)
    status, _, body = get(viewer, "/api/command?frames=")
    assert status == 200 and json.loads(body)["spec"] is None  # no frames: the job's own command


def test_a_damaged_frame_has_no_picture_in_the_viewer(render_dir: Path, tmp_path: Path) -> None:
    """QA: an emptied EXR counted as done. In the viewer it is missing, with the reason, and no
    picture is asked for; a failed frame's leftover file that is no EXR is not shown either."""
    import shutil

    folder = tmp_path / "damaged"
    shutil.copytree(render_dir / "swing", folder, ignore=shutil.ignore_patterns(".thumbnails"))
    frames = job_status(folder, check_current=False).frames
    (folder / frames[1].file).write_bytes(b"")
    (folder / frames[2].file).write_bytes(b"half a frame")  # the failed frame, as a killed writer left it
    server, thread = start(folder)
    try:
        data = json.loads(get(server, "/api/job")[2])
        assert [(f["state"], f["has_file"]) for f in data["frames"]] == [
            ("done", True), ("missing", False), ("failed", False), ("missing", False), ("done", True)]
        assert data["frames"][1]["error"] == "the file is damaged: it is empty"
        assert data["counts"]["missing"] == 2 and not data["complete"]
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_the_page_shows_a_running_render(browser, render_dir: Path, tmp_path: Path) -> None:  # noqa: ANN001
    """QA: nothing said that a render was running. /api/job says who holds the folder, the page
    says it (and offers the command for after that render ends), and follows it ending."""
    import shutil

    from selenium.webdriver.common.by import By

    folder = tmp_path / "running"
    shutil.copytree(render_dir / "swing", folder, ignore=shutil.ignore_patterns(".thumbnails"))
    server, thread = start(folder)
    try:
        assert json.loads(get(server, "/api/job")[2])["running"] is None
        browser.get(server.url)
        assert headless.wait_for(browser, "document.body.dataset.ready") == "job"
        assert not browser.find_element(By.ID, "running").is_displayed()
        with output_lock(folder):  # as a render holds it
            running = json.loads(get(server, "/api/job")[2])["running"]
            assert running["pid"] == os.getpid() and running["since"].endswith("Z")
            assert headless.wait_for(browser, "document.body.dataset.running == '1'")
            text = browser.find_element(By.ID, "running").text
            assert text.startswith(f"a render is running (pid {os.getpid()}, since ")
            assert browser.find_element(By.ID, "command").text.startswith(
                "# finishes the job once the running render ends:")
        assert headless.wait_for(browser, "document.body.dataset.running == '0'")  # it ended: the page follows
        assert not browser.find_element(By.ID, "running").is_displayed()
        assert browser.find_element(By.ID, "command").text.startswith("# finishes the job:")
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


def test_the_command_for_current_frames_has_force(viewer, render_dir: Path, tmp_path: Path) -> None:  # noqa: ANN001
    """QA: with a done, current frame selected the page offered `render-anim SCENE --frames 1 --out
    DIR`, which skips it ("1 of 1 frames are current and skipped"). When any selected frame is
    done and current the command has --force; failed, missing and stale frames need none."""
    import shutil

    job = (render_dir / "swing").resolve()
    for query, frames, current in (("1", [1.0], 1), ("0,1,4", [0.0, 1.0, 4.0], 3), ("1-3", [1.0, 2.0, 3.0], 1),
                                   ("2,3", [2.0, 3.0], 0)):
        status, _, body = get(viewer, f"/api/command?frames={query}")
        assert status == 200 and json.loads(body) == {
            "command": render_command(str(SCENE), job, frames, force=current > 0), "spec": frames_spec(frames),
            "current": current, "force": current > 0}, (query, body)
    assert "--force" not in json.loads(get(viewer, "/api/command?frames=")[2])["command"]  # the job's own command
    # A stale frame is rendered by a plain run: no --force for it.
    scene = tmp_path / "swing.bsdl3"
    scene.write_text(SCENE.read_text().replace("background [.3,.3,.3];", "background [.4,.4,.4];"))
    folder = tmp_path / "stale"
    shutil.copytree(render_dir / "swing", folder, ignore=shutil.ignore_patterns(".thumbnails"))
    write_job(folder, dataclasses.replace(read_job(folder), scene=str(scene)))
    from renderfarm.viewer.jobdata import command_json

    assert job_status(folder).frames[1].state == "stale"
    assert command_json(folder, "1") == {"command": render_command(str(scene), folder.resolve(), [1.0]),
                                         "spec": "1", "current": 0, "force": False}


def test_the_stills_summary_names_the_view_once_or_counts_each() -> None:
    """QA: `stills j1` said "4 still(s) in j1-stills (view 4 srgb)". The summary the command prints
    (renderfarm.io.stills.StillsReport.summary) names one view, or counts frames by view."""
    from collections import Counter

    from renderfarm.io.stills import StillsReport

    paths = [Path("j1-stills") / f"swing.{k:04d}.png" for k in range(4)]
    assert StillsReport(paths, Counter(srgb=4)).summary() == "4 still(s) in j1-stills, view srgb"
    assert StillsReport(paths, Counter(srgb=3, booga=1)).summary() == "4 still(s) in j1-stills, views: 3 srgb, 1 booga"
    assert StillsReport().summary() == "no stills written"
