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
    paths: list[Path | None] = [*_figure_responses(results, out_dir), _aggregates(results, out_dir)]
    for split in results["splits"]:
        paths.append(_case_heatmap(results, out_dir, split, "success", f"success_{split}.png"))
        paths.append(_case_heatmap(results, out_dir, split, "score", f"score_{split}.png"))
    return [path for path in paths if path is not None]


# The paper's Figs. 8-16 as the benchmark's figure cases show them: figure -> (case figure,
# panels); a panel is (trace key, y label, limit key or None, with the command line). Figs. 11,
# 12, 14 and 16 plot other signals of the cases of Figs. 10, 10, 13 and 15.
FIGURES: dict[str, tuple[str, tuple[tuple[str, str, str | None, bool], ...]]] = {
    "Fig. 8": ("Fig. 8", (("theta_deg", "theta (deg)", None, True), ("eps_deg", "eps_T (deg)", "eps_deg", False))),
    "Fig. 9": ("Fig. 9", (("theta_deg", "theta (deg)", None, True), ("eps_deg", "eps_T (deg)", "eps_deg", False))),
    "Fig. 10": ("Fig. 10", (("theta_deg", "theta (deg)", None, True), ("eps_deg", "eps_T (deg)", "eps_deg", False))),
    "Fig. 11": ("Fig. 10", (("actuator_moment_kn_m", "actuator moment I_e eps_ddot (kN m)", None, False),)),
    "Fig. 12": ("Fig. 10", (("peak_deflection_mm", "peak deflection (mm)", None, False),)),
    "Fig. 13": (
        "Fig. 13",
        (
            ("theta_deg", "theta (deg)", None, True),
            ("eps_deg", "eps_T (deg)", "eps_deg", False),
            ("eps_dot_deg_s", "swivel rate (deg/s)", "eps_dot_deg_s", False),
        ),
    ),
    "Fig. 14": (
        "Fig. 13",
        (("theta_meas_deg", "gyro theta_meas (deg)", None, True), ("q_meas_deg_s", "gyro q_meas (deg/s)", None, False)),
    ),
    "Fig. 15": (
        "Fig. 15",
        (
            ("theta_deg", "theta (deg)", None, True),
            ("eps_deg", "eps_T (deg)", "eps_deg", False),
            ("eps_dot_deg_s", "swivel rate (deg/s)", "eps_dot_deg_s", False),
        ),
    ),
    "Fig. 16": (
        "Fig. 15",
        (("theta_meas_deg", "gyro theta_meas (deg)", None, True), ("q_meas_deg_s", "gyro q_meas (deg/s)", None, False)),
    ),
}
RIGID_EQUIVALENT = {"theta_meas_deg": "theta_deg", "q_meas_deg_s": "q_deg_s"}  # drawn thin beside the gyro signal
PAPER_MARKS = {"Fig. 12": (1.2, 8.0, "paper: about 8 mm at t = 1.2 s")}


def shown_controllers(results: dict[str, Any]) -> list[str]:
    """The controllers the response figures draw: every classical one, and of each RL algorithm
    the seed that ships (all seeds would bury the picture; the tables keep them)."""
    algorithms = results.get("algorithms", {})
    seeds = {name for summary in algorithms.values() for name in summary["seeds"]}
    shipped = set()
    for summary in algorithms.values():
        run_seed = str(summary["shipped_run"]).rstrip("/").rsplit("_seed", 1)[-1]
        shipped |= {name for name in summary["seeds"] if name.endswith(f"seed {run_seed}")}
    return [name for name in results["controllers"] if name not in seeds or name in shipped]


