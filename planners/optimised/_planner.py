"""The shared planner behind ``bezier_opt`` and ``nurbs_opt``: seed, optimise, certify.

1. Seed: the reference path (the ``shortest`` planner's tip path, or one given to the
   constructor) fitted by least squares (:meth:`CurveModel.fit`).
2. Optimise: SLSQP with analytic gradients, or a metaheuristic with a penalty (mealpy's
   PSO, GWO, WOA, social spider; opytimizer's BOA), on the arc length under the clearance
   constraints at ``constraint_samples`` windows of ``WINDOW`` curve samples, each kept
   ``margin_cm`` above ``[task] min_clearance_cm``.
   SLSQP imposes only the windows within ``SCREEN_CM`` of binding; if a left-out sample
   comes to bind, it screens again from its result.
3. Certify the result at every point of the curve (:func:`certify_curve`); if it fails,
   double the margin and the samples and optimise again from the last result, up to
   ``MAX_ROUNDS`` rounds in all. A curve that is never certified is no path.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from harness.core.fields import MAX_SAMPLES
from planners import BudgetTracker, Found, NoPath, Planner, PlanningError, SampledPath, Solution
from planners.optimised._blas import single_blas_thread
from planners.optimised._clearance import CurveCertificate, certify_curve
from planners.optimised._model import CurveModel
from planners.optimised._optimise import (
    METAHEURISTICS,
    OPTIMIZERS,
    WEIGHT_BOUNDS,
    CurveProblem,
    OptimiserRun,
    load_optimiser,
    run_metaheuristic,
    run_slsqp,
)

if TYPE_CHECKING:
    from harness.core.fields import Fields
    from harness.core.scenario import Scenario

__all__ = ["OptimisedCurvePlanner", "ReferenceFn", "shortest_reference"]

FloatArray = NDArray[np.float64]
ReferenceFn = Callable[["Scenario"], FloatArray]
MAX_ROUNDS = 6
DEFAULT_SAMPLES = 1001
DEFAULT_CONSTRAINT_SAMPLES = 32  # windows
DEFAULT_MARGIN_CM = 0.02
DEFAULT_EPOCHS = 1000
DEFAULT_EVALUATIONS = 300
DEFAULT_POPULATION = 15
DEFAULT_SEARCH_RADIUS_CM = 4.0
SLSQP_ITERATIONS = 100
#: Bounds on the options (see :meth:`OptimisedCurvePlanner.common_options`). Epochs and
#: evaluations: a metaheuristic run of hours at about a millisecond an evaluation;
#: population: the evaluations of ten epochs at most; constraint windows: doubled by each
#: of MAX_ROUNDS rounds, 1,024 make 262,144 samples an evaluation in the last; search radius
#: and margin: the paper's 100 cm workspace width and half its 20 cm link.
MAX_EPOCHS = 100_000
MAX_EVALUATIONS = 10_000_000
MAX_POPULATION = 10_000
MAX_CONSTRAINT_SAMPLES = 1024
MAX_SEARCH_RADIUS_CM = 100.0
MAX_MARGIN_CM = 10.0
WINDOW = 8  # samples per constraint window
SCREEN_CM = 1.5  # SLSQP imposes only the sampled constraints this close to binding


def shortest_reference(scenario: Scenario) -> FloatArray:
    """The tip path of the scenario's reference, the ``shortest`` planner, shape (N, 2) [cm].

    Raises:
        PlanningError: no ``shortest`` planner is installed.
    """
    from harness.core.fields import Fields
    from planners import planner_class

    try:
        cls = planner_class("shortest")
    except KeyError:
        raise PlanningError(
            "the optimised curves are seeded from the 'shortest' planner, which is not installed"
        ) from None
    planner = cls.from_fields("shortest", Fields({}, file=None, path="planners.shortest"))
    return np.asarray(planner.solve(scenario, budget_s=10.0, seed=0).path.xy, dtype=float)


class OptimisedCurvePlanner(Planner):
    """A curve whose interior control points and weights minimise length under clearance.

    Scenario inputs common to ``bezier_opt`` and ``nurbs_opt``:

    - ``optimizer``: one of :data:`OPTIMIZERS`, default ``"slsqp"`` (``"boa"`` runs
      opytimizer's butterfly optimiser, the others mealpy's);
    - for the metaheuristics: ``evaluations`` (objective evaluations, default 300),
      ``epochs`` (default 1000; the run stops at whichever comes first), ``population``
      (default 15, >= 5) and ``search_radius_cm`` (how far from the seed a control point may
      move [cm], default 4);
    - ``constraint_samples``: windows of 8 curve samples where the clearance is imposed
      (default 32); ``margin_cm``: extra clearance at those samples so the certificate can
      close between them [cm] (default 0.02); ``samples``: points of the returned path;
    - work budgets: ``budget_iterations`` (SLSQP steps or metaheuristic epochs, summed over
      the rounds; each round gets at most what is left) and ``budget_checks`` (the counted
      clearance samples, ``evaluations x constraint samples`` plus the certificate's
      intervals), judged after every optimiser round and certificate. The rounds are work
      too: a curve not certified in ``MAX_ROUNDS`` rounds is a work-budget NoPath.
    """

    kind = "optimised"  # overridden by each planner module
    work_units = ("checks", "iterations")

    def __init__(
        self,
        name: str,
        *,
        optimizer: str,
        epochs: int = DEFAULT_EPOCHS,
        evaluations: int = DEFAULT_EVALUATIONS,
        population: int = DEFAULT_POPULATION,
        search_radius_cm: float = DEFAULT_SEARCH_RADIUS_CM,
        constraint_samples: int = DEFAULT_CONSTRAINT_SAMPLES,
        margin_cm: float = DEFAULT_MARGIN_CM,
        samples: int = DEFAULT_SAMPLES,
        reference: ReferenceFn | None = None,
    ) -> None:
        super().__init__(name)
        if optimizer not in OPTIMIZERS:
            raise ValueError(
                f"optimizer must be one of {', '.join(OPTIMIZERS)} (got {optimizer!r})"
            )
        if (optimizer in METAHEURISTICS) == self.deterministic:
            raise ValueError(
                f"{type(self).__name__} is {'' if self.deterministic else 'not '}deterministic"
                f" but optimizer {optimizer!r} is {'' if optimizer == 'slsqp' else 'not '}: "
                "build it with the planner module's factory"
            )
        self.optimizer = optimizer
        load_optimiser(optimizer)  # here, before any budget starts
        self.epochs = epochs
        self.evaluations = evaluations
        self.population = population
        self.search_radius_cm = search_radius_cm
        self.constraint_samples = constraint_samples
        self.margin_cm = margin_cm
        self.samples = samples
        self.reference: ReferenceFn = reference or shortest_reference
        self.curve: Any = None
        self.certificate: CurveCertificate | None = None

    # -- what each planner module defines -------------------------------------------------
    def model(self, scenario: Scenario) -> CurveModel:
        """The curve layout for this scenario (start and goal fixed)."""
        raise NotImplementedError

    def layout_inputs(self) -> dict[str, Any]:
        """The layout's own inputs (degree, or order and number of points)."""
        raise NotImplementedError

    # -- reading the table ----------------------------------------------------------------
    @staticmethod
    def common_options(fields: Fields) -> dict[str, Any]:
        """Read the options of :class:`OptimisedCurvePlanner` from a planner table."""
        optimizer = fields.string("optimizer", "slsqp")
        if optimizer not in OPTIMIZERS:
            fields.fail("optimizer", f"must be one of {', '.join(OPTIMIZERS)}", optimizer)
        margin = fields.number("margin_cm", DEFAULT_MARGIN_CM, positive=True, maximum=MAX_MARGIN_CM)
        return {
            "optimizer": optimizer,
            "epochs": fields.integer("epochs", DEFAULT_EPOCHS, minimum=1, maximum=MAX_EPOCHS),
            "evaluations": fields.integer(
                "evaluations", DEFAULT_EVALUATIONS, minimum=1, maximum=MAX_EVALUATIONS
            ),
            "population": fields.integer(
                "population", DEFAULT_POPULATION, minimum=5, maximum=MAX_POPULATION
            ),
            "search_radius_cm": fields.number(
                "search_radius_cm",
                DEFAULT_SEARCH_RADIUS_CM,
                positive=True,
                maximum=MAX_SEARCH_RADIUS_CM,
            ),
            "constraint_samples": fields.integer(
                "constraint_samples",
                DEFAULT_CONSTRAINT_SAMPLES,
                minimum=8,
                maximum=MAX_CONSTRAINT_SAMPLES,
            ),
            "margin_cm": margin,
            "samples": fields.integer("samples", DEFAULT_SAMPLES, minimum=2, maximum=MAX_SAMPLES),
        }

    def inputs(self) -> dict[str, Any]:
        """The layout, the optimiser and its options, and the optimised curve once solved."""
        out: dict[str, Any] = {
            **self.layout_inputs(),
            "optimizer": self.optimizer,
            "constraint_samples": self.constraint_samples,
            "margin_cm": self.margin_cm,
            "samples": self.samples,
        }
        if self.optimizer in METAHEURISTICS:
            out |= {
                "epochs": self.epochs,
                "evaluations": self.evaluations,
                "population": self.population,
                "search_radius_cm": self.search_radius_cm,
            }
        if self.curve is not None:
            out |= {
                "control_points_cm": self.curve.control_points.tolist(),
                "weights": self.curve.weights.tolist(),
                "knot_vector": self.curve.knots.tolist(),
            }
        return out

    # -- solving --------------------------------------------------------------------------
    def _problem(
        self, scenario: Scenario, model: CurveModel, theta0: FloatArray, required: float, k: int
    ) -> CurveProblem:
        (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
        m = model.n_free_points
        pad = scenario.arm.reach
        lo_pts = np.tile([x0 - pad, y0 - pad], m)
        hi_pts = np.tile([x1 + pad, y1 + pad], m)
        if self.optimizer in METAHEURISTICS:
            lo_pts = np.maximum(lo_pts, theta0[: 2 * m] - self.search_radius_cm)
            hi_pts = np.minimum(hi_pts, theta0[: 2 * m] + self.search_radius_cm)
        lower = np.concatenate([lo_pts, np.full(m, WEIGHT_BOUNDS[0])])
        upper = np.concatenate([hi_pts, np.full(m, WEIGHT_BOUNDS[1])])
        lo, hi = model.domain
        problem = CurveProblem(
            model=model,
            arm=scenario.arm,
            obstacles=scenario.obstacles,
            required_cm=required,
            samples=np.linspace(lo, hi, k * WINDOW),
            window=WINDOW,
            lower=lower,
            upper=upper,
        )
        if self.optimizer != "slsqp":
            return problem
        return dataclasses.replace(problem, active=problem.window_constraints(theta0) < SCREEN_CM)

    def _optimise(
        self,
        problem: CurveProblem,
        theta0: FloatArray,
        budget_s: float,
        seed: int,
        *,
        iterations_left: int | None = None,
        evaluations_left: int | None = None,
    ) -> OptimiserRun:
        """One optimiser round, its iterations and evaluations capped by what is left."""

        def cap(n: int) -> int:
            return n if iterations_left is None else min(n, iterations_left)

        if self.optimizer == "slsqp":
            return run_slsqp(
                problem, theta0, max_iterations=cap(SLSQP_ITERATIONS), budget_s=budget_s
            )
        evaluations = self.evaluations
        if evaluations_left is not None:
            evaluations = max(1, min(evaluations, evaluations_left))
        return run_metaheuristic(
            problem,
            theta0,
            self.optimizer,
            epochs=cap(self.epochs),
            evaluations=evaluations,
            population=self.population,
            budget_s=budget_s,
            seed=seed,
        )

    def solve(self, scenario: Scenario, *, budget_s: float, seed: int) -> Solution:
        """Seed, optimise and certify the curve (see the module docstring and
        :meth:`Planner.solve`).

        OpenBLAS runs on one thread meanwhile (:func:`single_blas_thread`).
        """
        with single_blas_thread():
            return super().solve(scenario, budget_s=budget_s, seed=seed)

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Seed, optimise and certify the curve within ``tracker``'s budget.

        Raises:
            NoPath: ``"budget"`` when no certified curve was found in ``MAX_ROUNDS`` rounds
                or within the work budget (kind "work") or within the wall clock (kind
                "time"); the reference's own reason when it has no path.
        """
        self.curve, self.certificate = None, None
        try:
            reference = self.reference(scenario)
        except NoPath as e:
            raise NoPath(self.name, e.reason, f"no reference path to seed from: {e}") from e
        t_ref = tracker.elapsed_s()
        model = self.model(scenario)
        theta = model.fit(reference)
        seed_length = model.length(theta, model.basis(model.quadrature.u))
        required = float(scenario.min_clearance_cm)
        margin, k = self.margin_cm, self.constraint_samples
        history: list[tuple[float, float]] = []
        iterations = evaluations = rounds = 0
        cert_time = 0.0
        cert: CurveCertificate | None = None
        run: OptimiserRun | None = None
        checks = 0  # clearance samples of the rounds so far, and certificate intervals
        ended = "work"  # what ends the loop without a certified curve: its rounds, or time
        for _ in range(MAX_ROUNDS):
            left = tracker.time_left_s()
            if left <= 0.0:
                ended = "time"
                break
            if tracker.out_of_work(checks=checks, iterations=iterations):
                break
            iterations_left = tracker.iterations_left(iterations)
            checks_left = tracker.checks_left(checks)
            rounds += 1
            problem = self._problem(scenario, model, theta, required + margin, k)
            t_run = tracker.elapsed_s()
            run = self._optimise(
                problem,
                theta,
                left,
                seed,
                iterations_left=iterations_left,
                evaluations_left=None if checks_left is None else checks_left // (k * WINDOW),
            )
            for t, length in run.history:
                if not history or length < history[-1][1]:
                    history.append((t_run + t, length))
            iterations += run.iterations
            evaluations += run.evaluations
            checks += run.evaluations * k * WINDOW
            tracker.check(checks=checks, iterations=iterations)
            theta = run.theta
            if problem.worst(theta) < -0.5 * margin:
                continue  # a sample left out by the screening came to bind: screen again
            t_cert = time.perf_counter()
            cert = certify_curve(model, theta, scenario.arm, scenario.obstacles, required)
            cert_time += time.perf_counter() - t_cert
            checks += cert.intervals
            tracker.check(checks=checks, iterations=iterations)
            if cert.ok:
                break
            margin, k = 2.0 * margin, 2 * k
        if cert is None or run is None or not cert.ok:
            why = cert.reason if cert is not None else "no optimiser round fitted the budget"
            if ended == "work" and cert is not None and rounds == MAX_ROUNDS:
                why = f"not certified in {MAX_ROUNDS} rounds ({why})"
            tracker.fail(
                ended, checks=checks, iterations=iterations, why=f"{self.optimizer}: {why}"
            )
        if not history or run.length_cm < history[-1][1]:
            history.append((tracker.elapsed_s(), run.length_cm))  # the certified result itself
        certified = cert

        def sample() -> SampledPath:
            """The certified curve, kept on the planner, at ``samples`` points."""
            self.curve, self.certificate = model.curve(theta), certified
            lo, hi = model.domain
            u = np.linspace(lo, hi, self.samples)
            xy = self.curve.evaluate(u)
            xy[0], xy[-1] = scenario.start, scenario.goal
            return SampledPath(u, xy)

        return Found(
            sample,
            checks=checks,
            iterations=iterations,
            states=0,
            history=tuple(history),
            extra={
                "reference_time_s": t_ref,
                "certificate_time_s": cert_time,
                "seed_length_cm": seed_length,
                "length_cm": run.length_cm,
                "certified_clearance_cm": cert.lower_bound_cm,
                "certificate_intervals": float(cert.intervals),
                "margin_cm": margin,
                "constraint_samples": float(k),
                "evaluations": float(evaluations),
                "rounds": float(rounds),
            },
        )
