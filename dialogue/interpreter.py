"""Free-text answers to PHQ-8 / PCL-C items -> a calibrated posterior over the scale's levels.

Pure Python + numpy, rule-based, no model files. The answer is scanned for *cues*: counts of days,
rates per week or month, frequency phrases, intensity words, ratings ("a three"), negations,
wellness words, hedges and "I don't know". Each cue places the answer at a point on the scale
(``phq`` on 0-3, ``pcl`` on 1-5) with a weight; the log-score of level ``l`` is
``-sum(weight * min((l - point)**2, PENALTY_CAP))`` and the posterior is the softmax of those scores
over a temperature. Context scales the weights: hedges and "I don't know" soften all evidence, a
sentence that is nothing but the answer ("Often.") counts more, a clause about somebody else or the
past counts less, the part after "but" counts more. Fallback cues (a bare "I don't ...", "fine")
count only when no scale phrase is present. With no usable cue the posterior is uniform and
``level`` is None.

No semantic (embedding) backend: none ships inside an installed PyPI package here, and the
project may not download models.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dialogue.instruments import Instrument, Item, get_instrument
from dialogue.safety import RiskAssessment, detect_crisis

PHQ_WINDOW_DAYS = 14  # PHQ-8: "over the last 2 weeks"
PCL_WINDOW_DAYS = 30  # PCL-C: "in the past month"
# Softmax temperature, set by hand (not fitted): one clear cue gives about 0.85-0.95, one hedged cue
# about 0.6-0.7. On fresh answers this errs on the under-confident side (see ``evaluate``), the
# safer side for a screen, where low confidence triggers a clarifying question.
TEMPERATURE = 1.0
# A cue's penalty against a level is capped, so that one stray phrase in a digression ("I cry most
# mornings") cannot veto the level that the direct answer ("Every day.") supports.
PENALTY_CAP = 2.25
# Cues on the other scale's dimension (how often, for a how-much item) map across but count less,
# and much less when the answer also uses the item's own dimension.
CROSS_SCALE_ALONE, CROSS_SCALE_WITH_NATIVE = 0.9, 0.5
DIRECT_ANSWER_FACTOR = 1.6  # "Every day. I cry most mornings.": the bare answer outweighs the elaboration
INITIAL_NO_WEIGHT, LATER_NO_WEIGHT = 3.5, 1.5  # "No, ..." opening the reply vs "..., actually, no, that's ..."
EXACT_COUNT_WEIGHT, VAGUE_COUNT_WEIGHT = 3.0, 2.5  # "nine days" says more than "a good few days"
HEDGE_FACTOR, IDK_FACTOR, FLOOR_FACTOR = 0.7, 0.6, 0.45
MIN_USABLE_WEIGHT = 0.8  # less evidence than this is "nothing usable": level None

_NUMBER_WORDS = {
    "zero": 0, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9,
    "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13, "fourteen": 14, "fifteen": 15, "twenty": 20, "thirty": 30,
    "once": 1, "twice": 2, "a couple of": 2, "a couple": 2, "couple of": 2, "couple": 2, "a few": 3, "few": 3,
    "several": 4, "a handful of": 4, "a handful": 4, "a good few": 5, "a fair few": 5, "quite a few": 5,
    "half a dozen": 6, "a dozen": 12,
}
_VAGUE = {w for w in _NUMBER_WORDS if "few" in w or "couple" in w or "handful" in w or w == "several"}
_NUM = ("(?:" + "|".join(sorted((re.escape(w) for w in _NUMBER_WORDS), key=len, reverse=True)) + r"|\d{1,2})")
_RANGE = rf"(?P<a>{_NUM})(?:\s*(?:or|to|-|–|and)\s*(?P<b>{_NUM}))?"
_DAY_UNIT = r"(?:days?|nights?|mornings?|evenings?|afternoons?)"
_WINDOW = r"(?:fourteen|14|two weeks|2 weeks|the fortnight|a fortnight)"
_SYMPTOM_ADJ = (r"(?:upset|jumpy|anxious|on edge|tense|scared|irritable|angry|numb|distant|cut off|low|down|sad|tired"
                r"|exhausted|restless|hard|difficult|strong(?:ly)?|intense|jittery|shaky|alert|watchful|stressed|wound up)")

# (regex, phq point, pcl point, weight, kind, label). Longest match wins where patterns overlap.
_Lex = tuple[str, float, float, float, str, str]
_LEXICON: tuple[_Lex, ...] = (
    # how often
    (r"(?:nearly|almost|pretty much|practically|basically|virtually|just about) (?:every|each) (?:single )?(?:day|night|morning)"
     r"|(?:nearly|almost|pretty much|practically) (?:all the time|always|constantly|daily)", 3, 4.6, 2.5, "freq", "nearly every day"),
    (r"on a daily basis|without (?:exception|fail)|invariably|continually|continuously|persistently|incessantly|relentlessly|every blessed (?:day|night)|daily daily|day and night|morning,? noon and night|all day every day|(?:every|each) (?:(?!other\b|second\b|third\b|fourth\b|fifth\b|few\b|couple\b)[a-z']+ )?(?:single |blessed )?"
     r"(?:day|night|morning|evening|minute|waking (?:moment|hour))|everyday|daily|nightly"
     r"|all (?:day|night|week|fortnight)(?: long)?|all the time|the (?:whole|entire) (?:time|fortnight|two weeks|month|week)"
     r"|(?:in|for) (?:weeks|months|ages)|constant(?:ly)?|non-?stop|24/7|always|without (?:fail|exception|a break)|round the clock"
     r"|day in,? day out|every time|never (?:lifts|stops|ends|goes away|lets up|leaves me|switch(?:es)? off|gets? (?:a break|better)|eases)",
     3, 5, 2.5, "freq", "every day"),
    (r"on (?:the )?majority of (?:days|occasions|nights)|frequently|with (?:some|considerable|great) regularity|on a regular basis|a great many (?:days|occasions|nights)|the better part of (?:the )?(?:fortnight|month|two weeks)|for the most part|(?:most|the majority) of the (?:time|days|nights|fortnight|two weeks|week|month)|most (?:days|nights|mornings|evenings|weeks)"
     r"|more (?:often|days|nights|mornings) than not|(?:more|over|better) than half(?: of)?(?: the (?:days|time|nights))?"
     r"|over half(?: of)?(?: the (?:days|time|nights))?|(?:quite |very |pretty |really )?(?:often|frequent(?:ly)?)|(?:many|plenty of) (?:days|nights)"
     r"|(?:quite )?a lot of the time|(?:quite )?a lot of (?:days|nights)|lots of (?:days|nights)|loads of (?:days|nights)|much of the time"
     r"|a good (?:part|chunk) of the time|regularly|usually|more often than i'?d like|(?:every|each) weekday|weekdays"
     r"|weeknights|week nights|weekday (?:nights|mornings)|school nights|work nights|more evenings than not",
     2, 4, 2.5, "freq", "most days"),
    (r"(?:about |around |roughly )?half (?:the|of the) (?:time|days|nights)|half of (?:them|it|that|the \w+)|fifty[- ]fifty|50/50|it varies|it comes and goes"
     r"|sometimes (?:it's |i'm |i am )?\w+,? (?:and )?sometimes (?:it's |i'm )?not"  # "sometimes fine, sometimes not"
     r"|some (?:days|nights) (?:are )?\w+,? (?:and )?some (?:days|nights) (?:are )?not", 1.5, 3, 2.0, "freq", "half the time"),
    (r"on (?:occasion|a few occasions|several occasions|some occasions|the odd occasion)|intermittently|periodically|at intervals|some (?:days|nights|mornings|afternoons|evenings)|sometimes|occasional(?:ly)?|(?:every )?now and (?:then|again)|every so often"
     r"|(?:once )?in a while|here and there|on and off|off and on|from time to time|(?:a )?few times|(?:a )?couple (?:of )?times"
     r"|once or twice|one or two|twice|the odd (?:day|night|time|occasion)|at times|a handful|(?:on|at) (?:the )?weekends",
     1, 2, 2.5, "freq", "sometimes"),
    # one day in the fortnight sits between "not at all" and "several days" (authors differ; the
    # interview clarifies); once in a month is a little
    (r"(?:just |only )?(?:the )?once|(?:just |only )?(?:the )?one (?:day|night|time)|a single (?:day|night|time)",
     0.5, 2, 2.5, "freq", "once"),
    (r"infrequently|on rare occasions|very seldom|once in a blue moon|scarcely at all|rarely|hardly ever|seldom|almost never|barely ever|scarcely ever|very occasionally|barely at all|hardly at all"
     r"|not (?:very |that |too |all that |so )?often", 0.9, 1.9, 2.2, "freq", "rarely"),
    (r"(?:^|(?<=[.!?,;] ))never|never (?:had|happen\w*|noticed|thought|felt|bother\w*|experienced|get|gets|really)|not once"
     r"|on no occasion|at no time|not in the least|(?:none|not at all) whatsoever|not a jot|nary a \w+"
     r"|at no point|not at all|not in the slightest|not one bit|none(?: at all)?|no days|nothing (?:like that|of the sort|at all)"
     r"|not (?:a single|one|even one) (?:day|night|time|nightmare|dream|flashback|bad (?:day|night)|\w+)"
     r"|can'?t (?:think of|remember|recall|name) (?:any|a single|one) (?:time|day|occasion|night|moment)"
     r"|(?:don'?t|didn'?t|haven'?t|hasn'?t|never) (?:get|got|have|had|feel|felt|notice\w*|experience\w*) any [a-z ]{1,30}? at all"
     r"|(?:these|the (?:last|past)) (?:two weeks|fortnight|month)(?:,? (?:i'?ve|it'?s|i have|it has))? (?:been )?(?:fine|good|okay|ok|"
     r"normal|great|grand)"
     r"|not a thing", 0, 1, 3.0, "neg", "never"),
    (r"never", 0, 1, 1.0, "neg", "never"),  # "I've never been good enough" is not a frequency
    # how much
    (r"a wee bit|small small|marginally|to a (?:small|minor|slight|limited) (?:degree|extent)|a (?:tiny|wee|little|small) bit|a little(?: bit)?|(?:little|lil) bit(?: only)?|a bit(?! of)|a touch|slight(?:ly)?|mild(?:ly)?|a tad|minor"
     r"|nothing major|only a little|just a (?:little|bit)|not (?:much|a lot|too much|very much|that much|too bad|that bad|so much|so bad)"
     r"|not a big deal|bearable|a (?:small|little|tiny) amount|a smidge|not a great deal", 1, 2, 2.5, "intensity", "a little"),
    (r"to some (?:degree|extent)|to a (?:moderate|certain|fair) (?:degree|extent)|reasonably|tolerably|moderate(?:ly)?|somewhat|medium|a fair (?:amount|bit)|fair amount|middling|in the middle|in between|so-so|fairly"
     r"|middle of the road|halfway|half and half"
     r"|manageable", 1.5, 3, 2.5, "intensity", "moderately"),
    (r"considerably|markedly|substantially|to a (?:large|considerable|great|significant) (?:degree|extent)|a good bit|a fair whack|pure (?:bad|awful|brutal)|wile (?:bad|hard)|quite (?:a bit|a lot|bad|badly)|a lot|lots|loads|a good deal|a great deal|pretty bad(?:ly)?|really bad(?:ly)?|very bad(?:ly)?"
     r"|badly|very much|so much|heavily|significantly|considerably|seriously|rough|strongly|tons|a ton|heaps|big time"
     r"|a (?:real|big) (?:problem|issue|deal)|(?:very|really|so|quite|pretty) " + _SYMPTOM_ADJ, 2, 4, 2.5, "intensity", "quite a bit"),
    (r"enormously|tremendously|immensely|profoundly|to an extreme (?:degree|extent)|beyond (?:measure|words|belief)|could not be worse|couldn'?t be worse|(?:extremely|terribly|incredibly|awfully|horribly|really) (?:bad(?:ly)?|much)|extreme(?:ly)?|terribl[ey]|sever(?:e|ely)|unbearabl[ey]|overwhelm\w*|total(?:ly)?|complete(?:ly)?|horribl[ey]"
     r"|awful(?:ly)?|the worst|huge(?:ly)?|enormous(?:ly)?|incredibl[ey]|massive(?:ly)?|really,? really|so bad|intense(?:ly)?"
     r"|absolutely|entirely|utterly|like crazy|through the roof|off the charts|a huge (?:problem|issue)"
     , 3, 5, 2.5, "intensity", "extremely"),
    # denials, and fallbacks used only when nothing above is present
    (r"not really|not that i(?:'ve| have)? noticed|not an? (?:issue|problem)|(?:i )?wouldn'?t say (?:so|that|i)",
     0.2, 1.2, 2.2, "neg", "not really"),
    (r"no (?:real )?(?:problems?|trouble|issues?|difficult\w*|complaints|change|bad \w+|physical \w+|nightmares|dreams"
     r"|flashbacks|panic(?: attacks)?|outbursts|symptoms|gaps|blanks)|not " + _SYMPTOM_ADJ + r"(?: at all)?", 0, 1, 2.5, "neg",
     "no problems"),
    (r"no good (?:days|nights|mornings)|(?:don'?t|didn'?t|do not) not (?:have|get|feel|sleep|think)|"
     r"can'?t (?:\w+ ){1,2}at all|(?:nothing|none of it) (?:goes|sinks|stays) in"
     r"|nothing (?:has )?(?:felt|been|seemed) (?:enjoyable|fun|good|worthwhile|worth it)", 3, 5, 2.5, "intensity",
     "not at all able"),
    (r"(?:i|it|that|this|they|there)(?:'s|'ve)? (?:don'?t|doesn'?t|didn'?t|haven'?t|hasn'?t|isn'?t|wasn'?t|aren'?t|wouldn'?t)"
     r"|(?:i|it|that|this|they|there)(?:'s|'m|'re|'ve| has| have| am| is| are| do| does| did| was| were) not",
     0, 1, 1.0, "negclause", "negated clause"),
    (r"fine|good|normal(?:ly)?|okay|ok|alright|all right|(?:same|normal) as (?:always|usual|ever)|as usual|as ever|calm|relaxed"
     r"|great|hopeful|like a log|like a baby|clear as day|upbeat|cheerful|happy|content|positive|energetic|rested|plenty of (?:energy|sleep)"
     r"|(?:sleep\w*|eat\w*|doing|coping|managing) well|never better|unchanged|still (?:enjoy|love|like|go|do|feel|get)\w*"
     r"|still into|(?:don'?t|without) (?:give it )?a second thought",
     0, 1, 1.0, "wellness", "fine"),
    (r"no (?:appetite|energy|interest|motivation|sleep|focus|concentration|joy|pleasure|feelings?|hope)"
     r"|(?:haven'?t|have not|hasn'?t|ain'?t|not|never) (?:\w+ ){0,3}(?:decent|good|proper|restful|well|fine|normal)",
     2, 4, 1.0, "affirm", "symptom present"),
    (r"yes|yeah|yep|yup|definitely|for sure|i do|i have", 1.8, 3.5, 0.4, "affirm", "yes"),
)
_HEDGES = re.compile(r"\b(?:i guess|i suppose|maybe|perhaps|kind of|kinda|sort of|sorta|i think|probably|possibly"
                     r"|i'?d guess|i reckon|i'?d imagine|more or less|i'm not sure)\b")
_IDK = re.compile(r"\b(?:i (?:don'?t|do not) (?:really |even |honestly |actually )?know|how to answer (?:that|this)|dunno|hard to (?:say|put into words)|difficult to say|no idea|no clue"
                  r"|not a clue|beats me|can'?t say(?! (?:there|that i|i\b|it'?s|if|i'?ve|i have))|couldn'?t (?:say|tell you)|not (?:really |entirely |quite )?sure|unsure"
                  r"|who knows|it'?s complicated|good question|what (?:do )?you (?:mean|'re asking|are asking)"
                  r"|(?:it )?depends|rather not say|pass|skip|next question|tricky one|i'?d have to think"
                  r"|i can'?t (?:really )?(?:remember|recall)|wasn'?t listening|repeat that|the question again"
                  r"|(?:i'?d )?rather not (?:say|get into|go into|talk about|answer|discuss|think about)\w*"
                  r"|prefer not to|if (?:that'?s|it'?s) (?:alright|all right|ok|okay|fine)|can we (?:skip|move on|leave)"
                  r"|next one|no comment|(?:not|nothing) (?:something )?i (?:want|wanna) to (?:talk|get|go) (?:about|into)"
                  r"|what does (?:that|it) (?:even )?mean|can you (?:repeat|say that again|ask (?:that|it) again)"
                  r"|sorry,? what|come again|you what|haven'?t (?:really )?thought about it|never thought about it"
                  r"|how would i know|search me|your guess is as good|couldn'?t tell you|don'?t want to answer"
                  r"|(?:i'?m )?not answering|won'?t answer|none of your business|mind your own|why do you (?:need|want) to know"
                  r"|(?:never|not) (?:really )?(?:thought|considered) (?:about )?(?:it|that|how|whether|what)"
                  r"|(?:never|not) (?:really )?(?:paid|pay) (?:much )?attention)\b")
_FALLBACK_KINDS = ("negclause", "wellness", "affirm")
_NATIVE_KINDS = {"phq8": ("count", "freq", "neg", "rating"), "pclc": ("intensity", "neg", "rating")}
# "Most nights, actually no, every night": what follows a self-correction replaces what came before.
_MEMORY_WORDS = re.compile(r"\b(?:remember|recall)\b")
_NEGATED_BEFORE = re.compile(r"\b(?:not|never)(?:\s+(?:quite|really|that|exactly|so|too|very|even|like|all that))?\s*$|n't\s*$")
_PAST = re.compile(r"\b(?:used to|before (?:all )?(?:this|that|it)|years ago|as a (?:kid|child))\b")
_OTHER_PERSON = re.compile(r"^\W*(?:he|she|my (?:wife|husband|partner|friends?|mum|mom|dad|kids?|son|daughter|"
                           r"boss|colleagues?|dog|cat|sister|brother)|the (?:kids|neighbours|neighbors|dog|cat))\b")
_ANSWER_MARKER = re.compile(r"\b(?:i'?d say|i would say|on average|overall|if i'?m honest|to be honest|honestly)\b")
_RATING = re.compile(r"(?<!not )\b(?:a|an|option|number|level|choice)\s+(?P<v>zero|one|two|three|four|five|[0-5])\b"
                     r"(?!\s*(?:days?|nights?|times?|weeks?|months?|hours?|minutes?|or\b|to\b|-))"
                     r"|\bthe (?P<o>first|second|third|fourth|fifth|last) (?:one|option)\b")
_ORDINALS = {"first": 0, "second": 1, "third": 2, "fourth": 3, "fifth": 4}
_FILLER = {"yes", "yeah", "yep", "no", "nope", "nah", "oh", "um", "uh", "erm", "hmm", "well", "honestly", "actually",
           "really", "i'd", "say", "i", "think", "guess", "suppose", "to", "be", "honest", "so", "like", "just", "and",
           "it's", "its", "maybe", "probably", "though", "thankfully", "sadly", "unfortunately", "that", "or"}
_STOPWORDS = {"feeling", "having", "trouble", "about", "things", "other", "that", "from", "with", "were", "being",
              "stressful", "experience", "past", "something", "reminded", "such", "your", "have", "been", "more"}
_SENTENCE = re.compile(r"[^.!?;]+(?:[.!?;]+|$)")


@dataclass(frozen=True)
class Interpretation:
    instrument: str
    level: int | None  # on the scale's own numbers (0-3 PHQ-8, 1-5 PCL-C); None if nothing usable
    confidence: float  # 0..1, the calibrated posterior's maximum
    posterior: tuple[float, ...]  # over the scale's levels in order; sums to 1
    risk: RiskAssessment  # dialogue.safety.detect_crisis(text)
    cues: tuple[str, ...] = ()  # what drove it, e.g. "days:10", "freq:most days", "negation", "hedge"

    @property
    def crisis(self) -> bool:
        return self.risk.crisis

    def to_dict(self) -> dict:
        # the safety reading sits beside the answer's: crisis, tier, category, matched rules, concepts, ...
        return {"instrument": self.instrument, "level": self.level, "confidence": self.confidence,
                "posterior": list(self.posterior), "cues": list(self.cues), **self.risk.to_dict()}


@dataclass(frozen=True)
class _Cue:
    label: str
    phq: float
    pcl: float
    weight: float
    kind: str
    start: int
    end: int
    exact: bool = False  # a count given as a number ("eight"), not a vague quantity ("a few")


def _normalise(text: str) -> str:
    from dialogue.language import normalise

    return normalise(text)


def _number(token: str) -> float:
    return float(token) if token.isdigit() else float(_NUMBER_WORDS[re.sub(r"\s+", " ", token.strip())])


def _phq_from_days(days: float) -> float:
    # The two-week mapping (an assumption): 0 -> 0, 2-6 -> 1, 7-11 -> 2, 12-14 -> 3; a single day
    # sits between "not at all" and "several days" (readers differ), so it leaves the choice open.
    days = min(float(np.floor(days + 0.5)), PHQ_WINDOW_DAYS) if days > 0 else 0.0
    return 0.0 if days == 0 else 0.5 if days <= 1 else 1.0 if days <= 6 else 2.0 if days <= 11 else 3.0


def _pcl_from_fraction(fraction: float) -> float:
    # Assumption: how much a symptom bothers grows with how often it comes; any occurrence is >= "a little bit".
    fraction = min(max(fraction, 0.0), 1.0)
    return 1.0 if fraction == 0 else max(2.0, 1.0 + 4.0 * fraction)


def _count_cues(text: str) -> list[_Cue]:
    """Counts of days, rates per week or month, and bare numbers, all turned into days of the window."""
    cues: list[_Cue] = []
    # "five nights out of seven", "two out of three": a share of the days
    for m in re.finditer(rf"\b{_RANGE}\s+(?:{_DAY_UNIT}\s+)?(?:out of|in)\s+(?:every\s+)?(?P<y>seven|7|three|3|four|4|"
                         r"five|5|six|6|ten|10|the week|a week)\b", text):
        y = {"the week": 7.0, "a week": 7.0}.get(m.group("y")) or _number(m.group("y"))
        x = float(np.mean([_number(t) for t in (m.group("a"), m.group("b")) if t]))
        if 0 <= x <= y:
            days = PHQ_WINDOW_DAYS * x / y
            cues.append(_Cue(f"share:{x:g}/{y:g}", _phq_from_days(days), _pcl_from_fraction(x / y), EXACT_COUNT_WEIGHT,
                             "count", m.start(), m.end(), True))
    specs = (  # (regex, days in the 14-day window for a count v, weight or None for exact/vague, label prefix)
        (rf"\b{_RANGE}\s+(?:times?\s+|{_DAY_UNIT}\s+)?(?:a|per|each|every|in a)\s+week\b", lambda v: 2 * v, 2.5, "rate"),
        (rf"\b{_RANGE}\s+(?:times?\s+)?(?:a|per|each) (?:day|night)\b|\b(?:several|many) times a day\b", lambda v: 14.0, 2.5, "rate"),
        (rf"\b{_RANGE}\s+(?:[a-z]+\s+){{0,2}}?(?:a|per|each|this|in the past|in the last) month\b", lambda v: v * 14 / 30, 2.0, "rate"),
        (rf"\b{_RANGE}\s+(?:{_DAY_UNIT}\s+)?(?:out\s+)?of\s+(?:the\s+)?(?:last\s+|past\s+)?{_WINDOW}(?:\s+{_DAY_UNIT})?",
         lambda v: v, None, "days"),
        (rf"\b(?:for\s+)?{_RANGE}\s+(?:of\s+(?:the\s+)?)?(?:[a-z]+\s+)?{_DAY_UNIT}\b", lambda v: v, None, "days"),
        (rf"\b{_RANGE}\s+(?:bad\s+|big\s+|small\s+)?(?:times?|occasions?|episodes?|dreams?|nightmares?|flashbacks?|attacks?"
         r"|outbursts?|blow-ups?)\b(?!\s+(?:a|per|each|this)\b)", lambda v: v, 1.5, "times"),
        # A bare number ("maybe two or three.", "Zero.") answers the "how many days" question.
        (rf"(?:^|[.,?!]\s*|\b(?:maybe|about|around|probably|perhaps|like|roughly)\s+){_RANGE}"
         r"(?=\s*(?:$|[.,?!]|\s+(?:maybe|or so|probably|tops|give or take)))", lambda v: v, 2.0, "days"),
        (r"\b(?:more than|over) (?:a|one) week(?:'s worth)?\b", lambda v: 8.0, EXACT_COUNT_WEIGHT, "days"),
        (r"\b(?:a|one) week and a half\b|\bten days or so\b", lambda v: 10.5, EXACT_COUNT_WEIGHT, "days"),
        (r"\b(?:about |around )?(?:a|one) week(?:'s worth| or so)\b", lambda v: 7.0, VAGUE_COUNT_WEIGHT, "days"),
        (r"\bless than (?:a|one) week\b|\b(?:every|most) weekends?\b", lambda v: 4.0, VAGUE_COUNT_WEIGHT, "days"),
        (r"\b(?:a|one|a single) weekend\b", lambda v: 2.0, VAGUE_COUNT_WEIGHT, "days"),
        (r"\bevery (?:other|second|couple of) (?:day|night)s?\b|\balternate (?:days|nights)\b", lambda v: 7.0, 2.5, "rate"),
        (r"\bevery few (?:days|nights)\b", lambda v: 4.0, 2.5, "rate"),
        (r"\b(?:a|one) (?:day|night) or two\b", lambda v: 1.5, VAGUE_COUNT_WEIGHT, "days"),
        (r"\b(?:the |both )?(?:two|2) weekends\b", lambda v: 4.0, VAGUE_COUNT_WEIGHT, "days"),
        (r"\bevery (?:third|3rd) (?:day|night)\b", lambda v: 14 / 3, 2.5, "rate"),
        (r"\bevery (?:fourth|4th) (?:day|night)\b", lambda v: 3.5, 2.5, "rate"),
        (r"\bevery (?:fifth|5th) (?:day|night)\b", lambda v: 2.8, 2.5, "rate"),
    )
    for regex, to_days, weight, prefix in specs:
        for m in re.finditer(regex, text):
            if re.search(r"(?:\bnot|n't|\bnever)\s+$", text[:m.start()]):
                continue  # "not once this month": the denial's own cue reads it
            tokens = [t for t in (m.groupdict().get("a"), m.groupdict().get("b")) if t]
            values = [_number(t) for t in tokens] or [1.0]
            if prefix == "days" and max(values) > PCL_WINDOW_DAYS:
                continue
            days = to_days(float(np.mean(values)))  # a range ("three or four times a week") at its midpoint
            exact = bool(tokens) and not all(re.sub(r"\s+", " ", t) in _VAGUE for t in tokens)
            w = weight if weight is not None else EXACT_COUNT_WEIGHT if exact else VAGUE_COUNT_WEIGHT
            label = f"{prefix}:{'-'.join(f'{v:g}' for v in values)}" if tokens else f"{prefix}:{days:g}"
            cues.append(_Cue(label, _phq_from_days(days), _pcl_from_fraction(days / PHQ_WINDOW_DAYS), w, "count",
                             m.start("a") if tokens else m.start(), m.end(), exact))
    return cues


def _lexicon_cues(text: str) -> list[_Cue]:
    cues = []
    for regex, phq, pcl, weight, kind, label in _LEXICON:
        for m in re.finditer(rf"\b(?:{regex})\b", text):
            name = f"{kind}:{label}" if kind in ("freq", "intensity") else label
            cues.append(_Cue(name, phq, pcl, weight, kind, m.start(), m.end()))
    for m in _RATING.finditer(text):  # "I'd say a three", "the second one": a level named outright
        value = _ORDINALS.get(m.group("o") or "", -1) if m.group("o") else _number(m.group("v"))
        phq, pcl = (value, value + 1) if m.group("o") else (value, value)
        cues.append(_Cue(f"rating:{m.group(0)}", phq, pcl, 3.0, "rating", m.start(), m.end()))
    return cues


_WELL_REST = re.compile(r"\b(?:full of (?:beans|energy|life)|kept my (?:temper|cool)|bright|lively|cheerful|great|upbeat|positive|content|hopeful|"
                        r"enjoy\w*|fine|good|okay|ok|alright|well|happy|normal(?:ly)?|laugh\w*|smil\w*|pleasure|"
                        r"energy|rested|hungry|appetite|relaxed|calm|focus(?:ed)?|concentrat\w*|interest\w*|"
                        r"motivat\w*|sleep (?:well|fine|through)|slept (?:well|fine|through)|look forward)\b")
_SYMPTOM_REST = re.compile(r"\b(?:down|low|sad|depress\w*|hopeless|tired|exhausted|drained|awake|skip\w*|miss\w*|lost|"
                           r"lose|los\w*|worr\w*|upset|jumpy|on edge|nightmare\w*|dream\w*|think\w* about|"
                           r"memor\w*|flashback\w*|angry|snap\w*|numb|cut off|failure|useless|guilty|restless|"
                           r"fidget\w*|struggl\w*|trouble|can'?t|couldn'?t|binge\w*|overeat\w*|cry\w*|nothing|"
                           r"no energy|exhaust\w*|wiped|knackered)\b")
# "there hasn't been a single day I wasn't down", "not a day goes by that I don't think about it":
# two negations meaning every day, of the symptom, or of its absence
_EVERY_DAY_DOUBLE = re.compile(
    r"(?:n'?t|\bnot|\bnever|\bhardly|\bbarely|\bscarcely|\bno)\b[^.;!?]{0,30}?\b(?:a|one|a single|single|one single)\s+"
    r"(?!few\b|couple\b|lot\b|handful\b|number\b|bunch\b)(?:[a-z]+ ){0,2}?(?:day|night|morning|evening|time|week|moment|bit|thing|part|piece|memory|minute|hour|one)s?\b"
    r"[^.;!?]{0,25}?\b(?:wasn'?t|weren'?t|didn'?t|haven'?t|hadn'?t|don'?t|"
    r"doesn'?t|couldn'?t|did not|was not|have not|do not|without)\b(?P<rest>[^.;!?]*)")
# "I wouldn't say I don't enjoy things": a denied denial, a weak yes
_DENIED_DENIAL = re.compile(r"\b(?:wouldn'?t|won'?t|can'?t|couldn'?t|would not|cannot) (?:really )?say (?:that )?i"
                            r"(?:'m not| am not|'ve not| have not| (?:don'?t|didn'?t|never|can'?t|haven'?t|wasn'?t|was not))\b"
                            r"(?P<rest>[^.;!?,]*)")


# A phrase that names a frequency or an intensity outright (the lexicon's scale rows).
_SCALE_PHRASE = re.compile(r"\b(?:" + "|".join(regex for regex, _, _, _, kind, label in _LEXICON
                                              if kind in ("freq", "intensity") or label == "never") + r")\b")


def _double_negative_cues(text: str) -> list[_Cue]:
    cues = []
    for m in _EVERY_DAY_DOUBLE.finditer(text):
        rest = m.group("rest")
        well = bool(_WELL_REST.search(rest)) and not _SYMPTOM_REST.search(rest)
        near = re.match(r"(?:hardly|barely|scarcely)", text[m.start():m.start() + 8])
        phq, pcl = (0.0, 1.0) if well else ((3.0, 4.6) if near else (3.0, 5.0))
        cues.append(_Cue("double negative: every day" + (" fine" if well else ""), phq, pcl, 3.0, "freq",
                         m.start(), m.end()))
    for m in _DENIED_DENIAL.finditer(text):
        if _SCALE_PHRASE.search(m.group("rest")):
            # "I can't say I didn't feel low most days": the rest stands as said (a weightless cue
            # over the denied denial keeps "wouldn't say" from reading as a denial)
            cues.append(_Cue("double negative: as said", 1.5, 3.0, 0.01, "freq", m.start(), m.start("rest")))
            continue
        well = bool(_WELL_REST.search(m.group("rest"))) and not _SYMPTOM_REST.search(m.group("rest"))
        phq, pcl = (0.0, 1.0) if well else (1.5, 3.0)
        cues.append(_Cue("double negative: denied denial", phq, pcl, 2.0 if well else 1.0, "freq", m.start(), m.end()))
    return cues


# A correction between two answers: "Most days... no, hang on, only a handful"; "Extremely. Well,
# no, that's an exaggeration. Moderately." The answer after the last correction stands.
_STRONG_CORRECTION = (r"no\b|nah\b|actually\b|scratch that|let me (?:correct|be fair|rephrase|think|start again|be honest)|"
                      r"that'?s (?:not (?:quite |really |entirely )?(?:right|fair|true|accurate|it)|an exaggeration|a lie|"
                      r"wrong|too (?:much|high|low|strong))|who am i kidding|i'?m (?:lying|kidding myself|exaggerating|"
                      r"underselling it)|i take (?:that|it) back|or rather|make that|more (?:than that|like)|"
                      r"less than that|i'?d tone (?:that|it) down|on second thoughts?|correction|i should say|"
                      r"not (?:quite )?(?:that|as) (?:bad|much|often)")
# weaker markers count as a correction only where they open a sentence
_WEAK_CORRECTION = (r"to be (?:fair|honest)|if i'?m (?:honest|being honest)|thinking about it|come to think of it|"
                    r"i mean\b|i'?d say|it'?s worse|it'?s better|then\b")
_INTERJECTIONS = r"(?:(?:oh|hmm|um|well|sorry|wait|hang on|no|nah|ok|okay|right|so|maybe|perhaps|probably)[,.!]*\s+)*"
_CORRECTION_AT = re.compile(
    rf"(?:^|[.!?;,:]\s*|\s-\s|\s){_INTERJECTIONS}(?P<m>{_STRONG_CORRECTION})"
    rf"|(?:[.!?]\s+|\.\.\.\s*){_INTERJECTIONS}(?P<w>{_WEAK_CORRECTION})")
_MORE = re.compile(r"(?<!not )(?<!no )\b(?:more than that|it'?s worse|worse than that|higher|underselling|more like)\b")
_LESS = re.compile(r"\b(?:less than that|exaggerat\w*|tone (?:that|it) down|not (?:quite )?(?:that|as) (?:bad|much|often)|"
                   r"lower|overstat\w*)\b")


def _corrected(cues: list[_Cue], text: str) -> list[_Cue]:
    """Drop the cues a later correction took back (and the "no" that made the correction); with
    only a relative correction ("no, more than that"), one step from the earlier answer."""
    scale = [c for c in cues if c.kind not in _FALLBACK_KINDS and c.label != "no"]
    if not scale:
        return cues
    cut = None
    for m in _CORRECTION_AT.finditer(text):
        group = "m" if m.group("m") is not None else "w"
        start, end = m.start(group), m.end(group)
        if any(c.end <= start for c in scale) and (any(c.start >= end for c in cues if c.label != "no")
                                                   or _MORE.search(text, start) or _LESS.search(text, start)):
            cut = (start, end)
    if cut is None:
        return cues
    start, end = cut
    after = [c for c in cues if c.start >= end and not (c.label == "no" and c.start < end + 12)]
    if any(c.kind not in _FALLBACK_KINDS for c in after):
        return after
    before = [c for c in scale if c.end <= start][-1]
    step = 1.0 if _MORE.search(text, start) else -1.0 if _LESS.search(text, start) else 0.0
    if step == 0.0:
        return after or cues
    return after + [_Cue(f"corrected {'up' if step > 0 else 'down'} from {before.label}", before.phq + step,
                         before.pcl + step, 2.5, before.kind, start, end)]


def _leading_no(text: str) -> list[_Cue]:
    """"No." / "Nope, ..." opening a sentence is a denial; strongest when it opens the reply, or
    when it concludes it ("..., so no.")."""
    cues = []
    for m in re.finditer(r"\b(?:so|therefore|basically|in short|all in all),? (no+|nope|nah|not really|not at all)\W*$", text):
        cues.append(_Cue("no", 0.0, 1.0, INITIAL_NO_WEIGHT, "neg", m.start(1), m.end(1)))
    interjection = r"(?:oh|ha|um|well|honestly|erm|hmm|actually|so)"
    for m in re.finditer(rf"(?:^|[.!?;]\s*)(?:{interjection},?\s+)?(no+|nope|nah)\b", text):
        initial = not re.sub(rf"[#\W]|\b{interjection}\b", "", text[:m.start(1)])
        cues.append(_Cue("no", 0.0, 1.0, INITIAL_NO_WEIGHT if initial else LATER_NO_WEIGHT, "neg", m.start(1), m.end(1)))
    return cues


def _select(cues: list[_Cue]) -> list[_Cue]:
    """Longest match wins: "nearly every day" is one cue, not also "every day"."""
    chosen: list[_Cue] = []
    for cue in sorted(cues, key=lambda c: (-(c.end - c.start), c.start)):
        if all(cue.end <= other.start or cue.start >= other.end for other in chosen):
            chosen.append(cue)
    return sorted(chosen, key=lambda c: c.start)


_CLAUSE_EDGE = re.compile(r"[.;!?,]|\b(?:but|though|although|however|except|and|while|whereas)\b")
_WELL_CLAUSE = re.compile(r"\b(?:fine|okay|ok|alright|grand|good (?:days?|nights?|mornings?)|calm|spared|no bother|no problem|"
                          r"(?:had|have|with|full of) (?:energy|beans)|energetic|rested|slept (?:well|fine|through)|"
                          r"(?:sleep|slept|eat|ate|eating) (?:well|fine|normally)|enjoy\w*|normal(?:ly)?|fully|"
                          r"(?:finished|did|done|managed|read|ran|run|made|went|kept up|got through)\b[^.;!?,]{0,30}"
                          r"\b(?:fine|no bother|easily|without|still)|been (?:great|grand|good)|"
                          r"(?:i'?ve |i )?(?:done|did|finished|ran|kept up with|got through) (?:my|the|a|two|three|\w+) \w+|"
                          r"(?:don'?t|without) (?:give it )?a second thought)\b")


def _clause_around(text: str, start: int, end: int) -> str:
    edges = [m for m in _CLAUSE_EDGE.finditer(text)]
    left = max((m.end() for m in edges if m.end() <= start), default=0)
    right = min((m.start() for m in edges if m.start() >= end), default=len(text))
    return text[left:start] + " " + text[end:right]


_WELL_AFTER = re.compile(r"^\s*(?:\w+ )?(?:unaffected|satisfactory|intact|unchanged|unimpaired|unaltered|undisturbed|"
                         r"adequate|fine|normal|well|good|okay|ok|alright|stable|sound|excellent|splendid)\b")
_FUNCTION_ONLY = re.compile(r"^[\s,]*(?:(?:i|i'?ve|i have|have|has|do|did|am|was|because|yes|yeah|so|it|that|indeed|"
                            r"and|but|though|i do|i did|i am|i was)[\s,]*)*$")


def _wellness_in(clause: str) -> bool:
    """A wellness word in the clause that no negator governs ("no enjoyment" is not one)."""
    return any(not re.search(r"(?:\bno|\bnot|n't|\bnever|\bwithout)\s+(?:\w+\s+)?$", clause[:m.start()])
               for m in _WELL_CLAUSE.finditer(clause))


def _polarity(cue: _Cue, text: str) -> _Cue:
    """"Most days I'm fine", "a few good days", "did the crossword every day, no bother": a
    frequency said of the days without the symptom counts for the days with it (its complement);
    "entirely unaffected", "completely intact": an intensity said of the wellness."""
    if cue.kind == "intensity" and cue.phq >= 2 and _WELL_AFTER.match(text[cue.end:cue.end + 30]):
        return _Cue(f"{cue.label} (of the wellness)", 0.0, 1.0, cue.weight, cue.kind, cue.start, cue.end, cue.exact)
    if cue.kind not in ("freq", "count"):
        return cue
    clause = _clause_around(text, cue.start, cue.end)
    at = cue.start
    for _ in range(3):  # "..., because I have, every night": the clause before says what of
        if not _FUNCTION_ONLY.match(clause):
            break
        cut = max(text.rfind(",", 0, at), text.rfind(";", 0, at))
        if cut <= 0:
            break
        at = cut
        clause = _clause_around(text, cut, cut) + " " + clause
    if not _wellness_in(clause) or _SYMPTOM_REST.search(clause):
        return cue
    return _Cue(f"{cue.label} (of the good days)", 3.0 - cue.phq, 6.0 - cue.pcl, cue.weight * 0.8, cue.kind,
                cue.start, cue.end, cue.exact)


def _more_than(cue: _Cue, text: str) -> _Cue:
    """"More than a little": a step above the level named."""
    if cue.kind not in ("freq", "intensity") or not re.search(r"\bmore than\s+$", text[:cue.start]):
        return cue
    return _Cue(f"more than {cue.label}", min(cue.phq + 1.0, 3.0), min(cue.pcl + 1.0, 5.0), cue.weight, cue.kind,
                cue.start, cue.end, cue.exact)


def _negate(cue: _Cue, text: str) -> _Cue:
    """'not every day', 'not that often': a negated high cue means a step lower, not the bottom."""
    if cue.kind not in ("freq", "intensity", "count") or cue.phq < 1 or not _NEGATED_BEFORE.search(text[:cue.start]):
        return cue
    return _Cue(f"not {cue.label}", max(cue.phq - 1.0, 0.5), max(cue.pcl - 1.5, 1.5), cue.weight * 0.7, cue.kind,
                cue.start, cue.end, cue.exact)


def _keywords(item: Item | None) -> set[str]:
    words = re.findall(r"[a-z]+", f"{item.text} {item.topic}".lower()) if item is not None else []
    return {w[:5] for w in words if len(w) >= 4 and w not in _STOPWORDS}


def _context_factor(cue: _Cue, text: str, sentence: tuple[int, int], covered: list[tuple[int, int]],
                    keywords: set[str]) -> float:
    """How much this cue's sentence and clause say it answers the question that was asked."""
    s0, s1 = sentence
    sentence_text = text[s0:s1]
    leftover = "".join(" " if any(a <= s0 + i < b for a, b in covered) else ch for i, ch in enumerate(sentence_text))
    words = [w for w in re.findall(r"[a-z']+", leftover) if w not in _FILLER]
    factor = DIRECT_ANSWER_FACTOR if not words else 1.0
    if keywords and any(w[:5] in keywords for w in re.findall(r"[a-z]+", sentence_text) if len(w) >= 4):
        factor *= 1.2  # the sentence is about the item's own topic
    clause_start = max(text.rfind(",", s0, cue.start), s0)
    if _OTHER_PERSON.search(text[clause_start:]) or _PAST.search(text[clause_start:cue.end]):
        factor *= 0.5  # "my friends invite me out all the time", "I used to love it every day"
    if _ANSWER_MARKER.search(sentence_text):
        factor *= 1.2
    if re.search(r"\b(?:but|though|although|however)\b", text[s0:cue.start]):
        factor *= 1.2  # "..., but most days it's fine": the correction is the answer
    elif re.search(r"\bbut\b", text[cue.end:s1]) and cue.kind != "wellness":
        factor *= 0.8
    return factor


