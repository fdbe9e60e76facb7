import numpy as np
import pytest

from visuomotor.learn import LolimotRegressor
from visuomotor.learn.hdvs_data import HDVSDataConfig, generate, load_dataset, save_dataset


def piecewise(X):
    return np.where(X[:, 0] > 0.0, 2.0 * X[:, 0] + X[:, 1], -X[:, 0] + 0.5 * X[:, 1] + 0.3)


def test_recovers_a_piecewise_linear_function():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (3000, 2))
    y = piecewise(X)
    Xt = rng.uniform(-1, 1, (1000, 2))
    one = LolimotRegressor(max_models=1).fit(X, y)
    many = LolimotRegressor(max_models=12).fit(X, y)
    rmse1, rmse12 = one.rmse(Xt, piecewise(Xt))[0], many.rmse(Xt, piecewise(Xt))[0]
    assert rmse12 < 0.1 * rmse1 and rmse12 < 0.05
    assert many.score(Xt, piecewise(Xt)) > 0.995
    # the first split is on the kink's axis (x0), at its middle
    lo, hi = many.trees_[0].snapshots[1][0], many.trees_[0].snapshots[1][1]
    assert np.allclose(sorted(np.unique(np.r_[lo[:, 0], hi[:, 0]])), [0.0, 0.5, 1.0])


def test_a_linear_function_needs_one_model():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(500, 3))
    y = X @ np.array([1.0, -2.0, 0.5]) + 3.0
    m = LolimotRegressor(max_models=5, rmse_target=1e-6).fit(X, y)
    assert m.n_models_ == [1] and m.rmse(X, y)[0] < 1e-6


def test_training_loss_decreases_monotonically():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (2000, 3))
    y = np.sin(3 * X[:, 0]) * X[:, 1] + X[:, 2] ** 2
    m = LolimotRegressor(max_models=15).fit(X, y)
    rmse = [h["train_rmse"] for h in m.history_[0]]
    assert len(rmse) == 15 and all(b <= a + 1e-12 for a, b in zip(rmse, rmse[1:]))


def test_multi_output_shapes_and_shared_partition():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (1500, 4))
    Y = np.stack([piecewise(X), X[:, 2] ** 2, X[:, 3]], axis=1)
    per_output = LolimotRegressor(max_models=[6, 5, 1]).fit(X, Y)
    assert per_output.n_models_ == [6, 5, 1]
    P = per_output.predict(X[:7])
    assert P.shape == (7, 3) and P.dtype == np.float64
    shared = LolimotRegressor(max_models=6, shared_partition=True).fit(X, Y)
    assert shared.n_models_ == [6] and shared.predict(X[:7]).shape == (7, 3)
    assert LolimotRegressor(max_models=3).fit(X, Y[:, 0]).predict(X[:4]).shape == (4,)
    for x in X[:5]:
        assert np.allclose(per_output.predict_one(x), per_output.predict(x[None])[0], atol=1e-12)


def test_validation_selection_and_determinism():
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (1200, 2))
    y = piecewise(X) + rng.normal(0, 0.3, 1200)  # noisy: large trees overfit
    kw = dict(max_models=25, validation_fraction=0.3, select="validation", random_state=7)
    a, b = LolimotRegressor(**kw).fit(X, y), LolimotRegressor(**kw).fit(X, y)
    hist = a.history_[0]
    best = int(np.argmin([h["validation_rmse"] for h in hist]))
    assert a.n_models_[0] == hist[best]["n_models"]
    assert np.array_equal(a.predict(X), b.predict(X))


