"""``csgsynth backends``: every registered minimizer and solver, and whether it runs here."""

from __future__ import annotations

import argparse
import importlib


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "backends",
        help="list the minimizers and synthesis solvers, their availability and capabilities",
        description="List every registered remaining-solid minimizer and synthesis backend.",
    )
    parser.set_defaults(func=run)


# Modules each synthesis backend imports when it runs (developer G's registry has no such field).
_SYNTHESIS_REQUIRES = {"sat": ("pysat.solvers",), "smt": ("z3",), "qubo": ("dwave.samplers", "dimod", "pysat.solvers"),
                       "ga": ()}


def _importable(modules) -> tuple[bool, str]:
    for module in modules:
        try:
            importlib.import_module(module)
        except Exception as exc:  # any failure to import means "not available"
            return False, f"cannot import {module}: {type(exc).__name__}"
    return True, ""


def rows() -> list[dict]:
    """One row per backend: kind, name, available, reason, exact, time_limit, weights."""
    from ..synth.minimizers import availability, get_minimizer, registered_minimizers

    out = []
    for name in registered_minimizers():
        caps = get_minimizer(name).capabilities
        ok, why = availability(name)
        out.append(dict(kind="minimizer", name=name, available=ok, reason=why, exact=caps.exact,
                        time_limit=caps.time_limit, weights=caps.weights))
    from ..synth.backend import backend_names, get_backend

    for name in backend_names():
        ok, why = _importable(_SYNTHESIS_REQUIRES.get(name, ()))
        if not ok:
            out.append(dict(kind="synthesis", name=name, available=False, reason=why, exact=False,
                            time_limit=True, weights=False))
            continue
        backend = get_backend(name)
        out.append(dict(kind="synthesis", name=name, available=ok, reason=why, exact=backend.proves_optimum,
                        time_limit=backend.time_limit, weights=False))
    return out


def run(args: argparse.Namespace) -> int:
    def mark(flag: bool) -> str:
        return "yes" if flag else "no"

    table = rows()
    header = f"{'kind':<10} {'name':<14} {'available':<10} {'exact':<6} {'time limit':<11} {'weights':<8} note"
    print(header)
    print("-" * len(header))
    for r in table:
        print(f"{r['kind']:<10} {r['name']:<14} {mark(r['available']):<10} {mark(r['exact']):<6} "
              f"{mark(r['time_limit']):<11} {mark(r['weights']):<8} {r['reason']}")
    return 0
