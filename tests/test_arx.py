"""ARX model: identification of a known system, free run, normalisation, the MPC's
prediction maps, save/load, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cpbo_lite.arx import (
    CONTENT_KEY,
    ARXSettings,
    fit_arx,
    free_response_map,
    load_model,
    mae,
    predict_free_run,
    predict_one_step,
    save_model,
    valve_response_matrix,
)

N = 10
NU = 3


def known_system(seed: int = 0):
    """A stable, building-like order-10 ARX (physical units) with a constant term."""
    rng = np.random.default_rng(seed)
    poles = np.array([0.96, 0.7, 0.5, 0.3, 0.2, 0.1, -0.1, 0.05, -0.05, 0.15])
    a = -np.poly(poles)[1:]  # y(k+1) = sum_j a_j y(k-j); DC gain 1/(1 - sum a) ~ 360
    # per-lag input weights giving ~10 K per valve, ~0.5 K/K outdoor, ~1 K per 100 W/m2
    B = np.abs(rng.normal(size=(NU, N))) * np.array([[2.8e-3], [1.4e-4], [2.8e-6]])
    c = 0.036
    return a, B, c


def simulate(a, B, c, T: int, seed: int = 1, y0: float = 20.0):
    rng = np.random.default_rng(seed)
    U = np.column_stack(
        [
            (rng.random(T) < 0.5).astype(float),  # valve
            2.0 + 5.0 * rng.standard_normal(T),  # outdoor temperature, degC
            np.maximum(0.0, 300.0 * rng.standard_normal(T)),  # GHI, W/m2
        ]
    )
    y = np.empty(T)
    y[:N] = y0 + 0.1 * rng.standard_normal(N)
    for k in range(N - 1, T - 1):
        lag = slice(k - N + 1, k + 1)
        y[k + 1] = a @ y[lag][::-1] + np.sum(B * U[lag][::-1].T) + c
    return y, U


@pytest.fixture(scope="module")
def system():
    a, B, c = known_system()
    y, U = simulate(a, B, c, 1500)
    return a, B, c, y, U


def test_recovers_known_coefficients_noise_free(system):
    a, B, c, y, U = system
    model = fit_arx(y, U, ARXSettings(ridge=0.0))
    a_hat, B_hat, c_hat = model.physical()
    # noise-free data of the model class: least squares is exact up to rounding
    np.testing.assert_allclose(a_hat, a, atol=1e-6, rtol=0)
    np.testing.assert_allclose(B_hat, B, atol=1e-6, rtol=0)
    assert abs(c_hat - c) < 1e-6


def test_free_run_matches_system(system):
    a, B, c, y, U = system
    model = fit_arx(y, U, ARXSettings(ridge=0.0))
    y_hat = predict_free_run(model, y[:N], U)
    assert y_hat.shape == y.shape
    np.testing.assert_array_equal(y_hat[:N], y[:N])
    # 1500 steps of feedback through a pole at 0.97: rounding stays far below 1e-6 K
    assert np.max(np.abs(y_hat - y)) < 1e-6
    assert mae(predict_one_step(model, y, U), y[N:]) < 1e-9


def test_free_run_is_open_loop_not_one_step(system):
    """With a wrong model, free run drifts more than one-step prediction does."""
    a, B, c, y, U = system
    model = fit_arx(y[:300], U[:300], ARXSettings(ridge=1e-1))
    err_free = mae(predict_free_run(model, y[:N], U), y)
    err_one = mae(predict_one_step(model, y, U), y[N:])
    assert err_free > err_one


def test_noisy_fit_close_and_ridge_shrinks(system):
    a, B, c, y, U = system
    sigma = 0.002  # K, a sensor-resolution-sized output noise
    y_noisy = y + sigma * np.random.default_rng(5).standard_normal(y.shape)
    norms = []
    for lam in (0.0, 1e-3, 1e-1):
        model = fit_arx(y_noisy, U, ARXSettings(ridge=lam))
        norms.append(np.linalg.norm(np.concatenate([model.a, model.b.ravel()])))
    # ridge shrinks the normalised coefficient vector monotonically
    assert norms[0] > norms[1] > norms[2]
    model = fit_arx(y_noisy, U, ARXSettings(ridge=0.0))
    # one-step predictions of the noise-free output: errors of the noise's size
    assert mae(predict_one_step(model, y_noisy, U), y[N:]) < 3 * sigma
    # free run (DC gain ~360, so equation-error bias shows): still well under the spread
    assert mae(predict_free_run(model, y[:N], U), y) < 0.15 * np.std(y)


def test_ridge_selection_rule(system):
    a, B, c, y, U = system
    rng = np.random.default_rng(7)
    y_noisy = y + 0.05 * rng.standard_normal(y.shape)
    grid = (1e-8, 1e-4, 1e-2, 1.0, 100.0)
    model = fit_arx(y_noisy, U, ARXSettings(ridge_grid=grid, validation_fraction=0.3))
    sel = model.info["ridge_selection"]
    table = {float(k): v for k, v in sel["validation_mae_c"].items()}
    assert set(table) == set(grid)
    assert model.ridge == sel["chosen"] == min(table, key=table.get)
    # a crushing lambda must lose against a mild one on this well-excited system
    assert table[100.0] > table[model.ridge]
    assert model.ridge < 100.0
    # deterministic
    again = fit_arx(y_noisy, U, ARXSettings(ridge_grid=grid, validation_fraction=0.3))
    np.testing.assert_array_equal(again.a, model.a)


def test_normalisation_is_that_of_the_fit_data(system):
    """Every signal is normalised by its mean and standard deviation over the fit data."""
    _, _, _, y, U = system
    model = fit_arx(y, U)
    assert model.y_mean == y.mean() and model.y_std == y.std()
    np.testing.assert_array_equal(model.u_mean, U.mean(axis=0))
    np.testing.assert_array_equal(model.u_std, U.std(axis=0))


def test_save_load_identical_predictions(system, tmp_path):
    _, _, _, y, U = system
    t = 35 * 86400 + 900.0 * np.arange(y.shape[0])
    model = fit_arx(y, U, ARXSettings(ridge_grid=(1e-6, 1e-3)), time_s=t, info={"note": "x"})
    path = save_model(model, tmp_path / "sub" / "arx.json")
    loaded = load_model(path)
    np.testing.assert_array_equal(
        predict_free_run(loaded, y[:N], U), predict_free_run(model, y[:N], U)
    )
    assert loaded.input_names == model.input_names
    assert loaded.span == {
        "start_s": t[0],
        "end_s": t[-1],
        "n_samples": y.shape[0],
        "step_s": 900.0,
    }
    assert loaded.settings == model.settings and loaded.info["note"] == "x"
    d = json.loads(path.read_text())
    assert d["units"]["TDryBul"] == "degC" and d["n"] == N
    with pytest.raises(FileNotFoundError, match="notebooks/01"):
        load_model(tmp_path / "missing.json")
    d["format"] = "other"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match="format"):
        load_model(tmp_path / "bad.json")


def free_run_with_valve_closed(model, y_hist, u_hist, exo):
    """The reference free response: the model's recursion (:func:`predict_free_run`) from the
    last n outputs and n - 1 inputs, the valve at 0 over the horizon; y(1..N)."""
    fut = np.zeros((exo.shape[0] + 1, NU))  # the N steps and one unused padding row
    fut[:-1, 1:] = exo
    return predict_free_run(model, y_hist[-N:], np.vstack([u_hist[-(N - 1) :], fut]))[N:]


def test_prediction_maps_are_the_model(system):
    """y_free + G u equals the free run of the model with that plan, for any plan."""
    a, B, c, y, U = system
    model = fit_arx(y, U, ARXSettings(ridge=1e-6))
    k0, H = 400, 64
    rng = np.random.default_rng(3)
    plan = rng.random(H)
    y_free = free_response_map(model, H)(y[: k0 + 1], U[:k0], U[k0 : k0 + H, 1:])
    G = valve_response_matrix(model, H)
    U_sim = U[k0 - N + 1 : k0 + H + 1].copy()
    U_sim[N - 1 : N - 1 + H, 0] = plan
    y_sim = predict_free_run(model, y[k0 - N + 1 : k0 + 1], U_sim)
    np.testing.assert_allclose(y_free + G @ plan, y_sim[N:], rtol=0, atol=1e-9)
    assert np.allclose(G, np.tril(G)) and G[0, 0] == pytest.approx(model.physical()[1][0, 0])
    # Toeplitz: G[t, s] depends on t - s only
    np.testing.assert_allclose(G[10:, 10:], G[:-10, :-10], atol=1e-15)


def test_free_response_map_is_the_recursion(system):
    """The free response as one matrix product equals the ARX recursion to rounding, for
    histories, inputs and horizons of every kind (an order-10 model with poles near 1)."""
    *_, y, U = system
    model = fit_arx(y, U)
    rng = np.random.default_rng(4)
    for horizon in (1, 9, 10, 64):
        fr = free_response_map(model, horizon)
        assert fr.matrix.shape == (horizon, fr.size) and fr.exo_names == ("TDryBul", "HGloHor")
        for _ in range(20):
            k = int(rng.integers(20, 1400 - horizon))
            y_hist = y[k - 12 : k + 1] + rng.normal(0, 0.5)
            u_hist = U[k - 11 : k]
            exo = U[k : k + horizon, 1:] * rng.uniform(0.5, 1.5)
            ref = free_run_with_valve_closed(model, y_hist, u_hist, exo)
            np.testing.assert_allclose(fr(y_hist, u_hist, exo), ref, rtol=1e-12, atol=0)
    with pytest.raises(ValueError, match="horizon"):
        free_response_map(model, 0)
    with pytest.raises(ValueError, match="not an input"):
        free_response_map(model, 4, control="nope")
    with pytest.raises(ValueError, match="not an input"):
        valve_response_matrix(model, 4, control="nope")


def test_error_cases(system):
    _, _, _, y, U = system
    with pytest.raises(ValueError, match="too little data"):
        fit_arx(y[:40], U[:40])
    y_nan = y.copy()
    y_nan[17] = np.nan
    with pytest.raises(ValueError, match="NaN.*row 17"):
        fit_arx(y_nan, U)
    U_nan = U.copy()
    U_nan[5, 2] = np.inf
    with pytest.raises(ValueError, match="U contains"):
        fit_arx(y, U_nan)
    with pytest.raises(ValueError, match="same length"):
        fit_arx(y, U[:-1])
    with pytest.raises(ValueError, match=r"shape \(T, 3\)"):
        fit_arx(y, U[:, :2])
    U_const = U.copy()
    U_const[:, 1] = 3.0
    with pytest.raises(ValueError, match="TDryBul.*constant"):
        fit_arx(y, U_const)
    model = fit_arx(y, U)
    with pytest.raises(ValueError, match="y_init"):
        predict_free_run(model, y[:5], U)
    with pytest.raises(ValueError, match="finite"):
        predict_free_run(model, y_nan[10:20], U)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 0}, "n must be"),
        ({"ridge": -1.0}, "ridge must be"),
        ({"ridge_grid": ()}, "ridge_grid"),
        ({"ridge_grid": (1.0, float("nan"))}, "ridge_grid"),
        ({"validation_fraction": 1.0}, r"validation_fraction must be in \(0, 1\)"),
        ({"input_names": ("a", "a")}, "distinct"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ARXSettings(**kwargs)


def test_a_broken_model_file_is_named(tmp_path):
    p = tmp_path / "arx.json"
    p.write_text('{"format": "cpbo-lite-arx", "n": 1')
    with pytest.raises(ValueError, match=rf"ARX model file {p} is not valid JSON"):
        load_model(p)
    p.write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match=rf"{p} is not a model written by save_model"):
        load_model(p)
    with pytest.raises(IsADirectoryError, match="is a folder"):
        load_model(tmp_path)


def test_a_model_is_refused_on_another_building_than_it_was_fitted_on(system, tmp_path):
    """The model file records the FMU it was fitted on (path, sha256); loaded for a run on
    another FMU, or with no record, it is refused with both named and the remedy."""
    _, _, _, y, U = system
    ours = {"path": "data/fmu/ours.fmu", "sha256": "a" * 64, "ours": True}
    path = save_model(fit_arx(y, U, fitted_on=ours), tmp_path / "arx.json")
    assert json.loads(path.read_text())["fitted_on"] == ours
    moved = {**ours, "path": "/elsewhere/copy.fmu"}  # the same content elsewhere: the same FMU
    assert load_model(path, fitted_on=moved).fitted_on == ours
    other = {"path": "/home/user/wrapped.fmu", "sha256": "b" * 64, "ours": False}
    with pytest.raises(ValueError, match=r"was fitted on FMU data/fmu/ours.fmu \(our emulator, "
                       r"sha256 aaaaaaaaaaaa…\), not on FMU /home/user/wrapped.fmu \(sha256 "
                       r"bbbbbbbbbbbb…\), which this run uses: rerun notebook 01"):  # fmt: skip
        load_model(path, fitted_on=other)
    with pytest.raises(ValueError, match="the stand-in m:f"):
        load_model(path, fitted_on={"stand_in": "m:f"})
    old = save_model(fit_arx(y, U), tmp_path / "old.json")
    with pytest.raises(ValueError, match="does not record the building it was fitted on"):
        load_model(old, fitted_on=ours)
    assert load_model(old).fitted_on == {}  # read as such, when no check is asked for


def test_an_edited_model_is_refused_naming_the_file_and_the_remedy(system, tmp_path):
    """The model file records the sha256 of its content: one coefficient multiplied by 1.5 by
    hand, or a file that records no hash, is refused with the file and how to regenerate it;
    a file only laid out anew (indentation, key order) is the same content and is read."""
    _, _, _, y, U = system
    path = save_model(fit_arx(y, U), tmp_path / "arx.json")
    d = json.loads(path.read_text())
    (tmp_path / "relaid.json").write_text(json.dumps(dict(reversed(list(d.items())))))
    assert load_model(tmp_path / "relaid.json").a.tolist() == load_model(path).a.tolist()
    d["coefficients_normalised"]["a"][0] *= 1.5
    path.write_text(json.dumps(d, indent=2))
    with pytest.raises(ValueError, match=rf"ARX model file {path} was changed after it was "
                       r"written .* rerun notebooks/01_system_identification \(python -m "
                       r"cpbo_lite.pipeline --only 01"):  # fmt: skip
        load_model(path)
    del d[CONTENT_KEY]
    path.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=rf"{path} records no sha256 of its content"):
        load_model(path)


def test_a_model_is_written_atomically(system, tmp_path):
    """A reader never sees a half-written model file while it is rewritten, and the writes
    leave no temporary file behind."""
    import threading

    _, _, _, y, U = system
    model = fit_arx(y, U)
    path = save_model(model, tmp_path / "arx.json")
    done = threading.Event()
    bad: list[Exception] = []

    def read() -> None:
        while not done.is_set():
            try:
                json.loads(path.read_text())
            except ValueError as e:
                bad.append(e)

    reader = threading.Thread(target=read)
    reader.start()
    for _ in range(100):
        save_model(model, path)
    done.set()
    reader.join()
    assert bad == [] and [p.name for p in tmp_path.iterdir()] == ["arx.json"]
