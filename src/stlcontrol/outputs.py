"""Output files written so that a crash or a Ctrl-C never leaves a half-written one.

Every file is written under a temporary name in its own directory and then renamed over the
target with :func:`os.replace` (atomic on POSIX and Windows within one file system): a reader
sees the old file or the new one, never a truncated one.

The command line writes one run's files together: :class:`StagedOutputs` collects them in a
hidden staging directory inside the output directory and moves them into place only when
every file has been written (``results.json`` last), so an interrupted run leaves none of its
files, and a finished run never sits beside a half-replaced older one. :func:`check_output_dir`
is called before any work starts, so that an unwritable directory is reported at once rather
than after a long run.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

#: Prefix of the staging directories and temporary files (hidden; removed on any exit).
TMP_PREFIX = ".stlcontrol-tmp-"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``.

    The temporary name keeps the suffix, so writers that pick a format from it (matplotlib's
    ``savefig``) still do. On an exception the temporary file is removed and ``path`` is left
    as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def save_figure(fig, path: str | Path, **savefig_kw) -> Path:
    """``fig.savefig(path)`` atomically; return the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or None, **savefig_kw)
    return path


def _probe(directory: Path, what: str) -> None:
    """Create and delete a file in ``directory``: the only reliable writability test (modes,
    read-only mounts, ACLs and the root user all differ). ``what`` starts the message."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, dir=directory)
    except OSError as exc:
        raise OSError(f"{what}: {exc.strerror or exc}") from exc
    os.close(fd)
    os.unlink(tmp)


def check_output_dir(outdir: str | Path, names: Iterable[str]) -> None:
    """Raise :class:`OSError` (with a message naming the path) unless the files ``names`` can
    be written into ``outdir``.

    ``outdir`` need not exist: then its nearest existing ancestor must be a writable
    directory (nothing is created here). No target may be a directory.
    """
    outdir = Path(outdir)
    if outdir.exists():
        if not outdir.is_dir():
            raise OSError(f"output directory '{outdir}' exists and is not a directory")
        for name in names:
            target = outdir / name
            if target.is_dir():
                raise OSError(f"cannot write '{target}': it is a directory")
        _probe(outdir, f"cannot write to output directory '{outdir}'")
        return
    parent = outdir.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OSError(f"cannot create output directory '{outdir}': '{parent}' is not a"
                      " directory")
    _probe(parent, f"cannot create output directory '{outdir}' in '{parent}'")


class StagedOutputs:
    """A staging directory inside ``outdir`` whose files are moved into ``outdir`` together.

    Use as a context manager: write into :attr:`dir`, then call :meth:`commit`. Leaving the
    block without committing (an exception, a Ctrl-C) removes the staging directory and
    everything in it; ``outdir`` keeps what it had.
    """

    def __init__(self, outdir: str | Path):
        self.outdir = Path(outdir)
        self.dir: Path | None = None

    def __enter__(self) -> StagedOutputs:
        self.outdir.mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=self.outdir))
        return self

    def commit(self, last: Iterable[str] = (), before: Callable[[], None] | None = None
               ) -> list[Path]:
        """Move every staged file into ``outdir`` (the names in ``last`` at the end, in that
        order); return the final paths. ``before`` is called first (e.g. an interrupt check)."""
        if before is not None:
            before()
        last = list(last)
        staged = sorted(p.name for p in self.dir.iterdir() if p.name not in last)
        staged += [n for n in last if (self.dir / n).exists()]
        out = []
        for name in staged:
            os.replace(self.dir / name, self.outdir / name)
            out.append(self.outdir / name)
        return out

    def __exit__(self, *exc) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


def remove_stale(outdir: str | Path, candidates: Iterable[str], written: Iterable[str]
                 ) -> list[Path]:
    """Delete the files among ``candidates`` in ``outdir`` that this run did not write (an
    older run's figures beside new results would look like this run's); return them."""
    written = set(written)
    removed = []
    for name in candidates:
        p = Path(outdir) / name
        if name not in written and p.is_file():
            p.unlink()
            removed.append(p)
    return removed
