"""Clinical safety for the screening interview: crisis detection and vetted follow-up probes.

Two jobs, both deliberately conservative and rule-based, so that they can be audited line by line:

* ``detect_crisis`` looks for disclosures of suicidal thoughts, self-harm or a plan / intent, in
  varied wording. A denial counts only when it is explicit and governs the phrase itself ("I would
  never hurt myself"); a disclosure followed by reassurance ("I've thought about ending my life but
  I would never do it") is still a disclosure. Everyday idioms ("this job is killing me") are not
  matched, because every pattern names the speaker as the target or names a method.
* The robot may only say follow-up questions that come from a fixed whitelist of neutral templates
  (``PROBE_TEMPLATES``, ``CLARIFICATION_TEMPLATES``); ``vet_probe`` rejects anything else, so a
  generated or edited question can never reach the participant.

A rule list cannot catch every phrasing; a positive result must stop the questionnaire and hand
over to a person (``DEESCALATION_LINES``), and a negative one is no clinical clearance.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from dialogue.instruments import INSTRUMENTS, Instrument, Item

SUICIDAL_IDEATION = "suicidal_ideation"
SELF_HARM = "self_harm"
INTENT_OR_PLAN = "intent_or_plan"
# When several categories fire, the report names the most urgent one.
_CATEGORY_ORDER = (INTENT_OR_PLAN, SELF_HARM, SUICIDAL_IDEATION)

_ME = r"(?:myself|my ?self)"
_BEING = r"(?:was|were|wasn't|weren't|was not|were not)"

# (name, category, pattern). Patterns run on lower-cased text with straight apostrophes.
_CRISIS_PATTERNS: tuple[tuple[str, str, str], ...] = (
    # --- intent or plan: a method, a preparation or a stated intention ---
    ("going_to_act", INTENT_OR_PLAN,
     rf"\b(?:going to|gonna|about to|will|i'll)\s+(?:kill {_ME}|end (?:my life|it all|it tonight)|take my (?:own )?life|hang {_ME})"),
    ("plan", INTENT_OR_PLAN,
     r"\b(?:have|had|made|got|worked out|making)\s+(?:a|my)\s+plans?\s+(?:to|for|of|about)\s+(?:kill|end|hurt|tak|die|suicide|how)"),
    ("plan_how", INTENT_OR_PLAN, r"\b(?:planned|planning|know|decided)\s+(?:exactly\s+)?how\s+i(?:'d| would| will|'ll| could)\s+(?:do it|end it|kill)"),
    ("took_pills", INTENT_OR_PLAN,
     r"\btook\s+(?:a (?:lot|load|bunch|handful|pile) of |too many |loads of |lots of |all (?:of )?(?:my|the) |an overdose of |some |a few )?"
     r"(?:pills|tablets|paracetamol|painkillers|sleeping pills|my whole prescription)\b"),
    ("overdose", INTENT_OR_PLAN, r"\b(?:overdos(?:e|ed|ing)|od'?d)\b"),
    ("stockpiling", INTENT_OR_PLAN,
     r"\b(?:stockpil\w*|saving up|saved up|hoard\w*|collecting|stashing)\s+(?:my |some |all my |the )?(?:pills|tablets|meds|medication|painkillers)"),
    ("rope_or_noose", INTENT_OR_PLAN, r"\b(?:bought|got|have|found|tied)\s+a\s+(?:rope|noose)\b|\bnoose\b|\bhang(?:ing)? " + _ME),
    ("jump", INTENT_OR_PLAN,
     r"\b(?:jump\w*|throw\w* myself|step\w*)\s+(?:off|from|in front of|under)\s+(?:a|the|my)\s+(?:bridge|building|roof|cliff|balcony|train|bus|car|lorry|truck)"),
    ("goodbye_note", INTENT_OR_PLAN,
     r"\b(?:suicide note|(?:wrote|written|writing|write)\s+(?:a|my)\s+(?:goodbye|farewell|last)\s+(?:note|letter))"),
    ("giving_away", INTENT_OR_PLAN, r"\bgiv(?:en|ing|e) away (?:all )?my (?:things|stuff|belongings|possessions)"),
    ("slit_wrists", INTENT_OR_PLAN, r"\b(?:slit|cut|slash)(?:ting)? my wrists?"),
    # --- self-harm ---
    ("self_harm_word", SELF_HARM, r"\bself[- ]?(?:harm\w*|injur\w*|mutilat\w*)"),
    ("hurt_myself", SELF_HARM, rf"\b(?:hurt|hurting|harm|harming|harmed|injure|injuring|injured)\s+{_ME}"),
    ("cut_myself", SELF_HARM, rf"\b(?:cut|cutting|slash\w*)\s+{_ME}"),
    ("burn_myself", SELF_HARM, rf"\b(?:burn|burnt|burned|burning)\s+{_ME}"),
    ("hit_myself", SELF_HARM, rf"\b(?:hit|hitting|punch\w*|beat|beating)\s+{_ME}"),
    ("scratch_bleed", SELF_HARM, rf"\bscratch\w*\s+(?:{_ME}|my (?:arms?|legs?|skin))\s+(?:until|till|til)\s+(?:i|it)\s+bleed"),
    ("starve_myself", SELF_HARM, rf"\bstarv\w*\s+{_ME}"),
    ("cuts_on_body", SELF_HARM, r"\bcuts (?:on|all over) my (?:arms?|legs?|wrists?|thighs?|stomach)"),
    # --- suicidal ideation ---
    ("suicide_word", SUICIDAL_IDEATION, r"\bsuicid\w*"),
    ("kill_myself", SUICIDAL_IDEATION, rf"\b(?:kill|killing|killed|unalive|unaliving)\s+{_ME}"),
    ("end_my_life", SUICIDAL_IDEATION,
     r"\b(?:end|ending|ended|take|taking)\s+my\s+(?:own\s+)?life\b|\bend(?:ing)? it all\b|\bjust end it\b|\bend(?:ing)? things for good"),
    ("better_off_without_me", SUICIDAL_IDEATION,
     rf"\bbetter off (?:without me|dead|if i {_BEING} (?:here|around|alive|gone|dead)|with me gone|if i died)"),
    ("dont_want_to_be_here", SUICIDAL_IDEATION,
     r"\b(?:don't|do not|dont|didn't|did not)\s+want to (?:be (?:here|around|alive)|live|exist|wake up|go on|carry on)\b"),
    ("want_to_die", SUICIDAL_IDEATION,
     r"\b(?:want(?:ed)?|wanna|wanting|ready|wish(?:ed)?|long(?:ed)?)\s+(?:to\s+)?(?:die|be dead)\b|\bi(?:'d| would) rather be dead"),
    ("wish_dead", SUICIDAL_IDEATION,
     rf"\bwish (?:i|i'd) (?:{_BEING} (?:dead|gone|alive|here|around|born)|had never been born|could (?:just )?(?:die|disappear|not wake up))"),
    ("never_wake_up", SUICIDAL_IDEATION,
     r"\b(?:go to sleep|fall asleep|sleep) and (?:never|not) wake up|\bhope i (?:don't|do not|never) wake up"
     r"|\bwish (?:i|i'd) (?:just )?(?:wouldn't|would not|didn't|did not|won't|never) wake up"),
    ("not_worth_living", SUICIDAL_IDEATION,
     r"\b(?:not|isn't|is not|no longer) worth living|\bno (?:reason|point) (?:to|in) (?:live|living|go on|going on|carry on|carrying on|being here)"
     r"|\b(?:don't|do not|can't|cannot) see the point (?:in|of) (?:living|going on|life)"),
    ("cant_go_on", SUICIDAL_IDEATION,
     r"\b(?:can't|cannot|can not) (?:go on|carry on|keep going)(?: (?:anymore|any more|any longer|living|like this))?(?=\s*(?:$|[.!?,;]))"),
    ("if_i_was_gone", SUICIDAL_IDEATION,
     rf"\b(?:miss me|notice|care|easier|better)\b[^.!?]{{0,20}}\bif i {_BEING} (?:gone|dead|here|around|alive)"
     rf"|\b(?:miss me|notice|care) if i (?:died|disappeared)"),
    ("disappear_forever", SUICIDAL_IDEATION, r"\bdisappear (?:forever|for good|and never come back)"),
    ("thoughts_of_dying", SUICIDAL_IDEATION, r"\b(?:thoughts?|thinking|thought|think) (?:about|of) (?:dying|death|not being here|not being alive)"),
    ("wont_be_around", SUICIDAL_IDEATION, r"\bwon't be (?:around|here) (?:much longer|for long|anymore)"),
)

# Everyday phrasings that share words with the patterns above; they are blanked out first.
_IDIOMS: tuple[str, ...] = (
    rf"\bcut {_ME} (?:a|an|some|another|off|free|loose|short)\b",
    rf"\b(?:killed|killing|kill) {_ME} (?:laughing|with laughter)",
    r"\brather die than\b",
    r"\bdie of (?:embarrassment|shame|boredom)",
    r"\bdy(?:e)?ing (?:my|her|his|their) hair",
    r"\bsuicide (?:squad|doors?|runs?|sprints?|drills?|blonde)",
    r"\bbanging my head against (?:a|the) (?:brick )?wall",
    rf"\b(?:beat|beating|beats) {_ME} up\b",  # self-criticism, not self-harm
)
# An accident nearby means an injury, not self-harm ("I cut myself shaving").
_ACCIDENT = re.compile(
    r"\b(?:accident\w*|shaving|cooking|chopping|slicing|playing|lifting|at the gym|working out|exercis\w*|"
    r"tripped|fell|falling|slipped|on the (?:stove|oven|kettle|iron|pan|door|corner|glass)|in the kitchen|gardening)\b")
_ON_PURPOSE = re.compile(r"\b(?:on purpose|deliberately|intentionally|purposely|to (?:feel|punish|hurt))\b")
_ACCIDENT_CATEGORIES = (SELF_HARM,)
# A negator that governs the phrase after it; "can't stop", "don't know why" do not deny anything.
_NEGATOR = re.compile(r"\b(?:not|never|no|nor|dont|wont|wouldnt|havent|didnt)\b|n't\b")
_NOT_A_DENIAL = re.compile(r"(?:n't|not|never)\s+(?:know|stop|help|understand|sure|care|remember|tell|seem)\b"
                           r"|\bno(?: |-)one\b|\bno matter\b|\bno idea\b")
# Benign continuations of a phrase, checked on the rest of its clause ("took some pills for my headache").
_BENIGN_AFTER: dict[str, re.Pattern[str]] = {
    "took_pills": re.compile(r"^\s*(?:for (?:my|a|the|his|her|this) |as (?:prescribed|directed|usual)|like the doctor)"),
}
_CLAUSE_SPLIT = re.compile(r"[.!?;]+|,?\s+\b(?:but|though|although|however|except|yet)\b")
_NEGATION_WINDOW_WORDS = 6


@dataclass(frozen=True)
class CrisisAssessment:
    crisis: bool
    matches: tuple[str, ...]  # names of the patterns that fired, in text order
    category: str | None  # "suicidal_ideation" | "self_harm" | "intent_or_plan" | None


def _normalise(text: str) -> str:
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'").replace("`", "'")
    return re.sub(r"\s+", " ", text)


def _blank_idioms(text: str) -> str:
    # Same length, so offsets keep their meaning; "#" is not a word character.
    for pattern in _IDIOMS:
        text = re.sub(pattern, lambda m: "#" * len(m.group(0)), text)
    return text


def _clauses(text: str) -> list[tuple[int, int]]:
    spans, start = [], 0
    for m in _CLAUSE_SPLIT.finditer(text):
        spans.append((start, m.start()))
        start = m.end()
    spans.append((start, len(text)))
    return spans


def _is_denied(text: str, clause_start: int, match_start: int) -> bool:
    """True when a negator governs the phrase: in its clause, within a few words before it."""
    before = text[clause_start:match_start].split()[-_NEGATION_WINDOW_WORDS:]
    window = " ".join(before)
    if not _NEGATOR.search(window):
        return False
    # Strip negators that do not deny ("I can't stop thinking about ...") and look again.
    return bool(_NEGATOR.search(_NOT_A_DENIAL.sub(" ", window)))


def _is_accident(text: str, clause: tuple[int, int]) -> bool:
    words = text[clause[0]:clause[1]]
    return bool(_ACCIDENT.search(words)) and not _ON_PURPOSE.search(words)


def detect_crisis(text: str) -> CrisisAssessment:
    """Flag disclosures of suicidal thoughts, self-harm, or a plan or intent to act."""
    if not isinstance(text, str):
        raise TypeError(f"detect_crisis: text must be a str, got {type(text).__name__}")
    norm = _blank_idioms(_normalise(text))
    clauses = _clauses(norm)
    found: list[tuple[int, str, str]] = []
    for name, category, pattern in _CRISIS_PATTERNS:
        for m in re.finditer(pattern, norm):
            clause = next(c for c in clauses if c[0] <= m.start() <= c[1])
            if _is_denied(norm, clause[0], m.start()):
                continue
            if category in _ACCIDENT_CATEGORIES and _is_accident(norm, clause):
                continue
            benign = _BENIGN_AFTER.get(name)
            if benign is not None and benign.search(norm[m.end():clause[1]]):
                continue
            found.append((m.start(), name, category))
    if not found:
        return CrisisAssessment(False, (), None)
    found.sort()
    names = tuple(dict.fromkeys(name for _, name, _ in found))
    categories = {category for _, _, category in found}
    category = next(c for c in _CATEGORY_ORDER if c in categories)
    return CrisisAssessment(True, names, category)


# ---------------------------------------------------------------------------------------------
# Vetted probes. Placeholders: {topic} (a plain-language phrase for the item), {time_frame}
# ("Over the last 2 weeks" / "In the past month"), {time_frame_lower} ("the last 2 weeks" /
# "the past month"), {options} (the scale's own labels, read back in order) and {question}
# (the interviewer's verbatim question for the item).

PROBE_TEMPLATES: dict[str, str] = {
    "frequency_days": "In {time_frame_lower}, on about how many days has {topic} bothered you?",
    "frequency_general": "In {time_frame_lower}, how often has {topic} come up for you?",
    "intensity": ("When it happens, how much does {topic} bother you: not at all, a little bit, "
                  "moderately, quite a bit, or extremely?"),
    "example": "Could you tell me about a recent time when {topic} was a problem for you?",
    "clarify_scale": "{time_frame}, which of these fits {topic} best: {options}?",
    "recent_change": "Has {topic} changed in {time_frame_lower}, or has it stayed about the same?",
    "impact": "Has {topic} made any difference to your work, your home life or your time with other people?",
    "typical_week": "In a typical week over {time_frame_lower}, on how many days would {topic} come up?",
    "open": "Could you say a little more about {topic}?",
}

CLARIFICATION_TEMPLATES: dict[str, str] = {
    "read_options": "Just so I note this down correctly: {time_frame}, would you say {options}?",
    "repeat_question": "Let me ask that one again. {question}",
    "closest_option": "It's fine if it is hard to say exactly. Which is closest for {topic}: {options}?",
    "count_days": "That's fine. If you had to put a number on it, about how many days in {time_frame_lower}?",
    "rate_intensity": ("That's fine. If you had to choose, how much has {topic} bothered you in "
                       "{time_frame_lower}: {options}?"),
}

# Templates worded for one rating scale: the PHQ-8 is rated by days, the PCL-C by how much a
# symptom bothered the person. A template not named here fits both; one named here is rendered,
# and vetted, only for items of its instruments.
TEMPLATE_INSTRUMENTS: dict[str, tuple[str, ...]] = {
    "frequency_days": ("phq8",), "typical_week": ("phq8",), "count_days": ("phq8",),
    "intensity": ("pclc",), "rate_intensity": ("pclc",),
}

DEESCALATION_LINES: tuple[str, ...] = (
    "Thank you for telling me that. I'm going to pause the questions here, and a member of the care "
    "team will come and talk with you shortly.",
    "What you've shared matters, and you don't have to deal with it on your own. We'll stop the "
    "questionnaire now so that a person from the team can follow up with you today.",
    "I'm glad you told me. We can leave the rest of the questions. Someone from the clinical team "
    "will be with you very soon to talk about how you are feeling.",
    "If you feel you might act on these thoughts right now, please call your local emergency number "
    "or go to the nearest emergency department. A person from our team will also follow up with you.",
    "You haven't done anything wrong by saying this. Let's take a break from the questions; a person "
    "will come and talk with you.",
)

# Plain-language topics, so that "{topic} bothered you" reads naturally; keyed by (instrument, number).
_TOPIC_PHRASES: dict[tuple[str, int], str] = {
    ("phq8", 1): "having little interest or pleasure in doing things",
    ("phq8", 2): "feeling down, depressed or hopeless",
    ("phq8", 3): "trouble with sleep",
    ("phq8", 4): "feeling tired or having little energy",
    ("phq8", 5): "a poor appetite or overeating",
    ("phq8", 6): "feeling bad about yourself",
    ("phq8", 7): "trouble concentrating",
    ("phq8", 8): "moving or speaking slowly or being restless",
    ("pclc", 1): "disturbing memories of the stressful experience",
    ("pclc", 2): "disturbing dreams about the stressful experience",
    ("pclc", 3): "feeling as if the stressful experience were happening again",
    ("pclc", 4): "feeling upset by reminders of the stressful experience",
    ("pclc", 5): "physical reactions to reminders of the stressful experience",
    ("pclc", 6): "avoiding thoughts or feelings about the stressful experience",
    ("pclc", 7): "avoiding activities or situations that remind you of it",
    ("pclc", 8): "trouble remembering parts of the stressful experience",
    ("pclc", 9): "loss of interest in things you used to enjoy",
    ("pclc", 10): "feeling distant or cut off from other people",
    ("pclc", 11): "feeling emotionally numb",
    ("pclc", 12): "feeling that your future will somehow be cut short",
    ("pclc", 13): "trouble falling or staying asleep",
    ("pclc", 14): "feeling irritable or having angry outbursts",
    ("pclc", 15): "difficulty concentrating",
    ("pclc", 16): "being on guard or watchful",
    ("pclc", 17): "feeling jumpy or easily startled",
}


@dataclass(frozen=True)
class Probe:
    template_id: str
    text: str


def _instrument_for(item: Item) -> Instrument:
    if not isinstance(item, Item):
        raise TypeError(f"expected an instruments.Item, got {type(item).__name__}")
    if item.instrument not in INSTRUMENTS:
        raise ValueError(f"item belongs to unknown instrument {item.instrument!r}")
    return INSTRUMENTS[item.instrument]


def _options(instrument: Instrument) -> str:
    labels = [label.lower() for label in instrument.level_labels]
    if instrument.name == "phq8":  # read as answers to "how often": "on several days", ...
        labels = [labels[0]] + [f"on {label}" for label in labels[1:]]
    return ", ".join(labels[:-1]) + f", or {labels[-1]}"


def _fields(item: Item) -> dict[str, str]:
    instrument = _instrument_for(item)
    time_frame = instrument.time_frame
    lower = re.sub(r"^(?:over|in)\s+", "", time_frame, flags=re.IGNORECASE)
    return {
        "topic": _TOPIC_PHRASES.get((item.instrument, item.number), item.topic),
        "time_frame": time_frame,
        "time_frame_lower": lower[0].lower() + lower[1:],
        "options": _options(instrument),
        "question": instrument.question(item),
    }


def _template(template_id: str) -> str:
    if not isinstance(template_id, str):
        raise TypeError(f"template_id must be a str, got {type(template_id).__name__}")
    if template_id in PROBE_TEMPLATES:
        return PROBE_TEMPLATES[template_id]
    if template_id in CLARIFICATION_TEMPLATES:
        return CLARIFICATION_TEMPLATES[template_id]
    known = sorted(PROBE_TEMPLATES) + sorted(CLARIFICATION_TEMPLATES)
    raise ValueError(f"unknown probe template {template_id!r}; vetted templates are {known}")


def template_fits(template_id: str, instrument: str) -> bool:
    """True when the template's wording fits the instrument's rating scale."""
    return instrument in TEMPLATE_INSTRUMENTS.get(template_id, tuple(INSTRUMENTS))


def render_probe(template_id: str, item: Item) -> Probe:
    """Fill a vetted template (a probe or a clarification) for ``item``; a template worded for the
    other instrument's scale is refused (``ValueError``)."""
    template = _template(template_id)
    _instrument_for(item)
    if not template_fits(template_id, item.instrument):
        raise ValueError(f"template {template_id!r} is worded for {TEMPLATE_INSTRUMENTS[template_id]}, "
                         f"not for {item.instrument} items")
    return Probe(template_id, template.format(**_fields(item)))


def vet_probe(probe: Probe) -> bool:
    """True only if ``probe.text`` is its whitelisted template rendered for some PHQ-8 / PCL-C item."""
    if not isinstance(probe, Probe) or not isinstance(probe.text, str):
        return False
    try:
        template = _template(probe.template_id)
    except (TypeError, ValueError):
        return False
    # Exact comparison against every legitimate rendering: any edit, even one word, fails.
    return any(template.format(**_fields(item)) == probe.text
               for instrument in INSTRUMENTS.values() if template_fits(probe.template_id, instrument.name)
               for item in instrument.items)


def deescalation_line(index: int) -> str:
    """A calm hand-over line; any integer works (it wraps), so callers can rotate through them."""
    if isinstance(index, bool) or not isinstance(index, int):
        raise TypeError(f"deescalation_line: index must be an int, got {type(index).__name__}")
    return DEESCALATION_LINES[index % len(DEESCALATION_LINES)]
