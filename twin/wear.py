"""Online wear ledger per actuator: travel, reversals, rainflow fatigue, RMS torque, winding heat, bearing life.

Hot path of a 500 Hz simulation: per-sample figures are numpy reductions over a (T, n) chunk; Python
touches only actuators whose chunk confirms a turning point. State: O(n) plus the rainflow residues.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import rainflow
from scipy.linalg import expm

from twin.atomic import atomic_write_bytes, atomic_write_text

# Assumption: servo noise on the joint angle stays below 1 mrad; dithering smaller than this
# is no reversal and no motion cycle.
ANGLE_DEADBAND_RAD = 1e-3
# Assumption: torque wiggles below 1 % of the rated torque are left out of the rainflow count;
# a cycle of range 0.01 * S_ref adds (0.01)^3 = 1e-6 of a reference cycle's damage (m = 3).
TORQUE_DEADBAND_FRAC = 0.01
# The modal thermal recurrence scales by lambda^-k inside a block; capping that growth at e^5
# keeps the rounding error near 1e-14 relative, whatever the time constants.
_MAX_GROWTH, _MAX_BLOCK = 5.0, 1024
# Turning points enter the ASTM pass 16 at a time: each pass re-walks the residue, so batching
# amortises the walk. Batches are cut from the turning-point sequence, never at chunk
# boundaries, so the closed counts stay bit-identical across chunkings.
RAINFLOW_BATCH = 16
_WINDOW = 256  # samples searched at a time for the next turn of one column
LIFE = ("miner_damage", "bearing_consumed")
BUDGET_SHARE_NOTE = (
    "A budget share is use per hour / budget per hour, the budget being the actuator's service plan"
    " (its family's, models/ameca/README.md): 1.0 = on budget, > 1 = wearing faster than the service plan"
    " allows (bold); Miner damage and bearing life are budgeted at one life per service interval.")
RESOURCES = LIFE + ("travel_rad", "reversals", "motion_cycles")


@dataclass(frozen=True)
class WearBudget:
    """A service plan: what an actuator may consume per hour of interviewing. A budget share is
    use per hour / budget per hour: 1.0 = on budget, > 1 = wearing faster than the plan allows.
    ``plan`` names whose plan it is (an actuator family; models/ameca/README.md gives each
    family's numbers and why)."""

    # Assumption: hours of interviewing between planned services.
    service_interval_h: float = 2000.0
    # Assumption: 1 rad/s of average joint travel, a busy but sustainable expressive head.
    travel_rad_per_h: float = 3600.0
    # Assumption: two direction changes per second on average (nods, glances, lip motion).
    reversals_per_h: float = 7200.0
    # Assumption: one skin/cable stretch cycle per second, 7.2e6 per 2000 h interval, under
    # the ~1e7 flex life commonly quoted for silicone skin and flexing cables.
    motion_cycles_per_h: float = 3600.0
    plan: str = "default"

    def __post_init__(self) -> None:
        if not isinstance(self.plan, str) or not self.plan:
            raise ValueError("WearBudget.plan must be a non-empty string")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "plan" and not (math.isfinite(value) and value > 0):
                raise ValueError(f"WearBudget.{f.name} must be finite and > 0, got {value!r}")

    def per_hour(self) -> dict[str, float]:
        """Per-hour budget per resource; a life resource may use its whole life per service interval."""
        life = 1.0 / self.service_interval_h
        return {"miner_damage": life, "bearing_consumed": life, "travel_rad": self.travel_rad_per_h,
                "reversals": self.reversals_per_h, "motion_cycles": self.motion_cycles_per_h}


@dataclass(frozen=True)
class ActuatorRating:
    name: str
    rated_torque_nm: float            # continuous torque rating at the joint
    gear_ratio: float                 # motor revolutions per joint revolution
    torque_constant_nm_per_a: float   # motor side
    winding_resistance_ohm: float
    c_winding_j_per_k: float          # two-node thermal model (PR2-style)
    c_housing_j_per_k: float
    r_winding_housing_k_per_w: float
    r_housing_ambient_k_per_w: float
    rated_life_h: float               # gear/bearing life L_n at rated torque and rated speed
    rated_speed_rad_s: float          # joint side
    sn_exponent: float = 3.0          # Basquin exponent m (assumption: bearing-like 3)
    sn_cycles_ref: float = 1e7        # N_ref cycles at S_ref (assumption)
    sn_range_ref_nm: float | None = None  # S_ref, torque range; None -> 2 * rated_torque_nm
    ambient_c: float = 25.0           # assumption: indoor interview room
    derate_c: float = 50.0            # moteus-style derating onset (REFERENCES.md)
    limit_c: float = 80.0             # Dynamixel default temperature limit (REFERENCES.md)
    budget: WearBudget | None = None  # this actuator's service plan; None: the summary's budget

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("ActuatorRating.name must be a non-empty string")
        if self.budget is not None and not isinstance(self.budget, WearBudget):
            raise ValueError(f"actuator {self.name!r}: budget must be a WearBudget or None")
        for f in fields(self):
            field, value = f.name, getattr(self, f.name)
            if field in ("name", "ambient_c", "derate_c", "limit_c", "budget") or value is None:
                continue
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"actuator {self.name!r}: {field} must be finite and > 0, got {value!r}")
        if not all(map(math.isfinite, (self.ambient_c, self.derate_c, self.limit_c))):
            raise ValueError(f"actuator {self.name!r}: ambient_c, derate_c and limit_c must be finite")
        if not self.ambient_c < self.derate_c <= self.limit_c:
            raise ValueError(f"actuator {self.name!r}: need ambient_c < derate_c <= limit_c")

    @property
    def s_ref_nm(self) -> float:
        """S-N reference range; by default a full reversal at the rated torque."""
        return self.sn_range_ref_nm if self.sn_range_ref_nm is not None else 2.0 * self.rated_torque_nm


