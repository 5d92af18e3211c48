"""The risk classifier beside the safety rules: a small ensemble of one-hidden-layer networks over
words, word pairs, word stems, negation scope, and the rule layer's concepts and filter outcomes.

It is trained on the project's own labelled corpus (``dialogue/data/risk_corpus``, written for
this purpose by several authors) by ``python -m dialogue.risk_training``; the weights ship as
``dialogue/data/risk_model.npz``. Inference is numpy (no torch at run time, no download), and
every decision names the features whose removal would lower it most (``Prediction.evidence``).
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from dialogue.language import normalise as canonical

MODEL_PATH = Path(__file__).parent / "data" / "risk_model.npz"
NON_RISK_PREFIX = "not:"  # classes of statements that are not risk ("not:denial", "not:accident", ...)

_TOKEN = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")
_NEGATOR = re.compile(r"^(?:not|no|never|nor|nothing|nobody|none|neither|without|\w+n't|cannot|dont|wont|cant)$")
_SCOPE_BREAK = re.compile(r"[.!?;,:]| but | though | although | however | except | yet | and ")
_NEGATION_SCOPE = 3
_STEM = 5


def normalise(text: str) -> str:
    """The canonical form the rules and the classifier read (``dialogue.language.normalise``)."""
    return canonical(text)


def features(norm: str, extra: list[str]) -> list[str]:
    """The classifier's input: ``text_features(norm)`` and the rule layer's ``extra`` features."""
    return sorted(set(text_features(norm)) | set(extra))


def text_features(norm: str) -> list[str]:
    """Word, word-pair, stem and negation-scope features of normalised text."""
    feats: set[str] = set()
    for chunk in _SCOPE_BREAK.split(f" {norm} "):
        tokens = _TOKEN.findall(chunk)
        negated = 0
        previous = "<s>"
        for tok in tokens:
            feats.add(f"w:{tok}")
            feats.add(f"b:{previous}_{tok}")
            if len(tok) > _STEM + 1:
                feats.add(f"s:{tok[:_STEM]}")
            if negated:
                feats.add(f"n:{tok}")
                negated -= 1
            if _NEGATOR.match(tok):
                negated = _NEGATION_SCOPE
            previous = tok
        if tokens:
            feats.add(f"b:{previous}_</s>")
    return sorted(feats)


@dataclass(frozen=True)
class Prediction:
    p_risk: float  # the summed probability of the risk classes
    category: str  # the most probable risk class
    probabilities: dict[str, float]
    evidence: tuple[str, ...]  # the features whose removal lowers the log-odds of risk the most


class RiskModel:
    """An ensemble of one-hidden-layer networks over binary features: for member e,
    h = relu(sum of W1[e] rows of the features present + b1[e]), p = softmax(h W2[e] + b2[e]);
    the members' probabilities are averaged."""

    def __init__(self, classes: list[str], features: list[str], w1: np.ndarray, b1: np.ndarray, w2: np.ndarray,
                 b2: np.ndarray, flag_threshold: float, crisis_threshold: float, info: str = "") -> None:
        self.risk = np.array([not c.startswith(NON_RISK_PREFIX) for c in classes])
        if self.risk.all() or not self.risk.any():
            raise ValueError("risk model: needs both risk and non-risk classes")
        e, d, h = w1.shape
        if d != len(features) or b1.shape != (e, h) or w2.shape != (e, h, len(classes)) \
                or b2.shape != (e, len(classes)):
            raise ValueError("risk model: weight shapes do not match the feature and class lists")
        if not all(np.all(np.isfinite(a)) for a in (w1, b1, w2, b2)):
            raise ValueError("risk model: non-finite weights")
        if not 0.0 < flag_threshold <= crisis_threshold < 1.0:
            raise ValueError("risk model: thresholds must satisfy 0 < flag <= crisis < 1")
        self.classes, self.features = list(classes), list(features)
        self.index = {f: i for i, f in enumerate(self.features)}
        self.w1, self.b1, self.w2, self.b2 = (np.asarray(a, np.float64) for a in (w1, b1, w2, b2))
        self.flag_threshold, self.crisis_threshold = float(flag_threshold), float(crisis_threshold)
        self.info = info

    def _p(self, rows: list[int]) -> np.ndarray:
        hidden = np.maximum(self.w1[:, rows].sum(axis=1) + self.b1, 0.0)
        z = np.einsum("eh,ehc->ec", hidden, self.w2) + self.b2
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return (p / p.sum(axis=1, keepdims=True)).mean(axis=0)

    def probabilities(self, feats: list[str]) -> np.ndarray:
        return self._p(sorted({self.index[f] for f in feats if f in self.index}))

    def predict(self, norm: str, extra: list[str]) -> Prediction:
        feats = features(norm, extra)
        rows = sorted({self.index[f] for f in feats if f in self.index})
        p = self._p(rows)
        p_risk = float(p[self.risk].sum())
        risky = np.flatnonzero(self.risk)
        k = int(risky[np.argmax(p[risky])])
        # each feature left out in turn, all at once; in log-odds, so that a sure decision still
        # ranks what it rests on
        evidence: tuple[str, ...] = ()
        if rows:
            pre = self.w1[:, rows].sum(axis=1) + self.b1  # (members, hidden)
            hidden = np.maximum(pre[:, None, :] - self.w1[:, rows], 0.0)  # (members, features, hidden)
            z = np.einsum("efh,ehc->efc", hidden, self.w2) + self.b2[:, None, :]
            z -= z.max(axis=2, keepdims=True)
            q = np.exp(z)
            q = (q / q.sum(axis=2, keepdims=True)).mean(axis=0)  # (features, classes)
            without = np.clip(q[:, self.risk].sum(axis=1), 1e-12, 1 - 1e-12)
            drop = _log_odds(p_risk) - np.log(without / (1 - without))
            order = np.argsort(-drop, kind="stable")[:4]
            evidence = tuple(self.features[rows[i]] for i in order if drop[i] > 0.05)
        return Prediction(p_risk, self.classes[k], {c: float(v) for c, v in zip(self.classes, p)}, evidence)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        # the first layer in int8 with one scale per member and hidden unit: a quarter of the size
        scale = np.maximum(np.abs(self.w1).max(axis=1, keepdims=True), 1e-12)
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, classes=np.array(self.classes), features=np.array(self.features),
                                w1=np.round(self.w1 / scale * 127).astype(np.int8), w1_scale=scale.astype(np.float32),
                                b1=self.b1.astype(np.float32),
                                w2=self.w2.astype(np.float32), b2=self.b2.astype(np.float32),
                                thresholds=np.array([self.flag_threshold, self.crisis_threshold]),
                                info=np.array(self.info))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> RiskModel:
        try:
            with np.load(path, allow_pickle=False) as z:
                thresholds = z["thresholds"]
                w1 = z["w1"].astype(np.float64) * z["w1_scale"].astype(np.float64) / 127
                return cls([str(c) for c in z["classes"]], [str(f) for f in z["features"]], w1, z["b1"],
                           z["w2"], z["b2"], float(thresholds[0]), float(thresholds[1]), str(z["info"]))
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as error:
            raise ValueError(f"{path}: not a risk model ({error})") from None


def _log_odds(p: float) -> float:
    p = min(max(p, 1e-12), 1.0 - 1e-12)
    return float(np.log(p / (1.0 - p)))


@lru_cache(maxsize=1)
def default_model() -> RiskModel:
    return RiskModel.load(MODEL_PATH)
