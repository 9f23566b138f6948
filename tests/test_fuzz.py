"""A seeded fuzz run over mutants of real fixtures: whatever a file holds, the batch holds up.

A few hundred mutants (bytes flipped, files cut short, bytes inserted, numbers in the text
replaced by extreme ones) of real glTF and USD files go through a ``smooth``, a ``reduce``,
an ``even`` and an ``even --warp animation`` batch, and so do real stages given a
composition arc (reference, payload, variant, value clip) to a file outside their folder,
which must be refused. Each must end in exit 0 or 1 with one error line per failed file,
name what is wrong (never an "unexpected" exception), write nothing outside the output
folder, leave every input as it was, and every output it reports written must read back.
``report`` takes one file a run, so a seeded sample of the mutants and every arc mutant go
through it one by one, under the same promises.
The seed is fixed, so a failure here reproduces; ``MUTANTS``, ``REPORT_MUTANTS`` and
``SEED`` in the environment run a longer or another campaign by hand.

The quick tests at the end hold what longer campaigns checked once: nothing of pxr's own
printing reaches stderr in ``reduce`` and ``even`` (sublayer cycles, the hostile crates),
and a mis-padded base64 buffer one of them made is refused.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import random
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import BOX_EMBEDDED, BOX_GLB, BOX_GLTF, FIXTURES, MADE, USD_MADE
from support.cli import ERROR_PREFIX, retime

#: The campaign's tests take minutes on a loaded machine: python -m pytest -m slow. The
#: stderr tests at the end are quick and run in the quick suite.
slow = pytest.mark.slow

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
#: How many of the byte mutants ``report`` reads, one run each (the arc mutants all go too).
REPORT_MUTANTS = int(os.environ.get("REPORT_MUTANTS", "24"))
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


@slow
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


@slow
def test_report_of_every_mutant_is_done_or_refused_in_one_line(mutants: Path) -> None:
    """``report`` runs a file in a worker as the batch commands do: a mutant is reported
    (one JSON document, nothing on stderr) or refused in one error line naming it, never an
    "unexpected" error or a crash outside the worker, and an arc outside is refused."""
    work = mutants.parent
    before = digest(work)
    byte_mutants = sorted(p for p in mutants.glob("m*/*") if p.suffix in (".gltf", ".glb", ".usda"))
    arcs = sorted(mutants.glob("arc*/*.usda"))
    sample = random.Random(SEED).sample(byte_mutants, min(REPORT_MUTANTS, len(byte_mutants)))
    files = sample + arcs

    def report(path: Path) -> tuple[Path, object]:
        return path, retime("report", path, "--json", "--max-memory", "2000")

    with ThreadPoolExecutor(2) as pool:  # two at once, as the batches' -j 2
        runs = list(pool.map(report, files))
    outcomes = {}
    for path, proc in runs:
        assert proc.returncode in (0, 1), (path, proc.returncode, proc.stderr[-2000:])
        if proc.returncode == 0:
            assert proc.stderr == "", (path, proc.stderr[-2000:])
            doc = json.loads(proc.stdout)
            assert SECRET_MARK not in proc.stdout
            outcomes[path] = doc
        else:
            lines = proc.stderr.splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"{ERROR_PREFIX}{path}: "), (path, lines)
            assert "unexpected" not in lines[0], lines[0]
            assert proc.stdout == ""
            outcomes[path] = lines[0]
    assert [p for p in arcs if "points outside" not in str(outcomes[p])] == []
    assert any(isinstance(o, dict) for o in outcomes.values())  # the sample holds reports
    assert digest(work) == before  # report writes nothing and leaves every input as it was


#: Stages whose sublayers form a cycle (a layer that names itself; two that name each
#: other): pxr opens them, printing "Sublayer hierarchy ... has cycles" on stderr.
CYCLES = {
    "self.usda": ("./self.usda", True),
    "cycle_a.usda": ("./cycle_b.usda", True),
    "cycle_b.usda": ("./cycle_a.usda", False),
}


def _cyclic_stages(folder: Path) -> list[Path]:
    """The stages of :data:`CYCLES` in ``folder``, each with an animated Xform ``/A`` if its
    flag says so; returns the animated ones (the inputs)."""
    folder.mkdir(parents=True)
    animated = []
    for name, (sub, moves) in CYCLES.items():
        body = SECRET.replace('defaultPrim = "A"', f"subLayers = [@{sub}@]").split(")\n", 1)
        (folder / name).write_text(body[0] + ")\n" + (body[1] if moves else ""))
        if moves:
            animated.append(folder / name)
    return animated


@pytest.mark.parametrize("command", ["reduce", "even"])
def test_a_cyclic_sublayer_warning_stays_off_stderr(tmp_path: Path, command: str) -> None:
    """A successful ``reduce`` or ``even`` over stages with sublayer cycles prints nothing
    on stderr, with the output in another folder and in place."""
    inputs = _cyclic_stages(tmp_path / "in")
    opener = "import sys; from pxr import Usd; Usd.Stage.Open(sys.argv[1])"
    check = subprocess.run(
        [sys.executable, "-c", opener, str(inputs[0])],
        capture_output=True,
        text=True,
        check=False,
    )
    assert "has cycles" in check.stderr  # what pxr does with them, without retime
    runs = [
        [*inputs, "-o", tmp_path / "out", "--json", "-j", "2"],
        [*inputs, "--in-place", "-j", "1"],
    ]
    for args in runs:
        proc = retime(command, *args, cwd=tmp_path)
        assert (proc.returncode, proc.stderr) == (0, ""), args
        assert "Sublayer" not in proc.stdout


@pytest.mark.parametrize("command", ["reduce", "even"])
def test_a_hostile_crate_is_one_error_line(tmp_path: Path, command: str) -> None:
    """Each hostile crate of ``fixtures/hostile`` (crashes, hangs, unbounded allocations and
    corrupt values inside pxr) is its own one error line and nothing else on stderr: no
    pxr crash banner, warning or ``posix_madvise`` line, in ``reduce`` and ``even`` as in
    ``smooth`` (``tests/test_batch_isolation.py``)."""
    crates = sorted((FIXTURES / "hostile").glob("*.usdc"))
    limits = ["--max-memory", "2000", "--max-seconds", "60"]
    proc = retime(command, *crates, "-o", tmp_path / "out", "-j", "2", *limits, cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert len(lines) == len(crates) and all(line.startswith(ERROR_PREFIX) for line in lines), lines
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*"))


def test_a_base64_payload_of_a_length_not_a_multiple_of_four_is_refused(tmp_path: Path) -> None:
    """Base64 is written in groups of four characters, padded with ``=`` (RFC 4648 section
    4); a payload of another length before its padding (two characters more, from a
    campaign mutant) is what the Khronos validator calls INVALID_URI and a browser's
    ``atob`` refuses. Python's decoder reads it anyway, so it must be refused, not read and
    written back as a valid URI holding shifted bytes."""
    doc = json.loads(BOX_EMBEDDED.read_text())
    uri = doc["buffers"][0]["uri"]
    header, _, payload = uri.partition(",")
    data = base64.b64decode(payload)
    data += b"\0" * ((1 - len(data)) % 3)  # a length that encodes with "==" padding
    encoded = base64.b64encode(data).decode("ascii")
    assert encoded.endswith("==")
    doc["buffers"][0]["uri"] = f"{header},{encoded[:-2]}AA=="
    src = tmp_path / "in" / "box.gltf"
    src.parent.mkdir()
    src.write_text(json.dumps(doc))
    out = tmp_path / "out" / "box.gltf"
    proc = retime("smooth", src, "-o", out)
    assert proc.returncode == 1
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"{ERROR_PREFIX}{src}: ") and "not valid base64" in line, line
    assert not out.exists()
