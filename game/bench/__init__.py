"""``splashbox bench [perf|accuracy|stress|all] [--quick] [--out DIR] [--json]``.

Each suite runs its scenes headless, shows a progress bar on stderr and writes into DIR/<suite>/:
results.json (every run: case, settings, wall time, measurements), results.md (a table) and PNG
plots. The suites live in their own modules and share game.bench.report.
"""

from __future__ import annotations

import importlib

SUITES = ("perf", "accuracy", "stress")


def main(args) -> int:
    from game.cli import BadInput

    names = SUITES if args.suite == "all" else (args.suite,)
    worst = 0
    results = {}
    for name in names:
        try:
            module = importlib.import_module(f"game.bench.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"game.bench.{name}":
                raise
            raise BadInput(f"bench: the {name} suite is not available in this version") from None
        outcome = module.run(quick=args.quick, out=args.out)
        results[name] = outcome
        worst = max(worst, outcome.get("exit", 0))
    if args.json:
        import json

        print(json.dumps({name: r.get("summary", {}) for name, r in results.items()}))
    return worst