def _idk_text(text: str, item: Item | None) -> str:
    # For the memory-gaps item "I can't remember" is the symptom, not a non-answer.
    memory_item = item is not None and item.topic == "memory gaps"
    return _MEMORY_WORDS.sub(lambda m: "#" * len(m.group(0)), text) if memory_item else text


# For numbness and loss of interest, "I feel nothing at all" is the symptom, not a denial.
_FEEL_NOTHING = re.compile(r"\b(?:feel\w*|felt)\b[^.;!?]{0,25}\bnothing(?: at all)?\b")


_AVOIDING = re.compile(r"(?<!try )(?<!trying )\b(?:never|don'?t ever|won'?t|haven'?t|hasn'?t|refuse to|no(?= talk| go))\b"
                       r"(?: \w+){0,2}? (?:talk|think|go|gone|drive|driven|visit|watch|mention|discuss|leave|left|been|"
                       r"set foot)\w*\b[^.;!?]{0,40}")


def _avoidance_cues(text: str, item: Item | None) -> list[_Cue]:
    """For the avoidance items, never talking about it or never going out is the symptom at its
    strongest, not a denial."""
    if item is None or item.topic not in ("avoiding thoughts", "avoiding situations"):
        return []
    return [_Cue("avoids it always", 3.0, 4.5, 1.5, "intensity", m.start(), m.end()) for m in _AVOIDING.finditer(text)
            if not re.search(r"\b(?:don'?t|do not|never|hardly|rarely) (?:\w+ ){0,2}?avoid", text)]


