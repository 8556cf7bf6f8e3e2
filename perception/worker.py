"""A second process that shares a frame's per-detection work (the pose fits) with the calling one,
so that the perception step runs on both CPU cores.

The pose fit is numpy and OpenCV on small arrays: it holds the GIL most of the time, and two threads
were measured slower than one. :class:`SplitRunner` therefore starts one worker interpreter
(``python -m perception.worker``, a fresh process: nothing of the caller's torch or simulator state is
inherited and no user script is re-imported) and sends it the function once. For each batch of jobs:

- the worker takes jobs from the front, the caller from the back; each announces the job it starts
  (the worker a *start*, the caller a *claim*) and stops when the other side has reached it, so the
  two meet wherever the work splits evenly (a job both started in the same instant is done twice,
  and the caller's result is kept: the same function on the same input gives the same result);
- messages are length-prefixed pickles on the worker's stdin and stdout.

Nothing is lost when the worker is slow to start, dies or fails: until it has said it is ready the
caller does everything; a job the worker did not return (an error, a crash, no answer within
``timeout``) is done by the caller, whose exception, if the job raises, is the one the user sees. A
worker that died or stopped answering is not used again (one warning in the log).
"""

from __future__ import annotations

import logging
import os
import pickle
import select
import struct
import subprocess
import sys
import time
import weakref
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from perception.errors import PerceptionError

log = logging.getLogger(__name__)

_HEADER = struct.Struct("<Q")


