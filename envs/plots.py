"""Figures of training and of trained policies (matplotlib ``Figure`` objects, Agg; no display needed)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["learning_curve_figure"]

_BASELINE_STYLES = ("--", ":", "-.", (0, (5, 1, 1, 1)))


def learning_curve_figure(episodes: Sequence[Sequence], evals: Sequence[Sequence[float]],
                          baselines: Mapping[str, tuple[float, float]], title: str = "learning curve",
                          window: int = 20):
    """Returns against training timesteps.

    Args:
        episodes: training episodes as (timesteps at the end, env index, return, length, reason)
            (:class:`envs.vec_adapter.EpisodeRecord`): dots, and their running mean over
            ``window`` episodes as a line (stochastic actions).
        evals: (timesteps, mean, std) of the deterministic policy on the held-out evaluation
            episodes: a line with a ±1 std band.
        baselines: name -> (mean, std) return of each baseline on the same evaluation
            episodes: horizontal lines (the std, mostly the spread between drive profiles, in
            the legend).
        title: axes title.
        window: running-mean window, episodes.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    if episodes:
        steps = np.array([e[0] for e in episodes], dtype=float)
        returns = np.array([e[2] for e in episodes], dtype=float)
        ax.plot(steps, returns, ".", color="0.7", markersize=3, label="training episodes (stochastic)")
        if returns.size >= window:
            kernel = np.ones(window) / window
            ax.plot(steps[window - 1:], np.convolve(returns, kernel, mode="valid"), color="0.35", lw=1.2,
                    label=f"training, running mean of {window}")
    if evals:
        e = np.asarray(evals, dtype=float)
        ax.plot(e[:, 0], e[:, 1], "o-", color="C0", lw=1.8, markersize=4,
                label="policy, held-out episodes (deterministic)")
        ax.fill_between(e[:, 0], e[:, 1] - e[:, 2], e[:, 1] + e[:, 2], color="C0", alpha=0.15)
    for k, (name, (mean, std)) in enumerate(baselines.items()):
        colour = f"C{k + 1}"
        ax.axhline(mean, color=colour, ls=_BASELINE_STYLES[k % len(_BASELINE_STYLES)], lw=1.4,
                   label=f"{name} {mean:.2f} ± {std:.2f}")
    ax.set_xlabel("training timesteps (env steps, all envs)")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def read_run(run_dir) -> tuple[list[tuple], list[tuple[float, float, float]], dict[str, tuple[float, float]]]:
    """(episodes, evals, baselines) of a ``fishsim train`` output folder, read from its
    ``episodes.csv``, ``eval.csv`` and ``baselines.json`` (as :func:`learning_curve_figure` takes them)."""
    import csv
    import json
    from pathlib import Path

    run = Path(run_dir)
    with open(run / "episodes.csv", newline="") as fh:
        episodes = [(int(r["timesteps"]), int(r["env_index"]), float(r["return"]), int(r["length"]),
                     r["termination_reason"]) for r in csv.DictReader(fh)]
    evals = []
    if (run / "eval.csv").is_file():
        with open(run / "eval.csv", newline="") as fh:
            evals = [(float(r["timesteps"]), float(r["return_mean"]), float(r["return_std"])) for r in csv.DictReader(fh)]
    baselines = {name: (v["return_mean"], v["return_std"])
                 for name, v in json.loads((run / "baselines.json").read_text()).items()}
    return episodes, evals, baselines


def compare_runs_figure(runs: Mapping[str, Sequence[Sequence[float]]], baselines: Mapping[str, tuple[float, float]],
                        title: str = "held-out return during training"):
    """Evaluation curves (timesteps, mean, std) of several runs (label -> evals) on the same
    held-out episodes, with the baselines as horizontal lines: the ablation figure."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for k, (label, evals) in enumerate(runs.items()):
        e = np.asarray(evals, dtype=float)
        if e.size:
            ax.plot(e[:, 0], e[:, 1], "o-", color=f"C{k}", lw=1.6, markersize=3, label=label)
            ax.fill_between(e[:, 0], e[:, 1] - e[:, 2], e[:, 1] + e[:, 2], color=f"C{k}", alpha=0.12)
    for k, (name, (mean, std)) in enumerate(baselines.items()):
        ax.axhline(mean, color="0.3", ls=_BASELINE_STYLES[k % len(_BASELINE_STYLES)], lw=1.2,
                   label=f"{name} {mean:.2f} ± {std:.2f}")
    ax.set_xlabel("training timesteps")
    ax.set_ylabel("return on held-out episodes (mean ± std)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def policy_forces_figure(records: Mapping[str, tuple[np.ndarray, np.ndarray]], plan: tuple[np.ndarray, np.ndarray],
                         force_range: tuple[float, float], title: str = "commanded force against drive frequency"):
    """Each policy's commanded internal forces against the drive frequency it saw.

    Args:
        records: policy name -> (drive frequency (T,) Hz, commanded force (T, N) N) per step.
        plan: (frequencies (F,) Hz, forces (F, N) N) of the modal plan (MatchedForce), drawn as lines.
        force_range: the drivers' range, N (axis limits).
    """
    from matplotlib.figure import Figure

    n = plan[1].shape[1]
    fig = Figure(figsize=(3.2 * n, 3.6), layout="constrained")
    axes = fig.subplots(1, n, sharey=True)
    axes = np.atleast_1d(axes)
    for j, ax in enumerate(axes):
        for k, (name, (freq, force)) in enumerate(records.items()):
            ax.plot(freq, force[:, j], ".", markersize=2, alpha=0.35, color=f"C{k}", label=name)
        ax.plot(plan[0], plan[1][:, j], "k-", lw=1.5, label="modal plan (MatchedForce)")
        ax.set_title(f"module {j + 1}")
        ax.set_xlabel("drive frequency (Hz)")
        ax.set_ylim(*force_range)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("commanded internal force (N)")
    axes[-1].legend(fontsize=7, markerscale=4)
    fig.suptitle(title)
    return fig


def heading_figure(traces: Mapping[str, np.ndarray], title: str = "heading against target"):
    """Heading (deg) against time per policy, with the target heading: ``traces`` maps a policy
    name to rows (time s, heading rad, target rad), (T, 3)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    first = next(iter(traces.values()))
    ax.step(first[:, 0], np.degrees(first[:, 2]), "k--", where="post", lw=1.4, label="target heading")
    for k, (name, rows) in enumerate(traces.items()):
        ax.plot(rows[:, 0], np.degrees(rows[:, 1]), color=f"C{k}", lw=1.5, label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("heading (deg, counter-clockwise > 0)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
