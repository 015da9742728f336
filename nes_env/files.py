"""Writing outputs without losing anything: checked first, written whole, never clobbered.

Every output the project writes goes through here:

- :func:`check_output` before a long computation: the folder exists (or can be made) and
  is writable, the path is not a folder, and an existing file is only accepted with
  ``overwrite`` — so a bad path fails in a second, not after an hour;
- :func:`atomic_output` / :func:`write_text`: the content goes to a temporary file in the
  same folder, which is moved into place only once complete, so a full disk or an
  interrupt never leaves a truncated file; without ``overwrite`` the move is a hard link,
  which fails if a file appeared at the path meanwhile (nothing is replaced silently).
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

from .params import ParameterError

__all__ = ["OutputError", "OutputExistsError", "atomic_output", "check_output",
           "check_output_folder", "write_text"]


class OutputError(ParameterError):
    """An output path that cannot be written; ``name`` is the option or argument."""

    def __init__(self, name: str, path: object, valid: str):
        super().__init__(name, str(path), valid)


class OutputExistsError(OutputError, FileExistsError):
    """The output path exists and replacing it was not asked for."""


def check_output(path: str | Path, *, overwrite: bool = False, name: str = "path",
                 suffix: str | tuple[str, ...] | None = None) -> Path:
    """The output path, or OutputError naming ``name`` unless it can be written: its folder
    exists or can be created, is writable, the path is not a folder, it ends in ``suffix``
    (one of them, for a tuple) and it does not exist yet (unless ``overwrite``)."""
    p = Path(path)
    suffixes = (suffix,) if isinstance(suffix, str) else suffix
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise OutputError(name, path, "a file name ending in " + " or ".join(suffixes))
    if p.is_dir():
        raise OutputError(name, path, "a file path, not a folder")
    if p.exists() and not overwrite:
        raise OutputExistsError(name, path, "a path that does not exist yet (pass "
                                            "--overwrite / overwrite=True to replace it)")
    folder = _existing_ancestor(p.parent)
    if not folder.is_dir():
        raise OutputError(name, path, f"a path in a folder ({folder} is a file)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".nes_env-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(name, path, f"a writable location ({folder}: "
                                      f"{err.strerror or err})") from None
    return p


def check_output_folder(path: str | Path, *, overwrite: bool = False,
                        name: str = "path") -> Path:
    """An output folder, or OutputError naming ``name`` unless files can be written into
    it: not a file, under a folder (not a file), writable, and new or empty (unless
    ``overwrite``). Made if it does not exist."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(name, path, "a folder path (this is a file)")
    if p.is_dir() and any(p.iterdir()) and not overwrite:
        raise OutputExistsError(name, path, "an empty or new folder (or --overwrite)")
    folder = _existing_ancestor(p)
    if not folder.is_dir():
        raise OutputError(name, path, f"a path in a folder ({folder} is a file)")
    check_output(folder / ".nes_env-probe", overwrite=True, name=name)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(name, path, f"a folder that can be made ({err.strerror or err})"
                          ) from None
    return p


def _existing_ancestor(folder: Path) -> Path:
    folder = folder if str(folder) else Path(".")
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


@contextlib.contextmanager
def atomic_output(path: str | Path, *, overwrite: bool = False,
                  name: str = "path") -> Iterator[Path]:
    """A temporary path to write the output to; moved to ``path`` when the block ends
    without an error (deleted otherwise). Without ``overwrite``, a file that appeared at
    ``path`` meanwhile is kept and OutputError raised."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(name, path, f"a path whose folder can be made ({err.strerror})") \
            from None
    # os.open with 0o666 (not mkstemp's 0o600): the output gets the user's usual permissions
    tmp_path = p.parent / f".{p.name}.{uuid.uuid4().hex[:12]}.part{p.suffix}"  # same suffix
    os.close(os.open(tmp_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        yield tmp_path
        if overwrite:
            os.replace(tmp_path, p)
        else:
            try:
                os.link(tmp_path, p)  # fails if something is there: nothing is clobbered
            except FileExistsError:
                raise OutputExistsError(name, path, "a path that does not exist yet (pass "
                                                    "--overwrite / overwrite=True to replace "
                                                    "it)") from None
            except OSError as err:
                if err.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP):
                    raise
                if p.exists():  # no hard links here (some filesystems): check, then move
                    raise OutputExistsError(name, path, "a path that does not exist yet") \
                        from None
                os.replace(tmp_path, p)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


def write_text(path: str | Path, text: str, *, overwrite: bool = False,
               name: str = "path") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, overwrite=overwrite, name=name) as tmp:
        tmp.write_text(text)
    return Path(path)
