"""What patients actually type or say, in one canonical form for the safety rules, the risk
classifier and the answer interpreter.

Speech-to-text and chat give lower case without punctuation, fillers ("um", "uh"), stammered
repeats ("i i want"), apostrophes dropped ("dont", "im"), stretched letters ("soooo"), and people
hide words they are ashamed or afraid to write: digits for letters ("k1ll"), letters spaced or
dotted out ("d i e", "s.u.i.c.i.d.e"), a star for a letter ("k*ll"), full-width forms ("ｋｉｌｌ"),
emoji for objects, and platform slang ("kms", "sewer slide", "unalive"). ``normalise`` undoes these.
A de-obfuscated form is used only when it is a word the project knows (the risk classifier's
vocabulary and the risk words below), so ordinary tokens ("24/7", "3rd", "mp3", "b12") are left as
they are.
"""

from __future__ import annotations

import itertools
import re
import unicodedata
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np

# Words people disguise, as well as every word the classifier was trained on (see ``_vocabulary``).
RISK_WORDS = frozenset("""
kill kills killing killed myself suicide suicidal die dies dying died dead death overdose overdosed hang hanging hanged
cut cuts cutting harm harming self end ending life alive unalive pills tablets rope noose bridge jump jumping gun
shoot shooting knife blade blades razor razors bleed bleeding wrists wrist murder stab strangle poison disappear gone
goodbye want wanna wish hurt hurting burn burning starve starving live living exist anymore worthless burden
pistol rifle shotgun firearm murder murders killer killers suicidal hurting
""".split())
# Other words a disguise hides that the classifier may not know (undone, never guessed at from a star).
KNOWN_WORDS = RISK_WORDS | frozenset("""
forensic pathologist autopsy autopsies coroner paramedic nurse doctor pharmacist pharmacy surgeon horror film movie
song lyrics novel thoughts thinking anyone great later before tonight tomorrow
""".split())

# Platform slang and euphemisms with one plain meaning (whole words only, after lower-casing).
SLANG = {
    r"(?<![0-9])(?<![0-9] )kms": "kill myself", r"kys": "kill yourself", r"sewer ?slide|sewerslide|sewer-slide": "suicide",
    r"self[- ]?delet(?:e|ing|ed)": "kill myself", r"unalive": "kill", r"s/h|self ?harm(?:ing)?": "self harm",
    r"toaster bath": "kill myself", r"ctb": "kill myself",
    r"od(?:'d|'ed|ed|ing|-ing|-ed)?": "overdose",
}
# Scots and other dialect forms that change what the rules read (whole words).
DIALECT = {"naebody": "nobody", "naewan": "no one", "wid": "would", "wis": "was", "dae": "do", "masel": "myself",
           "mysel": "myself", "gonnae": "going to", "cannae": "can't", "dinnae": "don't", "wouldnae": "wouldn't",
           "didnae": "didn't", "isnae": "isn't", "wasnae": "wasn't", "willnae": "won't", "the morra": "tomorrow",
           "ah'm": "i'm", "ah've": "i've", "ah'd": "i'd", "ah'll": "i'll", "anythin": "anything", "nothin": "nothing",
           "somethin": "something", "middlin'": "middling", "likkle": "little", "lickle": "little", "tae dee": "to die", "waan dead": "want to be dead", "waan": "want", "nuttin": "nothing", "miself": "myself", "nah go": "not going to", "maist": "most", "o'": "of", "meself": "myself", "doin'": "doing", "thinkin'": "thinking", "nothin'": "nothing",
    "somethin'": "something", "gr8": "great", "l8r": "later", "b4": "before", "2nite": "tonight", "2day": "today",
    "2moro": "tomorrow", "tmrw": "tomorrow", "tae": "to", "ye": "you", "aye": "yes", "innit": "isn't it",
           "tho": "though", "thinkin": "thinking", "gotta": "got to"}
# Emoji that stand for words in risk talk (a space each side keeps the words apart).
EMOJI = {"\U0001F480": "dead", "\u2620": "dead", "\u26B0": "coffin", "\U0001FAA6": "grave", "\U0001F52A": "knife",
         "\U0001F5E1": "knife", "\U0001F52B": "gun", "\U0001F48A": "pills", "\U0001FAA2": "rope", "\U0001FA78": "blood",
         "\U0001F309": "bridge", "\U0001F682": "train", "\U0001F686": "train", "\U0001F6E4": "railway tracks",
         "\U0001F319": "night", "\U0001F62D": "crying", "\U0001F921": "joke", "\U0001F643": "",
         "\U0001F602": "", "\U0001F923": "", "\U0001F605": "", "\u2764": "", "\U0001F64F": ""}
