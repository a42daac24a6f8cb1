"""Time and peak memory of ``load_mesh`` (parse + validate) by format and size.

Writes icospheres of growing size in each format to a temporary folder and loads each
in a fresh process, so the peak resident memory (Linux VmHWM) is that of one load. The largest
peak per face is what ``csgsynth.geometry.io.BYTES_PER_FACE`` must cover.

    python benchmarks/mesh_io.py [--subdivisions 5 6 7 8] [--formats stl off ply obj]

Prints a table and writes ``benchmarks/results/mesh_io.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# ru_maxrss survives exec (it would count the parent's memory); VmHWM does not.
_CHILD = """
import json, sys, time
from csgsynth.geometry.io import load_mesh

def status(key):
    with open("/proc/self/status") as handle:
        return next(int(line.split()[1]) for line in handle if line.startswith(key))

base = status("VmRSS:")
start, cpu = time.perf_counter(), time.process_time()
mesh = load_mesh(sys.argv[1], max_faces=10**9)
seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
print(json.dumps({"faces": len(mesh.faces), "seconds": seconds, "cpu_seconds": cpu,
                  "peak_kb": status("VmHWM:"), "base_kb": base}))
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subdivisions", type=int, nargs="+", default=[5, 6, 7, 8])
    parser.add_argument("--formats", nargs="+", default=["stl", "off", "ply", "obj"])
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "mesh_io.json")
    args = parser.parse_args(argv)

    import trimesh

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for level in args.subdivisions:
            sphere = trimesh.creation.icosphere(subdivisions=level)
            for fmt in args.formats:
                path = Path(folder) / f"sphere{level}.{fmt}"
                sphere.export(str(path))
                done = subprocess.run(
                    [sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True, cwd=REPO, check=True
                )
                row = json.loads(done.stdout)
                row.update(format=fmt, file_bytes=path.stat().st_size)
                row["bytes_per_face"] = (row["peak_kb"] - row["base_kb"]) * 1024 / row["faces"]
                rows.append(row)
                print(
                    f"{fmt:4s} {row['faces']:>9,d} faces {row['file_bytes'] / 1e6:8.1f} MB "
                    f"{row['seconds']:7.2f} s wall {row['cpu_seconds']:7.2f} s cpu  peak {row['peak_kb'] / 1024:7.0f} MiB  "
                    f"{row['bytes_per_face']:6.0f} B/face above import",
                    flush=True,
                )
                path.unlink()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": platform.platform(), "python": platform.python_version(), "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
