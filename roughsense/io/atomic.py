"""Atomic file writes: a half-written output never replaces a good one, and what is written
honours the umask (``tempfile.mkstemp`` creates mode 0600; the final file gets ``0666 & ~umask``
like any file ``open()`` creates). Every file and folder put in place is noted
(:func:`written_since`: what a command stopped by a signal says it wrote), and a write that
fails on a full disk or an unwritable folder names the target (:func:`write_error`)."""

from __future__ import annotations

import collections
import contextlib
import errno
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

#: what was put in place by this process: (its number, path) of the last 1000, and how many in all
_WRITTEN: collections.deque[tuple[int, Path]] = collections.deque(maxlen=1000)
_N_WRITTEN = [0]


def _note_written(path: Path) -> None:
    _WRITTEN.append((_N_WRITTEN[0], path))
    _N_WRITTEN[0] += 1


def written_mark() -> int:
    """How many files and folders this process has put in place so far (for :func:`written_since`)."""
    return _N_WRITTEN[0]


def written_since(mark: int = 0) -> list[Path]:
    """The files and folders put in place (atomically) since :func:`written_mark` returned ``mark``,
    in order (at most the last 1000): what a command stopped by a signal says it wrote."""
    return [p for i, p in _WRITTEN if i >= mark]


#: errors of a write that the user fixes by freeing space or choosing another folder
WRITE_ERRNOS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for the file system",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "not permitted (an immutable folder?)",
    errno.EEXIST: "a file of that name exists where a folder is needed",
    errno.ENOTDIR: "a file stands where a folder is needed on that path",
    errno.EISDIR: "it is a folder, a file is needed there",
}
#: of those, the ones about the path (not the disk or its permissions)
PATH_ERRNOS = (errno.EEXIST, errno.ENOTDIR, errno.EISDIR)


def write_error(
    e: OSError, output: str | os.PathLike | None = None, written: Sequence[Path] = ()
) -> str | None:
    """The one-line message of a write that failed because the disk is full or the folder cannot
    be written (:data:`WRITE_ERRNOS`), naming the file and its folder (or, when the error names no
    file, the command's ``output``); None for any other error. ``written``: the files the command
    put in place before the failure (each complete), named instead of "unchanged"."""
    what = WRITE_ERRNOS.get(e.errno) if e.errno is not None else None
    if what is None:
        return None
    if e.errno in PATH_ERRNOS:  # a file where a folder is expected, or the other way round
        name = f" {unstaged(e.filename)}" if e.filename else f" in {output}" if output is not None else ""
        return f"cannot write{name}: {what} (choose another output with -o)"
    full = e.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
    hint = (
        "free space, or choose another output folder with -o"
        if full
        else "choose another output folder with -o"
    )
    done = [Path(p) for p in written if Path(p).exists()]
    if done:  # files put in place before the failure: complete, and the others as they were
        names = ", ".join(p.name for p in done[:4]) + (", ..." if len(done) > 4 else "")
        kept = f"written before it, each complete: {len(done)} file(s) ({names}); the others unchanged"
    if e.filename:  # a file of a staged folder: named as the folder it is for
        target = Path(unstaged(e.filename))
        if not done:
            kept = f"the files already in {target.parent} are unchanged"
        return f"cannot write {target}: {what}; {kept} ({hint})"
    where = f" in {output}" if output is not None else ""
    if not done:
        kept = "the files already there are unchanged"
    return f"cannot write{where}: {what}; {kept} ({hint})"


def unstaged(path: str | os.PathLike) -> Path:
    """``path`` with a staging folder (``.<name>.staging-<pid>-<random>``) read as ``<name>``."""
    parts = [
        m.group(1) if (m := re.match(rf"^\.(.+)\.{STAGING_TAG}-\d+-", part)) else part
        for part in Path(path).parts
    ]
    return Path(*parts) if parts else Path(path)


def check_file_target(path: str | os.PathLike, option: str = "-o") -> Path:
    """``path`` may be written as a file: not an existing folder, no existing file among its
    parents; else a one-line :class:`~roughsense.errors.ArgumentError` naming ``option``."""
    from roughsense.errors import ArgumentError

    p = Path(path)
    if p.is_dir():
        raise ArgumentError(f"{option} {p}: is a folder, expected the name of a file to write")
    for q in p.parents:
        if q.exists():
            if not q.is_dir():
                raise ArgumentError(f"{option} {p}: {q} is an existing file, not a folder")
            break
    return p


def check_folder_target(path: str | os.PathLike, option: str = "-o") -> Path:
    """``path`` may be an output folder (existing or not): not an existing file, no existing file
    among its parents; else a one-line :class:`~roughsense.errors.ArgumentError` naming ``option``."""
    from roughsense.errors import ArgumentError

    p = Path(path)
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                what = "is an existing file" if q == p else f"is under {q}, an existing file"
                raise ArgumentError(f"{option} {p}: {what}, expected a folder for the outputs")
            break
    return p


def current_umask() -> int:
    """The process umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def honour_umask(path: str | os.PathLike, directory: bool = False) -> None:
    """Give ``path`` the mode a plain ``open()`` / ``mkdir()`` would have: ``0666`` (files) or
    ``0777`` (folders) without the umask's bits."""
    os.chmod(path, (0o777 if directory else 0o666) & ~current_umask())


TEMP_TAG = "tmp"  #: ``.<stem>.tmp-<pid>-<random><suffix>``: a file being written
_TEMP_RE = re.compile(rf"^\..*\.{TEMP_TAG}-(\d+)-")
_CLEANED: set[Path] = set()


