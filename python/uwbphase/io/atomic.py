"""Atomic file writes: a temporary file in the target's directory, renamed onto the target.

A reader never sees a half-written file, and a write that fails leaves no partial output.

The rules every output of uwbphase follows:

- the target is checked before any work (:func:`check_output_target`): an empty name, a
  directory, a FIFO, a device, a socket, a missing or read-only directory, or one of the
  command's own inputs is refused with one line naming the target;
- a symlink is written through: the file it points to is replaced, the link stays;
- a new file gets ``0666 & ~umask`` like any file the user creates, a replaced file keeps its
  mode;
- the data are flushed to disk (``fsync``) before the rename, so a full disk or a quota is
  reported as an error here (:class:`~uwbphase.errors.OutputError`) and never as a truncated
  file later;
- the temporary file is ``.NAME.<pid>-<random>.uwbphase-tmp``; it is removed when the write
  fails or is interrupted (SIGINT, and SIGTERM in the CLI); one left by a process that was
  killed (SIGKILL, power loss) is removed by the next write of the same target.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import OutputError

__all__ = [
    "TEMP_SUFFIX",
    "check_output_target",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
]

#: ending of every temporary file of uwbphase
TEMP_SUFFIX = ".uwbphase-tmp"
_TEMP_NAME = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[0-9a-f]{8}" + re.escape(TEMP_SUFFIX) + "$")

_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def check_output_target(
    path: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]] = ()
) -> Path:
    """The file a write of ``path`` replaces (symlinks followed), after checking that it can be
    written; raises :class:`OutputError` (``"<path>: <what>"``) before any work is done."""
    text = os.fspath(path)
    if not text:
        raise OutputError("'': empty output file name")
    given = Path(text)
    real = Path(os.path.realpath(given))
    try:
        st: os.stat_result | None = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{given}: cannot use as output ({exc.strerror or exc})") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{given}: is a directory, expected a file name")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(
                f"{given}: is {_kind(st.st_mode)}, not a regular file; refusing to replace it"
            )
        for source in inputs:
            same = False
            with contextlib.suppress(OSError):
                same = os.path.samefile(source, real)
            if same:
                raise OutputError(
                    f"{given}: is the input {os.fspath(source)}; choose another output file"
                )
    parent = real.parent
    if not parent.is_dir():
        raise OutputError(f"{given}: output directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{given}: output directory {parent} is not writable")
    return real


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # someone else's process (or a PID we cannot test): leave its file
    return True


def _remove_stale(target: Path) -> None:
    """Remove temporary files of ``target`` left by uwbphase processes that no longer run."""
    with contextlib.suppress(OSError), os.scandir(target.parent) as entries:
        for entry in entries:
            m = _TEMP_NAME.match(entry.name)
            if m is None or m["name"] != target.name or int(m["pid"]) == os.getpid():
                continue
            if not _pid_alive(int(m["pid"])):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _create_temp(target: Path) -> Path:
    """A new empty temporary file beside ``target`` with the mode the target will have."""
    try:
        old_mode: int | None = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        old_mode = None
    for _ in range(100):
        tmp = target.parent / f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}{TEMP_SUFFIX}"
        try:
            # 0o666 & ~umask, as for any file the user creates
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        try:
            if old_mode is not None:
                os.fchmod(fd, old_mode)  # a replaced file keeps its mode
        finally:
            os.close(fd)
        return tmp
    raise OutputError(f"{target}: cannot create a temporary file")  # pragma: no cover


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _as_output_error(given: Path, exc: OSError) -> OutputError:
    what = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        what += " (nothing was written)"
    return OutputError(f"{given}: cannot write ({what})")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = TEMP_SUFFIX) -> Iterator[Path]:
    """A temporary path beside ``path``: flushed and renamed onto ``path`` when the block ends,
    removed if the block raises (or is interrupted). An ``OSError`` inside the block or at the
    rename becomes :class:`OutputError` naming ``path`` (not the temporary file).

    ``suffix`` is accepted for compatibility and ignored: every temporary file of uwbphase
    ends in :data:`TEMP_SUFFIX` so that stale ones can be recognised.
    """
    del suffix
    given = Path(path)
    target = check_output_target(given)
    _remove_stale(target)
    try:
        tmp = _create_temp(target)
    except OSError as exc:
        raise _as_output_error(given, exc) from None
    try:
        try:
            yield tmp
            _fsync(tmp)
            os.replace(tmp, target)
        except OutputError:
            raise
        except OSError as exc:
            raise _as_output_error(given, exc) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes | memoryview) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, newline: str | None = None
) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, creating its directory; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline=newline)
    return path
