"""A seeded fuzz run over mutants of real fixtures: whatever a file holds, the batch holds up.

A few hundred mutants (bytes flipped, files cut short, bytes inserted, numbers in the text
replaced by extreme ones) of real glTF and USD files go through one ``smooth`` and one
``reduce`` batch, and so do real stages given a composition arc (reference, payload,
variant, value clip) to a file outside their folder, which must be refused. Each must end
in exit 0 or 1 with one error line per failed file, name what is wrong (never an
"unexpected" exception), write nothing outside the output folder, leave every input as it
was, and every output it reports written must read back.
The seed is fixed, so a failure here reproduces; ``MUTANTS`` and ``SEED`` in the environment
run a longer or another campaign by hand.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
from pathlib import Path

import pytest
from conftest import BOX_EMBEDDED, BOX_GLB, BOX_GLTF, FIXTURES, MADE, USD_MADE
from support.cli import ERROR_PREFIX, retime

pytestmark = pytest.mark.slow  # minutes on a loaded machine: python -m pytest -m slow

SEED = int(os.environ.get("SEED", "20161105"))
MUTANTS = int(os.environ.get("MUTANTS", "400"))
SOURCES = [
    MADE / "paper_uneven.gltf",
    MADE / "every_channel.gltf",
    BOX_GLB,
    BOX_GLTF,
    BOX_EMBEDDED,
    FIXTURES / "blender" / "object_sampled.glb",
    FIXTURES / "blender" / "armature_sparse.glb",
    USD_MADE / "ops.usda",
    FIXTURES / "blender" / "camera.usda",
    FIXTURES / "blender" / "armature.usda",  # SkelAnimation arrays
    FIXTURES / "blender" / "object_mat.usda",  # a matrix op
]
#: USD text sources that the arc mutants point outside from.
USD_TEXT = [src for src in SOURCES if src.suffix == ".usda"]
#: The file outside every mutant's folder that the arc mutants point at, and its mark: no
#: output may hold it.
SECRET_MARK = "98765.4321"
SECRET = f"""#usda 1.0
(
    defaultPrim = "A"
)
def Xform "A"
{{
    double3 xformOp:translate.timeSamples = {{0: (0, 0, 0), 5: ({SECRET_MARK}, 1, 1), 9: (4, 0, 0)}}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""
#: Prims appended to a USD text mutant, each reading ``{path}`` (the secret) by another arc.
ARCS = [
    'def Xform "Outside" (references = @{path}@) {{}}',
    'def Xform "Outside" (payload = @{path}@) {{}}',
    'def Xform "Outside" (\n    variants = {{string v = "a"}}\n    prepend variantSets = "v"\n)\n'
    '{{\n    variantSet "v" = {{\n        "a" (references = @{path}@) {{}}\n    }}\n}}',
    'def Xform "Outside" (\n    clips = {{\n        dictionary default = {{\n'
    "            double2[] active = [(0, 0)]\n            asset[] assetPaths = [@{path}@]\n"
    '            string primPath = "/A"\n        }}\n    }}\n)\n{{\n'
    '    double3 xformOp:translate\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}}',
]
ARC_MUTANTS = int(os.environ.get("ARC_MUTANTS", "16"))
EXTREMES = ["-1", "1e300", "nan", "inf", "99999999999", "0", "4294967295", "-0.0", "1e-39"]


def mutate(data: bytes, rng: random.Random) -> bytes:
    """One mutant of ``data``: flipped bytes, a cut, inserted bytes, or an extreme number."""
    out = bytearray(data)
    kind = rng.randrange(4)
    if kind == 0:
        for _ in range(rng.randint(1, 8)):
            out[rng.randrange(len(out))] = rng.randrange(256)
    elif kind == 1:
        del out[rng.randrange(len(out)) :]
    elif kind == 2:
        at = rng.randrange(len(out))
        out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    else:
        digits = [i for i, b in enumerate(out) if 48 <= b <= 57]
        if digits:
            at = rng.choice(digits)
            out[at : at + 1] = rng.choice(EXTREMES).encode()
    return bytes(out)


def digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def mutants(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``MUTANTS`` mutants, each in a folder of its own with its source's companions."""
    rng = random.Random(SEED)
    root = tmp_path_factory.mktemp("fuzz") / "in"
    for i in range(MUTANTS):
        src = rng.choice(SOURCES)
        folder = root / f"m{i:04d}"
        folder.mkdir(parents=True)
        (folder / src.name).write_bytes(mutate(src.read_bytes(), rng))
        for companion in src.parent.iterdir():  # a .gltf's buffer and images
            if companion.suffix in (".bin", ".png", ".jpg"):
                shutil.copy(companion, folder)
    # composition arcs to a file outside the mutant's folder (relative and absolute), each
    # appended to a real stage: every one must be refused (checked by the test)
    secret = root.parent / "secret" / "secret.usda"
    secret.parent.mkdir()
    secret.write_text(SECRET)
    for i in range(ARC_MUTANTS):
        src = rng.choice(USD_TEXT)
        path = rng.choice(["../../secret/secret.usda", str(secret)])
        folder = root / f"arc{i:03d}"
        folder.mkdir()
        arc = rng.choice(ARCS).format(path=path)
        (folder / src.name).write_text(src.read_text() + "\n" + arc + "\n")
    return root


#: The batches, by name: a command and its options. ``even-stage`` is one warp for the whole
#: stage, led by the Blender armature's root joint (its SkelAnimation moves whole); the files
#: without that joint are refused, each in one line.
BATCHES = {
    "smooth": ("smooth",),
    "reduce": ("reduce",),
    "even": ("even",),
    "even-stage": ("even", "--warp", "animation", "--lead", "/root/Rig/Rig/RigAction[Root]"),
}


@pytest.mark.parametrize("batch", BATCHES)
def test_every_mutant_is_done_or_refused_in_one_line(mutants: Path, batch: str) -> None:
    work = mutants.parent
    before = digest(work)
    out = work / f"out-{batch}"
    command, *options = BATCHES[batch]
    args = [mutants, "-o", out, *options, "--json", "-j", "2", "--max-memory", "2000"]
    proc = retime(command, *args)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    failed = [f for f in doc["files"] if not f["ok"]]
    lines = proc.stderr.splitlines()
    assert len(lines) == len(failed), [line for line in lines if not line.startswith(ERROR_PREFIX)]
    assert all(line.startswith(ERROR_PREFIX) for line in lines)
    unexpected = [f["error"] for f in failed if "unexpected" in f["error"]]
    assert unexpected == []
    # every arc to the outside file is refused, and no output holds what it holds
    arcs = [f for f in doc["files"] if Path(f["input"]).parent.name.startswith("arc")]
    assert len(arcs) == ARC_MUTANTS
    assert [f["input"] for f in arcs if f["ok"] or "points outside" not in f["error"]] == []
    # nothing but the outputs was written, and every input is as it was
    after = digest(work)
    assert {k: v for k, v in after.items() if not k.startswith(f"out-{batch}/")} == before
    written = [Path(f["output"]) for f in doc["files"] if f["ok"]]
    assert all(out in p.parents for p in written)
    assert [p for p in written if SECRET_MARK.encode() in p.read_bytes()] == []
    assert not [p for p in out.rglob("*") if ".retime-tmp" in p.name]
    # what was written reads back
    if written:
        again = retime("inspect", *written, "--json")
        assert again.returncode == 0, again.stderr[-2000:]
