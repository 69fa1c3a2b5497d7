"""`monotonic()`: time.perf_counter's clock, readable from compiled code at the cost of a call.

On Linux `time.perf_counter` is clock_gettime(CLOCK_MONOTONIC); compiled code calls the same C
function by name (an LLVM declaration, so the function stays cacheable, unlike a ctypes pointer
or an objmode block, which cost ~0.4 us a call and a slower first load). Elsewhere, and under
NUMBA_DISABLE_JIT=1, it falls back to an objmode call of time.perf_counter itself.
"""

from __future__ import annotations

import sys
import time

from collision.compiled import compiled  # first: it sets numba's options before numba loads

# isort: split
import numba

_CLOCK_MONOTONIC = 1  # <time.h> on Linux

if sys.platform.startswith("linux") and not numba.config.DISABLE_JIT:
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def _monotonic_ns(typingctx):
        def codegen(context, builder, signature, args):
            i64 = ir.IntType(64)
            timespec = ir.LiteralStructType([i64, i64])  # tv_sec, tv_nsec (64-bit Linux)
            fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32), timespec.as_pointer()])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
            ts = cgutils.alloca_once(builder, timespec)
            builder.call(fn, [ir.Constant(ir.IntType(32), _CLOCK_MONOTONIC), ts])
            sec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 0))
            nsec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 1))
            return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

        return types.int64(), codegen

    @compiled
    def monotonic() -> float:
        """Seconds on time.perf_counter's clock."""
        return _monotonic_ns() * 1e-9

else:

    @compiled
    def monotonic() -> float:
        """Seconds on time.perf_counter's clock."""
        t = 0.0
        with numba.objmode(t="float64"):
            t = time.perf_counter()
        return t
