"""PNG figures of a benchmark run: the figure cases' responses, success and score per controller,
and the loads, each with its interval drawn."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexlaunch_env.sim.scenarios import figure_cases


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(results: dict[str, Any], out_dir: Path) -> list[Path]:
    paths = [_responses(results, out_dir), _aggregates(results, out_dir)]
    for split in results["splits"]:
        paths.append(_case_bars(results, out_dir, split, "success", f"success_{split}.png", "success rate (Wilson 95 %)"))
        paths.append(_case_bars(results, out_dir, split, "score", f"score_{split}.png", "episode score (mean, 95 % CI)"))
    return [path for path in paths if path is not None]


def _responses(results: dict[str, Any], out_dir: Path) -> Path | None:
    cases = {title: name for title, name in figure_cases().items() if name in results["traces"]}
    if not cases:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(2, len(cases), figsize=(4 * len(cases), 6), squeeze=False)
    for column, (title, name) in enumerate(cases.items()):
        for controller, trace in results["traces"][name].items():
            time_s = np.array(trace["time_s"])
            axes[0, column].plot(time_s, trace["theta_deg"], label=controller, linewidth=0.9)
            axes[1, column].plot(time_s, trace["eps_deg"], label=controller, linewidth=0.8)
        time_s = np.array(next(iter(results["traces"][name].values()))["time_s"])
        command = next(iter(results["traces"][name].values()))["theta_cmd_deg"]
        axes[0, column].plot(time_s, command, "k--", linewidth=0.8, label="command")
        for bound in (-6.0, 6.0):
            axes[1, column].axhline(bound, color="grey", linestyle=":", linewidth=0.8)
        axes[0, column].set_title(title, fontsize=9)
        axes[0, column].set_ylabel("theta (deg)")
        axes[1, column].set_ylabel("eps_T (deg); +/-6 deg stops")
        axes[1, column].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"episode 0 of each controller, {results['horizon_s']:g} s")
    fig.tight_layout()
    path = out_dir / "responses.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _aggregates(results: dict[str, Any], out_dir: Path) -> Path:
    """Per split: each controller's pooled success rate and its score IQM, with their intervals."""
    plt = _pyplot()
    splits = list(results["splits"])
    controllers = list(results["controllers"])
    fig, axes = plt.subplots(len(splits), 2, figsize=(11, 1.2 + 0.6 * len(controllers) * len(splits)), squeeze=False)
    positions = np.arange(len(controllers))
    for row, split in enumerate(splits):
        parts = [results["controllers"][c][split] for c in controllers]
        rate = np.array([p["success_rate"] for p in parts])
        low = np.array([p["success_ci95"][0] for p in parts])
        high = np.array([p["success_ci95"][1] for p in parts])
        axes[row, 0].errorbar(rate, positions, xerr=[rate - low, high - rate], fmt="o", capsize=3)
        axes[row, 0].set_xlim(-0.02, 1.02)
        axes[row, 0].set_title(f"{split}: success rate (Wilson 95 %)", fontsize=9)
        score = np.array([p["score"]["iqm"] for p in parts])
        score_low = np.array([p["score"]["ci95"][0] for p in parts])
        score_high = np.array([p["score"]["ci95"][1] for p in parts])
        axes[row, 1].errorbar(score, positions, xerr=[score - score_low, score_high - score], fmt="o", capsize=3)
        axes[row, 1].set_xscale("log")
        axes[row, 1].set_title(f"{split}: episode score IQM (stratified bootstrap 95 %), lower is better", fontsize=9)
        for column in (0, 1):
            axes[row, column].set_yticks(positions)
            axes[row, column].set_yticklabels(controllers if column == 0 else [""] * len(controllers), fontsize=8)
            axes[row, column].grid(axis="x", alpha=0.3)
    fig.tight_layout()
    path = out_dir / "aggregates.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _case_bars(results: dict[str, Any], out_dir: Path, split: str, kind: str, filename: str, xlabel: str) -> Path:
    """One horizontal group per case of a split, one bar per controller, its interval drawn."""
    plt = _pyplot()
    names = results["splits"][split]
    controllers = list(results["controllers"])
    height = 0.8 / len(controllers)
    fig, axis = plt.subplots(figsize=(10, 1.0 + 0.32 * len(names) * len(controllers) ** 0.5))
    positions = np.arange(len(names))[::-1]
    for index, controller in enumerate(controllers):
        values, low, high = [], [], []
        for name in names:
            summary = results["scenarios"][name][controller]
            if kind == "success":
                value = summary["success_rate"]
                interval = summary["success_ci95"] or [value, value]
            else:
                value = summary["score"]["mean"]
                half = summary["score"]["ci95"]
                half = 0.0 if half is None or not np.isfinite(half) else half
                interval = [value - half, value + half]
            values.append(value)
            low.append(value - interval[0])
            high.append(interval[1] - value)
        axis.barh(positions - index * height, values, height, xerr=[low, high], capsize=2, label=controller)
    axis.set_yticks(positions - 0.4 + height / 2)
    axis.set_yticklabels([name.split("/", 1)[1] for name in names], fontsize=8)
    if kind == "score":
        axis.set_xscale("log")
    axis.set_xlabel(xlabel)
    axis.set_title(f"{split} split, {results['horizon_s']:g} s episodes")
    axis.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = out_dir / filename
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
