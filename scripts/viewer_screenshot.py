"""What a user sees: serve a recording with the rerun web viewer, open it in headless
Chromium, save a screenshot and report the browser console's errors.

Run: ``python scripts/viewer_screenshot.py sim.rrd --out docs/figures/viewer_simulate.png``
(the recording, e.g. from ``nes-env simulate --speed 18.8 --theta0 0.05 --duration 10
--record sim.rrd``). Needs Debian's ``chromium`` (``apt-get install chromium``, or
``--chromium PATH``) and the ``playwright`` Python package driving it by its executable
path (no browser download). Exit 0: the viewer loaded the recording and logged no error;
1: it logged errors (printed); 2: bad input or no Chromium.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nes_env.cli.parsing import run_reporting
from nes_env.files import atomic_output, check_output
from nes_env.params import ParameterError
from nes_env.recording.writer import _rerun_cli

# what Chromium needs headless on a machine with a closed network and no GPU: WebGL from
# SwiftShader, no background connections
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]
LOCAL = "http://127.0.0.1:"


def find_chromium(given: str | None = None) -> str | None:
    """The Chromium executable: ``given``, $CHROMIUM, or Debian's on the PATH."""
    for candidate in (given, os.environ.get("CHROMIUM"), shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(recording: Path):
    """Start ``rerun RECORDING --serve-web`` on free ports; (process, viewer URL)."""
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([*_rerun_cli(), str(recording), "--serve-web",
                             "--web-viewer-port", str(web), "--port", str(grpc),
                             "--bind", "127.0.0.1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=1).close()
            return proc, url
        except OSError:
            if proc.poll() is not None:
                break
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the rerun web viewer did not start")


def screenshot(recording: Path, out: Path | None, *, chromium: str, width: int = 1600,
               height: int = 1000, settle: float = 15.0, overwrite: bool = False
               ) -> list[str]:
    """Open the recording in the web viewer in headless Chromium, wait ``settle`` seconds
    for it to load and draw, save a PNG to ``out`` (atomically); return the console's
    errors, and one if the viewer never received the recording.

    What the viewer asks of the internet (fonts, its release check, telemetry, the
    examples' list) is answered "404" here, as a closed network would, and the console's
    reports of those answers are not counted: every other error is."""
    from playwright.sync_api import sync_playwright

    proc, url = serve(recording)
    grpc = url.rsplit("%3A", 1)[1].split("%2F")[0]
    errors: list[str] = []
    served: list[int] = []

    def offline(route):
        if route.request.url.startswith(LOCAL):
            route.continue_()
        else:
            route.fulfill(status=404, body="")

    def console(message):
        source = message.location.get("url") or ""
        if message.type != "error" or ("status of 404" in message.text
                                       and not source.startswith(LOCAL)):
            return  # not an error, or this page's own answer to an off-machine request
        errors.append(message.text.splitlines()[0])

    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True,
                                         args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.route("**/*", offline)
            page.on("console", console)
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.on("response", lambda r: r.url.startswith(f"{LOCAL}{grpc}/")
                    and served.append(r.status))
            page.goto(url, wait_until="load", timeout=60_000)
            page.wait_for_selector("canvas", timeout=60_000)
            page.wait_for_timeout(settle * 1000)
            if 200 not in served:
                errors.append(f"the viewer received nothing from the recording's server "
                              f"(responses: {served})")
            if out is not None:  # the temporary file keeps the suffix
                with atomic_output(out, overwrite=overwrite, name="out") as tmp:
                    page.screenshot(path=str(tmp), timeout=120_000)  # software GL is slow
            browser.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return errors


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", help="an .rrd file")
    p.add_argument("--out", default=None, help="the screenshot (PNG)")
    p.add_argument("--chromium", default=None, help="Chromium's executable")
    p.add_argument("--width", type=int, default=1600)
    p.add_argument("--height", type=int, default=1000)
    p.add_argument("--settle", type=float, default=15.0,
                   help="seconds to let the viewer load and draw (default 15)")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    recording = Path(args.recording)
    if not recording.is_file() or recording.suffix != ".rrd":
        raise ParameterError("recording", args.recording, "an existing .rrd file")
    for name in ("width", "height"):
        if not 200 <= getattr(args, name) <= 4000:
            raise ParameterError(name, getattr(args, name), "[200, 4000] pixels")
    if not 0 <= args.settle <= 300:
        raise ParameterError("settle", args.settle, "[0, 300] s")
    out = None if args.out is None else check_output(args.out, overwrite=args.overwrite,
                                                      name="out", suffix=".png")
    chromium = find_chromium(args.chromium)
    if chromium is None:
        raise ParameterError("chromium", args.chromium, "a Chromium executable (apt-get "
                             "install chromium)")
    errors = screenshot(recording, out, chromium=chromium, width=args.width,
                        height=args.height, settle=args.settle, overwrite=args.overwrite)
    for e in errors:
        print(f"console error: {e}", file=sys.stderr)
    if out is not None:
        print(f"wrote {out}")
    return 1 if errors else 0


if __name__ == "__main__":
    code, rc = run_reporting("viewer_screenshot.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
