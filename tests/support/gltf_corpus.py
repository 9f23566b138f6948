"""The outputs the glTF tests share, built once per test session.

:data:`CASES` lists each real and made fixture (and each synthetic file) smoothed with the
option sets the tests need; :func:`corpus` runs them all in-process through
``retime.smooth_file``; :func:`corpus_reports` and :func:`corpus_samples` get their
Khronos validator reports and three.js samples, so that every output is validated and
played without paying for a Node start-up per test.
"""

from __future__ import annotations

import atexit
import functools
import itertools
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from conftest import FIXTURES

from support import node_tools
from support.gltf_decode import channels, file_hashes, files_of, load, sha
from support.gltf_expect import smoothed_by_rule
from support.gltf_synthetic import SYNTHETIC


@dataclass(frozen=True)
class Case:
    """One ``smooth`` run of the corpus: input, output path (relative), options."""

    name: str
    src: str  # relative to fixtures/, or "synthetic/NAME" (built), or "case:NAME" (an output)
    dst: str
    options: tuple[tuple[str, Any], ...] = ()

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.options)

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(self.kwargs.get("paths", ("translation",)))

    @property
    def include_step(self) -> bool:
        return bool(self.kwargs.get("include_step", False))

    @property
    def rule(self) -> dict[str, Any]:
        kw = self.kwargs
        out = {"rule": kw.get("method", "frame-aware"), "ends": kw.get("ends", "zero")}
        out["continuity"] = kw.get("continuity", "shape")
        return out


def _m(model: str, variant: str, name: str | None = None) -> str:
    return f"gltf-sample-assets/Models/{model}/{variant}/{name or model}" + (
        ".glb" if variant == "glTF-Binary" else ".gltf"
    )


SCALE = (("paths", ("translation", "scale")),)
WEIGHTS = (("paths", ("weights",)),)
#: The Khronos samples are baked (a key at every frame), which ``smooth`` leaves alone by
#: default: these cases test the smoothing itself on real data, so they ask for it.
BAKED = (("include_baked", True),)

CASES = [
    Case("interp_gltf", _m("InterpolationTest", "glTF"), "interp/InterpolationTest.gltf"),
    Case("interp_glb", _m("InterpolationTest", "glTF-Binary"), "interp_glb/Interp.glb"),
    Case("interp_scale", _m("InterpolationTest", "glTF"), "interp_scale/Interp.glb", SCALE),
    Case(
        "interp_step",
        _m("InterpolationTest", "glTF"),
        "interp_step/Interp.gltf",
        (*SCALE, ("include_step", True)),
    ),
    Case(
        "interp_elsewhere",
        _m("InterpolationTest", "glTF"),
        "elsewhere/deeper/Interp Moved.gltf",
    ),
    Case("box_glb", _m("BoxAnimated", "glTF-Binary"), "box_glb/Box.glb"),
    Case("box_glb_to_gltf", _m("BoxAnimated", "glTF-Binary"), "box_glb_to_gltf/Box.gltf"),
    Case("box_gltf_to_glb", _m("BoxAnimated", "glTF"), "box_gltf_to_glb/Box.glb"),
    Case("box_embedded", _m("BoxAnimated", "glTF-Embedded"), "box_embedded/Box.gltf"),
    Case("cesium", _m("CesiumMan", "glTF-Binary"), "cesium/CesiumMan.glb", BAKED),
    Case("fox", _m("Fox", "glTF-Binary"), "fox/Fox.glb", BAKED),
    Case("fox_gltf", _m("Fox", "glTF-Binary"), "fox_gltf/Fox.gltf", BAKED),
    Case("rigged_simple", _m("RiggedSimple", "glTF"), "rigged_simple/RiggedSimple.gltf", BAKED),
    Case("rigged_simple_glb", _m("RiggedSimple", "glTF-Binary"), "rigged_simple_glb/RS.glb", BAKED),
    Case("rigged_figure", _m("RiggedFigure", "glTF-Binary"), "rigged_figure/RiggedFigure.glb"),
    Case(
        "morph_weights",
        _m("AnimatedMorphCube", "glTF"),
        "morph_weights/Morph.gltf",
        (*WEIGHTS, *BAKED),
    ),
    Case(
        "morph_quantized",
        _m("AnimatedMorphCube", "glTF-Quantized"),
        "morph_quantized/Morph.gltf",
        (*WEIGHTS, *BAKED),
    ),
    Case("morph_default", _m("AnimatedMorphCube", "glTF-Binary"), "morph_default/Morph.glb"),
    Case("triangle", _m("AnimatedTriangle", "glTF"), "triangle/Triangle.gltf"),
    Case("triangle_embedded", _m("AnimatedTriangle", "glTF-Embedded"), "tri_emb/Triangle.gltf"),
    Case("simple_skin", _m("SimpleSkin", "glTF-Embedded"), "simple_skin/SimpleSkin.glb"),
    Case("sparse_mesh", _m("SimpleSparseAccessor", "glTF"), "sparse_mesh/Sparse.gltf"),
    Case("paper", "made/paper_experiment.gltf", "paper/paper.gltf"),
    Case("paper_uneven", "made/paper_uneven.gltf", "paper_uneven/paper_uneven.glb"),
    Case(
        "paper_uneven_options",
        "made/paper_uneven.gltf",
        "paper_uneven_options/p.gltf",
        (("method", "centripetal"), ("ends", "one-sided"), ("continuity", "velocity")),
    ),
    Case("every", "made/every_channel.gltf", "every/every_channel.gltf"),
    Case(
        "every_all",
        "made/every_channel.gltf",
        "every_all/every_channel.glb",
        (*SCALE, ("include_step", True)),
    ),
    Case("strided", "synthetic/strided.gltf", "strided/strided.gltf"),
    Case("strided_scale", "synthetic/strided.gltf", "strided_scale/strided.glb", SCALE),
    Case("shared", "synthetic/shared.gltf", "shared_sampler/shared.gltf"),
    Case(
        "shared_step", "synthetic/shared.gltf", "shared_step/shared.glb", (("include_step", True),)
    ),
    Case("sparse_anim", "synthetic/sparse.gltf", "sparse_anim/sparse.gltf"),
    Case("quantized", "synthetic/quantized.gltf", "quantized/quantized.glb", SCALE),
    Case("resmooth_fox", "case:fox", "resmooth_fox/Fox.glb", BAKED),
    Case(
        "resmooth_interp",
        "case:interp_step",
        "resmooth_interp/Interp.gltf",
        (*SCALE, ("include_step", True)),
    ),
    Case(
        "resmooth_every",
        "case:every_all",
        "resmooth_every/every_channel.glb",
        (*SCALE, ("include_step", True)),
    ),
]
CASE_NAMES = [c.name for c in CASES]
BY_NAME = {c.name: c for c in CASES}


