"""Fusion encoders and channel dropout: shapes, masking, NaN-freedom, determinism, dropout semantics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from control.interview.spaces import DICT_SHAPES, HISTORY_DIM, MODALITIES, VECTOR_DIM, WINDOW_OF
from control.learners.fusion import FusionEncoder, channel_dropout, obs_to_tensors, random_dict_batch

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def batch(n: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    return random_dict_batch(n, np.random.default_rng(seed))


def test_obs_to_tensors_accepts_single_and_batched_forms():
    obs = batch(3)
    single = {k: v[0] for k, v in obs.items()}
    t = obs_to_tensors(single)
    assert all(t[k].shape == (1, *s) and t[k].dtype == torch.float32 for k, s in DICT_SHAPES.items())
    assert obs_to_tensors(obs)["speech"].shape == (3, *DICT_SHAPES["speech"])
    assert obs_to_tensors(np.zeros(VECTOR_DIM)).shape == (1, VECTOR_DIM)
    assert obs_to_tensors(np.zeros((4, VECTOR_DIM), np.float64)).dtype == torch.float32
    with pytest.raises(ValueError, match="shape"):
        obs_to_tensors(np.zeros((4, 7)))
    with pytest.raises(ValueError, match="lacks"):
        obs_to_tensors({"vector": np.zeros(VECTOR_DIM)})


@pytest.mark.parametrize("fusion, out_dim", [("transformer", 24 + VECTOR_DIM + HISTORY_DIM),
                                             ("concat", 3 * 24 + VECTOR_DIM + 3 + HISTORY_DIM)])
def test_encoder_shapes_and_all_dropped_input_stays_finite(fusion, out_dim):
    encoder = FusionEncoder("dict", fusion, d_model=24, generator=torch.Generator().manual_seed(0))
    assert encoder.out_dim == out_dim
    assert encoder(obs_to_tensors(batch(5))).shape == (5, out_dim)
    assert encoder({k: v[0] for k, v in batch(1).items()}).shape == (1, out_dim)  # numpy single obs
    dropped = channel_dropout(obs_to_tensors(batch(6)), 1.0, torch.Generator().manual_seed(0))
    dropped["speech"][:] = 0.0  # no speech unit heard either
    out = encoder(dropped)
    assert torch.isfinite(out).all()
    out.sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in encoder.parameters() if p.grad is not None)


def test_vector_encoder_is_a_passthrough():
    encoder = FusionEncoder("vector")
    x = torch.rand(4, VECTOR_DIM)
    assert encoder.out_dim == VECTOR_DIM and list(encoder.parameters()) == []
    assert torch.equal(encoder(x), x)
    assert torch.equal(encoder(obs_to_tensors({**batch(4), "vector": x.numpy()})), x)


def test_init_is_deterministic_and_leaves_the_global_rng_alone():
    state = torch.random.get_rng_state()
    a = FusionEncoder("dict", "transformer", generator=torch.Generator().manual_seed(3))
    b = FusionEncoder("dict", "transformer", generator=torch.Generator().manual_seed(3))
    c = FusionEncoder("dict", "transformer", generator=torch.Generator().manual_seed(4))
    assert torch.equal(torch.random.get_rng_state(), state)
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(pa, pb), name
    assert not torch.equal(a.body.embed_weight, c.body.embed_weight)


def test_masked_modalities_do_not_reach_the_output():
    """A dropped modality's token is masked: changing its window changes nothing."""
    encoder = FusionEncoder("dict", "transformer", generator=torch.Generator().manual_seed(0))
    obs = obs_to_tensors(batch(4))
    obs["kappa"][:, 1] = 0.0  # face dropped
    other = {k: v.clone() for k, v in obs.items()}
    other["face"] = torch.rand_like(other["face"])
    other["speech"][:, 2:, :] = torch.rand_like(other["speech"][:, 2:, :])
    obs["speech"][:, 2:, 3] = 0.0  # rows 2.. are padding in both
    other["speech"][:, 2:, 3] = 0.0
    torch.testing.assert_close(encoder(obs), encoder(other))
    other["pose"] = torch.rand_like(other["pose"])  # pose is present: it must matter
    assert not torch.allclose(encoder(obs), encoder(other))


def test_channel_dropout_semantics():
    obs = obs_to_tensors(batch(64))
    obs["kappa"][:] = 1.0
    g = torch.Generator().manual_seed(0)
    assert channel_dropout(obs, 0.0, g) is obs
    all_dropped = channel_dropout(obs, 1.0, g)
    assert torch.equal(all_dropped["kappa"], torch.zeros_like(obs["kappa"]))
    for name, index in MODALITIES.items():
        assert torch.equal(all_dropped[WINDOW_OF[name]], torch.zeros_like(obs[WINDOW_OF[name]]))
        assert (all_dropped["vector"][:, list(index)] == 0).all()
    kept = [i for i in range(VECTOR_DIM) if all(i not in idx for idx in MODALITIES.values())]
    assert torch.equal(all_dropped["vector"][:, kept], obs["vector"][:, kept])  # confidence, progress, w stay
    # as the environment: the history's reading of this turn's face goes, its running means stay
    from control.interview.spaces import HISTORY_NAMES

    change, share, seen = (HISTORY_NAMES.index(n) for n in ("share_change", "share_1", "seen_1"))
    assert (all_dropped["history"][:, change] == 0.5).all() and (all_dropped["history"][:, share] == 0).all()
    assert (all_dropped["history"][:, seen] == 0).all()
    others = [i for i in range(len(HISTORY_NAMES)) if i not in (change, share, seen)]
    assert torch.equal(all_dropped["history"][:, others], obs["history"][:, others])

    half = channel_dropout(obs, 0.5, torch.Generator().manual_seed(1))
    assert torch.equal(obs["kappa"], torch.ones_like(obs["kappa"]))  # the input is not modified
    assert 0.3 < 1.0 - half["kappa"].mean().item() < 0.7
    for m, (name, index) in enumerate(MODALITIES.items()):
        gone = half["kappa"][:, m] == 0
        assert (half[WINDOW_OF[name]][gone] == 0).all() and (half["vector"][gone][:, list(index)] == 0).all()
        assert torch.equal(half[WINDOW_OF[name]][~gone], obs[WINDOW_OF[name]][~gone])
    again = channel_dropout(obs, 0.5, torch.Generator().manual_seed(1))
    assert all(torch.equal(half[k], again[k]) for k in half)

    vector = obs["vector"]
    dropped = channel_dropout(vector, 1.0, g)
    assert dropped.shape == vector.shape and (dropped[:, [0, 1, 2, 3, 4, 5, 6, 8]] == 0).all()
    assert torch.equal(dropped[:, kept], vector[:, kept])
    with pytest.raises(ValueError, match="p must be"):
        channel_dropout(vector, 1.5, g)
