"""A command's output files: checked before any work, written under temporary names, renamed
into place together at the end (:class:`_Outputs`); and the JSON and figure writers."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path
from typing import Literal

from .._json import json_default


def _probe_writable(folder: Path) -> str | None:
    """None if a file can be created in the existing ``folder``, else the reason."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".magswim-probe-"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _check_writable(path: str | os.PathLike, option: str, *, folder: bool = True) -> Path:
    """Refuse (ValueError naming ``option``) an output folder (or file) that cannot be written,
    without creating anything."""
    p = Path(path)
    if p.exists():
        if folder and not p.is_dir():
            raise ValueError(f"{option} {str(p)!r} is not a folder")
        if not folder and p.is_dir():
            raise ValueError(f"{option} {str(p)!r} is a folder")
        target = p if p.is_dir() else p.parent
    else:
        target = p.absolute().parent
        while not target.exists() and target != target.parent:
            target = target.parent
        if not target.is_dir():
            raise ValueError(f"{option} {str(p)!r} cannot be created: {str(target)!r} is a file")
    why = _probe_writable(target)
    if why is not None:
        raise ValueError(f"{option} {str(p)!r} cannot be written ({str(target)!r}: {why})")
    return p


class _Outputs:
    """The output files of one command.

    :meth:`path` gives a temporary name (hidden, same folder and suffix) for each output; on a
    clean exit from the ``with`` block all are renamed to their final names, on an error or
    Ctrl-C they are removed, with the folders this command created (if empty). Nothing is
    created before the first :meth:`path`.
    """

    def __init__(self, out_dir: str | os.PathLike, option: str = "--out"):
        self.dir = _check_writable(out_dir, option)
        self._staged: list[tuple[Path, Path]] = []
        self._created: list[Path] = []

    def folder(self) -> Path:
        """The output folder, created (with its missing parents) if need be."""
        if not self.dir.exists():
            d = self.dir
            while not d.exists():
                self._created.append(d)
                d = d.parent
            self.dir.mkdir(parents=True, exist_ok=True)
        return self.dir

    def path(self, name: str) -> Path:
        """The temporary path for output ``name``; write the file there."""
        final = self.folder() / name
        tmp = self.dir / f".{final.stem}.partial-{os.getpid()}-{len(self._staged)}{final.suffix}"
        self._staged.append((tmp, final))
        return tmp

    @property
    def names(self) -> list[str]:
        return [final.name for _, final in self._staged]

    def __enter__(self) -> _Outputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        if exc_type is None:
            self.commit()
        else:
            self.discard()
        return False

    def commit(self) -> None:
        """Rename every output to its final name (Ctrl-C held back meanwhile)."""
        main_thread = threading.current_thread() is threading.main_thread()
        block = main_thread and hasattr(signal, "pthread_sigmask")
        if block:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            for tmp, final in self._staged:
                if tmp.exists():
                    tmp.replace(final)
        finally:
            if block:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def discard(self) -> None:
        """Remove the temporary files and the (empty) folders created for them."""
        for tmp, _ in self._staged:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        for d in self._created:
            try:
                d.rmdir()
            except OSError:
                pass


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, default=json_default))


def _savefig(fig_or_ax, path: Path, dpi: int = 120) -> None:
    """Save a Figure, or the figure of an Axes (the analysis plots return Axes), and close it."""
    import matplotlib.pyplot as plt

    fig = fig_or_ax if hasattr(fig_or_ax, "savefig") else fig_or_ax.figure
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
