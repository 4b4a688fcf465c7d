"""How a fleet's units are cut into tasks: small units batched so that a task holds about a second of work
(the scheduler's cost per task, a few milliseconds, stays small beside it), large units alone, the largest
tasks first so that the workers finish together.

The cost of a unit is estimated from the size of its data files, which costs one ``stat`` a file (a
fleet whose manifest globs a year of daily files per unit has many): :data:`UNIT_COST_S` (loading and
saving its state) plus :data:`ROW_COST_S` per row (fault estimation of the coil model, reading the data,
writing the history), rows being bytes / :data:`PARQUET_BYTES_PER_ROW` (a Parquet file of the coil's four
columns) or / :data:`CSV_BYTES_PER_ROW`; both costs measured with ``benchmarks/bench_fleet.py`` on a 2-core
machine.  A row of a text file (a trend-log export) costs :data:`CSV_ROW_COST_S` more: its cells are parsed
as text, its time stamps as local dates (measured: 14-21 us a row for a 1-minute export of eleven points,
58 bytes a row, on the same machine).  The estimate only shapes the batches; a wrong one costs balance,
never correctness.
"""

from pathlib import Path

__all__ = ["UNIT_COST_S", "ROW_COST_S", "CSV_ROW_COST_S", "TARGET_TASK_S", "PARQUET_BYTES_PER_ROW",
           "CSV_BYTES_PER_ROW", "estimate_rows", "estimate_cost_s", "unit_cost_s", "plan_batches"]

#: fixed cost of a unit's update (its state loaded and saved, its history part opened), s
UNIT_COST_S = 0.05
#: cost per data row (coil FRM, fault estimation; reading 4 columns, writing the history), s
ROW_COST_S = 0.6e-6
#: what reading a row of a text file adds (parsing its cells and time stamp), s
CSV_ROW_COST_S = 15e-6
#: the work a task of small units is given, s
TARGET_TASK_S = 1.0
#: bytes per row of a data file (the coil's t_s and three model columns), for the estimate only
PARQUET_BYTES_PER_ROW = 24.0
CSV_BYTES_PER_ROW = 60.0


def estimate_rows(files):
    """Rows in ``files``, estimated from their sizes; a file that cannot be seen counts 0."""
    n = 0.0
    for f in files:
        try:
            size = Path(f).stat().st_size
        except OSError:
            continue
        n += size / (PARQUET_BYTES_PER_ROW if str(f).lower().endswith(".parquet") else CSV_BYTES_PER_ROW)
    return int(n)


def estimate_cost_s(files):
    """The estimated seconds of a unit's update from its data files' sizes (module docstring)."""
    cost = UNIT_COST_S
    for f in files:
        rows = estimate_rows([f])
        cost += rows * (ROW_COST_S if str(f).lower().endswith(".parquet") else ROW_COST_S + CSV_ROW_COST_S)
    return cost


def unit_cost_s(rows):
    return UNIT_COST_S + ROW_COST_S * rows


def plan_batches(tasks, n_workers, target_task_s=TARGET_TASK_S, units_per_task=None):
    """Cut ``tasks`` (objects with ``rows``, and ``cost_s`` where known: :func:`estimate_cost_s`) into
    batches: lists of tasks, the most work first.

    ``units_per_task`` fixes the batch size instead (in the given order).  Otherwise units are packed,
    largest first, until a batch holds ``target_task_s`` of estimated work; when the whole fleet holds less
    than two such tasks per worker the target is lowered so that every worker gets at least two."""
    tasks = list(tasks)
    if not tasks:
        return []
    if units_per_task is not None:
        k = max(int(units_per_task), 1)
        return [tasks[i : i + k] for i in range(0, len(tasks), k)]
    costs = {id(t): unit_cost_s(t.rows) if getattr(t, "cost_s", None) is None else float(t.cost_s) for t in tasks}
    total = sum(costs.values())
    target = min(float(target_task_s), total / (2 * max(int(n_workers), 1)))
    batches, current, work = [], [], 0.0
    for t in sorted(tasks, key=lambda t: -costs[id(t)]):
        current.append(t)
        work += costs[id(t)]
        if work >= target:
            batches.append(current)
            current, work = [], 0.0
    if current:
        batches.append(current)
    return sorted(batches, key=lambda b: -sum(costs[id(t)] for t in b))
