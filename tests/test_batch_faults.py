"""Faults of ``graspin batch`` and run_batch_file: interrupts, killed processes, full disks, caches.

Each fault runs in a subprocess (the CLI, as a user runs it) and every wait is bounded. After an
interrupt the command must exit within seconds, leave no worker process and no temporary file,
and leave an existing output as it was; a failed write must leave no corrupt output; a cache
folder that cannot be written, or a damaged cache file, must still give results.
"""

import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from graspin.fast.evaluator import StiffnessEvaluator
from graspin.io.batch_file import run_batch_file
from graspin.io.grasp_file import default_grasp_path

N_LONG = 20000  # with chunks of one grasp and two workers: about 30 s, interrupted after 1 s
TIMEOUT = 60  # [s] bound of any subprocess

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def configurations(grasp, path: Path, n: int, seed: int = 0) -> np.ndarray:
    """Write ``n`` configurations near the default grasp's q to ``path`` (.npz); return them."""
    rng = np.random.default_rng(seed)
    qs = grasp.q + 0.01 * rng.uniform(-1.0, 1.0, (n, grasp.hand.nq))
    np.savez(path, q=qs)
    return qs


def batch_command(configs: Path, out: Path, *options: str) -> list[str]:
    return [sys.executable, "-m", "graspin", "batch", str(default_grasp_path()), str(configs),
            "-o", str(out), "--structural", *options]