def clean_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of :func:`atomic_path` that killed processes left in ``folder``
    (those of processes still alive are kept); once per folder and process. Returns them."""
    d = Path(folder)
    key = d.resolve() if d.is_dir() else d
    if key in _CLEANED or not d.is_dir():
        return []
    _CLEANED.add(key)
    removed = []
    for f in d.iterdir():
        m = _TEMP_RE.match(f.name)
        if m and not _alive(int(m.group(1))) and f.is_file():
            with contextlib.suppress(OSError):
                f.unlink()
                removed.append(f)
    return removed


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    ``suffix`` keeps the extension writers dispatch on (Open3D, numpy): default the target's.
    On an exception the temporary file is removed and ``path`` is left as it was. The final file's
    mode follows the umask. The temporary name ``.<stem>.tmp-<pid>-<random><suffix>`` says whose it
    is: those of killed processes are removed by the next write into the folder
    (:func:`clean_stale_temps`).
    """
    p = check_file_target(path, "output")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        clean_stale_temps(p.parent)
        fd, tmp = tempfile.mkstemp(
            dir=p.parent,
            prefix=f".{p.stem}.{TEMP_TAG}-{os.getpid()}-",
            suffix=suffix if suffix is not None else p.suffix,
        )
    except OSError as e:  # the folder cannot be created or written: name the file meant
        raise _named(e, p, always=True) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            honour_umask(tmp_path)
        os.replace(tmp_path, p)
        _note_written(p)
    except OSError as e:  # a full disk: name the file meant (a writer's own error has no name)
        named = _named(e, p)
        if named is e:
            raise
        raise named from e
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _named(e: OSError, path: Path, always: bool = False) -> OSError:
    """``e`` naming ``path`` when it names no file (a write to an open file on a full disk), or
    ``always`` (not the temporary file's name)."""
    if (always or e.filename is None) and e.errno is not None:
        return type(e)(e.errno, e.strerror or os.strerror(e.errno), str(path))
    return e


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write a text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write a binary file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


# -- folders staged whole ------------------------------------------------------------------------
STAGING_TAG = "staging"  #: ``.<name>.staging-<pid>-<random>``: a folder being written
REPLACED_TAG = "replaced"  #: ``.<name>.replaced-<pid>-<random>``: the old folder during the swap


def _hidden(target: Path, tag: str) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(target.name)}\.{tag}-(\d+)-")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def clean_stale(target: str | os.PathLike) -> list[Path]:
    """Remove the hidden staging folders a killed writer of ``target`` left beside it (those of
    processes still alive are kept). A swap killed between its two renames left the old folder
    under its hidden name and no ``target``: it is put back. Returns what was removed."""
    t = Path(target)
    if not t.parent.is_dir():
        return []
    removed: list[Path] = []
    stage_re, old_re = _hidden(t, STAGING_TAG), _hidden(t, REPLACED_TAG)
    for sib in sorted(t.parent.iterdir()):
        m = stage_re.match(sib.name) or old_re.match(sib.name)
        if not m or _alive(int(m.group(1))):
            continue
        if old_re.match(sib.name) and not t.exists() and not t.is_symlink():
            os.rename(sib, t)  # the previous complete folder, back in place
            continue
        shutil.rmtree(sib, ignore_errors=True)
        removed.append(sib)
    return removed


def make_staging(target: str | os.PathLike) -> Path:
    """A new hidden staging folder beside ``target`` (stale ones cleaned first)."""
    t = Path(target)
    t.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(t)
    return Path(tempfile.mkdtemp(dir=t.parent, prefix=f".{t.name}.{STAGING_TAG}-{os.getpid()}-"))


def commit_folder(stage: str | os.PathLike, target: str | os.PathLike) -> Path:
    """Put the finished ``stage`` folder in place of ``target``: an empty or absent ``target`` is
    replaced by one rename; an existing one is renamed aside, the stage renamed in and only then
    the old one removed (if the second rename fails the old one is put back). The folder's mode
    follows the umask."""
    s, t = Path(stage), Path(target)
    honour_umask(s, directory=True)
    if t.is_dir() and not t.is_symlink() and not any(t.iterdir()):
        t.rmdir()
    if not t.exists() and not t.is_symlink():
        os.rename(s, t)
        _note_written(t)
        return t
    old = Path(tempfile.mkdtemp(dir=t.parent, prefix=f".{t.name}.{REPLACED_TAG}-{os.getpid()}-"))
    os.rmdir(old)
    os.rename(t, old)
    try:
        os.rename(s, t)
    except BaseException:
        os.rename(old, t)
        raise
    shutil.rmtree(old, ignore_errors=True)
    _note_written(t)
    return t


@contextmanager
def staged_folder(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a hidden staging folder beside ``target``; on success it replaces ``target`` whole
    (:func:`commit_folder`), on an exception it is removed and ``target`` is left as it was."""
    stage = make_staging(target)
    try:
        yield stage
        commit_folder(stage, target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:  # a file system without hard links
        shutil.copy2(src, dst)


@contextmanager
def restaged(target: str | os.PathLike) -> Iterator[Path]:
    """Add to (or change) a finished folder as a whole: yield a staging folder holding ``target``'s
    files (hard links, so no copy of the data), to write the new files into; on success it replaces
    ``target`` (:func:`commit_folder`), on an exception it is removed and ``target`` is left as it
    was. Files are replaced in the stage by new ones (atomic writes), never written through the
    links, so ``target`` does not change until the swap."""
    t = Path(target)
    with staged_folder(t) as stage:
        if t.is_dir():
            shutil.copytree(t, stage, copy_function=_link_or_copy, dirs_exist_ok=True)
        yield stage
