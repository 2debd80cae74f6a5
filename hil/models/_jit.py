"""The one place that decides whether the physics kernels are compiled.

Every kernel in :mod:`hil.models` (and the integrator in :mod:`rigsim.true_plant`) is decorated with
:func:`njit`, which is ``numba.njit(cache=True)`` unless the environment variable
``PNEUHIL_NO_JIT=1`` is set when the package is first imported; then it returns the function
unchanged, so the same code runs as plain Python (slow, but steppable in a debugger).

The disk cache is numba's own (``__pycache__`` beside the source, else the user's cache
directory, or ``NUMBA_CACHE_DIR``), with one change: numba stamps a cached kernel with the
content of the file that defines it, but a kernel is compiled together with every kernel it
calls, which often live in other files. An upgrade (or an edit) that changes ``valves.py``
would leave ``true_plant.py``'s cached integrator running the old valve. So every kernel of the
package is stamped with one digest of all the kernel sources (:data:`KERNEL_SOURCES`): a change
to any of them recompiles them all. If numba's locator classes are not where this expects them
(a numba release that moved them), the kernels are compiled without the disk cache instead:
slower to start, never stale.
"""

from __future__ import annotations

import functools
import hashlib
import os
import types
from pathlib import Path

__all__ = ["JIT", "KERNEL_SOURCES", "kernel_sources_digest", "njit", "objmode", "uncached"]

JIT: bool = os.environ.get("PNEUHIL_NO_JIT", "").strip() not in ("1", "true", "yes")

_HERE = Path(__file__).resolve().parent
#: the files whose kernels share one cache stamp (the physics and rigsim's integrator)
KERNEL_SOURCES: list[Path] = [*sorted(_HERE.glob("*.py")), _HERE.parent.parent / "rigsim" / "true_plant.py"]


def kernel_sources_digest() -> bytes:
    """SHA-256 over the names and contents of :data:`KERNEL_SOURCES` (read once per set of
    files and their sizes and modification times)."""
    stats = []
    for path in KERNEL_SOURCES:
        try:
            st = path.stat()
            stats.append((str(path), st.st_mtime_ns, st.st_size))
        except OSError:
            stats.append((str(path), None, None))
    return _digest(tuple(stats))


@functools.lru_cache(maxsize=8)
def _digest(stats: tuple) -> bytes:
    h = hashlib.sha256()
    for name, mtime, _ in stats:
        h.update(Path(name).name.encode() + b"\0")
        if mtime is not None:
            h.update(Path(name).read_bytes())
        h.update(b"\0")
    return h.digest()


def _package_locators() -> list | None:
    """numba's file-backed cache locators, restricted to :data:`KERNEL_SOURCES` and stamped with
    :func:`kernel_sources_digest`; None if numba's classes are not found."""
    from numba.core import caching

    bases = [getattr(caching, name, None) or getattr(caching, "_" + name, None)
             for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    impl = _cache_impl()
    if any(b is None for b in bases) or impl is None or not isinstance(getattr(impl, "_locator_classes", None), list):
        return None
    locators = []
    for base in bases:
        def from_function(cls, py_func, py_file, _base=base):
            if os.path.abspath(py_file) not in {str(p) for p in KERNEL_SOURCES}:
                return None
            return _base.from_function.__func__(cls, py_func, py_file)  # numba's own checks, as our class

        locators.append(type("Package" + base.__name__.lstrip("_"), (base,), {
            "get_source_stamp": lambda self: kernel_sources_digest(),
            "from_function": classmethod(from_function),
        }))
    return locators


def _cache_impl():
    from numba.core import caching

    return getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)


if JIT:
    import numba

    _locators = _package_locators()
    if _locators is not None:
        _impl = _cache_impl()
        if not any(c.__name__.startswith("Package") for c in _impl._locator_classes):
            _impl._locator_classes[:0] = _locators
    _CACHE = _locators is not None

    def njit(fn=None, *, cache: bool = True):
        """``numba.njit(cache=cache)``; usable as ``@njit`` or ``@njit(cache=False)``."""
        cache = cache and _CACHE
        if fn is None:
            return lambda f: numba.njit(cache=cache, error_model="numpy")(f)
        return numba.njit(cache=cache, error_model="numpy")(fn)

    objmode = numba.objmode

    def uncached(*kernels):
        """Copies of ``kernels`` compiled without the disk cache, each calling the others' copies.

        For a user friction model: it reaches the kernels as an argument, and numba would cache
        every kernel's specialisation for it, pickling a reference to the user's module into the
        cache's index (which then cannot be loaded by a process without that module: every later
        process crashes on it) and adding files per process. The copies keep those
        specialisations in memory only; the built-in models keep the cached originals.
        """
        originals = {id(k): k for k in kernels}
        spaces = [dict(k.py_func.__globals__) for k in kernels]
        copies = {}
        for k, space in zip(kernels, spaces):
            f = k.py_func
            fn = types.FunctionType(f.__code__, space, f.__name__, f.__defaults__, f.__closure__)
            fn.__qualname__, fn.__doc__ = f.__qualname__, f.__doc__
            copies[id(k)] = numba.njit(cache=False, error_model="numpy")(fn)
        for space in spaces:  # the copies find each other under the names the modules use
            for name, value in list(space.items()):
                if id(value) in copies and originals.get(id(value)) is value:
                    space[name] = copies[id(value)]
        return tuple(copies[id(k)] for k in kernels)
else:  # pragma: no cover - exercised by running the suite with PNEUHIL_NO_JIT=1

    def njit(fn=None, *, cache: bool = True):
        if fn is None:
            return lambda f: f
        return fn

    def uncached(*kernels):
        return kernels

    objmode = None
