"""``vgsd table1``: every method on every PointMass prior distribution, over seeds.

Each (method, distribution, seed) is one *cell*: train with the method's defaults and the same
budget of environment steps, roll out its K skills, score them against the prior's mode labels
(the only place labels are read). Cells are written to ``OUT/table1/cells`` as they finish, so
an interrupted table resumes where it stopped; then ``OUT/table1.{md,json,png}`` are written from
all cells. The finetuning comparison (phase 3) runs inside the cells of the methods it compares.
"""

from __future__ import annotations

from vgsd_ros.evaluation.comparison import prior_bag
from vgsd_ros.evaluation.table1.cells import ABLATIONS, FULL, METHODS, QUICK, Budget, Cell
from vgsd_ros.evaluation.table1.runner import run_cell, run_table

__all__ = ["ABLATIONS", "FULL", "METHODS", "QUICK", "Budget", "Cell", "prior_bag", "run_cell", "run_table"]