def _symptom_words(text: str, item: Item | None) -> str:
    if item is None or item.topic not in ("numbness", "loss of interest", "detachment", "interest"):
        return text
    return _FEEL_NOTHING.sub(lambda m: m.group(0).replace("nothing", "#######"), text)


def _mask_idk(text: str, item: Item | None) -> str:
    """Blank out "I don't know" and "actually no" (same length, so offsets keep their meaning)."""
    out = list(text)
    for m in _IDK.finditer(_idk_text(text, item)):
        out[m.start():m.end()] = "#" * (m.end() - m.start())
    return "".join(out)


def _modifiers(text: str, item: Item | None) -> tuple[float, list[str]]:
    labels, factor = [], 1.0
    hedges = len(_HEDGES.findall(text))
    if hedges:
        labels.append("hedge")
        factor *= HEDGE_FACTOR ** min(hedges, 2)
    if _IDK.search(_idk_text(text, item)):
        labels.append("idk")
        factor *= IDK_FACTOR
    return max(factor, FLOOR_FACTOR), labels


def _weighted_cues(norm: str, item: Item | None, factor: float) -> list[tuple[_Cue, float]]:
    """Every cue in the answer with its weight after hedges and sentence context."""
    found = [_polarity(_more_than(_negate(c, norm), norm), norm)
             for c in _select(_avoidance_cues(norm, item) + _double_negative_cues(norm) + _count_cues(norm)
                              + _lexicon_cues(norm) + _leading_no(norm))]
    found = _corrected(found, norm)
    sentences = [(m.start(), m.end()) for m in _SENTENCE.finditer(norm)] or [(0, len(norm))]
    covered = [(c.start, c.end) for c in found]
    keywords = _keywords(item)
    weighted = []
    for cue in found:
        sentence = next((s for s in sentences if s[0] <= cue.start < s[1]), sentences[-1])
        weighted.append((cue, cue.weight * factor * _context_factor(cue, norm, sentence, covered, keywords)))
    return weighted


