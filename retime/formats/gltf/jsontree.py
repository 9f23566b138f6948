"""The glTF JSON as a tree of plain values, handled without Python recursion where it matters.

A valid glTF may nest its JSON deeply (``extras`` and extensions are free-form), and every
recursive walk (``json.loads``, ``copy.deepcopy``, the pure-Python encoder behind
``json.dumps(indent=...)``, a recursive generator) stops at the interpreter's recursion limit
long before memory runs out. So copying, walking and encoding here are iterative, and only
parsing recurses: when the standard parser gives up, it runs again on a thread with a large
stack and a recursion limit raised for :data:`MAX_DEPTH` levels. Deeper than that a file is
refused: the bound keeps a hostile file from exhausting the C stack. Encoding tries the
standard encoder first and falls back to the iterative one where it reaches the limit.
"""

from __future__ import annotations

import json
import math
import sys
import threading
from collections.abc import Iterator
from json.encoder import encode_basestring, encode_basestring_ascii
from typing import Any

#: The deepest JSON nesting retime reads (arrays and objects, the top level counted).
MAX_DEPTH = 10_000
#: Stack of the thread that parses deep JSON; generous for MAX_DEPTH levels of the C parser.
_DEEP_STACK = 256 * 1024 * 1024


class TooDeep(ValueError):
    """The JSON nests deeper than :data:`MAX_DEPTH`."""


class NotFinite(ValueError):
    """A number that is no finite double: ``NaN`` or ``Infinity`` (literals Python accepts,
    which are not JSON), or a JSON number beyond the range of a double (``1e400``).

    Such a number is refused rather than kept as its text. retime holds every JSON number
    as a Python ``float`` (an IEEE double), and a number beyond that range cannot be held:
    ``json`` makes it an infinity, and writing it back would give ``Infinity``, which is not
    JSON (RFC 8259 section 6), so the output would be an invalid file made from a valid one.
    Keeping the text instead would need a number type of its own through the reader, the
    writer's edits and the encoder, for numbers that RFC 8259 section 6 already calls
    beyond what implementations agree on. ``pointer`` is where the number is (RFC 6901).
    """

    def __init__(self, pointer: str, value: float) -> None:
        super().__init__(
            "NaN is not a JSON number"
            if math.isnan(value)
            else "a number beyond ±1.8e308 (or an Infinity literal) is no finite double"
        )
        self.pointer = pointer


#: Digits all made ``0``, ``E`` made ``e`` and ``-`` made ``+``, so that the text a number
#: that is no finite double needs is a few plain substrings (:data:`_SUSPECTS`), found
#: several times faster than by a regular expression.
_FOLDED = bytes.maketrans(b"123456789E-", b"000000000e+")
#: ``NaN``, ``Infinity``, an exponent of three digits or more, or 309 digits in a row (a
#: double stops below 1.8e308), in folded text: only text holding one is searched for
#: such numbers.
_SUSPECTS = (b"NaN", b"Infinity", b"0" * 309, b"e000", b"e+000")


def _suspect(text: bytes | bytearray | str) -> bool:
    """Whether ``text`` may hold a number that is no finite double."""
    data = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else bytes(text)
    folded = data.translate(_FOLDED)
    return any(s in folded for s in _SUSPECTS)


def loads(text: bytes | str) -> Any:
    """``json.loads(text)``, also for JSON nested up to :data:`MAX_DEPTH` deep, with every
    number a finite double.

    Raises :class:`TooDeep` beyond that depth, :class:`NotFinite` for the first number
    that is not finite, and what ``json.loads`` raises otherwise.
    """
    value = _loads(text)
    if _suspect(text):
        _check_finite(value)
    return value


def _check_finite(value: Any) -> None:
    """Raise :class:`NotFinite` for the first float of ``value`` (in document order) that
    is not finite."""
    # Each open container with the frame of its parent, so a pointer is made on a hit only.
    stack: list[tuple[Any, str | int | None, Any]] = [(value, None, None)]
    while stack:
        frame = stack.pop()
        node = frame[0]
        if isinstance(node, float):
            if not math.isfinite(node):
                raise NotFinite(_pointer(frame), node)
            continue
        if isinstance(node, dict):
            items: Any = node.items()
        elif isinstance(node, list):
            items = enumerate(node)
        else:
            continue
        children = [(v, k, frame) for k, v in items if isinstance(v, (dict, list, float))]
        stack.extend(reversed(children))


def _pointer(frame: tuple[Any, str | int | None, Any]) -> str:
    """The JSON pointer (RFC 6901) of a frame of :func:`_check_finite`."""
    keys: list[str] = []
    while frame[2] is not None:
        keys.append(str(frame[1]).replace("~", "~0").replace("/", "~1"))
        frame = frame[2]
    return "".join("/" + key for key in reversed(keys)) or "/"


