"""The benchmark's protocol (baselines/benchmark.py): every episode counts, failures score
worst, deterministic cases run once, and the statistics are the ones named."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from baselines import benchmark
from baselines.benchmark import aggregate, failure_step_cost, iqm, run_episodes, summarise, wilson
from baselines.pd import PDController
from flexlaunch_env.sim.config import make_config


class Hold:
    """A controller that never moves the engine: the unstable airframe diverges."""

    name = "hold"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.asarray(observation).reshape(-1, 4).shape[0], 1), dtype=np.float32), state


def test_a_failed_episode_scores_worse_than_any_flown_one():
    """Holding the engine still diverges within seconds: a failure, timed and labelled, whose
    score counts every remaining step at the divergence bound's cost; the PD flies the same
    case for the whole horizon at a far lower score."""
    scenario = {"preset": "fig8"}
    held = run_episodes(Hold(), scenario, 3, seed=0, horizon_s=20.0)
    flown = run_episodes(PDController(), scenario, 3, seed=0, horizon_s=20.0)
    assert not held.success.any() and np.all(held.failure == "diverged")
    assert np.all(held.failure_time_s < 10.0)
    assert flown.success.all() and np.isnan(flown.failure_time_s).all()
    worst = failure_step_cost(make_config("fig8"))
    assert worst == pytest.approx((30.0 / 1.0) ** 2)  # w_track (30 deg / 1 deg)^2
    flown_steps = np.round(held.failure_time_s / 0.01) - 1  # the terminating step counts as failed
    remaining = 1.0 - flown_steps / 2000
    assert np.all(held.score >= worst * remaining - 1e-9)  # the steps after the failure alone
    assert np.all(held.score <= worst * remaining + flown_steps / 2000 * worst)  # and each flown one at most worst
    assert held.score.min() > 10 * flown.score.max()


def test_a_deterministic_case_runs_once_and_shows_no_interval():
    """No turbulence, no noise, one model: one episode, no Wilson interval, no score interval."""
    batch = run_episodes(PDController(), {"preset": "fig13_calm"}, 20, seed=0, horizon_s=5.0)
    assert batch.deterministic and batch.success.size == 1
    summary = summarise(batch)
    assert summary["episodes"] == 1 and summary["success_ci95"] is None and math.isnan(summary["score"]["ci95"])
    noisy = run_episodes(PDController(), {"preset": "fig13_calm", "sensor_rate_noise_rad_s": 1e-4}, 4, seed=0, horizon_s=2.0)
    assert not noisy.deterministic and noisy.success.size == 4


def test_metrics_are_over_the_successful_episodes_with_their_number():
    """Tracking and loads average the episodes that flew the horizon, and say how many."""
    batch = run_episodes(PDController(), {"preset": "fig8"}, 3, seed=0, horizon_s=5.0)
    batch.success[1] = False  # as if episode 1 had diverged
    batch.metrics["rms_error_deg"][1] = 1e6
    summary = summarise(batch)
    assert summary["rms_error_deg"]["n"] == 2
    assert summary["rms_error_deg"]["mean"] == pytest.approx(np.mean(batch.metrics["rms_error_deg"][[0, 2]]))


def test_the_statistics_are_the_named_ones():
    """Wilson's interval (0 of 20: upper 0.161), the IQM (scipy's 25 % trimmed mean), and an
    aggregate that pools successes and stratifies the bootstrap by case."""
    low, high = wilson(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)
    values = np.arange(20.0)
    assert iqm(values) == pytest.approx(scipy.stats.trim_mean(values, 0.25)) == pytest.approx(9.5)
    cases = {
        "a": {"ctrl": {"successes": 20, "episodes": 20, "episode_scores": list(np.linspace(1.0, 2.0, 20))}},
        "b": {"ctrl": {"successes": 1, "episodes": 1, "episode_scores": [900.0]}},  # a deterministic failure... counted once
    }
    result = aggregate(cases, "ctrl")
    assert result["episodes"] == 21 and result["successes"] == 21
    assert result["score"]["iqm"] == pytest.approx(iqm(np.array([*np.linspace(1.0, 2.0, 20), 900.0])))
    low, high = result["score"]["ci95"]
    assert low <= result["score"]["iqm"] <= high


def test_the_horizon_is_sixty_seconds():
    assert benchmark.HORIZON_S == 60.0


def test_the_score_is_the_rewards_mean_cost():
    """For episodes that fly the horizon, the score is the mean of c = -log(r) of the env's own
    rewards (the benchmark recomputes c from the signals, since exp(-c) underflows near divergence)."""
    from flexlaunch_env.env import FlexLaunchVectorEnv, bind_controller

    batch = run_episodes(PDController(), {"preset": "fig9"}, 2, seed=7, horizon_s=3.0)
    env = FlexLaunchVectorEnv(num_envs=2, preset="fig9", episode_length_s=3.0)
    controller = bind_controller(PDController(), env)
    observation, _ = env.reset(seed=7)
    costs = []
    for _ in range(300):
        action, _ = controller.predict(observation)
        observation, reward, _, _, _ = env.step(action)
        costs.append(-np.log(reward))
    assert batch.success.all()
    np.testing.assert_allclose(batch.score, np.mean(costs, axis=0), rtol=1e-9)


def _fake_run(tmp_path, seed: int, validation: float, validation_reward: str = "score", cases: str = "today"):
    """A copy of the shipped run as training seed ``seed`` with validation returns peaking at
    ``validation``, validated on ``cases`` (the digest)."""
    import json
    import shutil
    from pathlib import Path

    source = Path(__file__).resolve().parent.parent / "training" / "policies" / "ppo"
    run = tmp_path / f"ppo_seed{seed}"
    run.mkdir()
    for name in ("best_model.zip", "metadata.json"):
        shutil.copy(source / name, run / name)
    metadata = json.loads((run / "metadata.json").read_text())
    metadata.update(seed=seed, validation_reward=validation_reward, validation_cases=cases)
    (run / "metadata.json").write_text(json.dumps(metadata))
    np.savez(run / "evaluations.npz", results=np.array([[validation - 5.0] * 3, [validation] * 3]), timesteps=[1, 2])
    return run


def test_the_shipped_run_is_chosen_on_validation_and_seeds_are_aggregated(tmp_path):
    """The rule fixed beforehand: the run with the best validation return ships (ties to the lower
    seed). Each run is its own controller; the algorithm's aggregate over seeds is the IQM of
    the seeds x cases matrix, with identical seeds giving a zero-width interval."""
    from baselines.runner import algorithm_summaries, controllers
    from training.select import choose

    runs = [_fake_run(tmp_path, 0, 10.0), _fake_run(tmp_path, 1, 12.0), _fake_run(tmp_path, 2, 12.0)]
    assert choose(runs) == runs[1]
    (tmp_path / "older").mkdir()
    older = _fake_run(tmp_path / "older", 0, 4973.0, validation_reward="env")
    with pytest.raises(ValueError, match=r"validated on different rewards \(\['env', 'score'\]\)"):
        choose([*runs, older])  # an exp(-c) return against minus a score: no common scale
    with pytest.raises(ValueError, match="validated on different rewards"):
        controllers(None, True, [*runs, older])  # the benchmark refuses before flying anything
    import json

    (tmp_path / "longer").mkdir()  # a run of another history (the 48-frame config's, say)
    longer = _fake_run(tmp_path / "longer", 3, 20.0)
    metadata = json.loads((longer / "metadata.json").read_text())
    (longer / "metadata.json").write_text(json.dumps({**metadata, "frame_stack": 48, "frame_tail": None}))
    with pytest.raises(ValueError, match=r"read different histories .*choose_config"):
        choose([*runs, longer])
    with pytest.raises(ValueError, match=r"reads 160 inputs; .*describes 240 .*the metadata is not this model's"):
        controllers(None, True, [*runs, longer])  # its zip reads 32 frames of 5, not 48: refused at load, before any flight
    (tmp_path / "integrating").mkdir()  # the same frames with another error integral
    integrating = _fake_run(tmp_path / "integrating", 3, 20.0)
    metadata = json.loads((integrating / "metadata.json").read_text())
    other = {"time_s": 4.0, "limit": 3.0} if metadata.get("error_integral") else {"time_s": 2.0, "limit": 3.0}
    (integrating / "metadata.json").write_text(json.dumps({**metadata, "error_integral": other}))
    with pytest.raises(ValueError, match=r"read different histories \(frame stack, tail, error integral"):
        choose([*runs, integrating])
    (tmp_path / "narrower").mkdir()  # validated on other cases (the train split's steps were +/-4 deg)
    narrower = _fake_run(tmp_path / "narrower", 3, 20.0, cases="before")
    with pytest.raises(ValueError, match=r"validated on different cases .*\['before', 'today'\].*--revalidate"):
        choose([*runs, narrower])
    with pytest.raises(ValueError, match="validated on different cases"):
        controllers(None, True, [*runs, narrower])  # before flying anything
    chosen = controllers(None, True, runs)
    assert [c.name for c in chosen[-3:]] == ["RL (PPO) seed 0", "RL (PPO) seed 1", "RL (PPO) seed 2"]
    splits = {"test": {"test/fig8": {"preset": "fig8"}}}
    results = benchmark.run_benchmark(chosen, splits, 2, progress=False, horizon_s=2.0)
    summary = algorithm_summaries(results, chosen)["RL (PPO)"]
    with pytest.raises(ValueError, match="cannot go with --policy or --no-rl"):
        controllers(None, False, runs)
    assert summary["shipped_run"] == str(runs[1]) and summary["seeds"] == [c.name for c in chosen[-3:]]
    part = summary["test"]
    seed_scores = [results["scenarios"]["test/fig8"][name]["score"]["mean"] for name in summary["seeds"]]
    assert part["score"]["iqm"] == pytest.approx(seed_scores[0]) and part["score"]["ci95"] == pytest.approx([seed_scores[0]] * 2)
    assert part["seeds"] == 3 and part["success_rate"] == 1.0


def test_the_bootstrap_over_seeds_resamples_seeds_within_each_case(monkeypatch):
    """rliable's stratified bootstrap: every resampled (seeds x cases) matrix holds, in each case's
    column, only that case's seed scores; the point estimate is the IQM of the whole matrix."""
    seeds = ["s0", "s1", "s2"]
    scores = {"a": [1.0, 2.0, 3.0], "b": [100.0, 200.0, 300.0]}
    by_case = {
        case: {seed: {"score": {"mean": value}, "successes": 1, "episodes": 1} for seed, value in zip(seeds, values, strict=True)}
        for case, values in scores.items()
    }
    seen = []
    original = benchmark.iqm
    monkeypatch.setattr(benchmark, "iqm", lambda values: seen.append(np.array(values)) or original(values))
    result = benchmark.algorithm_aggregate(by_case, seeds, resamples=50)
    assert result["score"]["iqm"] == pytest.approx(original(np.array([[1, 100], [2, 200], [3, 300]], dtype=float)))
    resamples = [matrix for matrix in seen if matrix.shape == (3, 2)][1:51]  # after the point estimate
    assert len(resamples) == 50
    for matrix in resamples:
        assert set(matrix[:, 0]) <= set(scores["a"]) and set(matrix[:, 1]) <= set(scores["b"])


