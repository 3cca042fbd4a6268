"""The model against the truth from Python: ``ExploreResult.model_error``/``coverage``, the same
from a run log, the columns of ``to_pandas``, ``eval_targets`` for a Gymnasium environment and
the ``model_error.png`` figure; the error map beside the σ map."""

import gymnasium as gym
import numpy as np
import pytest

import rfx
import rfx.plot
from quick import quick

QUICK = quick()


@pytest.fixture(scope="module")
def builtin(tmp_path_factory):
    log = tmp_path_factory.mktemp("error") / "pendulum.mcap"
    # Zero-shot after episodes 0 and 2 (every second one, and the last): none in episode 1.
    r = rfx.explore(env="pendulum", seed=3, log=log,
                    **dict(QUICK, zero_shot_every=2, zero_shot_steps=20))
    return r, rfx.logs.load(log)


def test_a_builtin_run_measures_the_model_against_the_truth(builtin):
    r, _ = builtin
    assert r.error_set_names() == ["reference", "wide", "swing-up", "keep-down"]
    for name in ("reference", "wide"):
        mean, worst = r.model_error(name), r.model_error(name, "max")
        assert mean.shape == worst.shape == (3,)
        assert np.all(np.isfinite(mean)) and np.all(mean > 0) and np.all(worst >= mean)
        # Σ_j of the mean error per output is the mean of Σ_j.
        per_dim = r.model_error(name, per_dim=True)
        assert per_dim.shape == (3, 3)
        np.testing.assert_allclose(per_dim.sum(axis=1), mean, rtol=1e-12)
        joint, each = r.coverage(name), r.coverage(name, per_dim=True)
        assert joint.shape == (3,) and each.shape == (3, 3)
        assert np.all((0 <= joint) & (joint <= 1)) and np.all((0 <= each) & (each <= 1))
        # Inside in every output at once is rarer than inside in any one output.
        assert np.all(each >= joint[:, None])
    # The tasks' visited states: measured where the task was solved, NaN in episode 1.
    swing = r.model_error("swing-up")
    assert np.isnan(swing[1]) and np.all(np.isfinite(swing[[0, 2]])) and np.all(swing[[0, 2]] > 0)
    assert np.isnan(r.coverage("swing-up")[1])
    assert np.all(np.isnan(r.model_error("keep-down", per_dim=True)[1]))


def test_the_log_gives_the_same_arrays_as_the_result(builtin):
    r, run = builtin
    assert run.error_set_names() == r.error_set_names()
    for name in r.error_set_names():
        for stat in ("max", "mean"):
            np.testing.assert_array_equal(run.model_error(name, stat), r.model_error(name, stat))
        np.testing.assert_array_equal(run.model_error(name, per_dim=True),
                                      r.model_error(name, per_dim=True))
        np.testing.assert_array_equal(run.coverage(name), r.coverage(name))
        np.testing.assert_array_equal(run.coverage(name, per_dim=True),
                                      r.coverage(name, per_dim=True))


def test_to_pandas_has_the_error_columns_of_the_cli_csv(builtin):
    r, _ = builtin
    df = r.to_pandas()
    for name in ("reference", "wide"):
        rows = df[df["set"] == name]
        np.testing.assert_array_equal(rows["max_error"], r.model_error(name, "max"))
        np.testing.assert_array_equal(rows["mean_error"], r.model_error(name))
        np.testing.assert_array_equal(rows["coverage"], r.coverage(name))
    # The Comparison of several runs keeps them.
    both = rfx.Comparison([r, r]).to_pandas()
    assert len(both) == 2 * len(df) and both["mean_error"].notna().all()


def test_unknown_sets_and_statistics_are_refused(builtin):
    r, run = builtin
    with pytest.raises(KeyError, match="'balance'.*measured on \\['reference', 'wide'"):
        r.model_error("balance")
    with pytest.raises(KeyError, match="'balance'"):
        run.coverage("balance")
    with pytest.raises(ValueError, match="stat: expected 'max' or 'mean', got 'median'"):
        r.model_error(stat="median")
    with pytest.raises(ValueError, match="per_dim=True gives the mean error"):
        run.model_error(stat="max", per_dim=True)


