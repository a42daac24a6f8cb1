"""The InverseCSG benchmark (a thin wrapper over ``csgsynth bench inversecsg``).

Usage::

    python benchmarks/inversecsg.py [--data ../shared/benchmarks/inversecsg] [--models 011 144 ...]
        [--jobs N] [--timeout S] [--results benchmarks/results/inversecsg.jsonl]

One checksummed JSON line per model is appended to the results file as soon as the
model is done; models already there are skipped (resumable). The markdown table
(model, our nodes, InverseCSG's nodes counted by the same counter, ground-truth nodes,
validity, relative volume error, Hausdorff, seconds per stage, optimal parts / parts)
is printed and written beside the results file (``.md``).
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from csgsynth.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["bench", "inversecsg", *sys.argv[1:]]))
