"""Opening a stage, USD diagnostics, and which layer an attribute's value comes from."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from pxr import Pcp, Sdf, Tf, Usd, UsdUtils

from ...errors import RetimeError
from .paths import check_layers
from .text import QUOTE_LIMIT, one_line

#: Composition errors that mean part of the scene is missing: the animation retime would read
#: is not the animation the file describes, so reading stops there.
_MISSING_LAYER_ERRORS = (Pcp.ErrorType_InvalidSublayerPath, Pcp.ErrorType_InvalidAssetPath)

_NAMESPACE = re.compile(r"pxrInternal_v[\d_]+__pxrReserved__::")
_FORMAT_ARGS = re.compile(r":SDF_FORMAT_ARGS:[^@\s]*")  # in layer identifiers (PRIVATE_ARG)


#: How much of what pxr prints while quiet is kept to explain a failure.
_CAPTURE_LIMIT = 64 * 1024

#: What an operating-system error means, in words, by errno.
_OS_PROBLEMS = {
    errno.ENOSPC: "no space left on the device (disk full)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "no such file or folder",
    errno.ENOTDIR: "a folder in the path is a file",
    errno.EISDIR: "is a folder",
    errno.ENAMETOOLONG: "file name too long",
    errno.EMFILE: "too many open files",
    errno.EIO: "input/output error",
}

#: The same problems as pxr words them (it passes on ``strerror``).
_OS_WORDS = {os.strerror(code): text for code, text in _OS_PROBLEMS.items()}


class Diagnostics:
    """What pxr said while :func:`quiet` was in effect: Tf diagnostics and raw stderr."""

    def __init__(self, delegate: UsdUtils.CoalescingDiagnosticDelegate, sink: BinaryIO) -> None:
        self._delegate = delegate
        self._sink = sink
        self._messages: list[str] = []

    def text(self) -> str:
        """Everything said so far, one message a line."""
        for diagnostic in self._delegate.TakeUncoalescedDiagnostics():
            try:
                self._messages.append(diagnostic.commentary)
            except UnicodeDecodeError:  # pxr quoting bytes of the file that are not text
                self._messages.append("(a diagnostic that is not UTF-8 text)")
        sys.stderr.flush()
        self._sink.flush()
        self._sink.seek(0)
        raw = self._sink.read(_CAPTURE_LIMIT).decode("utf-8", "replace")
        self._sink.seek(0, os.SEEK_END)
        return "\n".join([*self._messages, raw])

    def summary(self) -> str:
        """The first thing pxr said, as ``"; USD said: ..."`` (empty if it said nothing)."""
        for line in self.text().splitlines():
            line = clean_message(line)
            if line:
                return f"; USD said: {line}"
        return ""


_active: list[Diagnostics] = []


@contextlib.contextmanager
def quiet() -> Iterator[Diagnostics]:
    """Keep everything pxr prints off stderr while it works; yield what it said.

    The command line promises one error line. USD reports warnings and status messages
    (a missing sublayer, deprecated spline loops in ``220_splines.usda``) through Tf, which
    the coalescing delegate takes; but parts of it write straight to the C-level stderr
    (``failed call to posix_madvise`` when a crate file is mapped, crate version upgrades),
    which no Python-level redirect sees. So file descriptor 2 itself points at a temporary
    file for the duration, and is restored after: the captured text is there to explain a
    failure (:meth:`Diagnostics.summary`) and is dropped on success. Re-entrant: an inner
    ``quiet()`` shares the outer one's capture. The composition problems that matter are
    read from the stage instead; Tf errors still raise.
    """
    if _active:
        yield _active[-1]
        return
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            diagnostics = Diagnostics(delegate, sink)
            _active.append(diagnostics)
            try:
                yield diagnostics
            finally:
                _active.pop()
                sys.stderr.flush()
                os.dup2(saved, 2)
    finally:
        os.close(saved)
        del delegate


def error_text(exc: Tf.ErrorException) -> str:
    """The text of a Tf error, even when pxr quotes bytes of the file that are not UTF-8.

    ``str()`` of such an error raises ``UnicodeDecodeError`` (pxr hands Python the raw
    bytes); the error is then named by the function that raised it.
    """
    parts = []
    for error in exc.args:
        try:
            parts.append(str(error))
        except UnicodeDecodeError:
            function = _NAMESPACE.sub("", getattr(error, "sourceFunction", "") or "pxr")
            if "Parse" in function or "Parser" in function:
                parts.append("parse error: the file holds bytes that are not UTF-8 text")
            else:
                parts.append(f"{function} failed on bytes that are not UTF-8 text")
    return "\n".join(parts)


@contextlib.contextmanager
def guarded(file: str | os.PathLike[str], action: str) -> Iterator[Diagnostics]:
    """:func:`quiet`, with failures of pxr and of the file system made one clear
    :class:`RetimeError` about ``file`` (``"{action}: {what is wrong}"``).

    Errors of any other kind (a bug) pass through unchanged.
    """
    with quiet() as diagnostics:
        try:
            yield diagnostics
        except RetimeError:
            raise
        except Exception as exc:
            problem = describe_failure(exc)
            if problem is None:
                raise
            raise RetimeError(f"{action}: {problem}", file=file) from None


def describe_failure(exc: BaseException) -> str | None:
    """What went wrong, in words, for a failure of pxr or of the file system; ``None`` for
    anything else (a bug: let it surface as one).

    ``OSError`` is named by its errno (disk full, read-only folder, permission denied), a
    broken zip archive as a corrupt package, a ``Tf.ErrorException`` by its first message,
    a ``UnicodeDecodeError`` (a prim's type name or a token of corrupt bytes, which pxr
    hands Python undecoded) as a name that is not text.
    """
    if isinstance(exc, OSError):
        problem = _OS_PROBLEMS.get(exc.errno or -1) or one_line(exc.strerror or str(exc))
        where = f": {one_line(str(exc.filename))}" if exc.filename else ""
        return f"{problem}{where}"
    if isinstance(exc, zipfile.BadZipFile | zipfile.LargeZipFile):
        return f"corrupt .usdz package (not a readable zip archive: {one_line(str(exc))})"
    if isinstance(exc, Tf.ErrorException):
        message = clean_message(error_text(exc))
        for words, problem in _OS_WORDS.items():
            if words in message:
                return f"{problem} ({message})"
        return message
    if isinstance(exc, MemoryError):
        return "out of memory"
    if isinstance(exc, UnicodeDecodeError):  # pxr handing Python a name of the file's bytes
        return "the file holds a name that is not UTF-8 text (a corrupt file)"
    return None


def clean_message(text: str) -> str:
    """One readable line from a pxr error or composition error text.

    A ``Tf.ErrorException`` holds one ``Error in 'function' at line N in file F : 'message'``
    per error, root cause first; the first message is kept. Quoted file content is cut to
    :data:`QUOTE_LIMIT` characters and control characters are escaped (:func:`one_line`).
    """
    match = re.search(
        r"Error in '[^']*' at line \d+ in file [^:]* : '(.*?)'\s*(?:\n\s*Error in|\Z)", text, re.S
    )
    if match:
        text = match.group(1)
    text = _FORMAT_ARGS.sub("", _NAMESPACE.sub("", text)).replace("; skipping.", "")
    return one_line(text, 2 * QUOTE_LIMIT)


#: A file-format argument no file format reads. Layers opened with other arguments are other
#: layers in the registry, so the root layer opened with a fresh value of it is the reader's
#: own: the writer may edit it in place (no copy of a million samples), and no one else in
#: the process (a caller's stage, the next read of the same file) is ever handed the edits.
PRIVATE_ARG = "retime_private"


def open_stage(path: Path, allow_outside_paths: bool = False) -> Usd.Stage:
    """Open ``path`` with every payload loaded, on a root layer of its own (:data:`PRIVATE_ARG`).

    Before the stage is composed, every file it would open is checked to lie in the folder
    of ``path`` or below (:func:`.paths.check_layers`), unless ``allow_outside_paths``.
    Raises :class:`RetimeError` for a path that leads outside, for a layer that does not
    parse (``Usd.Stage.Open`` raises) and for a sublayer, reference or payload that cannot
    be opened (the stage opens, and ``GetCompositionErrors`` names it).
    """
    try:
        root = Sdf.Layer.FindOrOpen(str(path), args={PRIVATE_ARG: uuid.uuid4().hex})
        # the layers the check opened stay open until the stage has them
        checked = [] if root is None else check_layers(root, path, allow_outside_paths)
        stage = None if root is None else Usd.Stage.Open(root, Usd.Stage.LoadAll)
        del checked
    except Tf.ErrorException as error:
        message = clean_message(error_text(error))
        raise RetimeError(f"cannot read USD: {message}", file=path) from None
    if stage is None:
        raise RetimeError("cannot read USD: the layer did not open", file=path)
    for error in stage.GetCompositionErrors():
        if error.errorType in _MISSING_LAYER_ERRORS:
            raise RetimeError(clean_message(str(error)), file=path)
    _check_clips(stage, path)
    return stage


def _check_clips(stage: Usd.Stage, path: Path) -> None:
    """Raise :class:`RetimeError` for a value clip whose asset does not resolve.

    pxr composes a stage whose clip files are gone without a composition error (it only warns
    while reading a value), and the attributes then have no animation at all: the same loss
    as a missing sublayer, so the same refusal. Clips given by a template are not checked.
    """
    for prim in stage.Traverse():
        if not prim.HasAuthoredMetadata("clips"):
            continue
        clips = Usd.ClipsAPI(prim)
        for name in clips.GetClips():
            for asset in clips.GetClipAssetPaths(name) or ():
                if asset.path and not asset.resolvedPath:
                    raise RetimeError(
                        f"value clip asset @{one_line(asset.path, QUOTE_LIMIT)}@ of "
                        f"{prim.GetPath()} (clip set {name!r}) cannot be found",
                        file=path,
                    )


def has_value_opinion(spec: Sdf.AttributeSpec) -> bool:
    """Whether a layer's spec holds a value (time samples, a spline or a default).

    USD takes an attribute's value from the strongest layer with any of the three; within
    that layer time samples beat a spline, which beats the default (docs/formats.md, "Which
    opinion gives the value").
    """
    if spec.layer.GetNumTimeSamplesForPath(spec.path):
        return True
    return spec.HasInfo("spline") or spec.HasInfo("default")


def winning_spec(attr: Usd.Attribute) -> tuple[Sdf.AttributeSpec, Sdf.LayerOffset] | None:
    """The spec whose value the stage uses for ``attr``, with its offset to stage time.

    The offset includes reference and sublayer offsets and scales and the
    ``timeCodesPerSecond`` rescaling of sublayers; stage time is ``offset * layer time``.
    Value clips are not seen here (the caller checks the resolve source first).
    """
    for spec, offset in attr.GetPropertyStackWithLayerOffsets():
        if has_value_opinion(spec):
            return spec, offset
    return None


def root_spec_path(attr: Usd.Attribute, root: Sdf.Layer) -> Sdf.Path | None:
    """Where the root layer itself holds the winning opinion of ``attr``, if it does.

    That is the attribute's own path, or the same path inside a variant of the root layer
    (``/Actor{motion=run}.xformOp:translate``), with no time offset. Authoring there replaces
    the opinion in place, so other variants keep their own animation. ``None`` when the
    value comes from elsewhere (a sublayer, a reference, an inherited class).
    """
    return in_root(winning_spec(attr), attr.GetPath(), root)


def in_root(
    found: tuple[Sdf.AttributeSpec, Sdf.LayerOffset] | None, path: Sdf.Path, root: Sdf.Layer
) -> Sdf.Path | None:
    """:func:`root_spec_path` of an attribute at ``path`` whose :func:`winning_spec` is known."""
    if found is None:
        return None
    spec, offset = found
    if spec.layer == root and offset.IsIdentity() and spec.path.StripAllVariantSelections() == path:
        return spec.path
    return None