def test_a_log_without_model_error_is_read_and_says_so(builtin):
    _, run = builtin
    # Logs written before rfx measured the truth have no model_error in /metrics.
    old = rfx.logs.Run(path=run.path, header=run.header, channels=dict(run.channels))
    old.channels["/metrics"] = [{k: v for k, v in m.items() if k != "model_error"}
                                for m in run.messages("/metrics")]
    assert old.error_set_names() == []
    np.testing.assert_array_equal(old.max_sigma("reference"), run.max_sigma("reference"))
    with pytest.raises(KeyError, match="not measured.*before rfx measured it"):
        old.model_error("reference")


# A Gymnasium environment with its truth: Pendulum-v1 stepped from chosen states.

def _pendulum_truth(n: int, seed: int):
    """``n`` inputs (cos θ, sin θ, θ̇, u) of states Pendulum-v1 can be in, and their true Δs
    from stepping the environment there."""
    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(-8.0, 8.0, n)
    u = rng.uniform(-2.0, 2.0, n)
    inputs = np.column_stack([np.cos(theta), np.sin(theta), speed, u])
    targets = np.empty((n, 3))
    for i in range(n):
        env.state = np.array([theta[i], speed[i]])
        obs, *_ = env.step(np.array([u[i]]))
        targets[i] = obs - inputs[i, :3]
    return inputs, targets


def test_eval_targets_measure_a_gymnasium_environment_against_its_truth():
    x, y = _pendulum_truth(300, seed=0)
    r = rfx.explore(env="Pendulum-v1", seed=2, eval_inputs=x, eval_targets=y, **QUICK)
    assert r.error_set_names() == ["eval"]
    error = r.model_error("eval")
    assert error.shape == (3,) and np.all(np.isfinite(error)) and np.all(error > 0)
    # The last episode's numbers are the final model's against the given truth.
    mean, epistemic, _ = r.model.predict(x)
    np.testing.assert_allclose(error[-1], np.abs(mean - y).sum(axis=1).mean(), rtol=1e-9)
    np.testing.assert_allclose(r.model_error("eval", "max")[-1],
                               np.abs(mean - y).sum(axis=1).max(), rtol=1e-9)
    width = r.config["mpc"]["beta"] * r.alpha()[-1] * epistemic
    inside = np.abs(mean - y) <= width
    np.testing.assert_allclose(r.coverage("eval")[-1], inside.all(axis=1).mean(), atol=1e-12)
    np.testing.assert_allclose(r.coverage("eval", per_dim=True)[-1], inside.mean(axis=0),
                               atol=1e-12)
    # Measuring is not learning: other targets give other errors, the same run bit for bit.
    shifted = rfx.explore(env="Pendulum-v1", seed=2, eval_inputs=x, eval_targets=y + 1.0,
                          **QUICK)
    np.testing.assert_array_equal(shifted.max_sigma("eval"), r.max_sigma("eval"))
    assert np.all(shifted.model_error("eval") != error)
    # Without eval_targets only σ is measured.
    alone = rfx.explore(env="Pendulum-v1", seed=2, eval_inputs=x, **QUICK)
    np.testing.assert_array_equal(alone.max_sigma("eval"), r.max_sigma("eval"))
    assert alone.error_set_names() == [] and alone.to_pandas()["mean_error"].isna().all()
    with pytest.raises(KeyError, match="without eval_targets"):
        alone.model_error("eval")


TINY = dict(QUICK, episodes=1, steps=5)


def test_wrong_eval_targets_are_refused_naming_them():
    x, y = _pendulum_truth(50, seed=1)
    with pytest.raises(ValueError, match=r"eval_targets: expected shape \(50, 3\), one row per "
                                         r"row of eval_inputs, got shape \(49, 3\)"):
        rfx.explore(env="Pendulum-v1", eval_inputs=x, eval_targets=y[:49], **TINY)
    with pytest.raises(ValueError, match=r"eval_targets: expected shape \(n, 3\), got shape "
                                         r"\(50, 4\)"):
        rfx.explore(env="Pendulum-v1", eval_inputs=x, eval_targets=x, **TINY)
    bad = y.copy()
    bad[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"eval_targets: entry \[7, 2\] is NaN"):
        rfx.explore(env="Pendulum-v1", eval_inputs=x, eval_targets=bad, **TINY)
    with pytest.raises(TypeError, match="eval_targets: expected a real numeric array"):
        rfx.explore(env="Pendulum-v1", eval_inputs=x, eval_targets=y.astype(complex), **TINY)
    with pytest.raises(ValueError, match="eval_targets: given without eval_inputs"):
        rfx.explore(env="Pendulum-v1", eval_targets=y, **TINY)
    # A built-in system measures on its own sets: points of the caller's would be ignored.
    with pytest.raises(TypeError, match="eval_targets: only for a Gymnasium environment"):
        rfx.explore(env="pendulum", eval_targets=y, **TINY)
    with pytest.raises(TypeError, match="eval_inputs: only for a Gymnasium environment"):
        rfx.explore(env=rfx.envs.Pendulum(), eval_inputs=x, **TINY)


