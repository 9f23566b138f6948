"""retime's benchmark: the one command that measures everything the speed targets cover.

    python benchmarks/run.py [--size full|small] [--repeat N] [--out benchmarks/results.json]

In one run, on inputs made by :mod:`generate` (cached in ``benchmarks/data/``, remade when
the generator changes):

* ``hermite``: ``retime.hermite.hermite_slopes`` alone (frame-aware rule) on many tracks in
  one call, single-threaded: keys per second;
* ``help``: ``retime --help``;
* for the GLB, the ``.usdc`` and the ``.usda``: ``retime smooth IN -o OUT`` end to end, and
  the floor for the same file (pygltflib load + save; ``Sdf.Layer`` open + export), each
  its wall time and peak memory, and the ratio of retime to its floor;
* for the ``.usdc`` and the ``.usda``: the pxr minimum (``children.py usd-minimum``), the
  same output (checked: the same bytes) from nothing but the pxr calls the work needs, and
  the ratios of retime to it and of it to the floor;
* the peer for the GLB: ``gltf-transform copy`` (npm ``@gltf-transform/cli``, installed with
  ``npm install --prefix benchmarks``), and the ratio of retime to it;
* the scaling GLBs (``long``: few channels of many keys, ``wide``: many channels of few keys,
  each at a base size and at four times the keys): ``retime smooth`` and the peer on each,
  the ratio, the cost per key at four times the keys against the base size, peak memory;
* a batch of small GLBs with ``-j 1``, and the same command on a folder of one of them:
  the difference is the cost per file beyond start-up; the peer is ``copy_many.mjs``
  (gltf-transform's ``NodeIO`` reading and writing every file in one node process);
* a ``.usdc`` stage keyed at every frame (nothing for ``smooth`` to add) against its floor;
* ``--usd-output spline`` on the ``.usdc`` and the ``.usda``.

Every command runs ``--repeat`` times (after ``--warmup`` untimed runs), each in a fresh
process, the runs of different commands interleaved so that a slow moment of the machine
falls on all of them alike; the median is reported. Wall time is the whole process, start
to exit, measured by the parent; peak memory is the child's own maximum resident set size
from ``wait4``. retime's modules are byte-compiled first, as installing it does
(:func:`compile_bytecode`). The results go to a JSON file and a Markdown table on stdout,
with the machine they were measured on.
"""

from __future__ import annotations

import argparse
import compileall
import hashlib
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from sizes import SCALING, SIZES, Size, input_names  # noqa: E402

CHILDREN = HERE / "children.py"
GLTF_TRANSFORM = HERE / "node_modules" / ".bin" / "gltf-transform"
COPY_MANY = HERE / "copy_many.mjs"
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")
CORETYPE_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
MB = 1024 * 1024

# The speed targets (benchmarks/README.md, "Results", shows them with the measurements).
HERMITE_KEYS_PER_SECOND = 20e6
GLTF_FLOOR_RATIO = 1.5
USD_FLOOR_RATIO = 2.0
HELP_SECONDS = 0.3
MEMORY_FACTOR, MEMORY_EXTRA_MB = 3.0, 200.0
GLB_PEER_RATIO = 0.7  # the scaling GLBs: retime / gltf-transform copy
PER_KEY_GROWTH = 1.15  # cost per key at four times the keys / at the base size
SCALED_MEMORY_FACTOR, SCALED_MEMORY_EXTRA_MB = 2.5, 150.0  # at four times the keys
BATCH_MS_PER_FILE = 2.5  # beyond start-up, -j 1
EVERY_FRAME_FLOOR_RATIO = 1.25  # the stage keyed at every frame: retime / Sdf floor
SPLINE_TO_BAKED = 1.5  # .usdc: --usd-output spline / samples


@dataclass
class Command:
    """One measured command: what it runs and what the runs gave."""

    name: str
    argv: list[str]
    what: str
    input: Path | None = None
    output: Path | None = None
    env: dict[str, str] | None = None
    seconds: list[float] = field(default_factory=list)
    peak_rss_mb: list[float] = field(default_factory=list)
    error: str | None = None
    stdout: str = ""

    def run_once(self, record: bool) -> None:
        """Run the command in a fresh process; record wall time and peak RSS if ``record``."""
        if self.error:
            return
        if self.output is not None:
            if self.output.is_dir():
                shutil.rmtree(self.output)
            else:
                self.output.unlink(missing_ok=True)
        start = time.perf_counter()
        proc = subprocess.Popen(
            self.argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            env=self.env,
            cwd=self.output.parent if self.output is not None else None,
        )
        # wait4 gives this child's own rusage; communicate() first would reap it without.
        out, err = _drain(proc)
        _, status, usage = os.wait4(proc.pid, 0)
        elapsed = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            tail = err.decode(errors="replace").strip().splitlines()[-5:]
            self.error = f"exit {proc.returncode}: " + " | ".join(tail)
            return
        if self.output is not None and not self.output.exists():
            self.error = f"{self.output} was not written"
            return
        self.stdout = out.decode(errors="replace")
        if record:
            self.seconds.append(elapsed)
            self.peak_rss_mb.append(usage.ru_maxrss / 1024)  # Linux: KiB

    def result(self) -> dict[str, Any]:
        """The JSON of this measurement (medians and every run)."""
        doc: dict[str, Any] = {"what": self.what, "command": _shown(self.argv)}
        if self.error:
            doc["error"] = self.error
            return doc
        doc.update(
            median_seconds=statistics.median(self.seconds),
            seconds=[round(s, 4) for s in self.seconds],
            median_peak_rss_mb=statistics.median(self.peak_rss_mb),
            peak_rss_mb=[round(m, 1) for m in self.peak_rss_mb],
        )
        if self.input is not None:
            doc["input_bytes"] = _bytes(self.input)
        if self.output is not None:
            doc["output_bytes"] = _bytes(self.output)
        return doc


