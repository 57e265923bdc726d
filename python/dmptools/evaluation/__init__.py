"""Evaluation of trained networks (2.5.3): resampling, DTW distances, statistics, figures, reports."""

from dmptools.evaluation.distance import dtw_distance, dtw_distances, resample_arc_length

__all__ = ["dtw_distance", "dtw_distances", "resample_arc_length"]
