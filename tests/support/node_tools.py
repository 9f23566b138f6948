"""Run the Node test harness (tests/node/*.mjs) from pytest.

Two tools, both run with ``node`` in ``tests/node`` (its ``node_modules`` comes from
``npm ci --prefix tests/node``):

* the Khronos glTF-Validator (``validate.mjs``): :func:`validate`, :func:`validate_many`,
  :func:`validator_messages`;
* three.js' GLTFLoader + animation system (``sample.mjs``): :func:`three_sample`,
  :func:`find_tracks`.

Validator severities: 0 error, 1 warning, 2 info, 3 hint.

Standard library only, so the tests can import it without extra dependencies.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

NODE_DIR = Path(__file__).resolve().parents[1] / "node"  # tests/node
INSTALL_HINT = "run: npm ci --prefix tests/node"
REQUIRED_PACKAGES = ("gltf-validator", "three")
DEFAULT_TIMEOUT = 120.0

ERROR, WARNING, INFO, HINT = 0, 1, 2, 3


class NodeHarnessError(RuntimeError):
    """A harness script failed (non-zero exit, bad output, timeout)."""


class NodeModulesMissing(NodeHarnessError):
    """``tests/node/node_modules`` lacks the harness' npm packages."""


class SamplingRefused(NodeHarnessError):
    """sample.mjs refused the file (a sampler's output count does not match its input count).

    three.js would loop forever on such a CUBICSPLINE sampler, so the script checks first.
    """


def node_executable() -> str | None:
    """Path of ``node`` (``$NODE`` if set), or None."""
    override = os.environ.get("NODE")
    if override:
        return override if shutil.which(override) else None
    return shutil.which("node")


def node_available() -> bool:
    """True if a ``node`` executable is on PATH (it does not check node_modules)."""
    return node_executable() is not None


def node_modules_missing() -> list[str]:
    """The required npm packages not installed in tests/node/node_modules (empty if all are)."""
    return [
        name
        for name in REQUIRED_PACKAGES
        if not (NODE_DIR / "node_modules" / name / "package.json").is_file()
    ]


def require_node_modules() -> None:
    """Raise :class:`NodeModulesMissing` with the install command if packages are missing."""
    missing = node_modules_missing()
    if missing:
        raise NodeModulesMissing(
            f"npm packages missing from {NODE_DIR / 'node_modules'}: {', '.join(missing)}; "
            + INSTALL_HINT
        )


