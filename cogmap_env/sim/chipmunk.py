"""Chipmunk calls from compiled kernels: the vector env's physics loop without Python.

`CogMapVectorEnv` drives M Pymunk spaces every step: per robot, read its heading, set its
control body's velocity and turn rate; per world, `substeps` calls of ``cpSpaceStep``; per
robot, read its pose. Through Pymunk's cffi `lib` that is about a dozen Python-level calls
per robot and step, about as long as Chipmunk's own work. Here a kernel makes the same C
calls in the same order: the functions' addresses (from cffi) and the bodies' and spaces'
pointers travel as int64, and small intrinsics call through them. Collision callbacks (the
begin handlers of `cogmap_env.sim.physics.Physics`) still run: cffi takes the GIL, which the
kernel holds.

`cpVect` arguments and results (two doubles) are passed as two double arguments and a
two-double struct: the C ABI of x86-64 System V and of AArch64 (`SUPPORTED`; elsewhere the
vector env keeps its Python loop). `wrap_angle` is Python's ``math.remainder(a, tau)``, which
numba lacks, bit for bit (the IEEE remainder is exact, so any exact method gives it).
"""

from __future__ import annotations

import math
import platform
import sys

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from pymunk._chipmunk_cffi import ffi, lib

#: Whether this platform's C ABI passes `cpVect` as the intrinsics below assume.
SUPPORTED = sys.platform != "win32" and platform.machine().lower() in (
    "x86_64",
    "amd64",
    "aarch64",
    "arm64",
)

_VOID_P = ir.IntType(8).as_pointer()
_DOUBLE = ir.DoubleType()


def address(pointer: object) -> int:
    """A cffi pointer (a Pymunk ``_body`` or ``_space``) as an int."""
    return int(ffi.cast("uintptr_t", pointer))


def function_address(name: str) -> int:
    """The address of Chipmunk function `name` (Pymunk's compiled `lib`)."""
    return address(ffi.addressof(lib, name))


@intrinsic
def call_p_d(typingctx, fn, ptr, x):
    """Call ``void fn(void *ptr, double x)`` (fn, ptr: int64 addresses)."""
    sig = types.void(types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _DOUBLE])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _VOID_P), args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_p_dd(typingctx, fn, ptr, x, y):
    """Call ``void fn(void *ptr, cpVect (x, y))`` (fn, ptr: int64 addresses)."""
    sig = types.void(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _DOUBLE, _DOUBLE])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _VOID_P), args[2], args[3]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_d_p(typingctx, fn, ptr):
    """``double fn(void *ptr)`` (fn, ptr: int64 addresses)."""
    sig = types.float64(types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(_DOUBLE, [_VOID_P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], _VOID_P)])

    return sig, codegen


@intrinsic
def call_v_p(typingctx, fn, ptr):
    """``cpVect fn(void *ptr)`` as a tuple (x, y) (fn, ptr: int64 addresses)."""
    sig = types.UniTuple(types.float64, 2)(types.int64, types.int64)

    def codegen(context, builder, signature, args):
        vect = ir.LiteralStructType([_DOUBLE, _DOUBLE])
        fnty = ir.FunctionType(vect, [_VOID_P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        v = builder.call(f, [builder.inttoptr(args[1], _VOID_P)])
        x = builder.extract_value(v, 0)
        y = builder.extract_value(v, 1)
        return context.make_tuple(builder, signature.return_type, [x, y])

    return sig, codegen


@numba.njit(cache=True)
def wrap_angle(a):
    """``math.remainder(a, math.tau)`` (rad) for a finite `a`, bit for bit: the IEEE
    remainder, from the exact `np.fmod` and two exact subtractions (Sterbenz)."""
    tau = math.tau
    half = 0.5 * tau
    r = np.fmod(abs(a), 2.0 * tau)
    if r > half:
        r -= tau
        if r >= half:
            r -= tau
    return -r if math.copysign(1.0, a) < 0.0 else r


#: The Chipmunk functions a physics step calls, in the order of `functions()`.
FUNCTION_NAMES = (
    "cpBodyGetAngle",
    "cpBodySetVelocity",
    "cpBodySetAngularVelocity",
    "cpSpaceStep",
    "cpBodyGetPosition",
)


def functions() -> np.ndarray:
    """(5,) int64 addresses of `FUNCTION_NAMES`."""
    return np.array([function_address(name) for name in FUNCTION_NAMES], dtype=np.int64)
