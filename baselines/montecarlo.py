"""``flexlaunch montecarlo``: one controller on N dispersed flights, with GNC-style statistics.

A flight is (model, seed): its model a draw from the dispersion distribution
(``plant.DISPERSION_RANGES`` times ``dispersion``, uniform; the structural damping ratio
log2-uniform), its seed the env's random stream (the Dryden turbulence, the sensor noise and a
random command where the scenario has one). Flight i of a campaign with seed s:
- seed: ``SeedSequence(s, spawn_key=(FLIGHT_KEY, i))``'s first 63 bits;
- model: ``model_of(i) = i * M // N`` of M distinct models (M = ``models``: N, or at most
  DEFAULT_MAX_MODELS by default, since building a model costs about 10 ms against 1-2 ms of
  flight), model k drawn from ``default_rng(SeedSequence(s, spawn_key=(MODEL_KEY, k)))``.
Both depend on (s, i) alone, never on the chunking: each chunk is one batch of the native
vector env whose pool is the nominal model (member 0, which model-based controllers are
designed on) and the chunk's models, each env pinned to its flight's (``dispersion_member``).
A flight replays with ``gym.make("FlexLaunch-v2", **replay_options(i))`` and ``reset(seed=...)``.

Statistics: the success rate with the one-sided Clopper-Pearson lower bound at ``confidence``
(the GNC form: no failure in 852 flights shows 99.73 % at 90 %); when flights share models, the
same bound over models too (a model fails if any of its flights fails), since flights of one model
are not independent; percentiles of the peak loads, deflection, actuator moment and tracking
error over the successful flights; the worst flights with what replays them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats

from baselines.benchmark import HORIZON_S, run_episodes, wilson
from flexlaunch_env.sim.config import DEFAULT_DISPERSION_POOL, make_config
from flexlaunch_env.sim.plant import DISPERSION_RANGES
from flexlaunch_env.sim.threads import one_blas_thread

FLIGHT_KEY, MODEL_KEY = 0, 1  # SeedSequence spawn keys of flights and of models
DEFAULT_MAX_MODELS = 1024
DEFAULT_CHUNK_FLIGHTS = 1024
DEFAULT_CONFIDENCE = 0.90
REFERENCE_RELIABILITY = 0.9973  # "3 sigma": the flights needed with no failure are reported for it
PERCENTILES = (50.0, 90.0, 99.0, 99.73, 100.0)
WORST_FLIGHTS = 10
# Sensor noise of every campaign flight unless the preset or the options set it (the test
# split's noise cases): 0.1 deg on the angle, 0.1 deg/s on the rate, 1 sigma per sample.
DEFAULT_NOISE = {"sensor_angle_noise_rad": math.radians(0.1), "sensor_rate_noise_rad_s": math.radians(0.1)}
METRICS = {  # per flight: key -> (label, unit), as run_episodes names them
    "peak_load_fraction": ("peak bending moment / yield moment", "-"),
    "peak_deflection_mm": ("peak deflection", "mm"),
    "peak_actuator_moment_n_m": ("peak actuator moment I_e eps_ddot", "N m"),
    "peak_eps_deg": ("peak swivel deflection abs(eps_T)", "deg"),
    "rms_error_deg": ("RMS pitch tracking error", "deg"),
    "score": ("episode score (mean reward cost)", "-"),
}
FAILURE_CODES = ("", "diverged", "break_up")
# Options a campaign sets itself: the pool, each env's member and the horizon.
RESERVED_OPTIONS = (
    "dispersion",
    "dispersion_seeds",
    "dispersion_member",
    "dispersion_pool",
    "dispersion_seed",
    "episode_length_s",
)


@dataclass(frozen=True)
class Campaign:
    """What a Monte Carlo campaign flies; its results depend on these fields alone (the chunk
    size changes how the work is cut, never a result)."""

    controller: str
    samples: int
    preset: str | None = None
    seed: int = 0
    dispersion: float = 1.0
    models: int | None = None  # None: min(samples, DEFAULT_MAX_MODELS)
    horizon_s: float = HORIZON_S
    options: dict[str, Any] = field(default_factory=dict)  # further env options (turbulence, sensors, command)
    policy: str | None = None  # an SB3 policy zip for controller 'rl' (default: the shipped one)
    chunk_flights: int = DEFAULT_CHUNK_FLIGHTS

    def __post_init__(self) -> None:
        from baselines.runner import CONTROLLER_KEYS

        if self.controller not in CONTROLLER_KEYS:  # also None: --controller not given
            raise ValueError(f"controller {self.controller!r}; choose one of {CONTROLLER_KEYS}")
        for name in ("samples", "chunk_flights"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be a positive integer, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"--seed must be a non-negative integer, got {self.seed!r}")
        if isinstance(self.dispersion, bool) or not isinstance(self.dispersion, int | float) or not self.dispersion > 0:
            raise ValueError(
                f"--dispersion must be a positive number (1: the ranges of plant.DISPERSION_RANGES), got {self.dispersion!r}"
            )
        if self.models is None:
            object.__setattr__(self, "models", min(self.samples, DEFAULT_MAX_MODELS))
        models = self.models
        if isinstance(models, bool) or not isinstance(models, int) or not 1 <= models <= self.samples:
            raise ValueError(f"--models must be an integer in [1, samples = {self.samples}], got {models!r}")
        reserved = sorted(set(self.options) & set(RESERVED_OPTIONS))
        if reserved:
            raise ValueError(f"option(s) {reserved} are set by the campaign (--dispersion, --models, --horizon-s)")
        if not isinstance(self.horizon_s, int | float) or isinstance(self.horizon_s, bool) or not self.horizon_s > 0:
            raise ValueError(f"--horizon-s must be a positive number of seconds, got {self.horizon_s!r}")
        if self.controller not in ("rl", "rl_sac") and self.policy is not None:
            raise ValueError("--policy is for --controller rl or rl_sac")
        if self.policy is not None:
            object.__setattr__(self, "policy", str(Path(self.policy).resolve()))  # the same file from any folder
        make_config(**self.scenario(), episode_length_s=self.horizon_s)  # every option valid before any work

    # ------------------------------------------------------------------ flights
    @property
    def n_models(self) -> int:
        assert self.models is not None
        return self.models

    def scenario(self) -> dict[str, Any]:
        """The env options every flight shares (the campaign's noise defaults, the preset's, the options)."""
        from flexlaunch_env.sim.scenarios import presets

        known = presets()
        if self.preset is not None and self.preset not in known:
            raise ValueError(f"preset = {self.preset!r}; choose one of {sorted(known)}")
        preset = known[self.preset] if self.preset is not None else {}
        noise = {key: value for key, value in DEFAULT_NOISE.items() if key not in preset}
        return {
            **noise,
            **({"preset": self.preset} if self.preset is not None else {}),
            **self.options,
            "dispersion": float(self.dispersion),
            # dispersion_seeds sets the pool: a preset's own pool is overridden
            **({"dispersion_pool": DEFAULT_DISPERSION_POOL} if "dispersion_pool" in preset else {}),
            **({"dispersion_seed": 0} if "dispersion_seed" in preset else {}),
        }

    def flight_seed(self, flights: np.ndarray) -> np.ndarray:
        return np.array([_spawned_seed(self.seed, FLIGHT_KEY, int(i)) for i in flights], dtype=np.int64)

    def model_of(self, flights: np.ndarray) -> np.ndarray:
        return (np.asarray(flights, dtype=np.int64) * self.n_models) // self.samples

    def model_seed(self, models: np.ndarray) -> np.ndarray:
        return np.array([_spawned_seed(self.seed, MODEL_KEY, int(k)) for k in models], dtype=np.int64)

    def chunks(self) -> list[tuple[int, int]]:
        return [(lo, min(lo + self.chunk_flights, self.samples)) for lo in range(0, self.samples, self.chunk_flights)]

    def chunk_options(self, lo: int, hi: int) -> tuple[dict[str, Any], list[int]]:
        """The vector env options of flights [lo, hi) (the nominal, then their models, each env
        pinned to its flight's) and the flights' reset seeds."""
        flights = np.arange(lo, hi)
        models = self.model_of(flights)
        distinct = np.unique(models)
        options = {
            **self.scenario(),
            "dispersion_seeds": tuple(int(s) for s in self.model_seed(distinct)),
            "dispersion_member": tuple(int(m) for m in 1 + np.searchsorted(distinct, models)),
        }
        return options, [int(s) for s in self.flight_seed(flights)]

    def replay_options(self, flight: int) -> dict[str, Any]:
        """``gym.make("FlexLaunch-v2", **options)`` then ``reset(seed=...)`` flies flight ``flight`` again:
        returns {"options": ..., "seed": ...}."""
        if not 0 <= flight < self.samples:
            raise ValueError(f"flight {flight} is not in this campaign's [0, {self.samples})")
        model = int(self.model_of(np.array([flight]))[0])
        options = {
            **self.scenario(),
            "episode_length_s": self.horizon_s,
            "dispersion_seeds": [int(self.model_seed(np.array([model]))[0])],
            "dispersion_member": 1,
        }
        return {"options": options, "seed": int(self.flight_seed(np.array([flight]))[0])}

    # ------------------------------------------------------------------ identity
    def spec(self) -> dict[str, Any]:
        """What the results depend on (``chunk_flights`` left out)."""
        spec = dataclasses.asdict(self)
        del spec["chunk_flights"]
        return spec

    def policy_file(self) -> Path | None:
        """The policy a trained controller flies (the shipped one unless ``policy`` names one)."""
        from baselines.runner import SHIPPED_POLICIES

        if self.controller not in SHIPPED_POLICIES:
            return None
        return Path(self.policy) if self.policy is not None else SHIPPED_POLICIES[self.controller]

    def fingerprint(self) -> str:
        """The spec's hash, the policy file's content included (a policy shipped later, or another
        file at the same path, is another campaign), and what its metadata.json tells it to read
        (``policy_reads``: the same weights read through another history are another policy)."""
        identity = self.spec()
        policy = self.policy_file()
        if policy is not None and policy.is_file():
            from training.policy import policy_reads

            identity["policy_sha256"] = hashlib.sha256(policy.read_bytes()).hexdigest()
            metadata = policy.parent / "metadata.json"
            if metadata.is_file():
                identity["policy_reads"] = policy_reads(json.loads(metadata.read_text()))
        return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _spawned_seed(seed: int, key: int, index: int) -> int:
    """A 63-bit reset seed for (campaign seed, key, index), independent of every other index."""
    return int(np.random.SeedSequence(seed, spawn_key=(key, index)).generate_state(1, np.uint64)[0] >> np.uint64(1))


# ---------------------------------------------------------------------- one chunk
def run_chunk(task: tuple[Campaign, int, int]) -> dict[str, np.ndarray]:
    """Fly flights [lo, hi) of the campaign in one vector-env batch; per-flight arrays."""
    from baselines.runner import controller_by_key

    campaign, lo, hi = task
    controller = controller_by_key(campaign.controller, Path(campaign.policy) if campaign.policy else None)
    options, seeds = campaign.chunk_options(lo, hi)
    options["threads"] = 1  # a task holds one CPU (the results do not depend on the thread count)
    with one_blas_thread():  # the controller's small products too (a 1024 x 30 by 30 x 30 product each step)
        batch = run_episodes(controller, options, hi - lo, 0, campaign.horizon_s, seeds=seeds, keep_trace=False, linear=False)
    flights = np.arange(lo, hi)
    codes = {code: number for number, code in enumerate(FAILURE_CODES)}
    return {
        "flight": flights,
        "model": campaign.model_of(flights),
        "success": batch.success,
        "failure": np.array([codes[str(kind)] for kind in batch.failure], dtype=np.int8),
        "failure_time_s": batch.failure_time_s,
        "score": batch.score,
        **{key: batch.metrics[key] for key in METRICS if key != "score"},
    }


# ---------------------------------------------------------------------- the campaign
def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    workers: int | None = None,
    ray_address: str | None = None,
    resume: bool = False,
    progress: bool = True,
    counts: dict[str, int] | None = None,
) -> dict[str, np.ndarray]:
    """Fly every chunk not yet written to ``out_dir/chunks`` and return all flights in order.

    Each finished chunk is written at once (atomically: a temporary file renamed), so an
    interrupted campaign resumes (``resume``) losing no finished chunk. A folder holding
    another campaign's chunks is refused."""
    from baselines.campaign import check_ray_address, check_workers, require_ray, run_tasks, uses_ray

    check_workers(workers)
    check_ray_address(ray_address)
    chunk_dir = out_dir / "chunks"
    spec_path = out_dir / "campaign.json"
    spec = {"fingerprint": campaign.fingerprint(), **campaign.spec(), "chunk_flights": campaign.chunk_flights}
    if spec_path.is_file():
        written = json.loads(spec_path.read_text())
        if not resume:
            raise ValueError(f"{out_dir} already holds a campaign: pass --resume to continue it, or choose another --out")
        if written.get("fingerprint") != spec["fingerprint"] or written.get("chunk_flights") != campaign.chunk_flights:
            raise ValueError(f"{out_dir} holds another campaign ({spec_path}): --resume needs the same arguments")
    elif chunk_dir.is_dir() and any(path.suffix == ".npz" and not path.name.startswith(".") for path in chunk_dir.iterdir()):
        raise ValueError(f"{out_dir} has chunks but no campaign.json: cannot tell which campaign they belong to")
    if uses_ray(workers, ray_address):
        require_ray()  # before anything is written
    chunk_dir.mkdir(parents=True, exist_ok=True)
    _atomic_write_text(spec_path, json.dumps(spec, indent=2, default=str) + "\n")
    chunks = campaign.chunks()
    todo = [index for index, _ in enumerate(chunks) if not _chunk_path(chunk_dir, index).is_file()]
    bar = _progress_bar(len(chunks), len(chunks) - len(todo), campaign.samples, progress)
    if counts is not None:  # the flights this run flies itself (a resumed run reads the others back)
        counts["flown"] = sum(chunks[index][1] - chunks[index][0] for index in todo)

    def write(position: int, result: dict[str, np.ndarray]) -> None:
        _atomic_save(_chunk_path(chunk_dir, todo[position]), result)

    try:
        run_tasks(
            run_chunk,
            [(campaign, *chunks[index]) for index in todo],
            write,
            workers=workers,
            ray_address=ray_address,
            progress=bar.update if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()
    return load_flights(chunk_dir, len(chunks))


def _chunk_path(chunk_dir: Path, index: int) -> Path:
    return chunk_dir / f"chunk_{index:06d}.npz"


def _atomic_save(path: Path, arrays: dict[str, np.ndarray]) -> None:
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    save: Any = np.savez  # numeric arrays only: no pickles
    save(temporary, **arrays)
    os.replace(temporary, path)


def _atomic_write_text(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _progress_bar(n_chunks: int, done: int, samples: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=n_chunks, initial=done, unit="chunk", desc=f"montecarlo ({samples} flights)")


def load_flights(chunk_dir: Path, n_chunks: int) -> dict[str, np.ndarray]:
    """Every chunk's flights concatenated in flight order; each flight exactly once."""
    parts = []
    for index in range(n_chunks):
        with np.load(_chunk_path(chunk_dir, index)) as data:
            parts.append({key: data[key] for key in data.files})
    flights = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
    if not np.array_equal(flights["flight"], np.arange(flights["flight"].size)):
        raise RuntimeError(f"{chunk_dir}: the chunks do not hold every flight exactly once")
    return flights


# ---------------------------------------------------------------------- statistics
def success_lower_bound(successes: int, trials: int, confidence: float) -> float:
    """One-sided Clopper-Pearson lower bound on the success probability at ``confidence``
    (with no failure: (1 - confidence)^(1/n); 852 flights show 0.9973 at 0.90)."""
    if successes == 0:
        return 0.0
    return float(scipy.stats.beta.ppf(1.0 - confidence, successes, trials - successes + 1))


def flights_needed(reliability: float, confidence: float) -> int:
    """Flights with no failure that show ``reliability`` at ``confidence``: ln(1 - C) / ln(R)."""
    return math.ceil(math.log(1.0 - confidence) / math.log(reliability))


def dispersion_table(campaign: Campaign) -> dict[str, Any]:
    """Every dispersed quantity of a flight with its distribution."""
    scale = campaign.dispersion
    table: dict[str, Any] = {
        key: {"distribution": "uniform", "nominal_factor_range": [1.0 - scale * width, 1.0 + scale * width], "per": "model"}
        for key, width in DISPERSION_RANGES.items()
        if key != "structural_damping_log2"
    }
    octaves = scale * DISPERSION_RANGES["structural_damping_log2"]
    table["structural_damping_ratio"] = {"distribution": f"nominal x 2^U(-{octaves:g}, {octaves:g})", "per": "model"}
    config = make_config(**campaign.scenario())
    plant = config.plant
    table["turbulence"] = {"distribution": f"Dryden vertical gust, {plant.turbulence!r}", "per": "flight"}
    table["sensor_angle_noise_rad"] = {
        "distribution": f"normal(0, {plant.sensor_angle_noise_rad:.3g}) per sample",
        "per": "flight",
    }
    table["sensor_rate_noise_rad_s"] = {
        "distribution": f"normal(0, {plant.sensor_rate_noise_rad_s:.3g}) per sample",
        "per": "flight",
    }
    if config.task.command == "random_step":
        table["command"] = {"distribution": f"random step up to {config.task.random_step_max_deg:g} deg", "per": "flight"}
    return table


def summarise_campaign(
    campaign: Campaign,
    flights: dict[str, np.ndarray],
    confidence: float = DEFAULT_CONFIDENCE,
    wall_time_s: float | None = None,
    flown: int | None = None,
) -> dict[str, Any]:
    """``flown``: the flights this run flew in ``wall_time_s`` (a resumed run read the rest back)."""
    n = int(flights["success"].size)
    k = int(flights["success"].sum())
    failed_models = np.unique(flights["model"][~flights["success"]])
    summary: dict[str, Any] = {
        "campaign": campaign.spec(),
        "fingerprint": campaign.fingerprint(),
        "flights": n,
        "successes": k,
        "success_rate": k / n,
        "success_ci95_wilson": list(wilson(k, n)),
        "confidence": confidence,
        "success_lower_bound": success_lower_bound(k, n, confidence),
        "reference": {
            "reliability": REFERENCE_RELIABILITY,
            "flights_needed_without_failure": flights_needed(REFERENCE_RELIABILITY, confidence),
        },
        "failures": {code: int(np.sum(flights["failure"] == number)) for number, code in enumerate(FAILURE_CODES) if code},
        "models": campaign.n_models,
        "models_with_a_failure": int(failed_models.size),
        "model_success_lower_bound": success_lower_bound(campaign.n_models - failed_models.size, campaign.n_models, confidence),
        "dispersions": dispersion_table(campaign),
        "percentiles": {},
        "worst_flights": [],
    }
    if wall_time_s is not None:
        summary["wall_time_s"] = wall_time_s
        summary["flights_flown_this_run"] = n if flown is None else flown
        summary["flights_per_s"] = summary["flights_flown_this_run"] / wall_time_s
    good = flights["success"]
    for key, (label, unit) in METRICS.items():
        values = flights[key][good] if key != "score" else flights[key]
        summary["percentiles"][key] = {
            "label": label,
            "unit": unit,
            "n": int(values.size),
            **{f"p{p:g}": (float(np.percentile(values, p)) if values.size else None) for p in PERCENTILES},
        }
    order = np.argsort(-flights["score"], kind="stable")[:WORST_FLIGHTS]
    for flight in order:
        replay = campaign.replay_options(int(flight))
        summary["worst_flights"].append(
            {
                "flight": int(flight),
                "model": int(flights["model"][flight]),
                "failure": FAILURE_CODES[int(flights["failure"][flight])] or None,
                "failure_time_s": None
                if math.isnan(flights["failure_time_s"][flight])
                else float(flights["failure_time_s"][flight]),
                "score": float(flights["score"][flight]),
                "peak_load_fraction": float(flights["peak_load_fraction"][flight]),
                "seed": replay["seed"],
                "options": replay["options"],
            }
        )
    return summary


def replay_flight(campaign: Campaign, flight: int, rerun_path: Path | None = None) -> dict[str, Any]:
    """Fly one flight again in a single ``gym.make`` env (``replay_options``), recorded to rerun
    at ``rerun_path`` if given; returns how it ended ("completed", "diverged" or "break_up")."""
    import gymnasium as gym

    from baselines.runner import controller_by_key
    from flexlaunch_env.env import fly_episode

    replay = campaign.replay_options(flight)
    controller = controller_by_key(campaign.controller, Path(campaign.policy) if campaign.policy else None)
    env = gym.make("FlexLaunch-v2", **replay["options"])
    if rerun_path is not None:
        import rerun as rr

        from flexlaunch_env.tools.rerun_recorder import RerunRecorder
        from flexlaunch_env.tools.view import entity_name

        recording = rr.RecordingStream("flexlaunch_montecarlo")
        rerun_path.parent.mkdir(parents=True, exist_ok=True)
        recording.save(rerun_path)
        env = RerunRecorder(env, recording=recording, prefix=f"flight_{flight}/{entity_name(controller.name)}")
    info = fly_episode(controller, env, replay["seed"])
    env.close()
    if rerun_path is not None:
        recording.flush()
        recording.disconnect()
    return {
        "termination": info.get("termination") or "completed",
        "time_s": float(info["time_s"]),
        "theta_deg": math.degrees(float(info["theta_rad"])),
    }


# ---------------------------------------------------------------------- outputs
def plot_histograms(campaign: Campaign, flights: dict[str, np.ndarray], summary: dict[str, Any], path: Path) -> Path:
    """One histogram per metric over the successful flights (log counts), p99 and p99.73 marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    good = flights["success"]
    plant = make_config(**campaign.scenario()).plant
    limit_deg = plant.max_deflection_deg if plant.max_deflection_deg is not None else _vehicle_limit_deg(plant)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for axis, (key, (label, unit)) in zip(axes.ravel(), METRICS.items(), strict=True):
        values = flights[key][good] if key != "score" else flights[key]
        scale = 1e-3 if unit == "N m" else 1.0
        shown_unit = "kN m" if unit == "N m" else unit
        positive = values[values > 0]
        bins: Any = 60
        if key == "score" and positive.size:  # failures score far above flights: log bins show both
            bins = np.logspace(np.log10(positive.min()), np.log10(positive.max() * 1.01), 60)
            axis.set_xscale("log")
        axis.hist(values * scale, bins=bins, color="tab:blue", alpha=0.8, log=True)
        for p, style in ((99.0, "--"), (99.73, ":")):
            value = summary["percentiles"][key][f"p{p:g}"]
            if value is not None:
                axis.axvline(value * scale, color="black", linestyle=style, label=f"p{p:g} = {value * scale:.3g}")
        if key == "peak_eps_deg":
            axis.axvline(limit_deg, color="tab:red", label=f"swivel limit {limit_deg:g} deg")
        if key == "peak_load_fraction":
            label = f"{label} (yield at 1)"
        axis.set_xlabel(f"{label} ({shown_unit})" if shown_unit != "-" else label)
        axis.set_ylabel("flights")
        axis.legend(fontsize=8)
    k, n = summary["successes"], summary["flights"]
    fig.suptitle(
        f"{campaign.controller}: {n} dispersed flights of {campaign.horizon_s:g} s, {k} successful; success >="
        f" {100 * summary['success_lower_bound']:.3f} % at {100 * summary['confidence']:g} % confidence"
        " (histograms: successful flights; score: every flight)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _vehicle_limit_deg(plant: Any) -> float:
    from flexlaunch_env.model.vehicle import load_vehicle

    return math.degrees(load_vehicle(plant.vehicle_file).engine.max_deflection_rad)


def report_markdown(summaries: dict[str, dict[str, Any]], command: str, out_dir: Path) -> str:
    """The campaigns side by side (one per controller), then each one's histograms and worst flights."""
    first = next(iter(summaries.values()))
    spec = first["campaign"]
    confidence = first["confidence"]
    reference = first["reference"]
    lines = [
        "# Monte Carlo dispersion campaigns",
        "",
        f"Generated by `{command}`. Every controller flies the same {first['flights']} flights of"
        f" {spec['horizon_s']:g} s (scenario: preset {spec['preset'] or 'none (the env defaults)'}, options"
        f" {spec['options'] or '{}'}, campaign seed {spec['seed']}): each flight a model drawn from the dispersion"
        f" distribution below ({first['models']} distinct models) and its own turbulence and sensor-noise seed."
        " Success: neither diverged nor broke up within the horizon.",
        "",
        f"The bound is the one-sided Clopper-Pearson lower bound at {100 * confidence:g} % confidence"
        f" ({reference['flights_needed_without_failure']} flights with no failure show"
        f" {100 * reference['reliability']:g} %). When flights share models they are not independent, so the"
        " bound over models (a model fails if any of its flights does) is given too. Percentiles are over"
        " the successful flights (n shown in the JSON).",
        "",
        "| controller | successes | failures (diverged / break-up) | success >= | models with a failure | model success >="
        " | p99 load fraction | p99 deflection (mm) | p99 actuator moment (kN m) | p99 RMS error (deg) | flights/s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, summary in summaries.items():
        p = summary["percentiles"]
        failures = summary["failures"]
        lines.append(
            f"| {name} | {summary['successes']}/{summary['flights']} | {failures['diverged']} / {failures['break_up']}"
            f" | {100 * summary['success_lower_bound']:.3f} % | {summary['models_with_a_failure']}/{summary['models']}"
            f" | {100 * summary['model_success_lower_bound']:.2f} % | {_fmt(p['peak_load_fraction']['p99'])}"
            f" | {_fmt(p['peak_deflection_mm']['p99'])} | {_fmt(p['peak_actuator_moment_n_m']['p99'], 1e-3)}"
            f" | {_fmt(p['rms_error_deg']['p99'])} | {summary.get('flights_per_s', math.nan):.0f} |"
        )
    lines += ["", "## What is dispersed", "", "| quantity | distribution | drawn per |", "|---|---|---|"]
    for key, item in first["dispersions"].items():
        distribution = item["distribution"]
        if "nominal_factor_range" in item:
            low, high = item["nominal_factor_range"]
            distribution = f"nominal x U({low:g}, {high:g})"
        lines.append(f"| {key} | {distribution} | {item['per']} |")
    for name, summary in summaries.items():
        lines += ["", f"## {name}", "", f"![{name}](histograms_{name}.png)", "", "Worst flights (highest score first):", ""]
        lines += ["| flight | model | outcome | score | peak load fraction | replay |", "|---:|---:|---|---:|---:|---|"]
        for worst in summary["worst_flights"][:5]:
            outcome = "completed" if worst["failure"] is None else f"{worst['failure']} at {worst['failure_time_s']:.2f} s"
            lines.append(
                f"| {worst['flight']} | {worst['model']} | {outcome} | {worst['score']:.3g} | {worst['peak_load_fraction']:.3g}"
                f" | `flexlaunch montecarlo --controller {name} --out {out_dir} --replay {worst['flight']} --rerun flight.rrd` |"
            )
    return "\n".join(lines) + "\n"


def _fmt(value: float | None, scale: float = 1.0) -> str:
    return "n/a" if value is None else f"{value * scale:.3g}"


def run_montecarlo_command(
    campaigns: list[Campaign],
    out_dir: Path,
    json_path: Path | None,
    workers: int | None,
    ray_address: str | None,
    resume: bool,
    confidence: float,
    progress: bool = True,
    command: str = "flexlaunch montecarlo",
) -> dict[str, dict[str, Any]]:
    """One campaign per controller, each in ``out_dir/CONTROLLER`` (its chunks and
    ``campaign.json``); the report files at the top of ``out_dir``: ``montecarlo.md``,
    ``montecarlo.json`` (or ``json_path``: controller -> summary) and ``histograms_CONTROLLER.png``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"--confidence must lie in (0, 1), got {confidence!r}")
    summaries: dict[str, dict[str, Any]] = {}
    for campaign in campaigns:
        print(
            f"montecarlo: {campaign.controller} on {campaign.samples} flights of {campaign.horizon_s:g} s, {campaign.n_models}"
            f" dispersed models, {len(campaign.chunks())} chunks -> {out_dir / campaign.controller}",
            flush=True,
        )
        start = time.perf_counter()
        counts: dict[str, int] = {}
        flights = run_campaign(campaign, out_dir / campaign.controller, workers, ray_address, resume, progress, counts)
        summary = summarise_campaign(campaign, flights, confidence, time.perf_counter() - start, counts["flown"])
        plot_histograms(campaign, flights, summary, out_dir / f"histograms_{campaign.controller}.png")
        summaries[campaign.controller] = summary
        print(
            f"  {summary['successes']}/{summary['flights']} successful: success >= {100 * summary['success_lower_bound']:.3f} %"
            f" at {100 * confidence:g} % confidence ({summary['flights_per_s']:.1f} flights/s this run)",
            flush=True,
        )
    json_path = json_path if json_path is not None else out_dir / "montecarlo.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    _atomic_write_text(json_path, json.dumps(summaries, indent=2, default=str) + "\n")
    _atomic_write_text(out_dir / "montecarlo.md", report_markdown(summaries, command, out_dir))
    print(f"wrote {out_dir / 'montecarlo.md'}, {json_path} and the histograms in {out_dir}")
    return summaries


def measure_scaling(campaign: Campaign, rounds: int, workers: int = 2) -> dict[str, Any]:
    """Flights per second of ``campaign`` in this process (one worker, no Ray) against ``workers``
    Ray workers, alternating over ``rounds`` rounds in one run (a speed claim is a ratio measured
    beside its reference): the Ray session and its workers are started and warmed first, so the
    rates are the campaign's, not the start-up's. Each round flies the whole campaign afresh in a
    temporary folder; the results of every run are checked equal."""
    import tempfile

    import ray

    from baselines.campaign import run_tasks, start_local_ray

    if rounds < 1:
        raise ValueError(f"--scaling needs at least one round, got {rounds}")
    if workers < 2:
        raise ValueError(f"--scaling compares one worker with more: --workers must be at least 2, got {workers}")
    started_here = not ray.is_initialized()
    if started_here:
        start_local_ray(workers)
    try:
        warm = Campaign(campaign.controller, samples=workers, horizon_s=1.0, models=1, chunk_flights=1, policy=campaign.policy)
        run_tasks(run_chunk, [(warm, i, i + 1) for i in range(workers)], lambda *_: None, workers=workers)
        rows: list[dict[str, float]] = []
        reference: dict[str, np.ndarray] | None = None
        for index in range(rounds):
            row: dict[str, float] = {}
            for label, count in (("one_worker", 1), ("ray_workers", workers)):
                with tempfile.TemporaryDirectory() as folder:
                    start = time.perf_counter()
                    flights = run_campaign(campaign, Path(folder), workers=count, progress=False)
                    row[f"{label}_flights_per_s"] = campaign.samples / (time.perf_counter() - start)
                if reference is None:
                    reference = flights
                elif not all(np.array_equal(reference[key], flights[key], equal_nan=True) for key in reference):
                    raise RuntimeError("a scaling run's flights differ from the first run's")
            row["ratio"] = row["ray_workers_flights_per_s"] / row["one_worker_flights_per_s"]
            rows.append(row)
            print(
                f"round {index + 1}/{rounds}: 1 worker {row['one_worker_flights_per_s']:.1f} flights/s, {workers} Ray workers"
                f" {row['ray_workers_flights_per_s']:.1f} flights/s, ratio {row['ratio']:.2f}",
                flush=True,
            )
    finally:
        if started_here:
            ray.shutdown()
    ratios = [row["ratio"] for row in rows]
    return {"samples": campaign.samples, "workers": workers, "rounds": rows, "ratio_min": min(ratios), "ratio_max": max(ratios)}


__all__ = [
    "Campaign",
    "flights_needed",
    "measure_scaling",
    "replay_flight",
    "report_markdown",
    "run_campaign",
    "run_chunk",
    "run_montecarlo_command",
    "success_lower_bound",
    "summarise_campaign",
]