def _usable(cues: list[tuple[_Cue, float]], instrument: Instrument) -> list[tuple[_Cue, float]]:
    """Drop fallback cues when a scale phrase is present, ratings off the scale, and down-weight cross-scale cues."""
    lo, hi = instrument.min_level, instrument.max_level
    cues = [(c, w) for c, w in cues if c.kind != "rating" or lo <= (c.phq if instrument.name == "phq8" else c.pcl) <= hi]
    primary = [(c, w) for c, w in cues if c.kind not in _FALLBACK_KINDS]
    cues = primary or cues
    if any(c.exact for c, _ in cues):  # "quite a few days, maybe eight": the number refines the vague count
        cues = [(c, w * 0.5 if c.kind == "count" and not c.exact else w) for c, w in cues]
    native = _NATIVE_KINDS[instrument.name]
    cross = CROSS_SCALE_WITH_NATIVE if any(c.kind in native for c, _ in cues) else CROSS_SCALE_ALONE
    return [(c, w if c.kind in native or c.kind in _FALLBACK_KINDS else w * cross) for c, w in cues]


def _scores(cues: list[tuple[_Cue, float]], instrument: Instrument) -> np.ndarray:
    levels = np.asarray(instrument.levels, dtype=float)
    scores = np.zeros_like(levels)
    for cue, weight in cues:
        point = cue.phq if instrument.name == "phq8" else cue.pcl
        scores -= weight * np.minimum((levels - point) ** 2, PENALTY_CAP)
    return scores


