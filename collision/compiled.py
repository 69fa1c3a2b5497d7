"""`compiled`: numba's `njit` as the project uses it, cached and specialised once per function.

numba compiles a function called from compiled code once per distinct argument types, and a
constant argument (`f(x, 1)`), or a variable still holding its first constant while numba's
type inference iterates, has its own type (`Literal[int](1)`): every such call site compiled
another copy of the callee and of everything it calls (on an empty cache, 4 copies of the
k-nearest search, 6 of a row copy: ~4 s of the first race's ~15 s of CPU). Calls between
`compiled` functions drop the literal types (int, bool, ...), so each function compiles once
for the types its callers actually pass. A call from Python is unaffected (numba already
compiles those for non-literal types).

Also: no C callback wrappers (nothing takes a compiled function as a C pointer), and NumPy's
error model (a float division by zero gives inf or nan instead of raising; every division in
the compiled code is guarded, so no answer changes, and numba emits no exception path for each
division).

Under `NUMBA_DISABLE_JIT=1` `njit` returns the plain function and so does this.

Importing this module puts the project's cache locator first (`collision.numba_cache`: one
source stamp over every compiled module, so an edited callee in another file recompiles its
callers, and a cache shipped in the wheel loads).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

# Before numba loads: numba builds a coloured message for every overload it tries and rejects
# while typing (~12,000 on a cold first race), and initialising colour output for each cost
# ~0.4 s of the compile; messages stay the same, uncoloured.
os.environ.setdefault("NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING", "1")

from numba import njit  # noqa: E402
from numba.core import types  # noqa: E402
from numba.core.dispatcher import Dispatcher  # noqa: E402

from collision import numba_cache

numba_cache.install()  # before any cached function is decorated: numba picks its folder then


def _unliteral_calls(dispatcher: Dispatcher) -> None:
    call_template = getattr(dispatcher, "get_call_template", None)
    if call_template is None:  # a numba without this hook: correct, only slower to compile
        return

    def get_call_template(args: tuple, kws: dict) -> Any:
        return call_template(
            tuple(types.unliteral(a) for a in args), {k: types.unliteral(v) for k, v in kws.items()}
        )

    dispatcher.get_call_template = get_call_template


def compiled(fn: Callable | None = None, *, python: bool = True, **options: Any) -> Any:
    """`njit(cache=True, **options)`, with literal argument types dropped on compiled calls;
    as `@compiled` or `@compiled(option=...)`. `python=False`: callable from compiled code
    only (no wrappers for Python callers)."""
    options = {"no_cfunc_wrapper": True, "error_model": "numpy", **options}  # see above
    if not python:
        options["no_cpython_wrapper"] = True

    def wrap(f: Callable) -> Any:
        out = njit(cache=True, **options)(f)
        if isinstance(out, Dispatcher):
            _unliteral_calls(out)
        return out

    return wrap if fn is None else wrap(fn)