def test_the_error_figure_is_drawn_only_from_logs_that_have_it(builtin, tmp_path):
    pytest.importorskip("matplotlib")
    _, run = builtin
    with_it = tmp_path / "with"
    assert rfx.plot.main([str(run.path), "--out", str(with_it)]) == 0
    assert (with_it / "model_error.png").stat().st_size > 10_000
    assert (with_it / "uncertainty.png").exists() and (with_it / "returns.png").exists()
    # A Gymnasium run given eval_inputs without eval_targets measured σ only: no error figure.
    log = tmp_path / "gym.mcap"
    x, _ = _pendulum_truth(100, seed=0)
    rfx.explore(env="Pendulum-v1", log=log, eval_inputs=x, **dict(QUICK, episodes=2))
    without = tmp_path / "without"
    assert rfx.plot.main([str(log), "--set", "eval", "--out", str(without)]) == 0
    assert sorted(p.name for p in without.glob("*.png")) == ["returns.png", "uncertainty.png"]


def test_sigma_in_the_reference_units_is_sigma_over_the_target_spread():
    r = rfx.explore(env="pendulum", seed=3, **QUICK)
    raw, paper = r.max_sigma(), r.max_sigma(normalized=True)
    assert raw.shape == paper.shape == (QUICK["episodes"],)
    assert np.all(np.isfinite(paper)) and np.all(paper > 0)
    # Each output's σ is divided by its targets' std: the two differ unless every std is 1.
    std = np.array([m["target_std"] for m in r.episodes])
    assert std.shape == (QUICK["episodes"], 3) and np.all(std > 0)
    assert not np.allclose(raw, paper)


def test_the_log_maps_the_error_beside_sigma_and_the_figure_draws_both(builtin, tmp_path):
    pytest.importorskip("matplotlib")
    _, run = builtin
    assert run.has_error_map()
    for episode in range(QUICK["episodes"]):
        x, y, sigma, _ = run.sigma_map(episode)
        ex, ey, error, _ = run.error_map(episode)
        np.testing.assert_array_equal(ex, x)
        np.testing.assert_array_equal(ey, y)
        assert error.shape == sigma.shape == (len(y), len(x)) == (41, 61)
        assert np.all(np.isfinite(error)) and np.all(error >= 0) and error.mean() > 0
        assert not np.array_equal(error, sigma)
    # The figure: σ maps on top, the error maps below, each row with its own colour bar.
    fig = rfx.plot.sigma_map(run, out=tmp_path / "maps.png")
    assert (tmp_path / "maps.png").stat().st_size > 10_000
    bars = [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bars == ["Σσ_ep", "Σ|μ − Δs|"]
    titles = [ax.get_title() for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert titles[3:] == [f"error against the truth after episode {e}" for e in (0, 1, 2)]
    # A log written before the error grid: σ alone, and the accessor says why.
    old = rfx.logs.Run(path=run.path, header=run.header, channels=dict(run.channels))
    old.channels["/sigma_map"] = [{k: v for k, v in m.items() if k != "error"}
                                  for m in run.messages("/sigma_map")]
    assert not old.has_error_map()
    with pytest.raises(KeyError, match="no error grid"):
        old.error_map(2)
    np.testing.assert_array_equal(old.sigma_map(2)[2], run.sigma_map(2)[2])
    fig = rfx.plot.sigma_map(old)
    assert [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"] == ["Σσ_ep"]
    assert len(fig.axes) == 4
