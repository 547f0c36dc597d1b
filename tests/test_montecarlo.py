"""Monte Carlo campaigns (baselines/montecarlo.py) and the pinned dispersion members they fly:
a flight depends on (campaign seed, index) alone, replays in a single env, and the statistics
are the GNC ones named. In-process here; Ray in test_campaign_ray.py."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import scipy.stats

from baselines import montecarlo
from baselines.benchmark import run_episodes
from baselines.lqg import LQGController
from baselines.montecarlo import Campaign, flights_needed, run_campaign, success_lower_bound
from baselines.pd import PDController
from flexlaunch_env.env import FlexLaunchVectorEnv
from flexlaunch_env.sim.config import make_config
from flexlaunch_env.tools.cli import main

SMALL = {"samples": 12, "horizon_s": 3.0, "models": 5}


def _equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[key], b[key], equal_nan=True) for key in a)


@pytest.mark.parametrize("controller", ["pd", "lqg", "rl", "rl_sac"])
def test_a_flight_does_not_depend_on_the_chunking(tmp_path, controller):
    """Protects the campaign's core promise: flight i's model and seed depend on (seed, i) alone
    and a vector-env batch flies each env independently, so one chunk, chunks of 5 and chunks of
    1 give the same flights bit for bit (PD is elementwise; the LQG multiplies matrices; the
    trained policies run in row-exact float32 layers, training.policy._dense_rows, since torch's
    float32 products change with the batch)."""
    results = [
        run_campaign(Campaign(controller, chunk_flights=size, **SMALL), tmp_path / str(size), workers=1, progress=False)
        for size in (12, 5, 1)
    ]
    assert _equal(results[0], results[1]) and _equal(results[0], results[2])
    assert results[0]["flight"].tolist() == list(range(12))
    assert results[0]["model"].tolist() == [i * 5 // 12 for i in range(12)]  # model_of: contiguous blocks
    other_seed = run_campaign(Campaign(controller, seed=1, **SMALL), tmp_path / "seed1", workers=1, progress=False)
    assert not np.array_equal(other_seed["score"], results[0]["score"])  # the seed matters


def test_a_flight_replays_in_a_single_gym_env():
    """Protects the replay promise: replay_options(i) with gym.make and reset(seed) flies flight
    i again, model and noise included (the worst flights of montecarlo.json name these)."""
    campaign = Campaign("pd", samples=8, horizon_s=3.0, models=8, options={"turbulence": "severe"})
    flights = montecarlo.run_chunk((campaign, 0, 8))
    replay = campaign.replay_options(6)
    assert replay["options"]["dispersion_member"] == 1 and len(replay["options"]["dispersion_seeds"]) == 1
    again = run_episodes(PDController(), replay["options"], 1, 0, 3.0, seeds=[replay["seed"]], keep_trace=False, linear=False)
    assert again.score[0] == flights["score"][6]
    assert again.metrics["peak_load_fraction"][0] == flights["peak_load_fraction"][6]
    single = montecarlo.replay_flight(campaign, 6)  # gym.make("FlexLaunch-v2", **options), reset(seed=seed)
    assert single["termination"] == "completed" and single["time_s"] == pytest.approx(3.0)
    trained = Campaign("rl", samples=8, horizon_s=3.0, models=8, options={"turbulence": "severe"})
    flown = montecarlo.run_chunk((trained, 0, 8))  # eight flights in one batch
    from baselines.runner import controller_by_key

    policy = controller_by_key("rl").batch_invariant()
    replay = trained.replay_options(5)
    alone = run_episodes(policy, replay["options"], 1, 0, 3.0, seeds=[replay["seed"]], keep_trace=False, linear=False)
    assert alone.score[0] == flown["score"][5]  # a batch of one flies flight 5 as the batch of eight did
    with pytest.raises(ValueError, match=r"not in this campaign's \[0, 8\)"):
        campaign.replay_options(8)


def test_the_success_bound_is_the_one_sided_clopper_pearson_bound():
    """Protects the reported bound: no failure in 852 flights shows 99.73 % at 90 % and 851 do
    not; with failures the bound is where seeing that many successes or more has probability
    1 - confidence (the exact binomial tail)."""
    assert flights_needed(0.9973, 0.90) == 852
    assert success_lower_bound(852, 852, 0.90) >= 0.9973 > success_lower_bound(851, 851, 0.90)
    assert success_lower_bound(852, 852, 0.90) == pytest.approx(0.1 ** (1 / 852))
    bound = success_lower_bound(990, 1000, 0.95)
    assert scipy.stats.binom.sf(989, 1000, bound) == pytest.approx(0.05, rel=1e-6)
    assert success_lower_bound(0, 10, 0.9) == 0.0


def test_the_summary_counts_every_flight_and_names_the_dispersions(tmp_path):
    """Protects the JSON a user reads: failures counted (holding the engine still diverges, so a
    controller that never acts fails every flight), percentiles over successes with n, every
    dispersed parameter with its distribution, and the worst flights first."""
    campaign = Campaign("pd", **SMALL)
    flights = run_campaign(campaign, tmp_path, workers=1, progress=False)
    flights["success"][[2, 7]] = False  # two failures, as if diverged
    flights["failure"][[2, 7]] = 1
    flights["score"][[2, 7]] = 900.0
    summary = montecarlo.summarise_campaign(campaign, flights, 0.9)
    assert summary["successes"] == 10 and summary["failures"] == {"diverged": 2, "break_up": 0}
    assert summary["success_lower_bound"] == pytest.approx(success_lower_bound(10, 12, 0.9))
    assert summary["models_with_a_failure"] == len({2 * 5 // 12, 7 * 5 // 12})
    assert summary["percentiles"]["peak_load_fraction"]["n"] == 10
    assert summary["percentiles"]["score"]["n"] == 12
    assert {item["flight"] for item in summary["worst_flights"][:2]} == {2, 7}
    dispersions = summary["dispersions"]
    assert set(dispersions) >= {"dynamic_pressure", "youngs_modulus", "structural_damping_ratio", "turbulence"}
    assert dispersions["thrust"]["nominal_factor_range"] == pytest.approx([0.9, 1.1])
    json.dumps(summary)  # JSON-ready


def test_resume_keeps_finished_chunks_and_refuses_another_campaign(tmp_path, monkeypatch):
    """Protects --resume: an interrupted campaign keeps every chunk it wrote, the resumed run
    flies only the rest, and the result equals an uninterrupted run; a folder holding a
    campaign is not overwritten without --resume, nor resumed with other arguments."""
    campaign = Campaign("pd", chunk_flights=3, **SMALL)
    flown: list[int] = []
    real_run_chunk = montecarlo.run_chunk

    def interrupted(task):
        if len(flown) == 2:
            raise KeyboardInterrupt
        flown.append(task[1])
        return real_run_chunk(task)

    monkeypatch.setattr(montecarlo, "run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, tmp_path, workers=1, progress=False)
    assert sorted(path.name for path in (tmp_path / "chunks").iterdir()) == ["chunk_000000.npz", "chunk_000001.npz"]
    flown.clear()
    monkeypatch.setattr(montecarlo, "run_chunk", lambda task: (flown.append(task[1]), real_run_chunk(task))[1])
    with pytest.raises(ValueError, match="pass --resume"):
        run_campaign(campaign, tmp_path, workers=1, progress=False)
    with pytest.raises(ValueError, match="another campaign"):
        run_campaign(Campaign("pd", chunk_flights=3, seed=4, **SMALL), tmp_path, workers=1, resume=True, progress=False)
    counts: dict[str, int] = {}
    resumed = run_campaign(campaign, tmp_path, workers=1, resume=True, progress=False, counts=counts)
    assert flown == [6, 9] and counts == {"flown": 6}  # only the chunks not written before
    whole = run_campaign(campaign, tmp_path / "whole", workers=1, progress=False)
    assert _equal(resumed, whole)
    (tmp_path / "whole" / "campaign.json").unlink()  # chunks nobody can place: refused, not reused
    with pytest.raises(ValueError, match=r"has chunks but no campaign\.json"):
        run_campaign(campaign, tmp_path / "whole", workers=1, progress=False)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--controller", "pd", "--samples", "0"], "--samples must be a positive integer, got 0"),
        (["--controller", "pd", "--samples", "10", "--models", "11"], r"--models must be an integer in \[1, samples = 10\]"),
        (["--controller", "pd", "--samples", "10", "--set", "dispersion_seed=3"], "set by the campaign"),
        (["--controller", "pd", "--samples", "10", "--set", "turbulance=severe"], "unknown option"),
        (["--controller", "pd", "--samples", "10", "--preset", "fig99"], "preset = 'fig99'"),
        (["--controller", "pd", "--samples", "10", "--workers", "0"], "--workers must be a positive integer"),
        (["--controller", "pd", "--samples", "10", "--ray-address", "127.0.0.1:1"], "no Ray cluster reachable"),
        (["--controller", "pd", "--samples", "10", "--policy", "x.zip"], "--policy is for --controller rl"),
        (["--samples", "10"], "controller None"),
        (["--controller", "pd", "--samples", "10", "--horizon-s", "0"], "--horizon-s must be a positive number"),
        (["--controller", "pd", "pd", "--samples", "10"], "names one twice"),
        (["--controller", "pd", "--samples", "10", "--confidence", "1.5"], r"--confidence must lie in \(0, 1\)"),
    ],
)
def test_bad_arguments_fail_before_any_work(tmp_path, capsys, arguments, message):
    """Protects the CLI's contract: a clear error naming the problem, exit code 2, and no output
    folder written."""
    out = tmp_path / "campaign"
    assert main(["montecarlo", *arguments, "--out", str(out), "--no-progress"]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()


def test_unknown_controller_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as error:
        main(["montecarlo", "--controller", "bang_bang", "--samples", "10"])
    assert error.value.code == 2 and "invalid choice: 'bang_bang'" in capsys.readouterr().err


# ---------------------------------------------------------------------- pinned members
@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_a_pinned_member_is_flown_on_every_reset_without_changing_the_stream(backend):
    """Protects dispersion_member: each env flies its pinned member after every reset (the
    autoreset too), and the reset still makes its member draw, so the turbulence stream is the
    one the unpinned env sees."""
    common = {"dispersion": 1.0, "dispersion_seeds": (5, 6, 7), "turbulence": "severe", "episode_length_s": 0.05}
    pinned = FlexLaunchVectorEnv(num_envs=3, backend=backend, dispersion_member=(3, 1, 2), **common)
    free = FlexLaunchVectorEnv(num_envs=3, backend=backend, **common)
    for env in (pinned, free):
        env.reset(seed=11)
    gusts: dict[int, list[np.ndarray]] = {0: [], 1: []}
    for _ in range(12):  # 5-step episodes: two autoresets
        for index, env in enumerate((pinned, free)):
            _, _, _, _, info = env.step(np.zeros(3))
            gusts[index].append(info["gust_m_s"])
        assert pinned.core.member.tolist() == [3, 1, 2]
    assert np.array_equal(np.array(gusts[0]), np.array(gusts[1]))


def test_dispersion_seeds_build_the_pool_one_draw_per_seed():
    """Protects replay: the member drawn from seed s is the same vehicle in any pool."""
    alone = FlexLaunchVectorEnv(num_envs=1, dispersion=1.0, dispersion_seeds=(42,))
    among = FlexLaunchVectorEnv(num_envs=1, dispersion=1.0, dispersion_seeds=(7, 42))
    assert alone.core.members[1].model.vehicle == among.core.members[2].model.vehicle
    assert alone.core.members[0].model.vehicle == alone.core.vehicle  # member 0: the nominal


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"dispersion": 1.0, "dispersion_member": 16}, r"each in \[0, 16\)"),
        ({"dispersion_member": 1}, r"each in \[0, 1\)"),
        ({"dispersion": 1.0, "dispersion_member": -1}, "dispersion_member"),
        ({"dispersion": 1.0, "dispersion_member": 1.5}, "dispersion_member"),
        ({"dispersion": 1.0, "dispersion_seeds": ()}, "non-empty list"),
        ({"dispersion": 1.0, "dispersion_seeds": (1, -2)}, "non-negative integers"),
        ({"dispersion": 1.0, "dispersion_seeds": (1,), "dispersion_pool": 4}, "leave dispersion_pool"),
        ({"dispersion_seeds": (1,)}, "dispersion must be positive"),
    ],
)
def test_bad_dispersion_pool_options_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        make_config(**options)


def test_one_pinned_member_per_env_must_match_the_batch():
    with pytest.raises(ValueError, match="gives 2 members for 3 envs"):
        FlexLaunchVectorEnv(num_envs=3, dispersion=1.0, dispersion_member=(0, 1))


def test_lqg_is_designed_on_the_nominal_member():
    """Protects fairness: a campaign's model-based controller knows the nominal model only,
    whatever dispersed members the chunk's pool holds."""
    base = FlexLaunchVectorEnv(num_envs=1)
    chunk = FlexLaunchVectorEnv(num_envs=2, dispersion=1.0, dispersion_seeds=(3, 4), dispersion_member=(1, 2))
    nominal = LQGController().for_env(base).gains
    in_chunk = LQGController().for_env(chunk).gains
    assert nominal is not None and in_chunk is not None
    assert np.array_equal(nominal.phi, in_chunk.phi)
    assert math.isfinite(float(np.abs(in_chunk.phi).max()))


