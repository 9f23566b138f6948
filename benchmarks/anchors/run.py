"""Run retime reduce and its peers on real assets and measure them with the anchor evaluator.

Usage (from the repository root, ``npm ci --prefix benchmarks`` done)::

    python benchmarks/anchors/run.py --asset CesiumMan=PATH/CesiumMan.glb \\
        --asset Fox=PATH/Fox.glb --asset armature=fixtures/blender/armature_sampled.glb \\
        [--reference NAME=PATH] [--ozz DIR] [--write-times DIR] [--work DIR] [--out FILE]

For each asset it runs every tool (:data:`RETIME_RUNS`, gltf-transform resample,
:data:`GLTFPACK_RUNS`) into ``--work``, measures the output
against the input (:func:`measure.measure_gltf`), and prints one Markdown table per asset.

ozz-animation is not run from here (its code is not part of this repository): ``--write-times
DIR`` writes, per asset, the times at which to sample (``DIR/NAME/animI.keys.times``,
``.mids.times``) and ``DIR/NAME/animations.txt`` (index and name per line); the dumps that
ozz's sampler writes from them are read back with ``--ozz DIR``
(``DIR/NAME/animI.keys.dump``, ``.mids.dump``). ANCHORS.md says how they are made.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gltf_eval as ge  # noqa: E402
import measure  # noqa: E402
import numpy as np  # noqa: E402

BENCH = HERE.parent

# name -> argv after the tool (IN and OUT are substituted).
RETIME_RUNS = {
    "retime default (0.1 mm, 0.05°)": [],
    "retime 0.01 mm, 0.005°": ["--tolerance", "1e-5", "--angle-tolerance", "0.005"],
    "retime 0.3 mm, 0.15°": ["--tolerance", "3e-4", "--angle-tolerance", "0.15"],
    "retime 1 mm, 0.5°": ["--tolerance", "1e-3", "--angle-tolerance", "0.5"],
}
GLTFPACK_RUNS = {
    "gltfpack default (30 Hz, 16/12/16 bit)": [],
    "gltfpack -af 0 (no resampling)": ["-af", "0"],
    "gltfpack -ar 16 (16-bit rotations)": ["-ar", "16"],
    "gltfpack -af 24 (resampled at 24 Hz)": ["-af", "24"],
}


def npx(*args: str) -> list[str]:
    """The argv of a Node CLI installed in benchmarks/node_modules."""
    return ["npx", "--no-install", "--prefix", str(BENCH), *args]


def commands(retime: str, src: Path, work: Path) -> dict[str, tuple[list[str], Path]]:
    """Every tool run on ``src``: name -> (argv, output path)."""
    runs: dict[str, tuple[list[str], Path]] = {}
    for i, (name, extra) in enumerate(RETIME_RUNS.items()):
        out = work / f"retime{i}.glb"
        runs[name] = ([retime, "reduce", str(src), "-o", str(out), "-q", *extra], out)
    out = work / "gltf-transform-resample.glb"
    runs["gltf-transform resample (1e-4)"] = (
        npx("gltf-transform", "resample", str(src), str(out)),
        out,
    )
    for i, (name, extra) in enumerate(GLTFPACK_RUNS.items()):
        out = work / f"gltfpack{i}.glb"
        runs[name] = (npx("gltfpack", "-i", str(src), "-o", str(out), *extra), out)
    return runs


def write_times(name: str, src: Path, folder: Path) -> None:
    """The sample times of every animation of ``src``, for the ozz sampler."""
    d = folder / name
    d.mkdir(parents=True, exist_ok=True)
    anims = ge.animations(ge.Document(src))
    lines = []
    for i, anim in enumerate(anims):
        keys, mids = measure.sample_times(anim)
        np.savetxt(d / f"anim{i}.keys.times", keys, fmt="%.9g")
        np.savetxt(d / f"anim{i}.mids.times", mids, fmt="%.9g")
        lines.append(f"{i} {anim.name}")
    (d / "animations.txt").write_text("\n".join(lines) + "\n")


def ozz_row(name: str, src: Path, folder: Path) -> dict[str, object] | None:
    """ozz's measures from the dumps in ``folder/name``, or None when there are none."""
    d = folder / name
    if not (d / "animations.txt").is_file():
        return None
    dumps = []
    for line in (d / "animations.txt").read_text().splitlines():
        i, anim_name = line.split(" ", 1)
        dumps.append((anim_name, d / f"anim{i}.keys.dump", d / f"anim{i}.mids.dump"))
    if not all(k.is_file() and m.is_file() for _, k, m in dumps):
        return None
    return measure.measure_ozz(src, dumps)


