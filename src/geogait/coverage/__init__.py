"""Coverage of gait libraries over a group (thesis Chapter III).

* :mod:`.cost` — the words of a library and the coverage cost h_k (eq. 3.2), :class:`CoverageObjective`.
* :mod:`.goals` — goal designs (Fig. 3.2, §3.6.1, §3.9.1) as weighted goal sets.
* :mod:`.planner` — sequences of the library's letters that reach a distant pose.
* :mod:`.library` — library files (``library.json``) read back and checked.
"""

from geogait.coverage.cost import CoverageError, CoverageObjective, coverage_cost, library_letters, library_words, reduced_words
from geogait.coverage.planner import Plan, check_goal_reach, plan_reach, plan_word
from geogait.coverage.library import LIBRARY_FORMAT, LIBRARY_VERSION, read_library
from geogait.coverage.goals import (GOAL_DESIGNS, GoalSet, custom_goals, goal_design, grid_goals, hardware_grid_goals,
                    lateral_goals, wedge_goals)

__all__ = ["CoverageError", "CoverageObjective", "coverage_cost", "library_letters", "library_words", "reduced_words",
           "GOAL_DESIGNS", "GoalSet", "custom_goals", "goal_design", "grid_goals", "hardware_grid_goals",
           "lateral_goals", "wedge_goals", "Plan", "plan_word", "plan_reach", "check_goal_reach", "read_library",
           "LIBRARY_FORMAT", "LIBRARY_VERSION"]