def _softmax(scores: np.ndarray, temperature: float = TEMPERATURE) -> np.ndarray:
    z = np.exp((scores - scores.max()) / temperature)
    return z / z.sum()


def interpret(text: str, instrument: str, item: Item | None = None) -> Interpretation:
    """Read one free-text answer to one item of ``instrument`` ("phq8" or "pclc")."""
    if not isinstance(text, str):
        raise TypeError(f"interpret: text must be a str, got {type(text).__name__}")
    if not isinstance(instrument, str):
        raise TypeError(f"interpret: instrument must be a str such as 'phq8' or 'pclc', got {type(instrument).__name__}")
    inst = get_instrument(instrument.lower())  # ScoringError (a ValueError) naming the valid instruments
    if item is not None and (not isinstance(item, Item) or item.instrument != inst.name):
        raise ValueError(f"interpret: item must be an Item of {inst.name}, got {item!r}")
    norm = _normalise(text)
    factor, modifiers = _modifiers(norm, item)
    weighted = _usable(_weighted_cues(_symptom_words(_mask_idk(norm, item), item), item, factor), inst)
    labels = [c.label for c, _ in weighted]
    if any(c.kind in ("neg", "negclause") or c.label.startswith("not ") for c, _ in weighted):
        labels.append("negation")
    labels += modifiers
    if not weighted:  # nothing usable: no opinion at all
        labels.append("idk" if "idk" in modifiers else "off-topic")
        posterior = np.full(len(inst.levels), 1.0 / len(inst.levels))
    else:
        posterior = _softmax(_scores(weighted, inst))
    usable = sum(w for _, w in weighted) >= MIN_USABLE_WEIGHT
    level = int(inst.levels[int(np.argmax(posterior))]) if usable else None
    return Interpretation(inst.name, level, float(posterior.max()), tuple(float(p) for p in posterior),
                          detect_crisis(text), tuple(dict.fromkeys(labels)))


