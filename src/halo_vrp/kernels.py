"""Compiled kernels: numba's JIT, or, in a robot process, one extension built ahead of time.

Every kernel of the package is declared with ``kernel`` and compiled at its first call, so
importing the package never loads numba. A process that calls ``use_ahead_of_time`` (each
``halo robot`` does) takes the kernels that carry a ``signature`` (the robot's router, its
message merge, greedy's and CBBA's planners) from a C extension that ``numba.pycc`` built once
per version, CPU and source, and never loads numba at all: numba and LLVM are about 130 MiB
of a process's 160 MiB floor, measured, and the extension's kernels are 1 MiB. The build
targets the host CPU, as the JIT does, so both give the same routes to the bit (tested).

``numba.pycc`` is numba's own ahead-of-time compiler (pending deprecation since numba 0.57,
still shipped); it needs a C compiler. Without one, ``use_ahead_of_time`` logs one line and
the process runs numba's JIT, with the same results.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from importlib import import_module
from importlib.machinery import ExtensionFileLoader
from importlib.metadata import PackageNotFoundError, version
from importlib.util import module_from_spec, spec_from_file_location
from pathlib import Path
from types import CodeType

import numpy as np

log = logging.getLogger("halo.kernels")

EXTENSION = "halo_robot_kernels"
# the modules holding the kernels with a signature and everything they call: the build imports
# them, and their source is part of the cache key
SOURCES = (
    "halo_vrp.routing.numba_router",
    "halo_vrp.online.robot.knowledge",
    "halo_vrp.online.policies.greedy",
    "halo_vrp.online.policies.cbba",
    "halo_vrp.baselines.sweep",
    "halo_vrp.allocator.load_rounds",
    "halo_vrp.instance",
)

_REGISTRY: dict[str, Kernel] = {}  # "module.function" -> its kernel, as declared
_watchers: list[Callable[[str], None]] = []  # told of each first run (``watching``)
_ahead: dict[str, Callable] | None = None  # export name -> checked extension function
_LOCK = threading.RLock()


def prange(*args: int) -> range:
    """``numba.prange`` inside a compiled kernel (its loop runs on numba's threads); ``range``
    when called from Python."""
    return range(*args)


def kernel(*, signature: str | None = None, **options) -> Callable[[Callable], Kernel]:
    """Declare ``fn`` a kernel: ``numba.njit(cache=True, **options)`` at its first call.

    ``signature`` (numba's notation, for example ``"i8[::1](f8, f8, f8[:, ::1])"``) also builds
    it into the ahead-of-time extension; every array there is C-contiguous. A kernel calls
    another by a bare name of its module (``from ... import``, not ``module.kernel``): numba
    finds its callees among those names.
    """

    def declare(fn: Callable) -> Kernel:
        k = Kernel(fn, options, signature)
        _REGISTRY[k.key] = k
        return k

    return declare


class Kernel:
    """A kernel declared with ``kernel``: calls compile it, then run the compiled function.

    Once numba has it, the module's global of the same name is numba's dispatcher, so that later
    calls skip this object and numba, compiling a caller, finds a dispatcher there. A kernel
    taken from the extension stays behind this object, which checks its arguments.
    """

    def __init__(self, fn: Callable, options: dict, signature: str | None) -> None:
        functools.update_wrapper(self, fn)
        self.py_func, self.options, self.signature = fn, options, signature
        self.key = f"{fn.__module__}.{fn.__qualname__}"
        self.export = self.key.replace(".", "__")
        self._compiled: Callable | None = None
        self._jitted = None

    def __call__(self, *args):
        if self._compiled is None and _watchers:  # a first run: numba compiles or loads it
            for watch in _watchers:
                watch(self.py_func.__name__)
        return (self._compiled or self.compiled())(*args)

    def compiled(self) -> Callable:
        """The extension's function (ahead-of-time process, signature given) or the JIT's."""
        with _LOCK:
            if self._compiled is None:
                if _ahead is not None and self.signature is not None:
                    self._compiled = _ahead[self.export]
                else:
                    self._compiled = self.dispatcher()
        return self._compiled

    def dispatcher(self):
        """numba's dispatcher for this kernel; the kernels it calls become dispatchers too."""
        with _LOCK:
            if self._jitted is None:
                import numba

                self._jitted = numba.njit(cache=True, **self.options)(self.py_func)
                self.py_func.__globals__[self.py_func.__name__] = self._jitted
                _bind_callees(self.py_func, numba)  # after: a kernel may call itself
        return self._jitted


def _bind_callees(fn: Callable, numba) -> None:
    # numba types a kernel's callees from its module's globals when it first compiles it: each
    # kernel and ``prange`` named there must by then be numba's own
    names = fn.__globals__
    for name in _global_names(fn.__code__):
        value = names.get(name)
        if value is prange:
            names[name] = numba.prange
        elif isinstance(value, Kernel):
            names[name] = value.dispatcher()


def _global_names(code: CodeType) -> Iterator[str]:
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, CodeType):
            yield from _global_names(const)


@contextlib.contextmanager
def watching(watch: Callable[[str], None]) -> Iterator[None]:
    """Within the block, ``watch(name)`` is told of each kernel's first run in this process
    (numba compiles it then, or loads it from its cache) and of the extension's build
    (``"the ahead-of-time kernels"``): a progress bar's steps."""
    _watchers.append(watch)
    try:
        yield
    finally:
        _watchers.remove(watch)


def ahead_of_time() -> bool:
    """Whether this process takes the kernels with a signature from the extension."""
    return _ahead is not None


def jit_has_run() -> bool:
    """Whether numba's JIT already runs a kernel with a signature in this process (then it
    stays in charge of them: ``use_ahead_of_time`` would refuse)."""
    return any(k.signature and k._compiled is not None for k in _REGISTRY.values()) and (
        _ahead is None
    )


def num_threads() -> int:
    """Threads a kernel may use: numba's, or one in an ahead-of-time process (the extension
    holds the serial kernels only)."""
    if _ahead is not None:
        return 1
    import numba

    return numba.get_num_threads()


def use_ahead_of_time() -> bool:
    """Take the kernels with a signature from the ahead-of-time extension from now on,
    building it first if needed (``built``). Returns whether it could; if not, logs why in one
    line and leaves numba's JIT in charge."""
    global _ahead
    if _ahead is not None:
        return True
    early = [k.key for k in _REGISTRY.values() if k.signature and k._compiled is not None]
    if early:
        raise RuntimeError(f"use_ahead_of_time after the JIT compiled {', '.join(early)}")
    try:
        folder = built()
    except BuildError as e:
        log.warning("no ahead-of-time kernels (%s); numba compiles them instead", e)
        return False
    path = str(next(folder.glob(f"{EXTENSION}.*")))
    spec = spec_from_file_location(EXTENSION, path, loader=ExtensionFileLoader(EXTENSION, path))
    module = module_from_spec(spec)
    spec.loader.exec_module(module)
    manifest = json.loads((folder / "manifest.json").read_text())
    _ahead = {name: _checked(getattr(module, name), name, args) for name, args in manifest.items()}
    return True


class BuildError(Exception):
    """The ahead-of-time extension could not be built (no C compiler, for one)."""


def cache_dir() -> Path:
    """Where the extension is kept: ``$XDG_CACHE_HOME/halo-vrp/kernels`` (``~/.cache`` by
    default), one folder per version, CPU and source."""
    root = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "halo-vrp" / "kernels"


def built() -> Path:
    """The extension's folder for this installation and CPU, built first if it is missing.

    The build runs ``build`` in a child process (the only one that loads numba) under a file
    lock, so robot processes started together build it once. Raises ``BuildError``.
    """
    folder = cache_dir() / _key()
    if (folder / "manifest.json").exists():
        return folder
    import fcntl  # POSIX: the robot runtime's platforms

    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        with open(folder.parent / f"{folder.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (folder / "manifest.json").exists():
                for watch in _watchers:
                    watch("the ahead-of-time kernels")
                _build_into(folder)
    except OSError as e:
        raise BuildError(f"cannot write {folder.parent}: {e.strerror or e}") from None
    return folder


def _build_into(folder: Path) -> None:
    # built beside it and renamed: a process never sees half an extension
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder.parent))
    code = f"from halo_vrp.kernels import build; build({str(tmp)!r})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BuildError(_reason(done.stderr) or f"exit {done.returncode}")
    os.replace(tmp, folder)


