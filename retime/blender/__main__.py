"""``python -m retime.blender [-o retime_blender.zip]``: build the add-on's installable zip."""

from __future__ import annotations

import argparse
import sys

from .build import PACKAGE, build


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m retime.blender",
        description="Build the zip of retime's Blender add-on (glTF import with tangents), "
        "to install in Blender 4.2+ as an extension or a legacy add-on.",
    )
    ap.add_argument("-o", "--output", default=f"{PACKAGE}.zip", help="the zip to write")
    args = ap.parse_args(argv)
    try:
        path = build(args.output)
    except OSError as exc:
        print(f"retime: cannot write {args.output}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
