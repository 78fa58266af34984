#!/usr/bin/env python3
"""The dashboard's screenshots in docs/images (docs/dashboard.md, README): a farm of three
1-thread workers on 127.0.0.1, a few jobs in every state, and headless chromium at 1280x800.

    /usr/bin/python3 bench/dashboard/screenshots.py --build build --out docs/images
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select, WebDriverWait

sys.path.insert(0, str(Path(__file__).resolve().parent))
from webfarm import Farm, chromium, login  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default="build")
    parser.add_argument("--source", default=".")
    parser.add_argument("--out", default="docs/images")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="tilecast-screenshots-") as tmp:
        farm = Farm(args.build, args.source, tmp)
        driver = None
        try:
            farm.start_coordinator()
            farm.start_workers(3)
            driver = chromium(1280, 800)
            driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
                "width": 1280, "height": 800, "deviceScaleFactor": 1, "mobile": False})
            wait = WebDriverWait(driver, 120, poll_frequency=0.2)
            driver.get(farm.base + "/#/login")
            wait.until(lambda d: d.find_elements(By.ID, "login-token"))
            driver.save_screenshot(str(out / "dashboard-login.png"))
            login(driver, farm, "alice")

            done = farm.submit("alice", "320x240", 8)
            farm.cli("alice", "watch", done, timeout=120)
            cancelled = farm.submit("alice", "320x240", 4096)
            farm.cli("alice", "cancel", cancelled)
            job = farm.submit("alice", "640x480", 96)
            farm.submit("alice", "640x480", 64)  # Queued behind it.

            driver.get(f"{farm.base}/#/jobs/{job}")
            canvas = lambda d: d.find_element(By.ID, "image-canvas")  # noqa: E731
            wait.until(lambda d: int(canvas(d).get_attribute("data-tiles") or 0) >= 120)
            Select(driver.find_element(By.ID, "overlay-mode")).select_by_value("worker")
            time.sleep(0.3)
            driver.save_screenshot(str(out / "dashboard-job-workers.png"))
            Select(driver.find_element(By.ID, "overlay-mode")).select_by_value("time")
            time.sleep(0.3)
            driver.save_screenshot(str(out / "dashboard-job-time.png"))
            Select(driver.find_element(By.ID, "overlay-mode")).select_by_value("none")
            driver.get(f"{farm.base}/#/jobs")
            wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#jobs-table tr[data-job-id]")) >= 4)
            time.sleep(0.5)
            driver.save_screenshot(str(out / "dashboard-jobs.png"))
            driver.get(f"{farm.base}/#/workers")
            wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#workers-table tr[data-worker-id]")) == 3)
            time.sleep(4.5)  # Two polls: tiles/s has a value.
            driver.save_screenshot(str(out / "dashboard-workers.png"))
            driver.get(f"{farm.base}/#/jobs/{job}")
            wait.until(lambda d: canvas(d).get_attribute("data-complete") == "true")
            driver.save_screenshot(str(out / "dashboard-job.png"))
        finally:
            if driver is not None:
                driver.quit()
            farm.stop()
    print(f"screenshots in {out}")


if __name__ == "__main__":
    main()