def test_the_trace_clock_runs_on_when_episode_0_ends_first():
    """Protects the figures' time axis: when episode 0 diverges while the others fly on, the
    autoreset restarts its own clock, and the traces' time must not follow it."""

    class FirstHolds(PDController):
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            action, state = super().predict(observation, state, episode_start, deterministic)
            action = np.array(action, copy=True)
            action[0] = 0.0  # env 0 never moves its engine: the unstable airframe diverges
            return action, state

    batch = run_episodes(FirstHolds(), {"preset": "fig8"}, 3, seed=0, horizon_s=20.0)
    assert batch.failure[0] == "diverged" and batch.success[1:].all()
    time_s = batch.trace["time_s"][:, 0]
    assert np.all(np.diff(time_s) > 0) and time_s[-1] == pytest.approx(20.0)
    assert np.isnan(batch.trace["theta_deg"][-1, 0]) and np.isfinite(batch.trace["theta_deg"][-1, 1:]).all()


def test_aggregate_whiskers_never_negative():
    """A percentile-bootstrap interval that misses its IQM (seen: a skewed score) or a Wilson bound
    rounded below the rate must not fail the plot (matplotlib refuses negative xerr): the whisker
    on that side is zero and the other keeps its length."""
    from baselines.benchmark_plots import _whiskers

    whiskers = _whiskers(np.array([0.5, 1.0]), np.array([0.55, 0.9]), np.array([0.7, 1.0 - 1e-16]))
    assert whiskers.shape == (2, 2) and np.all(whiskers >= 0.0)
    assert whiskers[0, 0] == 0.0 and whiskers[1, 0] == pytest.approx(0.2) and whiskers[0, 1] == pytest.approx(0.1)