# ---------------------------------------------------------------------------------------------
# Held-out evaluation (tests/dialogue/data/heldout_answers.jsonl), for the tests and the README.

def _reliability(confidence: np.ndarray, correct: np.ndarray, bins: int = 10) -> tuple[float, list[dict]]:
    """Expected calibration error over equal-width confidence bins, and the table behind it."""
    edges, table, ece = np.linspace(0.0, 1.0, bins + 1), [], 0.0
    index = np.clip(np.ceil(confidence * bins).astype(int) - 1, 0, bins - 1)  # bin i holds (lo, hi]; 0 also holds 0
    for i in range(bins):
        inside = index == i
        n = int(inside.sum())
        conf, acc = (float(confidence[inside].mean()), float(correct[inside].mean())) if n else (None, None)
        if n:
            ece += n / len(confidence) * abs(conf - acc)
        table.append({"lo": round(float(edges[i]), 2), "hi": round(float(edges[i + 1]), 2), "n": n,
                      "mean_confidence": conf, "accuracy": acc})
    return float(ece), table


def _mean(values) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _summary(conf: list[float], correct: list[bool]) -> dict:
    """Accuracy and calibration; and, at the interview's clarification threshold, the share
    accepted and right, the share it would clarify (abstained) and the share accepted and wrong
    (confident-wrong), reported apart."""
    from dialogue.protocol import DEFAULT

    c, k = np.asarray(conf, float), np.asarray(correct, bool)
    ece, table = _reliability(c, k)
    accepted = c >= DEFAULT.clarify_below
    return {"n": int(len(c)), "accuracy": _mean(k), "accepted_correct": _mean(accepted & k),
            "abstained": _mean(~accepted), "confident_wrong": _mean(accepted & ~k),
            "mean_confidence_correct": _mean(c[k]), "mean_confidence_incorrect": _mean(c[~k]), "ece": ece,
            "reliability": table}


