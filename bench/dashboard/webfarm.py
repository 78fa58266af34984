"""A small tilecast farm for the dashboard's test and benchmarks: a coordinator with the web
dashboard and workers on 127.0.0.1 (ports chosen free at start), users alice (user), bob
(viewer) and ops (admin) with token files, and headless Debian chromium through selenium.
"""

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Farm:
    def __init__(self, build, source, tmp, scene="scenes/cornell_box.json"):
        self.build, self.tmp = Path(build), Path(tmp)
        self.scene = Path(source) / scene
        self.port, self.web_port = free_port(), free_port()
        self.data = self.tmp / "data"
        self.tokens = {"alice": "alice-token-1", "bob": "bob-token-2", "ops": "ops-token-3"}
        roles = {"alice": "user", "bob": "viewer", "ops": "admin"}
        users = [{"name": n, "role": roles[n], "token_sha256": hashlib.sha256(t.encode()).hexdigest()}
                 for n, t in self.tokens.items()]
        (self.tmp / "users.json").write_text(json.dumps({"users": users}))
        join = "join-token-4"
        (self.tmp / "join").write_text(join)
        (self.tmp / "workers").write_text(hashlib.sha256(join.encode()).hexdigest() + "\n")
        for name, token in self.tokens.items():
            (self.tmp / f"{name}.token").write_text(token)
        self.coordinator = None
        self.workers = []

    def start_coordinator(self):
        log = open(self.tmp / "coordinator.log", "a")
        self.coordinator = subprocess.Popen(
            [str(self.build / "server/tilecast-coordinator"), "--listen", f"127.0.0.1:{self.port}",
             "--insecure-plaintext", "--users-file", str(self.tmp / "users.json"),
             "--worker-token-file", str(self.tmp / "workers"), "--data-dir", str(self.data),
             "--web-listen", f"127.0.0.1:{self.web_port}", "--heartbeat-timeout", "3"],
            stdout=log, stderr=subprocess.STDOUT)
        deadline = time.time() + 20
        while time.time() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.web_port), timeout=1):
                    return
            except OSError:
                time.sleep(0.1)
        raise RuntimeError("the coordinator's dashboard port never opened")

    def start_workers(self, count, threads=1):
        for i in range(count):
            log = open(self.tmp / f"worker{i}.log", "w")
            self.workers.append(subprocess.Popen(
                [str(self.build / "worker/tilecast-worker"), "--coordinator",
                 f"127.0.0.1:{self.port}", "--insecure-plaintext", "--join-token-file",
                 str(self.tmp / "join"), "--threads", str(threads), "--name", f"worker-{i}",
                 # In the farm's folder: a worker killed by stop() leaves nothing behind.
                 "--cache-dir", str(self.tmp / f"worker{i}-cache")],
                stdout=log, stderr=subprocess.STDOUT))

    def cli(self, user, *args, timeout=60):
        return subprocess.run(
            [str(self.build / "client/tilecast"), args[0], *args[1:], "--coordinator",
             f"127.0.0.1:{self.port}", "--insecure-plaintext", "--token-file",
             str(self.tmp / f"{user}.token")], capture_output=True, text=True, timeout=timeout)

    @property
    def base(self):
        return f"http://127.0.0.1:{self.web_port}"

    def submit(self, user, size, spp, tile=32):
        done = self.cli(user, "submit", str(self.scene), "--size", size, "--spp", str(spp),
                        "--tile", str(tile), "--detach", "-o", str(self.tmp / "unused.png"))
        if done.returncode != 0:
            raise RuntimeError(f"submit failed: {done.stderr}")
        return done.stdout.strip().split()[-1]

    def stop(self):
        for p in self.workers + [self.coordinator]:
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGKILL)
                p.wait()


class _Chromium(webdriver.Chrome):
    """A Chrome driver whose browser keeps its temporary files in a folder of its own, removed by
    quit(): chromium leaves a folder in the system's temporary folder at every exit otherwise."""

    def __init__(self, temp_dir: str, **kwargs):
        self._temp_dir = temp_dir
        super().__init__(**kwargs)

    def quit(self):
        try:
            super().quit()
        finally:
            shutil.rmtree(self._temp_dir, ignore_errors=True)


def chromium(width=1280, height=900, extra=()):
    """Headless Debian chromium driven by chromedriver."""
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              f"--window-size={width},{height}", "--force-device-scale-factor=1", *extra]:
        options.add_argument(a)
    temp_dir = tempfile.mkdtemp(prefix="tilecast-chromium-")
    # chromedriver starts chromium with its own environment.
    service = Service("/usr/bin/chromedriver", env={**os.environ, "TMPDIR": temp_dir})
    try:
        return _Chromium(temp_dir, service=service, options=options)
    except BaseException:
        shutil.rmtree(temp_dir, ignore_errors=True)
        raise


def login(driver, farm, user, timeout=60):
    """Logs `user` in on the dashboard's login page; returns once the job list shows."""
    wait = WebDriverWait(driver, timeout, poll_frequency=0.1)
    driver.get(farm.base + "/#/login")
    wait.until(lambda d: d.find_elements(By.ID, "login-token"))
    driver.find_element(By.ID, "login-token").send_keys(farm.tokens[user])
    driver.find_element(By.ID, "login-button").click()
    wait.until(lambda d: d.find_elements(By.ID, "jobs-table"))