def test_bad_input_and_clipping():
    rng = np.random.default_rng(5)
    X = rng.uniform(0, 1, (300, 2))
    y = piecewise(X)
    m = LolimotRegressor(max_models=4).fit(X, y)
    with pytest.raises(ValueError, match="finite"):
        m.predict([[np.nan, 0.5]])
    with pytest.raises(ValueError, match="2 features"):
        m.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="empty"):
        m.predict(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="2-D"):
        m.predict(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        LolimotRegressor().fit(np.full((5, 2), np.nan), np.zeros(5))
    with pytest.raises(ValueError, match="constant"):
        LolimotRegressor().fit(np.ones((5, 2)), np.zeros(5))
    with pytest.raises(ValueError, match="max_models"):
        LolimotRegressor(max_models=0).fit(X, y)
    with pytest.raises(ValueError, match="k_sigma"):
        LolimotRegressor(k_sigma=0).fit(X, y)
    with pytest.raises(RuntimeError, match="not fitted"):
        LolimotRegressor().predict(X)
    # far outside the training box the validity functions are evaluated at the clipped premise (no NaN)
    far = m.predict(np.array([[1e6, -1e6]]))
    assert np.all(np.isfinite(far))


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 1, (800, 3))
    Y = np.stack([piecewise(X), X[:, 2] ** 2], axis=1)
    m = LolimotRegressor(max_models=[5, 3], k_sigma=0.4).fit(X, Y)
    path = m.save(tmp_path / "m.npz", metadata={"purpose": "test"})
    m2 = LolimotRegressor.load(path)
    assert np.array_equal(m.predict(X), m2.predict(X))
    assert m2.n_models_ == [5, 3] and m2.metadata_ == {"purpose": "test"} and m2.k_sigma == 0.4
    bad = tmp_path / "bad.npz"
    np.savez(bad, meta=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="not a visuomotor LoLiMoT file"):
        LolimotRegressor.load(bad)


def test_hdvs_dataset_generation(tmp_path):
    cfg = HDVSDataConfig(n_samples=200, seed=3)
    d = generate(cfg)
    assert d["X_train"].shape == (140, 8) and d["y_test"].shape == (60, 6)
    again = generate(cfg)
    assert np.array_equal(d["X_train"], again["X_train"])  # seedable, deterministic
    p = save_dataset(d, tmp_path / "d.npz")
    back = load_dataset(p)
    assert np.array_equal(back["y_train"], d["y_train"]) and back["meta"]["config"]["n_samples"] == 200
    # the targets are the analytic HDVS direction of the clean inputs: zero error gives zero velocity, and the
    # direction shrinks with the error (the tenth of samples nearest the goal against the farthest tenth)
    from visuomotor.learn import hdvs_data as hd
    from visuomotor.servo import HDVS, Measurement

    P = hd.tag_points(cfg.tag_size)
    cdMo = hd.pose_from_vector(cfg.desired_cdMo)
    s_star, Z_star = hd.project_points(cdMo, P)
    at_goal = Measurement(s_star, s_star, Z_star, Z_star, cdMo, cdMo, P)
    assert np.allclose(HDVS().direction(at_goal, at_goal.image_error()), 0.0, atol=1e-12)
    e, y = np.linalg.norm(d["X_train"], axis=1), np.linalg.norm(d["y_train"], axis=1)
    near, far = np.argsort(e)[:14], np.argsort(e)[-14:]
    assert np.median(y[near]) < 0.5 * np.median(y[far])
    with pytest.raises(ValueError, match="roll_max"):
        HDVSDataConfig(roll_max=4.0)


