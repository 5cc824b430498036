"""The generic hypothesize-and-verify engine: :func:`ransac` and :func:`required_iterations`.

One loop serves every model of :mod:`ransac.models` (and any user model that
follows :class:`ransac.models.base.Model`): draw a batch of minimal samples,
fit candidates to all of them at once (``model.minimal_fit``), score every
candidate on all data in one call, keep the best, stop adaptively. Samples are
drawn in batches (16, 32, ... 512) so that the per-sample cost of the Python
loop is small, but the stopping rule is evaluated sample by sample, exactly as
in a one-sample-at-a-time loop (see :func:`ransac`).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ransac._checks import as_points, check_choice, check_int, check_positive, check_probability, make_rng
from ransac._repr import result_repr
from ransac.models.base import valid_samples
from ransac.refine import REFINEMENTS, local_optimize, refine
from ransac.sampling import SAMPLERS, make_sampler, standard_required, standard_required_scalar
from ransac.scoring import SCORINGS, inlier_mask, score_models
from ransac.significance import MAX_NFA, significance

#: batch sizes grow geometrically from MIN_BATCH to MAX_BATCH samples
MIN_BATCH = 16
MAX_BATCH = 512
#: a pretest keeps a candidate when its inlier count k on the m test rows satisfies
#: k >= m w - PRETEST_SIGMAS sqrt(m w (1 - w)), w the current best inlier ratio
PRETEST_SIGMAS = 3.0
#: LO-RANSAC runs at most this many times per call
LO_MAX_RUNS = 50
#: after the first LO run, a new best model is locally optimised only when its inlier count
#: exceeds that of the last locally optimised model by this fraction (a new best with about the
#: same support mostly converges to the same refit; LO dominated the per-call time)
LO_MIN_GAIN = 0.05
#: a model may set ``lo_near_best = m`` (e.g. FundamentalModel(nonlinear=True)): then a batch with no new best
#: still has its lowest-cost candidate locally optimised when that raw cost is within (1 + m) times the best
#: (locally optimised) cost -- a raw hypothesis of a better basin seldom beats an LO-polished one of a worse
#: basin; at most this many such runs per call
LO_NEAR_MAX_RUNS = 10


@dataclass(repr=False)
class RansacResult:
    """Outcome of :func:`ransac`.

    ``model`` is the parameter array (``model.param_shape``), or None when ``success`` is False;
    ``inliers`` a bool mask (N,) of rows with residual <= threshold; ``num_inliers`` its count (the
    count ``message`` quotes); ``score`` the cost of ``model`` (lower is better: MSAC sum of
    min(r^2, t^2), or minus the inlier count for RANSAC scoring; inf without a model);
    ``num_iterations`` the number of minimal samples drawn until the stopping rule held;
    ``num_models`` the number of candidate models scored; ``stop_reason`` one of "converged",
    "max_iterations", "no_valid_model" (how the search ended); ``success`` whether a model is
    returned, with ``message`` saying why not and ``degenerate`` naming the data problem: None,
    "too_few_points" (fewer rows than a minimal sample) or "not_significant" (the best consensus
    is no better than chance, :mod:`ransac.significance`); ``time_s`` wall time of the call.
    """
    model: np.ndarray | None
    inliers: np.ndarray
    score: float
    num_inliers: int
    inlier_ratio: float
    num_iterations: int
    num_models: int
    stop_reason: str
    success: bool
    message: str
    time_s: float
    info: dict = field(default_factory=dict)
    degenerate: str | None = None

    #: the attribute that holds the model in the repr (subclasses name it: line, plane, H, ...)
    _model_attr = "model"

    def __repr__(self) -> str:
        names = ["success", self._model_attr, "num_inliers", "inlier_ratio", "num_iterations", "stop_reason"]
        if self.degenerate is not None:
            names.append("degenerate")
        return result_repr(self, names + ["message"])


def _required_float(w, s: int, p: float) -> np.ndarray:
    """log(1 - p) / log(1 - w^s) as floats (0 for w = 1, inf for w = 0), before rounding up."""
    return standard_required(w, s, p)


def required_iterations(inlier_ratio: float, sample_size: int, confidence: float,
                        max_iterations: int | None = None) -> int:
    """Number of minimal samples N needed to draw at least one all-inlier sample with probability p.

    Computes N = ceil(log(1 - p) / log(1 - w^s)) for inlier ratio w, sample size s and
    confidence p (the denominator evaluated as ``log1p(-w**s)``). w = 1 gives 0 (no
    further samples are needed); w = 0 (or w^s below float resolution) gives
    ``max_iterations`` when given, else ``sys.maxsize``. The result is clamped to
    ``max_iterations`` when that is given.
    """
    if isinstance(inlier_ratio, bool) or not np.isscalar(inlier_ratio) or not (0.0 <= inlier_ratio <= 1.0):
        raise ValueError(f"inlier_ratio must be a number in [0, 1], got {inlier_ratio!r}")
    s = check_int(sample_size, "sample_size", 1)
    p = check_probability(confidence, "confidence")
    cap = sys.maxsize if max_iterations is None else check_int(max_iterations, "max_iterations", 0)
    n = float(_required_float(float(inlier_ratio), s, p))
    if not math.isfinite(n) or n >= cap:
        return int(cap)
    return int(math.ceil(n))


#: the keyword options of :func:`ransac` (every one-call function passes them through)
ENGINE_OPTIONS = ("scoring", "confidence", "min_iterations", "max_iterations", "sampler", "scores",
                  "local_optimization", "lo_max_inlier_ratio", "refinement", "pretest", "batch_size", "seed",
                  "max_nfa")


def check_engine_options(kwargs: dict, function: str, taken=()) -> None:
    """TypeError naming ``function`` (not :func:`ransac`) for a keyword that is no engine option
    (``taken``: options that ``function`` sets itself or accepts under its own name)."""
    allowed = [k for k in ENGINE_OPTIONS if k not in taken]
    for key in kwargs:
        if key not in allowed:
            raise TypeError(f"{function}() got an unexpected keyword argument {key!r}; its engine options are "
                            f"{', '.join(allowed)}")


def _check_model(model):
    for attr in ("minimal_fit", "fit", "residuals"):
        if not callable(getattr(model, attr, None)):
            raise ValueError(f"model must provide a callable {attr}() (see ransac.models.base.Model); "
                             f"{type(model).__name__} does not")
    s = getattr(model, "sample_size", None)
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 1:
        raise ValueError(f"model.sample_size must be an integer >= 1, got {s!r}")
    shape = getattr(model, "param_shape", None)
    try:
        shape = tuple(int(x) for x in shape)
    except TypeError:
        raise ValueError(f"model.param_shape must be a tuple of ints, got {shape!r}") from None
    return int(s), shape


def _check_scores(scores, n):
    if scores is None:
        return None
    try:
        a = np.asarray(scores, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("scores must be a 1-D numeric array with one value per data row") from None
    if a.ndim != 1 or len(a) != n:
        raise ValueError(f"scores must have shape ({n},) (one value per data row), got shape {a.shape}")
    return a


def _per_sample_best(cost, owner, B):
    """For each of B samples: the lowest candidate cost (inf if none) and that candidate's index (-1)."""
    M = len(cost)
    best_cost = np.full(B, np.inf)
    best_idx = np.full(B, -1, dtype=np.int64)
    if M == 0:
        return best_cost, best_idx
    if M == 1 or (owner[1:] > owner[:-1]).all():      # at most one candidate per sample
        ok = np.isfinite(cost)
        best_cost[owner[ok]] = cost[ok]
        best_idx[owner[ok]] = np.nonzero(ok)[0]
        return best_cost, best_idx
    order = np.lexsort((np.arange(M), cost, owner))   # by owner, then cost, then candidate order
    o = owner[order]
    first = np.ones(M, dtype=bool)
    first[1:] = o[1:] != o[:-1]
    sel = order[first]
    ok = np.isfinite(cost[sel])
    best_cost[owner[sel[ok]]] = cost[sel[ok]]
    best_idx[owner[sel[ok]]] = sel[ok]
    return best_cost, best_idx