def test_the_command_writes_the_report_and_replays_a_flight(tmp_path, capsys):
    """Protects the command a user runs: one campaign per controller, the report files at the
    top of --out (markdown table, JSON, one histogram PNG each), and a flight replayed from the
    campaign folder into a rerun recording."""
    out = tmp_path / "mc"
    arguments = ["montecarlo", "--controller", "pd", "lqg", "--samples", "6", "--horizon-s", "2", "--workers", "1"]
    assert main([*arguments, "--out", str(out), "--no-progress"]) == 0
    summaries = json.loads((out / "montecarlo.json").read_text())
    assert set(summaries) == {"pd", "lqg"} and summaries["pd"]["flights"] == 6
    report = (out / "montecarlo.md").read_text()
    assert "| pd | 6/6 |" in report and "| lqg | 6/6 |" in report and "youngs_modulus" in report
    assert (out / "histograms_pd.png").stat().st_size > 10_000 and (out / "lqg" / "campaign.json").is_file()
    capsys.readouterr()
    recording = tmp_path / "flight.rrd"
    assert main(["montecarlo", "--controller", "lqg", "--out", str(out), "--replay", "3", "--rerun", str(recording)]) == 0
    assert "flight 3 (lqg): completed at t = 2.00 s" in capsys.readouterr().out
    assert recording.stat().st_size > 10_000
    assert main(["montecarlo", "--controller", "pd", "lqg", "--out", str(out), "--replay", "3"]) == 2


