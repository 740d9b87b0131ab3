"""Output directories written whole or not at all, that never lose a file optcoord did not write.

Every command that writes (``--out DIR``) first *claims* DIR (:func:`claim_output`), before any
computation: the path is checked, a lock beside it is taken (a second run on the same DIR fails
at once), and what is there decides how the result will land:

``new``
    DIR does not exist, or is empty: the staged directory is renamed into place.
``owned``
    DIR was written by optcoord: its manifest (``.optcoord-manifest.json``) names every file
    in it.  The staged directory replaces it whole, by an atomic exchange of the two names
    (``renameat2(RENAME_EXCHANGE)`` on Linux; elsewhere two renames), so re-running a command
    on the same DIR just works and no reader ever sees a mix of two runs.
``forced``
    DIR holds files optcoord did not write and ``--force`` was given: optcoord's files are
    moved in one by one (:func:`os.replace`), its own files of an earlier run are removed, and
    a user's file that has the name of one of optcoord's is kept as ``NAME.~1~`` (GNU's numbered
    backups).  Without ``--force`` such a DIR is refused.

Results are first written into a staging directory beside DIR (:func:`staged_directory`); if
the block raises or a signal arrived (:mod:`optcoord.interrupts`), the staging directory is
removed and DIR is unchanged.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, nullcontext, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optcoord._version import __version__
from optcoord.errors import OutputError, SpecError
from optcoord.interrupts import committing
from optcoord.io.documents import read_json
from verify.verdict import to_jsonable

__all__ = [
    "MANIFEST",
    "claim_output",
    "lock_output",
    "release_outputs",
    "staged_directory",
    "write_json",
]

MANIFEST = ".optcoord-manifest.json"
"""The file, in every directory optcoord writes, that names the files it wrote."""


@dataclass
class _Claim:
    """A destination validated and locked for this process."""

    dest: Path
    shown: str
    lock_path: Path
    lock_fd: int
    mode: str  # "new", "owned", "forced" or "in_place" (lock only)
    previous: frozenset[str]  # files of an earlier optcoord run in dest (forced mode)


_claims: dict[Path, _Claim] = {}


def claim_output(destination: str | Path, *, force: bool = False) -> None:
    """Validate and lock an output directory before computing (see the module docstring).

    Raises
    ------
    OutputError
        Naming the user's path: an empty path, an existing file, a directory that cannot be
        created or written, another run holding the lock, or (without ``force``) a directory
        with files optcoord did not write.
    """
    _claim(destination, force=force, explicit=True)


def lock_output(destination: str | Path) -> Path:
    """Take the lock of a directory a command writes in place (a campaign's folder, which it
    fills part by part and resumes), without inspecting its contents; returns its absolute path.

    Raises
    ------
    OutputError
        For an empty path, an existing file, a folder that cannot be created, or another run
        holding the lock (refused at once, as :func:`claim_output` refuses).
    """
    shown = str(destination)
    dest = _absolute(destination)
    if dest not in _claims:
        lock_path, fd = _lock_beside(dest, shown)
        _claims[dest] = _Claim(dest, shown, lock_path, fd, "in_place", frozenset())
    return dest


def release_outputs() -> None:
    """Release every claim of this process (the command line does so on exit)."""
    for claim in list(_claims.values()):
        _release(claim)


def _absolute(destination: str | Path) -> Path:
    if not str(destination).strip():
        raise OutputError("--out: expected a directory path, got an empty string")
    return Path(os.path.abspath(Path(destination).expanduser()))


def _lock_beside(dest: Path, shown: str) -> tuple[Path, int]:
    """Check ``dest`` can be a directory, create its folder, and lock ``.NAME.optcoord-lock``."""
    if dest.exists() and not dest.is_dir():
        raise OutputError(f"{shown}: exists and is not a directory; give a directory for --out")
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{shown}: cannot create its folder ({exc.strerror or exc})") from None
    lock_path = dest.parent / f".{dest.name}.optcoord-lock"
    return lock_path, _lock(lock_path, shown)


def _claim(destination: str | Path, *, force: bool, explicit: bool) -> tuple[_Claim, bool]:
    shown = str(destination)
    dest = _absolute(destination)
    if dest in _claims:
        return _claims[dest], False
    lock_path, fd = _lock_beside(dest, shown)
    try:
        mode, previous = _inspect(dest, shown, force)
    except BaseException:
        _unlock(lock_path, fd)
        raise
    claim = _Claim(dest, shown, lock_path, fd, mode, previous)
    _claims[dest] = claim
    return claim, not explicit


def _lock(path: Path, shown: str) -> int:
    """An exclusive lock on ``path`` (created), or OutputError if another process holds it.

    The lock file is removed on release; a lock taken on a file that was removed meanwhile is
    retried, so two processes never both believe they hold it.
    """
    while True:
        try:
            # O_NOFOLLOW: a symlink planted at the lock's name is refused, never followed
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise OutputError(
                f"{shown}: cannot write in its folder ({exc.strerror or exc})"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(
                f"{shown}: another optcoord run is writing this directory; wait for it to finish "
                "or choose another --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the holder removed the file between our open and our lock


def _unlock(path: Path, fd: int) -> None:
    with suppress(FileNotFoundError):
        path.unlink()
    os.close(fd)


def _release(claim: _Claim) -> None:
    _claims.pop(claim.dest, None)
    _unlock(claim.lock_path, claim.lock_fd)


def _files(root: Path) -> list[str]:
    """Relative paths of the files (and links) under ``root``, sorted."""
    return sorted(
        str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() or p.is_symlink()
    )


def _manifest_files(directory: Path) -> frozenset[str] | None:
    """The files the manifest of ``directory`` names, or None without a readable manifest."""
    try:
        data = read_json(directory / MANIFEST)
        files = data["files"]
    except (SpecError, KeyError, TypeError):
        return None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return frozenset(files)


def _inspect(dest: Path, shown: str, force: bool) -> tuple[str, frozenset[str]]:
    if not dest.exists():
        return "new", frozenset()
    present = [f for f in _files(dest) if f != MANIFEST]
    ours = _manifest_files(dest)
    if not present and ours is None:
        return "new", frozenset()
    theirs = [f for f in present if ours is None or f not in ours]
    if not theirs:
        return "owned", ours or frozenset()
    if not force:
        sample = ", ".join(theirs[:3]) + (f" and {len(theirs) - 3} more" if len(theirs) > 3 else "")
        raise OutputError(
            f"{shown}: exists and holds files optcoord did not write ({sample}); choose another "
            "--out, or add --force to write beside them (they are kept)"
        )
    return "forced", ours or frozenset()


@contextmanager
def staged_directory(destination: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a staging directory whose files land in ``destination`` only on success.

    ``destination`` is claimed first if the caller has not done so (:func:`claim_output`;
    ``force`` as there).  If the block raises, or a signal was received, the staging directory
    is removed and ``destination`` is unchanged.
    """
    claim, own = _claim(destination, force=force, explicit=False)
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{claim.dest.name}.stage-", dir=claim.dest.parent))
    except OSError as exc:
        if own:
            _release(claim)
        raise OutputError(f"{claim.shown}: cannot write in its folder ({exc.strerror})") from None
    umask = os.umask(0)
    os.umask(umask)
    stage.chmod(0o777 & ~umask)  # mkdtemp makes 0700; the result should be an ordinary folder
    try:
        try:
            yield stage
            written = _files(stage)
            (stage / MANIFEST).write_text(
                json.dumps({"written_by": f"optcoord {__version__}", "files": written}, indent=2)
            )
        except OSError as exc:  # disk full, a file size limit: the staged files are incomplete
            raise OutputError(
                f"{claim.shown}: cannot write the result ({exc.strerror or exc}); nothing was "
                "written"
            ) from None
        # a signal a native solver swallowed still cancels the commit; one after it is ignored
        with committing():
            _commit(claim, stage, written)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if own:
            _release(claim)


