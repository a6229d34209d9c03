"""Length-minimising optimisers for a curve under sampled clearance constraints.

One problem (:class:`CurveProblem`: a curve layout, the arm, the obstacles, the required
clearance and the constraint samples), two ways to solve it: scipy's SLSQP with the analytic
gradients of length and constraints, or a metaheuristic (PSO, GWO, WOA and the social spider
optimiser from mealpy; BOA, the butterfly optimiser, from opytimizer) on length plus a penalty
for every violated sampled constraint, with one starting population and one budget for all.
Either result is then certified over the whole curve by the caller
(:func:`planners.optimised._clearance.certify_curve`).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from harness.core.geometry import Obstacle
from harness.core.kinematics import Arm
from planners.optimised._clearance import tip_constraints
from planners.optimised._model import CurveModel

__all__ = [
    "METAHEURISTICS",
    "OPTIMIZERS",
    "OPTIMIZER_SOURCES",
    "CurveProblem",
    "OptimiserRun",
    "run_metaheuristic",
    "run_slsqp",
]

FloatArray = NDArray[np.float64]
WEIGHT_BOUNDS = (0.2, 5.0)
PENALTY_PER_CM = 1000.0
FEASIBLE_TOLERANCE_CM = 1e-6  # an SLSQP iterate this close to its constraints counts
MEALPY_MIN_EVALUATIONS = 10  # the smallest max_fe mealpy accepts
MEALPY_MIN_TIME_S = 0.1  # [s]: the smallest max_time mealpy accepts
_GLOBAL_RNG_LOCK = threading.Lock()  # one run at a time may own numpy's global generator
SLSQP_FTOL = 3e-4  # [cm]: the window minima make the tail slow; 5e-6 of a 65 cm path

# Name in a scenario file -> (module, class): the paper's metaheuristics, from mealpy and
# (BOA, which mealpy lacks) opytimizer; the module's top package picks the runner.
METAHEURISTICS: dict[str, tuple[str, str]] = {
    "pso": ("mealpy.swarm_based.PSO", "OriginalPSO"),
    "gwo": ("mealpy.swarm_based.GWO", "OriginalGWO"),
    "woa": ("mealpy.swarm_based.WOA", "OriginalWOA"),
    # The social spider optimiser; mealpy's "SSO" is the unrelated salp swarm optimiser.
    "sspidero": ("mealpy.swarm_based.SSpiderO", "OriginalSSpiderO"),
    # The butterfly optimisation algorithm of Arora and Singh (2019).
    "boa": ("opytimizer.optimizers.single_objective.swarm.boa", "BOA"),
}
OPTIMIZERS = ("slsqp", *METAHEURISTICS)
# Where each optimiser comes from, for the planners table.
OPTIMIZER_SOURCES: dict[str, str] = {
    "slsqp": "scipy.optimize.minimize(method='SLSQP') with analytic gradients",
    **{name: f"{module}.{cls}" for name, (module, cls) in METAHEURISTICS.items()},
}
OPTIMIZER_SOURCES["boa"] += (
    " (opytimizer 5.0.1; mealpy 3.0.3 has no BOA), seeded through numpy's global "
    "generator for the run, which is restored afterwards"
)


@dataclass(frozen=True)
class CurveProblem:
    """Minimise the curve's arc length subject to clearance along dense curve samples.

    The samples are grouped in windows of ``window`` consecutive parameters; each window
    constraint is the smallest value over one window, so a few constraints per obstacle
    follow the curve's local closest approach (their gradient is the gradient at the
    window's worst sample, as the envelope theorem gives for a smooth minimum).

    Attributes:
        model: the curve layout.
        arm: the arm.
        obstacles: the obstacles.
        required_cm: clearance to keep at the samples [cm] (the scenario's margin plus the
            safety margin the certification needs between samples).
        samples: curve parameters where the constraints are evaluated, shape (W * window,).
        window: samples per window.
        lower: lower bounds of theta, shape (D,).
        upper: upper bounds of theta, shape (D,).
        active: which window constraints SLSQP imposes, shape (W, G) (None: all). Leaving
            out those far from binding keeps its subproblems small; the caller checks every
            sample afterwards and certifies the whole curve.
    """

    model: CurveModel
    arm: Arm
    obstacles: Sequence[Obstacle]
    required_cm: float
    samples: FloatArray
    window: int
    lower: FloatArray
    upper: FloatArray
    active: NDArray[np.bool_] | None = None
    _cache: dict[str, object] = field(default_factory=dict, repr=False, compare=False)

    def _memo(self, key: str, make: Callable[[], object]) -> Any:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def quad_basis(self) -> tuple[FloatArray, FloatArray]:
        """Basis matrices at the arc-length quadrature nodes (computed once)."""
        return self._memo("quad", lambda: self.model.basis(self.model.quadrature.u))

    @property
    def sample_basis(self) -> tuple[FloatArray, FloatArray]:
        """Basis matrices at every constraint sample (computed once)."""
        return self._memo("samples", lambda: self.model.basis(self.samples))

    @property
    def _imposed(self) -> tuple[NDArray[np.intp], NDArray[np.bool_], tuple[FloatArray, FloatArray]]:
        """Windows that hold an imposed constraint, their column mask, their samples' basis."""

        def make() -> object:
            n_windows = self.samples.size // self.window
            g = len(self.obstacles) + 5
            active = np.ones((n_windows, g), bool) if self.active is None else self.active
            used = np.flatnonzero(active.any(axis=1))
            rows = (used[:, None] * self.window + np.arange(self.window)).ravel()
            nb, dnb = self.sample_basis
            return used, active[used], (nb[rows], dnb[rows])

        return self._memo("imposed", make)

    def length(self, theta: FloatArray) -> float:
        """Arc length [cm]."""
        return self.model.length(theta, self.quad_basis)

    def length_and_gradient(self, theta: FloatArray) -> tuple[float, FloatArray]:
        """Arc length [cm] and its gradient, shape (D,)."""
        return self.model.length_and_gradient(theta, self.quad_basis)

    def sample_constraints(self, theta: FloatArray) -> FloatArray:
        """Every constraint at every sample, shape (K, G) [cm]; >= 0 when satisfied."""
        xy = self.model.points(theta, self.sample_basis[0])
        return tip_constraints(
            self.arm, self.obstacles, xy, self.required_cm, gradient=False
        ).values

    def window_constraints(self, theta: FloatArray) -> FloatArray:
        """Every window constraint, shape (W, G) [cm]."""
        values = self.sample_constraints(theta)
        return values.reshape(-1, self.window, values.shape[1]).min(axis=1)

    def _imposed_values(self, theta: FloatArray) -> FloatArray:
        _, _, basis = self._imposed
        xy = self.model.points(theta, basis[0])
        values = tip_constraints(self.arm, self.obstacles, xy, self.required_cm, gradient=False)
        return values.values.reshape(-1, self.window, values.values.shape[1])

    def constraints(self, theta: FloatArray) -> FloatArray:
        """The imposed window constraints, flattened, shape (C,) [cm]."""
        _, mask, _ = self._imposed
        return self._imposed_values(theta).min(axis=1)[mask]

    def constraints_and_jacobian(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The imposed window constraints and their Jacobian by theta, (C,) and (C, D)."""
        _, mask, (nb, dnb) = self._imposed
        per_sample = self._imposed_values(theta)
        n_used, _, g = per_sample.shape
        worst = per_sample.argmin(axis=1)  # (U, G)
        rows = (np.arange(n_used)[:, None] * self.window + worst)[mask]
        cols = np.broadcast_to(np.arange(g), (n_used, g))[mask]
        values = per_sample.min(axis=1)[mask]
        picked, where = np.unique(rows, return_inverse=True)
        jets = self.model.jets(theta, (nb[picked], dnb[picked]))
        tc = tip_constraints(self.arm, self.obstacles, jets.point, self.required_cm)
        grad = tc.gradient[where, cols]  # (C, 2)
        return values, np.einsum("ci,cid->cd", grad, jets.d_point[where])

    def violation(self, theta: FloatArray) -> float:
        """Sum of the constraint violations over all samples [cm]; 0 when all hold."""
        return float(np.sum(np.maximum(-self.sample_constraints(theta), 0.0)))

    def worst(self, theta: FloatArray) -> float:
        """The smallest constraint value over all samples [cm] (negative: violated)."""
        return float(self.sample_constraints(theta).min())


@dataclass(frozen=True)
class OptimiserRun:
    """The outcome of one optimiser run.

    Attributes:
        theta: the best parameters found, shape (D,).
        length_cm: their arc length [cm].
        violation_cm: their summed sampled constraint violation [cm].
        iterations: optimiser iterations (SLSQP steps or metaheuristic epochs).
        evaluations: objective evaluations.
        time_s: wall-clock time [s].
        history: (time [s] since the start, best feasible length [cm]) at each improvement.
        message: the optimiser's own status line.
    """

    theta: FloatArray
    length_cm: float
    violation_cm: float
    iterations: int
    evaluations: int
    time_s: float
    history: tuple[tuple[float, float], ...]
    message: str


class _OutOfTime(Exception):
    """Raised from SLSQP's callback to stop it when the budget is spent."""


class _Memo:
    """Caches the constraints and Jacobian of the last theta (SLSQP asks for both)."""

    def __init__(self, problem: CurveProblem) -> None:
        self.problem = problem
        self.key: bytes = b""
        self.value: tuple[FloatArray, FloatArray] = (np.zeros(0), np.zeros((0, 0)))

    def __call__(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        key = np.asarray(theta, dtype=float).tobytes()
        if key != self.key:
            self.key, self.value = key, self.problem.constraints_and_jacobian(theta)
        return self.value


def run_slsqp(
    problem: CurveProblem, theta0: FloatArray, *, max_iterations: int, budget_s: float
) -> OptimiserRun:
    """Minimise length under the sampled constraints with SLSQP and analytic gradients.

    Args:
        problem: the problem.
        theta0: starting parameters, shape (D,).
        max_iterations: SLSQP iteration limit.
        budget_s: wall-clock budget [s]; the run stops at the first iteration past it.
    """
    t0 = time.perf_counter()
    memo = _Memo(problem)
    history: list[tuple[float, float]] = []
    count = {"evals": 0, "iters": 0}
    x0 = np.clip(theta0, problem.lower, problem.upper)
    best = {"theta": x0}
    imposed = problem.constraints(x0).size > 0
    constraints = (
        [{"type": "ineq", "fun": lambda th: memo(th)[0], "jac": lambda th: memo(th)[1]}]
        if imposed
        else []
    )
    bounds = list(zip(problem.lower, problem.upper, strict=True))

    def fun(theta: FloatArray) -> tuple[float, FloatArray]:
        count["evals"] += 1
        return problem.length_and_gradient(theta)

    def step(theta: FloatArray) -> None:
        count["iters"] += 1
        if not imposed or memo(theta)[0].min() >= -FEASIBLE_TOLERANCE_CM:
            best["theta"] = np.array(theta)
            history.append((time.perf_counter() - t0, problem.length(theta)))
        if time.perf_counter() - t0 > budget_s:
            raise _OutOfTime

    message = ""
    try:
        with warnings.catch_warnings():
            # SLSQP warns when a line-search step grazes a bound; the bounds still hold.
            warnings.simplefilter("ignore", RuntimeWarning)
            result = minimize(
                fun,
                x0,
                jac=True,
                method="SLSQP",
                bounds=bounds,
                constraints=constraints,
                callback=step,
                options={"maxiter": max_iterations, "ftol": SLSQP_FTOL},
            )
        theta = np.asarray(result.x, dtype=float)
        message = str(result.message)
    except _OutOfTime:
        theta = best["theta"]
        message = "budget spent"
    return OptimiserRun(
        theta=theta,
        length_cm=problem.length(theta),
        violation_cm=problem.violation(theta),
        iterations=count["iters"],
        evaluations=count["evals"],
        time_s=time.perf_counter() - t0,
        history=tuple(history),
        message=message,
    )


class _PenaltyObjective:
    """Length plus the penalty; counts evaluations, keeps the best theta and the history."""

    def __init__(self, problem: CurveProblem, theta0: FloatArray) -> None:
        self.problem = problem
        self.t0 = time.perf_counter()
        self.evaluations = 0
        self.best_length = np.inf
        self.best_fitness = np.inf
        self.best_theta = np.clip(theta0, problem.lower, problem.upper)
        self.history: list[tuple[float, float]] = []

    def __call__(self, theta: FloatArray) -> float:
        """Length [cm] plus :data:`PENALTY_PER_CM` times the summed violation [cm]."""
        theta = np.asarray(theta, dtype=float).ravel()  # opytimizer passes shape (D, 1)
        self.evaluations += 1
        length = self.problem.length(theta)
        violation = self.problem.violation(theta)
        fitness = length + PENALTY_PER_CM * violation
        if violation == 0.0 and length < self.best_length:
            self.best_length = length
            self.history.append((time.perf_counter() - self.t0, length))
        if fitness < self.best_fitness:
            self.best_fitness = fitness
            self.best_theta = theta.copy()
        return fitness

    def spent(self, evaluations: int, budget_s: float) -> bool:
        """Whether the evaluation count or the wall-clock budget [s] is used up."""
        return self.evaluations >= evaluations or time.perf_counter() - self.t0 >= budget_s


def load_optimiser(name: str) -> None:
    """Import the library of optimiser ``name`` now: mealpy takes about 3 s to import, which
    must not fall inside a run's budget, nor be paid again by every process forked after it."""
    if name in METAHEURISTICS:
        importlib.import_module(METAHEURISTICS[name][0])


@dataclass(frozen=True)
class _Budget:
    """The limits every metaheuristic stops on, checked after each epoch."""

    epochs: int
    evaluations: int
    budget_s: float


def _run_mealpy(
    name: str, objective: _PenaltyObjective, start: FloatArray, budget: _Budget, seed: int
) -> int:
    """Run a mealpy optimiser from ``start``, shape (P, D); returns the epochs run."""
    from mealpy import FloatVar  # type: ignore[import-untyped]

    module, cls = METAHEURISTICS[name]
    problem = objective.problem
    model = getattr(importlib.import_module(module), cls)(
        epoch=budget.epochs, pop_size=start.shape[0]
    )
    model.solve(
        {
            "obj_func": objective,
            "bounds": FloatVar(lb=problem.lower, ub=problem.upper),
            "minmax": "min",
            "log_to": None,
        },
        termination={
            "max_epoch": budget.epochs,
            # mealpy refuses fewer than 10 evaluations or 0.1 s; one epoch of >= 5 agents
            # after the first evaluation already makes 10, the time may overrun to 0.1 s.
            "max_fe": max(budget.evaluations, MEALPY_MIN_EVALUATIONS),
            "max_time": max(budget.budget_s, MEALPY_MIN_TIME_S),
        },
        starting_solutions=start,
        seed=seed,
    )
    return len(model.history.list_global_best_fit)


@contextlib.contextmanager
def _quiet_opytimizer() -> Iterator[None]:
    """Silence opytimizer's loggers (INFO to stdout and to ./opytimizer.log) for one run.

    They are raised to WARNING and put back afterwards; with no record emitted, the file
    handler (opened lazily) never creates its log file.
    """
    loggers = [
        logger
        for name, logger in logging.Logger.manager.loggerDict.items()
        if (name == "opytimizer" or name.startswith("opytimizer."))
        and isinstance(logger, logging.Logger)
    ]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


@contextlib.contextmanager
def _global_numpy_seed(seed: int) -> Iterator[None]:
    """Seed numpy's global generator (opytimizer draws only from it) and restore it after.

    A lock keeps two such runs in one process (threaded workers) from sharing the stream.
    """
    with _GLOBAL_RNG_LOCK:
        state = np.random.get_state()
        np.random.seed(seed)
        try:
            yield
        finally:
            np.random.set_state(state)


def _run_opytimizer(
    name: str, objective: _PenaltyObjective, start: FloatArray, budget: _Budget, seed: int
) -> int:
    """Run an opytimizer optimiser from ``start``, shape (P, D); returns the epochs run.

    The stopping rule is this module's own (so no tqdm bar is made): the epoch count, the
    evaluations or the wall-clock budget, whichever comes first, checked after each epoch
    as mealpy does (the first evaluation of the population counts, as in mealpy).
    """
    from opytimizer import Opytimizer  # type: ignore[import-untyped]
    from opytimizer.core import Function  # type: ignore[import-untyped]
    from opytimizer.core.stopping import _StoppingCriterion  # type: ignore[import-untyped]
    from opytimizer.spaces import SearchSpace  # type: ignore[import-untyped]

    class Spent(_StoppingCriterion):  # type: ignore[misc]
        """Stops on the shared budget; its progress-bar hooks stay the base class's no-ops."""

        def should_stop(self, opt: Any) -> bool:
            done = int(opt.total_iterations)
            # At least one epoch, as mealpy, which checks its limits only after an epoch.
            return done >= budget.epochs or (
                done >= 1 and objective.spent(budget.evaluations, budget.budget_s)
            )

    module, cls = METAHEURISTICS[name]
    optimizer_cls = getattr(importlib.import_module(module), cls)
    problem = objective.problem
    with _quiet_opytimizer(), _global_numpy_seed(seed):
        space = SearchSpace(
            n_agents=start.shape[0],
            n_variables=start.shape[1],
            n_objectives=1,
            lower_bound=problem.lower.tolist(),
            upper_bound=problem.upper.tolist(),
        )
        for agent, theta in zip(space.agents, start, strict=True):
            agent.position = theta[:, None].copy()  # the shared start, shape (D, 1)
        runner = Opytimizer(space, optimizer_cls(), Function(objective))
        runner.start([Spent()])
        return int(runner.total_iterations)


_RUNNERS = {"mealpy": _run_mealpy, "opytimizer": _run_opytimizer}


def run_metaheuristic(
    problem: CurveProblem,
    theta0: FloatArray,
    name: str,
    *,
    epochs: int,
    evaluations: int,
    population: int,
    budget_s: float,
    seed: int,
) -> OptimiserRun:
    """Minimise length plus a penalty on violated sampled constraints with a metaheuristic.

    Every optimiser of :data:`METAHEURISTICS` gets the same objective, the same starting
    population (``theta0`` and ``population - 1`` points drawn uniformly in the bounds from
    ``seed``) and the same limits; its own generator gets the same seed, so a run that ends on
    its epoch or evaluation count repeats exactly.

    Args:
        problem: the problem.
        theta0: the seed parameters, shape (D,).
        name: a key of :data:`METAHEURISTICS`.
        epochs: epochs (iterations) to run at most.
        evaluations: objective evaluations at most (checked after each epoch, so the last
            epoch may run past it); the same for every optimiser, whatever its evaluations
            per epoch.
        population: population size.
        budget_s: wall-clock budget [s], checked after each epoch as well.
        seed: random seed.
    """
    objective = _PenaltyObjective(problem, theta0)
    rng = np.random.default_rng(seed)
    start = rng.uniform(problem.lower, problem.upper, size=(population, problem.lower.size))
    start[0] = objective.best_theta
    library = METAHEURISTICS[name][0].partition(".")[0]
    epochs_run = _RUNNERS[library](
        name, objective, start, _Budget(epochs, evaluations, budget_s), seed
    )
    theta = objective.best_theta
    return OptimiserRun(
        theta=theta,
        length_cm=problem.length(theta),
        violation_cm=problem.violation(theta),
        iterations=epochs_run,
        evaluations=objective.evaluations,
        time_s=time.perf_counter() - objective.t0,
        history=tuple(objective.history),
        message=f"{name}: {epochs_run} epochs",
    )
