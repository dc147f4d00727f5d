"""The simulator, the host and the view as three processes on 127.0.0.1, and the page in
headless Chromium (Debian's package, driven through its own chromedriver by Selenium; no
browser is downloaded): the browser test's harness and ``dragons view --screenshot``.

:class:`Stack` starts ``dragons sim --serve`` (three blue robots, two yellow; ground truth
to the view, ``SimulatorCommand`` on a loopback port), ``dragons host --team blue`` (its
referee port the view's local referee, its state datagrams to the view, its control port
the view's) and ``dragons view`` (page on an ephemeral port), every port an ephemeral
loopback one. :func:`browser` opens Chromium with the flags this closed network needs.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from host.udp import free_port

__all__ = ["CHROMEDRIVER", "CHROMIUM", "Stack", "browser", "browser_missing", "drawn", "screenshot"]

ROOT = Path(__file__).resolve().parents[1]
LOOPBACK = "127.0.0.1"
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--window-size=1500,1050",
)  # fmt: skip


def browser_missing() -> str | None:
    """Why the browser test cannot run here (None: it can)."""
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.path.exists(path):
            return f"{path} is missing (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


def browser(profile: Path):
    """Headless Chromium through Selenium, a fresh profile under ``profile``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def drawn(driver) -> dict:
    """What the page drew last (its hidden ``#drawn`` element, field coordinates)."""
    text = driver.execute_script("return document.getElementById('drawn').textContent")
    return json.loads(text or "{}")


class Stack:
    """sim + host + view on loopback (module docstring); a context manager.

    Attributes:
        url: the page's address; ports: every port by name; logs: the processes' output
            files.
    """

    def __init__(
        self,
        workdir: Path,
        seconds: float = 60.0,
        blue: int = 3,
        yellow: int = 2,
        log_every: int = 600,
    ):
        self.workdir = Path(workdir)
        self.seconds = seconds
        self.blue, self.yellow = blue, yellow
        self.log_every = log_every
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        names = ("vision", "truth", "referee", "view", "control", "sim_control")
        self.ports = {name: free_port() for name in names}
        self.url = ""

    def _start(self, name: str, args: list[str]) -> subprocess.Popen:
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        log = self.logs[name] = self.workdir / f"{name}.log"
        proc = subprocess.Popen(
            [sys.executable, "-m", "baselines.cli", name, *args],
            stdout=log.open("w"), stderr=subprocess.STDOUT, env=env, cwd=self.workdir,
        )  # fmt: skip
        self.procs[name] = proc
        return proc

    def _wait_for(self, name: str, pattern: str, timeout: float = 30.0) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = self.logs[name].read_text()
            match = re.search(pattern, text)
            if match:
                return match
            if self.procs[name].poll() is not None:
                raise RuntimeError(f"dragons {name} ended: {text[-2000:]}")
            time.sleep(0.05)
        raise RuntimeError(f"dragons {name} did not print {pattern!r}: {text[-2000:]}")

    def __enter__(self) -> Stack:
        p, lo, s = self.ports, LOOPBACK, str(self.seconds)
        try:
            self._start("sim", ["--serve", "--vision", f"{lo}:{p['vision']}", "--radio",
                                f"{lo}:0", "--sim-control", f"{lo}:{p['sim_control']}",
                                "--truth", f"{lo}:{p['truth']}", "--blue", str(self.blue),
                                "--yellow", str(self.yellow), "--seconds", s])  # fmt: skip
            radio = self._wait_for("sim", r"radio on [\d.]+:(\d+)").group(1)
            self._start("view", ["--host", f"{lo}:{p['view']}", "--truth", f"{lo}:{p['truth']}",
                                 "--referee", f"{lo}:{p['referee']}", "--control",
                                 f"{lo}:{p['control']}", "--sim-control",
                                 f"{lo}:{p['sim_control']}", "--port", "0",
                                 "--seconds", s])  # fmt: skip
            self.url = self._wait_for("view", r"(http://[\d.]+:\d+/)").group(1)
            self._start("host", ["--team", "blue", "--vision", f"{lo}:{p['vision']}", "--radio",
                                 f"{lo}:{radio}", "--referee", f"{lo}:{p['referee']}",
                                 "--view", f"{lo}:{p['view']}", "--control",
                                 f"{lo}:{p['control']}", "--goalie", "9", "--seconds", s,
                                 "--log-every", str(self.log_every)])  # fmt: skip
            self._wait_for("host", r"dragons host: view to")
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_drawn(driver, test, timeout: float = 20.0) -> dict:
    """Poll the page's drawn state until ``test(state)`` holds; returns that state."""
    deadline = time.monotonic() + timeout
    state: dict = {}
    while time.monotonic() < deadline:
        state = drawn(driver)
        if state and test(state):
            return state
        time.sleep(0.1)
    raise TimeoutError(f"the page never drew what was waited for; last: {state}")


def screenshot(path: str | Path, settle_s: float = 6.0) -> Path:
    """Run the stack, open the page, let play run ``settle_s`` and write its screenshot."""
    why = browser_missing()
    if why is not None:
        raise RuntimeError(why)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dragons_view_") as tmp:
        tmp = Path(tmp)
        with Stack(tmp, seconds=30.0, blue=6, yellow=6) as stack:
            driver = browser(tmp / "profile")
            try:
                driver.get(stack.url)
                wait_drawn(driver, lambda s: s.get("truth") and s.get("robots"))
                time.sleep(settle_s)
                driver.save_screenshot(str(out))
            finally:
                driver.quit()
                shutil.rmtree(tmp / "profile", ignore_errors=True)
    return out


def _read_page(url: str, seconds: float) -> int:
    """A page without a browser: a WebSocket client of ``url`` reading (and dropping) every
    state message for ``seconds``; returns the messages read."""
    import base64

    host, port = re.match(r"http://([\d.]+):(\d+)/", url).groups()
    sock = socket.create_connection((host, int(port)))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                 f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                 "Sec-WebSocket-Version: 13\r\n\r\n".encode())  # fmt: skip
    buf = b""
    while b"\r\n\r\n" not in buf:
        buf += sock.recv(4096)
    buf = buf.split(b"\r\n\r\n", 1)[1]
    n = 0
    deadline = time.monotonic() + seconds
    sock.settimeout(0.5)
    while time.monotonic() < deadline:
        try:
            data = sock.recv(1 << 16)
        except TimeoutError:
            continue
        if not data:
            break
        n += data.count(b"\x81")  # roughly the messages; only a liveness figure
    sock.close()
    return n


def page_client(url: str, seconds: float) -> subprocess.Popen:
    """:func:`_read_page` in a process of its own (a page attached, for the bench)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "baselines.view_demo", url, str(seconds)],
                            env=env, stdout=subprocess.DEVNULL)  # fmt: skip


def view_process(host_port: int, workdir: Path, seconds: float) -> tuple[subprocess.Popen, str]:
    """``dragons view --host 127.0.0.1:host_port --port 0`` and its page's address."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    log = Path(workdir) / "view.log"
    proc = subprocess.Popen([sys.executable, "-m", "baselines.cli", "view", "--host",
                             f"{LOOPBACK}:{host_port}", "--port", "0", "--seconds", str(seconds)],
                            stdout=log.open("w"), stderr=subprocess.STDOUT, env=env)  # fmt: skip
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        match = re.search(r"(http://[\d.]+:\d+/)", log.read_text())
        if match:
            return proc, match.group(1)
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.kill()
    raise RuntimeError(f"dragons view did not start: {log.read_text()[-2000:]}")


if __name__ == "__main__":
    print(_read_page(sys.argv[1], float(sys.argv[2])))
