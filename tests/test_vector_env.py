"""The native vector env against gymnasium's SyncVectorEnv over single envs, step for step, and
its Gymnasium contract (registration, spaces, seeding, bad input)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import uavtl_cli  # noqa: F401  (registers uavtl/UAVPath-v0)
from tests.worlds import TINY_SCENARIO, make_world
from uavtl_cli.errors import BadInputError, EnvArgumentError
from uavtl_cli.sim.env import ENV_ID, UAVPathEnv
from uavtl_cli.sim.vector_env import UAVPathVectorEnv


def _world(directions: int = 4, terminate_on_violation: bool = False):
    """10 x 10 cells with failures and no-fly cells, a wide goal and N_max = 12: random flights
    reach the goal, break the budget and time out within a few steps, so episodes end often."""
    failure = np.zeros((10, 10), np.uint8)
    failure[3, 2:7] = 1
    failure[6:8, 6] = 1
    no_fly = np.zeros_like(failure)
    no_fly[5, 1:4] = 1
    return make_world(
        failure=failure,
        no_fly=no_fly,
        half=20.0,
        max_steps=12,
        budget=1,
        directions=directions,
        terminate_on_violation=terminate_on_violation,
    )


def _sync(world, n: int) -> SyncVectorEnv:
    return SyncVectorEnv(
        [lambda: UAVPathEnv(world=world) for _ in range(n)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )


def assert_same(ours, theirs, where: str = "") -> None:
    """Equal values and dtypes, recursively through info dicts; object arrays (final_obs) hold
    None or arrays."""
    if isinstance(theirs, tuple):  # reset's (obs, info)
        assert isinstance(ours, tuple) and len(ours) == len(theirs), where
        for i, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            assert_same(a, b, f"{where}[{i}]")
        return
    if isinstance(theirs, dict):
        assert isinstance(ours, dict) and set(ours) == set(theirs), (where, set(ours) ^ set(theirs))
        for key in theirs:
            assert_same(ours[key], theirs[key], f"{where}.{key}")
        return
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.dtype == theirs.dtype and ours.shape == theirs.shape, (where, ours, theirs)
    if theirs.dtype == object:
        for a, b in zip(ours, theirs, strict=True):
            assert (a is None) == (b is None), where
            if b is not None:
                assert a.dtype == b.dtype and np.array_equal(a, b), (where, a, b)
    else:
        assert np.array_equal(ours, theirs), (where, ours, theirs)


@pytest.mark.slow
@pytest.mark.parametrize(("directions", "strict"), [(4, False), (8, True)])
def test_vector_env_equals_sync_vector_env_over_single_envs(directions, strict):
    """Same seeds, same actions: every output of every step agrees with SyncVectorEnv in
    SAME_STEP mode, through dozens of episodes, a reseed, a given start and a masked reset."""
    world = _world(directions, strict)
    n = 6
    ours, theirs = UAVPathVectorEnv(num_envs=n, world=world), _sync(world, n)
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"]
    rng = np.random.default_rng(7)
    ends = {"terminated": 0, "truncated": 0, "success": 0, "failed": 0}

    def run(steps: int) -> None:
        for _ in range(steps):
            actions = rng.integers(0, world.n_actions, n)
            a, b = ours.step(actions), theirs.step(actions)
            for x, y, name in zip(a, b, ("obs", "rew", "term", "trunc", "info"), strict=True):
                assert_same(x, y, name)
            ends["terminated"] += int(a[2].sum())
            ends["truncated"] += int(a[3].sum())
            if "final_info" in a[4]:
                fin = a[4]["final_info"]
                ends["success"] += int(fin["is_success"].sum())
                ends["failed"] += int((fin["_is_success"] & ~fin["is_success"]).sum())

    assert_same(ours.reset(seed=11), theirs.reset(seed=11), "reset")
    run(80)
    seeds = [3, None, 5, 6, None, 8]  # None: the sub-env keeps its stream
    assert_same(ours.reset(seed=seeds), theirs.reset(seed=seeds), "reseed")
    run(40)
    start = {"start": [15.0, 85.0]}
    assert_same(ours.reset(options=start), theirs.reset(options=start), "reset start")
    run(30)
    mask = np.array([True, False, True, False, False, True])
    # SyncVectorEnv pops reset_mask from the options it is given: pass each its own dict
    assert_same(
        ours.reset(seed=21, options={"reset_mask": mask}),
        theirs.reset(seed=21, options={"reset_mask": mask.copy()}),
        "masked reset",
    )
    run(40)
    # the run covered every way an episode ends, many times over
    assert ends["terminated"] >= 20 and ends["truncated"] >= 20, ends
    assert ends["success"] >= 5 and ends["failed"] >= 20, ends


def test_seeds_are_one_stream_per_sub_env():
    """Sub-env i after reset(seed=s) flies as a single env after reset(seed=s + i), and the
    same seed repeats the same starts."""
    world = _world()
    vec = UAVPathVectorEnv(num_envs=4, world=world)
    obs, info = vec.reset(seed=100)
    for i in range(4):
        single_obs, single_info = UAVPathEnv(world=world).reset(seed=100 + i)
        np.testing.assert_array_equal(obs[i], single_obs)
        np.testing.assert_array_equal(info["start_m"][i], single_info["start_m"])
    again, _ = vec.reset(seed=100)
    np.testing.assert_array_equal(obs, again)
    other, _ = vec.reset(seed=101)
    np.testing.assert_array_equal(other[:3], obs[1:])  # seed 101 + i is seed 100 + (i + 1)
    assert len({tuple(o) for o in obs}) == 4


def test_per_sub_env_starts_and_spaces():
    world = _world(directions=8)
    vec = UAVPathVectorEnv(num_envs=3, world=world)
    assert vec.single_action_space == gym.spaces.Discrete(8)
    assert vec.action_space == gym.spaces.MultiDiscrete([8, 8, 8])
    assert vec.single_observation_space.shape == (2,)
    assert vec.observation_space.shape == (3, 2) and vec.observation_space.dtype == np.float32
    starts = [[5.0, 5.0], [15.0, 85.0], [95.0, 5.0]]
    obs, info = vec.reset(options={"start": starts})
    np.testing.assert_allclose(obs, np.array(starts) / 100.0, rtol=1e-6)
    assert vec.observation_space.contains(obs)
    np.testing.assert_array_equal(info["start_m"], starts)
    obs, reward, terminated, truncated, info = vec.step(np.array([4, 4, 0]))
    np.testing.assert_allclose(obs[:2], [[0.15, 0.15], [0.25, 0.95]], rtol=1e-6)
    np.testing.assert_allclose(obs[2], [0.95, 0.05], rtol=1e-6)  # +x at the edge: spent
    assert reward.dtype == np.float64 and terminated.dtype == np.bool_
    assert info["cost"].shape == (3,) and info["_cost"].all() and "final_obs" not in info


def test_works_under_gymnasium_vector_wrappers():
    """RecordEpisodeStatistics reads SAME_STEP autoresets from the metadata."""
    world = _world()
    vec = gym.wrappers.vector.RecordEpisodeStatistics(UAVPathVectorEnv(num_envs=4, world=world))
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    lengths = []
    for _ in range(30):
        *_, info = vec.step(rng.integers(0, 4, 4))
        if "episode" in info:
            lengths += info["episode"]["l"][info["_episode"]].tolist()
    assert lengths and max(lengths) <= world.max_steps and min(lengths) >= 1


def _tiny_scenario(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY_SCENARIO))
    return path


def test_make_vec_builds_the_city_once(tmp_path):
    """make_vec's vector entry point builds the map of the scenario; gym.make reuses it."""
    path = _tiny_scenario(tmp_path)
    vec = gym.make_vec(
        ENV_ID,
        num_envs=5,
        vectorization_mode="vector_entry_point",
        scenario=str(path),
        band="mmwave",
        workdir=tmp_path,
    )
    assert isinstance(vec, UAVPathVectorEnv) and vec.num_envs == 5
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.world.env == "tiny" and vec.world.band == "mmwave"
    map_file = tmp_path / "cities" / "tiny-seed0.h5"
    built = map_file.stat().st_mtime_ns
    single = gym.make(ENV_ID, scenario=str(path), band="mmwave", workdir=tmp_path)
    assert map_file.stat().st_mtime_ns == built
    np.testing.assert_array_equal(single.unwrapped.world.failure, vec.world.failure)
    obs, _ = vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros(5, dtype=np.int64))
    assert vec.observation_space.contains(obs)


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert msg and "\n" not in msg
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, BadInputError)
    return msg


