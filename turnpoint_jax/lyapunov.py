"""The Lyapunov function along recorded rollouts: how V changes from one step to the next, and why.

Eq. 7 speaks about the unsaturated law (Eq. 4) in continuous time, toward a via pose that moves with
(v_nv, w_nv). A rollout differs: the command is held for a control period (zero-order hold), the margins
(``turn_hold``, the clearance brake) and the robot's speed and acceleration limits change it, and the via
pose is planned afresh at every step. This module splits the change of V over each recorded step
k -> k + 1 exactly into two parts (docs/lyapunov.md derives all of it):

- **the motion**: over one period the robot moves with the applied command (v, w) (exact unicycle motion)
  and the reference moves with (v_nv, w_nv) from the via pose q_k, to q'_k:
  ``dv_motion = V(p_{k+1}, q'_k) - V(p_k, q_k)``; this is the change Eq. 7 speaks about;
- **the re-planning**: the next step plans a new via pose q_{k+1} in place of q'_k:
  ``dv_replan = V(p_{k+1}, q_{k+1}) - V(p_{k+1}, q'_k)``.

On a step whose applied command is the law's, Taylor's theorem with the second derivative of V along the
held motion bounds the motion's change (``hold_bound``):

    dv_motion <= dt * V'_Eq7 + M dt^2 / 2,
    M = u^2 + a (|d| + u dt) + (w_nv - w)^2 / k2,   a = |v w| + |v_nv w_nv|,   u = |u0| + a dt,

with |d| the robot's distance to the via pose and u0 = v h - v_nv h_nv their relative velocity (h, h_nv
the two headings' unit vectors) at the step's start. Every step on which V rises is given
one cause (``CAUSES``): the larger of the two parts decides between the motion and the re-planning; a
rise of the motion goes to the first stage that changed the law's command (``turn_hold``, the brake, the
robot's limits), and a rise of the law's own motion within the bound is the hold's ``discretisation``.
A rise of the law's motion beyond the bound is ``law``: it would contradict Eq. 7 (the tests assert that
it never happens). A rise of the re-planning is a ``mode switch`` where the search's mode changed from
step k to k + 1, ``re-planning`` otherwise.

Host-side numpy in float64, over the records of ``simulate(..., SimConfig(record=True))``, for a planner
with turning points (``Planner.turning_points``). The records hold the true pose, so the check refuses
rollouts with pose noise (the law saw an estimate); with command noise the wheels' error counts with the
robot's limits.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from turnpoint_jax.types import Gains, SimConfig, StepRecord

#: The causes of a rise of V from one step to the next, in the order of ``LyapunovSteps.cause``'s codes.
CAUSES = ("discretisation", "re-planning", "mode switch", "turn_hold", "brake", "limits", "law")
DISCRETISATION, REPLANNING, MODE_SWITCH, TURN_HOLD, BRAKE, LIMITS, LAW = range(len(CAUSES))
NO_RISE = -1  # ``LyapunovSteps.cause`` of a step on which V did not rise

#: A change of V below ATOL + RTOL * V is float32 rounding of the recorded poses, not a rise [m^2].
ATOL, RTOL = 1e-6, 1e-5
#: Two commands closer than this are the same (float32 rounding of the recorded ones) [m/s, rad/s].
SAME_COMMAND = 1e-5


class LyapunovSteps(NamedTuple):
    """Per-step analysis of recorded rollouts (arrays (..., T - 1) over the records' leading axes)."""

    counted: np.ndarray  # bool: the step ran (not done at its start) and has a next record
    v: np.ndarray  # V (Eq. 6) at the step's start
    dv: np.ndarray  # V at the next step's start minus V at this one's
    dv_motion: (
        np.ndarray
    )  # the motion's part (the robot with the applied command, the reference with (v_nv, w_nv))
    dv_replan: np.ndarray  # the re-planning's part (dv - dv_motion)
    law: np.ndarray  # bool: the applied command is the law's (nothing changed it)
    bound: np.ndarray  # the zero-order-hold bound on dv_motion had the law's command been applied
    cause: np.ndarray  # int: index into CAUSES of a rise, NO_RISE where V did not rise


def unicycle(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """(..., 3) pose after dt of constant (v, w): exact unicycle motion (float64)."""
    x, y, th = pose[..., 0], pose[..., 1], pose[..., 2]
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)
    return np.stack([x + chord * np.cos(th + half), y + chord * np.sin(th + half), th + w * dt], axis=-1)


def error(pose: np.ndarray, via: np.ndarray) -> np.ndarray:
    """(..., 3) Eq. 2's tracking error of ``via`` seen from ``pose`` (float64; e3 wrapped to [-pi, pi))."""
    dx, dy = via[..., 0] - pose[..., 0], via[..., 1] - pose[..., 1]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    e3 = np.mod(via[..., 2] - pose[..., 2] + np.pi, 2.0 * np.pi) - np.pi
    return np.stack([c * dx + s * dy, -s * dx + c * dy, e3], axis=-1)


def value(e: np.ndarray, k2) -> np.ndarray:
    """Eq. 6: V = (e1^2 + e2^2) / 2 + (1 - cos e3) / k2."""
    return 0.5 * (e[..., 0] ** 2 + e[..., 1] ** 2) + (1.0 - np.cos(e[..., 2])) / k2


def eq7(e: np.ndarray, v_nv: np.ndarray, gains: Gains) -> np.ndarray:
    """Eq. 7: V' = -k1 e1^2 - (v_nv / k2) (k3 exp|e3| + k4) sin^2 e3, the closed loop's rate."""
    k1, k2, k3, k4 = (float(gains.k1), float(gains.k2), float(gains.k3), float(gains.k4))
    e1, e3 = e[..., 0], e[..., 2]
    return -k1 * e1**2 - (v_nv / k2) * (k3 * np.exp(np.abs(e3)) + k4) * np.sin(e3) ** 2


def hold_bound(
    e: np.ndarray, v: np.ndarray, w: np.ndarray, v_nv: np.ndarray, w_nv: np.ndarray, k2, dt: float
) -> np.ndarray:
    """M: a bound on |d^2 V / dt^2| over a period in which the robot holds (v, w) and the reference holds
    (v_nv, w_nv), from the error ``e`` at the period's start (docs/lyapunov.md derives it)."""
    turning = np.abs(v * w) + np.abs(v_nv * w_nv)  # how fast the relative velocity can change
    u0_sq = v**2 - 2.0 * v * v_nv * np.cos(e[..., 2]) + v_nv**2
    u = np.sqrt(np.maximum(u0_sq, 0.0)) + turning * dt  # the largest relative speed over the period
    reach = np.hypot(e[..., 0], e[..., 1]) + u * dt  # the farthest the via pose can be over the period
    return u**2 + turning * reach + (w_nv - w) ** 2 / k2


def _close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b) <= SAME_COMMAND * (1.0 + np.abs(b))


