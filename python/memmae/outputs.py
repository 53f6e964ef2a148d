"""Writing a set of output files all at once, never over an input.

Every command that writes files (``simulate``, ``diagnose``, ``campaign``,
``reproduce``) writes each file under a temporary name in the output folder
and renames them all at the end, so an error leaves the folder as it was
(no half-written set; a folder made for the outputs is removed again),
and refuses an output path that is one of its inputs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import InputError

__all__ = ["OutputSet", "check_not_input"]


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_not_input(outputs: Iterable[Path], inputs: Iterable[Path | None]) -> None:
    """Refuses to write an output over one of the inputs."""
    ins = [Path(p) for p in inputs if p is not None]
    for out in outputs:
        for p in ins:
            if _same(out, p) or out.resolve() == p.resolve():
                raise InputError(
                    f"--out: writing {out} would overwrite the input {p}; "
                    "choose another output folder"
                )


class OutputSet:
    """Files written under temporary names and renamed together by
    :meth:`commit`; :meth:`discard` (or an exception inside ``with``)
    removes them."""

    def __init__(
        self, folder: str | Path, names: Iterable[str], inputs: Iterable[Path | None] = ()
    ) -> None:
        self.folder = Path(folder)
        self.names = list(names)
        self.final = {n: self.folder / n for n in self.names}
        check_not_input(self.final.values(), inputs)
        # the folders made here, deepest first, are removed again on discard
        self.made: list[Path] = []
        p = self.folder.absolute()
        while not p.exists():
            self.made.append(p)
            p = p.parent
        self.folder.mkdir(parents=True, exist_ok=True)
        # hidden, unique to this process, with the final suffix (writers
        # such as matplotlib choose the format by it)
        tag = f".tmp-{os.getpid()}"
        self.temp = {n: self.folder / f".{Path(n).stem}{tag}{Path(n).suffix}" for n in self.names}

    def path(self, name: str) -> Path:
        """Where to write ``name`` now (its temporary name)."""
        return self.temp[name]

    def commit(self) -> list[Path]:
        """Renames every written file to its final name."""
        for n in self.names:
            if not self.temp[n].exists():
                raise FileNotFoundError(f"output {n} was not written")
        for n in self.names:
            os.replace(self.temp[n], self.final[n])
        return [self.final[n] for n in self.names]

    def discard(self) -> None:
        """Removes whatever was written, and the folders made for it when
        they are empty."""
        for p in self.temp.values():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        for d in self.made:
            with contextlib.suppress(OSError):
                d.rmdir()

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is not None:
            self.discard()

    def __iter__(self) -> Iterator[Path]:
        return iter(self.final.values())
