"""Gaussian mixture models and Gaussian Mixture Regression (Sec 2-3-2, App C-2).

Fitting is scikit-learn's EM (:class:`sklearn.mixture.GaussianMixture`, k-means
initialisation, ``reg_covar``, ``n_init``, a passed-in seed), optionally with
the number of components chosen by BIC or by a Dirichlet-process prior
(:class:`sklearn.mixture.BayesianGaussianMixture`). Regression is written here,
vectorised over all queries and looping only over components.

GMR for inputs ``x`` (indices ``i``) and outputs ``y`` (indices ``o``):

    h_k(x) = π_k N(x; μ_k,i, Σ_k,ii) / Σ_j π_j N(x; μ_j,i, Σ_j,ii)      Eq (2-16)
    m_k(x) = μ_k,o + Σ_k,oi Σ_k,ii⁻¹ (x − μ_k,i)                          Eq (2-12)
    S_k    = Σ_k,oo − Σ_k,oi Σ_k,ii⁻¹ Σ_k,io                              Eq (2-13)
    E[y|x] = Σ_k h_k m_k                                                  Eq (2-14)

and for the covariance two forms:

- ``"total"`` (default): the covariance of the mixture ``p(y|x)`` itself, by
  the law of total covariance, ``Σ_k h_k (S_k + m_k m_kᵀ) − E[y|x] E[y|x]ᵀ``.
  It is what the demonstrations' spread around the GMR mean is, including the
  spread between components where they overlap; the ``gmr`` library's
  ``condition(...).to_mvn()`` computes the same.
- ``"weighted"``: Eq (2-15), ``Σ_k h_k² S_k``: the variance of a weighted
  average of independent component estimates. It ignores the distance between
  the component means and, with h_k² < h_k, is smaller wherever components
  overlap.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.special import logsumexp

from toothpbd.errors import ToothpbdError
from toothpbd.io import atomic_path, write_json

LOG_2PI = float(np.log(2.0 * np.pi))


class ModelError(ToothpbdError, ValueError):
    """A model that cannot be fitted to the data given, or a malformed model file."""


@dataclass(frozen=True)
class GMM:
    """A Gaussian mixture: weights (K,), means (K, D), covariances (K, D, D)."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    @property
    def n_components(self) -> int:
        return len(self.weights)

    @property
    def n_dims(self) -> int:
        return self.means.shape[1]

    def component_log_pdf(self, X: np.ndarray, dims: np.ndarray | None = None) -> np.ndarray:
        """log N(x; μ_k, Σ_k) over ``dims`` for every sample and component, shape (n, K)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        d = np.arange(self.n_dims) if dims is None else np.asarray(dims)
        out = np.empty((X.shape[0], self.n_components))
        for k in range(self.n_components):
            cov = self.covariances[k][np.ix_(d, d)]
            L = np.linalg.cholesky(cov)
            z = solve_triangular(L, (X - self.means[k, d]).T, lower=True)
            out[:, k] = (-0.5 * np.sum(z * z, axis=0) - np.sum(np.log(np.diag(L)))
                         - 0.5 * len(d) * LOG_2PI)
        return out

    def log_pdf(self, X: np.ndarray) -> np.ndarray:
        """log p(x), shape (n,)."""
        return logsumexp(self.component_log_pdf(X) + np.log(self.weights), axis=1)

    def responsibilities(self, X: np.ndarray, dims: np.ndarray | None = None) -> np.ndarray:
        """Posterior probability of each component, shape (n, K); rows sum to 1."""
        lp = self.component_log_pdf(X, dims) + np.log(self.weights)
        return np.exp(lp - logsumexp(lp, axis=1, keepdims=True))

    # ---------------------------------------------------------------- storage

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights, "means": self.means, "covariances": self.covariances}

    @classmethod
    def from_arrays(cls, weights, means, covariances, source: str = "model") -> GMM:
        w = np.asarray(weights, dtype=np.float64)
        m = np.asarray(means, dtype=np.float64)
        c = np.asarray(covariances, dtype=np.float64)
        K = len(w)
        if m.ndim != 2 or m.shape[0] != K or c.shape != (K, m.shape[1], m.shape[1]):
            raise ModelError(f"{source}: inconsistent shapes weights {w.shape}, means {m.shape}, "
                             f"covariances {c.shape}")
        if not (np.isfinite(w).all() and np.isfinite(m).all() and np.isfinite(c).all()):
            raise ModelError(f"{source}: non-finite parameters")
        if abs(w.sum() - 1.0) > 1e-8 or (w < 0).any():
            raise ModelError(f"{source}: weights must be non-negative and sum to 1")
        return cls(w, m, c)


def save_model(arrays: dict[str, np.ndarray], meta: dict, path: str | Path) -> Path:
    """Save a model as ``<path>.npz`` (plain arrays, no pickle) + ``<path>.json`` (metadata)."""
    path = Path(path)
    with atomic_path(path.with_suffix(".npz")) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()})
    write_json(meta, path.with_suffix(".json"))
    return path


def load_model(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Load arrays and metadata saved by :func:`save_model`; never unpickles."""
    path = Path(path)
    try:
        with np.load(path.with_suffix(".npz"), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError) as exc:
        raise ModelError(f"{path}: cannot load model: {exc}") from exc
    return arrays, meta


