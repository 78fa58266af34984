#!/usr/bin/env python3
"""ctest web.dashboard: the web dashboard in a real browser (Debian's chromium, headless, driven
by python3-selenium) against a real coordinator with two workers on 127.0.0.1.

What a user sees, checked end to end:
- alice logs in with her token; a job she submits from the CLI fills in on its page, tile by tile.
- The coordinator is killed mid-job and started again on the same data folder and ports: the
  page reconnects by itself, still logged in, and gets back the tiles stored before the kill.
- Once the job is complete, the page's canvas equals the image `tilecast fetch` downloads, after
  the page's own tone mapping (the formula is docs/dashboard.md's, reproduced here).
- The worker colouring shows every worker that rendered tiles, each in its legend colour.
- alice cancels a running job from its page, and the CLI sees it CANCELLED.
- bob, a viewer, sees alice's running job without a cancel button; a cancel he forges anyway is
  refused (403 PERMISSION_DENIED), as are requests without the CSRF token or from another origin.
"""

import argparse
import http.client
import json
import signal
import sys
import tempfile
from pathlib import Path

import matplotlib.image
import numpy as np
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select, WebDriverWait

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench/dashboard"))
from webfarm import Farm, chromium, login  # noqa: E402  (the farm and browser the benches use too)

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
        print(f"FAIL: {message}", file=sys.stderr, flush=True)
    return condition


def srgb_byte(v):
    """The page's "clip" tone mapping of one linear value (docs/dashboard.md)."""
    if not v > 0:
        return 0
    if v >= 1:
        return 255
    e = 12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055
    return int(np.floor(e * 255 + 0.5))


def http_post(port, path, cookie, headers, body=b"{}"):
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.request("POST", path, body=body, headers={"Cookie": cookie, **headers})
    response = connection.getresponse()
    return response.status, json.loads(response.read() or b"{}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", required=True)
    parser.add_argument("--source", required=True)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="tilecast-web-test-") as tmp:
        farm = Farm(args.build, args.source, tmp)
        driver = None
        try:
            farm.start_coordinator()
            farm.start_workers(2)
            driver = chromium()
            run(farm, driver)
        finally:
            if driver is not None:
                driver.quit()
            farm.stop()
            if failures:
                for name in ["coordinator.log", "worker0.log"]:
                    log = Path(tmp) / name
                    if log.exists():
                        print(f"--- {name} (tail)\n" + log.read_text()[-3000:], file=sys.stderr)
    if failures:
        print(f"{len(failures)} check(s) failed", file=sys.stderr)
        return 1
    print("web.dashboard: all checks passed")
    return 0


