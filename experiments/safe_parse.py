"""Reading untrusted TOML and YAML: bounded in size, nesting and value range, never a hang.

Track files and configs come from anywhere (downloads, other programs, fuzzers). Python's
parsers will happily read a FIFO forever, expand YAML aliases into gigabytes, recurse until
`RecursionError` on deep nesting, and build 5 MB strings or 2**70 integers that later code
trips over. Everything a reader gets from here is plain data (dict, list, str, int, float,
bool, None, and YAML's dates) that is small, shallow and finite, or one `InputError` (or the
caller's subclass) whose lines read ``file: key: message``.
"""

from __future__ import annotations

import math
import os
import reprlib
import stat
import tomllib
from typing import Any

import yaml

from planners.errors import InputError

__all__ = [
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_STRING",
    "MAX_NODES",
    "read_bounded",
    "cut",
    "load_toml",
    "loads_toml",
    "load_yaml",
    "loads_yaml",
    "shown",
    "check_tree",
]

MAX_BYTES = 10 * 1024 * 1024  # a file larger than this is refused unread
MAX_DEPTH = 64  # tables / lists inside each other; real tracks and configs use < 6
MAX_STRING = 64 * 1024  # characters in one string (key or value)
MAX_NODES = 200_000  # values in one document; the largest shipped track has < 500
MAX_LINES = 5  # problems reported from one document before "... and N more"
INT_LOW, INT_HIGH = -(2**63), 2**63  # integers must fit a signed 64-bit integer
SHOWN = 80  # characters of a value echoed in an error message

ErrorType = type[InputError]

_repr = reprlib.Repr()
_repr.maxstring = _repr.maxother = SHOWN
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6
_repr.maxlevel = 3


def cut(text: str, limit: int = SHOWN) -> str:
    """`text` cut to `limit` characters (an ellipsis marks the cut)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def shown(value: Any, limit: int = SHOWN) -> str:
    """`repr(value)` cut to about `limit` characters, safe on huge or deep values."""
    return cut(_repr.repr(value), limit)


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _size(n: int) -> str:
    return f"{n / 1024 / 1024:.1f} MB" if n >= 1024 * 1024 else f"{n} bytes"


def read_bounded(
    path: str | os.PathLike,
    what: str = "file",
    limit: int = MAX_BYTES,
    error: ErrorType = InputError,
) -> bytes:
    """The bytes of the regular file `path`, refused at once if it is anything else.

    A FIFO, device, socket or directory is refused from `stat` without opening it; the file is
    opened non-blocking (a FIFO swapped in after the `stat` cannot block) and checked again,
    and at most `limit` + 1 bytes are read, so neither /dev/zero nor a growing file can hang.
    """
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except FileNotFoundError:
        raise error(f"{name}: no such file") from None
    except OSError as e:
        raise error(f"{name}: cannot read {what}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{name}: is {_kind(st.st_mode)}, not a {what}")
    if st.st_size > limit:
        raise error(f"{name}: {what} is {_size(st.st_size)}, over the limit of {_size(limit)}")
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise error(f"{name}: cannot read {what}: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{name}: is {_kind(st.st_mode)}, not a {what}")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1024 * 1024, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as e:
        raise error(f"{name}: cannot read {what}: {e.strerror}") from None
    finally:
        os.close(fd)
    if total > limit:
        raise error(f"{name}: {what} is over the limit of {_size(limit)}")
    return b"".join(chunks)


def _decode(data: bytes, where: str, error: ErrorType) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{where}: not a text file (cannot decode as UTF-8)") from None


def _key(path: str, key: Any) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    k = shown(key) if not isinstance(key, str) or len(key) > SHOWN else key
    return f"{path}.{k}" if path else k


def check_tree(data: Any, where: str, error: ErrorType = InputError) -> Any:
    """Refuse deep nesting, long strings, too many values, integers beyond 64 bits and
    non-finite numbers, naming the key of each (at most `MAX_LINES` of them). Iterative:
    a pathological document cannot exhaust the stack here."""
    problems: list[str] = []
    extra = 0

    def add(key: str, message: str) -> None:
        nonlocal extra
        if len(key) > SHOWN:
            key = "..." + key[3 - SHOWN :]
        if len(problems) < MAX_LINES:
            problems.append(f"{where}: {key}: {message}" if key else f"{where}: {message}")
        else:
            extra += 1

    stack: list[tuple[str, Any, int]] = [("", data, 0)]
    nodes = 0
    while stack:
        path, value, depth = stack.pop()
        nodes += 1
        if nodes > MAX_NODES:
            add("", f"more than {MAX_NODES} values (a track or config has a few hundred)")
            break
        if isinstance(value, dict):
            if depth >= MAX_DEPTH:
                add(path, f"nested more than {MAX_DEPTH} levels deep")
                continue
            for k, v in reversed(value.items()):  # reversed: problems come in file order
                if isinstance(k, str) and len(k) > MAX_STRING:
                    add(path, f"a key of {len(k)} characters (at most {MAX_STRING})")
                    continue
                stack.append((_key(path, k), v, depth + 1))
        elif isinstance(value, list):
            if depth >= MAX_DEPTH:
                add(path, f"nested more than {MAX_DEPTH} levels deep")
                continue
            stack.extend((_key(path, i), value[i], depth + 1) for i in reversed(range(len(value))))
        elif isinstance(value, bool) or value is None:
            pass
        elif isinstance(value, int):
            if not INT_LOW <= value < INT_HIGH:
                add(path, f"integer {shown(value)} does not fit in 64 bits")
        elif isinstance(value, float):
            if not math.isfinite(value):
                add(path, f"expected a finite number, got {value}")
        elif isinstance(value, str) and len(value) > MAX_STRING:
            add(path, f"a string of {len(value)} characters (at most {MAX_STRING})")
    if extra:
        problems.append(f"{where}: ... and {extra} more problem(s) of this kind")
    if problems:
        raise error(problems)
    return data


def loads_toml(text: str, where: str, error: ErrorType = InputError) -> dict:
    """Parse TOML text; syntax errors, deep nesting and out-of-range values are one line each."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{where}: TOML syntax error: {cut(str(e), 200)}") from None
    except RecursionError:
        raise error(f"{where}: nested more than {MAX_DEPTH} levels deep") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise error(f"{where}: cannot read a value: {cut(str(e), 120)}") from None
    return check_tree(data, where, error)