def _reason(stderr: str) -> str:
    """The first sentence of the last exception in a child's ``stderr``."""
    errors = [line for line in stderr.splitlines() if re.match(r"[\w.]+(Error|Exception): ", line)]
    return (errors or stderr.strip().splitlines() or [""])[-1].split(". ")[0]


def build(folder: str) -> None:
    """Build the extension of every kernel with a signature into ``folder``, with its
    ``manifest.json`` (each export's arguments, checked at every call)."""
    import numba
    from numba.core.sigutils import normalize_signature
    from numba.pycc import CC

    for name in SOURCES:
        import_module(name)
    cc = CC(EXTENSION)
    cc.output_dir, cc.target_cpu, cc.verbose = folder, "host", False
    manifest = {}
    for k in _REGISTRY.values():
        if k.signature is not None:
            _bind_callees(k.py_func, numba)
            cc.export(k.export, k.signature)(k.py_func)
            manifest[k.export] = [_argument(t) for t in normalize_signature(k.signature)[0]]
    cc.compile()
    Path(folder, "manifest.json").write_text(json.dumps(manifest, indent=1))


def _argument(t) -> list:
    """One argument of an export, as ``_checked`` reads it: ``[dtype, ndim]`` for an array,
    ``[dtype]`` for a scalar."""
    from numba.core import types
    from numba.np.numpy_support import as_dtype

    if isinstance(t, types.Array):
        return [str(as_dtype(t.dtype)), t.ndim]
    return [str(as_dtype(t))]


