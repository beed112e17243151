"""Keep a page open in headless Chromium until SIGTERM (bench/bench_view.py's operator):
python bench/browse.py URL [CPU,...] (the CPUs Chromium may use; default all)"""

import os
import signal
import sys
import threading

from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--disable-quic", "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader"]


def main() -> None:
    if len(sys.argv) > 2:
        os.sched_setaffinity(0, {int(c) for c in sys.argv[2].split(",")})
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(sys.argv[1])
        while not stop.is_set():
            page.wait_for_timeout(500)       # the page renders as data comes
        browser.close()


if __name__ == "__main__":
    main()
