"""dialogue.language.normalise: disguises and speech-to-text undone, ordinary text left alone."""

from __future__ import annotations

import time

import pytest

from dialogue.language import normalise


@pytest.mark.parametrize("text, canonical", [
    ("i wanna k1ll mys3lf", "i wanna kill myself"),
    ("ｋｉｌｌ myself", "kill myself"),
    ("s.u.i.c.i.d.e", "suicide"),
    ("k*ll myself", "kill myself"),
    ("n o t  w a n t i n g  t o  b e  h e r e", "not wanting to be here"),
    ("i i i want to die", "i want to die"),
    ("um, er, i dont know", "i don't know"),
    ("kms honestly", "kill myself honestly"),
    ("Ah want tae dee", "i want to die"),
    ("I'm thinkin' of doin' meself in", "i'm thinking of doing myself in"),
])
def test_disguises_and_speech_forms_are_undone(text, canonical):
    assert normalise(text) == canonical


@pytest.mark.parametrize("text", [
    "I walked 5 kms this morning", "I have no bad thoughts about myself", "There were no bad days",
    "It happened once, sometime last week", "It's not not true", "I feel so so", "I had had enough",
    "I went to the ER", "5 mm", "A+E", "u-turn", "U.S.", "a bout of flu", "3x a week", "F*** it", "Grade III",
    "Henry VIII", "Aw, that's kind", "I work 24/7 on the 3rd floor", "bookkeeper", "coffee and sheep", "RN", "BC",
])
def test_ordinary_text_keeps_its_words(text):
    assert normalise(text) == " ".join(text.lower().split())


def test_long_runs_of_single_letters_stay_fast():
    start = time.perf_counter()
    normalise("a b " * 1000)
    normalise("d.i.e." * 2000)
    assert time.perf_counter() - start < 5.0  # was minutes: the spelled-word search is bounded
