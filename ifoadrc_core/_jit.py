"""numba for the per-sample kernels: one decorator (:func:`jit`), one cache location, one entry helper.

Every compiled kernel of ``ifoadrc_core`` (fractional filters, LTI plant, ADRC step, the compiled
closed loops) is a plain Python function under :func:`jit` (``numba.njit``, ``cache=True`` when a
cache directory is available), so a reader sees the arithmetic and numba compiles it once per
signature. :func:`entry` compiles one fixed signature and returns numba's direct entry point (the
compiled CPython wrapper, without the dispatcher's type resolution: ~0.15 us per call instead of
~0.3 us), so a kernel has exactly one specialization however callers spell their numbers.

Cache (numba's on-disk cache of compiled machine code). numba keys a cached function on its own
file's content only, not on the kernels it calls from other files (a stale inlined ``adrc_sample``
would survive an edit of ``_kernels.py``), so the directory carries a hash of every kernel source
of the package (``KERNEL_SOURCES``): any change of them starts a fresh cache. The base directory:

1. ``$NUMBA_CACHE_DIR/ifoadrc`` if the user set ``NUMBA_CACHE_DIR``;
2. else ``ifoadrc_core/__pycache__/numba`` when writable (a clone, an editable install, a user
   site-packages);
3. else (read-only install prefix, e.g. a system ROS install) ``$XDG_CACHE_HOME/ifoadrc/numba``
   (default ``~/.cache/ifoadrc/numba``);
4. else no cache: every process compiles again (slower start, same results).

numba's process-wide ``config.CACHE_DIR`` is set to ``<base>/<hash>`` when the first kernel is
used. numba writes each cache file under a unique temporary name and renames it into place, so
parallel processes (several test workers, the nodes of a stack) compiling the same kernel at once
are safe: the last writer wins with identical content. Old ``<hash>`` directories are left for
the user to delete.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

__all__ = ["jit", "jit_nogil", "entry", "python", "CACHE_DIR", "cache_dir"]


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=d):
            pass
        return True
    except OSError:
        return False


#: The files whose kernels call each other (hashed into the cache directory, see the module docstring).
KERNEL_SOURCES = ("_jit.py", "controllers/_kernels.py", "controllers/_structured.py", "controllers/_current_loop.py",
                  "fractional/_filter.py", "plants/_lti.py", "plants/_pmsm_integration.py",
                  "simulation/_compiled_batch.py", "simulation/_compiled_engine.py")


def _sources_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for rel in KERNEL_SOURCES:
        h.update(rel.encode())
        h.update((root / rel).read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> str | None:
    """The directory numba caches the kernels in (see the module docstring), or None (no cache).

    Returns
    -------
    str or None
    """
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        bases = [Path(user) / "ifoadrc"]
    else:
        bases = [Path(__file__).resolve().parent / "__pycache__" / "numba",
                 Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ifoadrc" / "numba"]
    try:
        tag = _sources_hash()
    except OSError:  # sources not readable as files (a zipped install): numba cannot cache either
        return None
    for base in bases:
        if _writable(base / tag):
            return str(base / tag)
    return None


#: Where the kernels are cached (None: not cached); fixed at import.
CACHE_DIR = cache_dir()

_LAZY: list["_Lazy"] = []


class _Lazy:
    """A kernel before numba is imported: the first call (or :func:`entry`) imports numba, turns every
    registered kernel into its ``numba.njit`` dispatcher and puts the dispatchers into the modules'
    globals, so kernels calling kernels compile against dispatchers. Processes that never run a
    kernel (the PMSM plant node, the recorder, the bag commands) never import numba."""

    def __init__(self, fn: Callable, nogil: bool) -> None:
        self.fn, self.nogil, self.dispatcher = fn, nogil, None
        self.__name__, self.__doc__, self.__wrapped__ = fn.__name__, fn.__doc__, fn
        _LAZY.append(self)

    def materialize(self) -> Any:
        if self.dispatcher is None:
            _materialize_all()
        return self.dispatcher

    def __call__(self, *args: Any) -> Any:
        return self.materialize()(*args)


def _materialize_all() -> None:
    import numba

    if CACHE_DIR:
        numba.config.CACHE_DIR = CACHE_DIR
    for lz in _LAZY:
        if lz.dispatcher is None:
            lz.dispatcher = numba.njit(cache=CACHE_DIR is not None, nogil=lz.nogil)(lz.fn)
    for lz in _LAZY:
        g = lz.fn.__globals__
        for name, value in list(g.items()):
            if isinstance(value, _Lazy):
                g[name] = value.dispatcher


def jit(fn: Callable) -> Any:
    """``numba.njit`` with the package's cache setting (numba imported and the kernel compiled on first use)."""
    return _Lazy(fn, nogil=False)


def jit_nogil(fn: Callable) -> Any:
    """:func:`jit` releasing the GIL while it runs, so Python threads run it on all cores at once
    (numba's ``parallel=True`` costs ~10 s of compile on a cold cache; threads cost nothing)."""
    return _Lazy(fn, nogil=True)


def python(kernel: Any) -> Callable:
    """The plain Python function of a :func:`jit` kernel (runs in the interpreter, compiles nothing)."""
    return kernel.fn if isinstance(kernel, _Lazy) else kernel.py_func


def entry(kernel: Any, signature: str) -> Callable:
    """Compile ``kernel`` for one signature (or load it from the cache) and return the direct entry.

    Parameters
    ----------
    kernel : a :func:`jit` function.
    signature : numba signature string, e.g. ``"float64(float64[::1], float64, float64)"``.

    Returns
    -------
    callable
        The compiled function (arguments converted as that signature says; arrays must be
        C-contiguous float64 as declared).
    """
    disp = kernel.materialize() if isinstance(kernel, _Lazy) else kernel
    return disp.compile(signature)