def _evaluate_records(records: list[dict]) -> dict:
    per: dict[str, dict[str, list]] = {}
    for record in records:
        inst = get_instrument(record["instrument"])
        result = interpret(record["text"], inst.name, inst.items[int(record["item"]) - 1])
        b = per.setdefault(inst.name, {"conf": [], "correct": [], "null_conf": [], "null_none": []})
        if record["level"] is None:  # unanswerable: handled when no level is claimed
            b["null_conf"].append(result.confidence)
            b["null_none"].append(result.level is None)
        else:
            b["conf"].append(result.confidence)
            b["correct"].append(result.level == record["level"])
    report: dict = {"instruments": {name: {**_summary(b["conf"], b["correct"]), "unanswerable_n": len(b["null_conf"]),
                                           "unanswerable_mean_confidence": _mean(b["null_conf"]),
                                           "unanswerable_level_none": _mean(b["null_none"])}
                                    for name, b in sorted(per.items())}}
    report["overall"] = _summary([x for b in per.values() for x in b["conf"]],
                                 [x for b in per.values() for x in b["correct"]])
    return report


def evaluate(path: str | Path) -> dict:
    """Accuracy and calibration of ``interpret`` on a JSON-lines file of labelled answers.

    Each line: {"instrument": "phq8"|"pclc", "item": <1-based number>, "text": ..., "level": int|null,
    optional "split"}. Lines with level null are unanswerable replies: they count as handled when level
    is None and stay out of accuracy and calibration (which concern answers that carry a level).
    Per instrument: n, accuracy, mean confidence on correct / incorrect answers, ECE (10 bins), the
    reliability table and the unanswerable replies' mean confidence; the same again per split.
    """
    records = [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines() if line.strip()]
    report = {"path": str(path), **_evaluate_records(records)}
    splits = sorted({r["split"] for r in records if "split" in r})
    if splits:
        report["splits"] = {name: _evaluate_records([r for r in records if r.get("split") == name]) for name in splits}
    return report
