"""A real single-node SLURM cluster for tests (import: ``from slurm_cluster import ...``).

``running_slurm_cluster(tmp_dir)`` starts munged, slurmctld and slurmd on this host, each with
its own files in ``tmp_dir`` (key, socket, state, spool, logs, ports), so it touches neither a
system SLURM nor another test's cluster, and yields the environment (``SLURM_CONF``) under which
``sbatch``/``squeue``/``sinfo`` talk to it. Everything it starts is stopped on exit, also when
the body fails.

``ensure_slurm_installed()`` installs Debian's ``slurm-wlm`` and ``munge`` with apt-get when they
are missing; it raises :class:`SlurmUnavailable` only when that cannot be done here (not root, or
no apt-get), which the test turns into a skip.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

from polling import poll

PACKAGES = ("slurm-wlm", "munge")
BINARIES = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scontrol", "srun")


class SlurmUnavailable(RuntimeError):
    """SLURM is not installed and cannot be installed on this machine."""


def ensure_slurm_installed(timeout: float = 600.0) -> float:
    """Install slurm-wlm and munge with apt-get if a binary is missing; return the seconds it took."""
    if all(shutil.which(b) or Path("/usr/sbin", b).exists() for b in BINARIES):
        return 0.0
    if os.geteuid() != 0:
        raise SlurmUnavailable("SLURM is not installed and installing it with apt-get needs root")
    if shutil.which("apt-get") is None:
        raise SlurmUnavailable("SLURM is not installed and there is no apt-get to install it")
    start = time.monotonic()
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    install = ["apt-get", "install", "-y", "--no-install-recommends", *PACKAGES]
    result = subprocess.run(install, env=env, capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0:  # stale package lists: refresh once and retry
        subprocess.run(["apt-get", "update"], env=env, capture_output=True, text=True, timeout=timeout, check=True)
        result = subprocess.run(install, env=env, capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0:
        raise RuntimeError(
            f"apt-get install {' '.join(PACKAGES)} failed:\n{result.stdout[-2000:]}{result.stderr[-2000:]}"
        )
    return time.monotonic() - start


def _free_ports(count: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(count)]
    try:
        for sock in socks:
            sock.bind(("127.0.0.1", 0))
        return [sock.getsockname()[1] for sock in socks]
    finally:
        for sock in socks:
            sock.close()


def _real_memory_mb() -> int:
    """MemTotal in MB, a little under it: slurmd drains a node that reports less than configured."""
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemTotal:"):
            return int(line.split()[1]) // 1024 - 512
    raise RuntimeError("no MemTotal in /proc/meminfo")


def slurm_conf(root: Path, node: str, cpus: int, memory_mb: int, ports: list[int], munge_socket: Path) -> str:
    """slurm.conf of a one-node cluster: controller and node on this host, no accounting, no cgroups."""
    return f"""\