@dataclass
class Corpus:
    root: Path
    inputs: dict[str, Path]  # case name -> input file
    outputs: dict[str, Path]  # case name -> output file
    results: dict[str, Any]  # case name -> retime FileResult
    hashes_before: dict[str, str]  # every input file (and its .bin/images) before the runs
    hashes_after: dict[str, str]


def _cleanup(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


@functools.lru_cache(maxsize=1)
def corpus() -> Corpus:
    """Run every :data:`CASES` entry once (in-process, through ``retime.smooth_file``)."""
    import retime

    root = Path(tempfile.mkdtemp(prefix="retime-gltf-corpus-"))
    atexit.register(_cleanup, root)
    (root / "synthetic").mkdir()
    for name, make in SYNTHETIC.items():
        make(root / "synthetic" / name)
    inputs: dict[str, Path] = {}
    for case in CASES:
        if case.src.startswith("case:"):
            continue
        base = root if case.src.startswith("synthetic/") else FIXTURES
        inputs[case.name] = base / case.src
    watched = sorted({f for p in inputs.values() for f in files_of(p)})
    before = file_hashes(watched)
    outputs, results = {}, {}
    for case in CASES:
        if case.src.startswith("case:"):
            inputs[case.name] = outputs[case.src[5:]]
        dst = root / "out" / case.dst
        results[case.name] = retime.smooth_file(inputs[case.name], dst, **case.kwargs)
        outputs[case.name] = dst
    return Corpus(root, inputs, outputs, results, before, file_hashes(watched))


@functools.lru_cache(maxsize=1)
def corpus_reports() -> dict[str, dict[str, Any]]:
    """Validator reports of every corpus input and output, in one Node run."""
    c = corpus()
    files = sorted({*c.inputs.values(), *c.outputs.values()})
    return node_tools.validate_many(files)


def report_for(path: Path) -> dict[str, Any]:
    return corpus_reports()[str(Path(path).resolve())]


@functools.lru_cache(maxsize=1)
def corpus_samples() -> dict[str, dict[str, Any]]:
    """three.js samples (interpolant and mixer, between keys) of every corpus output and of
    the inputs of the cases whose unsmoothed channels are compared with the input's playback."""
    c = corpus()
    jobs = {f"out:{name}": c.outputs[name] for name in played_cases()}
    jobs.update({f"in:{name}": c.inputs[name] for name in REPLAYED_INPUTS})

    def identity(path: Path) -> str:
        # Self-contained files with the same bytes play the same: sample them once.
        return sha(path.read_bytes()) if files_of(path) == [path] else str(path)

    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        futures: dict[str, Any] = {}
        for path in jobs.values():
            if identity(path) not in futures:
                futures[identity(path)] = pool.submit(
                    node_tools.three_sample, path, "between", "both"
                )
        return {key: futures[identity(path)].result() for key, path in jobs.items()}


def played_cases() -> list[str]:
    """Cases with a channel the rule smooths, or whose kept channels are compared in three."""
    c = corpus()
    return [
        case.name
        for case in CASES
        if case.name in REPLAYED_INPUTS
        or any(
            smoothed_by_rule(ch, case.paths, case.include_step)
            for ch in channels(load(c.inputs[case.name])).values()
        )
    ]


#: Cases whose input is also played by three, to compare the channels left alone.
REPLAYED_INPUTS = ("interp_scale", "every", "shared", "sparse_anim", "quantized", "box_glb")


def pairwise_times(times: np.ndarray) -> list[float]:
    """Quarter, mid and three-quarter points between consecutive keys (as sample.mjs)."""
    out: list[float] = []
    for t0, t1 in itertools.pairwise(times.astype(np.float64)):
        d = t1 - t0
        out += [t0 + 0.25 * d, t0 + 0.5 * d, t0 + 0.75 * d]
    return out
