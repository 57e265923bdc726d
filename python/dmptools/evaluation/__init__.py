"""Evaluation of trained networks (2.5.3): resampling, DTW distances, statistics, figures, reports."""

from dmptools.evaluation.distance import dtw_distance, dtw_distances, resample_arc_length
from dmptools.evaluation.evaluate import Evaluation, EvaluationError, evaluate
from dmptools.evaluation.report import compare_runs, evaluate_run
from dmptools.evaluation.stats import anova_tukey, summarize, t_test

__all__ = ["Evaluation", "EvaluationError", "anova_tukey", "compare_runs", "dtw_distance", "dtw_distances",
           "evaluate", "evaluate_run", "resample_arc_length", "summarize", "t_test"]
