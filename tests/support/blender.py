"""Blender as a reader of retime's output: its Python module ``bpy``, run in a subprocess.

``bpy`` cannot live in the project's environment (a 1 GB wheel for one Python version that
pins its own numpy), so it has an interpreter of its own, found by :func:`find`:
``$RETIME_BLENDER_PYTHON``, else ``.venv-bpy/bin/python`` in the repository (what ``.ci/run``
creates). Files are imported with ``fixtures/blender/import_check.py``, several in one Blender
process (:meth:`Blender.imports`; start-up and the import of ``bpy`` cost about a second),
and the world positions it prints are compared with :func:`assert_plays`.

Numpy and the standard library only (no pxr, no retime), like ``node_tools``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

ROOT = Path(__file__).resolve().parents[2]  # the repository
IMPORT_CHECK = ROOT / "fixtures" / "blender" / "import_check.py"
ENV = "RETIME_BLENDER_PYTHON"
CONVENTIONAL = ROOT / ".venv-bpy" / "bin" / "python"
#: The Blender release the tier's expectations were measured with.
VERSION = "4.5"
ENABLE = (
    f"set {ENV} to a Python that has bpy {VERSION}, or create .venv-bpy in the repository: "
    f'python3.11 -m venv .venv-bpy && .venv-bpy/bin/pip install "bpy=={VERSION}.*"'
)
#: Decimals import_check.py prints: below float32's resolution within ~100 m of the origin.
DIGITS = 9
TIMEOUT = 600.0


class BlenderUnusable(RuntimeError):
    """A Blender interpreter was named or installed, but cannot run the tier."""


@dataclass(frozen=True)
class Imported:
    """What Blender played of one file at ``frames`` (Blender's coordinates, Z up).

    ``positions``: world location of every object (by object name) and world head of every
    pose bone (``"ARMATURE/BONE"``), each ``(len(frames), 3)``. ``rotations``: world rotation
    of every object as unit quaternions ``(w, x, y, z)``, ``(len(frames), 4)``.
    """

    file: Path
    frames: NDArray[np.float64]
    positions: dict[str, NDArray[np.float64]]
    rotations: dict[str, NDArray[np.float64]]


class Blender:
    """One Blender interpreter; imports are cached by file (and its size and mtime) and frames."""

    def __init__(self, python: str, version: str) -> None:
        self.python = python
        self.version = version
        self._cache: dict[tuple[object, ...], Imported] = {}

    @staticmethod
    def _key(path: Path, frames: tuple[float, ...]) -> tuple[object, ...]:
        st = path.stat()
        return (str(path.resolve()), st.st_size, st.st_mtime_ns, frames)

    def imports(self, paths: Iterable[Path], frames: Sequence[float]) -> dict[Path, Imported]:
        """Import every file of ``paths`` (each into an empty scene) in one Blender process
        and read it at ``frames``; files already imported at these frames are not run again."""
        frames_key = tuple(float(f) for f in frames)
        paths = [Path(p) for p in paths]
        todo = [p for p in paths if self._key(p, frames_key) not in self._cache]
        if todo:
            for path, found in zip(todo, self._run(todo, frames_key), strict=True):
                self._cache[self._key(path, frames_key)] = found
        return {p: self._cache[self._key(p, frames_key)] for p in paths}

    def imported(self, path: Path, frames: Sequence[float]) -> Imported:
        """:meth:`imports` of one file."""
        return self.imports([path], frames)[Path(path)]

    def _run(self, paths: list[Path], frames: tuple[float, ...]) -> list[Imported]:
        args = [self.python, str(IMPORT_CHECK), *map(str, paths)]
        args += ["--frames", ",".join(repr(f) for f in frames), "--digits", str(DIGITS)]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT, check=False)
        lines = proc.stdout.splitlines()
        if len(lines) != len(paths):
            raise BlenderUnusable(
                f"import_check.py printed {len(lines)} results for {len(paths)} files "
                f"(exit {proc.returncode}): {proc.stderr[-4000:]}"
            )
        found = []
        for path, line in zip(paths, lines, strict=True):
            doc = json.loads(line)
            assert "error" not in doc, f"Blender could not import {path}: {doc['error']}"
            assert doc["frames"] == list(frames), f"{path}: Blender played other frames"
            positions = {**doc["objects"], **doc["bones"]}
            rotations = doc["objects_rotation"]
            found.append(
                Imported(
                    path,
                    np.asarray(frames, dtype=np.float64),
                    {k: np.asarray(v, dtype=np.float64) for k, v in positions.items()},
                    {k: np.asarray(v, dtype=np.float64) for k, v in rotations.items()},
                )
            )
        return found


def _version(python: str) -> str:
    """``bpy.app.version_string`` of an interpreter; raises :class:`BlenderUnusable`."""
    try:
        proc = subprocess.run(
            [python, "-c", "import bpy; print(bpy.app.version_string)"],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    except OSError as exc:
        raise BlenderUnusable(f"{python} does not run: {exc}; {ENABLE}") from exc
    if proc.returncode != 0:
        error = proc.stderr.strip()[-2000:]
        raise BlenderUnusable(f"{python} cannot import bpy: {error}; {ENABLE}")
    return proc.stdout.strip().splitlines()[-1]


def find() -> Blender | None:
    """The Blender interpreter of the tier, or None when there is none (the tier is skipped).

    ``$RETIME_BLENDER_PYTHON`` when set, else ``.venv-bpy/bin/python`` when it exists. One that
    is named or installed but does not import bpy, or has another release than
    :data:`VERSION` (the tier's expectations are measurements of that release), raises
    :class:`BlenderUnusable`: the tests then fail instead of passing unseen.
    """
    python = os.environ.get(ENV) or (str(CONVENTIONAL) if CONVENTIONAL.exists() else None)
    if not python:
        return None
    version = _version(python)
    if not version.startswith(VERSION + "."):
        raise BlenderUnusable(f"{python} has bpy {version}, the tier needs {VERSION}; {ENABLE}")
    return Blender(python, version)


def float32_tolerance(magnitude: float, ulps: int = 8) -> float:
    """Tolerance of a position Blender computed, for coordinates up to ``magnitude`` metres.

    Blender keeps keys, transforms and matrices in float32 (a step of 1.2e-7 at 1-2 m): a
    position read from a file is rounded to float32 once and then goes through the world
    matrix product, a few roundings of half a step each; a glTF key's time is a float32 too,
    up to 2e-6 frames off the frame it was exported at. 8 steps of the largest coordinate
    bound that (the Blender fixtures measure 2 at most) and stay far below the differences of
    curves the tests look for (tens of micrometres and more).
    """
    return ulps * float(np.spacing(np.float32(max(abs(magnitude), 1.0))))


def gltf_to_blender(points: ArrayLike) -> NDArray[np.float64]:
    """glTF positions (Y up, +Z forward) in Blender's axes (Z up, -Y forward), as the glTF
    importer converts them: ``(x, y, z) -> (x, -z, y)``."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def deviation(
    played: Imported, expected: Mapping[str, ArrayLike], at: ArrayLike | None = None
) -> dict[str, NDArray[np.float64]]:
    """Distance between what Blender played and ``expected`` at every frame, by name.

    ``expected``: object name or ``"ARMATURE/BONE"`` -> ``(len(played.frames), 3)`` world
    positions in Blender's axes. ``at``: a mask of the frames to compare (all by default).
    """
    at = np.ones(played.frames.size, dtype=bool) if at is None else np.asarray(at, dtype=bool)
    missing = sorted(set(expected) - set(played.positions))
    assert not missing, (
        f"{played.file}: Blender has no {missing}; it has {sorted(played.positions)}"
    )
    found = {}
    for name, want in expected.items():
        want = np.asarray(want, dtype=np.float64)
        assert want.shape == (played.frames.size, 3), (name, want.shape)
        found[name] = np.linalg.norm(played.positions[name][at] - want[at], axis=-1)
    return found


def assert_plays(
    blender: Blender,
    path: Path,
    frames: Sequence[float],
    expected: Mapping[str, ArrayLike],
    tolerance: float | None = None,
    at: ArrayLike | None = None,
) -> float:
    """Import ``path`` into Blender and check that every named object's world location (or
    pose bone's world head, ``"ARMATURE/BONE"``) is ``expected`` at ``frames``.

    ``expected``: name -> ``(len(frames), 3)`` world positions in Blender's axes (Z up; glTF
    positions through :func:`gltf_to_blender`). ``tolerance``: metres, by default
    :func:`float32_tolerance` of the largest expected coordinate. ``at``: a mask of the
    frames to check (all by default). Returns the largest deviation, so a test can state
    what it measured. A file imported before at the same frames (:meth:`Blender.imports` of
    a batch) is not imported again.
    """
    played = blender.imported(path, frames)
    mask = np.ones(len(frames), dtype=bool) if at is None else np.asarray(at, dtype=bool)
    assert mask.any(), "no frame to check"
    magnitude = max(float(np.abs(np.asarray(v)[mask]).max()) for v in expected.values())
    tol = float32_tolerance(magnitude) if tolerance is None else tolerance
    frames_checked = played.frames[mask]
    worst = 0.0
    for name, dist in deviation(played, expected, mask).items():
        i = int(dist.argmax())
        assert dist[i] <= tol, (
            f"{path.name}: Blender plays {name} {dist[i]:.3g} m away from the expected position "
            f"at frame {frames_checked[i]:g} (tolerance {tol:.3g} m): "
            f"{played.positions[name][mask][i]} != {np.asarray(expected[name])[mask][i]}"
        )
        worst = max(worst, float(dist[i]))
    return worst


# ---- several Blender releases, and the add-on -------------------------------------------------

#: Interpreters of several Blender releases, separated by ``os.pathsep``: the tiers that run
#: on every supported release (the add-on's) take each release from here.
ENV_ALL = "RETIME_BLENDER_PYTHONS"
#: The releases the add-on tier runs on, and where ``.ci/run`` installs each one's bpy.
RELEASES = {
    "4.5": ROOT / ".venv-bpy" / "bin" / "python",
    "5.0": ROOT / ".venv-bpy5" / "bin" / "python",
}
ADDON_PLAY = Path(__file__).resolve().parent / "blender_addon_play.py"


def enable(release: str) -> str:
    """How to get Blender ``release`` for the tier (the skip reason when it is missing)."""
    venv = RELEASES[release].parents[1].name
    return (
        f"set {ENV_ALL} (or {ENV}) to Pythons that have bpy {release}, or create {venv} in "
        f'the repository: python3.11 -m venv {venv} && {venv}/bin/pip install "bpy=={release}.*"'
    )


_RELEASE_OF: dict[str, str] = {}


def find_release(release: str) -> Blender | None:
    """The interpreter of Blender ``release`` (a key of :data:`RELEASES`), or None.

    Looked for among ``$RETIME_BLENDER_PYTHONS``, then ``$RETIME_BLENDER_PYTHON``, then the
    release's conventional environment in the repository. One that is named but does not
    import bpy raises :class:`BlenderUnusable` (the tests then fail, not pass unseen); one of
    another release is simply not this release's.
    """
    named = [p for p in os.environ.get(ENV_ALL, "").split(os.pathsep) if p]
    if os.environ.get(ENV):
        named.append(os.environ[ENV])
    candidates = named + ([str(RELEASES[release])] if RELEASES[release].exists() else [])
    for python in dict.fromkeys(candidates):
        if python not in _RELEASE_OF:
            _RELEASE_OF[python] = _version(python)
        version = _RELEASE_OF[python]
        if version.startswith(release + "."):
            return Blender(python, version)
    return None


@dataclass(frozen=True)
class AddonRun:
    """One Blender process that installed the add-on's zip and imported files with it
    (or, ``without``, with Blender's importer alone): ``installed`` is what the script
    reports of the installation, ``files`` one result per file (see blender_addon_play.py)."""

    installed: dict[str, object]
    files: dict[Path, dict[str, object]]


def addon_play(
    blender: Blender,
    zip_path: Path,
    files: Sequence[Path],
    frames: Sequence[float],
    user_dir: Path,
    install: str = "extension",
    without: bool = False,
    operator: bool = False,
) -> AddonRun:
    """Install the add-on from ``zip_path`` (Blender's ``extension`` or ``legacy`` install)
    into user folders under ``user_dir`` and import ``files`` (through the add-on's
    ``import_gltf``, its operator with ``operator``, or Blender's importer alone with
    ``without``), reading them at ``frames``."""
    env = dict(os.environ)
    for var, sub in (
        ("BLENDER_USER_SCRIPTS", "scripts"),
        ("BLENDER_USER_EXTENSIONS", "extensions"),
        ("BLENDER_USER_CONFIG", "config"),
    ):
        (user_dir / sub).mkdir(parents=True, exist_ok=True)
        env[var] = str(user_dir / sub)
    args = [blender.python, str(ADDON_PLAY), "--zip", str(zip_path), "--install", install]
    args += ["--frames", ",".join(repr(float(f)) for f in frames), *map(str, files)]
    if without:
        args.append("--without")
    if operator:
        args.append("--operator")
    proc = subprocess.run(
        args, capture_output=True, text=True, timeout=TIMEOUT, check=False, env=env
    )
    lines = proc.stdout.splitlines()
    if proc.returncode != 0 or len(lines) != len(files) + 1:
        raise BlenderUnusable(
            f"blender_addon_play.py printed {len(lines)} lines for {len(files)} files "
            f"(exit {proc.returncode}): {proc.stderr[-4000:]}"
        )
    docs = [json.loads(line) for line in lines]
    return AddonRun(docs[0], {Path(f): d for f, d in zip(files, docs[1:], strict=True)})


def build_addon(path: Path, root: Path) -> Path:
    """The add-on's zip at ``path``, built from the checkout ``root`` by the documented
    command (``python -m retime.blender -o PATH``)."""
    run = subprocess.run(
        [sys.executable, "-m", "retime.blender", "-o", str(path)],
        capture_output=True,
        text=True,
        cwd=root,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    return path