ClusterName=ikrltest
SlurmctldHost={node}(127.0.0.1)
SlurmctldPort={ports[0]}
SlurmdPort={ports[1]}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={munge_socket}
StateSaveLocation={root}/state
SlurmdSpoolDir={root}/spool
SlurmctldPidFile={root}/slurmctld.pid
SlurmdPidFile={root}/slurmd.pid
SlurmctldLogFile={root}/slurmctld.log
SlurmdLogFile={root}/slurmd.log
# No cgroups in this container: track processes by their parent pid, bind nothing.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MailProg=/bin/true
ReturnToService=2
SchedulerParameters=sched_interval=2
MessageTimeout=30
SlurmdParameters=config_overrides
NodeName={node} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN
PartitionName=debug Nodes={node} Default=YES MaxTime=INFINITE State=UP
"""


class _Daemons:
    """The processes started so far; stop() ends them in reverse order, each in its own session."""

    def __init__(self) -> None:
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, cmd: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
        with open(log, "ab") as out:
            proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((name, proc))
        return proc

    def check_alive(self, logs: Path) -> None:
        for name, proc in self.procs:
            if proc.poll() is not None:
                raise RuntimeError(f"{name} exited with {proc.returncode}:\n{_tail(logs, name)}")

    def stop(self) -> None:
        for _, proc in reversed(self.procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
        for _, proc in reversed(self.procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


def _tail(root: Path, name: str) -> str:
    texts = []
    for log in sorted(root.glob(f"{name}*.log")):
        texts.append(f"--- {log.name}\n{log.read_text(errors='replace')[-3000:]}")
    return "\n".join(texts)


def _wait(predicate, what: str, timeout: float, daemons: _Daemons, root: Path) -> None:
    poll(predicate, timeout, what, alive=lambda: daemons.check_alive(root), interval=0.5,
         details=lambda: f":\n{_tail(root, 'slurm')}{_tail(root, 'munged')}")  # fmt: skip


def _cancel_jobs(env: dict[str, str]) -> None:
    """Jobs left behind (a failed test) must not outlive the cluster."""
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        subprocess.run(["scancel", "--user", "root"], env=env, capture_output=True, timeout=15)


def _srun_with_conf(root: Path, conf: Path) -> Path:
    """A directory with an ``srun`` that runs the real one with ``SLURM_CONF`` set to our slurm.conf.

    Inside an sbatch job the slurm-jobstep plugin (0.6) starts each job step with an ``srun`` whose
    environment has every ``SLURM_*`` variable removed, ``SLURM_CONF`` too. A real cluster keeps its
    configuration where srun looks by default (``/etc/slurm``) or serves it (configless); this test
    cluster keeps it in a temporary directory and must not write to /etc, so srun gets it back here.
    """
    bin_dir = root / "bin"
    bin_dir.mkdir(exist_ok=True)
    real = shutil.which("srun")
    if real is None:
        raise RuntimeError("srun not found on PATH")
    wrapper = bin_dir / "srun"
    wrapper.write_text(f'#!/bin/sh\nSLURM_CONF="{conf}" exec "{real}" "$@"\n')
    wrapper.chmod(0o755)
    return bin_dir


@contextlib.contextmanager
def running_slurm_cluster(tmp_dir: Path | str, timeout: float = 60.0) -> Iterator[dict[str, str]]:
    """Start munged, slurmctld and slurmd with their files in ``tmp_dir``; yield the client environment.

    The yielded dict is ``os.environ`` plus ``SLURM_CONF``; pass it to sbatch, squeue, sinfo or
    Snakemake's SLURM executor.
    """
    root = Path(tmp_dir).resolve()
    for sub in ("state", "spool", "munge"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    os.chmod(root / "munge", 0o700)  # munged refuses a key or socket in a directory others can write
    node = socket.gethostname().split(".")[0]
    munge_socket = root / "munge" / "munge.socket"
    key = root / "munge" / "munge.key"
    subprocess.run(["mungekey", "--create", "--keyfile", str(key)], check=True, capture_output=True)
    os.chmod(key, 0o600)

    conf = root / "slurm.conf"
    # 8 job slots on this machine's cores (config_overrides lets slurmd declare more CPUs than it
    # has): the run is I/O- and start-up-bound, and 8 jobs at once also make it the test of many
    # parallel writers against the tracking server.
    cpus = max(8, os.cpu_count() or 1)
    conf.write_text(slurm_conf(root, node, cpus, _real_memory_mb(), _free_ports(2), munge_socket))
    env = {
        **os.environ,
        "SLURM_CONF": str(conf),
        "PATH": f"{_srun_with_conf(root, conf)}{os.pathsep}{os.environ['PATH']}",
    }

    daemons = _Daemons()
    try:
        daemons.start(
            "munged",
            ["munged", "--foreground", "--force", f"--socket={munge_socket}", f"--key-file={key}",
             f"--pid-file={root / 'munge' / 'munged.pid'}", f"--seed-file={root / 'munge' / 'munged.seed'}",
             f"--log-file={root / 'munged.log'}"],
            env, root / "munged-out.log",
        )  # fmt: skip
        _wait(munge_socket.exists, "munged socket", timeout, daemons, root)
        # -i: ignore (empty) saved state; -D: foreground, so stop() can end it.
        daemons.start("slurmctld", ["slurmctld", "-D", "-i", "-f", str(conf)], env, root / "slurmctld-out.log")
        daemons.start("slurmd", ["slurmd", "-D", "-N", node, "-f", str(conf)], env, root / "slurmd-out.log")

        def node_idle() -> bool:
            result = subprocess.run(
                ["sinfo", "--noheader", "--nodes", node, "--format", "%t"], env=env, capture_output=True, text=True
            )
            return result.returncode == 0 and result.stdout.strip() == "idle"

        _wait(node_idle, f"node {node} idle in sinfo", timeout, daemons, root)
        yield env
    finally:
        _cancel_jobs(env)
        daemons.stop()