def _bytes(path: Path) -> int:
    """The size of a file, or of every file in a folder."""
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


def _drain(proc: subprocess.Popen[bytes]) -> tuple[bytes, bytes]:
    """Read a child's stdout and stderr to the end without reaping it."""
    import threading

    chunks: dict[str, bytes] = {}

    def read(name: str, stream: Any) -> None:
        chunks[name] = stream.read()
        stream.close()

    threads = [
        threading.Thread(target=read, args=(name, stream))
        for name, stream in (("out", proc.stdout), ("err", proc.stderr))
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return chunks["out"], chunks["err"]


def _shown(argv: Sequence[str]) -> str:
    """A command line for people: paths relative to the repository where they are inside."""
    parts = []
    for arg in argv:
        if arg == sys.executable:
            parts.append("python")
            continue
        try:
            rel = Path(arg).absolute().relative_to(ROOT)
            parts.append(str(rel) if os.sep in arg else arg)
        except (ValueError, OSError):
            parts.append(Path(arg).name if arg.startswith("/") else arg)
    return " ".join(parts)


# ----------------------------------------------------------------------------- the inputs


def _stamp(size: Size) -> str:
    """A digest of the generator's source and the size: the cached inputs' identity."""
    digest = hashlib.sha256()
    for name in ("generate.py", "sizes.py"):
        digest.update((HERE / name).read_bytes())
    digest.update(json.dumps(asdict(size)).encode())
    return digest.hexdigest()


def ensure_inputs(data: Path, size: Size) -> tuple[dict[str, Path], float | None]:
    """The inputs of ``size`` in ``data``, made if missing or stale; (paths, seconds to make).

    ``generate.py`` runs in a child process, so that this process never grows by numpy
    or pxr: a child's peak RSS as ``wait4`` reports it is never below its parent's at the
    moment of the ``exec``, so the parent is kept small.
    """
    paths = {kind: data / name for kind, name in input_names(size).items()}
    stamp_file = data / f"{size.name}.stamp"
    stamp = _stamp(size)
    fresh = (
        stamp_file.is_file()
        and stamp_file.read_text() == stamp
        and all(p.exists() for p in paths.values())
    )
    if fresh:
        return paths, None
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, str(HERE / "generate.py"), "--size", size.name, "--out", str(data)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    stamp_file.write_text(stamp)
    return paths, time.perf_counter() - start


# ---------------------------------------------------------------------------- the machine


def _first(path: str, key: str) -> str | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _output(argv: list[str]) -> str | None:
    try:
        run = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return run.stdout.strip() or None if run.returncode == 0 else None


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    memory = _first("/proc/meminfo", "MemTotal")
    gltf_transform = None
    package = HERE / "node_modules" / "@gltf-transform" / "cli" / "package.json"
    if package.is_file():
        gltf_transform = json.loads(package.read_text()).get("version")
    commit = _output(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"])
    dirty = _output(["git", "-C", str(ROOT), "status", "--porcelain", "--", "retime"])
    return {
        "cpu": _first("/proc/cpuinfo", "model name") or platform.processor() or "unknown",
        "cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "memory_gib": round(int(memory.split()[0]) / MB, 1) if memory else None,
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "usd-core": _version("usd-core"),
        "pygltflib": _version("pygltflib"),
        "retime": _version("retime"),
        "retime_commit": (commit or "?") + ("+changes" if dirty else ""),
        "node": _output(["node", "--version"]),
        "gltf-transform": gltf_transform,
        "openblas_env": {k: os.environ[k] for k in CORETYPE_VARS if k in os.environ},
    }


# ------------------------------------------------------------------------------- the run


def _retime() -> list[str]:
    """The ``retime`` console script beside this Python (not a shim), else ``-m retime``."""
    script = Path(sys.executable).with_name("retime")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, "-m", "retime"]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.update(extra)
    return env


def _hermite_env(keep_openblas_env: bool) -> dict[str, str]:
    env = _env(**dict.fromkeys(THREAD_VARS, "1"))
    if not keep_openblas_env:
        # env README: these slow a current numpy; unset both together, for this command alone.
        for var in CORETYPE_VARS:
            env.pop(var, None)
    return env


def build_commands(
    inputs: dict[str, Path], work: Path, size: Size, repeat: int, keep_openblas_env: bool
) -> tuple[list[Command], str | None]:
    """Every measured command, and why the peer is skipped (``None`` if it runs)."""
    py = sys.executable
    retime = _retime()
    env = _env()
    commands = [
        Command(
            "hermite",
            [
                py,
                str(CHILDREN),
                "hermite",
                str(size.hermite_tracks),
                str(size.hermite_keys),
                str(repeat),
            ],
            f"hermite_slopes alone, frame-aware, {size.hermite_tracks} x {size.hermite_keys} "
            "keys in one call, 1 thread",
            env=_hermite_env(keep_openblas_env),
        ),
        Command("help", [*retime, "--help"], "retime --help", env=env),
    ]
    for kind in ("glb", "usdc", "usda"):
        src = inputs[kind]
        floor = "pygltflib" if kind == "glb" else "sdf"
        what = "pygltflib load + save" if kind == "glb" else "Sdf.Layer open + export"
        commands += [
            Command(
                f"{kind}_retime",
                [*retime, "smooth", str(src), "-o", str(work / f"retime.{kind}"), "-q"],
                f"retime smooth, {kind}",
                src,
                work / f"retime.{kind}",
                env,
            ),
            Command(
                f"{kind}_floor",
                [py, str(CHILDREN), floor, str(src), str(work / f"floor.{kind}")],
                f"{what}, {kind} unchanged",
                src,
                work / f"floor.{kind}",
                env,
            ),
        ]
    for kind in ("usdc", "usda"):
        commands.append(
            Command(
                f"{kind}_minimum",
                [py, str(CHILDREN), "usd-minimum", str(inputs[kind]), str(work / f"min.{kind}")],
                f"pxr minimum, {kind}: retime's output from the needed pxr calls alone",
                inputs[kind],
                work / f"min.{kind}",
                env,
            )
        )
    spline = ["--usd-output", "spline"]
    for kind in ("usdc", "usda"):
        out = work / f"spline.{kind}"
        commands.append(
            Command(
                f"{kind}_spline_retime",
                [*retime, "smooth", str(inputs[kind]), "-o", str(out), "-q", *spline],
                f"retime smooth --usd-output spline, {kind}",
                inputs[kind],
                out,
                env,
            )
        )
    out = work / "spline_via_usdc.usda"
    commands.append(
        Command(
            "usda_spline_via_usdc",
            [py, str(CHILDREN), "spline-via-usdc", str(inputs["usda"]), str(out)],
            "retime's spline output as .usdc (API, same process), then exported as .usda",
            inputs["usda"],
            out,
            env,
        )
    )
    every = inputs["usdc_every"]
    commands += [
        Command(
            "usdc_every_retime",
            [*retime, "smooth", str(every), "-o", str(work / "retime_every.usdc"), "-q"],
            "retime smooth, .usdc keyed at every frame",
            every,
            work / "retime_every.usdc",
            env,
        ),
        Command(
            "usdc_every_floor",
            [py, str(CHILDREN), "sdf", str(every), str(work / "floor_every.usdc")],
            "Sdf.Layer open + export, .usdc keyed at every frame",
            every,
            work / "floor_every.usdc",
            env,
        ),
    ]
    for shape, _, _ in size.glb_shapes:
        kind = f"glb_{shape}"
        out = work / f"retime_{shape}.glb"
        commands.append(
            Command(
                f"{kind}_retime",
                [*retime, "smooth", str(inputs[kind]), "-o", str(out), "-q"],
                f"retime smooth, GLB {shape}",
                inputs[kind],
                out,
                env,
            )
        )
    for batch in ("batch", "batch_one"):
        out = work / f"retime_{batch}"
        commands.append(
            Command(
                f"{batch}_retime",
                [*retime, "smooth", str(inputs[batch]), "-o", str(out), "-j", "1", "-q"],
                f"retime smooth -j 1, the folder {inputs[batch].name}",
                inputs[batch],
                out,
                env,
            )
        )
    skipped = None
    if not GLTF_TRANSFORM.exists():
        skipped = "benchmarks/node_modules absent: run npm install --prefix benchmarks"
    elif shutil.which("node") is None:
        skipped = "node is not installed"
    else:
        commands.append(
            Command(
                "glb_peer",
                [str(GLTF_TRANSFORM), "copy", str(inputs["glb"]), str(work / "peer.glb")],
                "gltf-transform copy (read + write, no work)",
                inputs["glb"],
                work / "peer.glb",
                env,
            )
        )
        for shape, _, _ in size.glb_shapes:
            kind = f"glb_{shape}"
            out = work / f"peer_{shape}.glb"
            commands.append(
                Command(
                    f"{kind}_peer",
                    [str(GLTF_TRANSFORM), "copy", str(inputs[kind]), str(out)],
                    f"gltf-transform copy, GLB {shape}",
                    inputs[kind],
                    out,
                    env,
                )
            )
        for batch in ("batch", "batch_one"):
            out = work / f"peer_{batch}"
            commands.append(
                Command(
                    f"{batch}_peer",
                    ["node", str(COPY_MANY), str(inputs[batch]), str(out)],
                    f"gltf-transform NodeIO read + write of every file, one node process, "
                    f"the folder {inputs[batch].name}",
                    inputs[batch],
                    out,
                    env,
                )
            )
    return commands, skipped


def compile_bytecode(checkouts: list[Path]) -> None:
    """Byte-compile the ``retime`` package of each checkout, as installing it does, so that
    every run loads cached bytecode: with ``PYTHONDONTWRITEBYTECODE`` set (as on the
    machines here) Python would otherwise compile retime's modules again in every process
    (about 40 ms a run), which no installed package pays."""
    for checkout in checkouts:
        compileall.compile_dir(str(checkout / "retime"), quiet=1)


def before_commands(commands: list[Command], checkout: Path, work: Path) -> list[Command]:
    """A copy of every ``retime`` command that runs the retime of ``checkout`` instead,
    named ``before_NAME``, writing into ``work/before/``."""
    folder = work / "before"
    folder.mkdir(parents=True, exist_ok=True)
    copies = []
    for cmd in commands:
        if not cmd.name.endswith("_retime") and cmd.name != "usda_spline_via_usdc":
            continue
        output = None if cmd.output is None else folder / cmd.output.name
        argv = [str(output) if output and a == str(cmd.output) else a for a in cmd.argv]
        env = dict(cmd.env or os.environ, PYTHONPATH=str(checkout))
        copies.append(
            Command(f"before_{cmd.name}", argv, f"{cmd.what}, before", cmd.input, output, env)
        )
    return copies


def measure(commands: list[Command], repeat: int, warmup: int, verbose: bool) -> None:
    """Run every command ``warmup`` + ``repeat`` times, interleaved, in fresh processes."""
    for round_ in range(warmup + repeat):
        for cmd in commands:
            cmd.run_once(record=round_ >= warmup)
            if verbose:
                last = f"{cmd.seconds[-1]:.3f} s" if cmd.seconds and round_ >= warmup else ""
                state = f"FAILED {cmd.error}" if cmd.error else last or "warm-up"
                print(f"  [{round_ + 1}/{warmup + repeat}] {cmd.name}: {state}", file=sys.stderr)


def _target(name: str, value: float | None, limit: float, unit: str, at_least: bool = False):
    met = None if value is None else (value >= limit if at_least else value <= limit)
    return {
        "target": name,
        "value": value,
        "limit": limit,
        "unit": unit,
        "rule": ">=" if at_least else "<=",
        "met": met,
    }


def summarise(commands: list[Command], skipped: str | None, size: Size) -> dict[str, Any]:
    """Measurements, ratios and the speed targets, as the JSON document's body."""
    by_name = {c.name: c for c in commands}
    results: dict[str, Any] = {c.name: c.result() for c in commands}
    if skipped:
        peers = ["glb_peer", "batch_peer", "batch_one_peer"]
        peers += [f"glb_{shape}_peer" for shape, _, _ in size.glb_shapes]
        for name in peers:
            results[name] = {"what": "gltf-transform", "skipped": skipped}

    herm = by_name.get("hermite")
    if herm is not None and not herm.error:
        inner = json.loads(herm.stdout)
        median = statistics.median(inner["seconds"])
        results["hermite"].update(
            tracks=inner["tracks"],
            keys=inner["keys"],
            call_seconds=[round(s, 5) for s in inner["seconds"]],
            median_call_seconds=median,
            keys_per_second=inner["keys"] / median,
            # CPU time of the calling thread: what one core did, whatever else ran
            keys_per_cpu_second=inner["keys"] / statistics.median(inner["cpu_seconds"]),
            blas=inner["blas"],
            simd=inner["simd"],
        )

    def median(name: str) -> float | None:
        r = results.get(name, {})
        return r.get("median_seconds")

    ratios: dict[str, float | None] = {}
    for kind in ("glb", "usdc", "usda"):
        a, b = median(f"{kind}_retime"), median(f"{kind}_floor")
        ratios[f"{kind}_retime_to_floor"] = a / b if a and b else None
    for kind in ("usdc", "usda"):
        a, b, c = median(f"{kind}_retime"), median(f"{kind}_minimum"), median(f"{kind}_floor")
        ratios[f"{kind}_retime_to_minimum"] = a / b if a and b else None
        ratios[f"{kind}_minimum_to_floor"] = b / c if b and c else None
        if f"{kind}_retime" not in by_name or f"{kind}_minimum" not in by_name:
            continue
        mine, theirs = by_name[f"{kind}_retime"].output, by_name[f"{kind}_minimum"].output
        if mine is not None and theirs is not None and mine.is_file() and theirs.is_file():
            # the minimum is a floor only if it does the same work: the same bytes out
            results[f"{kind}_minimum"]["same_output_as_retime"] = (
                mine.read_bytes() == theirs.read_bytes()
            )
    a, b = median("glb_retime"), median("glb_peer")
    ratios["glb_retime_to_peer"] = a / b if a and b else None
    ratios["glb_floor_to_peer"] = median("glb_floor") / b if median("glb_floor") and b else None

    def ratio(top: str, bottom: str) -> float | None:
        a, b = median(top), median(bottom)
        return a / b if a and b else None

    keys = {shape: nodes * count for shape, nodes, count in size.glb_shapes}
    for shape in keys:
        ratios[f"glb_{shape}_retime_to_peer"] = ratio(f"glb_{shape}_retime", f"glb_{shape}_peer")
    for base, big in SCALING:
        for who in ("retime", "peer"):
            a, b = median(f"glb_{big}_{who}"), median(f"glb_{base}_{who}")
            growth = (a / keys[big]) / (b / keys[base]) if a and b else None
            ratios[f"glb_{base}_{who}_per_key_growth"] = growth
    per_file: dict[str, float | None] = {}
    for who in ("retime", "peer"):
        a, b = median(f"batch_{who}"), median(f"batch_one_{who}")
        per_file[who] = (a - b) / (size.batch_files - 1) * 1e3 if a and b else None
    ratios["batch_retime_ms_per_file"] = per_file["retime"]
    ratios["batch_peer_ms_per_file"] = per_file["peer"]
    ratios["usdc_every_retime_to_floor"] = ratio("usdc_every_retime", "usdc_every_floor")
    for kind in ("usdc", "usda"):
        ratios[f"{kind}_spline_to_samples"] = ratio(f"{kind}_spline_retime", f"{kind}_retime")
    ratios["usda_spline_via_usdc_to_direct"] = ratio("usda_spline_via_usdc", "usda_spline_retime")

    targets = [
        _target(
            "hermite keys/s, 1 core",
            results.get("hermite", {}).get("keys_per_second"),
            HERMITE_KEYS_PER_SECOND,
            "keys/s",
            at_least=True,
        ),
        _target(
            "glb: retime / pygltflib floor", ratios["glb_retime_to_floor"], GLTF_FLOOR_RATIO, "x"
        ),
        _target("glb: retime / gltf-transform copy", ratios["glb_retime_to_peer"], 1.0, "x"),
        _target("usdc: retime / Sdf floor", ratios["usdc_retime_to_floor"], USD_FLOOR_RATIO, "x"),
        _target("usda: retime / Sdf floor", ratios["usda_retime_to_floor"], USD_FLOOR_RATIO, "x"),
        _target("retime --help", median("help"), HELP_SECONDS, "s"),
    ]
    for kind in ("glb", "usdc", "usda"):
        r = results.get(f"{kind}_retime", {"error": "not measured"})
        if "error" in r:
            targets.append(_target(f"{kind}: retime peak memory", None, 0.0, "MB"))
            continue
        limit = MEMORY_FACTOR * (r["input_bytes"] + r["output_bytes"]) / MB + MEMORY_EXTRA_MB
        r["memory_limit_mb"] = limit
        targets.append(_target(f"{kind}: retime peak memory", r["median_peak_rss_mb"], limit, "MB"))
    for shape in keys:
        targets.append(
            _target(
                f"glb {shape}: retime / gltf-transform copy",
                ratios[f"glb_{shape}_retime_to_peer"],
                GLB_PEER_RATIO,
                "x",
            )
        )
    for base, big in SCALING:
        targets.append(
            _target(
                f"glb {base}: retime cost per key, {big} / {base}",
                ratios[f"glb_{base}_retime_per_key_growth"],
                PER_KEY_GROWTH,
                "x",
            )
        )
    for _, big in SCALING:
        r = results.get(f"glb_{big}_retime", {"error": "not measured"})
        value = None if "error" in r else r["median_peak_rss_mb"]
        limit = 0.0
        if value is not None:
            limit = (
                SCALED_MEMORY_FACTOR * (r["input_bytes"] + r["output_bytes"]) / MB
                + SCALED_MEMORY_EXTRA_MB
            )
            r["memory_limit_mb"] = limit
        targets.append(_target(f"glb {big}: retime peak memory", value, limit, "MB"))
    targets += [
        _target(
            "batch -j 1: retime ms a file beyond start-up",
            ratios["batch_retime_ms_per_file"],
            BATCH_MS_PER_FILE,
            "ms",
        ),
        _target(
            "usdc keyed at every frame: retime / Sdf floor",
            ratios["usdc_every_retime_to_floor"],
            EVERY_FRAME_FLOOR_RATIO,
            "x",
        ),
        _target(
            "usdc: spline / samples output",
            ratios["usdc_spline_to_samples"],
            SPLINE_TO_BAKED,
            "x",
        ),
    ]
    return {"measurements": results, "ratios": ratios, "targets": targets}


def profile(inputs: dict[str, Path], work: Path) -> dict[str, str]:
    """One ``retime smooth`` of each input under pyinstrument; kind -> text profile path."""
    written = {}
    for kind, src in inputs.items():
        report = work / f"profile_{kind}.txt"
        pyinstrument = [sys.executable, "-m", "pyinstrument", "-r", "text", "-o", str(report)]
        out = work / f"profiled_{kind}{src.suffix}"  # a folder input: a folder output
        smooth = ["-m", "retime", "smooth", str(src), "-o", str(out), "-j", "1", "-q"]
        subprocess.run(
            [*pyinstrument, *smooth],
            check=True,
            env=_env(),
            cwd=work,
        )
        written[kind] = str(report)
    return written


# ---------------------------------------------------------------------------- the report


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(doc: dict[str, Any]) -> str:
    """The results table (and the machine) as Markdown, for the README."""
    m = doc["machine"]
    res = doc["measurements"]
    ratios = doc["ratios"]
    lines = [
        f"Measured {doc['date'][:10]}, size `{doc['size']}`, median of {doc['repeat']} runs "
        f"(after {doc['warmup']} warm-up), each a fresh process. Machine: {m['cpu']}, "
        f"{m['cores']} cores, {m['memory_gib']} GiB; Python {m['python']}, numpy {m['numpy']}, "
        f"usd-core {m['usd-core']}, pygltflib {m['pygltflib']}, node {m['node']}, "
        f"gltf-transform {m['gltf-transform']}; retime {m['retime']} ({m['retime_commit']}).",
    ]
    herm = res.get("hermite", {})
    if "simd" in herm:
        blas = ", ".join(
            " ".join(str(b[k]) for k in ("internal_api", "version", "architecture") if b.get(k))
            for b in herm["blas"]
        )
        lines.append(
            f"numpy SIMD: {' '.join(herm['simd']) or '?'}; BLAS: {blas or '?'} (the Hermite "
            "module makes no BLAS call); 1-minute load average before/after: "
            f"{doc['load_average'][0]}/{doc['load_average'][1]}."
        )
    lines.append("")
    inputs = doc["inputs"]
    lines.append(
        "Inputs: "
        + "; ".join(
            f"`{k}` {v['description']}, {v['bytes'] / MB:.1f} MB" for k, v in inputs.items()
        )
        + "."
    )
    lines += ["", "| measurement | median wall (s) | peak RSS (MB) | ratio |", "|---|--:|--:|--:|"]
    if "keys_per_second" in herm:
        lines.append(
            f"| Hermite module alone ({herm['tracks']} tracks, {herm['keys']:,} keys, 1 thread) "
            f"| {herm['median_call_seconds']:.4f} per call | {herm['median_peak_rss_mb']:.0f} "
            f"| **{herm['keys_per_second'] / 1e6:.1f} M keys/s** |"
        )
    rows = [
        ("help", "`retime --help`", None),
        ("glb_retime", "`retime smooth` GLB", "glb_retime_to_floor"),
        ("glb_floor", "pygltflib load + save GLB (floor)", None),
        ("glb_peer", "`gltf-transform copy` GLB (peer)", "glb_floor_to_peer"),
        ("usdc_retime", "`retime smooth` .usdc", "usdc_retime_to_floor"),
        ("usdc_minimum", "pxr minimum .usdc (same output)", "usdc_minimum_to_floor"),
        ("usdc_floor", "Sdf open + export .usdc (floor)", None),
        ("usda_retime", "`retime smooth` .usda", "usda_retime_to_floor"),
        ("usda_minimum", "pxr minimum .usda (same output)", "usda_minimum_to_floor"),
        ("usda_floor", "Sdf open + export .usda (floor)", None),
    ]
    for name, label, ratio in rows:
        r = res.get(name, {})
        if "skipped" in r:
            lines.append(f"| {label} | skipped: {r['skipped']} | | |")
            continue
        if "error" in r:
            lines.append(f"| {label} | failed: {r['error'][:80]} | | |")
            continue
        if "median_seconds" not in r:  # not measured (--only)
            continue
        shown = ""
        if ratio and ratios.get(ratio) is not None:
            shown = f"{ratios[ratio]:.2f}x " + ("floor" if "floor" in ratio[-6:] else "")
            if ratio == "glb_floor_to_peer":
                shown = f"floor = {ratios[ratio]:.2f}x peer"
        if name == "glb_retime" and ratios.get("glb_retime_to_peer") is not None:
            shown += f", {ratios['glb_retime_to_peer']:.2f}x peer"
        minimum = ratios.get(f"{name[:4]}_retime_to_minimum")
        if name.endswith("_retime") and minimum is not None:
            shown += f", {minimum:.2f}x minimum"
        if name.endswith("_minimum") and r.get("same_output_as_retime") is False:
            shown += " (**output differs from retime's**)"
        lines.append(
            f"| {label} | {r['median_seconds']:.3f} | {r['median_peak_rss_mb']:.0f} | {shown} |"
        )
    lines += _scaling_rows(doc)
    lines += ["", "| target | measured | limit | met |", "|---|--:|--:|:-:|"]
    for t in doc["targets"]:
        value = t["value"]
        if t["unit"] == "keys/s":
            shown = "-" if value is None else f"{value / 1e6:.1f} M"
            limit = f"{t['rule']} {t['limit'] / 1e6:.0f} M"
        else:
            shown = _fmt(value) + (f" {t['unit']}" if value is not None else "")
            limit = f"{t['rule']} {t['limit']:.4g} {t['unit']}"
        met = {True: "yes", False: "**no**", None: "-"}[t["met"]]
        lines.append(f"| {t['target']} | {shown} | {limit} | {met} |")
    return "\n".join(lines)


def _scaling_rows(doc: dict[str, Any]) -> list[str]:
    """The table of the scaling GLBs, the batch, the stage keyed at every frame and splines."""
    res, ratios = doc["measurements"], doc["ratios"]

    def cell(name: str) -> tuple[str, str]:
        r = res.get(name, {})
        if "skipped" in r:
            return "skipped", ""
        if "error" in r:
            return f"failed: {r['error'][:60]}", ""
        if "median_seconds" not in r:
            return "-", ""
        return f"{r['median_seconds']:.3f}", f"{r['median_peak_rss_mb']:.0f}"

    def times(value: float | None, what: str) -> str:
        return "" if value is None else f"{value:.2f}x {what}"

    lines = ["", "| measurement | median wall (s) | peak RSS (MB) | ratio |", "|---|--:|--:|--:|"]
    for shape in (k[4:-7] for k in res if k.startswith("glb_") and k.endswith("_retime")):
        if not shape:
            continue
        desc = doc["inputs"].get(f"glb_{shape}", {}).get("description", shape)
        wall, rss = cell(f"glb_{shape}_retime")
        ratio = times(ratios.get(f"glb_{shape}_retime_to_peer"), "peer")
        growth = ratios.get(f"glb_{shape}_retime_per_key_growth")
        if growth is not None:
            ratio += f"; per key, x4 / x1: {growth:.2f}x"
        lines.append(f"| `retime smooth` GLB {shape} ({desc}) | {wall} | {rss} | {ratio} |")
        wall, rss = cell(f"glb_{shape}_peer")
        growth = ratios.get(f"glb_{shape}_peer_per_key_growth")
        ratio = "" if growth is None else f"per key, x4 / x1: {growth:.2f}x"
        lines.append(f"| `gltf-transform copy` GLB {shape} | {wall} | {rss} | {ratio} |")
    for who, label in (("retime", "`retime smooth -j 1`"), ("peer", "`copy_many.mjs` (peer)")):
        per_file = ratios.get(f"batch_{who}_ms_per_file")
        for batch in ("batch", "batch_one"):
            wall, rss = cell(f"{batch}_{who}")
            files = doc["inputs"].get(batch, {}).get("description", batch)
            shown = (
                f"{per_file:.2f} ms a file beyond start-up" if per_file and batch == "batch" else ""
            )
            lines.append(f"| {label} on {files} | {wall} | {rss} | {shown} |")
    rows = [
        (
            "usdc_every_retime",
            "`retime smooth` .usdc keyed at every frame",
            "usdc_every_retime_to_floor",
            "floor",
        ),
        ("usdc_every_floor", "Sdf open + export of it (floor)", None, ""),
        (
            "usdc_spline_retime",
            "`retime smooth --usd-output spline` .usdc",
            "usdc_spline_to_samples",
            "samples",
        ),
        (
            "usda_spline_retime",
            "`retime smooth --usd-output spline` .usda",
            "usda_spline_to_samples",
            "samples",
        ),
        (
            "usda_spline_via_usdc",
            "spline .usdc, then exported as .usda",
            "usda_spline_via_usdc_to_direct",
            "direct .usda",
        ),
    ]
    for name, label, ratio, what in rows:
        wall, rss = cell(name)
        lines.append(
            f"| {label} | {wall} | {rss} | {times(ratios.get(ratio) if ratio else None, what)} |"
        )
    return lines


def before_after(doc: dict[str, Any]) -> str:
    """The before/after table of ``--before``: each retime command's median wall and peak."""
    res = doc["measurements"]
    lines = [
        "| command | before (s) | after (s) | after / before | peak before (MB) | after |",
        "|---|--:|--:|--:|--:|--:|",
    ]
    for name, before in res.items():
        if not name.startswith("before_") or "median_seconds" not in before:
            continue
        after = res.get(name[len("before_") :], {})
        if "median_seconds" not in after:
            continue
        lines.append(
            f"| {after['what']} | {before['median_seconds']:.3f} | {after['median_seconds']:.3f}"
            f" | {after['median_seconds'] / before['median_seconds']:.2f}x"
            f" | {before['median_peak_rss_mb']:.0f} | {after['median_peak_rss_mb']:.0f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Generate (or reuse) the inputs, measure, write the JSON, print the table."""
    parser = argparse.ArgumentParser(
        description="retime's benchmark suite (see benchmarks/README.md)"
    )
    parser.add_argument("--size", choices=sorted(SIZES), default="full")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per command")
    parser.add_argument("--warmup", type=int, default=1, help="untimed runs first")
    parser.add_argument("--out", type=Path, default=HERE / "results.json")
    parser.add_argument("--data", type=Path, default=HERE / "data", help="inputs cache")
    parser.add_argument("--work", type=Path, default=HERE / "work", help="outputs go here")
    parser.add_argument(
        "--keep-openblas-env",
        action="store_true",
        help="leave OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE set for the Hermite run",
    )
    parser.add_argument(
        "--profile",
        action="store_true",
        help="also profile one retime smooth of each input with pyinstrument (pip install "
        "pyinstrument) and write the text profiles beside the outputs",
    )
    parser.add_argument(
        "--before",
        type=Path,
        metavar="CHECKOUT",
        help="also run every retime command with PYTHONPATH=CHECKOUT (another checkout of "
        "retime, e.g. a git worktree of the previous commit), interleaved with the others, "
        "and print a before/after table",
    )
    parser.add_argument(
        "--only",
        help="comma-separated name prefixes: measure only these commands (hermite, help, "
        "glb, usdc, usda, batch, ...); the targets of the others show '-'",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    if args.repeat < 1 or args.warmup < 0:
        parser.error("--repeat must be >= 1 and --warmup >= 0")
    size = SIZES[args.size]
    args.data.mkdir(parents=True, exist_ok=True)
    args.work.mkdir(parents=True, exist_ok=True)
    inputs, made = ensure_inputs(args.data, size)
    if made is not None and not args.quiet:
        print(f"generated the {size.name} inputs in {made:.1f} s", file=sys.stderr)
    commands, skipped = build_commands(
        inputs, args.work.resolve(), size, args.repeat, args.keep_openblas_env
    )
    if args.only:
        prefixes = tuple(args.only.split(","))
        commands = [c for c in commands if c.name.startswith(prefixes)]
    if args.before:
        commands += before_commands(commands, args.before.resolve(), args.work.resolve())
    compile_bytecode([ROOT, *([args.before.resolve()] if args.before else [])])
    load_before = os.getloadavg()
    measure(commands, args.repeat, args.warmup, not args.quiet)
    load_after = os.getloadavg()
    descriptions = {
        "glb": f"{size.gltf_nodes} nodes x {size.gltf_keys} LINEAR translation keys + a mesh",
        "usdc": f"{size.usd_prims} prims x {size.usd_samples} translate samples",
        "usda": f"{size.usd_prims} prims x {size.usd_samples} translate samples",
        "usdc_every": f"{size.usd_prims} prims x {size.usd_samples} samples at every frame",
        "batch": f"{size.batch_files} GLBs of {size.batch_nodes} x {size.batch_keys} keys",
        "batch_one": f"1 GLB of {size.batch_nodes} x {size.batch_keys} keys",
    }
    for shape, nodes, keys in size.glb_shapes:
        descriptions[f"glb_{shape}"] = f"{nodes:,} channels x {keys:,} keys"
    doc = {
        "schema": 1,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "size": size.name,
        "repeat": args.repeat,
        "warmup": args.warmup,
        "machine": machine(),
        # 1-minute load average before and after: other work on the machine slows the runs
        "load_average": [round(load_before[0], 2), round(load_after[0], 2)],
        "inputs": {
            k: {
                "path": _shown([str(p)]),
                "bytes": _bytes(p),
                "description": descriptions[k],
            }
            for k, p in inputs.items()
        },
        **summarise(commands, skipped, size),
        # The lowest peak RSS a child can show (see ensure_inputs): this process's own peak.
        "runner_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if args.profile:
        doc["profiles"] = profile(inputs, args.work.resolve())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(markdown(doc))
    if args.before:
        doc["before"] = str(args.before)
        print("\n" + before_after(doc))
        args.out.write_text(json.dumps(doc, indent=2) + "\n")
    failed = [c.name for c in commands if c.error]
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
