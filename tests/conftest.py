"""Paths and the corpus of real files that the tests share, and the session-wide fixtures.

Test modules and the helpers in ``tests/support/`` import the constants from here
(``from conftest import MADE, MODELS``): pytest puts this folder on ``sys.path``, so the
module pytest loaded is the one they get.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from support.blender import Blender
    from support.cli import Mixed

# ---- folders ------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]  # the repository
TESTS = ROOT / "tests"
BENCHMARKS = ROOT / "benchmarks"
FIXTURES = ROOT / "fixtures"
MADE = FIXTURES / "made"  # hand-made glTF files (fixtures/made/make_fixtures.py)
MODELS = FIXTURES / "gltf-sample-assets" / "Models"  # real glTF sample models
USD_FIXTURES = FIXTURES / "usd"
USD_MADE = USD_FIXTURES / "made"  # hand-made USD stages (fixtures/usd/make_fixtures.py)
OPENUSD = USD_FIXTURES / "OpenUSD"  # real stages from the OpenUSD repository
OPENUSD_TESTENV = OPENUSD / "pxr" / "usdImaging" / "usdImagingGL" / "testenv"
USD_WG = USD_FIXTURES / "usd-wg-assets"  # real stages from the USD working group's assets
BLENDER_FIXTURES = FIXTURES / "blender"  # Blender's own exports (fixtures/blender/README.md)

# ---- the corpus of real and made files ----------------------------------------------------------

#: Every real glTF sample file (MODEL/VARIANT/FILE.gltf or .glb).
GLTF_REAL = sorted(MODELS.glob("*/*/*.gl*"))
#: Every hand-made glTF fixture.
GLTF_MADE = sorted(MADE.glob("*.gltf"))

BOX_GLB = MODELS / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb"
BOX_GLTF = MODELS / "BoxAnimated" / "glTF" / "BoxAnimated.gltf"
BOX_EMBEDDED = MODELS / "BoxAnimated" / "glTF-Embedded" / "BoxAnimated.gltf"
INTERP_GLTF = MODELS / "InterpolationTest" / "glTF" / "InterpolationTest.gltf"
CESIUM_GLB = MODELS / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
FOX_GLB = MODELS / "Fox" / "glTF-Binary" / "Fox.glb"

#: Real USD stages with translate animation (fixtures/usd/README.md), by a short id, relative
#: to ``USD_FIXTURES``.
USD_REAL_ANIMATED = {
    "dancing_cubes": "OpenUSD/extras/usd/examples/usdDancingCubesExample/testenv/"
    "testUsdDancingCubesExample/baseline/newDynamicContents.usda",
    "clip_sphere": "OpenUSD/pxr/usd/usd/testenv/testUsdFlattenLayerStack/clip_moving_sphere.usda",
    "motion_blur": "OpenUSD/pxr/usdImaging/bin/usdrecord/testenv/MotionBlurTest/motionBlur.usda",
    "camera": "OpenUSD/pxr/usdImaging/usdImagingGL/testenv/testUsdImagingGLAnimatedCamera/"
    "cameraMoving.usda",
    "light": "OpenUSD/pxr/usdImaging/usdImagingGL/testenv/testUsdImagingGLAnimatedLights/"
    "lightMoving.usda",
    "cubes": "OpenUSD/pxr/usdImaging/usdImagingGL/testenv/testUsdImagingGLComposite/"
    "moving_cubes.usda",
    "instancer": "OpenUSD/pxr/usdImaging/usdImagingGL/testenv/testUsdImagingGLPointInstancer/"
    "pi_pi_time.usda",
    "teapot": "usd-wg-assets/intent-vfx/scenes/teapotScene_camera.usd",
    "box_usdz": "usd-wg-assets/test_assets/USDZ/BoxAnimated/BoxAnimated.usdz",
    "interpolation_usdz": "usd-wg-assets/test_assets/USDZ/InterpolationTest/InterpolationTest.usdz",
    "cube": "usd-wg-assets/test_assets/_common/animated_cube_translation.usda",
    "fps48_tcps24": "usd-wg-assets/test_assets/foundation/stage_configuration/"
    "framesPerSecond_timeCodesPerSecond_mixed/48_24.usda",
    "tcps48": "usd-wg-assets/test_assets/foundation/stage_configuration/timeCodesPerSecond/"
    "timeCodesPerSecond_48.usda",
}

#: Real USD stages without translate animation: smoothing must leave them as they are.
USD_REAL_STILL = {
    "splines": "OpenUSD-index/pxr/usd/sdf/testenv/testSdfParsing.testenv/baseline/220_splines.usda",
    "axis": "usd-wg-assets/test_assets/_common/axis.usda",
}


def usd_real(name: str) -> Path:
    """The path of a real USD fixture by id."""
    return USD_FIXTURES / {**USD_REAL_ANIMATED, **USD_REAL_STILL}[name]


# ---- the slow tiers -----------------------------------------------------------------------------


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test that uses Blender (the ``blender`` fixture, directly or through another
    fixture) is in the ``blender`` tier, so that the quick default run leaves it out (the
    markers and the default selection are in ``pyproject.toml``). Runs before pytest's own
    ``-m`` selection, which then sees the marker."""
    for item in items:
        if "blender" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.blender)


# ---- fixtures -----------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def mixed(tmp_path_factory: pytest.TempPathFactory) -> Mixed:
    """One ``retime smooth --json -j 2`` run over a mixed folder of real fixtures with corrupt
    files among them, shared by the command-line tests (see ``support.cli.Mixed``)."""
    from support.cli import Mixed

    return Mixed(tmp_path_factory.mktemp("mixed"))


@pytest.fixture(scope="session")
def blender() -> Blender:
    """Blender's Python module in an interpreter of its own (``support.blender.find``).

    Skips when there is none, saying how to get one; fails when one is named or installed
    but cannot run the tests (no bpy, another Blender release).
    """
    from support import blender as bl

    problem = None
    try:
        found = bl.find()
    except bl.BlenderUnusable as exc:
        problem = str(exc)
    if problem is not None:
        pytest.fail(problem, pytrace=False)
    if found is None:
        pytest.skip(f"Blender (bpy {bl.VERSION}) is not installed: {bl.ENABLE}")
    return found
