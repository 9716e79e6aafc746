"""CasADi functions called through preallocated buffers, compiled to C once and cached.

:func:`buffered_function` turns a CasADi function of dense vector inputs and one dense
output into a zero-argument callable that reads its inputs from, and writes its output to,
NumPy arrays allocated once (CasADi's ``Function.buffer``: about 1 us per call, against
about 45 us for an ordinary call from Python with its conversions to and from ``DM``).

With ``compile_=True`` the function is first generated as C (``Function.generate``), compiled
with the system C compiler into a shared library and loaded with ``casadi.external``. The
library is cached under ``$STLCONTROL_CACHE_DIR`` or ``$XDG_CACHE_HOME/stlcontrol/codegen``
(default ``~/.cache/stlcontrol/codegen``), named by a hash of the generated source, the
compiler command and the CasADi version: the same program compiles once per machine. When
no compiler works (none installed, compile error, unwritable cache) the interpreted function
is used and the returned note says why; results are the same, only slower.

:class:`BackgroundCompiled` does not wait for the compiler: a function not yet in the cache
is evaluated interpreted while the compiler runs in a process of its own, and the compiled
library is swapped in (same buffers, same results) at the first :meth:`~BackgroundCompiled.
refresh` after the compiler finished. The compiler process outlives the run that started it,
so a long compile (seconds to minutes for a program with many barrier rows) still fills the
cache for the next run.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

#: Compiler flags. Measured on the QP data function (loaded machine, /tmp timings): `paper`
#: compiles in 2.0 / 5.2 / 7.3 s at -O0 / -O1 / -O2 and evaluates in 22.8 / 1.5 / 1.5 us
#: (interpreted: 108 us); `warehouse` 11.6 / 33.4 / 36.1 s and 121 / 28 / 41 us (interpreted
#: 437 us). -O1 is as fast as -O2 and compiles sooner.
CFLAGS = ("-O1", "-fPIC", "-shared")
#: Background compiles that may run at once per cache folder: one, so that a run (or several
#: runs of edited programs) never fills both cores of a small machine with compilers.
MAX_BACKGROUND_COMPILES = 1
#: A background compile's work folder older than this is stale whatever its process id says.
STALE_COMPILE_S = 3600.0


def cache_dir() -> Path:
    """Where compiled functions are cached (see the module docstring)."""
    env = os.environ.get("STLCONTROL_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "stlcontrol" / "codegen"


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def generated_source(fn: ca.Function) -> str:
    """The C source CasADi generates for ``fn``."""
    with tempfile.TemporaryDirectory(prefix="stlcontrol-cg-") as tmp:
        src_name = f"{fn.name()}.c"
        cg = ca.CodeGenerator(src_name, {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        return Path(tmp, src_name).read_text()


def library_path(fn: ca.Function, source: str, compiler: str, directory: Path) -> Path:
    """The cache entry of ``fn``: named by a hash of its source, the compiler command and
    the CasADi version."""
    version = getattr(ca, "__version__", "?")
    key = hashlib.sha256("\n".join([source, compiler, *CFLAGS, version]).encode())
    return Path(directory) / f"{fn.name()}_{key.hexdigest()[:20]}.so"


def compile_function(fn: ca.Function, compiler: str | None = None,
                     directory: Path | None = None) -> ca.Function:
    """``fn`` as generated C, compiled (or found in the cache) and loaded.

    A cache entry that does not load (damaged) is compiled again.

    Raises
    ------
    RuntimeError
        No compiler, or the compiler failed (its message included).
    """
    compiler = compiler or find_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler found ($CC, cc, gcc, clang)")
    directory = Path(directory) if directory is not None else cache_dir()
    source = generated_source(fn)
    lib = library_path(fn, source, compiler, directory)
    if lib.exists():
        try:
            return ca.external(fn.name(), str(lib))
        except RuntimeError:  # a damaged cache entry: compile it again below
            lib.unlink(missing_ok=True)
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="stlcontrol-cg-", dir=directory) as tmp:
        src = Path(tmp, f"{fn.name()}.c")
        src.write_text(source)
        out = Path(tmp, lib.name)
        proc = subprocess.run([compiler, *CFLAGS, "-o", str(out), str(src), "-lm"],
                              capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not out.exists():
            raise RuntimeError(f"{compiler} failed (exit {proc.returncode}): "
                               f"{proc.stderr.strip()[:500]}")
        # Atomic, and a new file: a parallel run sees the whole library or none, and a
        # library another process has loaded is never overwritten in place.
        os.replace(out, lib)
    return ca.external(fn.name(), str(lib))


def buffered_function(fn: ca.Function, compile_: bool = True, compiler: str | None = None,
                      directory: Path | None = None):
    """A fast, allocation-free way to call ``fn`` (dense vector inputs, one dense output).

    Returns
    -------
    call : callable
        ``call()`` evaluates ``fn`` on the current contents of ``args`` into ``out``.
    args : list of ndarray
        One preallocated input array per input of ``fn``; write into them in place.
    out : ndarray
        The preallocated output array (overwritten by each call).
    note : str
        ``"compiled: <library>"`` or ``"interpreted: <why>"``.
    """
    used = fn
    if compile_:
        try:
            used = compile_function(fn, compiler, directory)
            note = f"compiled: {used.name()} from the codegen cache"
        except (RuntimeError, OSError) as exc:
            used = fn
            note = f"interpreted: code generation unavailable ({exc})"
    else:
        note = "interpreted: code generation not asked for (compile_=False)"
    args = [np.zeros(used.nnz_in(i)) for i in range(used.n_in())]
    out = np.zeros(used.nnz_out(0))
    buf, call = used.buffer()
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
    buf.set_res(0, memoryview(out))  # type: ignore[call-arg, arg-type]
    # The buffer object must outlive the callable; keep it on a closure.
    holder = (buf, call, used)

    def evaluate():
        holder[1]()

    return evaluate, args, out, note


class BackgroundCompiled:
    """A CasADi function called through buffers: interpreted until its compiled library is
    in the cache, compiled from then on (see the module docstring).

    Parameters
    ----------
    fn : casadi.Function
        Dense vector inputs, one dense output.
    compile_ : bool or "wait"
        False: interpreted only. True: compile in the background. ``"wait"``: compile first
        (as :func:`buffered_function`).

    Attributes
    ----------
    args : list of ndarray
        One preallocated input array per input; write into them in place.
    out : ndarray
        The preallocated output (overwritten by each call).
    note : str
        ``"compiled: ..."``, ``"interpreted: ..."``, or ``"interpreted until ..."`` while the
        compiler runs.
    """

    def __init__(self, fn: ca.Function, compile_: bool | str = True, compiler: str | None = None,
                 directory: Path | None = None):
        self.fn = fn
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.out = np.zeros(fn.nnz_out(0))
        self._proc: subprocess.Popen | None = None
        self._lib: Path | None = None
        self._watch = False  # waiting for a library another process is building
        self._bind(fn)
        if not compile_:
            self.note = "interpreted: code generation not asked for"
            return
        if compile_ == "wait":
            try:
                self._bind(compile_function(fn, compiler, directory))
                self.note = f"compiled: {fn.name()} from the codegen cache"
            except (RuntimeError, OSError) as exc:
                self.note = f"interpreted: code generation unavailable ({exc})"
            return
        try:
            self._start(compiler, directory)
        except (RuntimeError, OSError) as exc:
            self.note = f"interpreted: code generation unavailable ({exc})"

    def _bind(self, fn: ca.Function) -> None:
        buf, call = fn.buffer()
        for i, a in enumerate(self.args):
            buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        buf.set_res(0, memoryview(self.out))  # type: ignore[call-arg, arg-type]
        self._holder = (buf, call, fn)  # the buffer must outlive the callable
        self.call = call

    def _start(self, compiler: str | None, directory: Path | None) -> None:
        compiler = compiler or find_compiler()
        if compiler is None:
            raise RuntimeError("no C compiler found ($CC, cc, gcc, clang)")
        directory = Path(directory) if directory is not None else cache_dir()
        source = generated_source(self.fn)
        lib = library_path(self.fn, source, compiler, directory)
        if lib.exists():
            try:
                self._bind(ca.external(self.fn.name(), str(lib)))
                self.note = f"compiled: {self.fn.name()} from the codegen cache"
                return
            except RuntimeError:  # damaged: compile again
                lib.unlink(missing_ok=True)
        directory.mkdir(parents=True, exist_ok=True)
        running = _running_compiles(directory)
        if lib.name in running.values():
            # the same library is being built by another run: wait for its file
            self._lib = lib
            self._watch = True
            self.note = (f"interpreted until compiled: another process is building {lib.name}"
                         " in the background")
            return
        if len(running) >= MAX_BACKGROUND_COMPILES:
            self.note = (f"interpreted: {len(running)} background compile(s) already running in"
                         f" {directory} (at most {MAX_BACKGROUND_COMPILES} at once)")
            return
        tmp = Path(tempfile.mkdtemp(prefix="stlcontrol-cg-", dir=directory))
        src = tmp / f"{self.fn.name()}.c"
        src.write_text(source)
        out = tmp / lib.name
        # compile, then move into place atomically (a reader sees the whole library or
        # none), then remove the work folder; in a session of its own, so that neither the
        # end of this run nor a Ctrl-C to its process group stops it
        script = ('"$0" "$@" && mv -f "$OUT" "$LIB"; status=$?; rm -rf "$TMP"; exit $status')
        self._proc = subprocess.Popen(
            ["sh", "-c", script, compiler, *CFLAGS, "-o", str(out), str(src), "-lm"],
            env={**os.environ, "OUT": str(out), "LIB": str(lib), "TMP": str(tmp)},
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        (tmp / "pid").write_text(f"{self._proc.pid} {lib.name}\n")
        self._lib = lib
        self.note = (f"interpreted until compiled: {compiler} is building {lib.name} in the"
                     " background")

    @property
    def pending(self) -> bool:
        """The compiler is still running for this function."""
        return self._proc is not None or self._watch

    def refresh(self) -> bool:
        """Swap in the compiled library if the compiler has finished; True when it did."""
        if self._watch:
            lib = self._lib
            if lib is None or not lib.exists():
                return False
            self._watch = False
            try:
                self._bind(ca.external(self.fn.name(), str(lib)))
                self.note = f"compiled: {self.fn.name()} (built by another process)"
                return True
            except RuntimeError as exc:
                self.note = f"interpreted: the compiled library did not load ({exc})"
                return False
        if self._proc is None or self._proc.poll() is None:
            return False
        code, self._proc = self._proc.returncode, None
        lib = self._lib
        if code == 0 and lib is not None and lib.exists():
            try:
                self._bind(ca.external(self.fn.name(), str(lib)))
                self.note = f"compiled: {self.fn.name()} (built in the background)"
                return True
            except RuntimeError as exc:
                self.note = f"interpreted: the compiled library did not load ({exc})"
                return False
        self.note = f"interpreted: the compiler failed (exit {code})"
        return False


def _running_compiles(directory: Path) -> dict[int, str]:
    """Background compiles running in ``directory``: process id -> library name. Work
    folders whose compiler is gone (killed, machine restarted) are removed."""
    out: dict[int, str] = {}
    for work in Path(directory).glob("stlcontrol-cg-*"):
        pid_file = work / "pid"
        try:
            pid_text, name = pid_file.read_text().split()
            pid = int(pid_text)
        except (OSError, ValueError):
            continue  # a folder being created, or a synchronous compile's: not ours to judge
        try:
            os.kill(pid, 0)
            # a process id reused after an hour is not our compiler any more
            if time.time() - pid_file.stat().st_mtime > STALE_COMPILE_S:
                raise ProcessLookupError
        except (ProcessLookupError, FileNotFoundError):
            shutil.rmtree(work, ignore_errors=True)
            continue
        except PermissionError:
            pass  # alive, another user's
        out[pid] = name
    return out
