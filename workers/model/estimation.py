"""The plant's mass and leg stiffness estimated from the transitions a trial has seen (the online-adaptive law's
model of the plant, workers/control_laws.py): each candidate model fitted by least squares, weighed by how well the
residuals support it (Bayesian model averaging over exp(-BIC / 2)). Beside the model it fits: the fast propagator's
apex map is its prediction."""

from __future__ import annotations

import numpy as np

from workers.model.lyapunov import OrbitalLyapunov
from workers.model.params import DEFAULT_PARAMS, HopperParams


#: How far the adaptive controller's estimates may move from the nominal model (each factor in [0.7, 1.3]).
ESTIMATE_BOUND = 0.3


#: The models of the plant the estimator weighs, as the factors each one fits (0 mass, 1 leg stiffness; 2, the
#: leg length, is not fitted): the nominal model and one factor off. Measured on 40 random pairs (issue 27): a fit
#: of all three factors to a few pushed steps drifts to the bounds along the ridge where they trade against each
#: other (2-3 % of the trials lost at k x 0.8 and l x 0.95 against not adapting); a leg-length fit to a step or two
#: of pushes is the costliest error (the touchdown moves: 5 % too long a leg landed a step at V = 3.7 from 1.0),
#: 89 % at sigma 0.5 with it, 96 % without, while the online law alone meets l x 0.95 in every trial.
MODELS: tuple[tuple[int, ...], ...] = ((), (0,), (1,))


def information_criterion(ss: float, n_residuals: int, n_factors: int) -> float:
    """Schwarz's Bayesian information criterion of a least-squares fit with n_factors free factors whose
    n_residuals residuals have the sum of squares ss (their noise variance unknown): lower is better supported."""
    n = n_residuals
    return n * float(np.log(max(ss, 1e-300) / n)) + n_factors * float(np.log(n))


def model_weights(scored) -> np.ndarray:
    """The models' posterior weights exp(-BIC / 2), normalised, of scored = [(BIC, model, its factors), ...]."""
    lowest = min(s[0] for s in scored)
    w = np.array([np.exp(-(s[0] - lowest) / 2.0) for s in scored])
    return w / w.sum()


def model_average(scored) -> tuple[np.ndarray, tuple[int, ...]]:
    """(the factors averaged over the models with the weights exp(-BIC / 2), the best supported model) of
    scored = [(BIC, model, its fitted factors), ...]."""
    w = model_weights(scored)
    factors = (w[:, None] * np.array([s[2] for s in scored])).sum(axis=0) / w.sum()  # an unfitted factor stays 1.0
    return factors, min(scored, key=lambda s: s[0])[1]


class PlantEstimator:
    """The plant's mass and leg stiffness (as factors of the nominal model's; its leg length stays nominal,
    see MODELS) fitted by least squares to the apex-to-apex transitions observed so far: (measured state, control) -> the next measured
    state, residuals in ellipse units. A push lands between one step and the next measurement, so it is in
    the residual as noise. Each of MODELS is fitted, and the factors used are their average weighted by how
    well the residuals support each (exp(-BIC / 2), information_criterion: Bayesian model averaging): the
    nominal model's while no fit explains the steps better than the pushes' noise would, a fitted model's as
    the evidence for it grows, so adapting does not steer on noise. `posterior` keeps each model's weight and
    factors: the controller hedges over their predictions (OnlineSolver.hedge), since the mass and stiffness
    fits explain a heavier plant about equally and their averaged factors are neither (measured at m x 1.2:
    mass 1.05, stiffness 0.94)."""

    def __init__(self, params: HopperParams = DEFAULT_PARAMS, lyapunov: OrbitalLyapunov = OrbitalLyapunov()):
        self.nominal = params
        self.scale = np.array([lyapunov.s1, lyapunov.s2])
        self.reset()

    def reset(self) -> None:
        self.factors = np.ones(3)  # those in use: the models' weighted average
        self.model: tuple[int, ...] = ()  # the best supported model's factors; () is the nominal model
        self.seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.posterior: list[tuple[float, np.ndarray]] = [(1.0, np.ones(3))]  # (weight, factors) of each model

    @property
    def supported(self) -> bool:
        """Whether a fitted model is better supported than the nominal one."""
        return bool(self.model)

    def params(self, factors=None) -> HopperParams:
        fm, fk, fl = self.factors if factors is None else factors
        p = self.nominal
        return HopperParams(m=p.m * fm, g=p.g, l0=p.l0 * fl, k=p.k * fk, eps=p.eps, t_max=p.t_max)

    def observe(self, x, u, x_next) -> None:
        from scipy.optimize import least_squares

        self.seen.append((np.asarray(x, float), np.asarray(u, float), np.asarray(x_next, float)))
        X = np.array([s[0] for s in self.seen])
        U = np.array([s[1] for s in self.seen])
        Y = np.array([s[2] for s in self.seen])

        def residuals(f):
            from workers.model.step import apex_map

            b = apex_map(X, U, self.params(f), parallel=False)
            r = (b.next_states - Y) / self.scale
            return np.where(b.ok[:, None], r, 10.0).ravel()

        nominal = residuals(np.ones(3))
        scored = [(information_criterion(float(nominal @ nominal), nominal.size, 0), (), np.ones(3))]
        for model in MODELS[1:]:
            idx = list(model)

            def fitted(z, idx=idx):
                f = np.ones(3)
                f[idx] = z
                return f

            fit = least_squares(lambda z: residuals(fitted(z)), np.ones(len(model)),
                                bounds=(1 - ESTIMATE_BOUND, 1 + ESTIMATE_BOUND), diff_step=1e-4, xtol=1e-6, max_nfev=60)
            scored.append((information_criterion(2.0 * float(fit.cost), nominal.size, len(model)), model, fitted(fit.x)))
        self.factors, self.model = model_average(scored)
        self.posterior = [(float(w), s[2]) for w, s in zip(model_weights(scored), scored)]

    def estimate(self) -> dict:
        return {"mass_factor": float(self.factors[0]), "stiffness_factor": float(self.factors[1]),
                "leg_factor": float(self.factors[2])}
