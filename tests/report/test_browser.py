"""The HTML report opens in headless Chromium and its figures render (not blank)."""

import re
import shutil
import subprocess

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
WINDOW = (1280, 2400)

pytestmark = pytest.mark.browser


def _chromium(tmp_path, *args):
    profile = tmp_path / "profile"
    profile.mkdir(exist_ok=True)
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}", "--hide-scrollbars",
           "--virtual-time-budget=5000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90)


@pytest.fixture(scope="module")
def browser_run(report_dir, tmp_path_factory):
    if not shutil.which(CHROMIUM):
        pytest.fail(f"headless chromium not found at {CHROMIUM} (Debian package 'chromium')")
    tmp = tmp_path_factory.mktemp("chromium")
    url = (report_dir / "report.html").as_uri()
    dom = _chromium(tmp, "--dump-dom", url)
    shot = tmp / "report.png"
    _chromium(tmp, f"--screenshot={shot}", url)
    return dom.stdout, shot


def test_every_embedded_figure_decodes_in_the_browser(browser_run):
    dom, _ = browser_run
    body = re.search(r"<body[^>]*>", dom).group(0)
    total = int(re.search(r'data-images-total="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', body).group(1))
    assert total == 7 and loaded == total


def test_screenshot_shows_plotted_content_inside_figure_areas(browser_run):
    import cv2

    dom, shot = browser_run
    image = cv2.imread(str(shot))
    assert image is not None, "chromium wrote no screenshot"
    height, width = image.shape[:2]
    rects = [tuple(map(int, r.split(","))) for r in re.findall(r'data-rect="([-\d,]+)"', dom)]
    visible = [(x, y, w, h) for x, y, w, h in rects if y + h <= height and w > 100 and h > 100]
    assert len(visible) >= 2, f"no figure laid out inside the {width}x{height} screenshot: {rects}"
    for x, y, w, h in visible:
        area = image[y : y + h, x : x + w].astype(int)
        non_white = np.mean(np.any(area < 235, axis=2))
        # plotted lines in the paper's colours: strongly saturated pixels exist
        saturated = np.mean(area.max(axis=2) - area.min(axis=2) > 80)
        assert non_white > 0.03, f"figure at {x},{y} is blank ({non_white:.3%} non-white)"
        assert saturated > 0.002, f"figure at {x},{y} has no coloured plot lines ({saturated:.3%})"
    # and the page outside figures is the white report background
    assert np.mean(image[5:20, 5:40] > 240) > 0.9
