"""The HTML report's 3D views render in headless Chromium without console errors."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from csgsynth.report.viewer import render_page

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _page(tmp_path):
    box = trimesh.creation.box((2, 2, 1))
    tube = trimesh.creation.annulus(0.5, 1.0, 2.0)
    page = render_page("test report", "<p>tables</p>", [
        {"name": "part", "caption": "input vs ours", "scad": "cube(1);",
         "meshes": [("input", box.vertices, box.faces), ("ours", tube.vertices, tube.faces)]},
    ])
    path = tmp_path / "report.html"
    path.write_text(page)
    return path


def _run(tmp_path, *args):
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_page_loads_without_console_errors_and_draws_the_models(tmp_path):
    page = _page(tmp_path)
    log = _run(tmp_path, "--enable-logging=stderr", "--v=0", "--dump-dom", page.as_uri())
    console = [line for line in log.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console
    assert "<canvas" in log.stdout

    shot = tmp_path / "shot.png"
    _run(tmp_path, f"--screenshot={shot}", "--window-size=900,700", page.as_uri())
    image = trimesh.util.wrap_as_stream(shot.read_bytes())
    from PIL import Image

    pixels = np.asarray(Image.open(image).convert("RGB")).astype(int)
    # Shaded mesh pixels are coloured (tan for the input, blue for ours); text and
    # background are grey, so a blank canvas has no saturated pixels at all.
    saturation = pixels.max(axis=2) - pixels.min(axis=2)
    warm = (pixels[..., 0] > pixels[..., 2] + 30) & (saturation > 30)
    cool = (pixels[..., 2] > pixels[..., 0] + 30) & (saturation > 30)
    assert warm.mean() > 0.01 and cool.mean() > 0.01


def test_page_is_self_contained(tmp_path):
    text = _page(tmp_path).read_text()
    assert not re.search(r"""(src|href)=["']?https?:""", text)
    assert "csgsynth-data" in text
