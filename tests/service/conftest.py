"""A real server (uvicorn in a subprocess on a free loopback port) and a real HTTP client."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "test-token-7f3a-0123456789"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, jobs_dir: Path, token: str | None = TOKEN, **options) -> None:
        self.jobs_dir, self.token, self.options = jobs_dir, token, options
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 90) -> Server:
        cmd = [
            sys.executable,
            "-m",
            "tests.service.launch",
            "--port",
            str(self.port),
            "--jobs-dir",
            str(self.jobs_dir),
        ]
        if self.token:
            cmd += ["--token", self.token]
        for k, v in self.options.items():
            cmd += [f"--{k.replace('_', '-')}", str(v)]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        env.pop("GATEPLAN_PLUGINS", None)
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
        deadline = time.monotonic() + timeout
        with self.client() as c:
            while time.monotonic() < deadline:
                assert self.proc.poll() is None, "server exited during start"
                try:
                    if c.get("/api/health").status_code == 200:
                        return self
                except httpx.TransportError:
                    pass
                time.sleep(0.2)
        raise AssertionError("server did not start")

    def client(self, **kw) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=60, **kw)

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    # a racing line (minutes of IPOPT at a low CPU priority on a loaded machine)
    s = Server(tmp_path_factory.mktemp("jobs"), plan_timeout=300).start()
    yield s
    s.stop()


@pytest.fixture(scope="session")
def client(server):
    with server.client() as c:
        yield c


def env() -> dict:
    out = {**os.environ, "PYTHONPATH": str(ROOT)}
    out.pop("GATEPLAN_TOKEN", None)
    return out


@pytest.fixture(scope="session")
def readme_server(tmp_path_factory):
    """`gateplan serve` as the README starts it: a fresh empty folder, no options but a free
    port; (folder, port, url, its log: stdout and stderr)."""
    folder = tmp_path_factory.mktemp("fresh")
    log = open(tmp_path_factory.mktemp("fresh-log") / "serve.log", "w")  # noqa: SIM115
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", "serve", "--port", str(port)],
        cwd=folder,
        env=env(),
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, Path(log.name).read_text()
        try:
            if httpx.get(url + "/api/health", timeout=2).status_code == 200:
                break
        except httpx.TransportError:
            time.sleep(0.3)
    else:
        raise AssertionError("gateplan serve did not start")
    yield folder, port, url, Path(log.name)
    proc.terminate()
    proc.wait(30)
    log.close()


TIMING_KEYS = {"time_s", "first_solution_s", "warmup_s"}  # wall-clock figures: differ per run


def without_timing(value):
    """`value` (JSON data) without its wall-clock figures, to compare two runs of one plan."""
    if isinstance(value, dict):
        return {k: without_timing(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value
