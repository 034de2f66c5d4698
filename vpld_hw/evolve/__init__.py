"""Genetic algorithm (ask/tell), operators, genomes, run loop, checkpoints and statistics.

* :mod:`.genome` -- :class:`Block`, :class:`GenomeSpec`: integer genomes and crossover operators;
* :mod:`.ga` -- :class:`GA`: the thesis's two-stage binary tournament GA, ask/tell;
* :mod:`.run` -- :func:`run` (one seeded run, checkpoints, resume) and :func:`runs` (many seeds);
* :mod:`.stats` -- :func:`summarize`: generations / time to solution, mean, median, CV;
* :mod:`.report` -- :func:`report.write`: ``results.json`` and the PNG plots.
"""

from . import report
from .ga import GA, GA_FORMAT, Best
from .genome import CROSSOVERS, Block, Genomes, GenomeSpec
from .run import (
    CHECKPOINT_FORMAT,
    CountedFitness,
    Progress,
    RunResult,
    RunsResult,
    check_checkpoint,
    load_genome,
    run,
    runs,
    save_genome,
)
from .stats import summarize

__all__ = [
    "CHECKPOINT_FORMAT",
    "CROSSOVERS",
    "CountedFitness",
    "GA",
    "GA_FORMAT",
    "Best",
    "Block",
    "GenomeSpec",
    "Genomes",
    "Progress",
    "RunResult",
    "RunsResult",
    "check_checkpoint",
    "load_genome",
    "report",
    "run",
    "runs",
    "save_genome",
    "summarize",
]
