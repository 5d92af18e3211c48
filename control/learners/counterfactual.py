"""Counterfactual nonverbal variants s′ of observations s, for TD3's consistency loss.

DESIGN.md ("Learners"): the TD3 actor adds λ_cf·‖π(s) − π(s′)‖², s′ a plausible variant of s with
the same words and interview state but the nonverbal behaviour another plausible patient might
show. ``Counterfactual(cohort, scale)(obs, rng)`` builds s′ for a batch of either observation
layout (``control.interview.spaces``):

* Only ``NONVERBAL_FEATURES`` move: affect (3), gaze aversion (4), head-motion energy (5), pitch
  variability (6). Each gets a Gaussian shift with SD = ``scale`` × the cohort's own 5–95 % spread
  of the corresponding profile feature, measured in the env's normalised units (the same maps as
  ``control.interview.env._observe``), and the result is clipped into the normalised image of the cohort's
  [5 %, 95 %] range (and [0, 1]): a variant stays a plausible patient. An observed value outside
  that range is pulled into it even when its shift is small (perception noise and rapport-driven
  shifts put ~10-25 % of the env's observations there under the reference policy); with
  ``keep_observed=True`` the range of each row is widened to include its observed value instead,
  so ``scale=0`` is the identity and a variant is never less plausible than the observation.
* Dict layout: the face window (AU12 / 5, AU04 / 5, gaze) moves with the vector's affect and gaze
  change, the pose window (head angular speeds) is scaled with the head-motion change; the
  speech window is left alone (it carries the answer's timing, not the voice's pitch).
* Untouched: a dropped modality (κ = 0 in the dict layout; in the vector layout a modality whose
  vector features are all exactly 0), onset latency / pause / speech rate (timing of the words),
  interpreter confidence (the words), the rapport proxy, progress and the preference weights.
  The rapport proxy is left alone although it is blanked with the face: in the env it is the
  patient's latent rapport plus noise, i.e. the interview state that s′ keeps (it moves with
  interruptions and waits, not with who the patient is), the cohort has no bound for it, and
  varying it would teach the actor to ignore the rapport the reward asks it to protect.

The same generator state gives the same shifts in both layouts (one (n, 4) normal draw per
call), so the ``"vector"`` of a dict variant equals the vector variant of the same vector when κ
and the all-zero rule agree.
"""

from __future__ import annotations

import math

import numpy as np

from control.interview.problem import AFFECT_RANGE, LOG10_HEAD_RANGE, PITCH_VAR_MAX_ST, default_cohort
from control.interview.problem import to_unit as _to_unit
from control.interview.spaces import AU_MAX, DICT_SHAPES, MODALITIES, NONVERBAL_FEATURES, VECTOR_DIM
from dialogue.cohort import Cohort, feature_bounds

LO_Q, HI_Q = 0.05, 0.95  # the plausible range: the cohort's own 5 % and 95 % quantiles
DEFAULT_COHORT = (276, 0)  # the env's default cohort (n_patients, cohort_seed)
_MODALITY_INDEX = {name: i for i, name in enumerate(MODALITIES)}  # κ order
# Which modality carries each nonverbal feature (from MODALITIES: affect, gaze -> face; head
# motion -> pose; pitch variability -> audio).
_OWNER = tuple(next(m for m, idx in MODALITIES.items() if f in idx) for f in NONVERBAL_FEATURES)


# Raw -> normalised maps of the four features, exactly as control.interview.env._observe applies them.
# Mapping of BOUND_FEATURES (dialogue.cohort) onto the vector features:
# * affect (3) = AU12 - AU04 of the profile, (a + 1) / 2. No single bound feature is that
#   difference, so its range is the cohort's quantiles of the per-patient difference AU12 - AU04
#   (same LO_Q / HI_Q as feature_bounds). The AU12 and AU04 bounds split an affect shift
#   between the two face-window columns, in proportion to their spreads.
# * gaze aversion (4) <- "gaze_aversion" (a share of time; identity map).
# * head motion (5) <- "head_motion_energy" (rad^2/s^2), (log10 + 4) / 4.
# * pitch variability (6) <- "pitch_variability_st", / 6 st.
# Every nonverbal feature therefore has a bound; feature_bounds raises when a feature has no
# spread in the cohort, so there is no unbounded case to handle (a degenerate normalised range,
# e.g. a whole cohort clipped at 0 or 1, would give SD 0 and leave that feature unchanged).
_NORMALISE = {
    3: lambda a: _to_unit(a, *AFFECT_RANGE),
    4: lambda g: _to_unit(g, 0.0, 1.0),
    5: lambda e: _to_unit(np.log10(e), *LOG10_HEAD_RANGE),
    6: lambda p: _to_unit(p, 0.0, PITCH_VAR_MAX_ST),
}
_BOUND_OF = {4: "gaze_aversion", 5: "head_motion_energy", 6: "pitch_variability_st"}


