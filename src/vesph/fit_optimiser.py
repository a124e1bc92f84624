"""The optimiser of a fit: the next batch of parameter points, from the evaluations done so far.

Each batch is proposed by a fresh optimiser object, seeded with ``seed`` and the batch's index and
told every completed evaluation of the earlier batches in their order. The points of batch b are
therefore a function of the fit file and the results on disk only: a fit that was killed and is
run again proposes exactly the points it proposed before, finds their run folders complete and
goes on, and it does not matter how many workers ran them.

Two methods, both from libraries (docs/fit.md says how they were chosen):

* ``"gp"`` (default): Bayesian optimisation with a Gaussian process (bayesian-optimization,
  Matern 5/2 kernel, expected improvement) on log(loss), the batch made distinct by a constant
  liar; the first ``initial`` points are a scrambled Latin hypercube (scipy.stats.qmc).
* ``"tpe"``: optuna's tree-structured Parzen estimator (multivariate, constant liar), the first
  ``initial`` points random.

The optimiser works in the scaled coordinates of each parameter (log(value) for ``scale = "log"``).
A failed evaluation (a blow-up) is told as a loss of twice the largest loss seen so far, so that
the surrogate learns to stay away from it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np

__all__ = ["METHODS", "OptimiserMissing", "propose", "require", "told_loss"]

METHODS = ("gp", "tpe")
_INSTALL = 'pip install "vesph[fit]"'


class OptimiserMissing(ImportError):
    """The library of the chosen method is not installed."""


def require(method: str) -> None:
    """Raise OptimiserMissing (one line naming the extra to install) if ``method``'s libraries are
    not installed; a fit checks this before its first run."""
    import importlib

    needs = {"gp": ("bayes_opt", "bayesian-optimization"), "tpe": ("optuna", "optuna")}
    for module, dist in (needs[method], ("scipy", "scipy")):
        try:
            importlib.import_module(module)
        except ImportError:
            raise OptimiserMissing(f"method {method!r} of [budget] needs {dist}: {_INSTALL}") from None


def _scaled_bounds(params) -> list[tuple[float, float]]:
    return [(math.log(p.min), math.log(p.max)) if p.scale == "log" else (p.min, p.max)
            for p in params]


def _unscale(params, u: Sequence[float]) -> list[float]:
    out = []
    for p, v in zip(params, u):
        x = math.exp(v) if p.scale == "log" else float(v)
        out.append(min(max(x, p.min), p.max))    # exp(log(max)) may round past max
    return out


def _scale(params, x: Sequence[float]) -> list[float]:
    return [math.log(v) if p.scale == "log" else float(v) for p, v in zip(params, x)]


def told_loss(losses: Sequence[float | None]) -> list[float]:
    """The loss each evaluation is told as: its own, or for a failure (None or not finite) twice
    the largest finite loss before it (1.0 when there is none)."""
    out, worst = [], None
    for value in losses:
        if value is not None and math.isfinite(value):
            out.append(float(value))
            worst = value if worst is None else max(worst, value)
        else:
            out.append(2.0 * worst if worst is not None and worst > 0 else 1.0)
    return out


def _latin_hypercube(params, n_total: int, seed: int) -> list[list[float]]:
    try:
        from scipy.stats import qmc
    except ImportError:
        raise OptimiserMissing(f"the fit's initial design needs scipy: {_INSTALL}") from None
    lo, hi = np.array(_scaled_bounds(params)).T
    sample = qmc.LatinHypercube(d=len(params), seed=seed).random(n_total)
    return [_unscale(params, lo + s * (hi - lo)) for s in sample]


def _propose_gp(params, done_x, done_loss, n, seed, batch_index):
    try:
        from bayes_opt import BayesianOptimization, acquisition
    except ImportError:
        raise OptimiserMissing(f"method 'gp' needs bayesian-optimization: {_INSTALL}") from None
    names = [f"p{k}" for k in range(len(params))]
    rs = np.random.RandomState(seed * 100_003 + batch_index)
    acq = acquisition.ConstantLiar(acquisition.ExpectedImprovement(xi=0.01), strategy="min")
    opt = BayesianOptimization(f=None, pbounds=dict(zip(names, _scaled_bounds(params))),
                               acquisition_function=acq, random_state=rs, verbose=0,
                               allow_duplicate_points=True)
    for x, loss in zip(done_x, told_loss(done_loss)):
        opt.register(params=dict(zip(names, _scale(params, x))),
                     target=-math.log(max(loss, 1e-300)))
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # sklearn's convergence warnings of the GP fit
        for _ in range(n):
            u = opt.suggest()
            out.append(_unscale(params, [u[k] for k in names]))
    return out


def _propose_tpe(params, done_x, done_loss, n, seed, batch_index, initial):
    try:
        import optuna
    except ImportError:
        raise OptimiserMissing(f"method 'tpe' needs optuna: {_INSTALL}") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = {p.key: optuna.distributions.FloatDistribution(p.min, p.max, log=p.scale == "log")
             for p in params}
    sampler = optuna.samplers.TPESampler(seed=seed * 100_003 + batch_index, multivariate=True,
                                         constant_liar=True, n_startup_trials=initial)
    study = optuna.create_study(sampler=sampler)
    for x, loss in zip(done_x, told_loss(done_loss)):
        study.add_trial(optuna.trial.create_trial(
            params={p.key: v for p, v in zip(params, x)}, distributions=dists, value=loss))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # optuna's experimental-feature warnings
        trials = [study.ask(dists) for _ in range(n)]
    return [[t.params[p.key] for p in params] for t in trials]


def propose(method: str, params, done_x: list[list[float]], done_loss: list[float | None],
            n: int, seed: int, batch_index: int, initial: int) -> list[list[float]]:
    """The ``n`` points of batch ``batch_index``, given the evaluations of the earlier batches
    (``done_x``: values in the parameters' units; ``done_loss``: None for a failure)."""
    start = len(done_x)
    head: list[list[float]] = []
    if method == "gp" and start < initial:    # the initial design, fixed by the seed alone
        head = _latin_hypercube(params, initial, seed)[start:start + n]
        if len(head) == n:
            return head
    if method == "gp":     # the rest of a batch that runs past the initial design: the GP
        return head + _propose_gp(params, done_x, done_loss, n - len(head), seed, batch_index)
    return _propose_tpe(params, done_x, done_loss, n, seed, batch_index, initial)