@pytest.mark.parametrize("num_envs", [0, -3, 2.5, True, "4"])
def test_bad_num_envs(num_envs):
    with pytest.raises(EnvArgumentError, match="num_envs must be") as exc:
        UAVPathVectorEnv(num_envs=num_envs, world=_world())
    _one_line(exc)


def test_unknown_band_env_or_scenario(tmp_path):
    with pytest.raises(EnvArgumentError, match="unknown band 'lte'") as exc:
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", band="lte")
    _one_line(exc)
    with pytest.raises(EnvArgumentError, match="unknown env 'atlantis'") as exc:
        gym.make_vec(ENV_ID, num_envs=2, env="atlantis", workdir=tmp_path)
    _one_line(exc)
    with pytest.raises(EnvArgumentError, match="cannot read scenario file") as exc:
        gym.make(ENV_ID, scenario=tmp_path / "missing.yaml", workdir=tmp_path)
    _one_line(exc)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\ncity:\n  alpha: 2\n")
    with pytest.raises(EnvArgumentError, match="city.alpha") as exc:
        UAVPathVectorEnv(num_envs=2, scenario=bad, workdir=tmp_path)
    _one_line(exc)
    assert not (tmp_path / "cities").exists()  # nothing was built for a refused argument


@pytest.mark.parametrize(
    ("start", "match"),
    [
        ([1.0, 2.0, 3.0], r"shape \(2,\) or \(3, 2\)"),
        ([[1.0, 2.0]] * 4, r"got shape \(4, 2\)"),
        ([[1.0, 2.0, 3.0]] * 3, r"got shape \(3, 3\)"),
        ("here", "must be numbers"),
        ([[1.0, 2.0], [3.0]], "must be numbers"),
        ([50.0, 101.0], "inside the 100 m area"),
        ([float("nan"), 5.0], "inside the 100 m area"),
    ],
)
def test_bad_start_option_is_one_line(start, match):
    vec = UAVPathVectorEnv(num_envs=3, world=_world())
    with pytest.raises(EnvArgumentError, match=match) as exc:
        vec.reset(options={"start": start})
    _one_line(exc)