def test_lolimot_cli_round_trip(tmp_path, capfd):
    import json

    from visuomotor.cli import main

    data, model, rep = tmp_path / "d.npz", tmp_path / "m.npz", tmp_path / "rep"
    # without --no-progress, but with stderr not a terminal: no progress-bar frames in the captured output
    assert main(["lolimot", "generate", "--out", str(data), "--samples", "600"]) == 0
    assert "\r" not in capfd.readouterr().err
    assert main(["lolimot", "fit", "--data", str(data), "--out", str(model), "--max-models", "3", "--jobs", "1",
                 "--no-progress"]) == 0
    assert main(["lolimot", "evaluate", "--data", str(data), "--model", str(model), "--out", str(rep),
                 "--no-anchors"]) == 0
    res = json.loads((rep / "lolimot.json").read_text())
    assert res["n_models"] == [3] * 6 and len(res["test_rmse"]) == 6 and res["fit_s"] > 0
    assert "test_rmse" in res["history"][0][0]  # Fig. 2.4/2.5 curves recorded
    assert (rep / "lolimot.html").is_file() and (rep / "lolimot_rmse_translational.png").is_file()
    assert len(res["analytic_noisy_rmse"]) == 6 and all(0 < x < 1 for x in res["analytic_noisy_rmse"])
    assert "<h3>With 1.0 px noise on the test inputs" in (rep / "lolimot.html").read_text()
    loaded = LolimotRegressor.load(model)
    assert loaded.metadata_["s_star"] and len(loaded.metadata_["s_star"]) == 4
    assert main(["lolimot", "generate", "--out", str(data), "--samples", "5", "--no-progress"]) == 2


def test_hdvs_nn_law_runs_refuses_other_goals_and_zeroing_removes_the_bias(tmp_path):
    from visuomotor.learn.hdvs_nn import HDVSNN, GoalMismatch
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import ScenarioError, scenario_from_dict

    cfg = HDVSDataConfig(n_samples=4000, seed=1, depth_range=(0.3, 0.6), roll_max=0.8, tilt_max=0.3)
    d = generate(cfg)
    model = LolimotRegressor(max_models=6).fit(d["X_train"], d["y_train"])
    path = model.save(tmp_path / "m.npz", metadata={"s_star": d["meta"]["s_star"]})
    base = {"camera": cfg.camera, "target": {"tag_size": 0.12}, "method": "hdvs_nn",
            "initial": {"cMo": [0.03, -0.02, 0.45, 0.05, -0.05, 0.3]}, "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]},
            "max_iterations": 1500}
    zeroed = simulate(scenario_from_dict({**base, "hdvs_nn": {"model": str(path), "zero_at_goal": True}})).summary
    raw = simulate(scenario_from_dict({**base, "hdvs_nn": {"model": str(path)}})).summary
    assert zeroed["converged"]
    assert raw["final_error"] > zeroed["final_error"]  # the raw network settles off the goal
    with pytest.raises(GoalMismatch, match="other desired features"):
        simulate(scenario_from_dict({**base, "desired": {"cdMo": [0, 0, 0.5, 0, 0, 0]},
                                     "hdvs_nn": {"model": str(path)}}))
    with pytest.raises(ScenarioError, match="hdvs_nn needs"):
        scenario_from_dict(base)
    with pytest.raises(ValueError, match="8 inputs"):
        HDVSNN(LolimotRegressor(max_models=2).fit(d["X_train"][:, :3], d["y_train"]))


def test_split_ratio_option():
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (1500, 2))
    y = np.where(X[:, 0] > 0.5, 3.0 * X[:, 0], 0.0) + X[:, 1]  # kink at x0 = 0.5 → scaled 0.75
    halves = LolimotRegressor(max_models=2).fit(X, y)
    thirds = LolimotRegressor(max_models=2, split_ratios=(0.25, 0.5, 0.75)).fit(X, y)
    assert thirds.rmse(X, y)[0] < halves.rmse(X, y)[0]  # the extra cut positions find the kink
    with pytest.raises(ValueError, match="split_ratios"):
        LolimotRegressor(split_ratios=(1.0,)).fit(X, y)