@pytest.mark.parametrize("key", ["rl", "rl_sac"])
def test_a_batch_invariant_policy_acts_as_the_trained_one(key):
    """Protects SB3Policy.batch_invariant: its row-exact float32 actions equal SB3's predict to float32
    round-off, and a row's action does not depend on the other rows of the batch."""
    from baselines.runner import SHIPPED_POLICIES
    from training.policy import SB3Policy

    policy = SB3Policy.load(SHIPPED_POLICIES[key])  # SB3's torch predict
    exact = policy.batch_invariant()
    assert policy._layers is None and exact._layers is not None
    rng = np.random.default_rng(3)
    rows = 23  # more than one SIMD width, not a multiple of one
    observations = rng.normal(scale=0.05, size=(rows, 4)).astype(np.float32)
    history = rng.normal(scale=0.5, size=(rows, policy.frame_width * policy.frames_held)).astype(
        np.float32
    )  # every input non-zero
    not_starting = np.zeros(rows, dtype=bool)
    expected, _ = policy.predict(observations, history, not_starting)
    actions, state = exact.predict(observations, history, not_starting)
    np.testing.assert_allclose(actions, expected, atol=2e-6)
    for row in range(rows):
        alone, _ = exact.predict(observations[row : row + 1], history[row : row + 1], not_starting[:1])
        assert alone[0, 0] == actions[row, 0]
    assert state.shape == (rows, policy.frame_width * policy.frames_held)


