"""The bounded readers refuse hostile input at once, with one short line naming file and key."""

from __future__ import annotations

import os
import time

import pytest

from experiments import safe_parse as sp
from planners.errors import ConfigError, InputError

LAUGHS = (  # "billion laughs": 9**5 strings from a few hundred bytes
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
)


def refused(fn, *args, **kw) -> str:
    t0 = time.monotonic()
    with pytest.raises(kw.get("error", InputError)) as e:
        fn(*args, **kw)
    assert time.monotonic() - t0 < 5
    assert len(e.value.lines) == 1 and len(e.value.lines[0]) < 300, e.value.lines
    return e.value.lines[0]


@pytest.mark.parametrize(
    "text, words",
    [
        (LAUGHS, "anchors"),
        ("a: *x\n", "YAML aliases (*'x') are not accepted"),
        ("a: " + "[" * 500 + "]" * 500, "nested more than 64"),
        ("a: " + "{b: " * 500 + "1" + "}" * 500, "nested more than 64"),
        ("a: " + "x" * 5_000_000, "5000000 characters"),
        (
            "a: 1180591620717411303424\n",
            "a: integer 1180591620717411303424 does not fit in 64 bits",
        ),
        ("a: {b: [1, .nan]}\n", "a.b[1]: expected a finite number, got nan"),
        ("a: -.inf\n", "a: expected a finite number, got -inf"),
        ("a: " + "1" * 5000, "cannot read a value"),
        ("a: !!python/object:os.system 1", "YAML syntax error"),
    ],
    ids=lambda v: v[:20] if isinstance(v, str) else None,
)
def test_hostile_yaml_is_one_line(text, words):
    line = refused(sp.loads_yaml, text, "t.yaml")
    assert line.startswith("t.yaml: ") and words in line


@pytest.mark.parametrize(
    "text, words",
    [
        ("a = " + "[" * 500 + "]" * 500, "nested more than 64"),
        ("a = " + "[" * 100 + "]" * 100, "nested more than 64"),
        ("a = " + "{b = " * 500 + "1" + "}" * 500, "nested more than 64"),
        ("[" + ".".join(["k"] * 500) + "]\n", "nested more than 64"),
        ('a = "' + "x" * 5_000_000 + '"', "a: a string of 5000000 characters"),
        (f"[t]\nn = {2**70}\n", "t.n: integer 1180591620717411303424 does not fit in 64 bits"),
        ("v = [1.0, nan]\n", "v[1]: expected a finite number, got nan"),
        ("v = -inf\n", "v: expected a finite number, got -inf"),
        ("a = " + "1" * 5000, "cannot read a value"),
        ("a = = 1", "TOML syntax error"),
    ],
    ids=lambda v: v[:20] if isinstance(v, str) else None,
)
def test_hostile_toml_is_one_line(text, words):
    line = refused(sp.loads_toml, text, "t.toml", error=ConfigError)
    assert line.startswith("t.toml: ") and words in line


def test_limits_are_inclusive_and_types_are_kept():
    ok = sp.loads_toml(f"a = {2**63 - 1}\nb = {-(2**63)}\nc = [[1]]\n", "t.toml")
    assert ok == {"a": 2**63 - 1, "b": -(2**63), "c": [[1]]}
    refused(sp.loads_toml, f"a = {2**63}", "t.toml")
    n = sp.MAX_DEPTH - 1  # the document's mapping is the first level
    inner = sp.loads_yaml("a: " + "[" * n + "]" * n, "t.yaml")["a"]
    for _ in range(n - 1):
        (inner,) = inner
    assert inner == []
    refused(sp.loads_yaml, "a: " + "[" * (sp.MAX_DEPTH + 1) + "]" * (sp.MAX_DEPTH + 1), "t.yaml")


def test_many_problems_are_capped():
    text = "\n".join(f"k{i} = nan" for i in range(100))
    with pytest.raises(InputError) as e:
        sp.loads_toml(text, "t.toml")
    assert len(e.value.lines) == sp.MAX_LINES + 1
    assert e.value.lines[0] == "t.toml: k0: expected a finite number, got nan"
    assert "95 more" in e.value.lines[-1]


def test_non_regular_files_are_refused_unread(tmp_path):
    fifo = tmp_path / "track.toml"
    os.mkfifo(fifo)  # opening it for reading would block forever without a writer
    assert "is a FIFO" in refused(sp.load_toml, fifo, "track file")
    assert refused(sp.load_yaml, "/dev/zero", "track file") == (
        "/dev/zero: is a character device, not a track file"
    )
    assert "is a directory" in refused(sp.read_bounded, tmp_path, "config file")
    assert refused(sp.read_bounded, tmp_path / "none.toml") == f"{tmp_path}/none.toml: no such file"


def test_size_limit(tmp_path):
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 2000)
    assert sp.read_bounded(big, limit=2000) == b"#" * 2000
    assert "over the limit of 1999 bytes" in refused(sp.read_bounded, big, limit=1999)
    big.write_bytes(b"\xff\xfe")
    assert "not a text file" in refused(sp.load_toml, big)


def test_shown_is_short_and_safe():
    assert sp.shown("abc") == "'abc'"
    assert len(sp.shown("x" * 10**6)) <= sp.SHOWN
    deep: list = []
    for _ in range(10_000):
        deep = [deep]
    assert len(sp.shown(deep)) <= sp.SHOWN
    assert len(sp.shown(list(range(10**5)))) <= sp.SHOWN


def test_pure_python_loader_is_refused_the_same(monkeypatch):
    """Without libyaml the pure-Python SafeLoader is used: the same event scan guards it."""
    import yaml

    monkeypatch.setattr(sp, "_Loader", type("PureLoader", (yaml.SafeLoader,), {}))
    assert "anchors" in refused(sp.loads_yaml, LAUGHS, "t.yaml")
    assert "nested more than 64" in refused(sp.loads_yaml, "a: " + "[" * 500 + "]" * 500, "t.yaml")
    assert sp.loads_yaml("a: [1, {b: 2.5}]\n", "t.yaml") == {"a": [1, {"b": 2.5}]}


def test_the_c_loader_is_used_when_installed():
    import yaml

    if getattr(yaml, "__with_libyaml__", False):
        assert issubclass(sp._Loader, yaml.CSafeLoader)