def fmt_len(x: float) -> str:
    """A distance in scene units, in mm (1 unit = 1 m)."""
    mm = x * 1000
    if mm == 0:
        return "0"
    if mm < 0.001:
        return f"{mm:.1e}"
    return f"{mm:.3g}"


def table(name: str, rows: dict[str, dict[str, object]]) -> str:
    """One Markdown table of an asset's rows."""
    head = (
        f"### {name}\n\n"
        "Distances in mm of scene units (glTF: 1 unit = 1 m). k = at input key times, "
        "m = at midpoints between them.\n\n"
        "| tool | anim bytes | keys | skinned max k | skinned p99 k | skinned max m | "
        "joint max k | joint max m | 3 cm shell max k | 10 cm shell max k | 10 cm shell max m |\n"
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|\n"
    )
    body = []
    for tool, r in rows.items():
        if "error" in r:
            body.append(f"| {tool} | failed: {r['error']} |" + " |" * 9)
            continue
        k, m = r["at_keys"], r["at_mids"]
        has_skin = r.get("skinned", True)
        sk = (
            [fmt_len(k["skinned_max"]), fmt_len(k["skinned_p99"]), fmt_len(m["skinned_max"])]
            if has_skin
            else ["n/a"] * 3
        )
        keys = "" if r["keys"] is None else f"{r['keys']:,}"
        body.append(
            f"| {tool} | {r['bytes']:,} | {keys} | "
            + " | ".join(sk)
            + f" | {fmt_len(k['joint_max'])} | {fmt_len(m['joint_max'])}"
            + f" | {fmt_len(k['shell_3cm_max'])} | {fmt_len(k['shell_10cm_max'])}"
            + f" | {fmt_len(m['shell_10cm_max'])} |"
        )
    return head + "\n".join(body) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--asset", action="append", required=True, help="NAME=PATH (repeatable)")
    ap.add_argument("--retime", default="retime", help="the retime executable (default: retime)")
    ap.add_argument("--work", default=str(BENCH / "work" / "anchors"), help="outputs folder")
    ap.add_argument("--out", default=str(HERE / "results.json"), help="results JSON")
    ap.add_argument(
        "--reference",
        action="append",
        default=[],
        help="NAME=PATH: also measure NAME's outputs against the curves in PATH (e.g. a "
        "Blender scene's unsampled export), at NAME's input times",
    )
    ap.add_argument("--ozz", help="folder of ozz dumps (see ANCHORS.md)")
    ap.add_argument("--write-times", help="write the ozz sample times here and stop")
    args = ap.parse_args(argv)
    assets = dict(a.split("=", 1) for a in args.asset)
    references = dict(a.split("=", 1) for a in args.reference)
    if args.write_times:
        for name, path in assets.items():
            write_times(name, Path(path), Path(args.write_times))
        return 0
    results: dict[str, dict[str, dict[str, object]]] = {}
    for name, path in assets.items():
        src = Path(path).resolve()
        work = Path(args.work) / name
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        has_skin = bool(ge.skinned_meshes(ge.Document(src)))
        rows: dict[str, dict[str, object]] = {"input": measure.measure_gltf(src, src)}
        if name in references:
            vs = measure.measure_gltf(src, src, references[name])
            rows["input"]["vs_reference"] = {"at_keys": vs["at_keys"], "at_mids": vs["at_mids"]}
        for tool, (cmd, out) in commands(args.retime, src, work).items():
            proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
            if proc.returncode != 0 or not out.is_file():
                err = (proc.stderr or proc.stdout).strip().splitlines()
                rows[tool] = {"error": err[-1] if err else f"exit {proc.returncode}"}
                continue
            rows[tool] = {**measure.measure_gltf(src, out), "command": cmd}
            if name in references:
                vs = measure.measure_gltf(src, out, references[name])
                rows[tool]["vs_reference"] = {"at_keys": vs["at_keys"], "at_mids": vs["at_mids"]}
        if args.ozz:
            row = ozz_row(name, src, Path(args.ozz))
            rows["ozz-animation (1 mm at 10 cm)"] = row or {"error": "no dumps"}
        for r in rows.values():
            r["skinned"] = has_skin
        results[name] = rows
        print(table(name, rows), flush=True)
        if name in references:
            ref_rows = {
                t: {**r, **r["vs_reference"]} for t, r in rows.items() if "vs_reference" in r
            }
            print(table(f"{name}, against {Path(references[name]).name}", ref_rows), flush=True)
    Path(args.out).write_text(json.dumps(results, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
