"""retime reduce's compact defaults against the anchors: bytes and errors, with the peers.

Runs ``retime reduce`` (the console script on PATH, or ``--retime``) on each asset with the
settings below, measures every output with the anchor evaluator (:mod:`measure`, which shares
no code with retime), and prints one Markdown table per asset with the peers' rows of
``results.json`` (gltf-transform, gltfpack, ozz-animation: measured by ``run.py``, same
inputs). Writes ``compact.json`` beside this file. Distances are printed in mm (Fox:
thousandths of a unit).

    python benchmarks/anchors/compact.py --asset CesiumMan=PATH --asset Fox=PATH \\
        --asset armature=fixtures/blender/armature_sampled.glb ...
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import measure

HERE = Path(__file__).resolve().parent

#: The retime runs: a label and its options.
RUNS = {
    "retime default (object 0.3 mm at 10 cm, int16)": [],
    "retime --error local (int16)": ["--error", "local"],
    "retime --error local --rotations float (last session's default)": [
        "--error",
        "local",
        "--rotations",
        "float",
    ],
    "retime --tolerance 1e-4 (object, int16)": ["--tolerance", "1e-4"],
    "retime --tolerance 1e-4 --shell 0.03 (ACL's budget)": [
        "--tolerance",
        "1e-4",
        "--shell",
        "0.03",
    ],
    "retime --tolerance 0.1 --shell 10 (Fox in its units)": ["--tolerance", "0.1", "--shell", "10"],
    "retime --tolerance 0.03 --shell 10 (Fox: the default read as centimetres)": [
        "--tolerance",
        "0.03",
        "--shell",
        "10",
    ],
    "retime --tolerance 0.0783 --shell 7.83 (Fox: ozz's budget scaled as the default is)": [
        "--tolerance",
        "0.0783",
        "--shell",
        "7.83",
    ],
    "retime --tolerance 6e-4 (armature: its Root's share leaves room for int16)": [
        "--tolerance",
        "6e-4",
    ],
}

#: The runs made on one asset only: the label's asset.
ONLY = {label: "Fox" for label in RUNS if "Fox" in label} | {
    label: "armature" for label in RUNS if "armature:" in label
}

#: The peers' rows of results.json shown beside retime's.
PEERS = (
    "gltf-transform resample (1e-4)",
    "gltfpack default (30 Hz, 16/12/16 bit)",
    "gltfpack -af 0 (no resampling)",
    "ozz-animation (1 mm at 10 cm)",
)

COLUMNS = ("skinned_max", "joint_max", "shell_3cm_max", "shell_10cm_max")


def run(retime: str, src: Path, options: list[str], out: Path) -> None:
    subprocess.run([retime, "reduce", str(src), "-o", str(out), "-q", *options], check=True)


def row(label: str, result: dict) -> str:
    keys = result["at_keys"]
    cells = [f"{1000 * keys[c]:.3g}" for c in COLUMNS]
    return f"| {label} | {result['bytes']:,} | {result['keys']:,} | " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--asset", action="append", default=[], metavar="NAME=PATH")
    parser.add_argument("--retime", default="retime")
    parser.add_argument(
        "--tables", action="store_true", help="print the tables of compact.json, run nothing"
    )
    args = parser.parse_args()
    peers = json.loads((HERE / "results.json").read_text())
    found: dict[str, dict[str, dict]] = {}
    if args.tables:
        found = json.loads((HERE / "compact.json").read_text())
        args.asset = []
    with tempfile.TemporaryDirectory() as work:
        for spec in args.asset:
            name, path = spec.split("=", 1)
            src = Path(path)
            found[name] = {}
            for label, options in RUNS.items():
                if ONLY.get(label, name) != name:
                    continue
                out = Path(work) / f"{name}-{len(found[name])}.glb"
                run(args.retime, src, options, out)
                found[name][label] = measure.measure_gltf(src, out)
    if not args.tables:
        (HERE / "compact.json").write_text(json.dumps(found, indent=1) + "\n")
    header = (
        "| run | anim bytes | keys | skinned max k | joint max k | 3 cm shell max k "
        "| 10 cm shell max k |"
    )
    for name, results in found.items():
        print(f"\n### {name}\n\n{header}\n|---|--:|--:|--:|--:|--:|--:|")
        for label, result in results.items():
            print(row(label, result))
        for label in PEERS:
            if "at_keys" in peers.get(name, {}).get(label, {}):
                print(row(f"{label} (results.json)", peers[name][label]))


if __name__ == "__main__":
    main()
