"""Writing outputs safely: atomic files, checked output folders, and ownership of what was written.

Every command writes through :func:`write_atomic` (temp name in the same folder, then rename), so a
killed or failing run leaves either the old file or the new one, never a cut one. Folders a write
creates are removed again if the command fails (:class:`Outputs`). A folder that holds files is
only written into when it carries the marker of the command that owns it (or with ``--force``),
and then only the files that marker lists are replaced or removed.
"""
from __future__ import annotations

import json
import math
import os
import shutil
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
    """The outputs of one command: written under a hidden staging folder beside ``folder`` and
    moved into it (one atomic rename per file) only when the ``with`` block succeeds; files the
    previous run listed in ``marker`` and this run no longer produces are removed, and the marker
    is rewritten. On failure nothing in ``folder`` changes and created folders are removed."""

    def __init__(self, folder, marker: str, force: bool = False, meta: dict | None = None,
                 option: str = "--out"):
        self.folder = out_dir(folder, option)
        self.marker, self.meta, self.force, self.option = marker, dict(meta or {}), force, option
        self.owned = owned_files(self.folder, marker, force, option)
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

    def __enter__(self):
        parent = self.folder.absolute().parent
        prefix = f".{self.folder.absolute().name}."
        try:
            self._made.mkdir(parent)
            _remove_orphans(parent, prefix)
            self.root = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}.", suffix=".staging", dir=parent))
        except OSError as e:
            self._made.__exit__(OSError, None, None)
            raise OutputError(f"{self.option} {self.folder}: cannot write there "
                              f"({e.strerror or type(e).__name__})") from None
        return self

    def _commit(self) -> None:
        produced = sorted(str(p.relative_to(self.root)) for p in self.root.rglob("*") if p.is_file())
        foreign = [rel for rel in produced if rel not in self.owned and (self.folder / rel).exists()]
        if foreign and not self.force:
            raise OutputError(f"{self.option} {self.folder}: {foreign[0]} exists and was not written by this "
                              "command; remove it or pass --force")
        self._made.mkdir(self.folder)
        # the marker first lists old and new outputs, so a kill during the renames leaves none unowned
        write_atomic(self.folder / self.marker, json.dumps(
            {**self.meta, "files": sorted(self.owned | set(produced))}, indent=1, sort_keys=True) + "\n")
        for rel in produced:
            target = self.folder / rel
            self._made.mkdir(target.parent)
            os.replace(self.root / rel, target)
        for rel in sorted(self.owned - set(produced)):
            p = self.folder / rel
            if p.is_file():
                p.unlink()
                for d in p.parents:                   # folders emptied by the removal
                    if d == self.folder or any(d.iterdir()):
                        break
                    d.rmdir()
        body = {**self.meta, "files": produced}
        write_atomic(self.folder / self.marker, json.dumps(body, indent=1, sort_keys=True) + "\n")

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self._commit()
        except BaseException:
            exc_type = exc_type or RuntimeError
            raise
        finally:
            shutil.rmtree(self.root, ignore_errors=True)
            self._made.__exit__(exc_type, None, None)
        return False


def _remove_orphans(parent: Path, prefix: str) -> None:
    """Staging folders of runs that were killed (their process is gone): ours to remove."""
    for d in parent.glob(f"{prefix}*.staging"):
        try:
            pid = int(d.name[len(prefix):].split(".")[0])
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (ValueError, PermissionError, OSError):
            pass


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
