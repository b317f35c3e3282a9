"""Files that are either complete or absent: write to a temporary name beside the target, then rename.

Every file vlmplan writes for a user (plan.json, figures, keyframes, scene.html, transcripts,
exports, sweep results, cache entries, saved scenes and tasks) goes through here, so a run killed
at any instant (kill -9, a power cut) leaves each file either complete or not there at all, never
half written. ``os.replace`` within one directory is atomic on POSIX and Windows.

* :func:`write_text` / :func:`write_bytes`: one file, atomically.
* :func:`replacing`: a context manager giving a temporary path for writers that insist on a path
  of their own (matplotlib's ``savefig``, PIL); the target appears only if the block succeeds.
* :func:`check_writable`: the check made *before* any work that a folder can be created and
  written (so an unwritable ``--out`` fails before a render or a paid call).

A disk that fills up (ENOSPC), a quota (EDQUOT), a read-only file system or a missing permission
raise :class:`~vlmplan.errors.OutputError` naming the file and the cause, with the temporary file
removed and the previous version of the target (if any) untouched.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError

TMP_PREFIX = ".vlmplan-tmp-"
"""Temporary files and staging folders start with this; a killed run may leave one behind (ignore or delete it)."""

_CAUSES = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOTDIR: "a path component is a file, not a folder",
    errno.EEXIST: "a file is in the way of a folder on its path",
    errno.EISDIR: "it is a folder",
    errno.ENAMETOOLONG: "file name too long",
}


def describe_os_error(err: OSError) -> str:
    """A short cause for an OSError ('no space left on device', 'permission denied', ...)."""
    return _CAUSES.get(err.errno, err.strerror or type(err).__name__)


def output_error(path: str | Path, err: OSError, what: str = "write") -> OutputError:
    """The one-line error for an OSError while writing ``path``."""
    hint = {errno.ENOSPC: "; free some space or write elsewhere",
            errno.EDQUOT: "; free some space or write elsewhere",
            errno.EROFS: "; choose a writable folder",
            errno.EACCES: "; choose a folder you can write to",
            errno.EPERM: "; choose a folder you can write to"}.get(err.errno, "")
    out = OutputError(f"cannot {what} {path}: {describe_os_error(err)}{hint}")
    out.cause = describe_os_error(err)
    return out


def _tmp_for(path: Path) -> tuple[int, str]:
    path.parent.mkdir(parents=True, exist_ok=True)
    return tempfile.mkstemp(dir=path.parent, prefix=TMP_PREFIX, suffix=path.suffix)


def _unlink_quietly(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass


def write_bytes(path: str | Path, data: bytes, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename).

    fsync: also flush the file to the disk before the rename (survives a power cut, not only a
    killed process; slower).
    """
    path = Path(path)
    tmp = None
    try:
        fd, tmp = _tmp_for(path)
        with os.fdopen(fd, "wb") as f:
            view = memoryview(data)
            while view:
                n = os.write(f.fileno(), view)
                view = view[n:]
            if fsync:
                os.fsync(f.fileno())
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, path)
        tmp = None
    except OSError as e:
        raise output_error(path, e) from None
    finally:
        if tmp is not None:
            _unlink_quietly(tmp)
    return path


def write_text(path: str | Path, text: str, fsync: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"), fsync=fsync)


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed to ``path`` if the block succeeds,
    deleted if it raises. The temporary name keeps the suffix (writers pick formats by it)."""
    path = Path(path)
    try:
        fd, tmp = _tmp_for(path)
        os.close(fd)
    except OSError as e:
        raise output_error(path, e) from None
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, path)
        tmp = None
    except OSError as e:
        raise output_error(path, e) from None
    finally:
        if tmp is not None:
            _unlink_quietly(tmp)


def check_writable(folder: str | Path, what: str = "output folder") -> Path:
    """Check, before any work, that ``folder`` can be written: an existing folder gets a probe
    file written and deleted in it; a missing one needs its nearest existing parent to be a
    folder in which a sub-folder can be made (probed with a temporary folder). Nothing is
    created or left behind.

    Raises OutputError naming the folder and the cause (a file in the way, permission denied,
    a read-only or full disk).
    """
    folder = Path(folder)
    probe_in = folder
    while not probe_in.exists():
        if probe_in.parent == probe_in:
            break
        probe_in = probe_in.parent
    if not probe_in.is_dir():
        where = "is a file" if probe_in == folder else f"is inside {probe_in}, which is a file"
        raise OutputError(f"{what} {folder} {where}, not a folder; give a folder path")
    try:
        if probe_in == folder:
            fd, probe = tempfile.mkstemp(dir=folder, prefix=TMP_PREFIX + "probe-")
            try:
                os.write(fd, b"ok")
            finally:
                os.close(fd)
                _unlink_quietly(probe)
        else:
            os.rmdir(tempfile.mkdtemp(dir=probe_in, prefix=TMP_PREFIX + "probe-"))
    except OSError as e:
        raise OutputError(f"{what} {folder} is not writable: {describe_os_error(e)}"
                          f"{'' if probe_in == folder else f' (in {probe_in})'}; "
                          "choose a folder you can write to") from None
    return folder


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # read once at import: os.umask is process-wide and not thread-safe


def _umask() -> int:
    return _UMASK