class _Channel:
    """Length-prefixed pickles over a pair of pipe file descriptors."""

    def __init__(self, fd_in: int, fd_out: int) -> None:
        self.fd_in, self.fd_out = fd_in, fd_out
        self._buf = bytearray()
        self.closed = False  # the other end has closed its side

    def send(self, obj: Any) -> None:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(_HEADER.pack(len(data)) + data)
        while view:
            view = view[os.write(self.fd_out, view) :]

    def receive(self, timeout: float | None) -> list[Any]:
        """The complete messages available within ``timeout`` seconds (0: what is there now; None: wait
        for at least one, or for the other end to close)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            out = self._parse()
            if out or self.closed:
                return out
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self.fd_in], [], [], wait)
            if not ready:
                return out
            chunk = os.read(self.fd_in, 1 << 20)
            if not chunk:
                self.closed = True
            self._buf += chunk

    def _parse(self) -> list[Any]:
        out = []
        while len(self._buf) >= _HEADER.size:
            (n,) = _HEADER.unpack_from(self._buf)
            if len(self._buf) < _HEADER.size + n:
                break
            out.append(pickle.loads(bytes(self._buf[_HEADER.size : _HEADER.size + n])))
            del self._buf[: _HEADER.size + n]
        return out


def _stop(proc: subprocess.Popen) -> None:
    try:
        proc.stdin.close()  # the worker exits at the end of its input
        proc.wait(timeout=2.0)
    except Exception:  # noqa: BLE001 - best effort at exit
        proc.kill()


class SplitRunner:
    """Runs ``fn`` over batches of jobs, shared between the calling process and one worker process.

    Args:
        fn: a picklable callable (a module-level function or a picklable object's method) whose module
            the worker can import; it must not depend on state of the calling process beyond what is
            pickled with it.
        enabled: False: everything runs in the calling process (no worker is started; also off where
            the OS is not POSIX).
        timeout: seconds a batch may wait for the worker's answers before the caller does the rest
            itself and stops using the worker.

    ``last_stats`` after :meth:`map`: ``worker_jobs`` (jobs whose result came from the worker) and
    ``worker_cpu_s`` (the worker's CPU time on them).
    """

    def __init__(self, fn: Callable[[Any], Any], enabled: bool = True, timeout: float = 30.0) -> None:
        self.fn = fn
        self.enabled = bool(enabled) and os.name == "posix"  # select() on pipes: POSIX only
        self.timeout = float(timeout)
        self.last_stats: dict[str, float] = {"worker_jobs": 0.0, "worker_cpu_s": 0.0}
        self._proc: subprocess.Popen | None = None
        self._chan: _Channel | None = None
        self._ready = False
        self._failed = False
        self._batch = 0

    # --- the worker's life ----------------------------------------------------------------------
    def start(self) -> None:
        """Start the worker (it is started by the first :meth:`map` otherwise); returns at once."""
        if not self.enabled or self._proc is not None or self._failed:
            return
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = "1"  # one core: the caller uses the other
        try:
            payload = pickle.dumps(self.fn, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            raise PerceptionError(f"the job function cannot be sent to a worker process: {exc}") from exc
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "perception.worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=env,
                cwd=root,
            )
        except OSError as exc:
            self._give_up(f"could not start: {exc}")
            return
        self._chan = _Channel(self._proc.stdout.fileno(), self._proc.stdin.fileno())
        self._chan.send(("init", payload))
        weakref.finalize(self, _stop, self._proc)

    @property
    def ready(self) -> bool:
        """The worker has started and loaded the function (checked without waiting)."""
        if self._ready or self._chan is None or self._failed:
            return self._ready
        for msg in self._chan.receive(0.0):
            if msg[0] == "ready":
                self._ready = True
            elif msg[0] == "fatal":
                self._give_up(msg[1])
        if self._chan.closed and not self._ready:
            self._give_up("exited while starting")
        return self._ready

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Start the worker if needed and wait until it is ready (or ``timeout`` s); returns ``ready``."""
        self.start()
        deadline = time.monotonic() + timeout
        while not self.ready and not self._failed and self._chan is not None and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.ready

    def close(self) -> None:
        """Stop the worker (later batches run in the calling process)."""
        if self._proc is not None:
            _stop(self._proc)
        self._proc, self._chan, self._ready, self.enabled = None, None, False, False

    def _give_up(self, why: str) -> None:
        log.warning("pose worker process %s; the calling process does all the work from now on", why)
        self._failed, self._ready = True, False
        if self._proc is not None:
            self._proc.kill()

    # --- batches ----------------------------------------------------------------------------------
    def map(self, jobs: Sequence[Any]) -> list[Any]:
        """``[fn(job) for job in jobs]``, computed by both processes when the worker is ready."""
        jobs = list(jobs)
        self.last_stats = {"worker_jobs": 0.0, "worker_cpu_s": 0.0}
        self.start()
        if len(jobs) < 2 or not self.ready:
            return [self.fn(j) for j in jobs]
        self._batch += 1
        b, n = self._batch, len(jobs)
        results: dict[int, Any] = {}
        mine: dict[int, Any] = {}
        started, ended = -1, False
        cpu = 0.0

        def take(msgs: list) -> None:
            nonlocal started, ended, cpu
            for msg in msgs:
                if msg[1] != b:
                    continue  # a late answer of an earlier batch
                if msg[0] == "start":
                    started = max(started, msg[2])
                elif msg[0] == "done":
                    results[msg[2]] = msg[3]
                    cpu += msg[4]
                elif msg[0] == "error":
                    log.debug("pose worker: job %d failed there (%s); done here", msg[2], msg[3])
                elif msg[0] == "end":
                    ended = True

        try:
            self._chan.send(("batch", b, jobs))
            j = n - 1
            while j >= 0:
                take(self._chan.receive(0.0))
                if j <= started or self._chan.closed:
                    break
                self._chan.send(("claim", b, j))
                mine[j] = self.fn(jobs[j])
                j -= 1
            deadline = time.monotonic() + self.timeout
            while not ended and not self._chan.closed and time.monotonic() < deadline:
                take(self._chan.receive(max(0.0, deadline - time.monotonic())))
        except OSError as exc:  # a broken pipe: the worker died
            self._give_up(f"failed ({exc})")
            ended = True
        if not ended:
            self._give_up("exited" if self._chan.closed else f"did not answer within {self.timeout:g} s")
        out = []
        for k in range(n):
            if k in mine:
                out.append(mine[k])
            elif k in results:
                out.append(results[k])
                self.last_stats["worker_jobs"] += 1
            else:
                out.append(self.fn(jobs[k]))
        self.last_stats["worker_cpu_s"] = cpu
        return out


# --- the worker's side ----------------------------------------------------------------------------
def _serve() -> None:
    # messages go out on a private copy of stdout; anything printed goes to stderr
    out_fd = os.dup(1)
    os.dup2(2, 1)
    chan = _Channel(0, out_fd)
    msgs: list = []
    fn = None
    claims: dict[int, int] = {}
    last = 0  # the last batch finished
    while True:
        if not msgs:
            msgs = chan.receive(None)
            if not msgs and chan.closed:
                return
        msg = msgs.pop(0)
        if msg[0] == "init":
            import cv2

            cv2.setNumThreads(1)
            try:
                fn = pickle.loads(msg[1])
            except Exception as exc:  # noqa: BLE001 - reported to the caller, which goes on alone
                chan.send(("fatal", f"could not load the job function: {exc}"))
                return
            chan.send(("ready",))
        elif msg[0] == "claim":
            if msg[1] > last:  # a claim that came after its batch was finished is void
                claims[msg[1]] = min(claims.get(msg[1], msg[2]), msg[2])
        elif msg[0] == "batch":
            _, b, jobs = msg
            for k in range(len(jobs)):
                for m in chan.receive(0.0):  # the caller's claims since the last job
                    if m[0] == "claim":
                        claims[m[1]] = min(claims.get(m[1], m[2]), m[2])
                    else:
                        msgs.append(m)
                if k >= claims.get(b, len(jobs)):
                    break
                chan.send(("start", b, k))
                t = time.process_time()
                try:
                    r = fn(jobs[k])
                except Exception as exc:  # noqa: BLE001 - the caller redoes the job and sees the error
                    chan.send(("error", b, k, repr(exc)))
                    continue
                chan.send(("done", b, k, r, time.process_time() - t))
            chan.send(("end", b))
            claims.pop(b, None)
            last = b


if __name__ == "__main__":
    _serve()