def load_toml(path: str | os.PathLike, what: str = "file", error: ErrorType = InputError) -> dict:
    """`loads_toml` of a file read through `read_bounded`."""
    where = os.fspath(path)
    return loads_toml(_decode(read_bounded(where, what, error=error), where, error), where, error)


_Base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when installed: 10-50x faster


class _Loader(_Base):  # type: ignore[misc, valid-type]
    """The safe loader (C when present); `loads_yaml` scans its events before building."""


def _scan_events(text: str, where: str, error: ErrorType) -> None:
    """Refuse aliases, deep nesting, long scalars and huge documents from the event stream,
    before anything is built (libyaml's parser is not recursive, so this cannot overflow)."""
    loader = _Loader(text)
    try:
        depth = events = 0
        while loader.check_event():
            ev = loader.get_event()
            events += 1
            if events > 2 * MAX_NODES:
                raise error(
                    f"{where}: more than {MAX_NODES} values (a track or config has a few hundred)"
                )
            line = f"line {ev.start_mark.line + 1}" if ev.start_mark else "a value"
            if isinstance(ev, yaml.AliasEvent):
                raise error(
                    f"{where}: {line}: YAML aliases (*{shown(ev.anchor, 40)}) are not "
                    "accepted; write the value out"
                )
            if getattr(ev, "anchor", None) is not None:
                raise error(
                    f"{where}: {line}: YAML anchors (&{shown(ev.anchor, 40)}) are not "
                    "accepted; write the value out"
                )
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise error(f"{where}: {line}: nested more than {MAX_DEPTH} levels deep")
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(ev, yaml.ScalarEvent) and len(ev.value) > MAX_STRING:
                raise error(
                    f"{where}: {line}: a value of {len(ev.value)} characters (at most {MAX_STRING})"
                )
    finally:
        loader.dispose()


def _yaml_message(e: yaml.YAMLError) -> str:
    return cut(" ".join(str(e).split()), 200)


def loads_yaml(text: str, where: str, error: ErrorType = InputError) -> Any:
    """Parse YAML text with the safe loader; aliases, anchors, deep nesting and out-of-range
    values are refused with one line."""
    try:
        _scan_events(text, where, error)
        loader = _Loader(text)
        try:
            data = loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        raise error(f"{where}: YAML syntax error: {_yaml_message(e)}") from None
    except RecursionError:
        raise error(f"{where}: nested more than {MAX_DEPTH} levels deep") from None
    except (ValueError, TypeError, OverflowError) as e:  # e.g. 5000-digit ints, bad dates
        raise error(f"{where}: cannot read a value: {cut(str(e), 120)}") from None
    return check_tree(data, where, error)


def load_yaml(path: str | os.PathLike, what: str = "file", error: ErrorType = InputError) -> Any:
    """`loads_yaml` of a file read through `read_bounded`."""
    where = os.fspath(path)
    return loads_yaml(_decode(read_bounded(where, what, error=error), where, error), where, error)