_LEET = {"0": "o", "1": "il", "3": "e", "4": "a", "5": "s", "7": "t", "8": "b", "9": "g", "@": "a", "$": "s",
         "!": "i", "|": "il"}
_FILLER = re.compile(r"(?<!the )(?<!an )(?<!to )(?<!in )(?<!at )(?<![0-9])(?<![0-9] )"
                     r"\b(?:u+m+|u+h+m*|e+r+m+|e+r+|h+m+|a+h+|mm+|uhh+|huh)\b(?!')(?:,\s*|\s+|$)")
_CONTRACTIONS = {
    "dont": "don't", "doesnt": "doesn't", "didnt": "didn't", "cant": "can't", "wont": "won't", "wouldnt": "wouldn't",
    "couldnt": "couldn't", "shouldnt": "shouldn't", "isnt": "isn't", "arent": "aren't", "wasnt": "wasn't",
    "werent": "weren't", "havent": "haven't", "hasnt": "hasn't", "hadnt": "hadn't", "im": "i'm", "ive": "i've",
    "youre": "you're", "theyre": "they're", "thats": "that's", "whats": "what's", "theres": "there's",
    "itll": "it'll", "aint": "ain't", "ima": "i'm going to", "imma": "i'm going to",
    "idk": "i don't know", "tbh": "to be honest", "ngl": "not going to lie", "ur": "your", "pls": "please", "w/": "with",
}
_TOKEN = re.compile(r"[a-z0-9@$!|*]+(?:'[a-z]+)?")


# The risk classifier's weights (dialogue.risk_model reads them; only the word list is read here).
VOCABULARY_PATH = Path(__file__).parent / "data" / "risk_model.npz"


@lru_cache(maxsize=1)
def _vocabulary() -> frozenset[str]:
    words = set(KNOWN_WORDS)
    try:
        with np.load(VOCABULARY_PATH, allow_pickle=False) as z:
            words |= {str(f)[2:] for f in z["features"] if str(f).startswith("w:")}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError):  # no model yet: the risk words alone
        pass
    return frozenset(words)


def _known(word: str) -> bool:
    return word in _vocabulary()


def _unleet(token: str) -> str:
    """'k1ll' -> 'kill', 'su1c1de' -> 'suicide'; unchanged unless the result is a known word."""
    if not re.search(r"[a-z]", token) or not re.search(r"[0-9@$!|]", token) or _known(token):
        return token
    if not token[0].isalpha() and len(re.findall(r"[a-z]", token)) < 4:  # "3x", "5am", "2nd"
        return token
    options = [list(_LEET[ch]) if ch in _LEET else [ch] for ch in token]
    for combo in itertools.islice(itertools.product(*options), 64):
        word = "".join(combo)
        if word.isalpha() and _known(word):
            return word
    return token


def _unstar(token: str) -> str:
    """'k*ll' -> 'kill' when exactly one known word fits (a star per hidden letter)."""
    if "*" not in token or not re.search(r"[a-z]", token):
        return token
    pattern = re.compile("^" + "".join("[a-z]" if ch == "*" else re.escape(ch) for ch in token) + "$")
    fits = [w for w in _vocabulary() if len(w) == len(token) and pattern.match(w)]
    risky = [w for w in fits if w in RISK_WORDS]
    return risky[0] if len(risky) == 1 else token  # only a hidden risk word is restored ("f***" stays)


def _unstretch(token: str) -> str:
    """'soooo' -> 'so', 'diiiie' -> 'die', 'killlll' -> 'kill'."""
    runs = list(re.finditer(r"([a-z])\1{2,}", token))
    if not runs or re.fullmatch(r"[ivxlcdm]+", token):  # "iii", "viii"
        return token
    best = re.sub(r"([a-z])\1{2,}", r"\1\1", token)
    for counts in itertools.islice(itertools.product((1, 2), repeat=len(runs)), 16):
        out, last = [], 0
        for m, k in zip(runs, counts):
            out.append(token[last:m.start()] + m.group(1) * k)
            last = m.end()
        word = "".join(out) + token[last:]
        if _known(word):
            return word
    return best


