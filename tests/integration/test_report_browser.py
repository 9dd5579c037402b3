"""The HTML reports opened from disk in a real browser (Debian's headless chromium through
selenium): every ``<img>`` loads, the console logs no error, a screenshot is kept.

Needs the Debian packages ``chromium`` and ``chromium-driver`` (``scripts/setup`` installs them
when run as root) and PyPI's ``selenium`` (the ``test`` extra). Without them the tests skip and
say why; under ``CI=true`` they fail instead.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from spectralpose.mesh.io import save_mesh
from spectralpose.samples import figure_poses

#: Coarse sample poses: the pipeline in seconds.
RESOLUTION = 26
#: The browser window (CSS pixels) and the longest a page may take to load (seconds).
WINDOW = (1400, 1800)
PAGE_TIMEOUT_S = 60


def _need(what: str) -> None:
    if os.environ.get("CI") == "true":
        pytest.fail(f"browser check: {what}", pytrace=False)
    pytest.skip(f"browser check: {what}")


@pytest.fixture(scope="module")
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _need("selenium is not installed; pip install -e '.[test]'")
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if binary is None or driver_path is None:
        _need(
            "chromium or chromedriver not found; apt-get install chromium chromium-driver "
            "(scripts/setup does it as root)"
        )
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for arg in (
        "--headless=new",
        "--no-sandbox",  # root in a container
        "--disable-gpu",
        "--disable-dev-shm-usage",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(executable_path=driver_path))
    driver.set_page_load_timeout(PAGE_TIMEOUT_S)
    yield driver
    driver.quit()


def _cli(*args: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr


def _check_page(driver, page: Path, shot: Path) -> list[list]:
    """Open ``page`` from disk; every image loaded, no SEVERE console entry; a screenshot."""
    assert page.is_file(), page
    driver.get_log("browser")  # drop what earlier pages logged
    driver.get(page.resolve().as_uri())
    images = driver.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, "
        "i.naturalWidth, i.naturalHeight])"
    )
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    driver.save_screenshot(str(shot))
    assert shot.stat().st_size > 0
    broken = [i for i in images if not (i[1] and i[2] > 0 and i[3] > 0)]
    assert images, f"{page}: no <img> on the page"
    assert broken == [], f"{page}: images that did not load: {broken}"
    assert errors == [], f"{page}: console errors: {errors}"
    assert driver.title.startswith("spectralpose"), driver.title
    return images


@pytest.mark.slow
def test_demo_report_in_a_browser(browser, tmp_path):
    _cli("demo", "-o", str(tmp_path / "demo"), "--quiet", "--jobs", "1")
    page = tmp_path / "demo" / "report" / "index.html"
    images = _check_page(browser, page, tmp_path / "demo.png")
    shown = {Path(src).name for src, *_ in images}
    assert {"eigenfunctions.png", "curvature.png", "parts.png", "parts_poses.png"} <= shown
    print(f"demo report: {len(images)} images loaded; screenshot {tmp_path / 'demo.png'}")


@pytest.mark.slow
def test_batch_report_in_a_browser(browser, tmp_path):
    src = tmp_path / "in"
    (src / "quadruped").mkdir(parents=True)
    for i, fig in enumerate(figure_poses(2, kind="quadruped", seed=0, resolution=RESOLUTION)):
        save_mesh(src / "quadruped" / f"pose{i}.off", fig.mesh)
    (src / "humanoid").mkdir()
    humanoid = figure_poses(1, kind="humanoid", seed=1, resolution=RESOLUTION)[0]
    save_mesh(src / "humanoid" / "rest.off", humanoid.mesh)
    out = tmp_path / "batch"
    _cli(
        "batch",
        str(src),
        "-o",
        str(out),
        "--group-by",
        "folder",
        "--k-smooth",
        "30",
        "--jobs",
        "1",
        "--quiet",
    )
    images = _check_page(browser, out / "index.html", tmp_path / "batch.png")
    assert len(images) == 2  # one thumbnail per item: the model and the single file
    pages = sorted(out.glob("*/*/index.html"))
    assert len(pages) == 2, pages
    for page in pages:
        _check_page(browser, page, tmp_path / f"batch-{page.parent.name}.png")
    print(f"batch report: screenshots in {tmp_path}")


def test_the_check_sees_a_broken_image_and_a_console_error(browser, tmp_path):
    """The two checks can fail: a missing picture, and an error logged by the page."""
    (tmp_path / "a.html").write_text(
        "<!DOCTYPE html><html><head><title>spectralpose x</title></head>"
        '<body><img src="missing.png" alt="x"></body></html>\n',
        encoding="utf-8",
    )
    with pytest.raises(AssertionError, match="images that did not load"):
        _check_page(browser, tmp_path / "a.html", tmp_path / "a.png")
    (tmp_path / "b.html").write_text(
        "<!DOCTYPE html><html><head><title>spectralpose x</title></head><body>"
        '<img src="data:image/gif;base64,R0lGODlhAQABAAAAACwAAAAAAQABAAA=" alt="x">'
        '<script>console.error("broken page")</script></body></html>\n',
        encoding="utf-8",
    )
    with pytest.raises(AssertionError, match="console errors"):
        _check_page(browser, tmp_path / "b.html", tmp_path / "b.png")
