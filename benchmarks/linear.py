"""``--interpolation linear`` against ``gltf-transform resample``: LINEAR keys and their error.

    python benchmarks/linear.py [--out FILE.json]

On Blender's sampled exports (``fixtures/blender/*_sampled.glb``: a cube, a camera and its
target, a 3-bone armature, the 32-bone rig of ``make_rig.py``) and CesiumMan, this runs
``retime reduce --interpolation linear --error local`` (per-channel tolerances, the errors
this measures: 0.1 mm, 0.05°, 1e-4 scale by default) and
``gltf-transform resample`` (its default ``--tolerance 1e-4``, per component), both of which
write LINEAR keys, and measures each output's

* ``keys``: the sum over animation channels of the sampler input counts;
* the worst deviation from the input at every quarter frame of 24 fps and at every input key
  time, by ``reduce.py``'s evaluator (pygltflib decode and the glTF formulas, slerp for
  rotations): translation in metres, rotation in degrees, scale as a distance.

A third row per input runs retime with the worst translation, rotation and scale errors of
``resample``'s output as its tolerances (:data:`LEAST` where one is 0): the key counts at
equal or smaller error. Prints a
markdown table (the one in benchmarks/README.md) and writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from reduce import BIN, MODELS, RETIME, ROOT, angle_deg, evaluate, read, timed  # noqa: E402

INPUTS = {
    "blender object": ROOT / "fixtures/blender/object_sampled.glb",
    "blender camera": ROOT / "fixtures/blender/camera_sampled.glb",
    "blender armature": ROOT / "fixtures/blender/armature_sampled.glb",
    "blender rig, 32 bones": ROOT / "fixtures/blender/rig32_sampled.glb",
    "CesiumMan": MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb",
}
TOOLS = {
    "retime reduce --interpolation linear": lambda i, o: [
        *RETIME,
        "reduce",
        str(i),
        "-o",
        str(o),
        "-q",
        "--interpolation",
        "linear",
        "--error",
        "local",  # per-channel tolerances: the errors measured here, resample's kind
    ],
    "gltf-transform resample": lambda i, o: [
        str(BIN / "gltf-transform"),
        "resample",
        str(i),
        str(o),
        "--tolerance",
        "1e-4",
    ],
}
PATHS = ("translation", "rotation", "scale")


def worst(src: dict[str, Any], dst: dict[str, Any]) -> dict[str, float]:
    """Worst deviation of ``dst`` from ``src`` at every quarter frame and key time."""
    found = dict.fromkeys(PATHS, 0.0)
    for key, (interp, t, out) in src["channels"].items():
        path = key[2]
        if path not in found:
            continue
        at = np.union1d(t, np.arange(t[0], t[-1], 1.0 / 96.0))
        original = evaluate(interp, path, t, out, at)
        d_interp, d_t, d_out = dst["channels"][key]
        played = evaluate(d_interp, path, d_t, d_out, at)
        if path == "rotation":
            err = angle_deg(played, original)
        else:
            err = np.linalg.norm(played - original, axis=1)
        found[path] = max(found[path], float(err.max()))
    return found


def compare(work: Path) -> list[dict[str, Any]]:
    rows = []
    for name, src in INPUTS.items():
        before = read(src)
        rows.append({"input": name, "tool": "input", "keys": before["keys"]})
        tools = dict(TOOLS)
        for tool in [*TOOLS, AT_EQUAL]:
            make = tools[tool]
            dst = work / f"{src.stem}.{len(rows)}.glb"
            argv = make(src, dst)
            seconds, _ = timed(argv)
            after = read(dst)
            rows.append(
                {
                    "input": name,
                    "tool": tool,
                    "keys": after["keys"],
                    "seconds": seconds,
                    "worst": worst(before, after),
                }
            )
            if tool == "gltf-transform resample":
                tools[AT_EQUAL] = _at(rows[-1]["worst"])
    return rows


#: retime with resample's own worst errors as its tolerances.
AT_EQUAL = "retime, tolerances = resample's worst error"

#: The tolerance given where resample's worst error is 0 (retime refuses a tolerance of 0):
#: far below float32's resolution of any of these files.
LEAST = 1e-12


def _at(error: dict[str, float]) -> Any:
    tolerances = []
    for flag, path in (
        ("--tolerance", "translation"),
        ("--angle-tolerance", "rotation"),
        ("--scale-tolerance", "scale"),
    ):
        tolerances += [flag, repr(error[path] if error[path] > 0 else LEAST)]

    def make(i: Path, o: Path) -> list[str]:
        return [*TOOLS["retime reduce --interpolation linear"](i, o), *tolerances]

    return make


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| input | tool | keys | worst translation (m) | worst rotation (°) | worst scale |",
        "|---|---|--:|--:|--:|--:|",
    ]
    for r in rows:
        w = r.get("worst")
        cells = ["", "", ""] if w is None else [f"{w[p]:.2g}" for p in PATHS]
        lines.append(f"| {r['input']} | {r['tool']} | {r['keys']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="write the rows as JSON here")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rows = compare(Path(tmp))
    print(markdown(rows))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
