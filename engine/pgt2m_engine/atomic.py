"""Write files so that a reader never sees half of one: temporary name, then rename.

A temporary is ``.<name>.<pid>-<8 random characters><suffix>`` beside its target: the writing
process's id in the name lets :func:`remove_stale_temporaries` remove only what a killed process
left, never the in-flight file of another process writing the same folder.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Iterator


def _user_error(exc: OSError, temporaries: Mapping[Path, Path]) -> OSError:
    """``exc`` naming the user's path where it names one of the ``temporaries`` (temporary ->
    target), so an error never shows a name the user did not give."""
    if exc.filename is not None and Path(exc.filename) in temporaries:
        return OSError(exc.errno, exc.strerror, str(temporaries[Path(exc.filename)]))
    return exc


def _temporary(path: Path, suffix: str | None) -> Path:
    """A new empty temporary file beside ``path`` (its folder made if missing); a folder at
    ``path`` is refused now, since the rename onto it would fail after other outputs landed."""
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}-", suffix=suffix or path.suffix or ".tmp",
                                   dir=path.parent)
    except OSError as exc:  # name the user's path, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    os.close(fd)
    return Path(tmp)


def _commit(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the mode a plain open() would (mkstemp makes 0600) and rename it onto ``path``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_outputs(paths: Mapping[str, str | os.PathLike | None], suffixes: Mapping[str, str] | None = None
                   ) -> Iterator[dict[str, Path]]:
    """All of a command's outputs or none: yield a temporary path per named output (None entries
    are left out), made before anything is computed, so an output that cannot be created fails
    first; when the block succeeds every temporary is renamed onto its target, else all are
    removed and every target is left as it was. ``suffixes`` keeps an extension some writers
    insist on (``np.savez`` appends ``.npz``)."""
    targets = {k: Path(p) for k, p in paths.items() if p is not None}
    made: dict[str, Path] = {}
    try:
        for key, path in targets.items():
            made[key] = _temporary(path, (suffixes or {}).get(key))
        back = {tmp: targets[key] for key, tmp in made.items()}
        try:
            yield dict(made)
            for key, tmp in made.items():
                _commit(tmp, targets[key])
        except OSError as exc:
            raise _user_error(exc, back) from None
    finally:
        for tmp in made.values():
            if tmp.exists():
                tmp.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was.
    ``suffix`` keeps an extension some writers insist on (``np.savez`` appends ``.npz``).
    """
    with atomic_outputs({"out": path}, {"out": suffix} if suffix else None) as tmp:
        yield tmp["out"]


def _alive(pid: int) -> bool:
    """Whether process ``pid`` may still be writing (where that cannot be told: yes)."""
    if pid == os.getpid() or os.name != "posix":  # on Windows os.kill would end the process
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike, suffix: str | None = None) -> int:
    """Delete temporary files :func:`atomic_path` left beside ``path`` when a process writing it
    was killed: only those whose writer is gone (another live process's are in flight). Returns
    how many."""
    path = Path(path)
    # without a pid: named by an engine before pids were in the names, so never in flight now
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(?:(\d+)-)?[a-z0-9_]{{8}}{re.escape(suffix or path.suffix or '.tmp')}")
    removed = 0
    for p in path.parent.glob(f".{glob.escape(path.name)}.*"):
        m = pattern.fullmatch(p.name)
        if m and not (m.group(1) and _alive(int(m.group(1)))) and p.is_file():
            p.unlink(missing_ok=True)
            removed += 1
    return removed


def write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically write a UTF-8 text file."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Atomically write a binary file."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
