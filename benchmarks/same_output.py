"""Whether two checkouts of retime write the same bytes for the same inputs.

    python benchmarks/same_output.py OLD_ROOT [NEW_ROOT] [--extra FILE_OR_FOLDER ...]

Runs, in one child process per checkout (``PYTHONPATH=ROOT``):

* every glTF and GLB under ``fixtures/`` and the tests' synthetic files (strided views,
  shared samplers, sparse and quantised accessors) through a few option sets (``smooth`` by
  default, into the other container, with other tangent options and every path,
  ``reduce``, ``even``, ``bake``, and ``smooth``, ``reduce`` and ``even`` with LINEAR output),
  and ``smooth`` again on the first set's outputs;
* every USD layer under ``fixtures/`` (but ``hostile/``, made to crash pxr) through
  ``smooth`` baked, as splines (in its own format and as ``.usdc``), as an override layer,
  ``reduce``, ``even`` and ``bake``;
* any ``--extra`` files (the benchmark inputs) through ``smooth`` and ``reduce`` (USD:
  ``smooth`` baked and as splines).

Then it compares every file written, byte for byte, every error message and every track's
report. Speed work
must leave all of them equal. Prints one line per difference and a summary; exits 1 if
anything differs.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")

#: name -> (family, operation, output suffix: "same", "other" container or a suffix, options)
OPTION_SETS: dict[str, tuple[str, str, str, dict[str, Any]]] = {
    "smooth": ("glTF", "smooth", "same", {}),
    "smooth_other_container": ("glTF", "smooth", "other", {}),
    "smooth_options": (
        "glTF",
        "smooth",
        "same",
        {
            "method": "centripetal",
            "ends": "one-sided",
            "continuity": "velocity",
            "paths": ("translation", "scale", "weights"),
            "include_step": True,
        },
    ),
    "reduce": ("glTF", "reduce", "same", {}),
    "usd_samples": ("USD", "smooth", "same", {}),
    "usd_spline": ("USD", "smooth", "same", {"usd_output": "spline"}),
    "usd_spline_usdc": ("USD", "smooth", ".usdc", {"usd_output": "spline"}),
    "usd_override": ("USD", "smooth", ".usda", {"override": True}),
    "usd_reduce": ("USD", "reduce", "same", {}),
    "even": ("glTF", "even", "same", {}),
    "usd_even": ("USD", "even", "same", {}),
    "bake": ("glTF", "bake", "same", {}),
    "usd_bake": ("USD", "bake", "same", {}),
    "smooth_linear": ("glTF", "smooth", "same", {"interpolation": "linear"}),
    "reduce_linear": ("glTF", "reduce", "same", {"interpolation": "linear"}),
    "even_linear": ("glTF", "even", "same", {"interpolation": "linear"}),
}
EXTRA_SETS = ("smooth", "reduce", "usd_samples", "usd_spline")
#: What is compared of each track's report, beside its outcome.
REPORTED = ("target", "path", "label", "interpolation", "keys", "start", "end")
REPORTED += ("min_interval", "max_interval", "changed", "unchanged", "note")


def _family(path: Path) -> str:
    return "glTF" if path.suffix.lower() in GLTF_SUFFIXES else "USD"


def _inputs(extra: list[Path], synthetic: Path) -> tuple[list[Path], list[Path]]:
    """(the corpus: fixtures and synthetic files, the extra files)."""
    suffixes = GLTF_SUFFIXES + USD_SUFFIXES
    fixtures = sorted(
        p
        for p in (ROOT / "fixtures").rglob("*")
        if p.suffix.lower() in suffixes and "hostile" not in p.parts  # crash pxr on purpose
    )
    sys.path.insert(0, str(ROOT / "tests"))
    from support.gltf_synthetic import SYNTHETIC

    synthetic.mkdir(parents=True, exist_ok=True)
    made = [make(synthetic / name) for name, make in SYNTHETIC.items()]
    more = []
    for item in extra:
        found = item.rglob("*") if item.is_dir() else [item]
        more += sorted(p for p in found if p.suffix.lower() in suffixes)
    return fixtures + made, more


def _target(index: int, src: Path, out: Path, container: str) -> Path:
    suffix = src.suffix.lower()
    if container == "other":
        suffix = ".glb" if suffix == ".gltf" else ".gltf"
    elif container != "same":
        suffix = container
    return out / f"{index:04d}_{src.stem}{suffix}"


def _operation(retime: Any, op: str) -> Any:
    """The function running ``op`` on one file in the imported retime, or ``None`` if that
    checkout has no such operation: ``retime.OP_file`` where there is one, else
    ``run_file(OP, ...)`` (``bake`` has no function of its own)."""
    named = getattr(retime, f"{op}_file", None)
    if named is not None:
        return named
    from retime.operations import OPERATIONS

    if op not in OPERATIONS:
        return None
    return lambda src, dst, **kwargs: retime.run_file(op, src, dst, **kwargs)


def child(out: Path, corpus: list[Path], extra: list[Path]) -> None:
    """Run every option set on every input with the retime this process imports."""
    import retime

    # every operation either checkout has (an older one may lack the newer operations)
    ops = {op: _operation(retime, op) for op in ("smooth", "reduce", "even", "bake")}
    errors: dict[str, str] = {}
    reports: dict[str, list[dict[str, Any]]] = {}
    runs = 0

    def one(set_name: str, src: Path, dst: Path, op: str, kwargs: dict[str, Any]) -> None:
        nonlocal runs
        if ops[op] is None:
            return
        runs += 1
        try:
            result = ops[op](src, dst, **kwargs)
        except retime.RetimeError as exc:
            errors[f"{set_name}/{dst.name}"] = str(exc).replace(str(src), "SRC")
            return
        # each track's report as the JSON of --json would hold it (the verdict, spans), from
        # what every version's TrackReport offers (an outcome reads as a mapping)
        reports[f"{set_name}/{dst.name}"] = [
            {
                **{k: getattr(t, k) for k in REPORTED},
                "outcome": None if t.outcome is None else dict(t.outcome),
            }
            for t in result.tracks
        ]

    def run_set(set_name: str, inputs: list[Path], folder: Path) -> None:
        family, op, container, kwargs = OPTION_SETS[set_name]
        for index, src in enumerate(inputs):
            if _family(src) == family:
                one(set_name, src, _target(index, src, folder, container), op, kwargs)

    for set_name in OPTION_SETS:
        run_set(set_name, corpus, out / set_name)
    first = sorted((out / "smooth").glob("*.gl*"))
    for src in first:  # smoothing an output again: CUBICSPLINE inputs
        one("resmooth", src, out / "resmooth" / src.name, "smooth", {})
    for set_name in EXTRA_SETS:
        run_set(set_name, extra, out / f"extra_{set_name}")
    (out / "errors.json").write_text(json.dumps({"runs": runs, "errors": errors}, indent=1))
    (out / "reports.json").write_text(json.dumps(reports, indent=1, sort_keys=True))


def _run_child(root: Path, out: Path, corpus: list[Path], extra: list[Path]) -> None:
    env = dict(os.environ, PYTHONPATH=str(root))
    listing = out.with_suffix(".inputs.json")
    listing.write_text(
        json.dumps({"corpus": list(map(str, corpus)), "extra": list(map(str, extra))})
    )
    subprocess.run(
        [sys.executable, __file__, "--child", str(out), str(listing)], env=env, check=True
    )


def _files(folder: Path) -> dict[str, Path]:
    return {str(p.relative_to(folder)): p for p in folder.rglob("*") if p.is_file()}


def compare(old: Path, new: Path) -> tuple[int, list[str]]:
    """(files compared, the differences) between two output folders."""
    a, b = _files(old), _files(new)
    problems = [f"only in old: {n}" for n in sorted(a.keys() - b.keys())]
    problems += [f"only in new: {n}" for n in sorted(b.keys() - a.keys())]
    same = sorted(a.keys() & b.keys())
    problems += [f"differs: {n}" for n in same if not filecmp.cmp(a[n], b[n], shallow=False)]
    return len(same), problems


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:  # one checkout's runs: --child OUT LISTING
        listing = json.loads(Path(argv[2]).read_text())
        child(
            Path(argv[1]), [Path(p) for p in listing["corpus"]], [Path(p) for p in listing["extra"]]
        )
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the checkout to compare against (main)")
    parser.add_argument("new", type=Path, nargs="?", default=ROOT, help="default: this one")
    parser.add_argument("--extra", type=Path, action="append", default=[], help="more inputs")
    parser.add_argument("--work", type=Path, help="keep the outputs here (default: a temp dir)")
    args = parser.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="retime-same-output-"))
    for name in ("old", "new"):
        shutil.rmtree(work / name, ignore_errors=True)
    corpus, extra = _inputs(args.extra, work / "synthetic")
    for name, root in (("old", args.old), ("new", args.new)):
        (work / name).mkdir(parents=True)
        _run_child(root.resolve(), work / name, corpus, extra)
    count, problems = compare(work / "old", work / "new")
    runs = json.loads((work / "new" / "errors.json").read_text())
    for line in problems:
        print(line)
    print(
        f"{len(corpus)} corpus inputs, {len(extra)} extra inputs, {runs['runs']} runs, "
        f"{len(runs['errors'])} of them refused (the messages are compared too); {count} "
        f"files compared (errors.json and reports.json included), {len(problems)} differences; "
        f"outputs in {work}"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
