"""``csgsynth report RESULTS -o DIR``: markdown, plots and an HTML page of benchmark results."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser("report", help="write report.md, plots and report.html from benchmark results")
    parser.add_argument("results", help="results directory (holds inversecsg.jsonl, minimizers.json, bsh.json)")
    parser.add_argument("-o", "--output", required=True, help="output directory")
    parser.add_argument("--data", default=None, help="benchmark folder, for the input meshes in the 3D views")
    parser.add_argument("--published", default=None, help="published.json (default ../shared/benchmarks/published.json)")
    parser.add_argument("--no-html", action="store_true")
    parser.add_argument("--max-views", type=int, default=50)
    parser.add_argument("--force", action="store_true", help="overwrite an existing report in the output directory")
    parser.set_defaults(func=run)


def run(args) -> int:
    from ..bench.inversecsg import default_data_dir
    from ..report.build import build_report

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"output is not a directory: {out}")
    if (out / "report.md").exists() and not args.force:
        raise InputError(f"output exists: {out / 'report.md'} (pass --force to overwrite)")
    if not out.parent.is_dir():
        raise InputError(f"output directory's parent does not exist: {out.parent}")
    data = Path(args.data) if args.data else default_data_dir()
    published = Path(args.published) if args.published else (data.parent / "published.json" if data else None)
    written = build_report(args.results, out, data=data, published=published, html=not args.no_html,
                           max_views=args.max_views)
    for key, value in written.items():
        print(f"{key}: {value}", file=sys.stderr)
    return 0
