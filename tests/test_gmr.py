"""GMR against the gmr library (to 1e-10), covariance forms, storage, bad data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from toothpbd.learning.gmr import (
    GMM,
    GMR,
    ModelError,
    conditioner,
    fit_gmm,
    fit_gmm_bic,
    fit_gmm_dirichlet,
    gmr,
    load_gmm,
    save_gmm,
)


def _data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 1, n)
    y = np.column_stack([np.sin(2 * np.pi * t), np.cos(3 * t) * t]) + rng.normal(0, 0.05, (n, 2))
    return np.column_stack([t, y])


@pytest.mark.parametrize(("inputs", "outputs"), [([0], [1, 2]), ([0, 1], [2]), ([2], [0])])
def test_mean_and_covariance_agree_with_gmr_library(inputs, outputs):
    import gmr as gmr_lib

    gmm, _ = fit_gmm(_data(), 4, seed=1)
    ref = gmr_lib.GMM(n_components=4, priors=gmm.weights, means=gmm.means,
                      covariances=gmm.covariances)
    rng = np.random.default_rng(2)
    Xq = rng.uniform(-0.2, 1.2, (50, len(inputs)))
    mean, cov = gmr(conditioner(gmm, inputs, outputs), Xq)
    # gmr returns every dimension not conditioned on, in order; pick the outputs
    rest = [d for d in range(3) if d not in inputs]
    pick = [rest.index(o) for o in outputs]
    ref_mean = ref.predict(np.array(inputs), Xq)[:, pick]
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-10)
    for n in range(len(Xq)):
        mvn = ref.condition(np.array(inputs), Xq[n]).to_mvn()
        np.testing.assert_allclose(mean[n], mvn.mean[pick], rtol=0, atol=1e-10)
        np.testing.assert_allclose(cov[n], mvn.covariance[np.ix_(pick, pick)], rtol=0,
                                   atol=1e-10)


def test_weighted_covariance_is_eq_2_15_and_not_larger():
    gmm, _ = fit_gmm(_data(), 4, seed=1)
    c = conditioner(gmm, [0], [1])
    x = np.linspace(0, 1, 101)[:, None]
    _, total = gmr(c, x, "total")
    _, weighted = gmr(c, x, "weighted")
    h = gmm.responsibilities(x, np.array([0]))
    np.testing.assert_allclose(weighted[:, 0, 0], (h**2) @ c.cond_covs[:, 0, 0], atol=1e-14)
    assert (weighted[:, 0, 0] <= total[:, 0, 0] + 1e-15).all()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(1, 5))
def test_responsibilities_sum_to_one_and_covariances_are_psd(seed, k):
    X = _data(200, seed)
    gmm, _ = fit_gmm(X, k, seed=seed, n_init=1)
    h = gmm.responsibilities(X)
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    _, cov = gmr(conditioner(gmm, [0], [1, 2]), np.linspace(-0.5, 1.5, 30)[:, None])
    assert (np.linalg.eigvalsh(cov) > -1e-12).all()


def test_log_pdf_matches_sklearn():
    from sklearn.mixture import GaussianMixture

    X = _data()
    est = GaussianMixture(3, random_state=0).fit(X)
    gmm = GMM(est.weights_, est.means_, est.covariances_)
    np.testing.assert_allclose(gmm.log_pdf(X), est.score_samples(X), atol=1e-9)


def test_estimator_recovers_a_known_function():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, 2000)
    y = 2.0 * x - 1.0 + rng.normal(0, 0.1, len(x))
    model = GMR(2, seed=0).fit(x, y)
    xq = np.linspace(0.1, 0.9, 9)
    mean, var = model.predict(xq, return_cov=True)
    np.testing.assert_allclose(mean, 2.0 * xq - 1.0, atol=0.02)
    np.testing.assert_allclose(var, 0.01, rtol=0.2)


def test_k_by_bic_and_dirichlet_prefer_the_true_number_of_clusters():
    rng = np.random.default_rng(4)
    centres = np.array([[0, 0], [5, 5], [0, 6]])
    X = np.vstack([c + rng.normal(0, 0.5, (300, 2)) for c in centres])
    _, _, table = fit_gmm_bic(X, [1, 2, 3, 4, 5, 6], seed=0)
    assert min(table, key=table.get) == 3
    dp, _ = fit_gmm_dirichlet(X, 8, seed=0, weight_concentration_prior=0.01, min_weight=0.02)
    assert dp.n_components == 3


def test_round_trip_without_pickle(tmp_path):
    gmm, info = fit_gmm(_data(), 3, seed=0)
    save_gmm(gmm, tmp_path / "m", {"fit": info.as_dict()})
    back, meta = load_gmm(tmp_path / "m")
    for a, b in zip(gmm.to_arrays().values(), back.to_arrays().values(), strict=True):
        np.testing.assert_array_equal(a, b)
    assert meta["kind"] == "gmm" and meta["fit"]["n_samples"] == 600
    with np.load(tmp_path / "m.npz", allow_pickle=False) as data:
        assert all(data[k].dtype == np.float64 for k in data.files)


@pytest.mark.parametrize(("data", "k", "match"), [
    (np.ones((100, 2)), 2, "constant"),
    (np.column_stack([np.arange(5.0), np.arange(5.0) ** 2]), 3, "fewer than components"),
    (np.column_stack([np.arange(8.0), np.arange(8.0) ** 2]), 8, "need more than"),
    (np.array([[0.0, 1.0], [np.nan, 2.0]] * 20), 2, "NaN"),
])
def test_bad_data_is_rejected_with_the_model_named(data, k, match):
    with pytest.raises(ModelError, match=match) as info:
        fit_gmm(data, k, seed=0, name="policy/lingual")
    assert "policy/lingual" in str(info.value)


def test_non_converged_em_is_reported_not_raised():
    _, info = fit_gmm(_data(), 6, seed=0, max_iter=2, n_init=1)
    assert info.converged is False
