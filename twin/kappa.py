"""κ: a perception channel's reliability, calibrated against that channel's held-out error.

Per frame the face extractor reports diagnostics that do not need the truth: its face-found
probability, how far its reading of the mirrored frame is from the mirrored reading (pose and
AUs), the frame's sharpness (variance of the Laplacian), its noise (Immerkær's estimator), its
brightness and contrast, and the pose and expression it read (extreme ones read worse). Per
channel (``CHANNELS``: the face's AU intensities, the head pose), a ridge regression of the log
error on those diagnostics and their squares is fitted to fresh renders (``KappaModel.fit``), and

    κ = P(face) · P(error ≤ tolerance | diagnostics),

the regression's log-normal predictive probability that the frame's reading is within the
channel's ``TOLERANCE``. A frame without a face found has κ 0 and is left out of a window's κ
(the look share is its own number). ``evaluate``-side figures: ``spearman`` and ``auroc``.
"""

from __future__ import annotations

import math

import numpy as np

CHANNELS = ("face", "pose")
# A reading is "right" within these (assumptions): half an AU intensity step averaged over the
# six AUs, and 5° averaged over head yaw, pitch and roll.
TOLERANCE = {"face": 0.5, "pose": 5.0}
ERROR_FLOOR = {"face": 0.02, "pose": 0.2}  # below these an error's log is floored (noise of the truth)
RIDGE = 1.0
DIAGNOSTICS = ("face_logit", "log_pose_residual", "log_au_residual", "log_sharpness", "log_noise",
               "brightness", "contrast", "abs_head_yaw", "abs_head_pitch", "abs_head_roll", "au_sum")


def frame_errors(aus_read: np.ndarray, pose_read: np.ndarray, aus_true: np.ndarray, pose_true: np.ndarray) -> dict:
    """Per frame: ``face`` the mean |AU error| (intensity units) over the six AUs, ``pose`` the
    mean |head yaw, pitch, roll error| (deg)."""
    return {"face": np.abs(aus_read - aus_true).mean(1),
            "pose": np.degrees(np.abs(pose_read[:, 2:5] - pose_true[:, 2:5])).mean(1)}


def image_diagnostics(frames: np.ndarray) -> np.ndarray:
    """(n, 4): log Laplacian variance, log noise SD (Immerkær 1996), mean and SD of the grey
    frame (0..1)."""
    import cv2

    out = np.empty((len(frames), 4))
    mask = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    for i, f in enumerate(frames):
        g = cv2.cvtColor(np.ascontiguousarray(f), cv2.COLOR_RGB2GRAY).astype(np.float32)
        lap = cv2.Laplacian(g, cv2.CV_32F)
        noise = math.sqrt(math.pi / 2.0) * np.abs(cv2.filter2D(g, -1, mask)[1:-1, 1:-1]).mean() / 6.0
        out[i] = (math.log(float(lap.var()) + 1.0), math.log(noise + 0.1), g.mean() / 255.0, g.std() / 255.0)
    return out


def diagnostics(frames: np.ndarray, reading: dict) -> np.ndarray:
    """(n, len(DIAGNOSTICS)) per-frame diagnostics from the frames and the extractor's reading
    (``face_confidence``, ``residual``, ``au_residual``, ``pose``, ``aus``)."""
    p = np.clip(reading["face_confidence"], 1e-4, 1.0 - 1e-4)
    pose = reading["pose"]
    return np.column_stack([np.log(p / (1.0 - p)), np.log(reading["residual"] + 1e-3),
                            np.log(reading["au_residual"] + 1e-3), image_diagnostics(frames),
                            np.abs(pose[:, 2]), np.abs(pose[:, 3]), np.abs(pose[:, 4]),
                            reading["aus"].sum(1) / 5.0])


def _design(d: np.ndarray, mean: np.ndarray, scale: np.ndarray) -> np.ndarray:
    z = (d - mean) / scale
    return np.concatenate([np.ones((len(z), 1)), z, z ** 2], 1)


