"""MuJoCo's C API from compiled code: the library's own ``mj_step1``, ``mj_step2``,
``mj_setConst`` and ``mj_forward``, called by the kernels on the ``mjModel`` / ``mjData`` of
the Python bindings, with no Python between the calls.

Why not ``mjcb_control`` (a numba ``@cfunc`` MuJoCo calls inside each step): a control
callback is one process-wide function pointer (a Python MuJoCo run or a render in the same
process would run it too); it sees only ``mjModel*`` and ``mjData*``, so it would read the
sensors, ``ctrl``, ``xfrc_applied`` and its own state in ``userdata`` through the struct
offsets of ``mjdata.h``, which the bindings do not publish and a MuJoCo release may move; and
it runs every physics substep, where the controller, the recorder and the metrics run every
control step. Calling the step functions from the compiled loop instead touches only arrays
the bindings hand out, keeps the single plant's order of operations (``mj_step2``, then
``mj_step1``; the disturbance written between substeps), so a compiled run is the Python
loop's run bit for bit, and needs nothing but the library's exported symbols.

The addresses are runtime arguments, never constants in the machine code (numba caches the
code, and the library loads at another address in every process): :func:`call` casts an
``int64`` to the function pointer, :func:`doubles` an address to a ``float64`` array.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from functools import cache

import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.extending import intrinsic

from wmr.kernel.jit import njit

#: The C functions the kernels call, in the order of :func:`entry_points`' array.
FUNCTIONS = ("mj_step1", "mj_step2", "mj_setConst", "mj_forward")
F_STEP1, F_STEP2, F_SETCONST, F_FORWARD = range(len(FUNCTIONS))

_PATTERNS = {"linux": "libmujoco.so*", "darwin": "libmujoco*.dylib", "win32": "mujoco*.dll"}


@cache
def entry_points() -> np.ndarray | None:
    """The addresses of :data:`FUNCTIONS` in the MuJoCo library the bindings loaded (an
    ``int64`` array), or None where the library file is not found beside the bindings (then
    the Python loop runs; nothing else changes)."""
    import mujoco

    here = os.path.dirname(mujoco.__file__)
    pattern = _PATTERNS.get(sys.platform, "libmujoco.so*")
    paths = sorted(glob.glob(os.path.join(here, pattern)))
    if not paths:
        return None
    try:
        # the file the bindings link: the loader returns the library already mapped
        lib = ctypes.CDLL(paths[0])
        return np.array(
            [ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in FUNCTIONS],
            dtype=np.int64,
        )
    except (OSError, AttributeError):
        return None


@intrinsic
def call(typingctx, fn, m, d):
    """``fn(m, d)``: the C function at address ``fn`` on the ``mjModel*`` and ``mjData*`` at
    addresses ``m`` and ``d`` (all ``int64``)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _f64(typingctx, addr):
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return sig, codegen


@njit(inline="always")
def doubles(addr, n):
    """The ``n`` doubles at address ``addr`` as an array (no copy; the memory is MjData's or
    MjModel's, alive while the Python objects are)."""
    return carray(_f64(addr), (n,))
