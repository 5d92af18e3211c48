"""Hearing from rendered speech (twin.hearing): voice activity, F0, boundary cues and κ on
numpy signals whose truth is known (run everywhere), and on real espeak-ng answers (skipped
where espeak-ng is missing)."""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from twin import hearing
from twin.hearing import add_noise, analyse, end_of_turn_cue, synthesize_answer

RATE = 16000
NO_ESPEAK = pytest.mark.skipif(shutil.which("espeak-ng") is None,
                               reason="espeak-ng is not installed: real synthesised answers not checked")


def tone(f0_start: float, f0_end: float, seconds: float, *, gain_end_db: float = 0.0,
         shape_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A harmonic burst (6 harmonics, 1/k amplitudes) whose F0 glides from f0_start to f0_end
    and whose level moves by gain_end_db, both over the last ``shape_s`` (the whole burst where
    None); 5 ms raised-cosine ramps. Returns the signal and its F0 per sample."""
    n = int(round(seconds * RATE))
    k = n if shape_s is None else int(round(shape_s * RATE))
    f = np.concatenate((np.full(n - k, f0_start), np.linspace(f0_start, f0_end, k)))
    gain = 10 ** (np.concatenate((np.zeros(n - k), np.linspace(0.0, gain_end_db, k))) / 20)
    phase = 2 * np.pi * np.cumsum(f) / RATE
    x = 0.3 * gain * sum(np.sin(h * phase) / h for h in range(1, 7))
    ramp = int(0.005 * RATE)
    edge = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, ramp))
    x[:ramp] *= edge
    x[-ramp:] *= edge[::-1]
    return x, f


def silence(seconds: float) -> np.ndarray:
    return np.zeros(int(round(seconds * RATE)))


def with_floor(x: np.ndarray, seed: int = 0, level: float = 1e-4) -> np.ndarray:
    """A faint fixed-seed noise floor (about −70 dB re the bursts) so silence is not digital zero."""
    return x + level * np.random.default_rng(seed).standard_normal(x.size)


def bursts() -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Three bursts with pauses of 0.4 s and 0.8 s; the true speech segments in seconds."""
    parts, truth, at = [], [], 0.0
    for lead, (f_a, f_b, dur) in zip((0.3, 0.4, 0.8), ((140, 180, 0.7), (200, 150, 0.9), (120, 100, 0.6))):
        parts += [silence(lead), tone(f_a, f_b, dur)[0]]
        at += lead
        truth.append((at, at + dur))
        at += dur
    parts.append(silence(0.5))
    return np.concatenate(parts), truth


# --- analyse on numpy signals -------------------------------------------------------------------

def test_bursts_give_their_speech_and_pause_boundaries():
    x, truth = bursts()
    heard = analyse(with_floor(x), RATE)
    assert len(heard.speech) == 3 and len(heard.pauses) == 2
    for (s, e), (ts, te) in zip(heard.speech, truth):
        assert abs(s - ts) < 0.015 and abs(e - te) < 0.015
    lengths = [b - a for a, b in heard.pauses]
    assert abs(lengths[0] - 0.4) < 0.02 and abs(lengths[1] - 0.8) < 0.02
    assert [b.kind for b in heard.boundaries] == ["pause", "pause", "end"]


def test_a_closure_shorter_than_the_minimum_pause_is_not_a_pause_and_a_click_is_not_speech():
    closure = np.concatenate((silence(0.3), tone(150, 150, 0.4)[0], silence(0.1), tone(150, 150, 0.4)[0],
                              silence(0.5)))
    heard = analyse(with_floor(closure), RATE)
    assert len(heard.speech) == 1 and heard.pauses == ()
    # A 0.25 s gap is a pause.
    split = np.concatenate((silence(0.3), tone(150, 150, 0.4)[0], silence(0.25), tone(150, 150, 0.4)[0],
                            silence(0.5)))
    assert len(analyse(with_floor(split), RATE).pauses) == 1
    click = np.concatenate((silence(0.5), tone(150, 150, 0.03)[0], silence(0.5)))
    assert analyse(with_floor(click), RATE).speech == ()


def test_f0_follows_a_glide_within_two_percent():
    x, f = tone(110, 260, 1.2)
    signal = with_floor(np.concatenate((silence(0.3), x, silence(0.3))))
    truth = np.concatenate((np.zeros(int(0.3 * RATE)), f, np.zeros(int(0.3 * RATE))))
    heard = analyse(signal, RATE)
    inside = (heard.frame_times > 0.35) & (heard.frame_times < 1.45)
    got, want = heard.f0_hz[inside], truth[np.round(heard.frame_times[inside] * RATE).astype(int)]
    assert np.isfinite(got).mean() > 0.95  # voiced nearly throughout
    error = np.abs(got[np.isfinite(got)] / want[np.isfinite(got)] - 1)
    assert np.quantile(error, 0.95) < 0.02
    assert heard.voiced_share > 0.9
    assert np.all(np.isnan(heard.f0_hz[heard.frame_times < 0.25]))  # no pitch in the silence


@pytest.mark.parametrize("f0", [70.0, 380.0])
def test_f0_at_the_ends_of_the_range(f0):
    heard = analyse(with_floor(np.concatenate((silence(0.2), tone(f0, f0, 0.6)[0], silence(0.2)))), RATE)
    assert abs(heard.median_f0_hz / f0 - 1) < 0.03


def test_falling_pitch_and_energy_end_scores_higher_than_a_level_end():
    falling = np.concatenate((silence(0.3), tone(160, 110, 1.0, gain_end_db=-12, shape_s=0.35)[0], silence(0.4)))
    level = np.concatenate((silence(0.3), tone(160, 160, 1.0)[0], silence(0.4)))
    rising = np.concatenate((silence(0.3), tone(160, 200, 1.0, shape_s=0.35)[0], silence(0.4)))
    f, lv, r = (analyse(with_floor(s), RATE).boundaries[-1] for s in (falling, level, rising))
    assert f.pitch_slope_st_s < -10 and abs(lv.pitch_slope_st_s) < 1 and r.pitch_slope_st_s > 5
    assert f.final_pitch_st < -3 and abs(lv.final_pitch_st) < 0.5
    assert f.energy_slope_db_s < lv.energy_slope_db_s - 10
    assert f.cue > 0.8 and f.cue > lv.cue + 0.3 and lv.cue > r.cue
    assert all(0.0 <= b.cue <= 1.0 for b in (f, lv, r))


def test_cue_is_monotone_in_each_feature_and_ignores_missing_ones():
    base = end_of_turn_cue(0.0, 0.0, 0.0)
    assert end_of_turn_cue(-10.0, 0.0, 0.0) > base > end_of_turn_cue(10.0, 0.0, 0.0)
    assert end_of_turn_cue(0.0, -40.0, 0.0) > base > end_of_turn_cue(0.0, 40.0, 0.0)
    assert end_of_turn_cue(0.0, 0.0, -3.0) > base > end_of_turn_cue(0.0, 0.0, 3.0)
    assert end_of_turn_cue(float("nan"), float("nan"), float("nan")) == pytest.approx(base)


def test_kappa_falls_with_noise():
    x, _ = bursts()
    rng = np.random.default_rng(5)
    kappas = [analyse(with_floor(x), RATE).kappa] + [analyse(add_noise(x, snr, rng), RATE).kappa
                                                      for snr in (30.0, 15.0, 5.0)]
    assert kappas[0] > 0.8
    assert all(a > b for a, b in zip(kappas, kappas[1:])), kappas
    assert all(0.0 <= k <= 1.0 for k in kappas)


def test_add_noise_hits_the_snr_and_is_deterministic():
    x, _ = bursts()
    a = add_noise(x, 20.0, np.random.default_rng(1))
    assert np.array_equal(a, add_noise(x, 20.0, np.random.default_rng(1)))
    assert not np.array_equal(a, add_noise(x, 20.0, np.random.default_rng(2)))
    speech = np.abs(x) > 0
    active = np.mean(x[speech] ** 2)
    noise = np.mean((a - x)[~speech] ** 2)
    assert 10 * np.log10(active / noise) == pytest.approx(20.0, abs=1.5)
    with pytest.raises(TypeError, match="Generator"):
        add_noise(x, 20.0, 1)  # type: ignore[arg-type]


def test_analyse_is_scale_invariant_and_handles_silence():
    x, _ = bursts()
    one, ten = analyse(with_floor(x), RATE), analyse(10 * with_floor(x), RATE)
    assert np.ravel(one.speech) == pytest.approx(np.ravel(ten.speech)) and one.kappa == pytest.approx(ten.kappa)
    quiet = analyse(np.zeros(RATE), RATE)
    assert quiet.speech == () and quiet.boundaries == () and quiet.kappa == 0.0
    noise_only = analyse(np.random.default_rng(0).standard_normal(RATE), RATE)
    assert noise_only.speech == () and noise_only.kappa == 0.0


def test_analyse_rejects_bad_input():
    with pytest.raises(ValueError, match="mono"):
        analyse(np.zeros((2, 100)), RATE)
    with pytest.raises(ValueError, match="non-finite"):
        analyse(np.array([0.0, np.nan, 1.0]), RATE)
    with pytest.raises(ValueError, match="sample_rate"):
        analyse(np.zeros(100), 1000)


# --- synthesis: input checks (before espeak-ng is looked for) ----------------------------------

@pytest.mark.parametrize("units, pauses, voice, match", [
    (["Hello."], [0.2], None, "len\\(pauses_s\\)"),
    (["Hello,", "there."], [float("nan")], None, "finite"),
    (["Hello,", "there."], [-0.1], None, ">= 0"),
    (["Hello,", "  "], [0.2], None, "empty text"),
    ([], [], None, "non-empty"),
    ("Hello.", [], None, "non-empty sequence"),
    (["Hello."], [], {"voice": "en+f2", "speed": 150}, "unknown voice keys"),
    (["Hello."], [], {"pitch": 120}, "pitch"),
    (["Hello."], [], {"voice": "-x"}, "voice name"),
])
def test_synthesis_rejects_bad_input(units, pauses, voice, match):
    with pytest.raises(ValueError, match=match):
        synthesize_answer(units, pauses, voice)


def test_synthesis_says_when_espeak_is_missing(monkeypatch):
    monkeypatch.setattr(hearing, "espeak_exe", lambda: None)
    with pytest.raises(RuntimeError, match="espeak-ng is not installed"):
        synthesize_answer(["Hello."], [])
    with pytest.raises(RuntimeError, match="espeak-ng is not installed"):
        hearing.bench_audio(1)


def test_cli_rejects_unknown_options(capsys):
    with pytest.raises(SystemExit) as stop:
        hearing.main(["evaluate", "--bogus"])
    assert stop.value.code != 0 and "--bogus" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        hearing.main(["evaluate", "--answers", "0"])
    assert stop.value.code != 0


def test_hearing_does_not_import_the_controller_or_the_dialogue():
    tree = ast.parse(Path(hearing.__file__).read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert not {m.split(".")[0] for m in names} & {"control", "dialogue", "scipy"}


# --- real espeak-ng answers ---------------------------------------------------------------------

VOICE = {"voice": "en+f2", "rate_wpm": 160, "pitch": 50}
UNITS = ["Most nights I lie awake,", "and I think about work.", "It has been like this for a month."]


@pytest.fixture(scope="module")
def answer():
    return synthesize_answer(UNITS, [0.3, 0.9], VOICE, lead_s=0.3, tail_s=0.5)


@NO_ESPEAK
def test_truth_has_the_given_pauses_and_trimmed_units(answer):
    x, truth = answer
    assert x.dtype == np.float32 and np.max(np.abs(x)) <= 1.0
    assert [b - a for a, b in truth.pauses] == pytest.approx([0.3, 0.9], abs=1 / RATE)
    assert truth.sentence_final == (False, True, True)
    assert truth.duration_s == pytest.approx(x.size / RATE)
    for s, e in truth.segments:
        unit = x[int(round(s * RATE)):int(round(e * RATE))]
        peak = np.max(np.abs(unit))
        assert abs(unit[0]) >= 0.01 * peak and abs(unit[-1]) >= 0.01 * peak  # trimmed to its speech
    assert not np.any(x[:int(round(truth.segments[0][0] * RATE))])  # the lead is silent


@NO_ESPEAK
@pytest.mark.parametrize("snr_db", [None, 20.0])
def test_pause_boundaries_of_a_real_answer(answer, snr_db):
    x, truth = answer
    signal = x if snr_db is None else add_noise(x, snr_db, np.random.default_rng(11))
    heard = analyse(signal, RATE)
    assert len(heard.pauses) == 2
    for (s, e), (ts, te) in zip(heard.pauses, truth.pauses):
        assert abs(s - ts) < 0.06 and abs(e - te) < 0.06
    short, long = (b - a for a, b in heard.pauses)
    assert long > short + 0.4  # the 0.9 s pause is heard as the longer one
    assert abs(heard.speech[-1][1] - truth.segments[-1][1]) < 0.06
    assert 60 < heard.median_f0_hz < 400 and heard.voiced_share > 0.5


@NO_ESPEAK
def test_sentence_ends_cue_higher_than_a_comma_and_noise_lowers_kappa(answer):
    x, _ = answer
    clean = analyse(x, RATE)
    comma, sentence, end = (b.cue for b in clean.boundaries)
    assert sentence > comma + 0.3 and end > comma + 0.3
    noisy = analyse(add_noise(x, 20.0, np.random.default_rng(3)), RATE)
    assert noisy.kappa < clean.kappa - 0.2


@NO_ESPEAK
def test_synthesis_is_deterministic_and_voice_settings_matter():
    a, ta = synthesize_answer(["I feel tired."], [], VOICE)
    b, tb = synthesize_answer(["I feel tired."], [], VOICE)
    assert np.array_equal(a, b) and ta == tb
    low = analyse(synthesize_answer(["I feel tired."], [], {**VOICE, "pitch": 20})[0], RATE)
    high = analyse(synthesize_answer(["I feel tired."], [], {**VOICE, "pitch": 80})[0], RATE)
    assert high.median_f0_hz > 1.2 * low.median_f0_hz
    slow = synthesize_answer(["I feel tired."], [], {**VOICE, "rate_wpm": 100})[1]
    assert slow.duration_s > 1.3 * ta.duration_s


@NO_ESPEAK
def test_espeak_failure_is_reported():
    with pytest.raises(RuntimeError, match="espeak-ng failed"):
        synthesize_answer(["Hello."], [], {"voice": "nonexistentvoice"})


@NO_ESPEAK
def test_evaluate_markdown_json_and_bench(tmp_path):
    result = hearing.evaluate(answers=2, seed=1)
    assert {"train", "train_snr20", "heldout", "heldout_snr20", "f0_synthetic"} <= set(result)
    assert result["train"]["true_pauses"] == 4 and result["train"]["miss_rate"] == 0.0
    assert result["train"]["kappa_mean"] > result["train_snr20"]["kappa_mean"]
    table = hearing.markdown(result)
    assert "| boundary err median ms |" in table and "heldout snr20" in table
    path = tmp_path / "hearing.json"
    assert hearing.main(["evaluate", "--answers", "1", "--json", str(path)]) == 0
    assert json.loads(path.read_text())["config"]["answers_per_set"] == 1
    bench = hearing.bench_audio(turns=1)
    assert bench["synth_ms_per_turn"] > 0 and bench["analyse_ms_per_turn"] > 0
    assert 1.0 < bench["audio_s_per_turn"] < 20.0
