"""Which optimiser `vesph fit` uses: a small measurement on a cheap stand-in for the drop.

A real evaluation of the issue-16 recovery problem (PTT drop, dx = 1.4e-3, to T = 5) costs minutes,
so the candidates are compared here on an analytic stand-in with the same shape of problem: a
spreading curve width/D(T) that rises after the impact at T = 1.5 and recoils by an amount that
grows with lambda1 and falls with epsilon (the two parameters trade off, as in the drop), with
deterministic noise of 0.001 D per point (at 0.003 D the 10% box is barely identifiable: the
loss just outside it is within 6% of the noise floor). The loss is
the rms misfit against the curve of lambda1 = 0.02 s, epsilon = 0.25 over T in [1.5, 5].

Each optimiser gets 40 evaluations, asked in batches of 2 (two workers) where it can, from 6
seeds. Printed: in how many seeds the best evaluation is within 10% of both parameters, and the
median number of evaluations until the first such point, and the median (over seeds) of the
best point's largest relative parameter error after 20 and 40 evaluations.

    python benchmarks/fit_optimiser_choice.py      # about a minute; needs optuna, bayesian-optimization, scipy
"""

import hashlib
import math
import warnings

import numpy as np

LAM = (0.005, 0.08)
EPS = (0.01, 1.0)
TRUE = (0.02, 0.25)
T = np.linspace(1.5, 5.0, 71)
BUDGET, BATCH, SEEDS = 40, 2, 6
NOISE = 0.001       # D: per-point noise of the stand-in curve


def curve(lam, eps, noisy=True):
    s = np.maximum(T - 1.5, 0.0)
    spread = 0.8 * (1 - np.exp(-s / 0.35))
    recoil = 0.25 * (lam / 0.02) ** 0.5 / (1 + 4 * eps)
    tr = 0.4 + 40 * lam
    w = 1 + spread - recoil * (1 - np.exp(-s / tr)) * s / (s + 0.5)
    if noisy:
        seed = int(hashlib.sha1(f"{lam:.12g},{eps:.12g}".encode()).hexdigest()[:8], 16)
        w = w + NOISE * np.random.default_rng(seed).standard_normal(T.size)
    return w


DATA = curve(*TRUE)


def loss(lam, eps):
    return float(np.sqrt(np.mean((curve(lam, eps) - DATA) ** 2)))


def within(lam, eps):
    return abs(lam / TRUE[0] - 1) <= 0.1 and abs(eps / TRUE[1] - 1) <= 0.1


def error(lam, eps):
    return max(abs(lam / TRUE[0] - 1), abs(eps / TRUE[1] - 1))


def score(points):
    """(best within 10%?, first evaluation index within 10% or None, the best's largest relative
    parameter error after 20 and after 40 evaluations)."""
    losses = [loss(*p) for p in points]
    best = points[int(np.argmin(losses))]
    best20 = points[int(np.argmin(losses[:20]))]
    first = next((k + 1 for k, p in enumerate(points) if within(*p)), None)
    return within(*best), first, error(*best20), error(*best)


def run_optuna(sampler_factory, seed):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=sampler_factory(seed))
    points = []
    while len(points) < BUDGET:
        trials = [study.ask() for _ in range(BATCH)]
        for tr in trials:
            lam = tr.suggest_float("lambda1", *LAM, log=True)
            eps = tr.suggest_float("epsilon", *EPS, log=True)
            points.append((lam, eps))
        for tr, p in zip(trials, points[-BATCH:]):
            study.tell(tr, loss(*p))
    return points


def run_bayes_opt(seed, liar=True):
    from bayes_opt import BayesianOptimization
    from bayes_opt import acquisition

    acq = acquisition.ExpectedImprovement(xi=0.01)
    if liar:        # the pending points of a batch are "lies" so that the second differs
        acq = acquisition.ConstantLiar(acq, strategy="min")
    opt = BayesianOptimization(f=None, pbounds={"a": (math.log(LAM[0]), math.log(LAM[1])),
                                                "b": (math.log(EPS[0]), math.log(EPS[1]))},
                               acquisition_function=acq,
                               random_state=seed, allow_duplicate_points=True, verbose=0)
    points = []
    while len(points) < BUDGET:
        if len(points) < 6:
            batch = opt.random_sample(BATCH)
        else:
            batch = [opt.suggest() for _ in range(BATCH)]
        for x in batch:
            p = (math.exp(x["a"]), math.exp(x["b"]))
            points.append(p)
            opt.register(params=x, target=-math.log(max(loss(*p), 1e-300)))
    return points


def run_scipy(method, seed):
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    lo = np.log([LAM[0], EPS[0]])
    hi = np.log([LAM[1], EPS[1]])
    x0 = lo + rng.random(2) * (hi - lo)
    points = []

    def f(x):
        p = tuple(np.exp(np.clip(x, lo, hi)))
        points.append(p)
        return loss(*p)

    minimize(f, x0, method=method, bounds=list(zip(lo, hi)),
             options={"maxfev": BUDGET} if method != "L-BFGS-B" else {"maxfun": BUDGET})
    return points[:BUDGET]


def main():
    import optuna

    warnings.filterwarnings("ignore")
    candidates = {
        "optuna TPE (multivariate, constant liar)": lambda s: run_optuna(
            lambda k: optuna.samplers.TPESampler(seed=k, multivariate=True, constant_liar=True,
                                                 n_startup_trials=8), s),
        "optuna TPE (default)": lambda s: run_optuna(lambda k: optuna.samplers.TPESampler(seed=k), s),
        "optuna QMC (Sobol, no model)": lambda s: run_optuna(
            lambda k: optuna.samplers.QMCSampler(seed=k, scramble=True), s),
        "bayesian-optimization (GP, EI, constant liar)": run_bayes_opt,
        "scipy Nelder-Mead (bounded; sequential)": lambda s: run_scipy("Nelder-Mead", s),
        "scipy Powell (bounded; sequential)": lambda s: run_scipy("Powell", s),
        "scipy L-BFGS-B (finite differences; sequential)": lambda s: run_scipy("L-BFGS-B", s),
    }
    import sys
    import time

    print(f"{'optimiser':<48} {'best in 10%':>11} {'evals to 10%':>18} {'err@20':>7} "
          f"{'err@40':>7} {'s/seed':>7}")
    for name, fn in candidates.items():
        if len(sys.argv) > 1 and not any(a in name for a in sys.argv[1:]):
            continue
        t0 = time.perf_counter()
        ok, firsts, e20, e40 = 0, [], [], []
        for seed in range(SEEDS):
            good, first, a, b = score(fn(seed))
            ok += good
            e20.append(a)
            e40.append(b)
            if first is not None:
                firsts.append(first)
        med = f"{np.median(firsts):.0f} ({len(firsts)}/{SEEDS} reach)" if firsts else "never"
        print(f"{name:<48} {ok:>5}/{SEEDS:<5} {med:>18} {np.median(e20):7.1%} {np.median(e40):7.1%} "
              f"{(time.perf_counter() - t0) / SEEDS:7.1f}", flush=True)


if __name__ == "__main__":
    main()