def test_a_policy_read_through_another_history_is_another_campaign(tmp_path):
    """Protects --resume from mixing flights: the campaign's fingerprint covers the policy's
    weights and what its metadata.json tells it to read (16 + 16 x 10 and 16 + 16 x 9 frames both
    feed the shipped 32-frame network the same zip), not only the zip."""
    import shutil

    from baselines.runner import SHIPPED_POLICY

    shutil.copy(SHIPPED_POLICY, tmp_path / "best_model.zip")
    metadata = json.loads((SHIPPED_POLICY.parent / "metadata.json").read_text())
    (tmp_path / "metadata.json").write_text(json.dumps(metadata))
    campaign = Campaign("rl", samples=8, horizon_s=3.0, models=8, policy=str(tmp_path / "best_model.zip"))
    first = campaign.fingerprint()
    (tmp_path / "metadata.json").write_text(json.dumps({**metadata, "frame_tail": {"frames": 16, "every": 9}}))
    second = campaign.fingerprint()
    (tmp_path / "metadata.json").write_text(json.dumps({**metadata, "error_integral": {"time_s": 9.0, "limit": 3.0}}))
    third = campaign.fingerprint()
    (tmp_path / "metadata.json").write_text(json.dumps({**metadata, "wall_time_s": 1.0}))  # not read by the policy
    assert len({first, second, third}) == 3 and campaign.fingerprint() == first
    assert metadata["frame_tail"] == {"frames": 16, "every": 10}  # the shipped history the docstring names