def _verdict_results(**change) -> dict:
    """A benchmark result on the cases rl_verdicts reads, with PD and one RL algorithm of three
    seeds that meets every check; ``change`` spoils one thing: ``fail`` (one RL episode of fig15
    fails in each of the first ``fail_seeds`` seeds, default 1), ``score`` (RL's per-episode
    score), ``rms`` (RL's RMS error), ``moments`` (RL's peak moment on the 0.5, 1, 2 and 4 deg
    steps), ``rms_signs`` (RL's RMS error on the +, then the - bias case of each channel, in
    place of ``rms``), ``one_sign`` (the -0.5 deg angle bias left out of the split), ``never``
    (seed 2 holds no episode of the +0.5 deg angle-bias case),
    ``pd_never`` (PD holds no episode of it), ``seeds``."""
    from baselines.benchmark import BIASED_SENSOR, EFFORT_STEPS

    biased = [case for pair in BIASED_SENSOR.values() for case in pair]
    first_biased = biased[0]
    cases = [*EFFORT_STEPS, *biased]
    split_cases = [case for case in cases if not (change.get("one_sign") and case == biased[1])]
    seeds = [f"RL (PPO) seed {k}" for k in range(change.get("seeds", 3))]
    rng = np.random.default_rng(1)

    def entry(successes: int, score: float, rms: float, moment: float) -> dict:
        scores = score + 0.001 * rng.standard_normal(20)
        if successes == 0:
            rms, moment = math.nan, math.nan
        return {
            "successes": successes,
            "episodes": 20,
            "episode_scores": scores.tolist(),
            "score": {"mean": float(scores.mean())},
            "rms_error_deg": {"mean": None if math.isnan(rms) else rms},
            "peak_actuator_moment_n_m": {"mean": None if math.isnan(moment) else moment},
        }

    pd_moments, rl_moments = [2e3, 4e3, 8e3, 1e4], change.get("moments", [1e3, 2e3, 3e3, 5e3])
    scenarios = {}
    for i, case in enumerate(cases):
        pd_held = 0 if change.get("pd_never") and case == first_biased else 20
        scenarios[case] = {"PD (paper, Kp 2.8, Kd 0.9 s)": entry(pd_held, 0.09, 0.5, pd_moments[i] if i < 4 else 5e3)}
        for k, seed in enumerate(seeds):
            held = 19 if change.get("fail") and case == "test/fig15" and k < change.get("fail_seeds", 1) else 20
            held = 0 if change.get("never") and case == first_biased and k == 2 else held
            moment = rl_moments[i] if i < 4 else 5e3
            rms = change["rms_signs"][(i - 4) % 2] if "rms_signs" in change and i >= 4 else change.get("rms", 0.45)
            scenarios[case][seed] = entry(held, change.get("score", 0.05), rms, moment)
    return {
        "splits": {"test": split_cases},
        "scenarios": scenarios,
        "controllers": {name: {} for name in scenarios[cases[0]]},
        "algorithms": {"RL (PPO)": {"seeds": seeds}},
    }