class KappaModel:
    """Per channel: log error ~ ridge regression on the diagnostics and their squares, with the
    residual SD; ``kappa`` is the predicted probability of an error within ``TOLERANCE``."""

    def __init__(self, params: dict):
        self.params = params

    @classmethod
    def fit(cls, diag: np.ndarray, errors: dict, found: np.ndarray) -> KappaModel:
        """Fitted on frames with a face found; ``errors`` per channel (``frame_errors``)."""
        d = diag[found]
        if len(d) < 4 * len(DIAGNOSTICS):
            raise ValueError(f"κ needs at least {4 * len(DIAGNOSTICS)} frames with a face to fit, got {len(d)}")
        mean, scale = d.mean(0), np.maximum(d.std(0), 1e-6)
        x = _design(d, mean, scale)
        params = {"diagnostics": list(DIAGNOSTICS), "mean": mean.tolist(), "scale": scale.tolist(), "channels": {}}
        for channel in CHANNELS:
            y = np.log(np.maximum(errors[channel][found], ERROR_FLOOR[channel]))
            penalty = RIDGE * np.eye(x.shape[1])
            penalty[0, 0] = 0.0
            coef = np.linalg.solve(x.T @ x + penalty, x.T @ y)
            sigma = float(np.std(y - x @ coef))
            params["channels"][channel] = {"coef": coef.tolist(), "sigma": max(sigma, 1e-3),
                                           "tolerance": TOLERANCE[channel], "frames": int(len(y))}
        return cls(params)

    @classmethod
    def from_meta(cls, params) -> KappaModel | None:
        try:
            k = len(params["diagnostics"])
            ok = params["diagnostics"] == list(DIAGNOSTICS) and len(params["mean"]) == k and all(
                len(params["channels"][c]["coef"]) == 1 + 2 * k for c in CHANNELS)
        except (KeyError, TypeError):
            return None
        return cls(params) if ok else None

    def predict(self, diag: np.ndarray, channel: str) -> np.ndarray:
        """The predicted log error of each frame on ``channel``."""
        c = self.params["channels"][channel]
        x = _design(diag, np.asarray(self.params["mean"]), np.asarray(self.params["scale"]))
        return x @ np.asarray(c["coef"])

    def kappa(self, diag: np.ndarray, face_probability: np.ndarray) -> dict:
        """Per channel: P(face) · P(error ≤ tolerance)."""
        from scipy.special import ndtr

        out = {}
        for channel in CHANNELS:
            c = self.params["channels"][channel]
            z = (math.log(c["tolerance"]) - self.predict(diag, channel)) / c["sigma"]
            out[channel] = np.asarray(face_probability, float) * ndtr(z)
        return out


# --- how well κ predicts error -------------------------------------------------------------------

def spearman(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import spearmanr

    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return 0.0
    return float(spearmanr(a, b).statistic)


def auroc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for ``positive`` (ties count half; Mann–Whitney)."""
    from scipy.stats import rankdata

    score, positive = np.asarray(score, float), np.asarray(positive, bool)
    n1, n0 = int(positive.sum()), int((~positive).sum())
    if n1 == 0 or n0 == 0:
        return 0.5
    r = rankdata(score)
    return float((r[positive].sum() - n1 * (n1 + 1) / 2.0) / (n1 * n0))


def predicts(kappa: np.ndarray, error: np.ndarray) -> dict:
    """``kappa_error_spearman`` and ``kappa_worst_quartile_auroc`` (low κ as the score for the
    worst quarter of errors)."""
    worst = error >= np.quantile(error, 0.75)
    return {"kappa_error_spearman": spearman(kappa, error), "kappa_worst_quartile_auroc": auroc(-kappa, worst),
            "n": int(len(error))}


def calibration(kappa: np.ndarray, within: np.ndarray, bins: int = 10) -> list[dict]:
    """Observed share of readings within tolerance per κ bin (equal-count bins)."""
    order = np.argsort(kappa)
    out = []
    for part in np.array_split(order, min(bins, max(1, len(order)))):
        if len(part):
            out.append({"kappa": float(kappa[part].mean()), "within": float(within[part].mean()), "n": int(len(part))})
    return out


def calibration_plot(curves: dict, path) -> None:
    """One panel per channel: mean κ against the observed share within tolerance, per set."""
    from matplotlib.figure import Figure

    from twin.atomic import atomic_write_bytes

    fig = Figure(figsize=(4.2 * len(CHANNELS), 3.8))
    for k, channel in enumerate(CHANNELS):
        ax = fig.add_subplot(1, len(CHANNELS), k + 1)
        ax.plot([0, 1], [0, 1], color="0.7", lw=1, label="calibrated")
        for name, by_channel in curves.items():
            pts = by_channel[channel]
            ax.plot([p["kappa"] for p in pts], [p["within"] for p in pts], marker="o", ms=3, label=name.replace("_", " "))
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel(f"κ_{channel} (frames with a face)")
        ax.set_ylabel(f"share within {TOLERANCE[channel]:g} {'AU' if channel == 'face' else '°'}")
        ax.set_title(f"{channel} channel")
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())
