"""Options several commands share, and help texts."""

from __future__ import annotations

import argparse

from geogait.cli.choices import system_names
from geogait.cli.output import LOCK_FILE_NAME

__all__ = ['EPILOG', 'CHECKED_HELP']

EPILOG = """\
the loop on your own robot:
  geogait simulate --out trial.csv          # or record a CSV: t,x,y,theta,<joint columns>[,cost]
  geogait fit trial.csv --out fit/          # phase, models, held-out Gamma, fit/model.npz
  geogait propose trial.csv --out next/     # next/setpoints.csv: the next gait to play
  ... run next/setpoints.csv on the robot, record, propose again with --params next/params.json

safety: propose always clamps the set-point table, by default to the trial's own joint range
  +- {margin:g} rad and {factor:g} x its peak joint speed (printed; --joint-limits/--max-rate override);
  implausible limits or gaits are refused. Trials are sanity-checked when read.

exit codes: 0 ok, 1 the data could not be fitted (or an internal error), 2 bad usage or input,
  130 interrupted (143 on SIGTERM). --debug (before or after COMMAND) prints the traceback of a failure.
"""


def _add_csv_options(p):
    p.add_argument("--cost", default=None,
                   help="CSV column with the cost rate (power); default: a column named 'cost' if present "
                   "(any case, quotes and a byte-order mark ignored)")


def _add_unit_options(p, *, length: bool = False):
    """``--time-scale``, ``--cost-scale`` and ``--travel`` (and with ``length``, ``--length-scale``): the units
    and the direction of travel of a trial file."""
    p.add_argument("--time-scale", type=float, default=None,
                   help="seconds per time unit of the file (e.g. 0.001 for milliseconds; default: seconds)")
    p.add_argument("--cost-scale", type=float, default=None,
                   help="factor on the cost column (e.g. 0.001 for mW, to W; default: as recorded)")
    p.add_argument("--travel", choices=("forward", "any"), default="forward",
                   help="how the body moves: 'forward' (default) warns when it travels sideways or backwards "
                   "to its heading (a rotated frame or a tail-first midline); 'any' for bodies that move "
                   "sideways on purpose (no front, a sidewinder)")
    if length:
        p.add_argument("--length-scale", default=None,
                       help="the file's length unit per body length, a number (x and y are divided by it; "
                       "default: poses in body lengths)")


def _add_output_options(p, default, what, *, quiet="print nothing on success"):
    p.add_argument("--out", default=default, help=f"{what} (default: %(default)s); locked by "
                   f"{LOCK_FILE_NAME} while the command runs")
    p.add_argument("--quiet", action="store_true", help=quiet)


def _add_seed(p):
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")


def _add_debug(p, default=argparse.SUPPRESS):
    p.add_argument("--debug", action="store_true", default=default,
                   help="on a failure, print the Python traceback too (for bug reports)")


def _add_system_options(p):
    p.add_argument("--system", choices=system_names(), default="purcell",
                   help="simulated swimmer (default: %(default)s)")
    p.add_argument("--links", type=int, default=3, help="links of the Purcell swimmer (default: %(default)s)")
    p.add_argument("--eta", type=float, default=0.025, help="driver noise eta of eq. 2.18 (default: %(default)s)")
    p.add_argument("--alpha", type=float, default=0.05, help="driver noise decay alpha (default: %(default)s)")


def _paragraphs(*texts, width: int = 92) -> str:
    """Help text of several paragraphs, each wrapped (for ``RawDescriptionHelpFormatter``)."""
    import textwrap

    return "\n\n".join(textwrap.fill(t.strip(), width) for t in texts)


#: The paragraph of ``fit --help`` and ``propose --help`` on how a trial is checked when read.
CHECKED_HELP = ("The trial is checked when read, by the same check in fit and propose "
                "(geogait.data.sanity.check_recording), commanded cmd_ columns included: impossible data (jumps "
                "beyond a physical speed, absurd values, a one-sample heading glitch, a constant cost, fewer than 7 "
                "cycles) is refused (exit 2); suspicious data (angles that look like degrees, a joint column that "
                "looks like a cost, a period that suggests time in ms or minutes, poses not in body lengths, a "
                "mirrored or rotated frame, a cost in other units) is reported on stderr as a warning naming the "
                "fix (--time-scale, --length-scale, --cost-scale, ...).")
