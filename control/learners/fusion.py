"""Multimodal fusion encoders for the learners, and reliability-aware channel dropout.

The ``"dict"`` observation (``control.interview.spaces``) carries the 20-D ``[x_t ‖ w]`` vector, short
windows of what the robot perceived during the last answer (speech units, face samples, pose
samples) and the per-modality reliability κ (audio, face, pose; 1 present, 0 dropped).
``FusionEncoder`` turns either layout into one feature vector per sample:

* ``observation="vector"``: a passthrough of the 20-D vector (no LayerNorm, no weights;
  ``out_dim`` 20), so the learners run unchanged on the plain paper layout.
* ``"dict"`` + ``fusion="transformer"`` (ours): six tokens: a learned CLS token, one for the
  20-D vector, one per modality (speech, face, pose) and one for the history, each a Linear+SiLU of that input (the
  modality encoders; the speech window's padding rows, flag column 0, are zeroed first), plus
  a learned modality-type embedding. FiLM conditions every non-CLS token on κ
  (``t·(1+γ(κ)) + β(κ)``), and a key-padding mask hides a dropped modality's token (κ = 0) and
  the speech token when no unit was heard. A small pre-norm, batch-first transformer encoder
  (``layers`` × [MHA + SiLU FFN of width 2·d_model], no dropout) mixes the tokens; the output is
  the LayerNorm'd CLS output concatenated with the raw vector and the raw history (a skip path, so the paper's
  features reach the heads untouched). The CLS and vector tokens are never masked, so a sample
  whose every modality is dropped still attends to something and stays finite (the history token
  is never masked either).
* ``"dict"`` + ``fusion="concat"`` (the XF ablation, late concatenation): a per-modality MLP of
  the flattened window, multiplied by that modality's κ, concatenated with the vector, κ and the history.

Initialisation is deterministic: modules are built inside ``torch.random.fork_rng`` (so the global
RNG is never advanced) and then every weight is re-drawn from the ``generator`` passed in (a fresh
``torch.Generator`` seeded 0 when none is given).

Cost, measured on this project's 2-core CPU machine with ``torch.set_num_threads(1)``, forward
plus backward of a batch of 256 dict observations, median of 100 runs (the machine was shared,
so expect ±15 %): transformer d_model 16 (the default), 4 heads, 1 layer ≈ 4.2 ms; d_model 24
≈ 5.1 ms; d_model 32 ≈ 5.8 ms; concat d_model 16 ≈ 1.4 ms (32: ≈ 1.6 ms); the vector passthrough
has nothing to measure. The transformer has one token per modality rather than one per window
row because per-row tokens (24 instead of 5) measured ≈ 20 ms at d_model 32 here, and
elementwise ops dominate at these sizes. Re-measure with ``python -m control.learners.fusion``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from control.interview.spaces import (
    DICT_SHAPES,
    HISTORY_DIM,
    HISTORY_NAMES,
    MODALITIES,
    OBSERVATIONS,
    VECTOR_DIM,
    WINDOW_OF,
)

FUSIONS = ("transformer", "concat")
# The modalities in κ order, each with its window key in the dict observation.
_MODALITY_NAMES = tuple(MODALITIES)
_WINDOWS = tuple(WINDOW_OF[name] for name in _MODALITY_NAMES)  # ("speech", "face", "pose")
_SPEECH_FLAG = DICT_SHAPES["speech"][1] - 1  # last speech column: 1 for a heard unit, 0 for padding
# the history's readings of the current turn's face: the share change (0.5 = none) and the share itself
_CHANGE, _SHARE_NOW, _SEEN_NOW = (HISTORY_NAMES.index(name) for name in ("share_change", "share_1", "seen_1"))

Obs = torch.Tensor | dict[str, torch.Tensor]


def obs_to_tensors(obs) -> Obs:
    """float32 tensors of an observation in either layout, always with a leading batch axis.

    Accepts numpy arrays or tensors, a single observation (``(20,)`` or a dict of the
    ``DICT_SHAPES``) or a batch (``(n, 20)`` or a dict of arrays with a leading ``n`` axis); a
    single observation gets a batch axis of 1. A dict comes back as a new dict of tensors.
    """
    if isinstance(obs, dict):
        missing = set(DICT_SHAPES) - set(obs)
        if missing:
            raise ValueError(f"dict observation lacks {sorted(missing)}")
        single = np.ndim(obs["vector"]) == 1
        out = {}
        for key, shape in DICT_SHAPES.items():
            value = torch.as_tensor(np.asarray(obs[key], np.float32) if not torch.is_tensor(obs[key]) else obs[key],
                                    dtype=torch.float32)
            if single:
                value = value.unsqueeze(0)
            if tuple(value.shape[1:]) != shape or value.ndim != len(shape) + 1:
                raise ValueError(f"obs[{key!r}] has shape {tuple(value.shape)}, expected {shape} or (n, *{shape})")
            out[key] = value
        if len({v.shape[0] for v in out.values()}) != 1:
            raise ValueError("dict observation parts disagree on the batch size")
        return out
    value = obs if torch.is_tensor(obs) else np.asarray(obs, np.float32)
    value = torch.as_tensor(value, dtype=torch.float32)
    if value.ndim == 1:
        value = value.unsqueeze(0)
    if value.ndim != 2 or value.shape[1] != VECTOR_DIM:
        raise ValueError(f"obs has shape {tuple(value.shape)}, expected ({VECTOR_DIM},) or (n, {VECTOR_DIM})")
    return value


def is_single(obs) -> bool:
    """True for one unbatched observation (vector ``(20,)`` or a dict whose vector is ``(20,)``)."""
    return (np.ndim(obs["vector"]) if isinstance(obs, dict) else np.ndim(obs)) == 1


def batch_size(obs: Obs) -> int:
    return (obs["vector"] if isinstance(obs, dict) else obs).shape[0]


def index_obs(obs: Obs, index) -> Obs:
    """Rows ``index`` of a batched observation in either layout."""
    return {k: v[index] for k, v in obs.items()} if isinstance(obs, dict) else obs[index]


def vector_and_kappa(obs: Obs) -> torch.Tensor:
    """``(B, 23)``: the vector and κ (κ = ones for the vector layout, where nothing says otherwise)."""
    if isinstance(obs, dict):
        return torch.cat([obs["vector"], obs["kappa"]], dim=-1)
    return torch.cat([obs, torch.ones(*obs.shape[:-1], len(MODALITIES))], dim=-1)


def channel_dropout(obs_tensors: Obs, p: float, generator: torch.Generator) -> Obs:
    """Reliability-aware channel dropout: each modality of each sample dropped with probability p.

    A dropped modality is made to look exactly as the environment's own dropout makes it: its
    window is zeros, its vector features (``control.interview.spaces.MODALITIES``) are zeros and its κ is 0.
    For the vector layout only the vector features are zeroed. ``p == 0`` returns the input
    itself; otherwise a new observation (the input is not modified). Draws one uniform per
    (sample, modality) from ``generator``, in ``MODALITIES`` order.
    """
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"channel dropout p must be in [0, 1], got {p!r}")
    if p == 0.0:
        return obs_tensors
    vector = obs_tensors["vector"] if isinstance(obs_tensors, dict) else obs_tensors
    drop = torch.rand(*vector.shape[:-1], len(MODALITIES), generator=generator) < p  # (B, 3)
    keep_feature = torch.ones_like(vector)
    for m, index in enumerate(MODALITIES.values()):
        keep_feature[..., list(index)] = (~drop[..., m:m + 1]).to(vector.dtype)
    if not isinstance(obs_tensors, dict):
        return vector * keep_feature
    out = dict(obs_tensors)
    out["vector"] = vector * keep_feature
    keep = (~drop).to(vector.dtype)
    out["kappa"] = obs_tensors["kappa"] * keep
    for m, window in enumerate(_WINDOWS):
        out[window] = obs_tensors[window] * keep[..., m, None, None]
    # the history's readings of this turn's face go with the face, as in the environment; its running
    # means and the response estimate keep this turn's reading (the environment would have left it
    # out: an approximation of the augmentation, not of the environment)
    face = list(MODALITIES).index("face")
    history = obs_tensors["history"].clone()
    seen = keep[..., face]
    history[..., _CHANGE] = history[..., _CHANGE] * seen + 0.5 * (1.0 - seen)
    history[..., _SHARE_NOW] = history[..., _SHARE_NOW] * seen
    history[..., _SEEN_NOW] = history[..., _SEEN_NOW] * seen
    out["history"] = history
    return out


# --- Encoders ------------------------------------------------------------------------------------


class _Block(nn.Module):
    """One pre-norm transformer encoder layer (batch first): x + MHA(LN(x)), then x + FFN(LN(x)).

    Written out rather than ``nn.TransformerEncoderLayer`` so the last layer can compute the CLS
    query only (the only output used): identical CLS output, a fraction of the cost on a CPU.
    """

    def __init__(self, d_model: int, heads: int):
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2 = nn.LayerNorm(d_model), nn.LayerNorm(d_model)
        self.qkv, self.out = nn.Linear(d_model, 3 * d_model), nn.Linear(d_model, d_model)
        self.ff1, self.ff2 = nn.Linear(d_model, 2 * d_model), nn.Linear(2 * d_model, d_model)

    def forward(self, x: torch.Tensor, bias: torch.Tensor, cls_only: bool) -> torch.Tensor:
        b, t, d = x.shape
        q, k, v = self.qkv(self.norm1(x)).view(b, t, 3, self.heads, d // self.heads).unbind(2)
        if cls_only:  # one query: products and sums beat batched matmuls at this size
            scores = (q[:, :1] * k).sum(-1) * (d // self.heads) ** -0.5 + bias[:, 0, 0, :, None]  # (B, T, h)
            attended = (scores.softmax(1).unsqueeze(-1) * v).sum(1).reshape(b, 1, d)
            x = x[:, :1]
        else:
            scores = torch.einsum("bqhd,bkhd->bhqk", q, k) * (d // self.heads) ** -0.5 + bias
            attended = torch.einsum("bhqk,bkhd->bqhd", scores.softmax(-1), v).reshape(b, t, d)
        x = x + self.out(attended)
        return x + self.ff2(F.silu(self.ff1(self.norm2(x))))


class _TransformerFusion(nn.Module):
    """Modality tokens + κ-FiLM + key-padding mask + pre-norm transformer; CLS ‖ raw vector.

    Tokens: CLS, the vector, speech, face, pose. Each window's token is a Linear+SiLU of the
    flattened window (speech padding rows zeroed by their flag first); the vector's is a
    Linear+SiLU of the vector. All four windows flatten to 24 numbers (the vector is zero-padded
    to 24), so the four token embeddings run as one batched matmul with per-token weights.
    FiLM from κ modulates the four non-CLS tokens; the mask hides a dropped modality's token and
    the speech token when no unit was heard.
    """

    def __init__(self, d_model: int, heads: int, layers: int):
        super().__init__()
        self.d_model = d_model
        self.width = max(VECTOR_DIM, HISTORY_DIM, *(math.prod(DICT_SHAPES[w]) for w in _WINDOWS))
        n = 2 + len(_WINDOWS)  # vector + windows + history
        self.embed_weight = nn.Parameter(torch.zeros(n, self.width, d_model))  # init_from draws it
        self.embed_bias = nn.Parameter(torch.zeros(n, d_model))
        self.cls = nn.Parameter(torch.zeros(1, 1, d_model))
        self.type_embedding = nn.Parameter(torch.zeros(1 + n, d_model))  # CLS, vector, speech, face, pose, history
        self.film = nn.Linear(len(MODALITIES), 2 * n * d_model)  # κ → scale and shift of each token
        self.blocks = nn.ModuleList(_Block(d_model, heads) for _ in range(layers))
        self.norm = nn.LayerNorm(d_model)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        vector, kappa, speech = obs["vector"], obs["kappa"], obs["speech"]
        b = vector.shape[0]
        unit = speech[..., _SPEECH_FLAG] > 0.0  # (B, rows): heard units, the rest is padding
        parts = [vector, (speech * unit[..., None]).flatten(1), *(obs[w].flatten(1) for w in _WINDOWS[1:]), obs["history"]]
        flat = [F.pad(part, (0, self.width - part.shape[1])) for part in parts]
        # One matmul with a block-diagonal weight: token j sees only its own inputs.
        weight = torch.block_diag(*self.embed_weight.unbind(0))  # (4·24, 4·d)
        x = torch.addmm(self.embed_bias.reshape(-1), torch.cat(flat, dim=1), weight).view(b, -1, self.d_model)
        scale, shift = self.film(kappa).view(b, 2, -1, self.d_model).unbind(1)
        x = (F.silu(x) + self.type_embedding[1:]) * (1.0 + scale) + shift
        x = torch.cat([self.cls.expand(b, 1, self.d_model) + self.type_embedding[0], x], dim=1)
        masked = kappa <= 0.0
        masked = torch.cat([torch.zeros(b, 2, dtype=torch.bool),  # CLS and vector: never masked
                            (masked[:, 0] | ~unit.any(-1))[:, None], masked[:, 1:],
                            torch.zeros(b, 1, dtype=torch.bool)], dim=1)  # history: never masked
        bias = torch.zeros(b, 1, 1, x.shape[1]).masked_fill(masked[:, None, None, :], float("-inf"))
        for i, block in enumerate(self.blocks):
            x = block(x, bias, cls_only=i == len(self.blocks) - 1)
        return torch.cat([self.norm(x[:, 0]), vector, obs["history"]], dim=-1)


class _ConcatFusion(nn.Module):
    """Late concatenation (XF ablation): κ_m · MLP_m(flattened window m), ‖ vector ‖ κ."""

    def __init__(self, d_model: int):
        super().__init__()
        self.mlp = nn.ModuleDict({w: nn.Sequential(nn.Linear(math.prod(DICT_SHAPES[w]), d_model), nn.SiLU(),
                                                   nn.Linear(d_model, d_model), nn.SiLU()) for w in _WINDOWS})

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        kappa = obs["kappa"]
        parts = [self.mlp[w](obs[w].flatten(1)) * kappa[:, m, None] for m, w in enumerate(_WINDOWS)]
        return torch.cat([*parts, obs["vector"], kappa, obs["history"]], dim=-1)


class FusionEncoder(nn.Module):
    """Observation → ``(B, out_dim)`` features; see the module docstring for the three variants."""

    def __init__(self, observation: str = "dict", fusion: str = "transformer", d_model: int = 16, heads: int = 4,
                 layers: int = 1, generator: torch.Generator | None = None):
        super().__init__()
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        if fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
        if d_model < 1 or heads < 1 or layers < 1 or d_model % heads:
            raise ValueError(f"need d_model, heads, layers >= 1 and heads dividing d_model, got {d_model}, {heads}, "
                             f"{layers}")
        self.observation, self.fusion = observation, fusion
        self.body: nn.Module | None = None
        if observation == "vector":
            self.out_dim = VECTOR_DIM
            return
        with torch.random.fork_rng(devices=[]):  # default inits draw from the global RNG; keep it untouched
            if fusion == "transformer":
                self.body = _TransformerFusion(d_model, heads, layers)
                self.out_dim = d_model + VECTOR_DIM + HISTORY_DIM
            else:
                self.body = _ConcatFusion(d_model)
                self.out_dim = d_model * len(_WINDOWS) + VECTOR_DIM + len(MODALITIES) + HISTORY_DIM
        init_from(self.body, generator if generator is not None else torch.Generator().manual_seed(0))
        if fusion == "transformer":  # FiLM starts as the identity; κ's effect is learned from there
            with torch.no_grad():
                self.body.film.weight.zero_()
                self.body.film.bias.zero_()

    def forward(self, obs) -> torch.Tensor:
        obs = obs_to_tensors(obs)  # no copy for float32 tensors; checks the shapes
        if self.observation == "vector":
            return obs["vector"] if isinstance(obs, dict) else obs
        if not isinstance(obs, dict):
            raise ValueError("a dict-observation encoder needs the dict layout (vector, speech, face, pose, kappa)")
        return self.body(obs)


def init_from(module: nn.Module, generator: torch.Generator) -> None:
    """Re-draw every weight of ``module`` from ``generator``.

    Linear layers (the attention projections and the stacked token embeddings included):
    PyTorch's default U(±1/√fan_in); LayerNorm: ones and zeros; the bare parameters (CLS, type and position embeddings): N(0, 0.02²).
    """
    handled = set()
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                bound = 1.0 / math.sqrt(layer.in_features)
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.uniform_(-bound, bound, generator=generator)
                handled.update((id(layer.weight), id(layer.bias)))
            elif isinstance(layer, nn.LayerNorm):
                layer.reset_parameters()
                handled.update((id(layer.weight), id(layer.bias)))
        for name, parameter in module.named_parameters():
            if id(parameter) in handled:
                continue
            if name.endswith("embed_weight"):  # a stack of Linear weights (tokens, fan_in, out)
                bound = 1.0 / math.sqrt(parameter.shape[1])
                parameter.uniform_(-bound, bound, generator=generator)
            elif name.endswith("embed_bias"):
                bound = 1.0 / math.sqrt(module.get_parameter(name[:-4] + "weight").shape[1])
                parameter.uniform_(-bound, bound, generator=generator)
            else:
                parameter.normal_(0.0, 0.02, generator=generator)


# --- Timing --------------------------------------------------------------------------------------


def random_dict_batch(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A batch of ``n`` random dict observations in [0, 1] (κ ∈ {0, 1}, speech flags ∈ {0, 1})."""
    obs = {k: rng.random((n, *s), dtype=np.float32) for k, s in DICT_SHAPES.items()}
    obs["kappa"] = (rng.random((n, len(MODALITIES))) < 0.8).astype(np.float32)
    obs["speech"][..., _SPEECH_FLAG] = (rng.random((n, DICT_SHAPES["speech"][0])) < 0.7).astype(np.float32)
    return obs


def time_forward_backward(fusion: str, batch: int = 256, repeats: int = 50, **kwargs) -> float:
    """Median seconds of one forward + backward of a dict batch through a fresh encoder."""
    import time

    encoder = FusionEncoder("dict", fusion, **kwargs)
    obs = obs_to_tensors(random_dict_batch(batch, np.random.default_rng(0)))
    times = []
    for _ in range(repeats + 5):
        start = time.perf_counter()
        encoder(obs).sum().backward()
        times.append(time.perf_counter() - start)
    return float(np.median(times[5:]))


if __name__ == "__main__":
    torch.set_num_threads(1)
    for name in FUSIONS:
        print(f"{name}: {1000 * time_forward_backward(name):.2f} ms per forward+backward at batch 256, 1 thread")