class Stderr:
    """Reads a process's stderr in a thread (the progress bar writes a lot)."""

    def __init__(self, process):
        self.text, self._process = "", process
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for chunk in iter(lambda: self._process.stderr.read1(4096), b""):
            self.text += chunk.decode(errors="replace")

    def wait_for(self, needle: str, timeout: float = TIMEOUT) -> None:
        """Wait until ``needle`` was written (an AssertionError if the process ends first)."""
        deadline = time.monotonic() + timeout
        while needle not in self.text:
            if time.monotonic() > deadline or self._process.poll() is not None:
                raise AssertionError(f"{needle!r} not seen on stderr: {self.text[-2000:]}")
            time.sleep(0.05)

    def lines(self) -> list[str]:
        """The lines apart from the progress bar's and a fresh install's compile announcement."""
        self._thread.join(5.0)
        text = self.text.replace("\r", "\n")
        return [line for line in text.splitlines() if line and "grasps" not in line
                and not line.startswith("[")
                and not line.startswith("graspin: compiling graspin's kernel")]


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (dead, waiting to be reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_gone(pids, timeout: float = 10.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while any(running(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [p for p in pids if running(p)]


@pytest.fixture
def workdir(tmp_path, default_grasp):
    """A folder with long configurations and an existing good output."""
    configurations(default_grasp, tmp_path / "q.npz", N_LONG)
    np.savez(tmp_path / "out.npz", K=np.eye(6)[None])  # the good output of an earlier run
    return tmp_path


def start_long_batch(workdir: Path, jobs: int = 2):
    """A batch of N_LONG grasps, once its workers run (their pids and stderr)."""
    command = batch_command(workdir / "q.npz", workdir / "out.npz", "--jobs", str(jobs),
                            "--chunk-size", "1", "--force")
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True, cwd=workdir)
    stderr = Stderr(process)
    stderr.wait_for(f"/{N_LONG} grasps")  # the workers have sent results
    workers = children(process.pid)
    assert len(workers) >= jobs if jobs > 1 else workers == [], workers
    return process, stderr, workers


def assert_nothing_left(workdir: Path, before: bytes) -> None:
    assert sorted(p.name for p in workdir.iterdir()) == ["out.npz", "q.npz"]
    assert (workdir / "out.npz").read_bytes() == before  # the earlier output, untouched


@linux_only
@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGTERM to the group", "SIGTERM",
                                 "SIGINT to the group, one process"])
def test_an_interrupted_two_process_batch_exits_at_once_and_leaves_nothing(workdir, how):
    before = (workdir / "out.npz").read_bytes()
    process, stderr, workers = start_long_batch(workdir, 1 if "one process" in how else 2)
    signum = signal.SIGINT if how.startswith("SIGINT") else signal.SIGTERM
    sent = time.monotonic()
    if "group" in how:  # Ctrl-C in a terminal, or a job scheduler ending the job
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    try:
        code = process.wait(timeout=10)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert time.monotonic() - sent < 10
    assert code == (130 if signum == signal.SIGINT else 143)
    assert wait_gone(workers) == []
    if signum == signal.SIGINT:
        assert stderr.lines() == ["graspin: interrupted"]  # one line, no traceback
    assert_nothing_left(workdir, before)


@linux_only
def test_a_killed_batch_takes_its_workers_along_and_the_next_run_cleans_up(workdir, default_grasp):
    before = (workdir / "out.npz").read_bytes()
    process, _, workers = start_long_batch(workdir)
    process.kill()  # SIGKILL: no cleanup can run in the process itself
    process.wait(timeout=10)
    assert wait_gone(workers) == []  # no orphans
    left = [p.name for p in workdir.iterdir() if p.name not in ("q.npz", "out.npz")]
    assert left == [f".out.npz.graspin-{process.pid}.partial"]  # found by its name
    assert (workdir / "out.npz").read_bytes() == before
    configurations(default_grasp, workdir / "q.npz", 3)
    run_batch_file(default_grasp_path(), workdir / "q.npz", workdir / "out.npz",
                   structural=True, overwrite=True)
    assert sorted(p.name for p in workdir.iterdir()) == ["out.npz", "q.npz"]


def test_a_full_disk_during_the_final_write_leaves_the_old_output(tmp_path, default_grasp):
    # RLIMIT_FSIZE caps each file: the memory-mapped arrays fit, the final .npz does not.
    n = 2000
    configurations(default_grasp, tmp_path / "q.npz", n)
    np.savez(tmp_path / "out.npz", K=np.eye(6)[None])
    before = (tmp_path / "out.npz").read_bytes()
    limit = 1_000_000  # [bytes] > K's 576 kB, < the output's 1.5 MB

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = subprocess.run(
        batch_command(tmp_path / "q.npz", tmp_path / "out.npz", "--force", "--no-progress"),
        capture_output=True, text=True, timeout=TIMEOUT, preexec_fn=limited,
    )
    assert result.returncode == 2, result.stderr
    # a fresh install announces the kernel's compile first (its cache may not exist yet)
    error = [line for line in result.stderr.strip().splitlines()
             if not line.startswith("graspin: compiling graspin's kernel")]
    assert len(error) == 1 and error[0].startswith("graspin: error: ")
    assert str(tmp_path / "out.npz") in error[0] and "File too large" in error[0]
    assert_nothing_left(tmp_path, before)


def test_an_error_inside_the_writer_leaves_no_corrupt_output(tmp_path, monkeypatch, default_grasp):
    import errno

    qs = configurations(default_grasp, tmp_path / "q.npz", 4)
    real = np.savez

    def failing(file, *args, **kwds):  # writes part of the archive, then the disk is full
        real(file, *args, **kwds)
        file.truncate(100)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", failing)
    for existing in (False, True):
        out = tmp_path / "out.npz"
        if existing:
            np.savez_compressed(out, K=np.eye(6)[None])
        before = out.read_bytes() if existing else None
        with pytest.raises(OSError, match=f"writing {out} failed: No space left"):
            run_batch_file(default_grasp_path(), tmp_path / "q.npz", out, structural=True,
                           overwrite=True)
        assert (out.read_bytes() if out.exists() else None) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == (
            ["out.npz", "q.npz"] if existing else ["q.npz"])
    monkeypatch.setattr(np, "savez", real)
    run_batch_file(default_grasp_path(), tmp_path / "q.npz", out, structural=True,
                   overwrite=True)
    with np.load(out) as data:
        np.testing.assert_array_equal(data["q"], qs)


# -- the compiled kernel's cache ------------------------------------------------------------------
def only_cache_dir(folder: Path) -> dict:
    """An environment in which numba caches in ``folder`` only (NUMBA_CACHE_DIR)."""
    return dict(os.environ, NUMBA_CACHE_DIR=str(folder),
                NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator")


CHOLESKY = (  # a small kernel's first call, checked
    "import warnings, numpy as np\n"
    "warnings.simplefilter('default')\n"
    "from graspin.fast import _linalg\n"
    "A = np.array([[4.0, 2.0], [2.0, 3.0]])\n"
    "assert _linalg._cholesky(A, 2)\n"
    "np.testing.assert_allclose(A[1, 1], np.sqrt(2.0))\n"
)


def test_no_writable_cache_folder_still_imports_and_computes(tmp_path):
    # As a read-only install with no writable home: no folder numba may cache in (a path
    # under a regular file cannot be created, even by root). One small kernel stands for all
    # (the whole kernel would compile for a minute here); the compile is announced once.
    (tmp_path / "file").write_text("")
    env = only_cache_dir(tmp_path / "file" / "cache")
    version = subprocess.run([sys.executable, "-m", "graspin", "--version"], env=env,
                             capture_output=True, text=True, timeout=TIMEOUT)
    assert version.returncode == 0, version.stderr
    assert version.stdout.startswith("graspin ")
    script = "import logging\nlogging.basicConfig(format='%(message)s')\n" \
             "logging.getLogger('graspin').setLevel(logging.INFO)\n" + CHOLESKY
    result = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                            text=True, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    assert result.stderr.splitlines() == [
        "compiling graspin's kernel (about 20 s); no writable cache folder, so each process "
        "compiles it again (set NUMBA_CACHE_DIR to a writable folder)"
    ]


@pytest.mark.parametrize("damaged", ["nbi", "nbc"])
def test_a_damaged_cache_file_is_rebuilt_with_one_warning(tmp_path, damaged):
    # One small kernel stands for all: each has its own index (.nbi) and data files (.nbc).
    env = only_cache_dir(tmp_path / "cache")

    def run():
        result = subprocess.run([sys.executable, "-c", CHOLESKY], env=env, capture_output=True,
                                text=True, timeout=TIMEOUT)
        assert result.returncode == 0, result.stderr
        return [line for line in result.stderr.splitlines() if "Warning" in line]

    assert run() == []  # compiled and cached
    files = sorted((tmp_path / "cache").rglob(f"_linalg._cholesky-*.{damaged}"))
    assert files
    for path in files:  # truncated, as by a full disk or a killed process
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    warned = run()
    assert len(warned) == 1 and "GraspinWarning" in warned[0] and "damaged" in warned[0]
    assert run() == []  # rebuilt: it loads again, silently


@linux_only
def test_a_killed_batch_resumes_from_its_last_checkpoint(workdir, default_grasp):
    process, stderr, workers = start_long_batch(workdir)
    stderr.wait_for(f"{N_LONG // 20}/{N_LONG} grasps")  # a checkpoint a second: some written
    time.sleep(1.5)
    process.kill()
    process.wait(timeout=10)
    assert wait_gone(workers) == []
    result = subprocess.run(
        batch_command(workdir / "q.npz", workdir / "out.npz", "--force", "--resume",
                      "--no-progress", "--chunk-size", "2000"),
        capture_output=True, text=True, timeout=TIMEOUT, cwd=workdir,
    )
    assert result.returncode == 0, result.stderr
    (line,) = [line for line in result.stderr.splitlines() if "resuming" in line]
    rows = int(line.split("from configuration ")[1].split()[0])
    assert 0 < rows < N_LONG
    with np.load(workdir / "q.npz") as data:
        qs = data["q"]
    ref = StiffnessEvaluator.from_grasp(default_grasp).batch(qs)
    with np.load(workdir / "out.npz") as data:
        np.testing.assert_allclose(data["K"], ref.K, rtol=1e-12, atol=1e-12 * np.abs(ref.K).max())
        np.testing.assert_array_equal(data["n_free"], ref.n_free)
        np.testing.assert_array_equal(data["is_stable"], ref.is_stable)
    assert sorted(p.name for p in workdir.iterdir()) == ["out.npz", "q.npz"]