def save_gmm(gmm: GMM, path: str | Path, meta: dict | None = None) -> Path:
    return save_model(gmm.to_arrays(), {"kind": "gmm", **(meta or {})}, path)


def load_gmm(path: str | Path) -> tuple[GMM, dict]:
    arrays, meta = load_model(path)
    try:
        gmm = GMM.from_arrays(arrays["weights"], arrays["means"], arrays["covariances"],
                              str(path))
    except KeyError as exc:
        raise ModelError(f"{path}: missing array {exc}") from exc
    return gmm, meta


# --------------------------------------------------------------------- fitting


@dataclass(frozen=True)
class FitInfo:
    """How EM went: convergence, iterations, log-likelihood and BIC on the training data."""

    converged: bool
    n_iter: int
    log_likelihood: float
    bic: float
    n_samples: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _check_data(X: np.ndarray, n_components: int, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ModelError(f"{name}: data must be 2-D (samples × dimensions), got shape {X.shape}")
    n, d = X.shape
    if not np.isfinite(X).all():
        bad = np.argwhere(~np.isfinite(X))[0]
        raise ModelError(f"{name}: data has NaN or inf (first at row {bad[0]}, column {bad[1]})")
    if n_components >= n:
        raise ModelError(f"{name}: K={n_components} components need more than {n} samples")
    if n < n_components * d:
        raise ModelError(f"{name}: {n} samples are fewer than components × dimensions = "
                         f"{n_components} × {d}")
    const = np.flatnonzero(np.ptp(X, axis=0) == 0)
    if len(const):
        raise ModelError(f"{name}: column {int(const[0])} is constant ({X[0, const[0]]:g})")
    return X


def _bic(log_likelihood_total: float, K: int, d: int, n: int) -> float:
    params = (K - 1) + K * d + K * d * (d + 1) / 2
    return -2.0 * log_likelihood_total + params * np.log(n)


def fit_gmm(X: np.ndarray, n_components: int, seed: int, *, reg_covar: float = 1e-6,
            n_init: int = 3, max_iter: int = 300, tol: float = 1e-4,
            name: str = "gmm") -> tuple[GMM, FitInfo]:
    """EM fit of a full-covariance GMM with scikit-learn (k-means initialisation).

    EM that does not converge is returned with ``converged=False`` (the stage
    records it), not raised; scikit-learn's warning is captured.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    X = _check_data(X, n_components, name)
    est = GaussianMixture(n_components=n_components, covariance_type="full",
                          reg_covar=reg_covar, n_init=n_init, max_iter=max_iter, tol=tol,
                          init_params="kmeans", random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        est.fit(X)
    gmm = GMM(est.weights_.copy(), est.means_.copy(), est.covariances_.copy())
    ll = float(gmm.log_pdf(X).sum())
    info = FitInfo(bool(est.converged_), int(est.n_iter_), ll,
                   _bic(ll, n_components, X.shape[1], X.shape[0]), X.shape[0])
    return gmm, info


def fit_gmm_bic(X: np.ndarray, candidates: list[int], seed: int, **kw
                ) -> tuple[GMM, FitInfo, dict[int, float]]:
    """The GMM with the lowest BIC among ``candidates`` numbers of components."""
    results = {}
    for k in candidates:
        try:
            results[k] = fit_gmm(X, k, seed, **kw)
        except ModelError:
            continue
    if not results:
        raise ModelError(f"{kw.get('name', 'gmm')}: no candidate K in {candidates} fits "
                         f"{len(X)} samples")
    best = min(results, key=lambda k: results[k][1].bic)
    return results[best][0], results[best][1], {k: r[1].bic for k, r in results.items()}


def fit_gmm_dirichlet(X: np.ndarray, max_components: int, seed: int, *,
                      weight_concentration_prior: float | None = None,
                      min_weight: float = 1e-3, reg_covar: float = 1e-6, n_init: int = 1,
                      max_iter: int = 1000, name: str = "gmm") -> tuple[GMM, FitInfo]:
    """Variational GMM with a Dirichlet-process prior; components below ``min_weight`` dropped."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import BayesianGaussianMixture

    X = _check_data(X, max_components, name)
    est = BayesianGaussianMixture(
        n_components=max_components, covariance_type="full",
        weight_concentration_prior_type="dirichlet_process",
        weight_concentration_prior=weight_concentration_prior, reg_covar=reg_covar,
        n_init=n_init, max_iter=max_iter, init_params="kmeans", random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        est.fit(X)
    keep = est.weights_ >= min_weight
    w = est.weights_[keep] / est.weights_[keep].sum()
    gmm = GMM(w, est.means_[keep].copy(), est.covariances_[keep].copy())
    ll = float(gmm.log_pdf(X).sum())
    info = FitInfo(bool(est.converged_), int(est.n_iter_), ll,
                   _bic(ll, int(keep.sum()), X.shape[1], X.shape[0]), X.shape[0])
    return gmm, info


# ------------------------------------------------------------------ regression


@dataclass(frozen=True)
class Conditioner:
    """Per-component quantities of GMR for one split of input and output dimensions."""

    gmm: GMM
    inputs: np.ndarray
    outputs: np.ndarray
    gains: np.ndarray          # (K, d_out, d_in): Σ_oi Σ_ii⁻¹
    cond_covs: np.ndarray      # (K, d_out, d_out): Eq (2-13)
    chol_in: np.ndarray        # (K, d_in, d_in): Cholesky factors of Σ_ii
    log_norm: np.ndarray       # (K,): log π_k − log det L_k − d_in/2 log 2π


def conditioner(gmm: GMM, inputs, outputs) -> Conditioner:
    """Precompute the regression matrices of Eq (2-12)/(2-13) for every component."""
    i = np.atleast_1d(np.asarray(inputs, dtype=np.int64))
    o = np.atleast_1d(np.asarray(outputs, dtype=np.int64))
    if len(set(i) & set(o)):
        raise ModelError(f"input {i.tolist()} and output {o.tolist()} dimensions overlap")
    K = gmm.n_components
    gains = np.empty((K, len(o), len(i)))
    covs = np.empty((K, len(o), len(o)))
    chols = np.empty((K, len(i), len(i)))
    log_norm = np.empty(K)
    for k in range(K):
        S = gmm.covariances[k]
        Sii = S[np.ix_(i, i)]
        Soi = S[np.ix_(o, i)]
        c = cho_factor(Sii, lower=True)
        A = cho_solve(c, Soi.T).T
        gains[k] = A
        covs[k] = S[np.ix_(o, o)] - A @ Soi.T
        L = np.linalg.cholesky(Sii)
        chols[k] = L
        log_norm[k] = (np.log(gmm.weights[k]) - np.sum(np.log(np.diag(L)))
                       - 0.5 * len(i) * LOG_2PI)
    return Conditioner(gmm, i, o, gains, covs, chols, log_norm)


def gmr(cond: Conditioner, X_in: np.ndarray, covariance: str | None = "total"
        ) -> tuple[np.ndarray, np.ndarray | None]:
    """GMR mean (n, d_out) and, unless ``covariance`` is None, covariance (n, d_out, d_out).

    ``covariance``: ``"total"`` (law of total covariance, default) or
    ``"weighted"`` (Eq (2-15)); see the module notes. Vectorised over the
    queries; the loop runs over the components only.
    """
    if covariance not in ("total", "weighted", None):
        raise ValueError(f"covariance must be 'total', 'weighted' or None, got {covariance!r}")
    g = cond.gmm
    X = np.asarray(X_in, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None] if len(cond.inputs) == 1 else X[None, :]
    n, K = X.shape[0], g.n_components
    d_out = len(cond.outputs)
    # component-major layout, (K, d, n): every array operation runs over the queries
    diff = X.T[None, :, :] - g.means[:, cond.inputs][:, :, None]    # (K, d_in, n)
    if diff.shape[1] == 1:
        z2 = (diff[:, 0, :] / cond.chol_in[:, 0, :1]) ** 2
    else:
        z2 = np.empty((K, n))
        for k in range(K):
            z = solve_triangular(cond.chol_in[k], diff[k], lower=True)
            z2[k] = np.sum(z * z, axis=0)
    logp = cond.log_norm[:, None] - 0.5 * z2
    logp -= logp.max(axis=0)
    h = np.exp(logp)
    h /= h.sum(axis=0)                                              # Eq (2-16)
    # m_k(x) for all components, (K, d_out, n): Eq (2-12)
    M = g.means[:, cond.outputs][:, :, None] + np.matmul(cond.gains, diff)
    mean_t = (h[:, None, :] * M).sum(axis=0)                        # Eq (2-14), (d_out, n)
    mean = mean_t.T
    if covariance is None:
        return mean, None
    cov = np.empty((n, d_out, d_out))
    w = h if covariance == "total" else h * h
    for a in range(d_out):
        for b in range(a, d_out):
            c = cond.cond_covs[:, a, b] @ w
            if covariance == "total":
                c = c + (h * M[:, a] * M[:, b]).sum(axis=0) - mean_t[a] * mean_t[b]
            cov[:, a, b] = c
            cov[:, b, a] = c
    return mean, cov


class GMR:
    """An estimator: a GMM on [X, Y] and GMR of Y on X.

    Parameters
    ----------
    n_components : int or "bic" or "dirichlet"
        Fixed K, K chosen by BIC among ``k_candidates``, or a Dirichlet-process
        prior with at most ``max(k_candidates)`` components.
    seed : int
    covariance : "total" or "weighted"
    """

    def __init__(self, n_components: int | str = 4, seed: int = 0, *, reg_covar: float = 1e-6,
                 n_init: int = 3, k_candidates: tuple[int, ...] = tuple(range(2, 13)),
                 covariance: str = "total", name: str = "gmr") -> None:
        self.n_components = n_components
        self.seed = seed
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.k_candidates = k_candidates
        self.covariance = covariance
        self.name = name

    def fit(self, X: np.ndarray, Y: np.ndarray) -> GMR:
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        X2 = X[:, None] if X.ndim == 1 else X
        Y2 = Y[:, None] if Y.ndim == 1 else Y
        data = np.column_stack([X2, Y2])
        kw = {"reg_covar": self.reg_covar, "name": self.name}
        if self.n_components == "bic":
            self.gmm_, self.info_, self.bic_table_ = fit_gmm_bic(
                data, list(self.k_candidates), self.seed, n_init=self.n_init, **kw)
        elif self.n_components == "dirichlet":
            self.gmm_, self.info_ = fit_gmm_dirichlet(data, max(self.k_candidates), self.seed,
                                                      **kw)
        else:
            self.gmm_, self.info_ = fit_gmm(data, int(self.n_components), self.seed,
                                            n_init=self.n_init, **kw)
        d_in = X2.shape[1]
        self.cond_ = conditioner(self.gmm_, np.arange(d_in),
                                 np.arange(d_in, d_in + Y2.shape[1]))
        self._y_1d = Y.ndim == 1
        return self

    def predict(self, X: np.ndarray, return_cov: bool = False):
        mean, cov = gmr(self.cond_, X, self.covariance if return_cov else None)
        if self._y_1d:
            mean = mean[:, 0]
            cov = None if cov is None else cov[:, 0, 0]
        return (mean, cov) if return_cov else mean
