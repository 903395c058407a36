"""The configuration of an ``optimize`` run (``run.json``), which ``--resume`` must repeat."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from geogait.errors import InputError
from geogait.options import Options
from geogait.cli.checks import _short
from geogait.cli.choices import _goal_designs

__all__ = ['RUN_FILE_NAME', 'RUN_FORMAT', 'RUN_VERSION', 'RUN_KEYS', 'COVERAGE_RUN_KEYS', 'RunConfig']

#: The configuration of an ``optimize`` run, beside its checkpoint.
RUN_FILE_NAME = "run.json"


RUN_FORMAT, RUN_VERSION = "geogait-run", 1


#: What an ``optimize --resume`` must repeat exactly (``--iterations`` may grow, ``--quiet`` differ).
RUN_KEYS = ("system", "links", "eta", "alpha", "objective", "start", "bumps", "cycles", "seed")


#: What a coverage ``optimize --resume`` must repeat too.
COVERAGE_RUN_KEYS = ("gaits", "goals", "words", "locked_iterations")


#: What a run file holds for an option it did not record (a run.json of an older geogait).
NOT_RECORDED = "(not recorded)"


@dataclasses.dataclass(frozen=True)
class RunConfig(Options):
    """What identifies an ``optimize`` run: the options ``--resume`` must repeat (``run.json``'s ``config``).

    Parameters
    ----------
    system, links, eta, alpha, objective, start, bumps, cycles, seed
        The command line's ``--system`` (``links`` only for the Purcell swimmer), the driver's noise
        ``--eta``/``--alpha``, ``--objective``, ``--start`` (``"reciprocal"`` or a resolved path),
        ``--bumps``, ``--cycles`` per trial and ``--seed``.
    gaits, goals, words, locked_iterations
        The coverage run's options (None for a single-gait run).
    """

    system: object = None
    links: object = None
    eta: object = None
    alpha: object = None
    objective: object = None
    start: object = None
    bumps: object = None
    cycles: object = None
    seed: object = None
    gaits: object = None
    goals: object = None
    words: object = None
    locked_iterations: object = None

    def to_json(self) -> dict:
        """The ``config`` entry of ``run.json`` (a single-gait run leaves the coverage options out).

        Returns
        -------
        dict
        """
        config = self.to_dict()
        if self.objective != "coverage":
            for key in COVERAGE_RUN_KEYS:
                config.pop(key)
        return config

    def recorded(self, config: dict) -> "RunConfig":
        """The configuration a ``run.json`` recorded, in the options this run compares.

        Parameters
        ----------
        config : dict
            ``run.json``'s ``config``; an option this run has and the file lacks reads as
            :data:`NOT_RECORDED`, unknown entries are ignored (a newer geogait's).

        Returns
        -------
        RunConfig
        """
        mine = self.to_json()
        return RunConfig(**{f.name: config.get(f.name, NOT_RECORDED if f.name in mine else None)
                            for f in dataclasses.fields(self)})


def _run_config(args) -> RunConfig:
    """What identifies an ``optimize`` run (see :data:`RUN_KEYS`, :data:`COVERAGE_RUN_KEYS`), from its command line."""
    start = args.start if args.start == "reciprocal" else str(Path(args.start).resolve())
    config = {"system": args.system, "links": args.links if args.system == "purcell" else None, "eta": args.eta,
              "alpha": args.alpha, "objective": args.objective, "start": start, "bumps": args.bumps,
              "cycles": args.cycles, "seed": args.seed}
    if args.objective == "coverage":
        goals = args.goals if args.goals in _goal_designs() else str(Path(args.goals).resolve())
        config.update(gaits=args.gaits, goals=goals, words=args.words, locked_iterations=args.locked_iterations)
    return RunConfig(**config)


def _check_run_config(run_file: Path, mine: RunConfig) -> None:
    """Refuse ``--resume`` when ``run_file`` records another configuration, naming both values."""
    from geogait.data.fileio import read_json

    saved = read_json(run_file, what="run configuration")
    if not (isinstance(saved, dict) and saved.get("format") == RUN_FORMAT and isinstance(saved.get("config"), dict)):
        raise InputError(f"{run_file} is not a geogait run configuration (a JSON object with format "
                         f"{RUN_FORMAT!r} and 'config'); it may be damaged: start again in another --out")
    version = saved.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= RUN_VERSION:
        raise InputError(f"{run_file} has run-configuration version {_short(repr(version), 40)}; this geogait "
                         f"reads versions 1 to {RUN_VERSION} (written by a newer geogait, or altered): resume it "
                         "with the geogait that wrote it, or start again in another --out")
    diffs = [f"--{key} {_short(repr(then), 200)} (checkpoint) vs {now!r} (now)"
             for key, (now, then) in mine.differences(mine.recorded(saved["config"])).items()]
    if diffs:
        raise InputError(f"--resume: the run in {run_file.parent} was started with another configuration: "
                         + "; ".join(diffs) + ". Repeat the original options to continue it, or choose "
                         "another --out for a new run")
