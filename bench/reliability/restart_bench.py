#!/usr/bin/env python3
"""Coordinator restarts, measured: how long a job stalls when its coordinator is SIGKILLed and
started again on the same --data-dir, and how many tiles are rendered twice because of it.

Per run, on 127.0.0.1 with a free port: a coordinator (--no-duplicates, so that speculative
copies do not blur the count of tiles rendered twice) and WORKERS workers render one job, first
undisturbed (the reference time), then again with KILLS SIGKILLs of the coordinator at seeded
random moments, each followed at once by a restart. It reports, per kill:
  down      kill -> the restarted coordinator serves again (its port file is written)
  resumed   kill -> the job's stored tile count grows again (workers reconnected, tiles flowing)
and per run the job's wall time against the reference, and tiles rendered twice (the workers'
tiles_rendered counters, summed, minus the job's tiles). Every wait is bounded.

  bench/reliability/restart_bench.py --build build --runs 3 --kills 3 --seed 1
"""
import argparse
import os
import random
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Farm:
    def __init__(self, build, work, workers, threads):
        self.build, self.work = build, work
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.data = os.path.join(work, "data")
        self.port_file = os.path.join(work, "port")
        self.coordinator = None
        self.starts = 0
        self.start_coordinator()
        self.workers = [
            subprocess.Popen(
                [f"{build}/worker/tilecast-worker", "--coordinator", self.address,
                 "--insecure-plaintext", "--threads", str(threads), "--name", f"bench-{i}",
                 "--cache-dir", os.path.join(work, f"cache-{i}")],
                stdout=open(os.path.join(work, f"worker-{i}.log"), "w"), stderr=subprocess.STDOUT)
            for i in range(workers)]

    def start_coordinator(self):
        if os.path.exists(self.port_file):
            os.remove(self.port_file)
        log = open(os.path.join(self.work, f"coordinator-{self.starts}.log"), "w")
        self.starts += 1
        self.coordinator = subprocess.Popen(
            [f"{self.build}/server/tilecast-coordinator", "--listen", self.address, "--data-dir",
             self.data, "--insecure-plaintext", "--no-auth", "--no-duplicates", "--port-file",
             self.port_file], stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 20
        while not os.path.exists(self.port_file):
            if time.monotonic() > deadline or self.coordinator.poll() is not None:
                sys.exit("coordinator did not start; see " + log.name)
            time.sleep(0.005)

    def kill_and_restart(self):
        self.coordinator.send_signal(signal.SIGKILL)
        self.coordinator.wait(10)
        self.start_coordinator()

    def cli(self, *args):
        out = subprocess.run([f"{self.build}/client/tilecast", *args, "--coordinator", self.address,
                              "--insecure-plaintext"], capture_output=True, text=True, timeout=60)
        return out.returncode, out.stdout

    def tiles_done(self, job):
        code, out = self.cli("status", job)
        m = re.search(r"(\d+)/(\d+) tiles", out) if code == 0 else None
        return (int(m.group(1)), int(m.group(2))) if m else (-1, -1)

    def state(self, job):
        code, out = self.cli("status", job)
        m = re.search(r"^\S+\s+(\w+)", out) if code == 0 else None
        return m.group(1) if m else "?"

    def rendered(self):
        _, out = self.cli("workers")
        return sum(int(n) for n in re.findall(r" rendered=(\d+) ", out))

    def settled_rendered(self, at_least):
        # Workers report their counters with each heartbeat: wait for two equal readings.
        last, deadline = -1, time.monotonic() + 15
        while time.monotonic() < deadline:
            now = self.rendered()
            if now == last and now >= at_least:
                return now
            last = now
            time.sleep(1.0)
        return last

    def stop(self):
        for p in self.workers + [self.coordinator]:
            p.kill()
            p.wait(10)


def render_once(args, farm, kills, rng):
    rendered_before = farm.settled_rendered(0)
    code, out = farm.cli("submit", args.scene, "--size", args.size, "--spp", str(args.spp),
                         "--tile", str(args.tile), "--detach", "-o", os.path.join(farm.work, "x.exr"))
    job = out.strip().splitlines()[-1] if code == 0 else sys.exit("submit failed: " + out)
    start = time.monotonic()
    events = []
    for _ in range(kills):
        time.sleep(rng.uniform(args.min_gap, args.max_gap))
        done_before, total = farm.tiles_done(job)
        if done_before >= total:
            break  # Finished before this kill: make the job longer (--spp) to land them all.
        t_kill = time.monotonic()
        farm.kill_and_restart()
        t_up = time.monotonic()
        stored = farm.tiles_done(job)[0]
        deadline = t_up + 60
        while farm.tiles_done(job)[0] <= stored and time.monotonic() < deadline:
            time.sleep(0.02)
        events.append({"down": t_up - t_kill, "resumed": time.monotonic() - t_kill,
                       "at": done_before, "stored": stored})
        print(f"  kill at {done_before} tiles done, {stored} stored after the restart, "
              f"resumed after {events[-1]['resumed']:.2f} s", file=sys.stderr, flush=True)
    deadline = time.monotonic() + 300
    while farm.state(job) != "COMPLETED" and time.monotonic() < deadline:
        time.sleep(0.05)
    wall = time.monotonic() - start
    total = farm.tiles_done(job)[1]
    rendered = farm.settled_rendered(rendered_before + total)
    return {"job": job, "wall": wall, "total": total,
            "redone": rendered - rendered_before - total, "events": events}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--scene", default="scenes/cornell_box.json")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--tile", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--kills", type=int, default=3)
    ap.add_argument("--min-gap", type=float, default=1.0)
    ap.add_argument("--max-gap", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    rows, downs, resumes, redone, ratios = [], [], [], [], []
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="tilecast-restart-bench-") as work:
            farm = Farm(args.build, work, args.workers, args.threads)
            try:
                time.sleep(1.0)  # Workers registered.
                clean = render_once(args, farm, 0, rng)
                killed = render_once(args, farm, args.kills, rng)
            finally:
                farm.stop()
        for e in killed["events"]:
            downs.append(e["down"])
            resumes.append(e["resumed"])
        redone.append(killed["redone"])
        ratios.append(killed["wall"] / clean["wall"])
        rows.append(f"| {run} | {clean['wall']:.2f} | {killed['wall']:.2f} | "
                    + ", ".join(f"{e['down']:.2f}/{e['resumed']:.2f}" for e in killed["events"])
                    + f" | {killed['redone']} of {killed['total']} | {clean['redone']} |")
        print(rows[-1], flush=True)
    print()
    print("| run | clean wall s | with kills wall s | per kill: down s / resumed s | "
          "tiles rendered twice | rendered twice, clean |")
    print("| --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))
    print(f"\nmedians: down {statistics.median(downs):.2f} s, resumed "
          f"{statistics.median(resumes):.2f} s (max {max(resumes):.2f}), tiles rendered twice "
          f"{statistics.median(redone)} per run of {args.kills} kills, wall time with kills / "
          f"clean {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
