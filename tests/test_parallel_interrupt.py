"""Ctrl-C during a parallel run: the workers ignore it, the parent stops them at once and
says one thing; jobs not yet started are not run."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from experiments.parallel import run_jobs

    def job(i, flags):
        import signal
        ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        Path(flags, f"started-{i}").write_text("ignored" if ignored else "handled")
        try:
            time.sleep(30)
        except KeyboardInterrupt:  # the worker was interrupted: the parent's Ctrl-C reached it
            Path(flags, f"interrupted-{i}").touch()
            raise
        return i

    try:
        run_jobs(job, [(i, sys.argv[1]) for i in range(8)], "test", workers=2)
    except KeyboardInterrupt:
        print("parent: interrupted", file=sys.stderr)
        sys.exit(130)
    """
)


def _as_from_a_shell() -> None:
    """The child's SIGINT as a shell starts a command: its default action, not blocked. A test
    process may hold SIGINT ignored or blocked (an xdist worker, a library's thread), and a
    child inherits both across exec: Python then never raises KeyboardInterrupt in it."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_the_workers_at_once_without_their_tracebacks(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True,
        preexec_fn=_as_from_a_shell,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("started-*"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(list(tmp_path.glob("started-*"))) == 2, "the workers did not start"
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
    _, err = proc.communicate(timeout=20)
    assert time.monotonic() - sent < 10  # not the 30 s of the running jobs, nor the queued ones
    assert proc.returncode == 130, err
    assert "parent: interrupted" in err
    started = sorted(tmp_path.glob("started-*"))
    assert [p.read_text() for p in started] == ["ignored", "ignored"]  # SIGINT ignored in each worker
    assert not list(tmp_path.glob("interrupted-*"))  # and no worker saw a KeyboardInterrupt
    assert "Traceback" not in err
    assert len(started) == 2  # the queued jobs never ran