def _cycles(series: list[float]) -> list[tuple]:
    """ASTM E1049-85 cycles (range, mean, count, i1, i2) of a turning-point series."""
    if len(series) == 2:  # rainflow 3.2 yields nothing for a 2-point series
        a, b = series
        return [(abs(a - b), 0.5 * (a + b), 0.5, 0, 1)]
    return list(rainflow.extract_cycles(series))


def _advance(residue: list[float], points: list[float]) -> tuple[list[tuple], list[float]]:
    """Continue the ASTM count over new confirmed turning points: (final cycles, new residue).

    Re-feeding the residue reproduces it without emitting anything (its ranges strictly shrink),
    so residue + points is an exact continuation of the stream. All that the algorithm emits
    before its closing pass is final: full cycles and the start-point half cycles (keeping the
    latter as residue would add a point per cycle of a steady oscillation). The closing pass is
    the trailing chain of half cycles, with strictly shrinking ranges, that ends at the last
    point; its points are the new residue.
    """
    series = residue + points
    cycles = _cycles(series)
    j, first, prev, tail = len(cycles), len(series) - 1, -1.0, []
    while j:
        rng, _mean, count, i1, i2 = cycles[j - 1]
        if count != 0.5 or i2 != first or rng <= prev:
            break
        tail.append(i2)
        prev, first, j = rng, i1, j - 1
    return cycles[:j], [series[i] for i in [first] + tail[::-1]]


