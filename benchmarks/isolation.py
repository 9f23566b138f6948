"""What running each file of a batch in an isolated worker process costs.

Writes ``FILES`` small glTF files (the bundled paper example, renamed) into a temporary
folder and smooths them with ``retime.api.smooth_files`` twice per round: with the default
executor (:class:`retime.batch.Isolated`, one worker process) and with
:class:`retime.batch.InProcess` (no isolation), interleaved, and prints the median cost per
file of each and the difference. Run ``python benchmarks/isolation.py [FILES] [ROUNDS]``.
"""

from __future__ import annotations

import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from retime import batch
from retime.api import _jobs, find_inputs

ROOT = Path(__file__).resolve().parents[1]


def main(files: int = 500, rounds: int = 5) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in"
        src.mkdir()
        for i in range(files):
            shutil.copy(ROOT / "fixtures/made/paper_uneven.gltf", src / f"f{i:04d}.gltf")
        jobs = _jobs("smooth", find_inputs([src], Path(tmp) / "out"), None, {})
        seconds: dict[str, list[float]] = {"isolated": [], "in-process": []}
        executors = {"isolated": batch.Isolated(1), "in-process": batch.InProcess()}
        batch.run(jobs[:5], executor=executors["in-process"])  # imports, warm caches
        for _ in range(rounds):
            for name, executor in executors.items():
                start = time.perf_counter()
                result = batch.run(jobs, executor=executor)
                seconds[name].append(time.perf_counter() - start)
                assert result.failed == 0
    per_file = {k: statistics.median(v) / files * 1e3 for k, v in seconds.items()}
    for name, ms in per_file.items():
        print(f"{name:>10}: {ms:.2f} ms a file (median of {rounds} rounds of {files} files)")
    print(f"isolation: {per_file['isolated'] - per_file['in-process']:+.2f} ms a file")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
