"""``csgsynth report``: benchmark results beside the published numbers.

Reads what the benchmarks wrote under a results directory (``inversecsg.jsonl``,
``minimizers.json``, ``bsh.json``, ``backends.json``; each optional) and the published
figures (``published.json``), and writes ``report.md``, PNG plots and a self-contained
``report.html`` with a 3D view of every model whose tree is available.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..bench.store import ResultStore
from ..errors import InputError
from .viewer import render_page


@dataclass
class ReportInputs:
    synthesis: dict[str, dict] = field(default_factory=dict)
    minimizers: dict | None = None
    bsh: dict | None = None
    backends: dict | None = None
    published: dict = field(default_factory=dict)


def _load_json(path: Path):
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def load_inputs(results: Path, published: Path | None) -> ReportInputs:
    """Collect whatever result files exist under ``results``."""
    if not results.is_dir():
        raise InputError(f"results directory does not exist: {results}")
    inputs = ReportInputs()
    jsonl = results / "inversecsg.jsonl"
    if jsonl.exists():
        inputs.synthesis = dict(sorted(ResultStore(jsonl).records().items()))
    inputs.minimizers = _load_json(results / "minimizers.json")
    runs = _minimizer_runs(results)
    if runs and isinstance(inputs.minimizers, dict) and not inputs.minimizers.get("runs"):
        inputs.minimizers = {**inputs.minimizers, "runs": runs}
    inputs.bsh = _load_json(results / "bsh.json")
    inputs.backends = _load_json(results / "backends.json")
    if published is not None and published.exists():
        inputs.published = _load_json(published) or {}
    if not (inputs.synthesis or inputs.minimizers or inputs.bsh or inputs.backends):
        raise InputError(f"no benchmark results in {results} (expected inversecsg.jsonl, minimizers.json or bsh.json)")
    return inputs


def _minimizer_runs(results: Path) -> list[dict]:
    """Per-run points (minimizer, input nodes, seconds) from the minimizer benchmark's JSONL files."""
    runs = []
    for name in ("minimizers.shipped.jsonl", "minimizers.inflated.jsonl"):
        path = results / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a torn last line of an interrupted run
            seconds = (record.get("timing") or {}).get("total")
            if isinstance(record, dict) and record.get("minimizer") and seconds is not None:
                runs.append({"minimizer": record["minimizer"], "size": record.get("nodes_in", 0), "seconds": seconds})
    return runs


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value != 0 and (abs(value) < 10 ** -digits or abs(value) >= 1e5):
            return f"{value:.2e}"
        return f"{value:.{digits}f}".rstrip("0").rstrip(".") if "." in f"{value:.{digits}f}" else f"{value}"
    return str(value)


def markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _published_nodes(published: dict) -> dict[str, int]:
    table = published.get("inversecsg_2018", {}).get("sketch_final_nodes", {})
    return {k: v["nodes"] for k, v in table.items() if isinstance(v, dict) and "nodes" in v}


def synthesis_section(inputs: ReportInputs) -> tuple[str, list[list]]:
    records = inputs.synthesis
    if not records:
        return "", []
    theirs = _published_nodes(inputs.published)
    rows = []
    for model, rec in records.items():
        rows.append([
            model, rec.get("status"), rec.get("nodes"), rec.get("inversecsg_nodes", theirs.get(model)),
            rec.get("gt_nodes"), rec.get("valid"), rec.get("rel_volume_error"), rec.get("hausdorff_rel"),
            rec.get("seconds_total", rec.get("seconds")),
        ])
    ok = [r for r in rows if r[1] == "ok" and r[2] is not None]
    published = inputs.published.get("inversecsg_2018", {})
    lines = ["## Synthesis (InverseCSG benchmark)", ""]
    if ok:
        ours = [r[2] for r in ok]
        paired = [(r[2], r[3]) for r in ok if r[3] is not None]
        seconds = [r[8] for r in ok if r[8] is not None]
        lines += [
            f"- Models: {len(rows)} run, {len(ok)} finished"
            + (f", {sum(1 for r in ok if r[5])} valid" if any(r[5] is not None for r in ok) else ""),
            f"- Mean nodes: ours {statistics.mean(ours):.1f}"
            + (f", InverseCSG {statistics.mean(p[1] for p in paired):.1f} on the same models" if paired else ""),
            f"- Models where ours is larger than InverseCSG's: {sum(1 for a, b in paired if a > b)}" if paired else "",
            f"- Runtime: mean {statistics.mean(seconds):.1f} s, max {max(seconds):.1f} s per model"
            f" (InverseCSG: mean {published.get('runtime_min_mean', '–')} min, max {published.get('runtime_min_max', '–')} min)"
            if seconds else "",
            "",
        ]
    header = ["model", "status", "nodes", "InverseCSG nodes", "ground-truth nodes", "valid", "rel. volume error",
              "Hausdorff / diag", "seconds"]
    lines.append(markdown_table(header, rows))
    return "\n".join(line for line in lines if line is not None) + "\n", rows


