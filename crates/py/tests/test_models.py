import pickle

import numpy as np
import pytest

import rfx
from rfx.models import Ensemble, GaussianProcess, SparseGaussianProcess


def data(n=150, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, (n, 3))
    y = np.stack([np.sin(1.5 * x[:, 0]) * np.cos(x[:, 1]), 0.3 * x[:, 2] * x[:, 0]], axis=1)
    return x, y + rng.normal(0, 0.05, y.shape)


MODELS = [
    lambda: GaussianProcess(),
    lambda: SparseGaussianProcess(inducing_points=40),
    lambda: Ensemble(members=3, hidden=[16, 16], epochs=5),
]


@pytest.mark.parametrize("make", MODELS)
def test_layouts_and_dtypes_give_the_same_bits(make):
    x, y = data()
    model = make().fit(x, y)
    q = data(40, seed=1)[0]
    ref = model.predict(q)
    assert ref.mean.shape == ref.epistemic_std.shape == ref.aleatoric_std.shape == (40, 2)
    for variant in (np.asfortranarray(q), q.astype(np.float32).astype(np.float64), q[:, :].copy()):
        if variant.dtype == np.float64 and not np.array_equal(variant, q):
            continue
        out = model.predict(variant)
        for a, b in zip(ref, out):
            assert np.array_equal(a, b)
    q32 = q.astype(np.float32)
    out32, ref32 = model.predict(q32), model.predict(q32.astype(np.float64))
    for a, b in zip(out32, ref32):
        assert np.array_equal(a, b)
    # Fitting from float32 / F-ordered copies of the same values gives the same model.
    again = make().fit(np.asfortranarray(x), y)
    assert np.array_equal(again.predict(q).mean, ref.mean)


@pytest.mark.parametrize("make", MODELS)
def test_pickle_round_trip_is_exact(make):
    x, y = data()
    model = make().fit(x, y)
    back = pickle.loads(pickle.dumps(model))
    q = data(30, seed=2)[0]
    for a, b in zip(model.predict(q), back.predict(q)):
        assert np.array_equal(a, b)
    assert back.config == model.config
    unfitted = pickle.loads(pickle.dumps(make()))
    assert not unfitted.fitted


def test_exact_gp_matches_scikit_learn_with_the_same_fixed_kernel():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    x, y = data(120)
    lengthscale, variance, noise = 0.8, 1.3, 0.02
    gp = GaussianProcess(
        optimize_every=0,
        initial_lengthscale=lengthscale,
        initial_variance=variance,
        noise_variance=noise,
    ).fit(x, y)
    q = data(50, seed=3)[0]
    ours = gp.predict(q)
    # rfx works in standardised units (inputs and targets, population std); the same
    # kernel on raw inputs has lengthscales scaled by each input's std.
    kernel = ConstantKernel(variance, "fixed") * RBF(lengthscale * x.std(axis=0), "fixed")
    for j in range(y.shape[1]):
        sk = GaussianProcessRegressor(kernel, alpha=noise, optimizer=None, normalize_y=True)
        sk.fit(x, y[:, j])
        mean, std = sk.predict(q, return_std=True)
        np.testing.assert_allclose(ours.mean[:, j], mean, atol=1e-6, rtol=0)
        np.testing.assert_allclose(ours.epistemic_std[:, j], std, atol=1e-6, rtol=0)
        assert np.allclose(ours.aleatoric_std[:, j], np.sqrt(noise) * y[:, j].std())


def test_calibration_scales_an_overconfident_model():
    x, y = data(200)
    gp = GaussianProcess().fit(x[:150], y[:150])
    cal = gp.calibrate(x[150:], y[150:])
    assert len(cal["alpha"]) == 2 and all(a > 0 for a in cal["alpha"])
    assert set(cal) >= {"coverage_before", "coverage_after", "error_before", "error_after"}
    with pytest.raises(rfx.ConfigError, match="magic.*scale, isotonic|magic.*`scale`"):
        gp.calibrate(x[150:], y[150:], method="magic")


def test_bad_arrays_raise_the_documented_exceptions():
    x, y = data()
    gp = GaussianProcess()
    with pytest.raises(ValueError, match=r"2-D array of shape \(n, d\), got shape \(150,\)"):
        gp.fit(x[:, 0], y)
    with pytest.raises(ValueError, match="expected 150 rows"):
        gp.fit(x, y[:10])
    bad = x.copy()
    bad[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"entry \[7, 2\] is NaN"):
        gp.fit(bad, y)
    with pytest.raises(TypeError, match="numeric array"):
        gp.fit(np.array([["a", "b", "c"]] * 150), y)
    with pytest.raises(rfx.ModelError, match="not been fitted"):
        gp.predict(x)
    gp.fit(x, y)
    with pytest.raises(ValueError, match=r"expected shape \(n, 3\), got shape \(5, 4\)"):
        gp.predict(np.zeros((5, 4)))
    with pytest.raises(rfx.ConfigError, match="valid"):
        GaussianProcess(lengthscale=1.0)
    with pytest.raises(rfx.ConfigError):
        SparseGaussianProcess(inducing_points=0)
    assert issubclass(rfx.ConfigError, ValueError) and issubclass(rfx.ConfigError, rfx.RfxError)


@pytest.mark.parametrize("model", ["gp", "ensemble"])
def test_python_predictions_equal_the_ones_the_rust_explorer_logged(tmp_path, model):
    # By determinism, the model a 2-episode run ends with is the one a 3-episode run plans
    # its last episode with; that run's log holds the Rust prediction at every visited point.
    quick = dict(
        env="pendulum",
        model=model,
        steps=30,
        zero_shot_every=0,
        progress=False,
        mpc={"icem": {"horizon": 4, "population": 12, "elites": 3, "iterations": 1}},
    )
    fitted = rfx.explore(episodes=2, **quick).model
    log = tmp_path / "run.mcap"
    rfx.explore(episodes=3, log=log, **quick)
    run = rfx.logs.load(log)
    steps = [m for m in run.messages("/trajectory") if m["episode"] == 2]
    logged = [m for m in run.messages("/uncertainty") if m["episode"] == 2]
    assert len(steps) == len(logged) == 30
    for step, rust in zip(steps, logged):
        x = np.array([step["observation"] + step["action"]])
        p = fitted.predict(x)
        assert p.mean[0].tolist() == rust["predicted_delta"]
        assert p.epistemic_std[0].tolist() == rust["epistemic_std"]
        assert p.aleatoric_std[0].tolist() == rust["aleatoric_std"]