def test_the_verdicts_read_cases_the_test_split_holds():
    """Protects the verdicts' case names (``EFFORT_STEPS``, ``BIASED_SENSOR``) against a renamed
    scenario, which would make a check vanish from the table without an error; and the
    biased-sensor pairs against a sign lost in the registry."""
    from baselines.benchmark import BIASED_SENSOR, EFFORT_STEPS
    from flexlaunch_env.sim.scenarios import split

    test = split("test")
    assert set(EFFORT_STEPS) <= set(test)
    for plus, minus in BIASED_SENSOR.values():
        assert {plus, minus} <= set(test)
        (key,) = {key for key in test[plus] if "bias" in key}
        assert test[plus][key] > 0.0 and test[minus][key] == -test[plus][key]


def test_a_result_written_before_the_pooled_bias_check_still_renders():
    """``verdicts_markdown`` reads a verdict stored by the one-sign check (its RMS keyed by case,
    as in docs/benchmark.json before the pooled check) as it was written, not a KeyError."""
    from baselines.benchmark import verdicts_markdown

    verdict = rl_verdicts_of(_verdict_results())
    verdict["tracks_biased_sensor_no_worse_than_pd"] = {
        "rms_error_deg": {"test/angle bias 0.5 deg": 0.576, "test/rate bias 0.1 deg/s": None},
        "pd_rms_error_deg": {"test/angle bias 0.5 deg": 0.527, "test/rate bias 0.1 deg/s": 0.225},
        "holds": False,
    }
    text = "\n".join(verdicts_markdown({"RL (PPO)": verdict}))
    assert "angle bias 0.5 deg: RMS 0.576 against PD's 0.527 deg; rate bias 0.1 deg/s: RMS n/a against PD's 0.225" in text
    assert "| tracks a biased sensor no worse than PD (each case) |" in text