def _checked(fn: Callable, name: str, arguments: list) -> Callable:
    """``fn``, refusing arguments other than its exported types.

    The extension's wrapper reads arrays without checking them: a wrong dtype crashes the
    process. Scalars are converted as numba's dispatcher would.
    """
    kinds = [(np.dtype(a[0]), a[1] if len(a) > 1 else None) for a in arguments]
    scalar = {"f": float, "i": int, "b": bool}

    def call(*args):
        if len(args) != len(kinds):
            raise TypeError(f"{name} takes {len(kinds)} arguments, got {len(args)}")
        given = []
        for i, (a, (dtype, ndim)) in enumerate(zip(args, kinds, strict=True)):
            if ndim is None:
                given.append(scalar[dtype.kind](a))
            elif (
                isinstance(a, np.ndarray)
                and a.dtype == dtype
                and a.ndim == ndim
                and a.flags.c_contiguous
            ):
                given.append(a)
            else:
                got = f"{a.dtype} {a.ndim}-d" if isinstance(a, np.ndarray) else type(a).__name__
                raise TypeError(
                    f"{name} argument {i}: wants a C-contiguous {ndim}-d {dtype} array, got {got}"
                )
        return fn(*given)

    return call


def _key() -> str:
    """This installation's build: the package's, numba's, numpy's (the extension is built
    against its C API) and Python's versions, the CPU, the source."""
    h = hashlib.sha256()
    try:
        package = version("halo-vrp")
    except PackageNotFoundError:  # a source tree on the path, not installed: its source counts
        package = "0+unknown"
    versions = (package, version("numba"), np.__version__, sys.version)
    for part in (*versions, platform.machine(), _cpu()):
        h.update(part.encode() + b"\0")
    package = Path(__file__).parent
    for name in (__name__, *SOURCES):
        h.update(package.joinpath(*name.split(".")[1:]).with_suffix(".py").read_bytes())
    return h.hexdigest()[:16]


def _cpu() -> str:
    """The CPU's model and features, as Linux reports them (else what ``platform`` knows):
    the build is tuned to them."""
    try:
        with open("/proc/cpuinfo") as f:
            first = f.read().split("\n\n")[0]
    except OSError:
        return platform.processor()
    info = dict(line.split(":", 1) for line in first.splitlines() if ":" in line)
    info = {k.strip(): v.strip() for k, v in info.items()}
    return f"{info.get('model name', '')}|{info.get('flags', info.get('Features', ''))}"
