"""The recording in the real rerun web viewer (headless Chromium): it opens on frame 0 with the video painted.

Needs Debian's ``chromium`` and the ``playwright`` package (no browser
download: playwright drives the system Chromium); skipped otherwise.  The
viewer is served by ``rerun --serve-web`` on 127.0.0.1 and loads the .rrd
over HTTP from this test, like a file opened by a person (a streamed
recording would open in follow mode at its end instead).
"""

from __future__ import annotations

import functools
import shutil
import socket
import subprocess
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
playwright = pytest.importorskip("playwright.sync_api")
if not Path(CHROMIUM).exists() or shutil.which("rerun") is None:
    pytest.skip("needs Debian's chromium and the rerun CLI", allow_module_level=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _CORS(SimpleHTTPRequestHandler):
    def end_headers(self):
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, *args):
        pass


def _video_painted(img: np.ndarray) -> float:
    """Fraction of red (finger) pixels in the video view: the left ~13-53 % of the width, upper half."""
    h, w = img.shape[:2]
    view = img[int(0.12 * h):int(0.55 * h), int(0.13 * w):int(0.53 * w)].astype(int)
    return float(((view[..., 2] > 150) & (view[..., 1] < 90) & (view[..., 0] < 90)).mean())


def screenshot(rrd: Path, png: Path, *, until=lambda img: True, timeout_s: float = 120.0,
               size=(1600, 900)) -> np.ndarray:
    """Open ``rrd`` in the rerun web viewer in headless Chromium; screenshot every 5 s until ``until(img)``
    or ``timeout_s`` (a loaded 2-core machine renders slowly in software); returns the last one (BGR)."""
    import cv2

    srv = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_CORS, directory=str(rrd.parent)))
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{srv.server_address[1]}/{rrd.name}"
    port = _free_port()
    proc = subprocess.Popen(["rerun", "--serve-web", url, "--web-viewer-port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3)
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=[
                "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
            try:  # the browser is closed whatever happens: a leftover Chromium spins a core for ever
                page = browser.new_page(viewport={"width": size[0], "height": size[1]})
                page.goto(f"http://127.0.0.1:{port}/?url={quote(url, safe='')}&renderer=webgl")
                t0 = time.monotonic()
                img = None
                while True:
                    time.sleep(5)
                    try:
                        page.screenshot(path=str(png))
                        img = cv2.imread(str(png))
                    except playwright.TimeoutError:  # a loaded machine: try again until timeout_s
                        pass
                    if (img is not None and until(img)) or time.monotonic() - t0 > timeout_s:
                        break
            finally:
                browser.close()
        if img is None:
            raise AssertionError(f"no screenshot of the web viewer within {timeout_s:g} s")
    finally:
        proc.terminate()
        proc.wait(10)
        srv.shutdown()
    return img


def test_sample_recording_opens_on_the_video(tmp_path):
    from rotrack.analysis.pipeline import process_experiment

    sample = Path(__file__).resolve().parents[1] / "videos" / "sample"
    res = process_experiment(sample, out_dir=tmp_path)
    img = screenshot(res.recording, tmp_path / "viewer.png", until=lambda im: _video_painted(im) > 0.05)
    # the red fingers of the video's first frames are painted (10 % of the view on the sample; 0 on "No data")
    red = _video_painted(img)
    assert red > 0.05, f"video view not painted ({red:.3f} red); see {tmp_path / 'viewer.png'}"
