"""Evaluation: per-task ratios against A*, Table 1 aggregates, the ``upathfinder eval`` harness and the report.

Imports stay light (numpy and the core only); the report's matplotlib and torch load on first use.

Example:
    >>> from upathfinder.eval import aggregate
    >>> aggregate([1.0], [0.5], [True], [True])["exp_ratio_mean"]
    0.5
"""

from upathfinder.eval.evaluate import EvalResult, Evaluator, PlannerRun, evaluate, resolve_suite
from upathfinder.scoring import aggregate, keep_mask, task_ratios

__all__ = ["EvalResult", "Evaluator", "PlannerRun", "evaluate", "resolve_suite", "aggregate", "keep_mask",
           "task_ratios", "run_report"]


def __getattr__(name: str):
    if name == "run_report":
        from upathfinder.eval.report import run_report

        return run_report
    raise AttributeError(f"module 'upathfinder.eval' has no attribute {name!r}")
