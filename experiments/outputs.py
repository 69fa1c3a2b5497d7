"""Every file gateplan writes goes through here: written whole or not at all, never over the
user's files unless asked.

- Atomic writes: the content goes to a temp file in the target's own folder (same file system),
  is flushed and fsync'ed, then `os.replace`d over the target. A kill at any moment leaves the
  old file or the new one, never a truncated one; the target is never opened for writing.
- Reservation before work: `check_file_out` / `RunFolder` / `check_sweep_out` say at once (one
  line, `OutputError`) when an output exists and --force was not given, is a folder where a
  file is wanted (or the reverse), or cannot be written, so no plan is computed for nothing.
- `FolderLock`: an advisory `fcntl.flock` on a file in a folder, so two sweeps never share one.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from planners.errors import FlightError, OutputError, PlanningError

__all__ = [
    "replacing",
    "write_text",
    "write_bytes",
    "write_json",
    "write_table",
    "save_figure",
    "check_file_out",
    "check_folder_writable",
    "RunFolder",
    "FolderLock",
]


def _why(e: OSError) -> str:
    return e.strerror or type(e).__name__


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (POSIX: the folder's entry is data of the folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _new_temp(folder: Path, name: str, suffix: str = "") -> Path:
    """A fresh file next to the target, created exclusively with the usual mode (0666 less the
    umask, as `open` would give, unlike mkstemp's 0600). Hidden and ending in `.tmp`, so no
    glob of the real outputs (`runs.d/*.json`) ever matches one; writers are told the format
    explicitly instead of reading it from the name."""
    for _ in range(100):
        tmp = folder / f".{name}.{secrets.token_hex(4)}.tmp{suffix}"
        try:
            fd = os.open(
                tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666
            )
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(errno.EEXIST, "no free temp name", str(folder))


@contextlib.contextmanager
def replacing(
    path: str | os.PathLike, label: str | None = None, keep_suffix: bool = False
) -> Iterator[Path]:
    """Yield a temp path beside `path`; when the block ends without error, the temp file is
    fsync'ed and renamed over `path`. On error it is removed and `path` is left as it was.
    OSErrors become one-line `OutputError`s naming `label` (default: the path).
    `keep_suffix`: the temp name ends in the target's suffix too (for tools that pick the
    format from it, like ffmpeg)."""
    target = Path(path)
    folder = target.parent
    name = label or str(path)
    try:
        tmp = _new_temp(folder, target.name, target.suffix if keep_suffix else "")
    except OSError as e:
        raise OutputError(f"{name}: cannot write ({_why(e)})") from None
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{name}: cannot write ({_why(e)})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(folder)


def write_bytes(path: str | os.PathLike, data: bytes, label: str | None = None) -> Path:
    with replacing(path, label) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, label: str | None = None) -> Path:
    return write_bytes(path, text.encode("utf-8"), label)


def write_json(
    path: str | os.PathLike, obj: Any, indent: int | None = 2, label: str | None = None
) -> Path:
    text = json.dumps(obj, indent=indent)
    return write_text(path, text + "\n" if indent is not None else text, label)


def write_table(df, path: str | os.PathLike, label: str | None = None, **kw) -> Path:
    """A pandas table as .parquet or .csv (by the target's suffix)."""
    suffix = Path(path).suffix.lower()
    with replacing(path, label) as tmp:
        if suffix == ".parquet":
            df.to_parquet(tmp, index=False, **kw)
        elif suffix == ".csv":
            df.to_csv(tmp, index=False, **kw)
        else:
            raise ValueError(f"write_table: unknown table format {suffix!r}")
    return Path(path)


def save_figure(fig, path: str | os.PathLike, label: str | None = None, **kw) -> Path:
    """`fig.savefig` through a temp file, in the format of the target's suffix."""
    fmt = Path(path).suffix.lstrip(".").lower() or None
    with replacing(path, label) as tmp:
        fig.savefig(tmp, format=fmt, **kw)
    return Path(path)


def write_with(
    path: str | os.PathLike, write: Callable[[Path], None], label: str | None = None
) -> Path:
    """Any writer that takes a file name (video encoders, a tool's `-o FILE`): it is given a
    temp name ending in the target's suffix."""
    with replacing(path, label, keep_suffix=True) as tmp:
        write(tmp)
    return Path(path)


# ---------------------------------------------------------------- checks before work


def check_folder_writable(folder: str | os.PathLike, label: str) -> None:
    """The folder exists and a file can be created in it: tried for real (os.access says yes
    to root on a read-only folder and knows nothing of read-only mounts)."""
    f = Path(folder)
    if not f.exists():
        raise OutputError(f"{label}: folder {f} does not exist")
    if not f.is_dir():
        raise OutputError(f"{label}: {f} is not a folder")
    try:
        _new_temp(f, "gateplan-probe").unlink()
    except OSError as e:
        raise OutputError(f"{label}: folder {f} is not writable ({_why(e)})") from None


def check_file_out(path: str | os.PathLike, force: bool = False, flag: str = "--out") -> Path:
    """Before any work: `path` can be written as a file, and replaces nothing unless `force`."""
    p = Path(path)
    label = f"{flag} {path}"
    if p.is_dir():
        raise OutputError(f"{label}: is a folder, not a file")
    if p.exists() or p.is_symlink():
        if not force:
            raise OutputError(f"{label}: exists (use --force to replace it)")
        if not p.is_file():
            raise OutputError(f"{label}: exists and is not a regular file")
    check_folder_writable(p.parent if str(p.parent) else Path("."), label)
    return p


class RunFolder:
    """A run folder written as a whole: files go to a hidden staging folder beside the target,
    which replaces the target only when the run is over (`commit`). So an interrupted run
    leaves the previous run untouched, and a replaced run leaves no stale file of the old one.

    Checks happen in the constructor, before any work: the target must not exist (unless
    `force`, and then only if it holds nothing but files of a run, `known`), and its parent
    must be writable.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        force: bool = False,
        known: frozenset[str] | set[str] = frozenset(),
        flag: str = "--out",
        keep_on: tuple[type[BaseException], ...] = (PlanningError, FlightError),
    ) -> None:
        self.target = Path(path)
        self.keep_on = keep_on
        label = f"{flag} {path}"
        self.label = label
        t = self.target
        if t.exists() or t.is_symlink():
            if not t.is_dir() or t.is_symlink():
                raise OutputError(f"{label}: exists and is not a folder")
            if not force:
                raise OutputError(
                    f"{label}: exists (use --force to replace the previous run, "
                    "or choose another --out)"
                )
            others = sorted(n for n in os.listdir(t) if n not in known)
            if others:
                shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
                raise OutputError(
                    f"{label}: not replaced even with --force: it holds files "
                    f"that are not a run's ({shown})"
                )
        parent = t.parent if str(t.parent) else Path(".")
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"{label}: cannot create folder {parent} ({_why(e)})") from None
        check_folder_writable(parent, label)
        self.parent = parent
        self.staging: Path | None = None

    def __enter__(self) -> RunFolder:
        self.open()
        return self

    def __exit__(self, kind, exc, tb) -> None:
        # A finished run, or one whose result is a failure (`keep_on`: a plan that failed is
        # still worth keeping), is committed; bad input, a crash or Ctrl-C leave the old run.
        if kind is None or issubclass(kind, self.keep_on):
            self.commit()
        else:
            self.discard()

    def open(self) -> Path:
        import tempfile

        try:
            self.staging = Path(
                tempfile.mkdtemp(dir=self.parent, prefix=f".{self.target.name}.new-")
            )
            os.chmod(self.staging, 0o777 & ~_umask())
        except OSError as e:
            raise OutputError(f"{self.label}: cannot write ({_why(e)})") from None
        return self.staging

    def path(self, name: str) -> Path:
        """Where to write `name` now (inside the staging folder)."""
        assert self.staging is not None, "RunFolder not opened"
        return self.staging / name

    def commit(self) -> Path:
        if self.staging is None:
            return self.target
        old = None
        try:
            if self.target.exists():
                old = self.parent / f".{self.target.name}.old-{secrets.token_hex(4)}"
                os.replace(self.target, old)
            os.replace(self.staging, self.target)
        except OSError as e:
            raise OutputError(
                f"{self.label}: cannot write ({_why(e)}); the new run is in {self.staging}"
            ) from None
        self.staging = None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        _fsync_dir(self.parent)
        return self.target

    def discard(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None


def _umask() -> int:
    """The process umask, read without changing it where /proc says it (Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


# ---------------------------------------------------------------- locks


class FolderLock:
    """An exclusive, non-blocking `fcntl.flock` on `folder/name`, held until `release` (or the
    process ends: the kernel drops it with the file descriptor, so a killed sweep leaves no
    stale lock)."""

    def __init__(
        self,
        folder: str | os.PathLike,
        name: str = ".gateplan.lock",
        what: str = "another gateplan sweep",
    ) -> None:
        self.path = Path(folder) / name
        self.what = what
        self.fd: int | None = None

    def acquire(self) -> FolderLock:
        import fcntl

        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as e:
            raise OutputError(f"{self.path}: cannot create the lock file ({_why(e)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise OutputError(
                f"{self.path.parent}: {self.what} is using this folder (lock "
                f"{self.path.name} held); wait for it or choose another --out"
            ) from None
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