def minimizers_section(inputs: ReportInputs) -> str:
    data = inputs.minimizers
    if not data:
        return ""
    lines = ["## Minimizers (Friedrich et al. 2020 pipeline)", ""]
    for part, title in (("inflated", "Inflated ground-truth trees"), ("shipped", "InverseCSG's shipped trees")):
        summary = data.get(part)
        if isinstance(summary, dict) and summary:
            keys = [k for k in ("runs", "valid", "recovered_le_original", "mean_original", "mean_nodes_in",
                                "mean_nodes_out", "mean_pipeline_seconds") if any(k in v for v in summary.values())]
            lines += [f"{title}:", "", markdown_table(["minimizer", *keys],
                                                      [[n, *(v.get(k) for k in keys)] for n, v in summary.items()]), ""]
    qubo = data.get("qubo")
    if isinstance(qubo, dict) and "instances" in qubo:
        lines += [f"- QUBO set cover reached the exact optimum on {qubo.get('optimal')} of {qubo.get('instances')} "
                  f"instances with at most {qubo.get('max_primes')} prime implicants.", ""]
    table2 = data.get("table2")
    if isinstance(table2, dict) and table2:
        rows = [[k, v.get("our_model"), v.get("paper_ms"), v.get("ours_direct_ms"), v.get("ratio")] for k, v in table2.items()]
        lines += ["Times beside Friedrich et al. Table 2 (data set 1; ms):", "",
                  markdown_table(["paper model / minimizer", "our tree", "paper ms", "ours ms", "ratio"], rows), ""]
    return "\n".join(lines) + "\n"


def bsh_section(inputs: ReportInputs) -> str:
    data = inputs.bsh
    if not data:
        return ""
    rows = data.get("rows", data if isinstance(data, list) else [])
    lines = ["## Boundary-sampled halfspaces", ""]
    if rows:
        keys = ["model", "halfspaces", "components", "patches", "samples", "iou", "seconds"]
        lines.append(markdown_table(keys, [[r.get(k) for k in keys] for r in rows]))
        lines.append("")
    table1 = inputs.published.get("bsh_2021", {}).get("table1", {})
    if table1:
        lines += ["Published (BSH Table 1: samples / components / patches):", ""]
        lines.append(markdown_table(["shape", "samples", "components", "patches"], [[k, *v] for k, v in table1.items()]))
    return "\n".join(lines) + "\n"


