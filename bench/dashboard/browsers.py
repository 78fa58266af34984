#!/usr/bin/env python3
"""What browsers watching one job cost the coordinator: its CPU time and peak memory over the
job with 0, 1 and 20 headless chromium instances on the job's page (each its own browser, so
none shares another's connection limit), interleaved, each run on a fresh farm (a coordinator
and two 1-thread workers on 127.0.0.1).

    /usr/bin/python3 bench/dashboard/browsers.py --build build --out bench/results/dashboard.md

Every run checks that each page's picture completed. Bounded: at most --repeats runs per count,
each job waited for at most --job-timeout seconds.
"""

import argparse
import concurrent.futures
import http.client
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from selenium.common.exceptions import TimeoutException
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

sys.path.insert(0, str(Path(__file__).resolve().parent))
from webfarm import Farm, chromium  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS  # utime + stime


def peak_rss_mib(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def session_cookie(farm):
    connection = http.client.HTTPConnection("127.0.0.1", farm.web_port, timeout=10)
    connection.request("POST", "/api/login", body=json.dumps({"token": farm.tokens["alice"]}),
                       headers={"Content-Type": "application/json"})
    response = connection.getresponse()
    response.read()
    cookie = response.getheader("Set-Cookie")
    return cookie.split(";")[0].split("=", 1)[1]


def run_once(args, browsers, tmp):
    farm = Farm(args.build, args.source, tmp)
    drivers = []
    try:
        farm.start_coordinator()
        farm.start_workers(2)
        cookie = session_cookie(farm)
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, browsers)) as pool:
            drivers = list(pool.map(lambda _: chromium(1024, 768), range(browsers)))

            def prepare(driver):
                driver.get(farm.base + "/app.css")  # The origin, for the cookie.
                driver.add_cookie({"name": "tilecast_session", "value": cookie, "path": "/",
                                   "httpOnly": True, "sameSite": "Strict"})
            list(pool.map(prepare, drivers))
            pid = farm.coordinator.pid
            cpu_before = cpu_seconds(pid)
            start = time.time()
            job = farm.submit("alice", args.size, args.spp)
            list(pool.map(lambda d: d.get(f"{farm.base}/#/jobs/{job}"), drivers))

            def complete(driver):
                canvas = lambda d: d.find_element(By.ID, "image-canvas")  # noqa: E731
                try:
                    WebDriverWait(driver, args.job_timeout, poll_frequency=0.5).until(
                        lambda d: canvas(d).get_attribute("data-complete") == "true")
                    return True
                except TimeoutException:
                    print(f"a page did not complete: {canvas(driver).get_attribute('data-tiles')} "
                          f"tiles drawn, state {driver.find_element(By.ID, 'job-state').text}",
                          file=sys.stderr, flush=True)
                    return False
            completed = sum(pool.map(complete, drivers))
        # With no browser, the job's end is the CLI's.
        if browsers == 0:
            done = farm.cli("alice", "watch", job, timeout=args.job_timeout)
            if done.returncode != 0:
                raise RuntimeError(f"watch failed: {done.stderr}")
        seconds = time.time() - start
        cpu = cpu_seconds(pid) - cpu_before
        rss = peak_rss_mib(pid)
        if completed != browsers:
            raise RuntimeError(f"{browsers - completed} page(s) never completed")
        return {"browsers": browsers, "cpu_s": cpu, "peak_rss_mib": rss, "job_s": seconds}
    finally:
        for d in drivers:
            d.quit()
        farm.stop()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default="build")
    parser.add_argument("--source", default=".")
    parser.add_argument("--out", required=True)
    parser.add_argument("--counts", default="0,1,20")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--spp", type=int, default=32)
    parser.add_argument("--job-timeout", type=int, default=300)
    args = parser.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    runs = []
    for repeat in range(args.repeats):
        for browsers in counts:  # Interleaved: a slow period of the machine hits every count.
            with tempfile.TemporaryDirectory(prefix="tilecast-dashboard-bench-") as tmp:
                result = run_once(args, browsers, tmp)
            result["repeat"] = repeat
            runs.append(result)
            print(json.dumps(result), flush=True)

    lines = ["# Browsers watching one job: what they cost the coordinator", "",
             f"- Command: `/usr/bin/python3 bench/dashboard/browsers.py --build {args.build} "
             f"--out {args.out} --counts {args.counts} --repeats {args.repeats} --size {args.size} "
             f"--spp {args.spp}`",
             f"- Machine: {platform.node()}, {os.cpu_count()} cores, "
             f"{subprocess.run(['uname', '-r'], capture_output=True, text=True).stdout.strip()}; "
             f"date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
             f"- Job: scenes/cornell_box.json at {args.size}, {args.spp} spp, 32 px tiles, two "
             "1-thread workers; each browser a separate headless chromium on the job's page from "
             "its submission to its complete picture (every page checked complete).",
             "- Coordinator CPU: user + system time of its process from the submission to the "
             "job's end; peak memory: its VmHWM (each run a fresh coordinator). Medians of "
             f"{args.repeats} interleaved runs.", "",
             "| browsers | coordinator CPU s (median) | each run | peak RSS MiB (median) | "
             "job wall s (median) |", "| --- | --- | --- | --- | --- |"]
    medians = {}
    for browsers in counts:
        mine = [r for r in runs if r["browsers"] == browsers]
        cpu = statistics.median(r["cpu_s"] for r in mine)
        rss = statistics.median(r["peak_rss_mib"] for r in mine)
        medians[browsers] = (cpu, rss)
        each = ", ".join("%.2f" % r["cpu_s"] for r in mine)
        wall = statistics.median(r["job_s"] for r in mine)
        lines.append(f"| {browsers} | {cpu:.2f} | {each} | {rss:.0f} | {wall:.1f} |")
    if 0 in medians and len(medians) > 1:
        lines.append("")
        for browsers in counts:
            if browsers == 0:
                continue
            cpu, rss = medians[browsers]
            lines.append(f"- {browsers} browser(s): +{cpu - medians[0][0]:.2f} CPU s "
                         f"(+{(cpu - medians[0][0]) / browsers:.3f} per browser) and "
                         f"+{rss - medians[0][1]:.0f} MiB peak over no browser.")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