def _loads(text: bytes | str) -> Any:
    """``json.loads(text)``, also for JSON nested up to :data:`MAX_DEPTH` deep."""
    try:
        return json.loads(text)
    except RecursionError:
        pass
    # One thread at a time: the recursion limit is shared by the whole interpreter.
    with _deep_lock:
        outcome: dict[str, Any] = {}

        def parse() -> None:
            try:
                outcome["value"] = json.loads(text)
            except BaseException as exc:  # handed to the calling thread below
                outcome["error"] = exc

        old_limit, old_stack = sys.getrecursionlimit(), threading.stack_size()
        sys.setrecursionlimit(max(old_limit, MAX_DEPTH + 200))
        try:
            threading.stack_size(_DEEP_STACK)
            thread = threading.Thread(target=parse, name="retime-deep-json", daemon=True)
            thread.start()
        finally:
            threading.stack_size(old_stack)
        try:
            thread.join()
        finally:
            sys.setrecursionlimit(old_limit)
    error = outcome.get("error")
    if isinstance(error, RecursionError):
        raise TooDeep(f"JSON nested more than {MAX_DEPTH} levels deep") from None
    if error is not None:
        raise error
    # The raised limit lets a little more than MAX_DEPTH through: the bound is this check.
    if depth(outcome["value"]) > MAX_DEPTH:
        raise TooDeep(f"JSON nested more than {MAX_DEPTH} levels deep")
    return outcome["value"]


_deep_lock = threading.Lock()


def copy_tree(value: Any) -> Any:
    """A deep copy of a JSON tree (dicts, lists and scalars), at any depth."""
    if not isinstance(value, (dict, list)):
        return value
    root: Any = {} if isinstance(value, dict) else []
    stack: list[tuple[Any, Any]] = [(value, root)]
    while stack:
        src, dst = stack.pop()
        items = src.items() if isinstance(src, dict) else enumerate(src)
        for key, item in items:
            if isinstance(item, (dict, list)):
                child: Any = {} if isinstance(item, dict) else []
                stack.append((item, child))
            else:
                child = item
            if isinstance(dst, dict):
                dst[key] = child
            else:
                dst.append(child)
    return root


def walk(value: Any) -> Iterator[Any]:
    """Every dict and list in a JSON tree, parents before children, in document order."""
    stack = [value]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            yield node
            children = list(node.values())
        elif isinstance(node, list):
            yield node
            children = node
        else:
            continue
        stack.extend(c for c in reversed(children) if isinstance(c, (dict, list)))


def depth(value: Any) -> int:
    """How deep containers nest in a JSON tree (a scalar is 0, ``[]`` is 1)."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict):
            node = node.values()
        elif not isinstance(node, list):
            continue
        deepest = max(deepest, level)
        stack.extend((c, level + 1) for c in node if isinstance(c, (dict, list)))
    return deepest


def _scalar(value: Any, ascii: bool = False) -> str:
    """One JSON scalar exactly as ``json.dumps`` writes it (NaN and infinities included)."""
    if isinstance(value, str):
        return encode_basestring_ascii(value) if ascii else encode_basestring(value)
    if value is None:
        return "null"
    if value is True:
        return "true"
    if value is False:
        return "false"
    if isinstance(value, int):
        return int.__repr__(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "Infinity" if value > 0 else "-Infinity"
        return float.__repr__(value)
    raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")


def dumps(value: Any, indent: int | None = None, ascii: bool = False) -> str:
    """``json.dumps(value, indent=indent, ensure_ascii=ascii)`` (compact separators without
    ``indent``), the same text at any depth."""
    # The standard encoder first: it raises RecursionError, never overflows the C stack, at
    # the recursion limit, so only a deep tree pays for the encoder below (and no tree pays
    # for a walk measuring its depth first).
    try:
        if indent is None:
            return json.dumps(value, separators=(",", ":"), ensure_ascii=ascii)
        return json.dumps(value, indent=indent, ensure_ascii=ascii)
    except RecursionError:
        return _dumps_deep(value, indent, ascii)


def _dumps_deep(value: Any, indent: int | None, ascii: bool) -> str:
    """:func:`dumps` without recursion."""
    string = encode_basestring_ascii if ascii else encode_basestring
    item_sep, key_sep = (",", ":") if indent is None else (",", ": ")
    out: list[str] = []
    # A stack of work: a container still to open, or a string to emit as it is.
    stack: list[tuple[Any, int] | str] = [(value, 0)]
    while stack:
        top = stack.pop()
        if isinstance(top, str):
            out.append(top)
            continue
        node, level = top
        if not isinstance(node, (dict, list)):
            out.append(_scalar(node, ascii))
            continue
        opener, closer = ("{", "}") if isinstance(node, dict) else ("[", "]")
        if not node:
            out.append(opener + closer)
            continue
        if indent is None:
            inner, outer = "", ""
        else:
            inner = "\n" + " " * (indent * (level + 1))
            outer = "\n" + " " * (indent * level)
        out.append(opener)
        work: list[tuple[Any, int] | str] = []
        pairs = node.items() if isinstance(node, dict) else ((None, v) for v in node)
        for i, (key, item) in enumerate(pairs):
            work.append((item_sep if i else "") + inner)
            if key is not None:
                if not isinstance(key, str):
                    raise TypeError(f"keys must be str, not {type(key).__name__}")
                work.append(string(key) + key_sep)
            work.append((item, level + 1))
        work.append(outer + closer)
        stack.extend(reversed(work))
    return "".join(out)