def rl_verdicts_of(results: dict) -> dict:
    from baselines.benchmark import rl_verdicts

    return rl_verdicts(results)["RL (PPO)"]


CHECKS = (
    "holds_where_classical_holds",
    "scores_better_than_best_classical",
    "tracks_biased_sensor_no_worse_than_pd",
    "effort_scales_with_command",
)


@pytest.mark.parametrize(
    ("change", "failed", "undecided"),
    [
        ({}, set(), set()),
        ({"fail": True}, {"holds_where_classical_holds"}, set()),  # 3 seeds: the IQM is their mean
        ({"fail": True, "seeds": 5}, set(), set()),  # 5 seeds: the IQM drops the one that failed
        ({"fail": True, "fail_seeds": 2, "seeds": 5}, {"holds_where_classical_holds"}, set()),
        ({"fail": True, "seeds": 4}, set(), set()),  # 4 seeds: trim_mean drops one each side too
        # 5 seeds, seed 2 holds none of the angle-bias case: the IQM of rates drops it, the RMS (nan) does not
        ({"never": True, "seeds": 5}, {"tracks_biased_sensor_no_worse_than_pd"}, set()),
        ({"score": 0.09}, {"scores_better_than_best_classical"}, set()),  # as good as PD: intervals overlap
        ({"rms": 0.55}, {"tracks_biased_sensor_no_worse_than_pd"}, set()),
        # worse than PD (0.5) on the + bias, better on the -: pooled sqrt((0.55^2 + 0.40^2) / 2) = 0.481 holds
        ({"rms_signs": (0.55, 0.40)}, set(), set()),
        # pooled sqrt((0.55^2 + 0.46^2) / 2) = 0.507 does not, though the - sign alone is better than PD's
        ({"rms_signs": (0.55, 0.46)}, {"tracks_biased_sensor_no_worse_than_pd"}, set()),
        # the mean of the two RMS, 0.495, would hold; pooled, sqrt((0.58^2 + 0.41^2) / 2) = 0.502, it does not
        ({"rms_signs": (0.58, 0.41)}, {"tracks_biased_sensor_no_worse_than_pd"}, set()),
        # the angle bias flown with one sign only: the check cannot decide, unless the rate channel fails
        ({"one_sign": True}, set(), {"tracks_biased_sensor_no_worse_than_pd"}),
        ({"one_sign": True, "rms": 0.55}, {"tracks_biased_sensor_no_worse_than_pd"}, set()),
        ({"moments": [1e3, 3e3, 2e3, 5e3]}, {"effort_scales_with_command"}, set()),  # not rising
        ({"moments": [2.5e3, 3e3, 4e3, 5e3]}, {"effort_scales_with_command"}, set()),  # above PD at 0.5 deg
        # a seed that never held a case PD holds: check 1 says so, and check 3 has no RMS for it
        ({"never": True}, {"holds_where_classical_holds", "tracks_biased_sensor_no_worse_than_pd"}, set()),
        ({"pd_never": True}, set(), {"tracks_biased_sensor_no_worse_than_pd"}),
        ({"seeds": 2}, set(), {"scores_better_than_best_classical"}),
    ],
)
def test_rl_verdicts_check_issue_14s_bar(change, failed, undecided):
    """Each of the four checks fails on the one thing that breaks it, and only then; a check the
    cases cannot decide (PD never held the case, fewer than 3 seeds) is None, not a verdict."""
    from baselines.benchmark import rl_verdicts, verdicts_markdown

    verdict = rl_verdicts(_verdict_results(**change))["RL (PPO)"]
    if change.get("one_sign"):  # the case left out is named, in the JSON and in the table
        assert verdict["tracks_biased_sensor_no_worse_than_pd"]["missing_cases"] == ["test/angle bias -0.5 deg"]
        assert "not flown: angle bias -0.5 deg" in "\n".join(verdicts_markdown({"RL (PPO)": verdict}))
    assert {check for check in CHECKS if verdict[check]["holds"] is False} == failed
    assert {check for check in CHECKS if verdict[check]["holds"] is None} == undecided
    text = "\n".join(verdicts_markdown({"RL (PPO)": verdict}))
    assert text.count("| NO |") == len(failed) and text.count("| not evaluable here |") == len(undecided)
    if change.get("fail"):  # the seeds that failed an episode are named whether or not the IQM holds
        failing = ", ".join(str(k) for k in range(change.get("fail_seeds", 1)))
        assert f"seeds failing an episode: test/fig15: seed {failing}" in text
        assert verdict["holds_where_classical_holds"]["every_seed_holds"] is False


