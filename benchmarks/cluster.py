"""What running a batch on a Dask cluster costs, against the same batch on local workers.

Writes ``FILES`` small glTF files (the bundled paper example, renamed) into a temporary
folder and smooths them with the command line, each run a fresh process: ``retime smooth
IN -o OUT --scheduler local:2`` (a ``LocalCluster`` of two worker processes of one thread,
started and closed by the command) against ``-j 2`` (two of retime's own worker processes),
on all the files and on a fifth of them, the four runs of a round interleaved, ``ROUNDS``
rounds. Per command, the median time of each size gives the cost of one more file (the
slope between the two sizes) and what the command costs whatever the number of files (the
rest: start-up, imports, the cluster's start and close). The cluster's overhead per file is
the difference of the slopes. Every output of the cluster is checked to be the bytes of
``-j 2``'s. Run ``python benchmarks/cluster.py [FILES] [ROUNDS]`` (needs the cluster extra:
``pip install -e ".[cluster]"``).
"""

from __future__ import annotations

import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RETIME = shutil.which("retime") or "retime"
FLAGS = {"local:2": ["--scheduler", "local:2"], "-j 2": ["-j", "2"]}


def _same_tree(a: Path, b: Path) -> bool:
    """Whether the folders ``a`` and ``b`` hold the same files with the same bytes."""
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    return files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file()) and all(
        (a / f).read_bytes() == (b / f).read_bytes() for f in files
    )


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def main(files: int = 500, rounds: int = 5) -> None:
    load_before = os.getloadavg()[0]
    sizes = (files // 5, files)
    seconds: dict[tuple[str, int], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for size in sizes:
            src = Path(tmp) / f"in{size}"
            src.mkdir()
            for i in range(size):
                shutil.copy(ROOT / "fixtures/made/paper_uneven.gltf", src / f"f{i:04d}.gltf")
        for _ in range(rounds):
            for size in sizes:
                for name, flags in FLAGS.items():
                    out = Path(tmp) / f"out-{name}-{size}"
                    shutil.rmtree(out, ignore_errors=True)
                    argv = [RETIME, "smooth", str(Path(tmp) / f"in{size}"), "-o", str(out), "-q"]
                    start = time.perf_counter()
                    subprocess.run([*argv, *flags], check=True)
                    seconds.setdefault((name, size), []).append(time.perf_counter() - start)
        assert _same_tree(Path(tmp) / f"out-local:2-{files}", Path(tmp) / f"out--j 2-{files}")
    load_after = os.getloadavg()[0]

    small, large = sizes
    per_file = {}
    print(f"{small} and {large} files, median of {rounds} rounds, interleaved")
    for name in FLAGS:
        t_small = statistics.median(seconds[(name, small)])
        t_large = statistics.median(seconds[(name, large)])
        per_file[name] = (t_large - t_small) / (large - small)
        fixed = t_large - large * per_file[name]
        print(
            f"retime smooth {name}: {t_small:.2f} s / {t_large:.2f} s; "
            f"{per_file[name] * 1e3:.2f} ms a file, {fixed:.2f} s whatever the files"
        )
    overhead = (per_file["local:2"] - per_file["-j 2"]) * 1e3
    print(f"the cluster's overhead: {overhead:+.2f} ms a file")
    print(
        f"machine: {_cpu()}, {os.cpu_count()} cores; Python {platform.python_version()}, "
        f"dask {metadata.version('dask')}, distributed {metadata.version('distributed')}; "
        f"1-minute load average before/after: {load_before:.2f}/{load_after:.2f}"
    )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
