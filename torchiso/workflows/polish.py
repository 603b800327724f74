"""Gradient polishing of a population: projected Adam in the box, keeping only what improves.

The role of the ``polish`` step of ``scipy.optimize.differential_evolution``: a population search
finds good basins, then a few hundred gradient steps on a smooth objective finish each point.
:func:`polish` runs Adam on every row of ``x (*batch, M, D)`` at once, with a step size relative to
the box (``lr`` a fraction of ``upper - lower`` per coordinate), decaying from ``lr`` to zero on a
cosine over ``steps``; every iterate is clamped into ``[lower, upper]``; each row's best is tracked
under ``keep`` (default: ``objective`` itself), so a returned row is never worse under ``keep``
than the row given; a row whose value or gradient is not finite stops and keeps its best point.
An optional ``feasible`` criterion is asked at the end only, at :data:`CHECKPOINTS` checkpoints.
Rows are assumed independent: the gradient of the summed values is each row's own gradient.

Key choice: the cosine decay, chosen from measurement. The measurement, the per-row guarantees and
the feasibility guard: docs/MODEL.md, "Gradients and the smooth cost", "The polish step".
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch

from ..core.box import Bound, Box

Objective = Callable[[torch.Tensor], torch.Tensor]
#: a feasibility criterion: points ``(K, D)`` -> bool ``(K,)``, each point judged on its own
Criterion = Callable[[torch.Tensor], torch.Tensor]

#: the step-size schedules :func:`polish` knows; each maps progress ``t/steps`` in [0, 1) to a factor
LR_DECAYS = ("cosine", "exponential", "constant")

# Adam's moment decays and epsilon, as torch.optim.Adam's defaults; eps acts on gradients measured
# in box units (gradient times box width), so it does not depend on the scale of the box either
_BETA1, _BETA2, _EPS = 0.9, 0.999, 1e-8
# the exponential schedule ends at this fraction of lr
_EXP_FINAL = 1e-3
#: equal parts of the schedule whose ends are the guard's checkpoints, where it keeps fallback
#: candidates (the best so far and the iterate): enough to fall back close to where a row turned
#: infeasible, few enough that the one call of a costly criterion on them stays cheap (at most
#: 2 x 7 points a failing row)
CHECKPOINTS = 8


@dataclass
class PolishResult:
    """Outcome of :func:`polish`.

    ``x (*batch, M, D)`` the polished points, ``f (*batch, M)`` their values under ``keep`` (NaN
    kept as evaluated), ``improved (*batch, M)`` whether a row changed (strictly lower under
    ``keep`` than the input row), ``steps`` gradient steps taken (fewer than asked if every row
    stopped), ``seconds`` wall time.

    With a ``feasible`` criterion, bool ``(*batch, M)``: ``feasible`` whether the returned row
    passes (where it fails, so did the input row), ``truncated`` whether the input row passed, the
    best visited point failed and an earlier, passing one was returned, ``refused`` whether the
    input row passed, the best visited point failed and no passing one was lower, so the input row
    was returned. All three are ``None`` without a criterion.
    """

    x: torch.Tensor
    f: torch.Tensor
    improved: torch.Tensor
    steps: int
    seconds: float
    feasible: torch.Tensor | None = None
    truncated: torch.Tensor | None = None
    refused: torch.Tensor | None = None


def polish(
    objective: Objective,
    x: torch.Tensor,
    lower: Bound,
    upper: Bound,
    *,
    steps: int = 200,
    lr: float = 0.01,
    lr_decay: str = "cosine",
    keep: Objective | None = None,
    feasible: Criterion | None = None,
) -> PolishResult:
    """Polish ``x (*batch, M, D)`` by projected Adam on ``objective: (*batch, M, D) -> (*batch, M)``.

    ``objective`` must be differentiable in ``x``; ``keep`` (default ``objective``) decides which
    visited point each row returns and need not be differentiable. ``lower``/``upper`` broadcast to
    ``(*batch, D)``; ``x`` must lie inside them. ``lr`` is the first step size as a fraction of the
    box width; ``lr_decay`` one of ``"cosine"`` (default), ``"exponential"`` (to ``lr * 1e-3``) or
    ``"constant"``. Each step costs one evaluation of ``objective`` with its gradient, plus one of
    ``keep`` when given; one more evaluation scores the last iterate.

    ``feasible`` (optional) maps points ``(K, D)`` to bool ``(K,)``, each point on its own; a row
    whose input passes then returns a point that passes (docs/MODEL.md, "The polish step"). It is called
    once on the rows' ends; where an end fails, once more on their inputs and once on the
    fallback candidates of those whose input passes.
    """
    _check_arguments(objective, x, steps, lr, lr_decay, keep)
    if feasible is not None and not callable(feasible):
        raise ValueError(f"feasible must be callable or None, got {type(feasible).__name__}")
    box = Box(lower, upper, dim=x.shape[-1], batch_shape=x.shape[:-2], device=x.device, dtype=x.dtype)
    if tuple(box.batch_shape) != tuple(x.shape[:-2]):
        raise ValueError(
            f"lower/upper have batch shape {tuple(box.batch_shape)} but x has {tuple(x.shape[:-2])}"
        )
    lo, hi = box.lower.unsqueeze(-2), box.upper.unsqueeze(-2)  # (*batch, 1, D)
    outside = (x < lo) | (x > hi)
    if outside.any():
        i = int(outside.reshape(-1).nonzero()[0])
        raise ValueError(f"x must lie in [lower, upper]: x={x.reshape(-1)[i].item():g} at flat index {i}")
    width = hi - lo

    start = time.perf_counter()
    x0 = x.detach()
    best_x = x0.clone()
    best_key = None  # values under keep with NaN as +inf, (*batch, M)
    best_f = None
    first_key = first_f = None
    m = torch.zeros_like(x0)
    v = torch.zeros_like(x0)
    active = torch.ones(x0.shape[:-1], dtype=torch.bool, device=x0.device)  # rows still moving
    cur = x0.clone()
    taken = 0

    def record(point: torch.Tensor, kf: torch.Tensor) -> None:
        nonlocal best_x, best_key, best_f, first_key, first_f
        key = torch.nan_to_num(kf, nan=math.inf)
        if best_key is None:
            best_key, best_f, first_key, first_f = key, kf, key, kf
            return
        better = key < best_key
        best_x = torch.where(better.unsqueeze(-1), point, best_x)
        best_f = torch.where(better, kf, best_f)
        best_key = torch.where(better, key, best_key)

    marks = _checkpoints(lr_decay, steps) if feasible is not None else set()
    candidates: list[tuple[torch.Tensor, torch.Tensor]] = []  # (points, keys) for the guard

    scored = False  # whether ``cur`` has been scored under keep since it last moved
    for t in range(steps):
        leaf = cur.clone().requires_grad_(True)
        with torch.enable_grad():
            f = _call(objective, "objective", leaf)
            if not f.requires_grad:
                raise ValueError("objective is not differentiable in x (its value has no gradient); "
                                 "give a smooth surrogate as objective and the true one as keep")
            (grad,) = torch.autograd.grad(f.sum(), leaf, allow_unused=True)
        f = f.detach()
        if grad is None:  # the objective does not depend on x: nothing to descend
            grad = torch.zeros_like(leaf)
        kf = f if keep is None else _score(keep, "keep", cur)
        # the first iterate is the input row itself, so the input's score is the baseline
        record(cur if t else x0, kf)
        scored = True
        if t in marks:
            candidates.append((best_x, best_key))
            candidates.append((cur, torch.nan_to_num(kf, nan=math.inf)))
        # a row with a non-finite value or gradient stops here; it keeps its best point
        active = active & torch.isfinite(f) & torch.isfinite(grad).all(-1)
        if not active.any():
            break
        g = torch.where(active.unsqueeze(-1), grad * width, torch.zeros_like(grad))
        m.mul_(_BETA1).add_(g, alpha=1 - _BETA1)
        v.mul_(_BETA2).addcmul_(g, g, value=1 - _BETA2)
        m_hat = m / (1 - _BETA1 ** (t + 1))
        v_hat = v / (1 - _BETA2 ** (t + 1))
        rate = lr * _schedule(lr_decay, t, steps)
        step = rate * width * m_hat / (v_hat.sqrt() + _EPS)
        moved = torch.clamp(cur - step, lo, hi)
        cur = torch.where(active.unsqueeze(-1), moved, cur)
        scored = False
        taken = t + 1
    if not scored:  # no steps asked, or the last step's point has not been scored yet
        name = "objective" if keep is None else "keep"
        record(cur, _score(keep or objective, name, cur))
    improved = best_key < first_key
    if feasible is None:
        return PolishResult(best_x, best_f, improved, taken, time.perf_counter() - start)
    return _guarded(feasible, x0, first_f, first_key, best_x, best_f, best_key, candidates, taken,
                    start)


def _guarded(
    feasible: Criterion, x0: torch.Tensor, first_f: torch.Tensor, first_key: torch.Tensor,
    best_x: torch.Tensor, best_f: torch.Tensor, best_key: torch.Tensor,
    candidates: list[tuple[torch.Tensor, torch.Tensor]], taken: int, start: float,
) -> PolishResult:
    """The guarded outcome (docs/MODEL.md, "The polish step"). The criterion is asked of every row's
    end; of the input only where an improved end fails (elsewhere the input's verdict changes
    nothing); of the candidates only where the input passes and the end fails: one call each, at
    most three."""
    ok_end = _passes(feasible, best_x.reshape(-1, best_x.shape[-1])).reshape(best_key.shape)
    ok0 = ok_end.clone()
    ask = ~ok_end & (best_key < first_key)  # a row that did not move returns its input
    ok0[ask] = _passes(feasible, x0[ask])
    failing = ok0 & ~ok_end  # rows whose input passes and whose best visited point fails
    truncated = torch.zeros_like(failing)
    x, f, key = best_x, best_f, best_key
    if failing.any() and candidates:
        cx = torch.stack([c[0] for c in candidates])  # (C, *batch, M, D)
        ck = torch.stack([c[1] for c in candidates])  # (C, *batch, M)
        # worth a check: lower than the input, not the failed end, not a repeat of the candidate
        # before it (the best so far often stands still between checkpoints)
        useful = failing & (ck < first_key) & (ck != best_key)
        useful[1:] &= ck[1:] != ck[:-1]
        passing = torch.full_like(ck, math.inf)
        passing[useful] = torch.where(_passes(feasible, cx[useful]), ck[useful], math.inf)
        low, pick = passing.min(0)
        truncated = failing & torch.isfinite(low)
        chosen = cx.gather(0, pick[None, ..., None].expand(1, *x0.shape)).squeeze(0)
        # a candidate's key is keep's value itself: it is finite, so never a NaN kept as +inf
        x = torch.where(truncated.unsqueeze(-1), chosen, x)
        f = torch.where(truncated, low.to(f.dtype), f)
        key = torch.where(truncated, low, key)
    refused = failing & ~truncated
    x = torch.where(refused.unsqueeze(-1), x0, x)
    f = torch.where(refused, first_f, f)
    key = torch.where(refused, first_key, key)
    return PolishResult(x, f, key < first_key, taken, time.perf_counter() - start,
                        feasible=ok_end | failing, truncated=truncated, refused=refused)


def _passes(feasible: Criterion, points: torch.Tensor) -> torch.Tensor:
    """The criterion on ``points (K, D)`` as bool ``(K,)`` on their device (K = 0: no call)."""
    if not points.shape[0]:
        return torch.zeros(0, dtype=torch.bool, device=points.device)
    ok = feasible(points)
    ok = torch.as_tensor(ok, device=points.device)
    if tuple(ok.shape) != (points.shape[0],):
        raise ValueError(f"feasible must return shape ({points.shape[0]},) (one bool a point), "
                         f"got {tuple(ok.shape)}")
    return ok.to(torch.bool)


def _checkpoints(kind: str, steps: int) -> set[int]:
    """The steps (in ``1..steps-1``) that split the schedule's summed step sizes into
    :data:`CHECKPOINTS` equal parts: where the guard keeps its candidates."""
    total, cum, marks = sum(_schedule(kind, t, steps) for t in range(steps)), 0.0, set()
    k = 1
    for t in range(steps):
        while k < CHECKPOINTS and cum >= k * total / CHECKPOINTS:
            marks.add(t)
            k += 1
        cum += _schedule(kind, t, steps)
    marks.discard(0)
    return marks


def _schedule(kind: str, t: int, steps: int) -> float:
    """The factor of ``lr`` at step ``t`` of ``steps``: 1 at the first step, decaying after."""
    if kind == "constant":
        return 1.0
    progress = t / steps
    if kind == "cosine":
        return 0.5 * (1.0 + math.cos(math.pi * progress))
    return _EXP_FINAL ** progress


def _score(fn: Objective, name: str, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return _call(fn, name, x).detach()


def _call(fn: Objective, name: str, x: torch.Tensor) -> torch.Tensor:
    f = fn(x)
    if not isinstance(f, torch.Tensor) or tuple(f.shape) != tuple(x.shape[:-1]):
        got = tuple(f.shape) if isinstance(f, torch.Tensor) else type(f).__name__
        raise ValueError(f"{name} must return shape {tuple(x.shape[:-1])} (*batch, M), got {got}")
    return f


def _check_arguments(
    objective: object, x: object, steps: object, lr: object, lr_decay: object, keep: object
) -> None:
    if not callable(objective):
        raise ValueError(f"objective must be callable, got {type(objective).__name__}")
    if keep is not None and not callable(keep):
        raise ValueError(f"keep must be callable or None, got {type(keep).__name__}")
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"x must be a tensor (*batch, M, D), got {type(x).__name__}")
    if x.ndim < 2 or x.shape[-1] < 1 or x.shape[-2] < 1:
        raise ValueError(f"x must have shape (*batch, M, D) with M, D >= 1, got {tuple(x.shape)}")
    if not x.is_floating_point():
        raise ValueError(f"x must be floating point, got {x.dtype}")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps must be a non-negative integer, got {steps!r}")
    if isinstance(lr, bool) or not isinstance(lr, int | float) or not math.isfinite(lr) or lr <= 0:
        raise ValueError(f"lr must be a finite number > 0, got {lr!r}")
    if lr_decay not in LR_DECAYS:
        raise ValueError(f"lr_decay must be one of {', '.join(LR_DECAYS)}, got {lr_decay!r}")