def _run(script: str, args: Sequence[str], timeout: float) -> subprocess.CompletedProcess[str]:
    node = node_executable()
    if node is None:
        raise NodeHarnessError("node is not installed (not found on PATH)")
    require_node_modules()
    try:
        return subprocess.run(
            [node, script, *args],
            cwd=NODE_DIR,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise NodeHarnessError(f"node {script} timed out after {timeout:g} s: {args}") from exc


def _parse_stdout(proc: subprocess.CompletedProcess[str], script: str) -> dict[str, Any]:
    try:
        return json.loads(proc.stdout)
    except json.JSONDecodeError as exc:
        raise NodeHarnessError(
            f"node {script} printed no JSON (exit {proc.returncode})\n"
            f"stdout: {proc.stdout[:2000]}\nstderr: {proc.stderr[-4000:]}"
        ) from exc


# ---- Khronos glTF-Validator ---------------------------------------------------------------------


def validate_many(
    paths: Iterable[str | os.PathLike[str]], *, timeout: float = DEFAULT_TIMEOUT
) -> dict[str, dict[str, Any]]:
    """Validate several files in one node process; maps ``str(Path(p).resolve())`` to its report.

    Each report is as :func:`validate` returns it; a file the validator could not read at all
    raises :class:`NodeHarnessError`.
    """
    files = [str(Path(p).resolve()) for p in paths]
    if not files:
        return {}
    proc = _run("validate.mjs", files, timeout)
    doc = _parse_stdout(proc, "validate.mjs")
    reports = doc.get("files", {})
    for f in files:
        report = reports.get(f)
        if report is None or "fatal" in report:
            reason = report["fatal"] if report else proc.stderr[-4000:]
            raise NodeHarnessError(f"validator could not validate {f}: {reason}")
    if proc.returncode != 0:
        raise NodeHarnessError(f"validate.mjs exited {proc.returncode}: {proc.stderr[-4000:]}")
    return {f: reports[f] for f in files}


def validate(path: str | os.PathLike[str], *, timeout: float = DEFAULT_TIMEOUT) -> dict[str, Any]:
    """Validate one .gltf/.glb (external .bin/images are read relative to it).

    Returns ``{"uri", "mimeType", "validatorVersion", "info": {...validator asset summary...},
    "issues": {"numErrors", "numWarnings", "numInfos", "numHints", "truncated",
    "messages": [{"code", "severity", "pointer", "message"[, "offset"]}, ...]}}``.
    """
    return next(iter(validate_many([path], timeout=timeout).values()))


def messages(report: dict[str, Any], severity: int = ERROR) -> list[dict[str, Any]]:
    """The messages of a report with severity <= ``severity`` (0 errors only, 1 +warnings, ...)."""
    return [m for m in report["issues"]["messages"] if m["severity"] <= severity]


def validator_messages(
    path: str | os.PathLike[str], severity: int = ERROR
) -> set[tuple[str, str | None]]:
    """``{(code, pointer)}`` of the messages with severity <= ``severity`` (default: errors)."""
    return {(m["code"], m["pointer"]) for m in messages(validate(path), severity)}


def validator_codes(path: str | os.PathLike[str], severity: int = ERROR) -> set[str]:
    """The validator message codes with severity <= ``severity`` (default: errors only)."""
    return {code for code, _ in validator_messages(path, severity)}


# ---- three.js ---------------------------------------------------------------------------------


def three_sample(
    path: str | os.PathLike[str],
    times: Sequence[float] | str | None = None,
    mode: str = "interpolant",
    *,
    paths: Iterable[str] | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> dict[str, Any]:
    """Load ``path`` with three's GLTFLoader in Node and sample every animation track.

    ``times``: a sequence of seconds (the same for every track), or per track ``"between"``
    (default when None: quarter, mid and three-quarter points between consecutive keys),
    ``"keys"`` (its key times) or ``"all"`` (both, sorted).
    ``mode``: ``"interpolant"`` (``track.createInterpolant().evaluate(t)``, Float64 results, what
    the mixer uses), ``"mixer"`` (AnimationMixer playback, LoopOnce + clampWhenFinished, reset and
    ``setTime(t)`` per sample, bound property read back), or ``"both"`` (interpolant in
    ``values``, mixer in ``mixerValues``).
    ``paths``: only tracks whose glTF channel path is in it (e.g. ``{"translation"}``).

    Returns ``{"file", "mode", "threeRevision", "clips": [{"index", "name", "duration",
    "tracks": [{"name": "Box.position", "node": int | None, "nodeName", "channel", "sampler",
    "path": "translation", "property": "position", "interpolation": "LINEAR", "itemSize": 3,
    "keyTimes": [...], "times": [...], "values": [[x, y, z], ...][, "mixerValues": ...]}]}]}``.
    In mixer mode a track the mixer could not bind has ``values`` None.

    Raises :class:`SamplingRefused` for a sampler whose output count does not match its input
    count (checked on the JSON before three sees it: a CUBICSPLINE one would hang three).
    """
    if mode not in ("interpolant", "mixer", "both"):
        raise ValueError(f"mode must be 'interpolant', 'mixer' or 'both', not {mode!r}")
    args = [str(Path(path).resolve()), "--mode", mode]
    if times is None or times == "between":
        args.append("--between")
    elif times in ("keys", "all"):
        args.append(f"--{times}")
    elif isinstance(times, str):
        raise ValueError(f"times must be a list of numbers, 'between', 'keys' or 'all': {times!r}")
    else:
        args += ["--times", json.dumps([float(t) for t in times])]
    if paths is not None:
        args += ["--path", ",".join(paths)]
    proc = _run("sample.mjs", args, timeout)
    if proc.returncode == 3:
        raise SamplingRefused(proc.stderr.strip())
    if proc.returncode != 0:
        raise NodeHarnessError(
            f"sample.mjs failed on {path} (exit {proc.returncode}): {proc.stderr[-4000:]}"
        )
    return _parse_stdout(proc, "sample.mjs")


def find_tracks(
    sample: dict[str, Any],
    *,
    node: int | None = None,
    path: str | None = None,
    clip: int | str | None = None,
) -> list[dict[str, Any]]:
    """Tracks of a :func:`three_sample` result filtered by glTF node index, channel path and
    clip (index or name); each returned track dict gets a ``"clip"`` key (the clip index)."""
    found = []
    for c in sample["clips"]:
        if clip is not None and clip not in (c["index"], c["name"]):
            continue
        for t in c["tracks"]:
            if node is not None and t["node"] != node:
                continue
            if path is not None and t["path"] != path:
                continue
            found.append({**t, "clip": c["index"]})
    return found
