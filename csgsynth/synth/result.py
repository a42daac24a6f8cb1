"""The result of ``synthesize``: the tree, its metrics, per-stage timings, per-segment records."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..csg.tree import Node
from ..problem import Problem
from .divide import SegmentRecord


@dataclass(frozen=True, eq=False)
class Result:
    """A synthesized tree and how it was obtained.

    Attributes
    ----------
    tree : Node
    problem : Problem
        What synthesis saw (surfaces, solids, CITs).
    metrics : dict
        ``nodes``, ``primitives``, ``valid`` (no CIT representative and no volume
        sample in a pure CIT classified against its label), ``cit_errors``,
        ``volume_samples``, ``volume_errors``, ``volume_mesh_disagreements`` (samples
        where the mesh itself disagrees with its pure CIT's label), ``segments``, ``optimal_segments``, ``fallback_segments``,
        ``timed_out``, and, when a mesh is known, error metrics added by callers.
    info : dict
        ``info["timing"]``: seconds per stage (``detect``, ``cit``, ... from the front
        end, ``synth``, ``simplify``, ``validate``, ``total``); options and front-end
        statistics.
    segments : tuple of SegmentRecord
    """

    tree: Node
    problem: Problem
    metrics: dict
    info: dict = field(default_factory=dict)
    segments: tuple[SegmentRecord, ...] = ()

    @property
    def fallback_segments(self) -> list[str]:
        return [r.path for r in self.segments if r.used and r.status == "fallback"]

    def summary(self) -> str:
        """A one-screen human summary."""
        m = self.metrics
        timing = self.info.get("timing", {})
        lines = [
            f"nodes {m['nodes']}  primitives {m['primitives']}  valid {m['valid']}"
            f"  (CIT errors {m['cit_errors']}, volume-sample errors {m['volume_errors']} of {m['volume_samples']};"
            f" mesh disagrees with a pure CIT's label at {m.get('volume_mesh_disagreements', 0)})",
            ("segments of the negatives " if m.get("path") == "complement-cegis" else "segments ")
            + f"{m['segments']}  optimal {m['optimal_segments']}  fell back {m['fallback_segments']}"
            + (f"  greedy covers kept {m['greedy_parts']}" if m.get("greedy_parts") else "")
            + ("  [time limit reached]" if m.get("timed_out") else ""),
        ]
        if m.get("greedy_nodes") is not None:
            complement, split = m.get("complement_nodes"), m.get("complement_cegis_nodes")
            lines.append(f"tree from the {m.get('path')} path (CEGIS {m.get('cegis_nodes')} nodes,"
                         + ("" if split is None else f" box minus the CEGIS cover of the negatives {split} nodes,")
                         + f" greedy cover optimized {m['greedy_nodes']} nodes"
                         + ("" if complement is None else f", box minus the negatives' greedy cover {complement} nodes")
                         + ")")
            fell = [r for r in self.segments if r.status == "fallback"]
            if m.get("path") in ("greedy", "complement") and fell:  # the records are the CEGIS side's
                lines.append(f"the CEGIS path's tree (not kept) had {len(fell)} parts on Algorithm 1: "
                             + ", ".join(f"{r.path} ({r.reason})" for r in fell[:10]) + (" ..." if len(fell) > 10 else ""))
        opt = self.info.get("optimization") or {}
        if opt.get("nodes"):
            lines.append(f"optimization pipeline ({opt['minimizer']}): " + " -> ".join(map(str, opt["nodes"])) + " nodes")
        contracted = m.get("nodes_before_merge", m["nodes"])
        if m.get("nodes_before_contract", contracted) != contracted:
            lines.append(f"planes into box / cylinder leaves: {m['nodes_before_contract']} -> {contracted} nodes")
        merge = self.info.get("merge") or {}
        merged = m.get("nodes_before_fold", m["nodes"])
        if merge:
            lines.append(f"term merging: {contracted} -> {merged} nodes ({len(merge.get('subtrees', []))} subtrees "
                         f"re-solved, {len(merge.get('merged', []))} merges, "
                         f"{merge.get('tried', 0)} attempts in {merge.get('seconds', 0):.1f} s"
                         + {"deadline": ", stopped at the time limit",
                            "tries": ", stopped at its attempt limit"}.get(merge.get("stopped"), "") + ")")
        if merged != m["nodes"]:
            lines.append(f"complements folded into differences: {merged} -> {m['nodes']} nodes")
        if "rel_volume_error" in m:
            lines.append(f"rel. volume error {m['rel_volume_error']:.4%}  hausdorff {m.get('hausdorff_rel', float('nan')):.4%}")
        if self.fallback_segments:
            fell = [r for r in self.segments if r.used and r.status == "fallback"]
            shown = ", ".join(f"{r.path} ({r.reason})" for r in fell[:10])
            lines.append(f"fallback (Algorithm 1) on {len(fell)} parts: {shown}"
                         + (f" and {len(fell) - 10} more (all in the report's segments)" if len(fell) > 10 else ""))
        restarts = self.info.get("restarts")
        if restarts:
            runs = ", ".join(f"seed {s}: {n}" for s, n in zip(restarts["seeds"], restarts["nodes"]))
            lines.append(f"restarts: {runs} nodes; kept seed {restarts['kept_seed']}"
                         + (f" ({restarts['skipped']})" if restarts.get("skipped") else ""))
        from ..geometry.detect import DEFAULT_RUNS

        front = self.info.get("frontend") or {}
        runs = front.get("ransac_runs")
        if runs and (runs < DEFAULT_RUNS or front.get("ransac_deadline_reached")):
            lines.append(f"detection stopped at its share of the time limit, in RANSAC run {runs} of {DEFAULT_RUNS}")
        lines.append("time  " + "  ".join(f"{k} {v:.2f}s" for k, v in timing.items()))
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {
            "metrics": self.metrics,
            "info": self.info,
            "segments": [r.to_json() for r in self.segments],
        }


__all__ = ["Result"]