def _figure_responses(results: dict[str, Any], out_dir: Path) -> list[Path]:
    """One PNG per paper figure (fig08.png ... fig16.png): per controller the median over the
    case's episodes and the 10-90 % band, the command dashed, the swivel and rate limits dotted,
    the full horizon; a caption with the episodes and how many were still flying at the end."""
    titles = {str(title).split(" (")[0]: name for title, name in figure_cases().items()}
    controllers = shown_controllers(results)
    plt = _pyplot()
    paths = []
    for figure, (case_figure, panels) in FIGURES.items():
        case = titles.get(case_figure)
        if case is None or case not in results["traces"]:
            continue
        traces = results["traces"][case]
        fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.6 * len(panels) + 0.8), sharex=True, squeeze=False)
        for row, (key, label, limit, command) in enumerate(panels):
            axis = axes[row, 0]
            for index, controller in enumerate(name for name in controllers if name in traces):
                trace = traces[controller]
                time_s = np.array(trace["time_s"])
                color = f"C{index}"
                low, mid, high = (np.array(trace[key][p], dtype=float) for p in ("p10", "p50", "p90"))
                flying_end = trace["flying"][-1]
                axis.fill_between(time_s, low, high, color=color, alpha=0.2, linewidth=0)
                axis.plot(time_s, mid, color=color, linewidth=1.2, label=f"{controller} (flying at the end: {flying_end:.0%})")
                if key in RIGID_EQUIVALENT:
                    rigid = np.array(trace[RIGID_EQUIVALENT[key]]["p50"], dtype=float)
                    axis.plot(time_s, rigid, color=color, linewidth=0.6, linestyle="--")
            first = traces[next(name for name in controllers if name in traces)]
            if command:
                axis.plot(
                    first["time_s"], np.array(first["theta_cmd_deg"]["p50"], dtype=float), "k--", linewidth=0.9, label="command"
                )
            if limit is not None:
                bound = first["limits"][limit]
                for sign in (-1.0, 1.0):
                    axis.axhline(sign * bound, color="grey", linestyle=":", linewidth=1.0)
                axis.annotate(f"limit +/-{bound:g}", (0.99, 0.95), xycoords="axes fraction", ha="right", va="top", fontsize=8)
            if figure in PAPER_MARKS and row == 0:
                t_mark, value, text = PAPER_MARKS[figure]
                axis.plot([t_mark], [value], "k*", markersize=10, label=text)
            axis.set_ylabel(label)
            axis.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        axes[-1, 0].set_xlabel("t (s)")
        note = (
            " (thin dashed: the rigid-body theta and q the gyros would see without bending)"
            if "Fig. 14" in figure or "Fig. 16" in figure
            else ""
        )
        fig.suptitle(
            f"{figure} ({case.split('/', 1)[1]} case, {results['n_episodes']} episodes of {results['horizon_s']:g} s):"
            f" median and 10-90 % band{note}",
            fontsize=10,
        )
        fig.tight_layout()
        path = out_dir / f"fig{int(figure.split()[-1]):02d}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _whiskers(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """errorbar's (2, n) distances from ``value`` to its interval, none negative: a percentile
    bootstrap interval need not hold its point estimate (a skewed IQM), and a Wilson bound at
    k = n may round below 1."""
    return np.maximum(np.stack([value - low, high - value]), 0.0)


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
        axes[row, 0].errorbar(rate, positions, xerr=_whiskers(rate, low, high), fmt="o", capsize=3)
        axes[row, 0].set_xlim(-0.02, 1.02)
        axes[row, 0].set_title(f"{split}: success rate (Wilson 95 %)", fontsize=9)
        score = np.array([p["score"]["iqm"] for p in parts])
        score_low = np.array([p["score"]["ci95"][0] for p in parts])
        score_high = np.array([p["score"]["ci95"][1] for p in parts])
        axes[row, 1].errorbar(score, positions, xerr=_whiskers(score, score_low, score_high), fmt="o", capsize=3)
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


def _case_heatmap(results: dict[str, Any], out_dir: Path, split: str, kind: str, filename: str) -> Path:
    """Cases (rows) by controllers (columns): the success rate with its Wilson interval, or the
    mean episode score with its 95 % interval, written in each cell; a case every episode of
    which failed is hatched and says so."""
    plt = _pyplot()
    names = results["splits"][split]
    controllers = list(results["controllers"])
    values = np.full((len(names), len(controllers)), np.nan)
    texts = [["" for _ in controllers] for _ in names]
    all_failed = np.zeros_like(values, dtype=bool)
    for row, name in enumerate(names):
        for column, controller in enumerate(controllers):
            summary = results["scenarios"][name][controller]
            all_failed[row, column] = summary["successes"] == 0
            if kind == "success":
                values[row, column] = summary["success_rate"]
                interval = summary["success_ci95"]
                texts[row][column] = f"{summary['successes']}/{summary['episodes']}" + (
                    f"\n[{interval[0]:.2f}, {interval[1]:.2f}]" if interval else "\n(one run)"
                )
            else:
                mean, half = summary["score"]["mean"], summary["score"]["ci95"]
                values[row, column] = np.log10(max(mean, 1e-6))
                spread = "" if half is None or not np.isfinite(half) else f"\n+/-{half:.2g}"
                texts[row][column] = "all failed" if all_failed[row, column] else f"{mean:.3g}{spread}"
    width = max(8.0, 2.0 + 1.25 * len(controllers))
    fig, axis = plt.subplots(figsize=(width, 1.2 + 0.42 * len(names)))
    cmap = "RdYlGn" if kind == "success" else "RdYlGn_r"
    image = axis.imshow(
        values, aspect="auto", cmap=cmap, vmin=0.0 if kind == "success" else None, vmax=1.0 if kind == "success" else None
    )
    for row in range(len(names)):
        for column in range(len(controllers)):
            axis.text(column, row, texts[row][column], ha="center", va="center", fontsize=6.5)
            if all_failed[row, column]:
                axis.add_patch(
                    plt.Rectangle((column - 0.5, row - 0.5), 1, 1, fill=False, hatch="///", edgecolor="black", linewidth=0)
                )
    axis.set_xticks(range(len(controllers)))
    axis.set_xticklabels(controllers, rotation=30, ha="right", fontsize=8)
    axis.set_yticks(range(len(names)))
    axis.set_yticklabels([name.split("/", 1)[1] for name in names], fontsize=8)
    bar = fig.colorbar(image, ax=axis, fraction=0.03)
    bar.set_label("success rate" if kind == "success" else "log10 mean episode score (lower is better)")
    what = "successes / episodes [Wilson 95 %]" if kind == "success" else "mean episode score +/- 95 % CI half-width"
    axis.set_title(f"{split} split, {results['horizon_s']:g} s episodes: {what}\nhatched: every episode failed", fontsize=9)
    fig.tight_layout()
    path = out_dir / filename
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