def plots(inputs: ReportInputs, rows: list[list], out: Path) -> list[str]:
    """Write the PNG plots; return their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    ok = [r for r in rows if r[1] == "ok" and r[2] is not None]
    if ok:
        fig, ax = plt.subplots(figsize=(11, 3.5))
        x = np.arange(len(ok))
        ax.bar(x - 0.2, [r[2] for r in ok], 0.4, label="ours")
        ax.bar(x + 0.2, [r[3] or 0 for r in ok], 0.4, label="InverseCSG")
        ax.set_xticks(x, [r[0] for r in ok], rotation=90, fontsize=7)
        ax.set_ylabel("nodes")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "nodes.png", dpi=110)
        plt.close(fig)
        written.append("nodes.png")
        for index, name, label, log in ((8, "runtime.png", "seconds per model", True),
                                        (6, "error.png", "relative volume error", False)):
            values = [r[index] for r in ok if isinstance(r[index], (int, float))]
            if not values:
                continue
            fig, ax = plt.subplots(figsize=(5, 3.2))
            bins = np.logspace(np.log10(max(min(values), 1e-3)), np.log10(max(values) + 1e-3), 20) if log else 20
            ax.hist(values, bins=bins)
            if log:
                ax.set_xscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel("models")
            fig.tight_layout()
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            written.append(name)
    points = (inputs.minimizers or {}).get("runs", [])
    if isinstance(points, list) and points:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for name in sorted({p.get("minimizer") for p in points}):
            mine = [p for p in points if p.get("minimizer") == name and p.get("seconds") is not None]
            ax.scatter([p.get("size", p.get("nodes_in", 0)) for p in mine], [p["seconds"] for p in mine], s=10, label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("problem size (input nodes)")
        ax.set_ylabel("seconds")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "minimizer_time.png", dpi=110)
        plt.close(fig)
        written.append("minimizer_time.png")
    return written


def _model_views(inputs: ReportInputs, results: Path, data: Path | None, limit: int) -> list[dict]:
    """Input mesh and our tree's mesh for each synthesized model whose tree was saved."""
    import trimesh

    from ..csg.mesh import to_trimesh
    from ..csg.scad import write_scad
    from ..csg.treeio import read_tree

    views = []
    for model, rec in inputs.synthesis.items():
        if len(views) >= limit:
            break
        tree_path = rec.get("tree_path")
        candidates = [results / tree_path] if tree_path else []
        candidates += [results / "trees" / f"{model}.json"]
        tree_file = next((p for p in candidates if p.exists()), None)
        if tree_file is None:
            continue
        tree = read_tree(tree_file)
        meshes = []
        source = data / model / "csg_high_res.off" if data else None
        if source is not None and source.exists():
            mesh = trimesh.load(source, process=False, force="mesh")
            meshes.append(("input mesh", mesh.vertices, mesh.faces))
        ours = to_trimesh(tree, min_fragments=32)
        meshes.append((f"ours ({rec.get('nodes', '?')} nodes)", ours.vertices, ours.faces))
        views.append({"name": model, "caption": f"rel. volume error {_fmt(rec.get('rel_volume_error'))}",
                      "meshes": meshes, "scad": write_scad(tree)})
    return views


def build_report(results: str | Path, out: str | Path, *, data: str | Path | None = None,
                 published: str | Path | None = None, html: bool = True, max_views: int = 50) -> dict:
    """Write ``report.md``, the PNG plots and (optionally) ``report.html`` into ``out``.

    Returns a dict with the paths written.
    """
    results, out = Path(results), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    inputs = load_inputs(results, Path(published) if published else None)
    synth_md, rows = synthesis_section(inputs)
    sections = [synth_md, minimizers_section(inputs), bsh_section(inputs)]
    images = plots(inputs, rows, out)
    md = "# csgsynth benchmark report\n\n" + "\n".join(s for s in sections if s)
    md += "\n" + "\n".join(f"![{name}]({name})" for name in images) + "\n"
    (out / "report.md").write_text(md)
    written = {"markdown": str(out / "report.md"), "plots": [str(out / i) for i in images]}
    if html:
        import base64

        body = _markdown_tables_to_html(md, out)
        for name in images:
            encoded = base64.b64encode((out / name).read_bytes()).decode()
            body += f'<img alt="{name}" src="data:image/png;base64,{encoded}">'
        views = _model_views(inputs, results, Path(data) if data else None, max_views)
        (out / "report.html").write_text(render_page("csgsynth benchmark report", body, views))
        written["html"] = str(out / "report.html")
    return written


def _markdown_tables_to_html(md: str, out: Path) -> str:
    """A small renderer for the report's own markdown (headings, bullets, tables)."""
    import html as _html

    parts, table = [], []

    def flush():
        if table:
            head, *body = table
            cells = lambda row, tag: "".join(f"<{tag}>{_html.escape(c.strip())}</{tag}>" for c in row.strip("|").split("|"))
            parts.append("<table><tr>" + cells(head, "th") + "</tr>"
                         + "".join("<tr>" + cells(r, "td") + "</tr>" for r in body if not r.startswith("|---")) + "</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("## "):
            parts.append(f"<h2>{_html.escape(line[3:])}</h2>")
        elif line.startswith("# ") or line.startswith("!["):
            continue
        elif line.startswith("- "):
            parts.append(f"<p>• {_html.escape(line[2:])}</p>")
        elif line.strip():
            parts.append(f"<p>{_html.escape(line)}</p>")
    flush()
    return "".join(parts)


__all__ = ["build_report", "load_inputs", "markdown_table"]