def test_premise_transform_partitions_along_an_oblique_direction(tmp_path):
    rng = np.random.default_rng(9)
    X = rng.uniform(-1, 1, (3000, 2))
    u = X[:, 0] + X[:, 1]
    y = np.abs(u)  # kink along the diagonal: axis-orthogonal splits cannot place it, one on z = x0 + x1 can
    raw = LolimotRegressor(max_models=2).fit(X, y)
    T = np.array([[1.0, 1.0]])
    diag = LolimotRegressor(max_models=2, premise_transform=T).fit(X, y)
    assert diag.rmse(X, y)[0] < 0.5 * raw.rmse(X, y)[0]
    assert np.allclose(diag.predict_one(X[3]), diag.predict(X[3:4])[0], atol=1e-12)
    back = LolimotRegressor.load(diag.save(tmp_path / "t.npz"))
    assert np.array_equal(back.premise_T_, T) and np.array_equal(back.predict(X), diag.predict(X))
    with pytest.raises(ValueError, match="premise_transform must be"):
        LolimotRegressor(premise_transform=np.ones((1, 3))).fit(X, y)
    with pytest.raises(ValueError, match="either premise_idx or premise_transform"):
        LolimotRegressor(premise_transform=T, premise_idx=[0]).fit(X, y)


def test_global_refit_is_the_least_squares_optimum_for_its_partition():
    from visuomotor.learn.lolimot import _global_wls, _log_mu, _softmax

    rng = np.random.default_rng(10)
    X = rng.uniform(-1, 1, (2500, 3))
    y = np.sin(3 * X[:, 0]) * X[:, 1] + X[:, 2] ** 2
    local = LolimotRegressor(max_models=8).fit(X, y)
    glob = LolimotRegressor(max_models=8, refit="global").fit(X, y)
    assert glob.rmse(X, y)[0] < local.rmse(X, y)[0]
    # for the final partition no parameter change lowers the training loss: the gradient vanishes
    t = glob.trees_[0]
    Z = glob._scale(glob._premise(X))
    phi = _softmax(_log_mu(Z, t.lo, t.hi, glob.k_sigma))
    X1 = np.hstack([np.ones((len(X), 1)), X])
    A = (phi[:, :, None] * X1[:, None, :]).reshape(len(X), -1)
    grad = A.T @ (A @ t.W.reshape(-1) - y)
    assert np.max(np.abs(grad)) < 1e-6 * np.max(np.abs(A.T @ y))
    assert np.allclose(_global_wls(X1, y[:, None], phi, 1e-8, chunk=97)[..., 0], t.W[..., 0], atol=1e-8)
    with pytest.raises(ValueError, match="refit"):
        LolimotRegressor(refit="all").fit(X, y)


def test_hdvs_noisy_test_copy_and_camera_premise():
    from visuomotor.features.point import point_interaction
    from visuomotor.learn.hdvs_data import camera_premise
    from visuomotor.learn.hdvs_nn import fit_hdvs_model

    d = generate(HDVSDataConfig(n_samples=600, seed=4, noise_px=0.0, test_noise_px=1.0))
    assert d["X_test_noisy"].shape == d["X_test"].shape
    dev_px = (d["X_test_noisy"] - d["X_test"]) * 554.256
    assert 0.8 < dev_px.std() < 1.2  # 1 px per coordinate
    floor = np.sqrt(np.nanmean((d["y_test_analytic_noisy"] - d["y_test"]) ** 2, axis=0))
    assert np.all(floor > 0) and np.all(np.isfinite(floor))
    clean = generate(HDVSDataConfig(n_samples=600, seed=4, noise_px=0.0, test_noise_px=0.0))
    assert np.allclose(clean["y_test_analytic_noisy"], clean["y_test"], atol=1e-6)  # no noise: the analytic law
    T = camera_premise(d["meta"]["s_star"], d["meta"]["Z_star"])
    L = point_interaction(np.array(d["meta"]["s_star"]), np.array(d["meta"]["Z_star"]))
    assert T.shape == (6, 8) and np.allclose(T @ L, np.eye(6), atol=1e-9)  # z recovers a small displacement
    m = fit_hdvs_model(d, max_models=3)
    assert m.n_models_ == [3] * 6 and m.metadata_["premise"] == "camera" and m.refit == "global"
    thesis = fit_hdvs_model(d, max_models=3, premise="errors", refit="local")
    assert thesis.premise_T_ is None
    with pytest.raises(ValueError, match="premise must be"):
        fit_hdvs_model(d, premise="pixels")