def test_the_band_percentiles_equal_numpys_nanpercentile_bit_for_bit():
    """``nan_percentile_rows`` replaces np.nanpercentile(axis=1) (one Python call per row, most of
    a --quick run's time) in the trace bands: rows with some, all and no episodes ended."""
    rng = np.random.default_rng(5)
    values = rng.standard_normal((60, 20)) * 10.0 ** rng.uniform(-4, 4, (60, 1))
    values[rng.random(values.shape) < 0.4] = np.nan
    values[3] = np.nan
    values[4] = rng.standard_normal(20)
    for percentile in (10.0, 50.0, 90.0):
        with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):  # numpy warns on the all-nan row
            expected = np.nanpercentile(values, percentile, axis=1)
        np.testing.assert_array_equal(benchmark.nan_percentile_rows(values, percentile), expected)


def test_the_stratified_bootstrap_draws_each_resample_as_a_loop_would():
    """One trim_mean over all resamples gives the interval of one iqm per resample, each drawn
    group by group: the same draws and the same estimates, so the interval is unchanged."""
    groups = [np.random.default_rng(k).standard_normal(size) ** 3 for k, size in enumerate((1, 7, 20, 3))]
    rng = np.random.default_rng(11)
    estimates = [
        benchmark.iqm(np.concatenate([group[rng.integers(0, group.size, group.size)] for group in groups])) for _ in range(400)
    ]
    assert benchmark.stratified_iqm_ci(groups, seed=11, resamples=400) == tuple(np.percentile(estimates, [2.5, 97.5]))


@pytest.mark.parametrize("scenario", [{"preset": "fig8"}, {"preset": "fig13_calm"}], ids=["turbulent", "deterministic"])
def test_controllers_side_by_side_get_their_results_alone_bit_for_bit(scenario):
    """The benchmark flies an RL group's seeds (and the classical laws) in one batch: each
    controller's episodes, metrics, linear verdict and trace are exactly those it gets alone,
    even beside one whose episodes all end within seconds (its trace stops there, as alone)."""
    from baselines.filtered_pd import FilteredPDController
    from baselines.lqg import LQGController

    controllers = [PDController(), Hold(), FilteredPDController(), LQGController(), PDController(kp=2.0)]  # with state: fPD, LQG
    together = benchmark.run_side_by_side(controllers, scenario, 3, seed=4, horizon_s=8.0)
    for controller, batch in zip(controllers, together, strict=True):
        alone = run_episodes(controller, scenario, 3, seed=4, horizon_s=8.0)
        assert batch.deterministic == alone.deterministic and batch.linear == alone.linear
        for field in ("success", "failure", "failure_time_s", "score"):
            np.testing.assert_array_equal(getattr(batch, field), getattr(alone, field), err_msg=field)
        assert batch.metrics.keys() == alone.metrics.keys()
        for key, values in alone.metrics.items():
            np.testing.assert_array_equal(batch.metrics[key], values, err_msg=key)
        assert batch.trace.keys() == alone.trace.keys()
        for key, values in alone.trace.items():
            if key == "limits":
                assert batch.trace[key] == values
            else:
                np.testing.assert_array_equal(batch.trace[key], values, err_msg=key)
    if scenario["preset"] == "fig8":  # turbulence: the held engine diverges, the PD flies on
        assert not together[1].success.any() and together[1].trace["time_s"].shape[0] < together[0].trace["time_s"].shape[0]


def test_rl_seeds_share_a_batch_and_the_classical_laws_another():
    """The benchmark's tasks: per case one batch per RL group (its seeds) and one for the rest,
    in the order of each group's first member."""

    class Seed(Hold):
        def __init__(self, name, group):
            self.name, self.group = name, group

    ppo0, sac0, ppo1, pd, hold = Seed("p0", "RL (PPO)"), Seed("s0", "RL (SAC)"), Seed("p1", "RL (PPO)"), PDController(), Hold()
    assert benchmark.side_by_side_groups([pd, ppo0, sac0, ppo1, hold]) == [(pd, hold), (ppo0, ppo1), (sac0,)]
