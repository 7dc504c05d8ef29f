"""Writing outputs safely: atomic files, checked output folders, and ownership of what was written.

Every command writes through :func:`write_atomic` (temp name in the same folder, then rename), so a
killed or failing run leaves either the old file or the new one, never a cut one. Folders a write
creates are removed again if the command fails (:class:`Outputs`). A folder that holds files is
only written into when it carries the marker of the command that owns it (or with ``--force``),
and then only the files that marker lists are replaced or removed. A command's set of outputs
replaces its folder whole (:class:`Staged`): a kill leaves the previous set or the new one.
"""
from __future__ import annotations

import errno
import json
import math
import os
import re
import secrets
import shutil
import stat
import tempfile
from pathlib import Path


class OutputError(ValueError):
    """An output path that must not be written (one line, naming the path and the reason)."""


def out_dir(value, option: str = "--out") -> Path:
    """``value`` as an output folder: refused when empty, or an existing non-folder."""
    if value is None or str(value).strip() == "":
        raise OutputError(f"{option} must name a folder (got an empty path)")
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path} exists and is not a folder")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"{option} {path}: {parent} is not a folder")
    return path


def check_writable(folder: Path, option: str = "--out") -> None:
    """Fail early (before long work) when ``folder`` cannot be created or written: a temporary
    folder is made and removed in its nearest existing ancestor."""
    folder = Path(folder).absolute()
    base = folder if folder.is_dir() else next(p for p in folder.parents if p.exists())
    try:
        Path(tempfile.mkdtemp(prefix=".ftsmc-probe-", dir=base)).rmdir()
    except OSError as e:
        raise OutputError(f"{option} {folder}: cannot write there ({e.strerror or type(e).__name__})") from None


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class Outputs:
    """Folders created for one command's outputs; on failure (``with`` exits by an exception)
    every folder it created that is still empty is removed again."""

    def __init__(self):
        self.created: list[Path] = []

    def mkdir(self, path: Path) -> Path:
        path = Path(path)
        missing = [p for p in [path, *path.parents] if not p.exists()]
        path.mkdir(parents=True, exist_ok=True)
        self.created.extend(sorted(missing, key=lambda p: len(p.parts)))
        return path

    def write(self, path: Path, data: bytes | str) -> Path:
        self.mkdir(Path(path).parent)
        write_atomic(path, data)
        return Path(path)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            for d in sorted(self.created, key=lambda p: -len(p.parts)):
                try:
                    d.rmdir()            # only if empty
                except OSError:
                    pass
        return False


def owned_files(folder: Path, marker: str, force: bool, option: str = "--out") -> set[str]:
    """Files a previous run recorded in ``folder/marker`` (relative paths). A folder that exists,
    is not empty and has no marker is refused unless ``force`` (then nothing is owned)."""
    folder = Path(folder)
    mark = folder / marker
    if mark.is_file():
        try:
            listed = json.loads(mark.read_text())["files"]
            return {str(e) for e in listed if not Path(e).is_absolute() and ".." not in Path(e).parts}
        except (ValueError, KeyError, TypeError):
            raise OutputError(f"{option} {folder}: {marker} is corrupt; remove it or use --force") from None
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise OutputError(f"{option} {folder} is not empty and has no {marker} (not written by this command); "
                          f"choose an empty folder or pass --force to write into it")
    return set()