def plausible_ranges(cohort: Cohort) -> tuple[np.ndarray, np.ndarray, dict[str, tuple[float, float]]]:
    """Normalised [low, high] of each ``NONVERBAL_FEATURES`` entry (cohort 5–95 %), plus the raw bounds."""
    bounds = feature_bounds(cohort, LO_Q, HI_Q)
    affect = np.array([p.profile.au_mean["AU12"] - p.profile.au_mean["AU04"] for p in cohort.patients])
    lo_a, hi_a = (float(v) for v in np.quantile(affect, [LO_Q, HI_Q]))
    raw = {3: (lo_a, hi_a), **{f: bounds[name] for f, name in _BOUND_OF.items()}}
    low = np.array([float(_NORMALISE[f](raw[f][0])) for f in NONVERBAL_FEATURES])
    high = np.array([float(_NORMALISE[f](raw[f][1])) for f in NONVERBAL_FEATURES])
    return low, high, bounds


class Counterfactual:
    """``s′ = Counterfactual(cohort, scale)(s, rng)``: a plausible nonverbal variant of each row.

    ``cohort``: the patients whose spread defines "plausible" (default: the env's default cohort,
    ``control.interview.problem.default_cohort(276, 0)``). ``scale``: shift SD as a fraction of each feature's
    normalised 5–95 % spread (0 = no shift, only the clip into the plausible range).
    ``keep_observed``: widen each row's clip range to include its observed value (see the module
    docstring; default False: clip into the cohort range as such).

    Attributes: ``features`` (the vector indices varied), ``low`` / ``high`` (their plausible
    normalised range), ``sd`` (the shift SDs, normalised units), ``au_split`` (the shares of an
    affect shift carried by AU12 and, with opposite sign, AU04 in the face window).
    """

    def __init__(self, cohort: Cohort | None = None, scale: float = 0.5, *, keep_observed: bool = False) -> None:
        scale = float(scale)
        if not (math.isfinite(scale) and scale >= 0.0):
            raise ValueError(f"Counterfactual: scale must be a finite number >= 0, got {scale!r}")
        self.cohort = cohort if cohort is not None else default_cohort(*DEFAULT_COHORT)
        self.scale = scale
        self.keep_observed = bool(keep_observed)
        self.features = tuple(NONVERBAL_FEATURES)
        self.low, self.high, bounds = plausible_ranges(self.cohort)
        self.sd = scale * (self.high - self.low)
        s12, s04 = (bounds[au][1] - bounds[au][0] for au in ("AU12", "AU04"))
        self.au_split = (s12 / (s12 + s04), s04 / (s12 + s04))

    # -- public -----------------------------------------------------------------------------------

    def __call__(self, obs, rng: np.random.Generator):
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"Counterfactual: rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if isinstance(obs, dict):
            return self._dict(obs, rng)
        x, single = self._batch(obs, (VECTOR_DIM,), "obs")
        present = np.stack([~np.all(x[:, list(MODALITIES[m])] == 0.0, axis=1) for m in _OWNER], axis=1)
        out, _ = self._shift(x, present, rng)
        out = out.astype(np.asarray(obs).dtype if np.asarray(obs).dtype.kind == "f" else np.float32)
        return out[0] if single else out

    # -- internals --------------------------------------------------------------------------------

    @staticmethod
    def _batch(values, shape: tuple[int, ...], name: str) -> tuple[np.ndarray, bool]:
        a = np.asarray(values)
        if a.dtype.kind not in "fiub":
            raise ValueError(f"Counterfactual: {name} must be numeric, got dtype {a.dtype}")
        if a.shape == shape:
            a, single = a[None], True
        elif a.ndim == len(shape) + 1 and a.shape[1:] == shape:
            single = False
        else:
            raise ValueError(f"Counterfactual: {name} must have shape {shape} or (n, {', '.join(map(str, shape))}), "
                             f"got {a.shape}")
        a = a.astype(float)  # a copy: the input is never modified
        if not np.all(np.isfinite(a)):
            raise ValueError(f"Counterfactual: {name} contains NaN or infinite values")
        return a, single

    def _shift(self, x: np.ndarray, present: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Shift and clip the nonverbal columns of x (n, 20) where ``present``; returns (x′, Δ)."""
        z = rng.standard_normal((x.shape[0], len(self.features)))  # always drawn: layouts stay in step
        cols = list(self.features)
        old = x[:, cols]
        low, high = np.maximum(self.low, 0.0), np.minimum(self.high, 1.0)
        if self.keep_observed:
            low, high = np.minimum(low, old), np.maximum(high, old)
        new = np.clip(old + z * self.sd, low, high)
        new = np.where(present, new, old)
        out = x.copy()
        out[:, cols] = new
        return out, new - old

    def _dict(self, obs: dict, rng: np.random.Generator) -> dict:
        missing = [k for k in DICT_SHAPES if k not in obs]
        if missing:
            raise ValueError(f"Counterfactual: dict observation lacks {missing} (needs keys {list(DICT_SHAPES)})")
        arrays, singles = {}, set()
        for key, shape in DICT_SHAPES.items():
            arrays[key], single = self._batch(obs[key], shape, f"obs[{key!r}]")
            singles.add(single)
        sizes = {a.shape[0] for a in arrays.values()}
        if len(singles) > 1 or len(sizes) > 1:
            raise ValueError("Counterfactual: dict observation entries disagree on the batch size "
                             f"({ {k: np.asarray(obs[k]).shape for k in DICT_SHAPES} })")
        kappa = arrays["kappa"]
        present = np.stack([kappa[:, _MODALITY_INDEX[m]] != 0.0 for m in _OWNER], axis=1)
        vector, delta = self._shift(arrays["vector"], present, rng)
        out = {k: np.array(v, copy=True) for k, v in obs.items() if k not in DICT_SHAPES}
        out["vector"] = vector
        # Face window: affect is AU12 - AU04 in AU units, normalised over AFFECT_RANGE; a change of
        # the normalised affect by d is (hi - lo) * d AU, carried by AU12 up and AU04 down.
        face = arrays["face"]
        d_affect_au = delta[:, 0] * (AFFECT_RANGE[1] - AFFECT_RANGE[0])
        up, down = self.au_split
        face_shift = np.stack([up * d_affect_au / AU_MAX, -down * d_affect_au / AU_MAX, delta[:, 1]], axis=1)
        face_on = kappa[:, _MODALITY_INDEX["face"]] != 0.0
        out["face"] = np.where(face_on[:, None, None], np.clip(face + face_shift[:, None, :], 0.0, 1.0), face)
        # Pose window: energy is a mean squared angular speed, normalised as log10 over
        # LOG10_HEAD_RANGE: a change d is a factor 10^(d * width) in energy, its square root in speed.
        pose_on = kappa[:, _MODALITY_INDEX["pose"]] != 0.0
        factor = 10.0 ** (delta[:, 2] * (LOG10_HEAD_RANGE[1] - LOG10_HEAD_RANGE[0]) / 2.0)
        pose = arrays["pose"]
        out["pose"] = np.where(pose_on[:, None, None], np.clip(pose * factor[:, None, None], 0.0, 1.0), pose)
        out["speech"], out["kappa"], out["history"] = arrays["speech"], kappa, arrays["history"]
        single = singles.pop()
        for key in DICT_SHAPES:
            dtype = np.asarray(obs[key]).dtype
            value = out[key].astype(dtype if dtype.kind == "f" else np.float32)
            out[key] = value[0] if single else value
        return out
