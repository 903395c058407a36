"""Benchmark: which gradient of the non-smooth coverage cost h_4 to climb (issue 14, item 3).

Run: ``python benchmarks/coverage_gradient.py`` (4- and 6-link swimmers, seeds 0-3, about 4 minutes
on 2 cores) or ``--quick`` (4-link, seeds 0-1). Prints the figures and writes
``benchmarks/results/coverage_gradient[_quick].json``.

h_k takes, for every goal, the minimum over words; it is piecewise smooth in the gaits' net motions.
The optimizer differentiates it by central differences through the nets
(:func:`geogait.optimize.optimizer.chain_gradient`), which at a point gives the gradient of every goal's
nearest word (a subgradient). The alternative is a soft minimum ``-t log sum exp(-d / t)``
(smooth everywhere, every nearby word pulls). Each variant runs :func:`geogait.coverage.study.
optimize_library` on the §3.6.1 goals from the §3.7 sines (30 cycles a trial, the thesis noise) and
is scored by the exact (hard-minimum) h_4 of the gaits run, per iteration: mean over seeds at
iterations 5 and 10, and the best after 10.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import save  # noqa: E402

from geogait.coverage import grid_goals  # noqa: E402
from geogait.coverage.study import optimize_library  # noqa: E402
from geogait.experiments._common import parallel_map  # noqa: E402
from geogait.systems import PurcellSwimmer  # noqa: E402

TEMPERATURES = (None, 0.03, 0.1)


def one(task):
    links, seed, temperature, iterations = task
    res = optimize_library(PurcellSwimmer(links), grid_goals(), iterations=iterations, seed=seed,
                           temperature=temperature)
    return res["before"].h_true.tolist()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    swimmers, seeds, iterations = ((4,), (0, 1), 11) if args.quick else ((4, 6), (0, 1, 2, 3), 11)
    tasks = [(links, s, t, iterations) for links in swimmers for t in TEMPERATURES for s in seeds]
    curves = parallel_map(one, tasks, jobs=args.jobs)
    results = {"iterations": iterations, "seeds": list(seeds), "variants": {}}
    for links in swimmers:
        for t in TEMPERATURES:
            hs = np.array([c for (l, s, tt, _), c in zip(tasks, curves) if l == links and tt == t])
            key = f"{links}-link, {'hard minimum' if t is None else f'soft minimum t={t}'}"
            row = {"h_at_5": float(hs[:, 5].mean()), "h_at_10": float(hs[:, 10].mean()),
                   "best_10": float(hs[:, :11].min(axis=1).mean()), "curves": hs.tolist()}
            results["variants"][key] = row
            print(f"{key:40s} mean true h_4 at iteration 5: {row['h_at_5']:.3f}, at 10: {row['h_at_10']:.3f}, "
                  f"best of 0-10: {row['best_10']:.3f}")
    save("coverage_gradient_quick" if args.quick else "coverage_gradient", results)


if __name__ == "__main__":
    main()
