"""The compiler of swarmsim's kernels: numba, configured here and nowhere else.

A kernel is a plain Python function over arrays, decorated with :func:`kernel` and
the numba signature it is called with from Python; helpers that kernels call are
decorated with :func:`inner`. :func:`load` compiles every kernel once per process
(the first :class:`~swarmsim.Simulation` calls it), or loads it from the compile
cache, and then forbids further specialisations, so a call with other argument types
is an error instead of a silent recompilation.

The cache lives in a per-user directory: ``$SWARMSIM_CACHE_DIR``, else
``$XDG_CACHE_HOME/swarmsim/numba``, else ``~/.cache/swarmsim/numba``; never beside
the sources, so a read-only install works. Within it, each version of the kernels'
sources has a folder of its own (:func:`sources_digest`): numba keys a cached kernel
on its own file only, so an edited helper in another file (``factor.py`` called from
``gp.py``) would otherwise keep running from the cache. If that directory is not writable the
kernels are compiled in memory, every process. The first compilation says
"compiling kernels, once" on stderr. If numba cannot be imported or a kernel does
not compile, :func:`load` raises :class:`EngineUnavailable`, whose message is one
line naming the platform and the package versions.
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from swarmsim.errors import EngineUnavailable

try:
    import numba
    from numba.core import event as _event
    from numba.cpython.unsafe.numbers import trailing_zeros  # the lowest set bit's index
except Exception as exc:  # ImportError, or numba refusing this numpy / Python at import
    numba = trailing_zeros = None
    _IMPORT_ERROR: Exception | None = exc
else:
    _IMPORT_ERROR = None
    # numba loads scipy's BLAS when its first kernel compiles or loads (for its np.linalg
    # support). Loading it at import instead means that a BLAS thread limit set later (the
    # command line's, the workers' and the benchmarks' threadpoolctl limits) covers it too.
    try:
        import scipy.linalg.cython_blas  # noqa: F401
    except ImportError:
        pass

CACHE_ENV = "SWARMSIM_CACHE_DIR"
COMPILING_MESSAGE = "swarmsim: compiling kernels, once"

_KERNELS: list[tuple[object, str, str, bool]] = []  # (dispatcher, signature, qualified name, slp)
_state = {"loaded": 0, "cache": None}  # kernels compiled so far; the cache directory


def cache_dir() -> Path:
    """The per-user directory of the compile cache (it may not exist yet)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "swarmsim" / "numba"


def sources_digest(folder: Path = Path(__file__).parent / "kernels") -> str:
    """A short digest of every kernel source (``folder/*.py``) and of this module: the name of
    their cache folder, so that a change to any of them compiles afresh."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).glob("*.py")) + [Path(__file__)]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _cache() -> str | None:
    """The cache directory if it is usable, else None (compile in memory). Decided once."""
    if _state["cache"] is None:
        path = cache_dir() / sources_digest()
        _state["cache"] = str(path) if _writable(path) else ""
    return _state["cache"] or None


def versions() -> str:
    """Platform and package versions, for messages."""
    parts = [f"platform {platform.system()}-{platform.machine()}", f"Python {platform.python_version()}"]
    for name in ("numba", "llvmlite", "numpy"):
        module = sys.modules.get(name)
        parts.append(f"{name} {getattr(module, '__version__', 'not importable')}")
    return ", ".join(parts)


def unavailable(reason: str) -> EngineUnavailable:
    """An :class:`EngineUnavailable` whose one-line message gives ``reason`` and :func:`versions`."""
    reason = " ".join(str(reason).split()) or "unknown error"
    return EngineUnavailable(f"the compiled engine is unavailable: {reason} ({versions()})")


def _numba_options(options: dict) -> dict:
    cache = _cache()
    if cache:
        numba.config.CACHE_DIR = cache  # read by numba when the dispatcher is created
    return {"cache": bool(cache), "nogil": True, **options}


def arg(a, dtype):
    """``a`` as a C-contiguous, writable array of ``dtype`` (what every kernel signature says);
    copied only if it is not one already (the common case costs a few attribute reads)."""
    if type(a) is np.ndarray and a.dtype == dtype:
        flags = a.flags
        if flags.c_contiguous and flags.writeable:
            return a
    return np.require(a, dtype=dtype, requirements="CW")


class _Unavailable:
    """What a kernel is when numba cannot be imported: calling it raises EngineUnavailable."""

    def __init__(self, name: str):
        self.name = name

    def __call__(self, *args, **kwargs):
        raise unavailable(f"numba cannot be imported ({_IMPORT_ERROR})")


def kernel(signature: str, slp: bool = False, **options):
    """Decorator: ``fn`` becomes a compiled kernel with exactly this numba ``signature``
    (a string such as ``"f8(i8[::1], ro(f8[:, ::1]))"``; see :func:`_parse`).

    ``options`` go to ``numba.njit`` (e.g. ``fastmath``). Compiled by :func:`load`, with LLVM's
    SLP vectoriser if ``slp`` (numba leaves it off): it packs straight-line code over
    neighbouring elements, such as named accumulators, into vectors; the loop vectoriser,
    always on, does loops.
    """

    def wrap(fn):
        if numba is None:
            return _Unavailable(fn.__qualname__)
        dispatcher = numba.njit(**_numba_options(options))(fn)
        _KERNELS.append((dispatcher, signature, f"{fn.__module__}.{fn.__qualname__}", slp))
        return dispatcher

    return wrap


def inner(fn=None, **options):
    """Decorator for a helper that only kernels call (compiled into its callers)."""

    def wrap(f):
        if numba is None:
            return _Unavailable(f.__qualname__)
        return numba.njit(**_numba_options(options))(f)

    return wrap(fn) if fn is not None else wrap


class _CompileNotice(_event.Listener if numba is not None else object):
    """Says once on stderr that kernels are being compiled (numba reports only cache misses)."""

    def __init__(self):
        self.said = False

    def on_start(self, event):
        if not self.said:
            self.said = True
            where = f"cached in {_cache()}" if _cache() else f"not cached: {cache_dir()} is not writable"
            print(f"{COMPILING_MESSAGE} ({where})", file=sys.stderr, flush=True)

    def on_end(self, event):
        pass


def _parse(signature: str):
    """A numba signature from its string; ``ro(T)`` is the read-only array type of ``T``
    (a kernel that only reads the frozen maps takes them without a copy)."""
    names = {**vars(numba.types), "ro": lambda t: t.copy(readonly=True)}
    return eval(signature, {"__builtins__": {}}, names)  # noqa: S307 - our own constant strings


def load() -> None:
    """Compile (or load from the cache) every kernel registered so far (importing any module
    of :mod:`swarmsim.kernels` registers them all); raise :class:`EngineUnavailable` if numba
    is missing or a kernel fails to compile."""
    if _state["loaded"] == len(_KERNELS) and _KERNELS:
        return
    if numba is None:
        raise unavailable(f"numba cannot be imported ({type(_IMPORT_ERROR).__name__}: {_IMPORT_ERROR})")
    with _event.install_listener("numba:compile", _CompileNotice()):
        for dispatcher, signature, name, slp in _KERNELS[_state["loaded"]:]:
            default = numba.config.SLP_VECTORIZE  # read when a kernel's code is optimised
            numba.config.SLP_VECTORIZE = 1 if slp else default
            try:
                dispatcher.compile(_parse(signature))
            except Exception as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise unavailable(f"kernel {name} failed to compile ({type(exc).__name__}: {first})") from exc
            finally:
                numba.config.SLP_VECTORIZE = default
            dispatcher.disable_compile()
            _state["loaded"] += 1