class _Hysteresis:
    """Turning points of each column with a deadband h, exact across chunk boundaries.

    Per column: sign s (+1 tracks a running max, -1 a running min), m = s * running extreme,
    the start point r and `fresh` (no turning point yet). A turning point is confirmed once the
    signal retreats more than h from the extreme. A fresh column starts tracking upwards from r;
    while fresh, a candidate within h of r only flips the direction (dithering at the start),
    so the first turning point lies more than h from the start point.
    """

    def __init__(self, h: np.ndarray) -> None:
        self.h, self.s, self.m = h, np.ones(h.size), np.zeros(h.size)
        self.r, self.fresh = np.zeros(h.size), np.ones(h.size, dtype=bool)

    def start(self, x0: np.ndarray) -> None:
        self.r[:], self.m[:] = x0, x0

    def scan(self, x: np.ndarray) -> dict[int, list[float]]:
        """Confirmed turning points of a (T, m) chunk: {column: values in time order}."""
        y = x * self.s
        run = np.maximum.accumulate(y, axis=0)
        np.maximum(run, self.m, out=run)
        trig = run - y > self.h
        self.m[:] = run[-1]
        if not trig.any():  # the common case: nothing turned in this chunk
            return {}
        k = np.flatnonzero(trig.any(axis=0))
        first = trig[:, k].argmax(axis=0)
        turns = zip(k.tolist(), first.tolist(), run[first, k].tolist(), strict=True)
        return {c: self._follow(x[:, c], c, t, v) for c, t, v in turns}

    def _follow(self, x: np.ndarray, c: int, t: int | None, peak: float) -> list[float]:
        """Column c turned at sample t from signed extreme `peak`: follow it to the chunk end,
        searching window by window so that a long chunk costs O(T), not O(T * turns)."""
        s, h, r, fresh = float(self.s[c]), float(self.h[c]), float(self.r[c]), bool(self.fresh[c])
        points, T = [], x.shape[0]
        while t is not None:
            v = s * peak
            if not fresh or abs(v - r) > h:
                points.append(v)
                fresh = False
            s, a, t = -s, t + 1, None
            m = s * float(x[a - 1])
            while a < T:
                y = x[a:a + _WINDOW] * s
                run = np.maximum.accumulate(y)
                np.maximum(run, m, out=run)
                j = int((run - y > h).argmax())
                if run[j] - y[j] > h:
                    t, peak = a + j, float(run[j])
                    break
                m, a = float(run[-1]), a + y.size
        self.s[c], self.m[c], self.fresh[c] = s, m, fresh
        return points