def _commit(claim: _Claim, stage: Path, written: list[str]) -> None:
    dest = claim.dest
    if claim.mode == "new":
        try:
            stage.rename(dest)  # onto an absent or empty directory
        except OSError as exc:
            raise OutputError(
                f"{claim.shown}: something else wrote into it during the run ({exc.strerror}); "
                "nothing was written"
            ) from None
        claim.mode, claim.previous = "owned", frozenset(written)
    elif claim.mode == "owned":
        _exchange(stage, dest)  # stage now holds the previous run; removed by the caller
        claim.previous = frozenset(written)
    else:
        _merge(claim, stage, written)


def _merge(claim: _Claim, stage: Path, written: list[str]) -> None:
    """``--force`` into a directory with files optcoord did not write: they are kept."""
    dest = claim.dest
    for rel in written:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if (target.exists() or target.is_symlink()) and rel not in claim.previous:
            target.rename(_backup_name(target))  # the user's file, kept
        os.replace(stage / rel, target)
    for rel in claim.previous - set(written):  # optcoord's own files of an earlier run
        with suppress(FileNotFoundError):
            (dest / rel).unlink()
    os.replace(stage / MANIFEST, dest / MANIFEST)
    claim.previous = frozenset(written)


def _backup_name(path: Path) -> Path:
    n = 1
    while (candidate := path.with_name(f"{path.name}.~{n}~")).exists():
        n += 1
    return candidate


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> None:
    """Swap the names ``a`` and ``b`` atomically where the kernel can (Linux renameat2)."""
    libc_name = ctypes.util.find_library("c")
    renameat2: Any = None
    if libc_name:
        with suppress(OSError, AttributeError):
            renameat2 = ctypes.CDLL(libc_name, use_errno=True).renameat2
    if renameat2 is not None:
        result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
        if result == 0:
            return
        if ctypes.get_errno() not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
            error = ctypes.get_errno()
            raise OutputError(f"{b}: cannot replace the previous result ({os.strerror(error)})")
    old = b.with_name(f".{b.name}.previous-{os.getpid()}")
    b.rename(old)
    a.rename(b)
    old.rename(a)