def ransac(data, model, threshold, *, scoring="msac", confidence=0.999, min_iterations=0,
           max_iterations=10000, sampler="uniform", scores=None, local_optimization=True,
           lo_max_inlier_ratio=1.0, refinement="ls", pretest=0, batch_size=None, seed=None,
           max_nfa=MAX_NFA) -> RansacResult:
    """Robustly fit ``model`` to ``data`` (N, d) by hypothesize-and-verify; returns a :class:`RansacResult`.

    threshold: inlier bound on ``model.residuals`` (same units, e.g. pixels); inliers have r <= t.
    scoring: "msac" (cost sum(min(r^2, t^2)), default), "ransac" (cost -#inliers) or "magsac" (MAGSAC++:
      cost sum rho(r), marginalised over noise scales up to the threshold, which is then the largest plausible
      inlier residual; the final "ls" refinement becomes sigma-consensus++ IRLS; :mod:`ransac.magsac`).
      Whatever the scoring, the returned inliers are r <= t (docs/thresholds.md).
    confidence: probability of having drawn one all-inlier sample when the loop stops (see the
      stopping rule below); min_iterations, max_iterations: bounds on the samples drawn.
    sampler: "uniform" or "prosac"; ``scores`` (N,) are per-datum quality values for PROSAC,
      higher is better (NaN ranks last; without scores the data are taken as sorted best first).
    local_optimization: LO-RANSAC refits (:func:`ransac.refine.local_optimize`) whenever a
      batch yields a new best model (at most LO_MAX_RUNS times; after the first run only when
      the new best has more than (1 + LO_MIN_GAIN) times the inliers of the last LO result).
    lo_max_inlier_ratio: LO only for a new best with at most this inlier ratio (at high ratios the
      loop stops after a few samples anyway, and a final refinement may do LO's work once).
    refinement: final refit on the consensus set: "ls", "huber", "cauchy", "tukey" or None
      (:func:`ransac.refine.refine`); kept only if its cost is not worse.
    pretest: m > 0 scores each candidate first on m random rows (fresh per batch) and fully
      scores only those whose inlier count k there satisfies k >= m w - 3 sqrt(m w (1 - w)),
      w = inlier ratio of the best model so far (all pass while there is none); 0 = off
      (and ignored when m >= N).
    batch_size: fixed samples per batch (default: growing 16 .. 512).
    seed: None, int or numpy.random.Generator; the same seed gives bit-identical results.
    max_nfa: the best model is returned (``success=True``) only if its number of false alarms,
      NFA = T * P[Binomial(N - s, p) >= k - s], is at most this (default 0.01); otherwise the result
      has success=False, degenerate="not_significant" and no model: the consensus is no better than
      what chance gives on structureless data (:mod:`ransac.significance`, where the rule and p are
      defined). None turns the test off. The test never changes the search or its random stream.

    Too few rows (N < ``model.sample_size``) is not an exception: the result has success=False,
    stop_reason "no_valid_model" and degenerate "too_few_points". Malformed arguments (wrong shape,
    NaN/inf, bad options) raise ValueError naming the argument.

    Stopping rule (exact despite batching): let w_k be the inlier ratio of the best model among
    the first k samples (after LO of earlier batches) and N(w) = :func:`required_iterations`
    (w, s, confidence). The loop stops at the first k with k >= max(N(w_k), min_iterations)
    ("converged") or k = max_iterations ("max_iterations"); ``num_iterations`` = k, and only
    the first k samples compete for the best model. With the PROSAC sampler N is the smaller of
    N(w) and PROSAC's own count over the best-ranked rows (maximality and non-randomness,
    :meth:`ransac.sampling.ProsacSampler.required_samples`). Within a batch the running best is walked
    in sample order; LO of a batch's new best runs once, after that walk. If no sample ever
    yields a model the result has success=False and stop_reason "no_valid_model".
    The engine may overwrite residual arrays returned by ``model.residuals``.
    """
    t_start = time.perf_counter()
    s, param_shape = _check_model(model)
    data_dim = getattr(model, "data_dim", None)
    data = as_points(data, "data", dim=data_dim)
    N = len(data)
    threshold = check_positive(threshold, "threshold")
    confidence = check_probability(confidence, "confidence")
    scoring = check_choice(scoring, "scoring", SCORINGS)
    sampler_name = check_choice(sampler, "sampler", SAMPLERS)
    if refinement is not None:
        check_choice(refinement, "refinement", REFINEMENTS)
    min_iterations = check_int(min_iterations, "min_iterations", 0)
    max_iterations = check_int(max_iterations, "max_iterations", 1)
    if min_iterations > max_iterations:
        raise ValueError(f"min_iterations ({min_iterations}) must not exceed max_iterations ({max_iterations})")
    pretest = check_int(pretest, "pretest", 0)
    if batch_size is not None:
        batch_size = check_int(batch_size, "batch_size", 1)
    if not isinstance(local_optimization, (bool, np.bool_)):
        raise ValueError(f"local_optimization must be True or False, got {local_optimization!r}")
    if (isinstance(lo_max_inlier_ratio, bool) or not isinstance(lo_max_inlier_ratio, (int, float, np.floating))
            or not 0.0 < lo_max_inlier_ratio <= 1.0):
        raise ValueError(f"lo_max_inlier_ratio must be in (0, 1], got {lo_max_inlier_ratio!r}")
    scores = _check_scores(scores, N)
    if max_nfa is not None:
        max_nfa = check_positive(max_nfa, "max_nfa")
    rng = make_rng(seed)
    if N < s:
        return RansacResult(model=None, inliers=np.zeros(N, dtype=bool), score=float("inf"), num_inliers=0,
                            inlier_ratio=0.0, num_iterations=0, num_models=0, stop_reason="no_valid_model",
                            success=False, message=f"too few points: {N} rows; {type(model).__name__} needs "
                                                   f"at least {s} (one minimal sample)",
                            time_s=time.perf_counter() - t_start, degenerate="too_few_points")
    smp = make_sampler(sampler_name, N, s, scores=scores, growth_max_samples=max_iterations)

    best_params = None
    best_fit = None                  # (fit rows, residuals) of best_params when LO produced it
    lo_count = -1                    # inlier count of the last locally optimised model
    best_cost = np.inf
    best_count = 0
    best_iteration = 0
    need = max_iterations            # samples needed under the current best: max(N(w), min_iterations), capped
    k = 0                            # samples drawn and used so far
    num_models = 0
    batches = lo_runs = lo_improved = pretest_rejected = near_runs = near_improved = 0
    lo_near = getattr(model, "lo_near_best", None)
    tested = 0                       # hypotheses of the samples used (and LO refits): T of the significance test
    t_fit = t_score = t_lo = 0.0
    grow = MIN_BATCH

    prosac = sampler_name == "prosac"
    best_req = math.inf              # samples the best model needs (sampler's criterion), before clamping

    def requirement(count, params):
        """Samples needed before stopping with this best model (float, may be inf)."""
        if prosac:
            return smp.required_samples(inlier_mask(model, params, data, threshold), confidence)
        return float(_required_float(count / N, s, confidence))

    def need_for(req):
        n_req = max(req, float(min_iterations))
        return max_iterations if n_req >= max_iterations else int(math.ceil(n_req))

    with np.errstate(all="ignore"):
        while k < need:
            B = batch_size if batch_size is not None else grow
            B = max(1, min(B, need - k))
            grow = min(grow * 2, MAX_BATCH)
            batches += 1
            samples = smp.draw(rng, k, B)

            t0 = time.perf_counter()
            ok = valid_samples(model, data, samples)
            if ok.all():
                models, owner = model.minimal_fit(data, samples)
            elif ok.any():
                idx = np.nonzero(ok)[0]
                models, owner = model.minimal_fit(data, samples[idx])
                owner = idx[np.asarray(owner, dtype=np.int64)]
            else:
                models, owner = np.empty((0, *param_shape)), np.empty(0, dtype=np.int64)
            models = np.asarray(models, dtype=np.float64).reshape((-1, *param_shape))
            owner = np.asarray(owner, dtype=np.int64).reshape(-1)
            if len(models):
                finite = np.isfinite(models.reshape(len(models), -1)).all(axis=1)
                if not finite.all():
                    models, owner = models[finite], owner[finite]
            t1 = time.perf_counter()
            t_fit += t1 - t0

            M = len(models)
            cost = np.full(M, np.inf)
            counts = None
            if M:
                cand = np.arange(M)
                if pretest and pretest < N:
                    sub = data.take(rng.integers(0, N, size=pretest), axis=0)   # m test rows, with replacement
                    _, k_sub = score_models(model, models, sub, threshold, scoring, counts=True)
                    w = best_count / N
                    bound = pretest * w - PRETEST_SIGMAS * math.sqrt(pretest * w * (1.0 - w))
                    cand = np.nonzero(k_sub >= bound)[0]
                    pretest_rejected += M - len(cand)
                # candidates costlier than the best cannot win: a model may stop scoring them
                if len(cand) == M:
                    cost, counts = score_models(model, models, data, threshold, scoring,
                                                counts=scoring == "ransac", bound=best_cost)
                elif len(cand):
                    c_c, n_c = score_models(model, models.take(cand, axis=0), data, threshold, scoring,
                                            counts=scoring == "ransac", bound=best_cost)
                    cost[cand] = c_c
                    if n_c is not None:
                        counts = np.zeros(M, dtype=np.int64)
                        counts[cand] = n_c
                num_models += len(cand)
            t_score += time.perf_counter() - t1

            if M == 0 or not cost.min() < best_cost:
                if (lo_near and M and local_optimization and best_params is not None and near_runs < LO_NEAR_MAX_RUNS
                        and np.isfinite(cost.min()) and cost.min() < (1.0 + lo_near) * best_cost):
                    # the best candidate of the batch is near the best: does its own basin go lower?
                    near_runs += 1
                    j = int(np.argmin(cost))
                    t_lo0 = time.perf_counter()
                    lo = local_optimize(model, data, models[j], threshold, scoring, float(cost[j]))
                    t_lo += time.perf_counter() - t_lo0
                    tested += int(lo.fits)
                    if lo.improved and lo.cost < best_cost:
                        near_improved += 1
                        best_params, best_cost, best_count = lo.params, lo.cost, lo.num_inliers
                        best_fit = (lo.info["fit_mask"], lo.info["residuals"])
                        best_iteration = k + int(owner[j]) + 1
                        best_req = requirement(best_count, best_params)
                        lo_count = best_count
                        need = need_for(best_req)
                k += B                       # no candidate beats the best: nothing to walk
                tested += M
                continue
            # walk the running best in sample order
            c_s, i_s = _per_sample_best(cost, owner, B)
            prev = np.minimum.accumulate(np.concatenate(([best_cost], c_s[:-1])))
            improves = np.nonzero(c_s < prev)[0]                      # samples that set a new best
            stop_at = B                                               # samples of this batch used
            if len(improves):
                cidx = i_s[improves]
                if counts is not None:
                    n_imp = counts[cidx]
                else:
                    _, n_imp = score_models(model, models[cidx], data, threshold, scoring, counts=True)
                # samples needed after each improvement, and the first position where it is met
                if prosac:
                    req_raw = [requirement(None, models[c]) for c in cidx]   # few: new bests only
                else:
                    req_raw = [standard_required_scalar(int(c) / N, s, confidence) for c in n_imp]
                # position j (0-based in batch, sample number k + j + 1) is under the last
                # improvement at or before j; before the first one it is under ``need`` (>= k + B)
                n_i = len(improves)
                for g in range(n_i):
                    bound = min(max(req_raw[g], float(min_iterations)), float(max_iterations))
                    j0 = int(improves[g])
                    j1 = int(improves[g + 1]) if g + 1 < n_i else B
                    first = max(j0, math.ceil(bound) - k - 1) if math.isfinite(bound) else j1
                    if first < j1:
                        stop_at = first + 1
                        break
                last = np.searchsorted(improves, stop_at - 1, side="right") - 1
                if last >= 0:
                    j = improves[last]
                    best_params = models[i_s[j]].copy()
                    best_cost = float(c_s[j])
                    best_count = int(n_imp[last])
                    best_iteration = k + int(j) + 1
                    best_req = float(req_raw[last])
                    best_fit = None
                    if (local_optimization and lo_runs < LO_MAX_RUNS
                            and best_count <= lo_max_inlier_ratio * N
                            and (lo_runs == 0 or best_count > (1.0 + LO_MIN_GAIN) * lo_count)):
                        lo_runs += 1
                        t_lo0 = time.perf_counter()
                        lo = local_optimize(model, data, best_params, threshold, scoring, best_cost)
                        t_lo += time.perf_counter() - t_lo0
                        tested += int(lo.fits)
                        if lo.improved:
                            lo_improved += 1
                            best_params, best_cost, best_count = lo.params, lo.cost, lo.num_inliers
                            best_fit = (lo.info["fit_mask"], lo.info["residuals"])
                            best_req = requirement(best_count, best_params)
                        lo_count = best_count
                    need = need_for(best_req)
            k += stop_at
            tested += M if stop_at == B else int(np.count_nonzero(owner < stop_at))
            if stop_at < B:
                break

    if best_params is None:
        stop_reason = "no_valid_model"
    elif k >= max(best_req, float(min_iterations)):
        stop_reason = "converged"
    else:
        stop_reason = "max_iterations"

    info = {"batches": batches, "lo_runs": lo_runs, "lo_improved": lo_improved, "lo_near_runs": near_runs,
            "lo_near_improved": near_improved,
            "best_iteration": best_iteration, "pretest_rejected": pretest_rejected,
            "scoring": scoring, "sampler": sampler_name, "time_minimal_fit_s": t_fit,
            "time_scoring_s": t_score, "time_lo_s": t_lo}

    if best_params is None:
        return RansacResult(model=None, inliers=np.zeros(N, dtype=bool), score=float("inf"), num_inliers=0,
                            inlier_ratio=0.0, num_iterations=k, num_models=num_models,
                            stop_reason="no_valid_model", success=False,
                            message=f"no valid model: none of the {k} minimal samples gave a model "
                                    f"(degenerate data for {type(model).__name__}?)",
                            time_s=time.perf_counter() - t_start, info=info)

    loop_count = best_count
    best_r = None if best_fit is None else best_fit[1]
    if refinement is not None:
        t_ref0 = time.perf_counter()
        fit_mask, fit_r = (None, None) if best_fit is None else best_fit
        with np.errstate(all="ignore"):
            ref = refine(model, data, best_params, threshold, method=refinement, scoring=scoring,
                         cost=best_cost, fit_mask=fit_mask, residuals=fit_r)
        info["refinement"] = {"method": refinement, "fits": ref.fits, "accepted": ref.improved,
                              "cost_before": best_cost, "cost_after": ref.cost,
                              "time_s": time.perf_counter() - t_ref0}
        if ref.improved and ref.cost <= best_cost:
            best_params, best_cost = ref.params, ref.cost
            best_r = ref.info.get("residuals")
    inliers = (inlier_mask(model, best_params, data, threshold) if best_r is None
               else best_r <= threshold)
    n_in = int(inliers.sum())
    info["loop_num_inliers"] = loop_count
    info["required_iterations"] = need_for(best_req)
    info["tested_hypotheses"] = tested
    msg = loop_message(stop_reason, k, max_iterations, confidence, n_in, N)
    if max_nfa is not None:
        sig = significance(model, best_params, data, threshold, n_in, tested)
        sig["max_nfa"] = max_nfa
        info["significance"] = sig
        if not sig["nfa"] <= max_nfa:
            sig["model"], sig["inliers"] = best_params, inliers
            return RansacResult(model=None, inliers=np.zeros(N, dtype=bool), score=float("inf"), num_inliers=0,
                                inlier_ratio=0.0, num_iterations=k, num_models=num_models,
                                stop_reason=stop_reason, success=False, message=not_significant_message(sig, N),
                                time_s=time.perf_counter() - t_start, info=info, degenerate="not_significant")
    return RansacResult(model=best_params, inliers=inliers, score=float(best_cost), num_inliers=n_in,
                        inlier_ratio=n_in / N, num_iterations=k, num_models=num_models,
                        stop_reason=stop_reason, success=True, message=msg,
                        time_s=time.perf_counter() - t_start, info=info)


def loop_message(stop_reason: str, num_iterations: int, max_iterations: int, confidence: float,
                 num_inliers: int, num_rows: int) -> str:
    """The message of a successful search, quoting the result's own inlier count."""
    if stop_reason == "converged":
        return f"converged after {num_iterations} samples ({num_inliers}/{num_rows} inliers)"
    return (f"stopped at max_iterations={max_iterations} before reaching confidence {confidence} "
            f"({num_inliers}/{num_rows} inliers)")


def not_significant_message(sig: dict, num_rows: int) -> str:
    """The message of a result whose best model failed the significance test (:mod:`ransac.significance`)."""
    return (f"not significant: the best model has {sig['num_inliers']}/{num_rows} inliers, about what chance "
            f"gives ({sig['chance_inliers']:.1f} expected of a random model, best of {sig['num_tests']} "
            f"tested; NFA {sig['nfa']:.2g} > max_nfa={sig['max_nfa']:g}); no model returned")
