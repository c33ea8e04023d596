"""MuJoCo's ``mj_geomDistance`` and ``mj_multiRay`` callable from compiled (numba) code.

The Python bindings cost ~0.5 us per call, more than a small query itself;
a compiled loop calls the C functions of the same ``libmujoco`` the
bindings use, through their addresses (passed in as integers, so the
compiled code stays cacheable), on the model and data the bindings wrap
(``MjModel._address``, ``MjData._address``). Same C calls, same results.

``available()`` is False (and callers use the bindings) unless the library
is found, its version is one whose signatures are written here, and a
probe call agrees with the bindings.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["available", "addresses", "geom_distance", "multi_ray"]

# the signatures below are MuJoCo 3.x / 4.0's (include/mujoco/mujoco.h):
#   mjtNum mj_geomDistance(const mjModel*, mjData*, int geom1, int geom2, mjtNum distmax, mjtNum fromto[6]);
#   void mj_multiRay(const mjModel*, mjData*, const mjtNum pnt[3], const mjtNum* vec, const mjtByte* geomgroup,
#                    mjtBool flg_static, int bodyexclude, int* geomid, mjtNum* dist, mjtNum* normal, int nray,
#                    mjtNum cutoff);
_VERSIONS = ("4.0.",)
_I8P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)
_F64 = ir.DoubleType()


def _ptr(builder, v):
    return builder.inttoptr(v, _I8P)


def _i32(builder, v, ty):
    return builder.trunc(v, _I32) if ty.bitwidth > 32 else builder.sext(v, _I32) if ty.bitwidth < 32 else v


@intrinsic
def geom_distance(typingctx, fn, m, d, g1, g2, distmax, fromto):
    """mj_geomDistance(m, d, g1, g2, distmax, fromto) at address fn; pointers as integers."""
    sig = types.float64(fn, m, d, g1, g2, types.float64, fromto)

    def codegen(context, builder, signature, args):
        f, mp, dp, a, b, dm, ft = args
        fnty = ir.FunctionType(_F64, [_I8P, _I8P, _I32, _I32, _F64, _I8P])
        call = builder.inttoptr(f, fnty.as_pointer())
        dm = context.cast(builder, dm, signature.args[5], types.float64)
        return builder.call(call, [_ptr(builder, mp), _ptr(builder, dp), _i32(builder, a, signature.args[3]),
                                   _i32(builder, b, signature.args[4]), dm, _ptr(builder, ft)])

    return sig, codegen


@intrinsic
def multi_ray(typingctx, fn, m, d, pnt, vec, geomgroup, bodyexclude, geomid, dist, nray, cutoff):
    """mj_multiRay(m, d, pnt, vec, geomgroup, 1, bodyexclude, geomid, dist, NULL, nray, cutoff) at address
    fn (flg_static 1, no normals); pointers as integers."""
    sig = types.void(fn, m, d, pnt, vec, geomgroup, bodyexclude, geomid, dist, nray, types.float64)

    def codegen(context, builder, signature, args):
        f, mp, dp, p, v, gg, bx, gid, dst, n, cut = args
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P, _I8P, _I8P, _I8P, ir.IntType(8), _I32, _I8P, _I8P, _I8P,
                                                _I32, _F64])
        call = builder.inttoptr(f, fnty.as_pointer())
        builder.call(call, [_ptr(builder, mp), _ptr(builder, dp), _ptr(builder, p), _ptr(builder, v),
                            _ptr(builder, gg), ir.Constant(ir.IntType(8), 1), _i32(builder, bx, signature.args[6]),
                            _ptr(builder, gid), _ptr(builder, dst), ir.Constant(_I8P, None),
                            _i32(builder, n, signature.args[9]), cut])
        return context.get_dummy_value()

    return sig, codegen


_ADDR: tuple[int, int] | None = None
_CHECKED: bool | None = None


def addresses() -> tuple[int, int]:
    """(address of mj_geomDistance, address of mj_multiRay) in the bindings' libmujoco."""
    global _ADDR
    if _ADDR is None:
        libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
        lib = ctypes.CDLL(libs[0])
        _ADDR = (ctypes.cast(lib.mj_geomDistance, ctypes.c_void_p).value,
                 ctypes.cast(lib.mj_multiRay, ctypes.c_void_p).value)
    return _ADDR


def available() -> bool:
    """Whether the compiled calls may be used (checked once per process against the bindings)."""
    global _CHECKED
    if _CHECKED is None:
        _CHECKED = False
        if os.environ.get("UAVSIM_NO_MJC") or not mujoco.__version__.startswith(_VERSIONS):
            return False
        try:
            addresses()
            _CHECKED = _self_check()
        except (OSError, IndexError, AttributeError):
            _CHECKED = False
    return _CHECKED


def _self_check() -> bool:
    """The C functions at ``addresses()``, called through ctypes with the signatures the
    intrinsics use, give what the bindings give (a box: distance, and two rays)."""
    xml = ("<mujoco><worldbody><geom type='box' size='1 2 3' pos='6 1 0.5' euler='10 20 30'/>"
           "<geom type='sphere' size='1e-9' contype='0' conaffinity='0' group='3'/></worldbody></mujoco>")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    vp, i32, f64 = ctypes.c_void_p, ctypes.c_int32, ctypes.c_double
    gd_addr, mr_addr = addresses()
    gd = ctypes.CFUNCTYPE(f64, vp, vp, i32, i32, f64, vp)(gd_addr)
    mr = ctypes.CFUNCTYPE(None, vp, vp, vp, vp, vp, ctypes.c_uint8, i32, vp, vp, vp, i32, f64)(mr_addr)
    vec = np.array([1.0, 0.0, 0.0, 0.96, 0.28, 0.0])
    gg = np.array([1, 1, 1, 0, 0, 0], np.uint8)
    pnt, ft, gid, dist = np.zeros(3), np.zeros(6), np.zeros(2, np.int32), np.zeros(2)
    r = gd(m._address, d._address, 1, 0, 50.0, ft.ctypes.data)
    mr(m._address, d._address, pnt.ctypes.data, vec.ctypes.data, gg.ctypes.data, 1, -1, gid.ctypes.data,
       dist.ctypes.data, None, 2, mujoco.mjMAXVAL)
    ft_b, gid_b, dist_b = np.zeros(6), np.zeros(2, np.int32), np.zeros(2)
    r_b = mujoco.mj_geomDistance(m, d, 1, 0, 50.0, ft_b)
    mujoco.mj_multiRay(m, d, pnt, vec, gg, 1, -1, gid_b, dist_b, None, 2, mujoco.mjMAXVAL)
    return bool(r == r_b and np.array_equal(ft, ft_b) and np.array_equal(gid, gid_b) and np.array_equal(dist, dist_b)
                and gid_b[0] == 0 and np.isfinite(r_b))
