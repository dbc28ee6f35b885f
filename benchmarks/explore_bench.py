"""The explorer on a 300 × 300 atlas: what the browser fetches to open the page, how long it
takes to open, and how long a click takes, in a real headless Chromium (Debian's chromium and
chromium-driver) against a real `hopperlab explore --serve` process.

    python benchmarks/explore_bench.py [--atlas DIR] [--loads 5]

Without ``--atlas`` it makes the kangaroo's 300 × 300 atlas (k 5–14, β2 62°–82°, every
boundary) in out/bench/atlas300 on every core, once (about two minutes on two cores), and
reuses it afterwards. "Open" is from the start of the navigation to the maps drawn (the page
records ``performance.now()`` when its first slice is on screen); each load is a fresh
browser, so nothing comes from its cache. Also written: the self-contained page file's size.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    profile = tempfile.mkdtemp(prefix="explore-bench-")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run",
              "--window-size=1400,1400", f"--user-data-dir={profile}"):
        opts.add_argument(a)
    return webdriver.Chrome(options=opts, service=Service(shutil.which("chromedriver"))), profile


def _wait(driver, script, timeout=300.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = driver.execute_script(script)
        if value is not None and value is not False:
            return value
        time.sleep(0.02)
    raise RuntimeError(f"timed out: {script}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--atlas", type=Path, default=HERE.parent / "out" / "bench" / "atlas300")
    ap.add_argument("--loads", type=int, default=5)
    args = ap.parse_args()
    import hopperlab as hl

    if not (args.atlas / "atlas.zarr").is_dir():
        t0 = time.perf_counter()
        hl.atlas("kangaroo", {"k": list(np.linspace(5, 14, 300)),
                              "beta2": list(np.radians(np.linspace(62, 82, 300)))}, out=args.atlas)
        print(f"atlas made in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    page = hl.explore(args.atlas, args.atlas / "explore-bench.html", paths=0)
    file_bytes = page.stat().st_size
    proc = subprocess.Popen([sys.executable, "-m", "hopperlab", "explore", str(args.atlas),
                             "--serve", "--quiet"], stdout=subprocess.PIPE, text=True)
    url = proc.stdout.readline().strip()
    opens, transfers, clicks = [], [], []
    try:
        for _ in range(args.loads):
            driver, profile = _browser()
            try:
                driver.get(url)
                opens.append(_wait(driver, "return window.hopperlab && window.hopperlab.state.drawnAt") / 1e3)
                transfers.append(driver.execute_script(
                    "return [performance.getEntriesByType('navigation')[0].transferSize]"
                    ".concat(performance.getEntriesByType('resource').map(e => e.transferSize))"
                    ".reduce((a, b) => a + b, 0);"))
                for i, j in ((60, 100), (150, 200), (240, 40)):
                    t0 = driver.execute_script("return performance.now()")
                    driver.execute_script(f"window.hopperlab.show('lower', {j}, {i})")
                    _wait(driver, f"return document.body.dataset.cell === 'lower/{i},{j}'")
                    clicks.append((driver.execute_script("return performance.now()") - t0) / 1e3)
            finally:
                driver.quit()
                shutil.rmtree(profile, ignore_errors=True)
    finally:
        proc.terminate()
        proc.wait()
    out = {"points": 300 * 300, "page_file_bytes": file_bytes,
           "served_first_view_bytes": statistics.median(transfers),
           "open_s": {"median": statistics.median(opens), "min": min(opens), "max": max(opens)},
           "click_s": {"median": statistics.median(clicks), "min": min(clicks), "max": max(clicks)},
           "loads": args.loads}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
