"""Opening a stage, USD diagnostics, and which layer an attribute's value comes from."""

from __future__ import annotations

import contextlib
import re
import uuid
from collections.abc import Iterator
from pathlib import Path

from pxr import Pcp, Sdf, Tf, Usd, UsdUtils

from ...errors import RetimeError

#: Composition errors that mean part of the scene is missing: the animation retime would read
#: is not the animation the file describes, so reading stops there.
_MISSING_LAYER_ERRORS = (Pcp.ErrorType_InvalidSublayerPath, Pcp.ErrorType_InvalidAssetPath)

_NAMESPACE = re.compile(r"pxrInternal_v[\d_]+__pxrReserved__::")
_FORMAT_ARGS = re.compile(r":SDF_FORMAT_ARGS:[^@\s]*")  # in layer identifiers (PRIVATE_ARG)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Keep USD's warnings and status messages off stderr while pxr works.

    The command line promises one error line: USD would otherwise print its own warnings (a
    missing sublayer, deprecated spline loops in ``220_splines.usda``) before it. The
    composition problems that matter are read from the stage instead; Tf errors still raise.
    """
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        del delegate


def clean_message(text: str) -> str:
    """One readable line from a pxr error or composition error text.

    A ``Tf.ErrorException`` holds one ``Error in 'function' at line N in file F : 'message'``
    per error, root cause first; the first message is kept.
    """
    match = re.search(
        r"Error in '[^']*' at line \d+ in file [^:]* : '(.*?)'\s*(?:\n\s*Error in|\Z)", text, re.S
    )
    if match:
        text = match.group(1)
    text = _FORMAT_ARGS.sub("", _NAMESPACE.sub("", text)).replace("; skipping.", "")
    return " ".join(text.split())


#: A file-format argument no file format reads. Layers opened with other arguments are other
#: layers in the registry, so the root layer opened with a fresh value of it is the reader's
#: own: the writer may edit it in place (no copy of a million samples), and no one else in
#: the process (a caller's stage, the next read of the same file) is ever handed the edits.
PRIVATE_ARG = "retime_private"


def open_stage(path: Path) -> Usd.Stage:
    """Open ``path`` with every payload loaded, on a root layer of its own (:data:`PRIVATE_ARG`).

    Raises :class:`RetimeError` for a layer that does not parse (``Usd.Stage.Open`` raises) and
    for a sublayer, reference or payload that cannot be opened (the stage opens, and
    ``GetCompositionErrors`` names it).
    """
    try:
        root = Sdf.Layer.FindOrOpen(str(path), args={PRIVATE_ARG: uuid.uuid4().hex})
        stage = None if root is None else Usd.Stage.Open(root, Usd.Stage.LoadAll)
    except Tf.ErrorException as error:
        raise RetimeError(f"cannot read USD: {clean_message(str(error))}", file=path) from None
    if stage is None:
        raise RetimeError("cannot read USD: the layer did not open", file=path)
    for error in stage.GetCompositionErrors():
        if error.errorType in _MISSING_LAYER_ERRORS:
            raise RetimeError(clean_message(str(error)), file=path)
    return stage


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
