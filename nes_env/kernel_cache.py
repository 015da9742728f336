"""Where numba caches the compiled kernels: a folder keyed by the package's own sources.

numba keys a cached kernel on the file that defines it, but a kernel inlines functions and
reads layouts from other files (the step kernel inlines ``dynamics.accelerations``; the
offsets come from ``layout``): after an edit there, numba would keep serving the old
machine code. Keying the folder on a digest of every source file of the package makes any
edit start a fresh cache. Imported first by ``nes_env/__init__.py``, before any kernel is
defined. The folder sits under ``NUMBA_CACHE_DIR`` if set, else the user's cache folder
(``$XDG_CACHE_HOME`` or ``~/.cache``), else the temporary folder.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["cache_dir", "configure", "sources_digest"]

PACKAGE = Path(__file__).resolve().parent


def sources_digest(root: Path = PACKAGE) -> str:
    """A digest of every ``.py`` file under ``root`` (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-")
        probe.close()
        return True
    except OSError:
        return False


def cache_dir(digest: str | None = None) -> Path:
    """The cache folder of these sources (made if it can be)."""
    digest = digest or sources_digest()
    user = os.environ.get("NUMBA_CACHE_DIR")
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    bases = ([Path(user)] if user else []) + [Path(xdg) / "nes_env",
                                               Path(tempfile.gettempdir()) / "nes_env"]
    for base in bases:
        folder = base / f"kernels-{digest}"
        if _writable(folder):
            return folder
    return bases[-1] / f"kernels-{digest}"


def configure() -> Path:
    """Point numba's cache at :func:`cache_dir` (before any kernel is defined)."""
    import numba

    folder = cache_dir()
    numba.config.CACHE_DIR = str(folder)
    return folder