@pytest.mark.parametrize("start", [[1.0, 2.0, 3.0], [[5.0, 5.0]], "here"])
def test_single_env_start_option_has_the_shape_of_one_start(start):
    env = UAVPathEnv(world=_world())
    with pytest.raises(EnvArgumentError, match=r"options\['start'\] must") as exc:
        env.reset(options={"start": start})
    _one_line(exc)
    obs, info = env.reset(options={"start": (15.0, 25.0)})
    np.testing.assert_allclose(obs, [0.15, 0.25], rtol=1e-6)
    assert info["start_m"].dtype == np.float64


def test_bad_seeds_masks_and_actions():
    vec = UAVPathVectorEnv(num_envs=3, world=_world())
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(EnvArgumentError, match="num_envs=3 entries, got 2"):
        vec.reset(seed=[1, 2])
    for mask in (np.array([1, 0, 1]), np.array([True, False]), [True, True, True]):
        with pytest.raises(EnvArgumentError, match="reset_mask"):
            vec.reset(options={"reset_mask": mask})
    with pytest.raises(EnvArgumentError, match="at least one"):
        vec.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    obs, _ = vec.reset(seed=0)
    for actions, match in (
        (np.array([0, 4, 1]), "invalid action 4 for sub-env 1"),
        (np.array([-1, 0, 0]), "invalid action -1 for sub-env 0"),
        (np.array([0, 1]), r"shape \(3,\)"),
        (np.array([0.0, 1.0, 2.0]), "integers"),
    ):
        with pytest.raises(ValueError, match=match):
            vec.step(actions)
    # a refused step changed nothing: the flight goes on from the reset observation
    after, *_ = vec.step(np.array([0, 0, 0], dtype=np.int32))
    assert np.abs(after - obs).max() <= 0.1 + 1e-6
    assert vec._batch.steps.tolist() == [1, 1, 1]


def test_first_episode_success_matches_a_rollout_of_the_same_policy():
    """The examples' success measure over the vector env counts what the evaluation's rollout
    counts: the greedy yardstick succeeds from the same starts either way."""
    from uavtl_cli.evaluation.rollout import rollout
    from uavtl_cli.policies import make_yardstick
    from uavtl_cli.policies.yardsticks import greedy_actions
    from uavtl_cli.sim.vector_env import first_episode_success
    from uavtl_cli.sim.world import sample_starts

    world = _world()
    starts = sample_starts(world, 40, np.random.default_rng(3))
    by_rollout = rollout(make_yardstick("greedy"), world, starts).success.mean()
    ours = first_episode_success(lambda o: greedy_actions(o * world.area_m, world), world, starts)
    assert ours == pytest.approx(float(by_rollout))
    assert 0.0 < ours < 1.0  # the tiny world makes greedy fail somewhere: a real comparison