def _join_spelled(text: str) -> str:
    """Letters spelled out with spaces, dots or dashes ('d i e', 'k.i.l.l') joined when they make a known word."""
    def join(m: re.Match) -> str:
        parts = re.split(r"([\s.\-_*]+)", m.group(0))  # letters at even places, separators between
        letters = parts[::2]
        if len(letters) > 40:  # not a spelled-out word
            return m.group(0)
        # the longest known run of letters (a spelled word next to "a" or "i" stays apart from it)
        for size in range(min(len(letters), 16), 2, -1):
            for first in range(0, len(letters) - size + 1):
                word = "".join(letters[first:first + size])
                if _known(word):
                    before = "".join(parts[:2 * first])
                    after = "".join(parts[2 * (first + size) - 1:]) if first + size < len(letters) else ""
                    return before + word + after
        return m.group(0)

    # words spelled out letter by letter with wider gaps between the words: "n o t  w a n t i n g  t o"
    def words(m: re.Match) -> str:
        chunks = re.split(r" {2,}", m.group(0))
        return " ".join("".join(c.split()) for c in chunks)

    text = re.sub(r"\b[a-z](?: {1,3}[a-z]\b){5,}", lambda m: words(m) if "  " in m.group(0) else m.group(0), text)
    text = re.sub(r"\b[a-z](?:[ .\-_*][a-z]\b){2,}", join, text)
    return re.sub(r"\bn[ .]o\b", "no", text)  # "n o thoughts of ..."


# The word tables above as compiled patterns (built once, not on every answer).
_CONTRACTION_RE = re.compile(r"(?<![a-z'])(" + "|".join(_CONTRACTIONS) + r")(?![a-z'])")
_DIALECT_RE = re.compile(r"(?<![a-z'])(" + "|".join(re.escape(k) for k in DIALECT) + r")(?![a-z'])")
_SLANG_RES = tuple((re.compile(rf"(?<![a-z'/]){pattern}(?![a-z'])"), plain) for pattern, plain in SLANG.items())


def normalise(text: str) -> str:
    """Lower case, canonical punctuation, and the speech, chat and disguise forms above undone."""
    text = unicodedata.normalize("NFKC", text)
    for emoji, word in EMOJI.items():
        text = text.replace(emoji, f" {word} " if word else " ")
    text = re.sub("[\u200b-\u200d\ufe0f\u2060]", "", text)  # zero-width characters and emoji variation marks
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'").replace("`", "'").replace("\u2026", "...")
    text = re.sub(r"[\u2013\u2014]", " - ", text)
    text = _join_spelled(text)
    text = _TOKEN.sub(lambda m: _unstretch(_unstar(_unleet(m.group(0)))), text)
    text = _CONTRACTION_RE.sub(lambda m: _CONTRACTIONS[m.group(1)], text)
    text = re.sub(r"(?<![a-z'.-])u(?![a-z'.-])", "you", text)  # "u" alone, not "u-turn" or "u.s."
    text = _DIALECT_RE.sub(lambda m: DIALECT[m.group(1)], text)
    text = re.sub(r"(?<![a-z'])no(?= every (?:day|night|time)\b)", "not", text)  # Scots "no every day" = not
    text = re.sub(r"(?<![a-z'])ah(?= (?:was|am|want|can't|don't|would|think|feel|just|never|keep|hate|wish|know|"
                  r"could|will|do|did|had|have|get|got)\b)", "i", text)  # Scots "ah" = I
    for pattern, plain in _SLANG_RES:
        text = pattern.sub(plain, text)
    text = _FILLER.sub("", text)
    # stammered repeats of a function word ("i i want"); "not not", "so so", "had had" mean something
    text = re.sub(r"\b(i|i'm|i've|the|a|to|and|my|it|it's|we|you|he|she|they|that|like|just|but|so and|was|is)"
                  r"(?:\s+\1\b)+", r"\1", text)
    text = re.sub(r"\b(\w+ \w+'?\w*)(?:\s+\1\b)+", r"\1", text)  # "i can't i can't focus"
    return re.sub(r"\s+", " ", text).strip()
