"""Frequency-matching experiments: metrics of a run, sweep grids and their executor."""

from fishsim.experiments.metrics import (MetricsError, SwimMetrics, compute_metrics, metrics_status, period_means,
                                        settled_period)

__all__ = ["MetricsError", "SwimMetrics", "compute_metrics", "metrics_status", "period_means", "settled_period"]
