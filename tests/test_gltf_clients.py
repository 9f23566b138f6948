"""The corpus outputs in real clients: the Khronos glTF-Validator and three.js (GLTFLoader +
AnimationMixer in Node), through tests/support/node_tools.py.

* Validator: no errors, and no warning the input did not already have, on every output
  (the corpus holds every output the glTF tests write; the others are byte-identical to one).
* three.js: every smoothed channel plays, through the interpolant and through the mixer, to
  within 1e-5 of ``retime.hermite.evaluate`` on eq. 8 at the quarter, mid and three-quarter
  points between keys; channels left alone play exactly as they did in the input.

Skipped only when ``node`` is not installed; with node but without tests/node/node_modules the
harness raises (run ``npm ci --prefix tests/node``).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from support import gltf_corpus, node_tools
from support import gltf_decode as dec
from support import gltf_expect as expect

from retime.hermite import evaluate

pytestmark = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for the validator)"
)

#: Synthetic inputs that are invalid on purpose (byteStride on animation accessors; integer
#: translation/scale outputs), with the errors the validator reports on them.
INVALID_INPUTS = {
    "strided": {"ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE": 2},
    "strided_scale": {"ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE": 2},
    "quantized": {"ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT": 3},
}
TOLERANCE = 1e-5
#: Corpus cases where the rule smooths nothing (they are validated, not played).
NOTHING_SMOOTHED = {"morph_default", "triangle", "triangle_embedded", "simple_skin", "sparse_mesh"}
CONSTANT = {"rigged_simple", "rigged_simple_glb", "rigged_figure"}  # their translations hold still


def codes(report, severity: int) -> Counter:
    return Counter(m["code"] for m in report["issues"]["messages"] if m["severity"] == severity)


@pytest.fixture(scope="module")
def corpus() -> gltf_corpus.Corpus:
    return gltf_corpus.corpus()


@pytest.fixture(scope="module")
def samples():
    return gltf_corpus.corpus_samples()


def test_only_the_deliberately_invalid_inputs_have_errors(corpus):
    errors = {
        name: dict(codes(gltf_corpus.report_for(path), node_tools.ERROR))
        for name, path in corpus.inputs.items()
    }
    assert {k: v for k, v in errors.items() if v} == INVALID_INPUTS


@pytest.mark.parametrize("name", gltf_corpus.CASE_NAMES)
def test_validator_no_errors_no_new_warnings(corpus, name):
    before = gltf_corpus.report_for(corpus.inputs[name])
    after = gltf_corpus.report_for(corpus.outputs[name])
    assert after["issues"]["truncated"] is False
    errors = codes(after, node_tools.ERROR)
    if name == "strided":  # the scale output keeps its (input's) byteStride; nothing new
        assert errors == Counter({"ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE": 1})
    else:
        assert errors == Counter(), node_tools.messages(after)
    new_warnings = codes(after, node_tools.WARNING) - codes(before, node_tools.WARNING)
    assert new_warnings == Counter(), node_tools.messages(after, node_tools.WARNING)
    # The validator saw the animations (it did not stop early on the container).
    assert after["info"]["animationCount"] == before["info"]["animationCount"]


def test_validator_reads_external_resources_of_the_moved_gltf(corpus):
    report = gltf_corpus.report_for(corpus.outputs["interp_elsewhere"])
    storage = {r["uri"]: r["storage"] for r in report["info"]["resources"]}
    (bin_uri,) = [u for u in storage if u.endswith(".bin")]  # Interp%20Moved.<hash>.bin
    assert bin_uri.startswith("Interp%20Moved.") and storage[bin_uri] == "external"
    (image_uri,) = [u for u in storage if u.endswith("l.jpg")]
    assert image_uri.startswith("../") and storage[image_uri] == "external"


def _three_track(sample, key: tuple[int, int]):
    found = [t for t in node_tools.find_tracks(sample, clip=key[0]) if t["channel"] == key[1]]
    assert len(found) == 1, (key, [t["name"] for t in found])
    return found[0]


PLAYED = [n for n in gltf_corpus.CASE_NAMES if n not in NOTHING_SMOOTHED]


def test_played_cases_are_those_with_smoothed_channels():
    assert set(gltf_corpus.played_cases()) == set(PLAYED)


@pytest.mark.parametrize("name", PLAYED)
def test_three_plays_smoothed_channels_as_eq_8(corpus, samples, name):
    case = gltf_corpus.BY_NAME[name]
    g = dec.load(corpus.outputs[name])
    before = dec.channels(dec.load(corpus.inputs[name]))
    sample = samples[f"out:{name}"]
    checked = 0
    bends = 0.0
    for key, ch in before.items():
        if not expect.smoothed_by_rule(ch, case.paths, case.include_step):
            continue
        track = _three_track(sample, key)
        assert track["interpolation"] == dec.CUBIC
        assert track["times"] == pytest.approx(gltf_corpus.pairwise_times(ch.times), abs=1e-9)
        implied = expect.implied_animations(before)
        cyclic = ch.animation in expect.loop_animations(before) or ch.animation in implied
        seam = {"closing": implied[ch.animation]} if ch.animation in implied else {}
        in_s, out_s = expect.expected_slopes(ch, cyclic=cyclic, **seam, **case.rule)
        times = ch.times.astype(np.float64)
        want, _ = evaluate(times, ch.values, in_s, out_s, track["times"])
        for mode in ("values", "mixerValues"):
            got = np.asarray(track[mode], dtype=np.float64)
            assert got.shape == want.shape, (key, mode)
            np.testing.assert_allclose(got, want, rtol=0, atol=TOLERANCE, err_msg=f"{key} {mode}")
        lerp = np.stack(
            [np.interp(track["times"], times, ch.values[:, i]) for i in range(ch.values.shape[1])],
            axis=1,
        )
        bends = max(bends, float(np.abs(want - lerp).max()))
        checked += 1
    assert checked >= 1
    assert len(dec.channels(g)) == len(before)
    if name in CONSTANT:  # its translation keys do not move: eq. 8 is the constant too
        assert bends == pytest.approx(0, abs=1e-6)
    else:
        assert bends > 1e-4  # the curves really differ from the straight lines


@pytest.mark.parametrize("name", gltf_corpus.REPLAYED_INPUTS)
def test_three_plays_channels_left_alone_as_before(corpus, samples, name):
    case = gltf_corpus.BY_NAME[name]
    before = dec.channels(dec.load(corpus.inputs[name]))
    kept = [
        k
        for k, ch in before.items()
        if not expect.smoothed_by_rule(ch, case.paths, case.include_step)
    ]
    assert kept
    for key in kept:
        old = _three_track(samples[f"in:{name}"], key)
        new = _three_track(samples[f"out:{name}"], key)
        assert new["interpolation"] == old["interpolation"]
        assert new["keyTimes"] == old["keyTimes"]
        for mode in ("values", "mixerValues"):
            assert new[mode] == old[mode], (key, mode)


def test_step_scale_sharing_an_output_with_linear_scale_still_steps(samples):
    """InterpolationTest's Step Scale and Linear Scale share input and output accessors: with
    --paths scale the linear one is smoothed, the step one still holds its keys."""
    sample = samples["out:interp_scale"]
    names = {c["name"]: c["index"] for c in sample["clips"]}
    (step,) = node_tools.find_tracks(sample, clip=names["Step Scale"])
    (linear,) = node_tools.find_tracks(sample, clip=names["Linear Scale"])
    assert step["interpolation"] == "STEP" and linear["interpolation"] == dec.CUBIC
    assert step["keyTimes"] == linear["keyTimes"]
    held = np.asarray(step["values"]).reshape(-1, 3, 3)  # 3 samples between each pair of keys
    assert np.all(held == held[:, :1])  # constant between keys
    assert not np.allclose(np.asarray(linear["values"]).reshape(-1, 3, 3), held)
