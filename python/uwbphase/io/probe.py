"""Read a recording's structure in a child process first, so that libhdf5 cannot take the caller
down with it.

libhdf5 (2.0.0, as bundled with h5py 3.16) trusts a file's bytes: on some damaged files it loops
forever (a global heap collection whose size field is corrupt: ``H5HG__cache_heap_deserialize``)
or crashes (docs/robustness.md). The reader refuses the damage it can see without libhdf5
decoding it (type classes, declared sizes), but only a separate process survives the rest.
:func:`probe_recording` forks, opens the file with :class:`~uwbphase.io.RecordingReader` in the
child, reads every attribute, the 1-D datasets and the first and last CIR rows, and reports
back. A child killed by a signal or still busy after ``timeout_s`` becomes a one-line
:class:`~uwbphase.errors.RecordingFormatError` naming the file. The CLI probes every
recording it opens; the cost is one ``fork`` and the metadata read (milliseconds).
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import time
import warnings
from pathlib import Path

from ..errors import RecordingFormatError

__all__ = ["probe_recording"]

_POLL_S = 0.002


def _child(path: Path, fd: int) -> None:
    from .recording import RecordingReader

    message = b""
    try:
        with RecordingReader(path) as reader:
            n, step = reader.n_captures, 1
            for start in {0, max(n - 1, 0)} if n else ():
                reader.read_rows(start, start + step)
    except RecordingFormatError as exc:
        message = str(exc).encode("utf-8", "replace")
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, one line
        message = f"{path}: cannot read ({type(exc).__name__}: {exc})".encode("utf-8", "replace")
    with contextlib.suppress(OSError):
        os.write(fd, message[:4000])


#: seconds the child may take before the file is called hung (environment override:
#: UWBPHASE_PROBE_TIMEOUT_S); opening a healthy recording takes milliseconds
DEFAULT_TIMEOUT_S = 30.0


def probe_recording(path: str | os.PathLike[str], timeout_s: float | None = None) -> None:
    """Raise :class:`RecordingFormatError` if opening ``path`` as a recording fails, crashes or
    hangs; return quietly if it opens (or if this platform has no ``fork``)."""
    path = Path(path)
    if timeout_s is None:
        try:
            timeout_s = float(os.environ.get("UWBPHASE_PROBE_TIMEOUT_S", DEFAULT_TIMEOUT_S))
        except ValueError:
            timeout_s = DEFAULT_TIMEOUT_S
    if not hasattr(os, "fork"):
        return
    read_fd, write_fd = os.pipe()
    with warnings.catch_warnings():
        # Python >= 3.12 warns about fork() in a process with threads (numpy's BLAS pool);
        # the child only reads a file and leaves with os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # pragma: no cover - the child process
        try:
            os.close(read_fd)
            faulthandler.disable()  # a crash is reported by the parent, in one line
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            _child(path, write_fd)
        finally:
            os._exit(0)
    os.close(write_fd)
    try:
        status = _wait(pid, timeout_s)
        chunks = []
        while chunk := os.read(read_fd, 4096):
            chunks.append(chunk)
    finally:
        os.close(read_fd)
    if status is None:
        raise RecordingFormatError(
            f"{path}: corrupt HDF5 file (the HDF5 library hung reading it; stopped after "
            f"{timeout_s:g} s)"
        )
    if os.WIFSIGNALED(status):
        name = signal.Signals(os.WTERMSIG(status)).name
        raise RecordingFormatError(
            f"{path}: corrupt HDF5 file (the HDF5 library crashed reading it: {name})"
        )
    message = b"".join(chunks).decode("utf-8", "replace")
    if message:
        raise RecordingFormatError(message)


def _wait(pid: int, timeout_s: float) -> int | None:
    """The child's wait status, or None after killing it at the timeout."""
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return status
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return None
            time.sleep(_POLL_S)
    except BaseException:
        # interrupted (Ctrl-C): do not leave the child behind
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        raise