class Staged:
    """The outputs of one command, replacing the folder ``folder`` whole.

    They are written under a hidden staging folder beside the folder (symbolic links resolved,
    so on its filesystem; a mount point or the current folder is refused before any work). When
    the ``with`` block succeeds the staging folder receives every file of the folder this run
    does not replace or remove (hard links: files the command did not write stay as they are),
    then takes the folder's place in one atomic exchange (Linux ``renameat2``). A kill at any
    point leaves the previous outputs whole or the new ones whole. Files the previous run listed
    in ``marker`` and this run no longer produces are dropped; a file it did not list is never
    replaced (unless ``force``). On failure nothing in the folder changes and created folders
    are removed."""

    def __init__(self, folder, marker: str, force: bool = False, meta: dict | None = None,
                 option: str = "--out", body=None):
        self.folder = out_dir(folder, option)
        self.body = body or (lambda produced: {**self.meta, "files": produced})   # the marker's content
        self.real = Path(os.path.realpath(self.folder))        # a symlinked --out: its target
        self.marker, self.meta, self.force, self.option = marker, dict(meta or {}), force, option
        if self.real.parent.is_dir():
            _remove_orphans(self.real.parent, self.real)
        self.owned = owned_files(self.real, marker, force, option)
        self._made = Outputs()
        self.root: Path | None = None

    def path(self, rel: str) -> Path:
        """Where to write output ``rel`` now (its parent folder exists)."""
        p = self.root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write(self, rel: str, data: bytes | str) -> None:
        p = self.path(rel)
        p.write_bytes(data.encode() if isinstance(data, str) else data)

    def _refuse(self, why: str) -> OutputError:
        return OutputError(f"{self.option} {self.folder}: {why}")

    def __enter__(self):
        real, cwd = self.real, Path.cwd().resolve()
        if cwd == real or real in cwd.parents:
            raise self._refuse("is the current folder or holds it, and outputs replace the folder whole; "
                               f"run from elsewhere or name a subfolder")
        if real.is_dir() and os.path.ismount(real):
            raise self._refuse("is a mount point, and outputs replace the folder whole; name a folder inside it")
        try:
            self._made.mkdir(real.parent)
            self.root = real.parent / f".{real.name}.{os.getpid()}.{secrets.token_hex(4)}.staging"
            os.mkdir(self.root)                        # 0o777 less the umask, like any new folder
            if real.is_dir():
                if self.root.stat().st_dev != real.stat().st_dev:
                    raise OSError(errno.EXDEV, "the folder beside it is on another filesystem")
        except OSError as e:
            self._cleanup(OSError)
            raise self._refuse(f"cannot write there ({e.strerror or type(e).__name__})") from None
        return self

    def _commit(self) -> None:
        produced = sorted(str(p.relative_to(self.root)) for p in self.root.rglob("*") if not p.is_dir())
        if self.real.is_dir():
            why = _carry(self.real, self.root, produced, self.owned | {self.marker}, self.force)
            if why:
                raise self._refuse(why)
        write_atomic(self.root / self.marker, json.dumps(self.body(produced), indent=1, sort_keys=True) + "\n")
        if self.real.is_dir():
            os.chmod(self.root, stat.S_IMODE(self.real.stat().st_mode))
            _exchange(self.root, self.real)            # self.root now holds the previous folder
        else:
            self._made.mkdir(self.real.parent)
            os.rename(self.root, self.real)

    def _cleanup(self, exc_type) -> None:
        if self.root is not None:
            shutil.rmtree(self.root, ignore_errors=True)
        self._made.__exit__(exc_type, None, None)

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self._commit()
        except BaseException:
            exc_type = exc_type or RuntimeError
            raise
        finally:
            self._cleanup(exc_type)
        return False


def _carry(folder: Path, root: Path, produced: list[str], dropped: set[str], force: bool) -> str | None:
    """Hard-link into ``root`` every entry of ``folder`` that this run neither replaces (its
    ``produced`` files and their folders) nor drops (the previous run's outputs), folders with
    their modes and times; returns why the folder cannot be replaced (an entry it would replace
    without owning it, unless ``force``; a mount point inside it), else None. An unreadable
    folder inside it raises (it could not be carried)."""
    files_ = set(produced)
    parents = {str(d) for rel in produced for d in Path(rel).parents if str(d) != "."}
    dev, touched = folder.stat().st_dev, set()

    def fail(e):
        raise e
    for top, dirs, names in os.walk(folder, onerror=fail):
        rel_top = Path(top).relative_to(folder)
        if os.stat(top).st_dev != dev:
            return f"{rel_top} is a mount point inside it, and outputs replace the folder whole"
        links = [d for d in dirs if os.path.islink(os.path.join(top, d))]
        for d in [d for d in dirs if d not in links and str(rel_top / d) in files_]:
            if not force:
                return f"{rel_top / d} exists and was not written by this command; remove it or pass --force"
            dirs.remove(d)                              # a folder where this run writes a file
        for name in names + links:
            rel = str(rel_top / name)
            if rel in dropped:
                continue
            if rel in files_ or rel in parents:
                if not force:
                    return f"{rel} exists and was not written by this command; remove it or pass --force"
                continue
            target = root / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            touched.update(str(d) for d in Path(rel).parents)
            try:
                os.link(folder / rel, target, follow_symlinks=False)
            except OSError:                             # e.g. not ours to link (protected_hardlinks)
                shutil.copy2(folder / rel, target, follow_symlinks=False)
        dirs[:] = [d for d in dirs if d not in links]
        if not names and not dirs and not links:
            (root / rel_top).mkdir(parents=True, exist_ok=True)       # an empty folder of the user's
            touched.update([str(rel_top), *(str(d) for d in rel_top.parents)])
    for rel in sorted(touched - {"."}, key=lambda r: -len(Path(r).parts)):
        shutil.copystat(folder / rel, root / rel)      # the user's folders keep their modes
    return None


_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> None:
    """Swap the folders ``a`` and ``b`` in one step (renameat2 RENAME_EXCHANGE). Where the system
    or filesystem has no exchange, ``b`` is renamed aside first (a kill in between leaves ``b``
    missing and its previous content whole beside it, restored by the next run)."""
    import ctypes
    fn = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if fn is not None:
        at_fdcwd = -100
        if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
            raise OSError(err, os.strerror(err), str(b))
    aside = b.parent / f".{b.name}.{os.getpid()}.previous"
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


def _remove_orphans(parent: Path, folder: Path) -> None:
    """Staging folders of runs that were killed (their process is gone) are ours to remove; a
    folder set aside by a killed run (see :func:`_exchange`) goes back if the folder is missing."""
    mine = re.compile(rf"\.{re.escape(folder.name)}\.(\d+)\.(?:\w{{8}}\.staging|previous)")
    for d in sorted(parent.iterdir(), key=lambda p: p.name.endswith(".staging")):
        m = mine.fullmatch(d.name)
        if not m:
            continue
        try:
            os.kill(int(m.group(1)), 0)
        except ProcessLookupError:
            if d.name.endswith(".previous") and not os.path.lexists(folder):
                os.rename(d, folder)
            else:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:                                 # alive, or not ours to ask
            pass