def run(farm, driver):
    base = farm.base
    wait = WebDriverWait(driver, 60, poll_frequency=0.1)
    js = driver.execute_script

    def job_state():
        found = driver.find_elements(By.ID, "job-state")
        return found[0].text if found else ""

    def open_job(job):
        driver.get(f"{base}/#/jobs/{job}")
        wait.until(lambda d: d.find_elements(By.ID, "image-canvas") and job_state())

    # A wrong token is refused with the field named; then alice logs in.
    driver.get(base + "/#/login")
    wait.until(lambda d: d.find_elements(By.ID, "login-token"))
    driver.find_element(By.ID, "login-token").send_keys("not-a-token")
    driver.find_element(By.ID, "login-button").click()
    wait.until(lambda d: d.find_element(By.ID, "login-error").text)
    check("token" in driver.find_element(By.ID, "login-error").text,
          f"a wrong token's error names the token: {driver.find_element(By.ID, 'login-error').text}")
    login(driver, farm, "alice")
    cookie = next(c for c in driver.get_cookies() if c["name"] == "tilecast_session")
    check(cookie.get("httpOnly") is True and cookie.get("sameSite") == "Strict",
          f"the session cookie is HttpOnly and SameSite=Strict: {cookie}")

    # A job from the CLI fills in on its page; the coordinator restarts under it.
    job = farm.submit("alice", "320x240", 48)
    open_job(job)
    wait.until(lambda d: int(d.find_element(By.ID, "image-canvas").get_attribute("data-tiles") or 0) >= 4)
    farm.coordinator.send_signal(signal.SIGKILL)
    farm.coordinator.wait()
    farm.start_coordinator()
    # The page reconnects: its next snapshot is the replay of what the store kept.
    WebDriverWait(driver, 120, poll_frequency=0.2).until(
        lambda d: d.find_element(By.ID, "image-canvas").get_attribute("data-complete") == "true")
    check(job_state() == "JOB_STATE_COMPLETED", f"job page state after the restart: {job_state()}")
    check("login" not in driver.current_url, "the session survived the coordinator restart")
    log = (Path(farm.tmp) / "coordinator.log").read_text()
    check(log.count("event=coordinator_started") == 2, "the coordinator was started twice")

    # The canvas against the fetched image, through the page's "clip" tone mapping.
    fetched = Path(farm.tmp) / "fetched.png"
    done = farm.cli("alice", "fetch", job, "-o", str(fetched))
    check(done.returncode == 0, f"tilecast fetch: {done.stderr}")
    png = np.rint(matplotlib.image.imread(str(fetched))[..., :3] * 255).astype(np.int16)
    width, height = js("const c = document.getElementById('image-canvas'); return [c.width, c.height]")
    check((width, height) == (320, 240), f"the canvas is the image's size: {width}x{height}")
    flat = js("const c = document.getElementById('image-canvas');"
              "return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data)")
    canvas = np.array(flat, np.int16).reshape(height, width, 4)
    difference = np.abs(canvas[..., :3] - png)
    check(difference.max() <= 1 and (difference == 0).mean() >= 0.99,
          f"canvas against the fetched image: max difference {difference.max()}, "
          f"{(difference == 0).mean():.4f} of channels equal")
    check(canvas[..., 3].min() == 255, "every canvas pixel is drawn (alpha 255)")
    # The same tone mapping on the decoded linear values reproduces the bytes.
    linear = np.where(png / 255 <= 0.04045, png / 255 / 12.92, ((png / 255 + 0.055) / 1.055) ** 2.4)
    again = np.vectorize(srgb_byte)(linear[::16, ::16])
    check(np.abs(again - png[::16, ::16]).max() <= 1, "the tone-mapping formula round-trips")

    # Worker colouring: every worker that rendered tiles, in its legend colour.
    status = js(f"return fetch('/api/jobs/{job}').then(r => r.json())")
    rendered = {w["worker_id"] for w in status.get("worker_tiles", []) if int(w["tiles"]) > 0}
    # Two workers, registered again under new ids after the restart: up to four renderers.
    check(2 <= len(rendered) <= 4, f"several workers rendered tiles of the job: {rendered}")
    Select(driver.find_element(By.ID, "overlay-mode")).select_by_value("worker")
    legend = {r.get_attribute("data-worker-id"): r.get_attribute("data-color")
              for r in driver.find_elements(By.CSS_SELECTOR, "#worker-legend tr[data-worker-id]")}
    check(set(legend) == rendered, f"the legend lists the rendering workers: {legend} vs {rendered}")
    flat = js("const c = document.getElementById('overlay-canvas');"
              "return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data)")
    overlay = np.array(flat, np.uint8).reshape(-1, 4)
    colours = {"#%02x%02x%02x" % tuple(p[:3]) for p in np.unique(overlay[overlay[:, 3] == 255], axis=0)}
    check(colours == set(legend.values()),
          f"the overlay shows exactly the legend's colours: {colours} vs {set(legend.values())}")
    Select(driver.find_element(By.ID, "overlay-mode")).select_by_value("time")
    check(driver.find_element(By.ID, "time-legend").is_displayed(), "the render-time heat map has a legend")

    # alice cancels a running job from its page.
    long_job = farm.submit("alice", "320x240", 4096)
    open_job(long_job)
    wait.until(lambda d: job_state() == "JOB_STATE_RUNNING")
    driver.find_element(By.ID, "cancel-button").click()
    wait.until(lambda d: job_state() == "JOB_STATE_CANCELLED")
    shown = farm.cli("alice", "status", long_job)
    check("CANCELLED" in shown.stdout, f"the CLI sees the cancel: {shown.stdout}")
    check(not driver.find_elements(By.ID, "cancel-button"), "a cancelled job has no cancel button")

    # bob, a viewer, sees alice's running job but may not act on it.
    watched = farm.submit("alice", "320x240", 4096)
    driver.find_element(By.ID, "logout-button").click()
    wait.until(lambda d: d.find_elements(By.ID, "login-token"))
    check(not any(c["name"] == "tilecast_session" and c["value"] for c in driver.get_cookies()),
          "logging out drops the session cookie")
    login(driver, farm, "bob")
    open_job(watched)
    wait.until(lambda d: job_state() == "JOB_STATE_RUNNING")
    check(not driver.find_elements(By.ID, "cancel-button"), "a viewer sees no cancel button")
    check(not driver.find_elements(By.ID, "priority-button"), "a viewer sees no priority control")
    forged = js(f"""return fetch('/api/session').then(r => r.json()).then(s =>
        fetch('/api/jobs/{watched}/cancel', {{method: 'POST', body: '{{}}',
          headers: {{'Content-Type': 'application/json', 'X-CSRF-Token': s.csrf}}}}))
        .then(r => r.json().then(b => [r.status, b]))""")
    check(forged[0] == 403 and forged[1].get("code") == "PERMISSION_DENIED" and
          "viewer" in forged[1].get("error", ""),
          f"a viewer's forged cancel is refused: {forged}")
    bob_cookie = "tilecast_session=" + next(
        c["value"] for c in driver.get_cookies() if c["name"] == "tilecast_session")
    code, body = http_post(farm.web_port, f"/api/jobs/{watched}/cancel", bob_cookie,
                           {"Content-Type": "application/json"})
    check(code == 403 and "X-CSRF-Token" in body.get("error", ""),
          f"a request without the CSRF token is refused: {code} {body}")
    code, body = http_post(farm.web_port, f"/api/jobs/{watched}/cancel", bob_cookie,
                           {"Content-Type": "application/json", "Origin": "http://evil.example"})
    check(code == 403 and "Origin" in body.get("error", ""),
          f"a request from another origin is refused: {code} {body}")
    shown = farm.cli("alice", "status", watched)
    check("RUNNING" in shown.stdout, f"the job still runs after the forgeries: {shown.stdout}")
    farm.cli("alice", "cancel", watched)


if __name__ == "__main__":
    sys.exit(main())
