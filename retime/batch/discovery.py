"""Which files a batch works on, and where each one's output goes."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import UsageError, opt
from ..formats import SUFFIXES


def _files_in(folder: Path, skip_below: Path | None = None) -> list[Path]:
    """The files retime reads in ``folder`` and below, sorted, without temporaries of ours
    or anything inside ``skip_below`` (an output folder inside the input folder)."""
    return sorted(
        p
        for p in folder.rglob("*")
        if p.suffix.lower() in SUFFIXES
        and p.is_file()
        and ".retime-tmp" not in p.name
        and not (skip_below is not None and skip_below.resolve() in p.resolve().parents)
    )


def find_files(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Every input file: files as given, folders searched recursively for what retime reads."""
    files: list[Path] = []
    for item in inputs:
        path = Path(item)
        files.extend(_files_in(path) if path.is_dir() else [path])
    return files


def _same_file(src: Path, dst: Path) -> bool:
    """Whether ``dst`` is ``src``: the same path, a symlink to it, or a hard link (same inode)."""
    if dst.resolve() == src.resolve():
        return True
    try:
        return os.path.samefile(src, dst)
    except OSError:  # dst does not exist yet (or src is gone: the job will say so)
        return False


def find_inputs(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    skip_existing: bool = False,
) -> list[tuple[Path, Path]]:
    """Pair every input file with its output path.

    Folders are searched recursively for the suffixes retime reads. With ``in_place`` each
    file is its own output. Otherwise a single file input goes to ``output`` as named (unless
    ``output`` is an existing folder), and several inputs go into the folder ``output``: a
    file as ``output/NAME``, a folder's files at their paths relative to that folder.
    Without ``in_place`` an output that is its input (by path, symlink or hard link) is a
    :class:`UsageError`. With ``skip_existing`` an input whose output is already there and
    newer (:func:`up_to_date`) is left out, so that a batch stopped half-way resumes where
    it was; every input still counts for the checks above.
    """
    if in_place == (output is not None):
        raise UsageError(f"give either {opt('output')} or {opt('in_place')}", option="in_place")
    check_resumable(in_place, skip_existing)
    out = None if output is None else Path(output)
    pairs: list[tuple[Path, Path]] = []
    single = len(inputs) == 1 and not Path(inputs[0]).is_dir()
    if out is not None and not single and out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file; several inputs need an output folder")
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            for p in _files_in(path, skip_below=out):
                pairs.append((p, p if out is None else out / p.relative_to(path)))
        elif out is None:
            pairs.append((path, path))
        elif single and not out.is_dir():
            pairs.append((path, out))
        else:
            pairs.append((path, out / path.name))
    seen: dict[Path, Path] = {}
    for src, dst in pairs:
        if not in_place and _same_file(src, dst):
            # Replacing the input is what --in-place asks for; reached by -o (the same path,
            # a symlink or a hard link to it) it is a mistake that would lose the input.
            raise UsageError(
                f"is the input {src}; use {opt('in_place')} to replace it",
                option="output",
                file=dst,
            )
        key = dst.resolve()
        if key in seen and seen[key] != src:
            raise UsageError(f"{seen[key]} and {src} would both be written to {dst}")
        seen[key] = src
    if skip_existing:
        return [(src, dst) for src, dst in pairs if not up_to_date(src, dst)]
    return pairs


def check_resumable(in_place: bool, skip_existing: bool) -> None:
    """Refuse ``skip_existing`` with ``in_place`` (a :class:`UsageError`): in place, every
    output exists."""
    if in_place and skip_existing:
        raise UsageError(
            f"{opt('skip_existing')} needs {opt('output')}: in place, every output exists",
            option="skip_existing",
        )


def up_to_date(src: Path, dst: Path) -> bool:
    """Whether ``dst`` exists and was modified after ``src``: the output of an earlier run
    on this input. Outputs appear whole (they are renamed into place), so an output that
    exists is complete; an input changed since is worked on again."""
    try:
        return dst.stat().st_mtime_ns > src.stat().st_mtime_ns
    except OSError:  # no output yet (or no input: the job will say so)
        return False
