"""MuJoCo's ``mj_geomDistance`` and ``mj_multiRay`` callable from compiled (numba) code.

The Python bindings cost ~0.5 us per call, more than a small query itself;
a compiled loop calls the C functions of the same ``libmujoco`` the
bindings use, through their addresses (passed in as integers, so the
compiled code stays cacheable), on the model and data the bindings wrap
(``MjModel._address``, ``MjData._address``). Same C calls, same results.

``available()`` is False (and callers use the bindings, with one
``FastPathWarning`` saying why) unless the self-check of the fast path
``mujoco_c_calls`` (``uavsim.fastpath``) passes on the installed MuJoCo: the
library is found, the installed header ``include/mujoco/mujoco.h`` declares
both functions with exactly the signatures the intrinsics below are written
for (whatever the version number), ``mjtNum`` is double, and a probe call
through those signatures agrees with the bindings.
"""

from __future__ import annotations

import ctypes
import glob
import os
import re

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from uavsim import fastpath

__all__ = ["available", "addresses", "geom_distance", "multi_ray"]

# the declarations the intrinsics are written for (MuJoCo 3.x-4.x, include/mujoco/mujoco.h), as
# parameter types; the self-check reads them from the installed header.
SIGNATURES = {
    "mj_geomDistance": ("mjtNum", ("const mjModel*", "mjData*", "int", "int", "mjtNum", "mjtNum[6]")),
    "mj_multiRay": ("void", ("const mjModel*", "mjData*", "const mjtNum[3]", "const mjtNum*", "const mjtByte*",
                             "mjtBool", "int", "int*", "mjtNum*", "mjtNum*", "int", "mjtNum")),
}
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
    """Whether the compiled calls may be used (the self-check, once per process)."""
    return FAST.is_on()


def header_path() -> str:
    return os.path.join(os.path.dirname(mujoco.__file__), "include", "mujoco", "mujoco.h")


def declared_signature(header_text: str, name: str) -> tuple[str, tuple[str, ...]] | None:
    """(return type, parameter types) of ``MJAPI ret name(...)`` in a MuJoCo header, names dropped
    (``const mjtNum pnt[3]`` -> ``const mjtNum[3]``); None if not declared."""
    m = re.search(r"MJAPI\s+([^;(]*?)\b" + re.escape(name) + r"\s*\(([^)]*)\)\s*;", header_text)
    if m is None:
        return None
    ret = " ".join(m.group(1).split())
    params = []
    for raw in m.group(2).split(","):
        p = " ".join(raw.replace("*", " * ").split())
        dims = "".join(re.findall(r"\[\s*\w*\s*\]", p)).replace(" ", "")
        p = re.sub(r"\[[^]]*\]", "", p).strip()
        words = p.split(" ")
        if len(words) > 1 and re.fullmatch(r"[A-Za-z_]\w*", words[-1]) and words[-1] not in ("const",):
            words = words[:-1]   # the parameter's name
        params.append(" ".join(words).replace(" *", "*") + dims)
    return ret, tuple(params)


def _check() -> str | None:
    """None if the compiled C calls are safe and agree with the bindings here, else why not."""
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not libs:
        return f"no libmujoco.so* beside the bindings in {os.path.dirname(mujoco.__file__)}"
    try:
        text = open(header_path(), encoding="utf-8", errors="replace").read()
    except OSError:
        return f"MuJoCo {mujoco.__version__}'s header {header_path()} is not installed: the C signatures cannot be confirmed"
    for name, want in SIGNATURES.items():
        got = declared_signature(text, name)
        if got != want:
            return (f"MuJoCo {mujoco.__version__} declares {name} as {got!r}, not the {want!r} the compiled "
                    f"calls are written for")
    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    if mujoco.MjData(m).qpos.dtype != np.float64:
        return "this MuJoCo's mjtNum is not double"
    addresses()
    if not _self_check():
        return f"a probe call through the C functions of MuJoCo {mujoco.__version__} disagrees with the bindings"
    return None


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


FAST = fastpath.register(
    "mujoco_c_calls", "MuJoCo's mj_geomDistance and mj_multiRay called from the radar's compiled update",
    "the same functions through the Python bindings", _check, lazy=True)
