"""Output files, checked before the work and moved into place safely: the one home of these rules.

`output_path` refuses, before any work, a path that cannot be written: not a str (a bytes path), not
valid UTF-8, a name over 255 bytes or a path over 4095 (the Linux limits), a missing or unwritable
directory (never created), a directory, a FIFO, socket or block device, a read-only file.
`install` moves a finished temporary file into place: by rename over a regular file or nothing (a
symlink's target is replaced, the link kept); a character device (/dev/null) is written in place,
never replaced by a regular file. `exclusive` locks an output against a second run writing it at once.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from armik.errors import ArmikError

NAME_MAX, PATH_MAX = 255, 4095
"""Bytes in a file name, and in a whole path (Linux's limits; most file systems share the first)."""


def output_path(path: Any, what: str) -> Path:
    """`path` as a Path that can be written, or ArmikError saying why not (nothing is created).

    Args:
        path: a str or os.PathLike naming the file to write; what: what it is ("the recording").
    Returns:
        The path.
    Raises:
        ArmikError: naming `what` and the path (printable: undecodable bytes escaped).
    """
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ArmikError(f"{what} must be a path given as text (str or pathlib.Path), got {type(path).__name__}")
    text = os.fspath(path)
    if not isinstance(text, str) or not text or "\0" in text:
        raise ArmikError(f"{what} must be a non-empty path given as text (no NUL character), got {path!r}")
    try:
        raw = text.encode("utf-8")
    except UnicodeEncodeError:
        raise ArmikError(f"{what} {text!r} is not valid UTF-8: give a name in UTF-8") from None
    p = Path(text)
    if len(raw) > PATH_MAX or len(p.name.encode("utf-8")) > NAME_MAX:
        raise ArmikError(f"{what} path is too long ({len(raw)} bytes, file name {len(p.name.encode('utf-8'))}): "
                         f"at most {NAME_MAX} bytes per name and {PATH_MAX} in all")
    target = Path(os.path.realpath(p))  # a symlink: its target is what gets written
    parent = target.parent
    if not parent.is_dir():
        raise ArmikError(f"cannot write {what} {text}: directory {p.parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ArmikError(f"cannot write {what} {text}: directory {p.parent} is not writable")
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return p
    except OSError as exc:
        raise ArmikError(f"cannot write {what} {text}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise ArmikError(f"cannot write {what} {text}: it is a directory; give a file name")
    if not (stat.S_ISREG(mode) or stat.S_ISCHR(mode)):
        raise ArmikError(f"cannot write {what} {text}: it is not a regular file (a FIFO, socket or block device)")
    if not os.access(target, os.W_OK):
        raise ArmikError(f"cannot write {what} {text}: the file is read-only")
    return p


def is_device(path: Path) -> bool:
    """Whether path (after symlinks) is a character device such as /dev/null: written in place, never renamed over."""
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


def temp_name(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh name for a temporary file holding `path`'s contents: hidden, beside its (symlink-resolved)
    target, so that `install` renames within one file system; in the system's temporary directory for a
    device. Nothing is created: a caller that holds the name before the file exists can always remove it.

    Args:
        path: the output's path; suffix: the temporary file's suffix.
    Returns:
        The path (not created).
    """
    target = Path(os.path.realpath(path))
    folder = tempfile.gettempdir() if is_device(target) else str(target.parent)
    return Path(folder) / f".{target.name[:200]}.{secrets.token_hex(8)}{suffix}"


def create(tmp: Path, path: Path) -> bool:
    """Create the empty file tmp (owner read and write only, as mkstemp); False if the name is taken.

    Args:
        tmp: from `temp_name`; path: the output, for the message.
    Returns:
        True when created, False when a file of that name exists already.
    Raises:
        ArmikError: when it cannot be created.
    """
    try:
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except FileExistsError:
        return False
    except OSError as exc:
        raise ArmikError(f"cannot write {path}: {exc.strerror or exc}") from None
    return True


def install(tmp: Path, path: Path) -> None:
    """Move the finished temporary file `tmp` into place at `path` (see the module docstring); tmp is gone after.

    Args:
        tmp: a finished temporary file from `temp_name` and `create`; path: the output.
    Returns:
        None.
    Raises:
        ArmikError: when the file system refuses (full, read-only, gone), with its reason.
    """
    target = Path(os.path.realpath(path))
    try:
        if is_device(target):
            with open(tmp, "rb") as src, open(target, "wb") as dst:
                shutil.copyfileobj(src, dst)
            return
        mode = target.stat().st_mode & 0o777 if target.exists() else 0o644
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except OSError as exc:
        raise ArmikError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def writing(path: Path, what: str = "", suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file (`temp_name`, `create`) to write `path`'s contents into; moved into place (`install`) when
    the block ends, removed when it raises: never a half-written output, and no temporary file left
    behind, even by a Ctrl-C just as it is created (its name is held first: `temp_name`, `create`).

    Args:
        path: the output (checked with `output_path` first); what: how to name it in a message (default the
            path); suffix: the temporary file's.
    Yields:
        The temporary file's path.
    Raises:
        ArmikError: when the file system refuses (full, read-only), with its reason.
    """
    tmp = temp_name(path, suffix)
    try:
        while not create(tmp, path):  # named before it exists: a Ctrl-C as it is made still removes it
            tmp = temp_name(path, suffix)
        yield tmp
        install(tmp, path)
    except OSError as exc:
        raise ArmikError(f"cannot write {what or path}: {exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)  # gone already after install: its rename moved it


def write_text(path: Path, text: str) -> None:
    """Write text to `path` through a temporary file (`writing`).

    Args:
        path: the output (checked with `output_path` first); text: its contents.
    Returns:
        None.
    """
    with writing(path) as tmp:
        tmp.write_text(text, newline="")


@contextlib.contextmanager
def exclusive(path: Any, what: str = "--out") -> Iterator[None]:
    """Hold a lock on the output `path` for a run that writes it (and its companions) several times: a
    second run on the same output fails at once instead of mixing its files with this one's.

    The lock is `flock` on a hidden file beside the output (`.<name>.lock`), removed at the end; a
    stale one (its run killed) is free again, since the kernel drops the lock with the process.

    Args:
        path: the output; what: how the user named it (for the message).
    Yields:
        None, while the lock is held.
    Raises:
        ArmikError: when another run holds it.
    """
    import fcntl

    target = Path(os.path.realpath(path))
    lock = target.with_name(f".{target.name[:200]}.lock")
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ArmikError(f"another run is writing {what} {path} (it holds {lock}); wait for it to finish, or "
                             "choose another output") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino  # not unlinked by a finishing run meanwhile
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)