def write_files(contents: Mapping[Path, bytes], *, result: bool = True) -> None:
    """Write each file whole or not at all: into a fresh temporary file beside it (``mkstemp``:
    O_EXCL, a name nothing could have planted), then renamed over it, all renames together.

    With ``result`` (the command's output) the renames are the commit of
    :func:`~optcoord.interrupts.committing`: a signal received before cancels them, one after
    is ignored.

    Raises
    ------
    OutputError
        Naming the file that could not be written (disk full, read-only, too large) - nothing
        was renamed into place then.
    """
    temps: dict[Path, str] = {}
    try:
        for target, data in contents.items():
            try:
                fd, temp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
                temps[target] = temp
                with os.fdopen(fd, "wb") as handle:
                    handle.write(data)
            except OSError as exc:
                raise OutputError(
                    f"{target}: cannot write it ({exc.strerror or exc}); nothing was written"
                ) from None
        with committing() if result else nullcontext():
            for target, temp in temps.items():
                os.replace(temp, target)
    finally:
        for temp in temps.values():
            with suppress(FileNotFoundError):
                os.unlink(temp)


def write_json(path: Path, data: Any, *, null_non_finite: bool = False) -> None:
    """Write ``data`` as strict, indented JSON (numpy values converted; a non-finite number as
    its string, or with ``null_non_finite`` as ``null``)."""
    plain = to_jsonable(data, null_non_finite=null_non_finite)
    path.write_text(json.dumps(plain, indent=2, allow_nan=False) + "\n")
