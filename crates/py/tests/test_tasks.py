"""Zero-shot tasks written in Python (rfx.Task): planned on the learned model with batched calls,
run on a separate instance of the environment, scored by the function or by the environment,
and every way a function can be wrong as a TaskError naming the task."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import rfx
from quick import quick

ZERO_SHOT = dict(zero_shot_every=1, zero_shot_steps=15)
QUICK = dict(quick(episodes=2, steps=30), **ZERO_SHOT)


def upright(obs, act):
    # Pendulum-v1's observation is (cos θ, sin θ, θ̇): 1 upright, −1 hanging.
    return obs[:, 0] - 0.1 * obs[:, 2] ** 2 - 0.001 * act[:, 0] ** 2


def pendulum_cost(obs, act):
    # Pendulum-v1's own reward, from the observation.
    theta = np.arctan2(obs[:, 1], obs[:, 0])
    return -(theta**2 + 0.1 * obs[:, 2] ** 2 + 0.001 * act[:, 0] ** 2)


class Counting:
    """A reward that records the batch size of every call."""

    def __init__(self, reward):
        self.reward, self.sizes = reward, []

    def __call__(self, obs, act):
        assert obs.shape[1] == 3 and act.shape[1] == 1 and len(obs) == len(act)
        self.sizes.append(len(obs))
        return self.reward(obs, act)


def test_a_python_task_is_solved_zero_shot_with_one_call_per_look_ahead_step():
    counting = Counting(upright)
    r = rfx.explore(env="Pendulum-v1", seed=1, tasks=[rfx.Task("upright", counting)],
                    **QUICK)
    assert r.task_names() == ["upright"]
    returns = r.returns("upright")
    assert returns.shape == (2,) and np.all(np.isfinite(returns))
    # One call before the run (two rows). Then, per step of each true zero-shot episode, one
    # call per look-ahead step per iCEM iteration, each with that iteration's whole population,
    # and one for the executed step's reward; each exploration step scores it once too.
    assert counting.sizes[0] == 2
    planned = counting.sizes[1:]
    icem = r.config["zero_shot_mpc"]["icem"]
    steps = len(r.episodes) * ZERO_SHOT["zero_shot_steps"]
    batched = [n for n in planned if n > 1]
    assert len(batched) == steps * icem["horizon"] * icem["iterations"]
    assert max(batched) == icem["population"]
    assert len(planned) - len(batched) == steps + QUICK["episodes"] * QUICK["steps"]
    # The model's error is measured on the transitions the task's controller visited.
    assert "upright" in r.error_set_names()


def test_the_return_is_the_environments_reward_when_the_task_says_so():
    zero = lambda obs, act: np.zeros(len(obs))  # noqa: E731
    own = rfx.explore(env="Pendulum-v1", seed=1, tasks=[rfx.Task("zero", zero)],
                      **QUICK)
    env = rfx.explore(env="Pendulum-v1", seed=1,
                      tasks=[rfx.Task("zero", zero, returns="env")], **QUICK)
    np.testing.assert_array_equal(own.returns("zero"), 0.0)
    # Pendulum-v1 pays at most 0 and less anywhere but upright at rest.
    assert np.all(env.returns("zero") < -1.0)
    # A function equal to the environment's reward gives the same return either way.
    a = rfx.explore(env="Pendulum-v1", seed=2, tasks=[rfx.Task("cost", pendulum_cost)],
                    **QUICK)
    b = rfx.explore(env="Pendulum-v1", seed=2,
                    tasks=[rfx.Task("cost", pendulum_cost, returns="env")], **QUICK)
    np.testing.assert_allclose(a.returns("cost"), b.returns("cost"), rtol=1e-4)


@pytest.mark.parametrize(
    "reward, message",
    [
        (lambda obs, act: np.zeros((len(obs), 1)), r"must return 2 finite rewards, shape \(2,\)"),
        (lambda obs, act: np.full(len(obs), np.nan), r"entry 0 is NaN"),
        (lambda obs, act: 1 / 0, r"raised ZeroDivisionError"),
        (lambda obs: obs[:, 0], r"raised TypeError"),
        (lambda obs, act: "high", r"must return 2 finite rewards"),
    ],
    ids=["shape", "nan", "raises", "signature", "not-numbers"],
)
def test_a_wrong_function_fails_before_the_run_naming_the_task(reward, message):
    with pytest.raises(rfx.TaskError, match=r"task 'bad': .*" + message) as e:
        rfx.explore(env="Pendulum-v1", tasks=[rfx.Task("bad", reward)], **QUICK)
    assert e.value.__cause__ is not None
    assert not hasattr(e.value, "result")


def test_a_function_that_fails_later_stops_the_run_with_its_finished_episodes():
    settings = dict(QUICK, episodes=3, zero_shot_every=2)
    icem = rfx.explorer_config("Pendulum-v1", **{k: v for k, v in settings.items()
                                                  if k != "progress"})["zero_shot_mpc"]["icem"]
    # The tasks are solved after episodes 0 and 2, each solve with this many batched calls.
    per_solve = settings["zero_shot_steps"] * icem["horizon"] * icem["iterations"]
    batches = []

    def flaky(obs, act):
        if len(obs) > 2:
            batches.append(len(obs))
            if len(batches) > per_solve:
                raise KeyError("the reward server went away")
        return upright(obs, act)

    with pytest.raises(rfx.TaskError, match=r"task 'flaky': .*KeyError.*server went away") as e:
        rfx.explore(env="Pendulum-v1", tasks=[rfx.Task("flaky", flaky)], **settings)
    assert isinstance(e.value.__cause__, KeyError)
    # The second solve failed, in episode 2: episodes 0 and 1 had finished.
    assert [m["episode"] for m in e.value.result.episodes] == [0, 1]
    assert np.isfinite(e.value.result.returns("flaky")[0])


def test_bad_task_lists_are_refused():
    with pytest.raises(rfx.ConfigError, match="two tasks named 'up'"):
        rfx.explore(env="Pendulum-v1", tasks=[rfx.Task("up", upright), rfx.Task("up", upright)],
                    **QUICK)
    with pytest.raises(TypeError, match="expected rfx.Task"):
        rfx.explore(env="Pendulum-v1", tasks=[upright], **QUICK)
    with pytest.raises(TypeError, match="built-in pendulum has its own"):
        rfx.explore(env="pendulum", tasks=[rfx.Task("up", upright)], **QUICK)
    with pytest.raises(rfx.ConfigError, match="returns = 'reward'.*task, env"):
        rfx.Task("up", upright, returns="reward")
    with pytest.raises(rfx.ConfigError, match="non-empty"):
        rfx.Task(" ", upright)
    with pytest.raises(TypeError, match="must be a function"):
        rfx.Task("up", 3.0)
    with pytest.raises(rfx.ConfigError, match="spaces"):
        rfx.explore(env="Pendulum-v1", tasks=[rfx.Task("up", upright, env="MountainCarContinuous-v0")],
                    **QUICK)


def test_shipped_tasks_are_the_environments_rewards():
    assert rfx.tasks.shipped("Pendulum-v1") == []
    assert [t.name for t in rfx.tasks.shipped("HalfCheetah-v5")] == ["run-forward", "run-backward"]
    # They pickle, so compare's worker processes can take them.
    for task in rfx.tasks.shipped("HalfCheetah-v5") + rfx.tasks.shipped("Reacher-v5"):
        assert pickle.loads(pickle.dumps(task)).name == task.name
    rng = np.random.default_rng(0)
    for env_id, exact in [("Reacher-v5", True), ("HalfCheetah-v5", False), ("Swimmer-v5", False)]:
        task = rfx.tasks.shipped(env_id)[0]
        env = gym.make(env_id)
        obs, _ = env.reset(seed=1)
        ours, theirs = [], []
        for _ in range(200):
            action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
            obs, reward, terminated, truncated, _ = env.step(action)
            # The environment scores the state a step reaches; the planner sums the same
            # function along its path, one step earlier.
            ours.append(task.reward(obs[None].astype(np.float64), action[None].astype(np.float64))[0])
            theirs.append(reward)
            if terminated or truncated:
                obs, _ = env.reset()
        if exact:
            np.testing.assert_allclose(ours, theirs, rtol=1e-4, atol=1e-5)
        else:
            # The velocity observed after the step against the one over the frame.
            assert np.corrcoef(ours, theirs)[0, 1] > 0.8, env_id
