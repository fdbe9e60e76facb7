r"""LoLiMoT — Local Linear Model Tree (Nelles), a neuro-fuzzy regressor (thesis §2.3.3, eqs. 2.27–2.30).

Model (thesis eqs. 2.27–2.29 with the denominator typo of deviation A18 corrected):

.. math::
    \hat y(x) = \sum_{i=1}^{M} Φ_i(z)\,(w_{i0} + w_i^\top x),\qquad
    Φ_i(z) = \frac{μ_i(z)}{\sum_k μ_k(z)},\qquad
    μ_i(z) = \exp\Big(-\tfrac12 \sum_j \frac{(z_j - c_{ij})^2}{σ_{ij}^2}\Big)

``x`` are the consequent inputs (regressors of the local linear models), ``z`` the premise inputs (those the
input space is partitioned on); by default both are all inputs. ``premise_transform`` (a fixed ``(q, d)`` matrix
``T``) partitions on ``z = T x`` instead: a linear change of the coordinates the axis-orthogonal splits act on
(Nelles' premise/consequent separation; the HDVS network uses the camera displacement ``L(s*)⁺ e``). Each local
model owns an axis-aligned rectangle of the (scaled) premise space with centre ``c`` and ``σ = k_σ·width``
(``k_σ = 1/3``).

Training (greedy, axis-orthogonal; :meth:`LolimotRegressor.fit`):

1. premise inputs scaled to the unit cube of the training data; one global linear model;
2. the *worst* local model ``l = argmax_i Σ_n Φ_i(z_n) e_n²`` (``e`` the network's residual);
3. every split of ``l`` in half along each premise dimension is tried: the two children are fitted by local
   weighted least squares (``√Φ``-weighted rows, ridge ``λ·tr(XᵀQX)/(p+1)`` not penalising the offset), all
   validities are renormalised, the other models keep their parameters; children with fewer than
   ``min_eff_samples`` effective samples (``Σ Φ``) are inadmissible;
4. the split with the smallest global loss is kept; with ``refit="global"`` all local models are then
   re-estimated jointly (one least-squares problem in all ``M(p+1)`` parameters, Nelles' global estimation;
   ``"local"``, the default, keeps the parameters of the other models); repeat until ``max_models`` or the
   training RMSE target;
5. optionally the number of models minimising the validation RMSE is selected afterwards (the curves of thesis
   Figs. 2.4–2.5 are kept in :attr:`LolimotRegressor.history_`).

Numerics: validities are computed in log space with a per-sample log-sum-exp (no underflow in 8-D, no 0/0 far
from the data), ``σ`` has a floor, and :meth:`predict` clips inputs to the training box (documented
extrapolation: the boundary models' linear laws are evaluated at the clipped premise but the unclipped
consequent inputs, i.e. linear extrapolation along the box faces).

Multi-output targets get one tree per output (the thesis' six networks, default) or one shared partition with
vector-valued local models (``shared_partition=True``). The fitted model is saved to a documented ``.npz``
file (:meth:`save` / :meth:`load`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]
FORMAT_VERSION = 2  # 2 adds premise_transform and refit; version-1 files still load
_SIGMA_FLOOR = 1e-9


@dataclass
class _Tree:
    """One partition: rectangles in the unit cube of the premise space and the local linear models."""

    lo: FloatArray  # (M, q) lower corners (scaled premise space)
    hi: FloatArray  # (M, q) upper corners
    W: FloatArray  # (M, p+1, k) local model parameters [offset; slopes] for k outputs
    history: list[dict[str, float]] = field(default_factory=list)
    snapshots: list[tuple[FloatArray, FloatArray, FloatArray]] = field(default_factory=list)

    @property
    def n_models(self) -> int:
        return int(self.lo.shape[0])


def _log_mu(Z: FloatArray, lo: FloatArray, hi: FloatArray, k_sigma: float) -> FloatArray:
    """``log μ_i(z_n)`` for all samples and rectangles → ``(N, M)``."""
    c = 0.5 * (lo + hi)
    s = np.maximum(k_sigma * (hi - lo), _SIGMA_FLOOR)
    d = (Z[:, None, :] - c[None, :, :]) / s[None, :, :]
    return -0.5 * np.einsum("nmj,nmj->nm", d, d)


def _softmax(logits: FloatArray) -> FloatArray:
    m = logits.max(axis=1, keepdims=True)
    e = np.exp(logits - m)
    return e / e.sum(axis=1, keepdims=True)


def _wls(X1: FloatArray, Y: FloatArray, phi: FloatArray, ridge: float) -> FloatArray:
    """Local weighted least squares ``(X1ᵀQX1 + λD)⁻¹ X1ᵀQY`` with ``Q = diag(φ)``, offset not penalised."""
    Xw = X1 * phi[:, None]
    A = X1.T @ Xw
    lam = ridge * float(np.trace(A)) / A.shape[0]
    D = np.eye(A.shape[0])
    D[0, 0] = 0.0
    A = A + lam * D + 1e-12 * np.eye(A.shape[0])
    return np.linalg.solve(A, Xw.T @ Y)


def _global_wls(X1: FloatArray, Y: FloatArray, phi: FloatArray, ridge: float, chunk: int = 8192) -> FloatArray:
    """All local models at once: ``min Σ_n (y_n − Σ_i Φ_i(z_n) x1_nᵀ w_i)² + λ Σ_i ‖slopes_i‖²`` → ``(M, p+1, k)``.

    The normal equations are accumulated over row chunks, so memory stays ``O(chunk·M·(p+1))``.
    """
    n, p1 = X1.shape
    m = phi.shape[1]
    G = np.zeros((m * p1, m * p1))
    b = np.zeros((m * p1, Y.shape[1]))
    for a in range(0, n, chunk):
        A = (phi[a:a + chunk, :, None] * X1[a:a + chunk, None, :]).reshape(-1, m * p1)
        G += A.T @ A
        b += A.T @ Y[a:a + chunk]
    lam = ridge * float(np.trace(G)) / G.shape[0]
    D = np.tile(np.r_[0.0, np.ones(p1 - 1)], m)
    G[np.diag_indices_from(G)] += lam * D + 1e-12 * max(float(np.trace(G)) / G.shape[0], 1.0)
    try:
        W = np.linalg.solve(G, b)
    except np.linalg.LinAlgError:
        W = np.linalg.lstsq(G, b, rcond=None)[0]
    return W.reshape(m, p1, Y.shape[1])


class LolimotRegressor:
    """Scikit-learn-style LoLiMoT regressor.

    Args:
        max_models: maximum number of local linear models per tree (≥ 1).
        k_sigma: validity width as a fraction of the rectangle width (Nelles' 1/3).
        rmse_target: stop a tree once its training RMSE is at or below this value (``None``: off).
        ridge: relative ridge regularisation of the local least squares.
        min_eff_samples: minimum ``Σ Φ`` of a child for a split to be admissible (default ``2(p+1)``).
        validation_fraction: share of the training data held out to select the number of models (0: none).
        select: ``"validation"`` keeps the number of models with the lowest validation RMSE, ``"last"`` keeps all.
        shared_partition: one partition for all outputs instead of one tree per output.
        premise_idx: input columns for the partition.
        consequent_idx: input columns for the local linear models.
        premise_transform: ``(q, d)`` matrix ``T``; the partition acts on ``z = T x`` (all ``d`` inputs) instead
            of on input columns (exclusive with ``premise_idx``). Stored with the model.
        refit: ``"local"`` (Nelles: only the two new models are estimated after a split) or ``"global"``
            (after every adopted split all local models are re-estimated jointly; better fit for the same
            partition, at ``O(N·M²(p+1)²)`` per split).
        random_state: seed of the validation split (training itself is deterministic).
        n_jobs: processes growing the per-output trees in parallel (1: in this process).
        split_ratios: where a rectangle may be cut along a dimension, as fractions of its width (Nelles: halves;
            e.g. ``(0.25, 0.5, 0.75)`` tries three cuts, the "split-ratio optimisation" variant).
    """

    def __init__(
        self,
        max_models: int | Sequence[int] = 10,
        k_sigma: float = 1.0 / 3.0,
        rmse_target: float | None = None,
        ridge: float = 1e-8,
        min_eff_samples: float | None = None,
        validation_fraction: float = 0.0,
        select: str = "last",
        shared_partition: bool = False,
        premise_idx: Sequence[int] | None = None,
        consequent_idx: Sequence[int] | None = None,
        random_state: int = 0,
        n_jobs: int = 1,
        split_ratios: Sequence[float] = (0.5,),
        premise_transform: ArrayLike | None = None,
        refit: str = "local",
    ) -> None:
        self.max_models = max_models
        self.k_sigma = k_sigma
        self.rmse_target = rmse_target
        self.ridge = ridge
        self.min_eff_samples = min_eff_samples
        self.validation_fraction = validation_fraction
        self.select = select
        self.shared_partition = shared_partition
        self.premise_idx = premise_idx
        self.consequent_idx = consequent_idx
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.split_ratios = split_ratios
        self.premise_transform = premise_transform
        self.refit = refit

    # ------------------------------------------------------------------------------------------ checks
    def _check_params(self, n_outputs: int) -> list[int]:
        mm = [self.max_models] * n_outputs if np.isscalar(self.max_models) else list(self.max_models)  # type: ignore[arg-type]
        if len(mm) != n_outputs or any(int(m) != m or m < 1 or m > 10_000 for m in mm):
            raise ValueError(f"max_models must be an integer in [1, 10000] or one per output ({n_outputs}), got {self.max_models}")
        if not 0.01 <= self.k_sigma <= 10.0:
            raise ValueError(f"k_sigma must be within [0.01, 10], got {self.k_sigma}")
        if self.rmse_target is not None and not self.rmse_target >= 0.0:
            raise ValueError(f"rmse_target must be ≥ 0 or None, got {self.rmse_target}")
        if len(self.split_ratios) == 0 or not all(0.05 <= r <= 0.95 for r in self.split_ratios):
            raise ValueError(f"split_ratios must be fractions within [0.05, 0.95], got {self.split_ratios}")
        if not 0.0 <= self.ridge <= 1.0:
            raise ValueError(f"ridge must be within [0, 1], got {self.ridge}")
        if not 0.0 <= self.validation_fraction < 0.9:
            raise ValueError(f"validation_fraction must be within [0, 0.9), got {self.validation_fraction}")
        if self.select not in ("last", "validation"):
            raise ValueError(f"select must be 'last' or 'validation', got {self.select!r}")
        if self.refit not in ("local", "global"):
            raise ValueError(f"refit must be 'local' or 'global', got {self.refit!r}")
        if self.select == "validation" and self.validation_fraction <= 0.0:
            raise ValueError("select='validation' needs validation_fraction > 0")
        return [int(m) for m in mm]

    @staticmethod
    def _check_X(X: ArrayLike, n_features: int | None = None, name: str = "X") -> FloatArray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2:
            raise ValueError(f"{name} must be a 2-D array (n_samples, n_features), got shape {X.shape}")
        if X.shape[0] == 0:
            raise ValueError(f"{name} is empty (0 samples)")
        if n_features is not None and X.shape[1] != n_features:
            raise ValueError(f"{name} must have {n_features} features (columns), got {X.shape[1]}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{name} must be finite (got NaN or infinity)")
        return X

    # ------------------------------------------------------------------------------------------ fit
    def fit(self, X: ArrayLike, y: ArrayLike, progress: Any = None,
            eval_set: tuple[ArrayLike, ArrayLike] | None = None) -> "LolimotRegressor":
        """Fit on ``X`` (N, d) and ``y`` (N,) or (N, k). ``progress(done, total)`` is called after each split.

        ``eval_set = (X_test, y_test)`` only *records* the test RMSE of every model size in :attr:`history_`
        (the curves of thesis Figs. 2.4–2.5); it never influences training or selection.
        """
        X = self._check_X(X)
        Y = np.asarray(y, dtype=float)
        self.single_output_ = Y.ndim == 1
        Y = Y.reshape(-1, 1) if Y.ndim == 1 else Y
        if Y.ndim != 2 or Y.shape[0] != X.shape[0]:
            raise ValueError(f"y must have shape (n_samples,) or (n_samples, n_outputs) with n_samples = {X.shape[0]}, got {np.shape(y)}")
        if not np.all(np.isfinite(Y)):
            raise ValueError("y must be finite (got NaN or infinity)")
        d = X.shape[1]
        self.n_features_in_ = d
        self.premise_ = np.arange(d) if self.premise_idx is None else np.asarray(self.premise_idx, dtype=int)
        self.consequent_ = np.arange(d) if self.consequent_idx is None else np.asarray(self.consequent_idx, dtype=int)
        for name, idx in (("premise_idx", self.premise_), ("consequent_idx", self.consequent_)):
            if idx.size == 0 or idx.min() < 0 or idx.max() >= d:
                raise ValueError(f"{name} must index the {d} input columns, got {idx.tolist()}")
        self.premise_T_ = None
        if self.premise_transform is not None:
            if self.premise_idx is not None:
                raise ValueError("give either premise_idx or premise_transform, not both")
            T = np.asarray(self.premise_transform, dtype=float)
            if T.ndim != 2 or T.shape[1] != d or T.shape[0] < 1 or not np.all(np.isfinite(T)):
                raise ValueError(f"premise_transform must be a finite (q, {d}) matrix with q ≥ 1, got shape {T.shape}")
            self.premise_T_ = T
        n_out = Y.shape[1]
        max_models = self._check_params(1 if self.shared_partition else n_out)
        Zall = self._premise(X)
        self.z_min_ = Zall.min(axis=0)
        self.z_max_ = Zall.max(axis=0)
        span = self.z_max_ - self.z_min_
        if np.any(span <= 0.0):
            raise ValueError("every premise input must vary in the training data (a column is constant)")
        self.x_min_, self.x_max_ = X.min(axis=0), X.max(axis=0)
        rng = np.random.default_rng(self.random_state)
        n = X.shape[0]
        if self.validation_fraction > 0.0:
            perm = rng.permutation(n)
            n_val = max(1, int(round(self.validation_fraction * n)))
            val, tr = perm[:n_val], perm[n_val:]
        else:
            val, tr = np.zeros(0, dtype=int), np.arange(n)
        Z = self._scale(Zall)
        X1 = np.hstack([np.ones((n, 1)), X[:, self.consequent_]])
        if eval_set is not None:
            Xe = self._check_X(eval_set[0], d, "eval_set X")
            Ye = np.asarray(eval_set[1], dtype=float).reshape(Xe.shape[0], -1)
            Ze = np.clip(self._scale(self._premise(Xe)), 0.0, 1.0)
            X1e = np.hstack([np.ones((Xe.shape[0], 1)), Xe[:, self.consequent_]])
        else:
            Ze, X1e, Ye = np.zeros((0, Z.shape[1])), np.zeros((0, X1.shape[1])), np.zeros((0, Y.shape[1]))
        min_eff = self.min_eff_samples if self.min_eff_samples is not None else 2.0 * X1.shape[1]
        groups = [list(range(n_out))] if self.shared_partition else [[j] for j in range(n_out)]
        total = sum(max_models[g] - 1 for g in range(len(groups)))
        done = 0
        self.trees_: list[_Tree] = []
        self.fit_time_s_ = 0.0
        t0 = time.perf_counter()
        jobs = [(Z[tr], X1[tr], Y[tr][:, cols], Z[val], X1[val], Y[val][:, cols], max_models[g], min_eff,
                 (Ze, X1e, Ye[:, cols]))
                for g, cols in enumerate(groups)]
        if self.n_jobs > 1 and len(jobs) > 1:
            from concurrent.futures import ProcessPoolExecutor
            from multiprocessing import get_context

            import os
            from visuomotor.jobs import die_with_parent

            with ProcessPoolExecutor(min(self.n_jobs, len(jobs)), mp_context=get_context("spawn"),
                                     initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
                futures = [pool.submit(self._grow, *job, None) for job in jobs]
                for fut, (g, _) in zip(futures, enumerate(groups)):
                    self.trees_.append(fut.result())
                    done += max_models[g] - 1
                    if progress is not None:
                        progress(done, total)
        else:
            for job in jobs:
                def tick() -> None:
                    nonlocal done
                    done += 1
                    if progress is not None:
                        progress(done, total)

                self.trees_.append(self._grow(*job, tick))
        self.fit_time_s_ = time.perf_counter() - t0
        self.groups_ = groups
        self.n_outputs_ = n_out
        return self

    def _grow(self, Z: FloatArray, X1: FloatArray, Y: FloatArray, Zv: FloatArray, X1v: FloatArray, Yv: FloatArray,
              max_models: int, min_eff: float, evalset: tuple[FloatArray, FloatArray, FloatArray], tick: Any) -> _Tree:
        q = Z.shape[1]
        ks = self.k_sigma
        tree = _Tree(lo=np.zeros((1, q)), hi=np.ones((1, q)), W=_wls(X1, Y, np.ones(Z.shape[0]), self.ridge)[None])
        logmu = _log_mu(Z, tree.lo, tree.hi, ks)
        local = X1 @ tree.W[0]  # (N, k) local model outputs, one block per model
        locals_ = [local]

        def record(phi: FloatArray, pred: FloatArray) -> None:
            entry = {"n_models": tree.n_models, "train_rmse": float(np.sqrt(np.mean((Y - pred) ** 2)))}
            if Zv.shape[0]:
                entry["validation_rmse"] = float(np.sqrt(np.mean((Yv - self._predict_tree(tree, Zv, X1v)) ** 2)))
            if evalset[0].shape[0]:
                entry["test_rmse"] = float(np.sqrt(np.mean((evalset[2] - self._predict_tree(tree, *evalset[:2])) ** 2)))
            tree.history.append(entry)
            tree.snapshots.append((tree.lo.copy(), tree.hi.copy(), tree.W.copy()))

        phi = _softmax(logmu)
        pred = sum(phi[:, [i]] * locals_[i] for i in range(tree.n_models))
        record(phi, pred)
        while tree.n_models < max_models:
            if self.rmse_target is not None and tree.history[-1]["train_rmse"] <= self.rmse_target:
                break
            err2 = np.sum((Y - pred) ** 2, axis=1)
            order = np.argsort(-(phi * err2[:, None]).sum(axis=0))  # worst local model first
            best: tuple[float, int, int, Any] | None = None
            cuts = [(j, r) for j in range(q) for r in self.split_ratios]
            for l in order:
                for j, ratio in cuts:
                    mid = tree.lo[l, j] + ratio * (tree.hi[l, j] - tree.lo[l, j])
                    if tree.hi[l, j] - tree.lo[l, j] < 1e-6:
                        continue
                    lo_a, hi_a = tree.lo[l].copy(), tree.hi[l].copy()
                    lo_b, hi_b = tree.lo[l].copy(), tree.hi[l].copy()
                    hi_a[j] = mid
                    lo_b[j] = mid
                    new_cols = _log_mu(Z, np.stack([lo_a, lo_b]), np.stack([hi_a, hi_b]), ks)
                    trial = np.concatenate([np.delete(logmu, l, axis=1), new_cols], axis=1)
                    phi_t = _softmax(trial)
                    phi_a, phi_b = phi_t[:, -2], phi_t[:, -1]
                    if phi_a.sum() < min_eff or phi_b.sum() < min_eff:
                        continue
                    try:
                        Wa = _wls(X1, Y, phi_a, self.ridge)
                        Wb = _wls(X1, Y, phi_b, self.ridge)
                    except np.linalg.LinAlgError:
                        continue
                    others = [locals_[i] for i in range(tree.n_models) if i != l]
                    la, lb = X1 @ Wa, X1 @ Wb
                    pred_t = phi_a[:, None] * la + phi_b[:, None] * lb
                    for i, loc in enumerate(others):
                        pred_t = pred_t + phi_t[:, [i]] * loc
                    loss = float(np.sum((Y - pred_t) ** 2))
                    if best is None or loss < best[0]:
                        best = (loss, int(l), j, (lo_a, hi_a, lo_b, hi_b, Wa, Wb, new_cols, la, lb, phi_t, pred_t))
                if best is not None:
                    break  # the worst model had an admissible split; otherwise try the next-worst
            if best is None:
                break  # no admissible split anywhere
            _, l, j, (lo_a, hi_a, lo_b, hi_b, Wa, Wb, new_cols, la, lb, phi_t, pred_t) = best
            keep = [i for i in range(tree.n_models) if i != l]
            tree.lo = np.vstack([tree.lo[keep], lo_a, lo_b])
            tree.hi = np.vstack([tree.hi[keep], hi_a, hi_b])
            tree.W = np.concatenate([tree.W[keep], Wa[None], Wb[None]])
            logmu = np.concatenate([logmu[:, keep], new_cols], axis=1)
            locals_ = [locals_[i] for i in keep] + [la, lb]
            phi, pred = phi_t, pred_t
            if self.refit == "global":
                tree.W = _global_wls(X1, Y, phi, self.ridge)
                locals_ = [X1 @ tree.W[i] for i in range(tree.n_models)]
                pred = sum(phi[:, [i]] * locals_[i] for i in range(tree.n_models))
            record(phi, pred)
            if tick is not None:
                tick()
        if self.select == "validation" and Zv.shape[0]:
            k = int(np.argmin([h["validation_rmse"] for h in tree.history]))
            tree.lo, tree.hi, tree.W = (a.copy() for a in tree.snapshots[k])
        return tree

    # ------------------------------------------------------------------------------------------ predict
    def _premise(self, X: FloatArray) -> FloatArray:
        T = getattr(self, "premise_T_", None)
        return X[:, self.premise_] if T is None else X @ T.T

    def _scale(self, Z: FloatArray) -> FloatArray:
        return (Z - self.z_min_) / (self.z_max_ - self.z_min_)

    def _predict_tree(self, tree: _Tree, Z: FloatArray, X1: FloatArray) -> FloatArray:
        phi = _softmax(_log_mu(Z, tree.lo, tree.hi, self.k_sigma))
        return np.einsum("nm,nmk->nk", phi, np.einsum("np,mpk->nmk", X1, tree.W))

    def predict(self, X: ArrayLike) -> FloatArray:
        """Predictions ``(N,)`` or ``(N, k)``; premise inputs are clipped to the training box (see module doc)."""
        self._check_fitted()
        X = self._check_X(X, self.n_features_in_)
        Z = np.clip(self._scale(self._premise(X)), 0.0, 1.0)
        X1 = np.hstack([np.ones((X.shape[0], 1)), X[:, self.consequent_]])
        out = np.empty((X.shape[0], self.n_outputs_))
        for tree, cols in zip(self.trees_, self.groups_):
            out[:, cols] = self._predict_tree(tree, Z, X1)
        return out[:, 0] if self.single_output_ else out

    def predict_one(self, x: ArrayLike) -> FloatArray:
        """Low-latency prediction for one sample ``(d,)`` (compiled kernel; same result as :meth:`predict`)."""
        self._check_fitted()
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_features_in_,) or not math.isfinite(float(x.sum())):
            raise ValueError(f"x must be {self.n_features_in_} finite values, got shape {x.shape}")
        if not hasattr(self, "_packed"):
            self._pack()
        out = _predict_packed(x, *self._packed, self.n_outputs_)
        return out[0] if self.single_output_ else out

    def _pack(self) -> None:
        """Flatten all trees for the compiled single-sample kernel."""
        cs, ss, Ws, tree_id = [], [], [], []
        for t, (tree, group) in enumerate(zip(self.trees_, self.groups_)):
            c = 0.5 * (tree.lo + tree.hi)
            s = np.maximum(self.k_sigma * (tree.hi - tree.lo), _SIGMA_FLOOR)
            for i in range(tree.n_models):
                cs.append(c[i])
                ss.append(1.0 / s[i])
                W = np.zeros((tree.W.shape[1], self.n_outputs_))
                W[:, group] = tree.W[i]
                Ws.append(W)
                tree_id.append(t)
        d = self.n_features_in_
        T = getattr(self, "premise_T_", None)
        if T is None:  # a selection matrix for premise columns
            T = np.zeros((len(self.premise_), d))
            T[np.arange(len(self.premise_)), np.asarray(self.premise_, dtype=int)] = 1.0
        self._packed = (np.ascontiguousarray(T, dtype=float), np.asarray(self.z_min_, dtype=float),
                        1.0 / (np.asarray(self.z_max_, dtype=float) - np.asarray(self.z_min_, dtype=float)),
                        np.asarray(self.consequent_, dtype=np.int64),
                        np.array(cs), np.array(ss), np.array(Ws), np.array(tree_id, dtype=np.int64), len(self.trees_))

    def score(self, X: ArrayLike, y: ArrayLike) -> float:
        """Coefficient of determination R² (averaged uniformly over outputs, like scikit-learn)."""
        Y = np.asarray(y, dtype=float).reshape(len(np.asarray(X)), -1)
        P = np.asarray(self.predict(X)).reshape(Y.shape)
        ss_res = ((Y - P) ** 2).sum(axis=0)
        ss_tot = ((Y - Y.mean(axis=0)) ** 2).sum(axis=0)
        return float(np.mean(1.0 - ss_res / np.where(ss_tot > 0, ss_tot, 1.0)))

    def rmse(self, X: ArrayLike, y: ArrayLike) -> FloatArray:
        """RMSE per output (thesis eq. 2.30)."""
        Y = np.asarray(y, dtype=float).reshape(len(np.asarray(X)), -1)
        P = np.asarray(self.predict(X)).reshape(Y.shape)
        return np.sqrt(np.mean((Y - P) ** 2, axis=0))

    @property
    def n_models_(self) -> list[int]:
        """Number of local models of each tree."""
        self._check_fitted()
        return [t.n_models for t in self.trees_]

    @property
    def history_(self) -> list[list[dict[str, float]]]:
        """Per tree: ``[{n_models, train_rmse, validation_rmse?}, …]`` for every size reached while growing."""
        self._check_fitted()
        return [t.history for t in self.trees_]

    def _check_fitted(self) -> None:
        if not hasattr(self, "trees_"):
            raise RuntimeError("this LolimotRegressor is not fitted yet; call fit(X, y) first")

    # ------------------------------------------------------------------------------------------ files
    def save(self, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
        """Write the fitted model to an ``.npz`` file (numpy's zip of arrays).

        File format (version 1): ``meta`` — a JSON string with ``format``, ``format_version``, the
        constructor parameters, ``n_features_in``, ``n_outputs``, ``single_output``, ``groups`` (output columns of
        each tree) and the user ``metadata``; ``premise``, ``consequent`` (int arrays); ``z_min``, ``z_max``
        (premise scaling), ``x_min``, ``x_max`` (training box), ``premise_transform`` ((q, d), only when the
        partition acts on ``z = T x``); per tree ``t``: ``tree{t}_lo``, ``tree{t}_hi``
        ((M, q) rectangles in the scaled premise space) and ``tree{t}_W`` ((M, p+1, k) local parameters, offset
        first).
        """
        self._check_fitted()
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "format": "visuomotor.lolimot", "format_version": FORMAT_VERSION,
            "params": {"max_models": self.max_models if np.isscalar(self.max_models) else list(self.max_models),  # type: ignore[arg-type]
                       "k_sigma": self.k_sigma, "rmse_target": self.rmse_target, "ridge": self.ridge,
                       "min_eff_samples": self.min_eff_samples, "validation_fraction": self.validation_fraction,
                       "select": self.select, "shared_partition": self.shared_partition,
                       "random_state": self.random_state, "n_jobs": self.n_jobs,
                       "split_ratios": list(self.split_ratios), "refit": self.refit},
            "n_features_in": self.n_features_in_, "n_outputs": self.n_outputs_, "single_output": self.single_output_,
            "groups": self.groups_, "history": self.history_,
            "metadata": metadata if metadata is not None else (getattr(self, "metadata_", None) or {}),
            "fit_time_s": getattr(self, "fit_time_s_", None),
        }
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(meta)), "premise": self.premise_,
                                  "consequent": self.consequent_, "z_min": self.z_min_, "z_max": self.z_max_,
                                  "x_min": self.x_min_, "x_max": self.x_max_}
        if getattr(self, "premise_T_", None) is not None:
            arrays["premise_transform"] = self.premise_T_
        for t, tree in enumerate(self.trees_):
            arrays[f"tree{t}_lo"], arrays[f"tree{t}_hi"], arrays[f"tree{t}_W"] = tree.lo, tree.hi, tree.W
        tmp = p.with_name(p.name + ".tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(p)
        return p

    @classmethod
    def load(cls, path: str | Path) -> "LolimotRegressor":
        """Read a model written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != "visuomotor.lolimot" or meta.get("format_version") not in (1, FORMAT_VERSION):
                raise ValueError(f"{path} is not a visuomotor LoLiMoT file of format version 1 or {FORMAT_VERSION}")
            params = meta["params"]
            T = f["premise_transform"] if "premise_transform" in f.files else None
            model = cls(**params, premise_idx=None if T is not None else f["premise"].tolist(),
                        consequent_idx=f["consequent"].tolist(), premise_transform=T)
            model.premise_T_ = T
            model.n_features_in_ = meta["n_features_in"]
            model.n_outputs_ = meta["n_outputs"]
            model.single_output_ = meta["single_output"]
            model.groups_ = [list(g) for g in meta["groups"]]
            model.premise_, model.consequent_ = f["premise"], f["consequent"]
            model.z_min_, model.z_max_, model.x_min_, model.x_max_ = f["z_min"], f["z_max"], f["x_min"], f["x_max"]
            model.trees_ = [
                _Tree(lo=f[f"tree{t}_lo"], hi=f[f"tree{t}_hi"], W=f[f"tree{t}_W"], history=meta["history"][t])
                for t in range(len(model.groups_))
            ]
            model.metadata_ = meta["metadata"]
            model.fit_time_s_ = meta.get("fit_time_s")
        return model


@jit
def _predict_packed(x: FloatArray, T: FloatArray, z_min: FloatArray, inv_span: FloatArray,
                    consequent: NDArray[np.int64], C: FloatArray, inv_s: FloatArray, W: FloatArray,
                    tree_id: NDArray[np.int64], n_trees: int, n_out: int) -> FloatArray:
    M, q = C.shape
    z = np.empty(q)
    for j in range(q):  # premise z = T x, scaled to the training box and clipped to it
        acc = 0.0
        for k in range(x.shape[0]):
            acc += T[j, k] * x[k]
        z[j] = min(max((acc - z_min[j]) * inv_span[j], 0.0), 1.0)
    x1 = np.empty(consequent.shape[0] + 1)
    x1[0] = 1.0
    for k in range(consequent.shape[0]):
        x1[k + 1] = x[consequent[k]]
    logmu = np.empty(M)
    for i in range(M):
        acc = 0.0
        for j in range(q):
            d = (z[j] - C[i, j]) * inv_s[i, j]
            acc += d * d
        logmu[i] = -0.5 * acc
    out = np.zeros(n_out)
    for t in range(n_trees):
        m = -np.inf
        for i in range(M):
            if tree_id[i] == t and logmu[i] > m:
                m = logmu[i]
        total = 0.0
        acc = np.zeros(n_out)
        for i in range(M):
            if tree_id[i] == t:
                w = math.exp(logmu[i] - m)
                total += w
                acc += w * (x1 @ W[i])
        out += acc / total
    return out
