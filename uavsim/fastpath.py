"""The fast paths and their self-checks: what is compiled, and whether it may be used here.

A *fast path* is compiled code that replaces a readable reference on a hot
path: a family of numba kernels, or MuJoCo's C functions called from
compiled code. Whether one is used is decided on the installed versions by
its self-check, never by a version string: the family's probe is run both
ways (compiled, and as the same source run by CPython, or the bindings for
the C calls) and the outputs compared. A family that fails to compile or
disagrees falls back to its reference, with one ``FastPathWarning`` that
says why; ``UAVSIM_NO_FASTPATH=name[,name...]`` (or ``all``) turns families
off by hand. ``uavsim info`` prints the state of every family.

Families register here at import of the module that owns them (this module
imports nothing of the project, so every layer may use it).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

__all__ = ["FastPath", "FastPathWarning", "register", "get", "families", "compare", "python_fallback",
           "run_both", "module_kernels", "kernel_family", "numba_cache_state"]


UNDECIDED = "undecided"   # returned by a check that had nothing to compare yet


class FastPathWarning(UserWarning):
    """A compiled fast path is off on this installation (the message says why and what runs instead)."""


@dataclass
class FastPath:
    """One family of compiled code: ``check()`` returns None when it agrees with its reference,
    else the reason; ``fallback()`` (optional) switches the callers to the reference."""

    name: str
    what: str
    reference: str
    check: Callable[[], str | None]
    fallback: Callable[[], None] | None = None
    lazy: bool = False          # checked at first use (``is_on``) rather than at registration
    kernels: tuple = ()         # the numba dispatchers of the family (for numba_cache_state)
    state: str | None = None    # None: not checked yet; "on"; or "off: reason"
    check_s: float = 0.0
    _warned: bool = field(default=False, repr=False)

    def is_on(self) -> bool:
        """Run the self-check once per process (if not yet run) and say whether the fast path is used."""
        if self.state is None:
            self.decide(self.check)
        return self.state == "on"

    def decide(self, check: Callable[[], str | None]) -> None:
        """Settle the state with ``check`` (the registered one, or one a lazy family runs on its first
        real input); a check that returns ``UNDECIDED`` leaves the state open."""
        off = {s.strip() for s in os.environ.get("UAVSIM_NO_FASTPATH", "").split(",") if s.strip()}
        if self.name == "mujoco_c_calls" and os.environ.get("UAVSIM_NO_MJC"):   # the older switch
            off.add(self.name)
        t0 = time.perf_counter()
        if self.name in off or "all" in off:
            reason = "turned off by UAVSIM_NO_FASTPATH"
        else:
            self.state = "checking"   # a check that re-enters sees the fast path as on
            try:
                reason = check()
            except Exception as exc:   # a kernel that no longer compiles, a library that moved
                reason = f"self-check raised {type(exc).__name__}: {_one_line(exc)}"
        self.check_s += time.perf_counter() - t0
        if reason is UNDECIDED:
            self.state = None
            return
        if reason is None:
            self.state = "on"
            return
        self.state = f"off: {reason}"
        if self.fallback is not None:
            self.fallback()
        if not self._warned and "UAVSIM_NO_FASTPATH" not in reason:
            self._warned = True
            warnings.warn(f"uavsim fast path {self.name!r} ({self.what}) is off: {reason}; using {self.reference} "
                          f"(same results, slower)", FastPathWarning, stacklevel=3)


_REGISTRY: dict[str, FastPath] = {}


def register(name: str, what: str, reference: str, check: Callable[[], str | None],
             fallback: Callable[[], None] | None = None, *, lazy: bool = False,
             kernels: Iterable[Any] = ()) -> FastPath:
    """Register (and, unless ``lazy``, check now) a fast path; returns it. Registering a name again
    (a module reloaded) replaces the entry."""
    fp = FastPath(name, what, reference, check, fallback, lazy, tuple(kernels))
    _REGISTRY[name] = fp
    if not lazy:
        fp.is_on()
    return fp


def get(name: str) -> FastPath:
    if name not in _REGISTRY:
        raise KeyError(f"fast path {name!r}: not registered (known: {', '.join(sorted(_REGISTRY)) or 'none'})")
    return _REGISTRY[name]


def families() -> list[FastPath]:
    """The registered fast paths, in registration order."""
    return list(_REGISTRY.values())


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300] + ("..." if len(text) > 300 else "")


def _flat(x: Any) -> list:
    if isinstance(x, np.ndarray):
        return [x]
    if isinstance(x, (tuple, list)):
        return [y for v in x for y in _flat(v)]
    return [np.asarray(x)]


def compare(label: str, got: Any, want: Any, rtol: float = 1e-12, atol: float = 1e-12) -> str | None:
    """None if ``got`` and ``want`` (arrays, numbers, nested tuples of them) agree to the tolerances,
    else what differs."""
    g, w = _flat(got), _flat(want)
    if len(g) != len(w):
        return f"{label}: {len(g)} outputs against {len(w)}"
    for i, (a, b) in enumerate(zip(g, w)):
        if a.shape != b.shape:
            return f"{label}: output {i} has shape {a.shape} against {b.shape}"
        if a.dtype.kind in "fc":
            if not np.allclose(a, b, rtol=rtol, atol=atol, equal_nan=True):
                err = float(np.nanmax(np.abs(a.astype(float) - b.astype(float)))) if a.size else 0.0
                return f"{label}: output {i} differs from the reference by up to {err:.3g}"
        elif not np.array_equal(a, b):
            return f"{label}: output {i} differs from the reference"
    return None


def python_fallback(kernels: Iterable[Any], modules: Iterable[str]) -> Callable[[], None]:
    """A fallback that rebinds, in the named modules, every global bound to one of ``kernels`` (numba
    dispatchers) to its Python source (``py_func``): the callers then run the reference."""
    kernels = tuple(kernels)

    def fallback() -> None:
        by_id = {id(k): k.py_func for k in kernels}
        for name in modules:
            mod = sys.modules.get(name)
            if mod is None:
                continue
            for attr, val in list(vars(mod).items()):
                if id(val) in by_id:
                    setattr(mod, attr, by_id[id(val)])

    return fallback


def run_both(family_kernels: Iterable[Any], modules: Iterable[str], probe: Callable[[], Any]) -> tuple[Any, Any]:
    """(probe() with the compiled kernels, probe() with every kernel of the family run as Python).

    The bindings are restored afterwards; ``probe`` must look the kernels up through their modules
    (it is run twice, so it builds its own inputs)."""
    kernels = tuple(family_kernels)
    saved = {name: dict(vars(sys.modules[name])) for name in modules if name in sys.modules}
    compiled = probe()
    python_fallback(kernels, modules)()
    try:
        python = probe()
    finally:
        for name, d in saved.items():
            mod = sys.modules[name]
            for attr, val in d.items():
                if any(val is k for k in kernels):
                    setattr(mod, attr, val)
    return compiled, python


def module_kernels(*module_names: str) -> tuple:
    """The numba dispatchers defined in the named (imported) modules."""
    out = []
    for name in module_names:
        for val in vars(sys.modules[name]).values():
            py = getattr(val, "py_func", None)
            if py is not None and getattr(py, "__module__", None) == name and hasattr(val, "stats"):
                out.append(val)
    return tuple(out)


def kernel_family(name: str, what: str, modules: Iterable[str], probe: Callable[[], Any], *,
                  users: Iterable[str] = (), rtol: float = 1e-12, atol: float = 1e-12,
                  lazy: bool = False) -> FastPath:
    """Register the numba kernels defined in ``modules`` as one fast path: the self-check runs
    ``probe`` compiled and as Python and compares the outputs; the fallback rebinds the kernels to
    their Python source in ``modules`` and ``users`` (modules that imported them by name)."""
    modules = tuple(modules)
    kernels = module_kernels(*modules)
    scope = modules + tuple(users)

    def check() -> str | None:
        compiled, python = run_both(kernels, scope, probe)
        return compare(f"the {name} kernels' probe", compiled, python, rtol, atol)

    return register(name, what, "the kernels' Python source run by CPython", check,
                    python_fallback(kernels, scope), lazy=lazy, kernels=kernels)


def numba_cache_state() -> dict[str, int]:
    """Over every registered numba kernel that has run: signatures loaded from numba's on-disk cache
    (``hits``) and compiled in this process (``misses``)."""
    hits = misses = 0
    for fp in _REGISTRY.values():
        for k in fp.kernels:
            st = getattr(k, "stats", None)
            if st is not None:
                hits += sum(st.cache_hits.values())
                misses += sum(st.cache_misses.values())
    return {"hits": hits, "misses": misses}