class Lock:
    """An exclusive hold on an existing folder (``flock`` on the folder itself, released when the
    process ends, even by kill -9): a second command on it gets one line, not a race."""

    def __init__(self, folder, what: str):
        self.folder, self.what, self._fd = Path(folder), what, None

    def __enter__(self):
        import fcntl
        if not self.folder.is_dir():
            return self
        self._fd = os.open(self.folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise OutputError(f"{self.folder} is in use by another {self.what} (still running?); wait for it "
                              "to finish") from None
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        return False


class Claim:
    """One command's exclusive hold on an output folder it fills bit by bit and keeps between
    runs (a campaign's chunks, for a resume).

    ``outputs`` are the paths the command may write (a trailing ``/``: a folder and everything in
    it); they are checked and listed in ``marker`` before anything is written, so the folder only
    ever holds the user's files and listed ones, and a listed path that exists without being ours
    is refused up front (unless ``force``). The folder is locked (``flock`` on the folder,
    released when the process ends, even by kill -9): a second command into it is refused. If the
    command fails before :meth:`keep` and the folder held nothing of it before, what it created
    is removed again. ``refuse(previous)``, given the marker's fields of the run before (or {}),
    returns why this run must not go on in that folder (e.g. another campaign's), or None."""

    def __init__(self, folder, marker: str, outputs: list[str], force: bool = False,
                 meta: dict | None = None, option: str = "--out", refuse=None):
        self.folder = out_dir(folder, option)
        self.marker, self.outputs, self.force, self.option = marker, list(outputs), force, option
        self.meta, self.refuse = dict(meta or {}), refuse or (lambda previous: None)
        self._made = Outputs()
        self._fd: int | None = None
        self.kept = False

    def _refuse(self, why: str) -> OutputError:
        return OutputError(f"{self.option} {self.folder}{why}")

    def __enter__(self):
        import fcntl
        owned_files(self.folder, self.marker, self.force, self.option)      # refuse before creating anything
        try:
            self._made.mkdir(self.folder)
            self._fd = os.open(self.folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError as e:
            self._made.__exit__(OSError, None, None)
            raise self._refuse(f": cannot write there ({e.strerror or type(e).__name__})") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._made.created.clear()                  # the other command's folder now
            self._release()
            raise self._refuse(" is in use by another command writing into it (a campaign still running?); "
                               "wait for it to finish or choose another folder") from None
        try:
            if os.stat(self.folder).st_ino != os.fstat(self._fd).st_ino:
                raise self._refuse(" was replaced while it was being claimed; run again")
            self.owned = owned_files(self.folder, self.marker, self.force, self.option)
            self.fresh = not (self.folder / self.marker).exists()
            why = self.refuse({} if self.fresh else json.loads((self.folder / self.marker).read_text()))
            if why:
                raise self._refuse(f" {why}")
            self._before = {rel for rel in self.outputs if os.path.lexists(self.folder / rel.rstrip("/"))}
            for rel in self.outputs:
                if rel in self._before and rel not in self.owned and not self.force:
                    raise self._refuse(f": {rel.rstrip('/')} exists and was not written by this command; "
                                       "remove it or pass --force")
            body = {**self.meta, "files": sorted(self.owned | set(self.outputs))}
            write_atomic(self.folder / self.marker, json.dumps(body, indent=1, sort_keys=True) + "\n")
        except BaseException:
            self._release()
            self._made.__exit__(OSError, None, None)
            raise
        return self

    def path(self, rel: str) -> Path:
        """Where output ``rel`` goes (its folder created); it must be one of ``outputs``."""
        if rel not in self.outputs and not any(o.endswith("/") and rel.startswith(o) for o in self.outputs):
            raise ValueError(f"{rel} is not an output of this command")
        return self._made.mkdir((self.folder / rel).parent) / Path(rel).name

    def write(self, rel: str, data: bytes | str) -> None:
        write_atomic(self.path(rel), data)

    def keep(self) -> None:
        """From now on a failure keeps what was written (e.g. finished chunks to resume from)."""
        self.kept = True

    def _release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)                          # releases the lock
            self._fd = None

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is not None and self.fresh and not self.kept:
                for rel in self.outputs + [self.marker]:
                    p = self.folder / rel.rstrip("/")
                    if rel in self._before:
                        continue
                    if p.is_dir() and not p.is_symlink():
                        shutil.rmtree(p, ignore_errors=True)
                    elif os.path.lexists(p):
                        p.unlink()
                self._made.__exit__(exc_type, None, None)
        finally:
            self._release()
        return False


def json_text(obj) -> str:
    """JSON with every non-finite float written as null (never NaN/Infinity, which JSON lacks)."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(obj), indent=1, allow_nan=False) + "\n"