def analyse(records: StepRecord, gains: Gains, cfg: SimConfig) -> LyapunovSteps:
    """Each recorded step's change of V, split into the motion and the re-planning, with its cause.

    Args:
      records: ``StepRecord`` with a time axis (T, ...) or (B, T, ...) (``simulate`` with records).
      gains: the gains the rollouts ran with (one set).
      cfg: their configuration (``cfg.robot.dt``; no pose noise).

    Raises:
      ValueError: the rollouts had pose noise, or the records have fewer than two steps.
    """
    if cfg.robot.pose_noise_xy > 0.0 or cfg.robot.pose_noise_heading > 0.0:
        raise ValueError("the Lyapunov check reads the true pose: run the rollouts without pose noise")
    f = {name: np.asarray(getattr(records, name), np.float64) for name in StepRecord._fields}
    if f["pose"].ndim < 2 or f["pose"].shape[-2] < 2:
        raise ValueError("the Lyapunov check needs records of two steps or more (a time axis)")
    dt, k2 = float(cfg.robot.dt), float(gains.k2)
    now = {name: a[..., :-1] if name not in ("pose", "via") else a[..., :-1, :] for name, a in f.items()}
    pose_next, via_next = f["pose"][..., 1:, :], f["via"][..., 1:, :]
    mode, mode_next = f["mode"][..., :-1], f["mode"][..., 1:]

    e = error(now["pose"], now["via"])
    v0 = value(e, k2)
    moved_robot = unicycle(now["pose"], now["v"], now["w"], dt)
    moved_via = unicycle(now["via"], now["v_nv"], now["w_nv"], dt)
    after_motion = value(error(moved_robot, moved_via), k2)
    v1 = value(error(pose_next, via_next), k2)
    dv, dv_motion = v1 - v0, after_motion - v0
    dv_replan = dv - dv_motion

    applied_is_cmd = _close(now["v"], now["v_cmd"]) & _close(now["w"], now["w_cmd"])
    held = ~_close(now["w_cmd"], now["w_law"])
    braked = ~_close(now["v_cmd"], now["v_law"])
    law = applied_is_cmd & ~held & ~braked
    m = hold_bound(e, now["v"], now["w"], now["v_nv"], now["w_nv"], k2, dt)
    bound = dt * eq7(e, now["v_nv"], gains) + 0.5 * m * dt**2
    tol = ATOL + RTOL * np.maximum(v0, v1)

    motion_cause = np.select(
        [held, braked, ~applied_is_cmd, dv_motion > bound + tol],
        [TURN_HOLD, BRAKE, LIMITS, LAW],
        DISCRETISATION,
    )
    replan_cause = np.where(mode_next != mode, MODE_SWITCH, REPLANNING)
    cause = np.where(dv_motion >= dv_replan, motion_cause, replan_cause)
    counted = f["done"][..., :-1] == 0.0
    cause = np.where(counted & (dv > tol), cause, NO_RISE)
    return LyapunovSteps(counted, v0, dv, dv_motion, dv_replan, law, bound, cause.astype(np.int64))


def summary(steps: LyapunovSteps) -> dict[str, object]:
    """Counts over the counted steps: how many, how many V fell or stayed on, the rises by cause, and the
    law's steps and the largest excess of their motion over the bound (negative: within it everywhere)."""
    counted = steps.counted
    rises = steps.cause[counted]
    law = counted & steps.law
    excess = (steps.dv_motion - steps.bound)[law]
    return {
        "steps": int(counted.sum()),
        "not_rising": int(np.sum(rises == NO_RISE)),
        "rises": {name: int(np.sum(rises == code)) for code, name in enumerate(CAUSES)},
        "law_steps": int(law.sum()),
        "law_max_excess": float(excess.max()) if excess.size else None,
    }


def summary_line(counts: dict[str, object]) -> str:
    """``summary``'s counts in one line, as ``turnpoint run`` prints them."""
    n = counts["steps"]
    causes = ", ".join(f"{name} {k}" for name, k in counts["rises"].items() if k)
    falls = f"falls or holds on {counts['not_rising']} of {n} steps"
    return falls + (f"; rises: {causes}" if causes else "; never rises")
