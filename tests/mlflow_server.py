"""A real ``mlflow server`` on 127.0.0.1 for tests (import: ``from mlflow_server import ...``).

Usage in a test module::

    @pytest.fixture(scope="module")
    def mlflow_server_url(tmp_path_factory):
        with running_mlflow_server(tmp_path_factory.mktemp("server")) as url:
            yield url

Start-up takes about 10 s on two cores, so share one server per module.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from polling import poll


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def server_command(tmp_dir: Path, port: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "mlflow",
        "server",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--workers",
        "1",  # one process: quicker start, less memory on 2 cores
        "--backend-store-uri",
        f"sqlite:///{tmp_dir / 'mlflow.db'}",
        "--artifacts-destination",
        str(tmp_dir / "artifacts"),
    ]


def _server_env() -> dict[str, str]:
    env = dict(os.environ)
    # The server must use its own store, not whatever the test process points at.
    env.pop("MLFLOW_TRACKING_URI", None)
    # MLflow enables extra internal assertions when it sees this variable.
    env.pop("PYTEST_CURRENT_TEST", None)
    # Job execution starts huey consumer processes that outlive a SIGTERM to the
    # server; the tests do not need them.
    env["MLFLOW_SERVER_ENABLE_JOB_EXECUTION"] = "false"
    return env


def _wait_healthy(url: str, proc: subprocess.Popen, log: Path, timeout: float) -> None:
    def healthy() -> bool:
        with contextlib.suppress(OSError):
            with urllib.request.urlopen(f"{url}/health", timeout=2) as resp:
                return resp.status == 200
        return False

    def alive() -> None:
        if proc.poll() is not None:
            raise RuntimeError(f"mlflow server exited with {proc.returncode}:\n{log.read_text()[-3000:]}")

    poll(healthy, timeout, "a healthy mlflow server", alive=alive, interval=0.2,
         details=lambda: f":\n{log.read_text()[-3000:]}")  # fmt: skip


def _stop(proc: subprocess.Popen) -> None:
    # The server runs uvicorn as a child; its own session lets us stop both.
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


@contextlib.contextmanager
def running_mlflow_server(
    tmp_dir: Path | str,
    timeout: float = 90.0,
    schema_db: Path | str | None = None,
) -> Iterator[str]:
    """Run ``mlflow server`` with a SQLite store in ``tmp_dir``; yield its URL.

    ``schema_db``: an existing ``mlflow.db`` to copy as the server's store, which
    skips MLflow's schema migrations (a few seconds of the start-up).
    """
    tmp_dir = Path(tmp_dir).resolve()
    tmp_dir.mkdir(parents=True, exist_ok=True)
    if schema_db is not None:
        shutil.copyfile(schema_db, tmp_dir / "mlflow.db")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = tmp_dir / "server.log"
    with open(log, "wb") as log_file:
        proc = subprocess.Popen(
            server_command(tmp_dir, port),
            env=_server_env(),
            stdout=log_file,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        _wait_healthy(url, proc, log, timeout)
        yield url
    finally:
        _stop(proc)
