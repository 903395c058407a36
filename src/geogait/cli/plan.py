"""``geogait plan LIBRARY --goal X Y THETA``: the letters of a library that reach a distant pose."""

from __future__ import annotations

import math
import os
from pathlib import Path

from geogait.errors import InputError
from geogait.cli.options import _add_debug

__all__ = ['cmd_plan', 'add_parser', 'MAX_PLAN_LETTERS']

#: Longest plan ``plan --max-letters`` accepts (cycles): each letter is one search step over the words of
#: --horizon letters (~1000 words for 3 gaits and 4 letters, well under a millisecond), so 10^5 letters stay
#: within a minute, and no robot runs 10^5 cycles toward one goal without replanning.
MAX_PLAN_LETTERS = 100_000


def _check_output_file(option: str, out) -> Path:
    """The output file ``out`` of ``option``, checked before the command computes anything.

    Its folder must exist and be writable, and ``out`` must not be a folder, so
    that a long computation never ends in "No such file or directory" naming
    a temporary file. Returns ``out`` as a ``Path``; raises
    :class:`~geogait.errors.InputError` naming the option and the fix.
    """
    out = Path(out)
    folder = out.parent
    if out.is_dir():
        raise InputError(f"{option} {out} is a folder; give a file name (e.g. {out / 'plan.json'})")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise InputError(f"{option} {out}: the folder {folder} {what}; create it first (mkdir -p {folder}) "
                         f"or choose another {option}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {out}: the folder {folder} is not writable; choose another {option}")
    return out


def cmd_plan(args):
    """``plan LIBRARY --goal X Y THETA``: the letters of a library that reach a distant pose.

    The output file, the goal and the library are checked before the search:
    a missing ``--out`` folder, a library of an unknown version or with
    implausible nets or gaits (:func:`geogait.coverage.read_library`), a goal
    heading beyond :data:`geogait.coverage.goals.MAX_GOAL_HEADING` and a goal
    beyond the library's reach (:func:`geogait.coverage.check_goal_reach`:
    further than ``--max-letters`` cycles of the library's longest motion per
    cycle) are input faults (exit 2).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``library``, ``goal`` (x, y in body lengths, theta in radians),
        ``horizon``, ``max_letters`` and ``out``.

    Raises
    ------
    InputError
        For a bad goal, ``--horizon``, ``--max-letters`` or ``--out``, or a goal beyond the library's reach;
        a library that cannot be read raises what :func:`geogait.coverage.read_library` raises.
    """
    import numpy as np

    from geogait.coverage import CoverageError, check_goal_reach, plan_word, read_library
    from geogait.coverage.goals import MAX_GOAL_HEADING  # the bound of goal files too (one bound for both)
    from geogait.data.fileio import write_json

    if not all(math.isfinite(x) for x in args.goal):
        raise InputError(f"--goal must be three finite numbers x y theta, got {args.goal}")
    if abs(args.goal[2]) > MAX_GOAL_HEADING:
        raise InputError(f"--goal theta {args.goal[2]:.6g} rad is more than {MAX_GOAL_HEADING / (2 * math.pi):.0f} "
                         "turns (MAX_GOAL_HEADING); give the goal heading in radians (within a turn)")
    if not 1 <= args.horizon <= 8:
        raise InputError(f"--horizon must be an integer from 1 to 8, got {args.horizon}")
    if not 1 <= args.max_letters <= MAX_PLAN_LETTERS:
        raise InputError(f"--max-letters must be an integer from 1 to {MAX_PLAN_LETTERS}, got {args.max_letters}")
    out = _check_output_file("--out", args.out) if args.out else None
    lib = read_library(args.library)
    goal = np.asarray(args.goal, dtype=float)
    try:
        check_goal_reach(lib["nets"], goal, max_letters=args.max_letters)
        plan = plan_word(lib["nets"], goal, horizon=args.horizon, max_letters=args.max_letters)
    except CoverageError as exc:
        raise InputError(f"{args.library}: {exc}" + (" (--max-letters)" if "longer plan" in str(exc) else ""))\
            from None
    result = {"goal": list(args.goal), "letters": list(plan.letters), "labels": list(plan.labels),
              "reached": np.asarray(plan.reached).tolist(), "error": float(plan.error),
              "converged": bool(plan.converged), "message": plan.message}
    if out is not None:
        write_json(out, result, indent=1, nonfinite="null")
    print(f"{len(plan.letters)} cycles: {' '.join(plan.labels) or '(none)'}\nreaches "
          f"{np.round(np.asarray(plan.reached), 4).tolist()}, pose error {plan.error:.4f} ({plan.message})"
          + (f"\nwrote {out}" if out is not None else ""), flush=True)


def add_parser(sub) -> None:
    """Add the ``plan`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    p = sub.add_parser("plan", help="the sequence of a library's gaits that reaches a distant pose",
                       description="Read a library (library.json of `geogait optimize --objective coverage`) and "
                       "find the cycles of its gaits (g1, g1^-1 = g1 run backwards, ...) whose composed net "
                       "motions reach the goal pose best: a receding-horizon search over the words of up to "
                       "--horizon letters. Prints the letters, the pose reached and the pose error (the "
                       "left-invariant distance of §3.3).")
    p.add_argument("library", help="a library.json")
    p.add_argument("--goal", type=float, nargs=3, required=True, metavar=("X", "Y", "THETA"),
                   help="goal pose in the start's body frame (body lengths, radians)")
    p.add_argument("--horizon", type=int, default=4, help="letters looked ahead (default: %(default)s)")
    p.add_argument("--max-letters", type=int, default=500,
                   help=f"longest plan, cycles, at most {MAX_PLAN_LETTERS} (default: %(default)s); a goal further "
                   "than this many cycles of the library's longest motion per cycle is refused")
    p.add_argument("--out", default=None, help="also write the plan as JSON here")
    _add_debug(p)
    p.set_defaults(func=cmd_plan)