class WearLedger:
    """Accumulates wear per actuator from chunks of (q, qdot, tau) sampled every dt_s."""

    def __init__(self, ratings: Sequence[ActuatorRating], dt_s: float, *, keep_history: bool = False,
                 angle_deadband_rad: float = ANGLE_DEADBAND_RAD,
                 torque_deadband_frac: float = TORQUE_DEADBAND_FRAC) -> None:
        ratings = list(ratings)
        if not ratings:
            raise ValueError("ratings is empty: the ledger needs at least one actuator")
        names = [r.name for r in ratings]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"duplicate actuator names: {dupes}")
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        if not (angle_deadband_rad >= 0 and torque_deadband_frac >= 0):
            raise ValueError("angle_deadband_rad and torque_deadband_frac must be >= 0")
        self.ratings, self.names, self.dt_s, self.keep_history = ratings, names, float(dt_s), keep_history
        self.angle_deadband_rad, self.torque_deadband_frac = angle_deadband_rad, torque_deadband_frac
        n = self.n = len(ratings)
        col = lambda attr: np.array([getattr(r, attr) for r in ratings], dtype=float)  # noqa: E731
        self._rated, self._amb, self._derate, self._limit = (col(a) for a in ("rated_torque_nm", "ambient_c",
                                                                              "derate_c", "limit_c"))
        # P = I^2 R with I = |tau| / (G k_t). Assumption: lossless gearing (fold the gear
        # efficiency into k_t where it matters).
        self._p_gain = col("winding_resistance_ohm") / (col("gear_ratio") * col("torque_constant_nm_per_a"))**2
        self._bearing_norm = col("rated_speed_rad_s") * self._rated ** 3 * col("rated_life_h") * 3600.0
        self._sn = [(r.s_ref_nm, r.sn_exponent, r.sn_cycles_ref) for r in ratings]
        self._init_thermal(*(col(a) for a in ("c_winding_j_per_k", "c_housing_j_per_k",
                                              "r_winding_housing_k_per_w", "r_housing_ambient_k_per_w")))
        self._samples = 0
        self._q_last = np.zeros(n)
        self._sums, self._inc = np.zeros((3, n)), np.zeros((3, n))  # sum|dq|, sum tau^2, sum|qdot||tau|^3
        self._peak_w = self._amb.copy()
        self._above_derate, self._above_limit = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self._reversals = np.zeros(n, dtype=np.int64)
        # Columns 0..n-1 are joint angles, n..2n-1 joint torques, scanned in one pass.
        self._hyst = _Hysteresis(np.concatenate([np.full(n, float(angle_deadband_rad)),
                                                 torque_deadband_frac * self._rated]))
        self._residue: list[list[float]] = [[] for _ in range(2 * n)]
        self._queued: list[list[float]] = [[] for _ in range(2 * n)]  # confirmed, not yet counted
        self._closed_count, self._closed_max = [0.0] * (2 * n), [0.0] * (2 * n)
        self._closed_damage = [0.0] * n
        self._history: list[tuple[np.ndarray, ...]] = []

    def _init_thermal(self, cw, ch, rwh, rha) -> None:
        """Exact zero-order-hold discretisation of the two-node model (expm), diagonalised once."""
        m = np.zeros((self.n, 3, 3))  # augmented [[A, B], [0, 0]]: expm gives Phi and the input response
        m[:, 0, 0], m[:, 0, 1] = -1.0 / (cw * rwh), 1.0 / (cw * rwh)
        m[:, 1, 0], m[:, 1, 1] = 1.0 / (ch * rwh), -(1.0 / rwh + 1.0 / rha) / ch
        m[:, 0, 2] = 1.0 / cw
        e = expm(m * self.dt_s)
        # An RC chain has real, distinct, stable eigenvalues, so the modal form is exact.
        lam, v = np.linalg.eig(e[:, :2, :2])
        lam, v = np.real(lam), np.real(v)
        with np.errstate(divide="ignore"):
            growth = float(np.max(-np.log(lam)))  # dt / fastest thermal time constant
        if not growth < 700:
            raise ValueError(f"dt_s={self.dt_s} is over 700 winding time constants; sample faster")
        self._lam, self._g = lam.T, np.linalg.solve(v, e[:, :2, 2:])[..., 0].T  # mode-major (2, n)
        self._out = v  # x = V z: row 0 winding, row 1 housing, both relative to ambient
        self._z = np.zeros((2, self.n))
        self._block = int(min(_MAX_BLOCK, max(1, _MAX_GROWTH // growth if growth > 0 else _MAX_BLOCK)))
        self._pow = self._gpow = self._cpow = np.empty((2, 0, self.n))

    def _thermal(self, power: np.ndarray) -> np.ndarray:
        """Winding temperature after each sample of a (T, n) power chunk; advances the state."""
        T = power.shape[0]
        if T > self._block:
            return np.concatenate([self._thermal(power[a:a + self._block]) for a in range(0, T, self._block)])
        if T > self._pow.shape[1]:  # cache lambda^k, k = 1..T, for the longest chunk seen
            self._pow = self._lam[:, None, :] ** np.arange(1, T + 1, dtype=float)[None, :, None]
            self._gpow = self._g[:, None, :] / self._pow
            self._cpow = self._out[:, 0, :].T[:, None, :] * self._pow
        # z_k = lambda^k (z_0 + sum_{j<k} lambda^-(j+1) g P_j): the recurrence as one running sum.
        acc = power * self._gpow[:, :T]
        np.add.accumulate(acc, axis=1, out=acc)
        acc += self._z[:, None, :]
        self._z = self._pow[:, T - 1] * acc[:, -1]
        acc *= self._cpow[:, :T]
        out = acc[0] + acc[1]
        out += self._amb
        return out

    def _shape(self, name: str, a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.ndim != 2 or a.shape[1] != self.n:
            raise ValueError(f"{name} must have shape (T, {self.n}), got {a.shape}")
        return a

    def update(self, q_rad: np.ndarray, qdot_rad_s: np.ndarray, tau_nm: np.ndarray) -> None:
        """A chunk of T samples, each array shape (T, n_actuators), spaced dt_s apart, in time order across calls."""
        q, qd, tau = (self._shape(*a) for a in (("q_rad", q_rad), ("qdot_rad_s", qdot_rad_s), ("tau_nm", tau_nm)))
        if not q.shape == qd.shape == tau.shape:
            raise ValueError(f"chunk shapes differ: q {q.shape}, qdot {qd.shape}, tau {tau.shape}")
        T = q.shape[0]
        if T == 0:
            return
        # Increments first, state second: their sum doubles as the finiteness check (a NaN or
        # inf anywhere makes it non-finite), so a rejected chunk leaves no trace. (No errstate
        # guard: it costs as much as a sum; an inf sample may warn before the ValueError.)
        inc = self._inc
        qq = np.concatenate([q[:1] if self._samples == 0 else self._q_last[None], q])
        np.abs(qq[1:] - qq[:-1]).sum(axis=0, out=inc[0])
        tau2 = tau * tau
        tau2.sum(axis=0, out=inc[1])
        (np.abs(qd * tau) * tau2).sum(axis=0, out=inc[2])
        if not math.isfinite(inc.sum()):
            for name, a in (("q_rad", q), ("qdot_rad_s", qd), ("tau_nm", tau)):
                if not np.isfinite(a).all():
                    raise ValueError(f"{name} contains non-finite samples (NaN or inf)")
            raise ValueError("samples too large: the wear sums overflow float64")
        x = np.concatenate([q, tau], axis=1)
        if self._samples == 0:  # the first sample is the start point of both rainflow series
            self._hyst.start(x[0])
            for c in range(2 * self.n):
                self._residue[c].append(float(x[0, c]))
        self._sums += inc
        self._q_last[:] = q[-1]
        tw = self._thermal(self._p_gain * tau2)
        hot = tw.max(axis=0)
        np.maximum(self._peak_w, hot, out=self._peak_w)
        if (hot > self._derate).any():  # per-sample threshold counts only while a winding is warm
            self._above_derate += (tw > self._derate).sum(axis=0)
            self._above_limit += (tw > self._limit).sum(axis=0)
        for c, pts in self._hyst.scan(x).items():
            self._count(c, pts)
        self._samples += T
        if self.keep_history:
            self._history.append((q.copy(), qd.copy(), tau.copy(), tw))

    def _count(self, c: int, pts: list[float]) -> None:
        if c < self.n:
            self._reversals[c] += len(pts)
        queue = self._queued[c]
        queue.extend(pts)
        while len(queue) >= RAINFLOW_BATCH:
            done, self._residue[c] = _advance(self._residue[c], queue[:RAINFLOW_BATCH])
            del queue[:RAINFLOW_BATCH]
            for rng, _mean, count, _i1, _i2 in done:  # sequential sums: identical for any chunking
                self._closed_count[c] += count
                self._closed_max[c] = max(self._closed_max[c], rng)
                if c >= self.n:
                    self._closed_damage[c - self.n] += self._damage(c - self.n, rng, count)

    def _damage(self, i: int, rng: float, count: float) -> float:
        """Miner increment n / N(S) with Basquin N(S) = N_ref (S_ref / S)^m."""
        s_ref, m, n_ref = self._sn[i]
        return count * (rng / s_ref) ** m / n_ref

    def _open_cycles(self, c: int) -> list[tuple]:
        """Cycles of residue + queue + pending extreme, counted without touching the state."""
        h = self._hyst  # the extreme still tracked, once it lies outside the start deadband
        v = float(h.s[c] * h.m[c])
        v = v if not h.fresh[c] or abs(v - h.r[c]) > h.h[c] else None
        series = self._residue[c] + self._queued[c] + ([] if v is None else [v])
        return _cycles(series) if len(series) > 1 else []

    @property
    def elapsed_s(self) -> float:
        return self._samples * self.dt_s

    def history(self) -> dict[str, np.ndarray]:
        """Full-rate history (q, qdot, tau, winding temperature), only with keep_history=True."""
        if not self.keep_history:
            raise ValueError("history was not kept: construct the ledger with keep_history=True")
        keys = ("q_rad", "qdot_rad_s", "tau_nm", "winding_c")
        return {k: np.concatenate([h[i] for h in self._history]) if self._history else np.empty((0, self.n))
                for i, k in enumerate(keys)}

    def nbytes(self) -> int:
        """Memory the ledger holds: its arrays (caches included), residues and queues, history."""
        arrays = [v for v in [*vars(self).values(), *vars(self._hyst).values()] if isinstance(v, np.ndarray)]
        points = sum(map(len, self._residue + self._queued)) + 2 * len(self._closed_count) + self.n
        return sum(a.nbytes for a in arrays) + 8 * points + sum(a.nbytes for h in self._history for a in h)

    def _actuator(self, i: int, hours: float, default: WearBudget) -> dict:
        r, n = self.ratings[i], self.n
        plan = r.budget or default
        budget = plan.per_hour()
        motion = self._closed_count[i] + sum(cyc[2] for cyc in self._open_cycles(i))
        torque, damage, top = self._closed_count[n + i], self._closed_damage[i], self._closed_max[n + i]
        for rng, _mean, count, _a, _b in self._open_cycles(n + i):
            torque, top, damage = torque + count, max(top, rng), damage + self._damage(i, rng, count)
        rms = math.sqrt(self._sums[1, i] / self._samples) if self._samples else 0.0
        a = {"travel_rad": float(self._sums[0, i]), "reversals": int(self._reversals[i]), "motion_cycles": motion,
             "torque_cycles": torque, "max_torque_range_nm": top, "miner_damage": damage,
             "bearing_consumed": float(self._sums[2, i] * self.dt_s / self._bearing_norm[i]),
             "rms_torque_nm": rms, "rms_torque_ratio": rms / r.rated_torque_nm,
             "peak_winding_c": float(self._peak_w[i]),
             "winding_c": float(r.ambient_c + self._out[i, 0] @ self._z[:, i]),
             "housing_c": float(r.ambient_c + self._out[i, 1] @ self._z[:, i]),
             "time_above_derate_s": int(self._above_derate[i]) * self.dt_s,
             "time_above_limit_s": int(self._above_limit[i]) * self.dt_s,
             "ambient_c": r.ambient_c, "derate_c": r.derate_c, "limit_c": r.limit_c}
        rates = {k: a[k] / hours if hours > 0 else None for k in RESOURCES}
        share = {k: v / budget[k] if v is not None else None for k, v in rates.items()}
        worst = max(RESOURCES, key=lambda k: share[k] or 0.0)
        # Budget-hours: the hours of interviewing the plan allows for what was used so far.
        used_h = max(a[k] / budget[k] for k in RESOURCES)
        lives = [1.0 / rates[k] for k in LIFE if rates[k]]
        flags = [f for f, on in (("rms_over_rating", a["rms_torque_ratio"] > 1.0),
                                 ("winding_above_derate", a["peak_winding_c"] > r.derate_c),
                                 ("winding_above_limit", a["peak_winding_c"] > r.limit_c)) if on]
        flags += [f"over_budget:{k}" for k, v in share.items() if v is not None and v > 1.0]
        return {**a, "per_hour": rates, "budget": asdict(plan), "budget_per_hour": budget, "budget_share": share,
                "worst_resource": worst if (share[worst] or 0.0) > 0 else None, "budget_hours_used": used_h,
                "service_interval_h": min(lives) if lives else math.inf, "flags": flags}

    def summary(self, budget: WearBudget = WearBudget()) -> dict:
        """JSON-ready figures per actuator and in total; non-finite values (inf interval) become null.
        ``budget`` is the plan of the actuators whose rating carries none (``ActuatorRating.budget``)."""
        hours = self.elapsed_s / 3600.0
        actuators = {name: self._actuator(i, hours, budget) for i, name in enumerate(self.names)}
        return _json_ready({"elapsed_s": self.elapsed_s, "dt_s": self.dt_s, "budget": asdict(budget),
                            "actuators": actuators, "total": _total(actuators), "assumptions": self._assumptions()})

    def _assumptions(self) -> list[str]:
        return [
            f"Reversals and motion cycles ignore angle dithering below {self.angle_deadband_rad:g} rad (hysteresis);"
            f" the torque rainflow ignores wiggles below {self.torque_deadband_frac:g} x rated torque.",
            "Rainflow per ASTM E1049-85 (start point included, unclosed residue counted as half cycles).",
            "Miner damage with Basquin N(S) = N_ref (S_ref/S)^m (defaults m = 3, S_ref = 2 x rated torque,"
            " N_ref = 1e7).",
            "Gear/bearing life L = L_n (n_rated/n_avg)(T_rated/T_avg)^3. Travel is the raw sum |dq| (sensor"
            " noise adds to it); RMS torque is over all samples.",
            "Winding heat P = (|tau|/(G k_t))^2 R with lossless gearing, two-node RC model starting at ambient.",
            "Service interval = hours of interviewing until Miner damage or bearing life reaches 1"
            " at the observed rate.",
        ]


def worst_budget_share(actuator: dict) -> float:
    """The largest hourly budget share of one actuator's summary (its most used wear mode)."""
    return max((v for v in actuator["budget_share"].values() if v is not None), default=0.0)


def _total(actuators: dict[str, dict]) -> dict:
    def worst_share(k: str) -> float:
        return worst_budget_share(actuators[k])

    worst = max(actuators, key=worst_share)
    limiting = min(actuators, key=lambda k: actuators[k]["service_interval_h"])
    interval = actuators[limiting]["service_interval_h"]
    values = list(actuators.values())
    return {"worst_actuator": worst if worst_share(worst) > 0 else None, "worst_budget_share": worst_share(worst),
            "worst_resource": actuators[worst]["worst_resource"],
            "over_budget": [k for k in actuators if worst_share(k) > 1.0],
            "min_service_interval_h": interval, "limiting_actuator": limiting if math.isfinite(interval) else None,
            **{k: sum(a[k] for a in values) for k in ("travel_rad", "reversals", "motion_cycles", "torque_cycles")},
            "max_miner_damage": max(a["miner_damage"] for a in values),
            "max_bearing_consumed": max(a["bearing_consumed"] for a in values),
            "peak_winding_c": max(a["peak_winding_c"] for a in values),
            "flagged": [k for k, a in actuators.items() if a["flags"]]}


def _json_ready(x):
    """Plain Python types; non-finite floats become None (null), never NaN/inf in a file."""
    if isinstance(x, dict):
        return {str(k): _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    return (x if math.isfinite(x) else None) if isinstance(x, float) else x


def _fmt(v, spec: str = ".3g", none: str = "—") -> str:
    return none if v is None else format(v, spec)


def share_cell(share: float, resource: str | None, markdown: bool = True) -> str:
    """A budget share with its wear mode, in bold where it is over budget (> 1)."""
    text = f"{share:.3g}" + (f" ({resource.replace('_', ' ')})" if resource else "")
    return f"**{text}**" if markdown and share > 1.0 else text


def _plans(actuators: dict) -> str:
    """Each service plan in use once: its per-hour budgets and the actuators it covers."""
    plans: dict[str, tuple[dict, list[str]]] = {}
    for name, a in actuators.items():
        plans.setdefault(a["budget"]["plan"], (a["budget"], []))[1].append(name)
    return "; ".join(f"{plan} ({len(names)} actuator{'s' * (len(names) > 1)}): service interval "
                     f"{b['service_interval_h']:g} h, travel {b['travel_rad_per_h']:g} rad, reversals "
                     f"{b['reversals_per_h']:g}, motion cycles {b['motion_cycles_per_h']:g} per hour"
                     for plan, (b, names) in plans.items())


def _markdown(s: dict) -> str:
    head = ("| actuator | travel rad | reversals | motion cycles | torque cycles | Miner /h | bearing /h "
            "| RMS τ / rated | peak winding °C | service interval h | budget share (mode) | plan | flags |")
    rows = [head, "|" + "---|" * (head.count("|") - 1)]
    for name, a in s["actuators"].items():
        ph = a["per_hour"]
        rows.append(f"| {name} | {a['travel_rad']:.4g} | {a['reversals']} | {a['motion_cycles']:g} "
                    f"| {a['torque_cycles']:g} | {_fmt(ph['miner_damage'])} | {_fmt(ph['bearing_consumed'])} "
                    f"| {a['rms_torque_ratio']:.3f} | {a['peak_winding_c']:.1f} "
                    f"| {_fmt(a['service_interval_h'], '.4g', '∞')} "
                    f"| {share_cell(worst_budget_share(a), a['worst_resource'])} | {a['budget']['plan']} "
                    f"| {', '.join(a['flags']) or 'ok'} |")
    t = s["total"]
    rows.append(f"| **total** | {t['travel_rad']:.4g} | {t['reversals']} | {t['motion_cycles']:g} "
                f"| {t['torque_cycles']:g} | max damage {t['max_miner_damage']:.3g} "
                f"| max consumed {t['max_bearing_consumed']:.3g} | | {t['peak_winding_c']:.1f} "
                f"| {_fmt(t['min_service_interval_h'], '.4g', '∞')} "
                f"| max {share_cell(t['worst_budget_share'], None)} | | {len(t['flagged'])} flagged |")
    over = ", ".join(t["over_budget"]) or "none"
    return "\n".join([
        "# Actuator wear ledger", "",
        f"Elapsed: {s['elapsed_s']:.1f} s ({s['elapsed_s'] / 3600:.3f} h of interviewing), dt = {s['dt_s']:g} s. "
        f"Shortest life (limiting actuator): {t['limiting_actuator'] or 'none (no life consumed)'}; "
        f"highest budget share: {t['worst_actuator'] or 'none'} "
        f"{share_cell(t['worst_budget_share'], t['worst_resource'])}; over budget: {over}.", "",
        BUDGET_SHARE_NOTE + " The service interval column is the hours until Miner damage or bearing life"
        " reaches 1 at the observed rate.", "",
        *rows, "",
        "## Assumptions", "",
        " ".join(s.get("assumptions", [])) + f" Budgets: {_plans(s['actuators'])}.", ""])


def _figure_png(s: dict) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy, and no global backend switch
    from matplotlib.figure import Figure

    acts = s["actuators"]
    names, y = list(acts), np.arange(len(acts))
    fig = Figure(figsize=(13, max(3.0, 0.32 * len(names) + 1.6)), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax, axt = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [2, 1]})
    height = 0.8 / len(RESOURCES)
    shares = [[acts[k]["budget_share"][res] or 0.0 for k in names] for res in RESOURCES]
    for j, (res, row) in enumerate(zip(RESOURCES, shares, strict=True)):
        ax.barh(y - 0.4 + (j + 0.5) * height, row, height=height, label=res.replace("_", " "))
    positive = [v for row in shares for v in row if v > 0]
    if positive and max(positive) / min(positive) > 100:  # log scale where the shares span decades
        ax.set_xscale("log")
        ax.set_xlim(left=min(positive) / 2)
    ax.axvline(1.0, color="k", ls="--", lw=1, label="budget")
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set(xlabel="budget share: use per hour / budget per hour (1 = on budget, > 1 = faster than the plan)",
           title="Wear rate vs service plan")
    ax.legend(fontsize=8, loc="best")
    peak = [acts[k]["peak_winding_c"] for k in names]
    axt.barh(y, peak, color="tab:red", alpha=0.6, label="peak winding")
    axt.scatter([acts[k]["derate_c"] for k in names], y, marker="|", s=200, c="orange", label="derate")
    axt.scatter([acts[k]["limit_c"] for k in names], y, marker="|", s=200, c="darkred", label="limit")
    axt.set_xlim(min(a["ambient_c"] for a in acts.values()) - 5, max(peak + [a["limit_c"] for a in acts.values()]) + 5)
    axt.set(xlabel="°C", title="Peak winding temperature")
    axt.legend(fontsize=8, loc="best")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def write_report(summary: dict, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Writes wear.json, wear.md, wear.png (matplotlib, Agg backend, imported lazily) atomically; returns the paths."""
    out, clean = Path(out_dir), _json_ready(summary)
    return {"json": atomic_write_text(out / "wear.json", json.dumps(clean, indent=2, allow_nan=False) + "\n"),
            "md": atomic_write_text(out / "wear.md", _markdown(clean)),
            "png": atomic_write_bytes(out / "wear.png", _figure_png(clean))}
