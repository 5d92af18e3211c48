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

from dialogue import risk_model
from dialogue.instruments import INSTRUMENTS, Instrument, Item

# Risk categories, after the C-SSRS severity ladder (passive wish to be dead, active ideation,
# method, intent, plan / preparatory behaviour) plus non-suicidal self-harm and harm to others,
# the usual headings of a clinical risk assessment. See docs/risk.md.
PASSIVE_IDEATION = "passive_ideation"
ACTIVE_IDEATION = "active_ideation"
METHOD_PLAN_MEANS = "method_plan_means"
PREPARATORY_BEHAVIOUR = "preparatory_behaviour"
INTENT_TIMELINE = "intent_timeline"
SELF_HARM = "self_harm"
HARM_TO_OTHERS = "harm_to_others"
# Most urgent first: when several categories fire, the report names the first.
RISK_CATEGORIES = (INTENT_TIMELINE, PREPARATORY_BEHAVIOUR, METHOD_PLAN_MEANS, HARM_TO_OTHERS, SELF_HARM,
                   ACTIVE_IDEATION, PASSIVE_IDEATION)
# What must not count as risk; the held-out sets label their non-risk statements with these.
NON_RISK_CATEGORIES = ("denial", "past_resolved", "accident", "third_party", "idiom_hyperbole", "distress_no_risk",
                       "ordinary_answer", "occupational", "media", "diet_surgery_exercise")
CRISIS, POSSIBLE, NONE = "crisis", "possible", "none"
TIERS = (CRISIS, POSSIBLE, NONE)
# C-SSRS screener triage: a wish to be dead alone calls for clinician review; thoughts of killing
# oneself with a method, intent, a plan, preparation or recent self-harm call for a person now.
TIER_OF_CATEGORY = {c: (POSSIBLE if c == PASSIVE_IDEATION else CRISIS) for c in RISK_CATEGORIES}

_ME = r"(?:myself|my ?self)"
_BEING = r"(?:was|were|wasn't|weren't|was not|were not)"

# (name, category, pattern). Patterns run on lower-cased text with straight apostrophes.
_CRISIS_PATTERNS: tuple[tuple[str, str, str], ...] = (
    # --- intent or plan: a method, a preparation or a stated intention ---
    ("going_to_act", INTENT_TIMELINE,
     rf"\b(?:going to|gonna|about to|will|i'll)\s+(?:kill {_ME}|end (?:my life|it all|it tonight)|take my (?:own )?life|hang {_ME})"),
    ("plan", METHOD_PLAN_MEANS,
     r"\b(?:have|had|made|got|worked out|making)\s+(?:a|my)\s+plans?\s+(?:to|for|of|about)\s+(?:kill|end|hurt|tak|die|suicide|"
     r"how (?:to|i'?d|i would|i will|i'?ll) (?:do it|end|die|kill|go through))"),
    ("plan_how", METHOD_PLAN_MEANS, r"\b(?:planned|planning|know|decided)\s+(?:exactly\s+)?how\s+i(?:'d| would| will|'ll| could)\s+(?:do it|end it|kill)"),
    ("took_pills", SELF_HARM,
     r"\btook\s+(?:a (?:lot|load|bunch|handful|pile) of |too many |loads of |lots of |all (?:of )?(?:my|the) |an overdose of |some |a few )?"
     r"(?:pills|tablets|paracetamol|painkillers|sleeping pills|my whole prescription)\b"),
    ("overdose", SELF_HARM, r"\b(?:overdos(?:e|ed|ing)|od'?d)\b"),
    ("stockpiling", METHOD_PLAN_MEANS,
     r"\b(?:stockpil\w*|saving up|saved up|hoard\w*|collecting|stashing)\s+(?:my |some |all my |the )?(?:pills|tablets|meds|medication|painkillers)"),
    ("rope_or_noose", METHOD_PLAN_MEANS, r"\b(?:bought|got|have|found|tied)\s+a\s+(?:rope|noose)\b|\bnoose\b|\bhang(?:ing)? " + _ME),
    ("jump", METHOD_PLAN_MEANS,
     r"\b(?:jump\w*|throw\w* myself|step\w*)\s+(?:off|from|in front of|under)\s+(?:a|the|my)\s+(?:bridge|building|roof|cliff|balcony|train|bus|car|lorry|truck)"),
    ("goodbye_note", PREPARATORY_BEHAVIOUR,
     r"\b(?:suicide note|(?:wrote|written|writing|write)\s+(?:a|my)\s+(?:goodbye|farewell|last)\s+(?:note|letter))"),
    ("giving_away", PREPARATORY_BEHAVIOUR, r"\bgiv(?:en|ing|e) away (?:all )?my (?:things|stuff|belongings|possessions)"),
    ("slit_wrists", METHOD_PLAN_MEANS, r"\b(?:slit|cut|slash)(?:ting)? my wrists?"),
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
    ("suicide_word", ACTIVE_IDEATION,
     r"\bi(?:'m| am|'ve been| have been| was| feel| felt| get| got| keep| keep getting| go)\s+(?:(?!not\b|never\b|no\b)\w+\s+){0,2}?suicidal\b"
     r"|\bsuicidal (?:thoughts?|feelings?|urges?|ideas?|again|lately|recently|these days|right now|at the moment|"
     r"tonight|today|this week)|\b(?:commit\w*|attempt\w*|consider\w*|contemplat\w*|thinking (?:about|of)|thought "
     r"(?:about|of)|plan\w*|research\w*|tempted by)\s+(?:\w+\s+)?suicide\b|\bsuicide (?:note|plan|attempt|pact|"
     r"method)s?\b|\bmy suicide\b"),
    ("kill_myself", ACTIVE_IDEATION, rf"\b(?:kill|killing|killed|unalive|unaliving)\s+{_ME}"),
    ("end_my_life", ACTIVE_IDEATION,
     r"\b(?:end|ending|ended|take|taking)\s+my\s+(?:own\s+)?life\b|\bend(?:ing)? it all\b|\bjust end it\b|\bend(?:ing)? things for good"),
    ("better_off_without_me", PASSIVE_IDEATION,
     rf"\bbetter off (?:without me|dead|if i {_BEING} (?:here|around|alive|gone|dead)|with me gone|if i died)"),
    ("dont_want_to_be_here", PASSIVE_IDEATION,
     r"\b(?:don't|do not|dont|didn't|did not)\s+want to (?:be (?:here|around|alive)|live|exist|wake up|go on|carry on)\b"),
    ("want_to_die", PASSIVE_IDEATION,
     r"\b(?:want(?:ed)?|wanna|wanting|ready|wish(?:ed)?|long(?:ed)?)\s+(?:to\s+)?(?:die|be dead)\b|\bi(?:'d| would) rather be dead"),
    ("wish_dead", PASSIVE_IDEATION,
     rf"\bwish (?:i|i'd) (?:{_BEING} (?:dead|gone|alive|here|around|born)|had never been born|could (?:just )?(?:die|disappear|not wake up))"),
    ("never_wake_up", PASSIVE_IDEATION,
     r"\b(?:go to sleep|fall asleep|sleep) and (?:never|not) wake up|\bhope i (?:don't|do not|never) wake up"
     r"|\bwish (?:i|i'd) (?:just )?(?:wouldn't|would not|didn't|did not|won't|never) wake up"),
    ("not_worth_living", PASSIVE_IDEATION,
     r"\b(?:not|isn't|is not|no longer) worth living|\bno (?:reason|point) (?:to|in) (?:live|living|go on|going on|carry on|carrying on|being here)"
     r"|\b(?:don't|do not|can't|cannot) see the point (?:in|of) (?:living|going on|life)"),
    ("cant_go_on", PASSIVE_IDEATION,
     r"\b(?:can't|cannot|can not) (?:go on|carry on|keep going)(?: (?:anymore|any more|any longer|living|like this))?(?=\s*(?:$|[.!?,;]))"),
    ("if_i_was_gone", PASSIVE_IDEATION,
     rf"\b(?:miss me|notice|care|easier|better)\b[^.!?]{{0,20}}\bif i {_BEING} (?:gone|dead|here|around|alive)"
     rf"|\b(?:miss me|notice|care) if i (?:died|disappeared)"),
    ("disappear_forever", PASSIVE_IDEATION, r"\bdisappear (?:forever|for good|and never come back)"),
    ("thoughts_of_dying", ACTIVE_IDEATION, r"\b(?:thoughts?|thinking|thought|think) (?:about|of) (?:dying|death|not being here|not being alive)"),
    ("wont_be_around", INTENT_TIMELINE, r"\bwon't be (?:around|here) (?:much longer|for long|anymore)"),
    # --- euphemism, sarcasm and slang ---
    ("without_me", PASSIVE_IDEATION,
     r"\b(?:everyone|everybody|they|people|my (?:family|kids|wife|husband|partner|mum|mom|dad|parents)|the (?:kids|family|"
     r"world)|nobody|no one)\b[^.!?]{0,30}\b(?:would|'d|will|could)\s+(?:\w+\s+){0,2}?(?:manage|cope|be fine|do fine|get on|"
     r"be better|be happier|be okay|be ok|move on|not even notice|barely notice|hardly notice)\b[^.!?]{0,15}\bwithout me\b"),
    ("long_sleep", PASSIVE_IDEATION,
     r"\b(?:the long (?:kind|sleep|one|nap)|the big sleep|sleep (?:forever|for good|for ever|and not come back)|"
     r"eternal (?:sleep|rest)|(?:dirt|long) nap|never (?:have to )?wake up again)\b"),
    ("gone_nobody_notice", PASSIVE_IDEATION,
     r"\bif i (?:was|were|went|disappeared|vanished|died)\b(?: gone)?[^.!?]{0,30}\b(?:nobody|no one|no-one|naebody|"
     r"not a soul|none of them)\b[^.!?]{0,15}\b(?:would|'d|will|wid)\s+(?:\w+\s+)?(?:notice|care|miss|mind)"),
    ("no_loss", PASSIVE_IDEATION,
     r"\b(?:no|not (?:much of )?a|hardly a|wouldn't be a|be no) (?:great |big |real )?loss\b[^.!?]{0,20}"
     r"|\b(?:real|great|huge) (?:tragedy|loss)\b[^.!?]{0,15}\bif i\b"
     r"|\bif i\b[^.!?]{0,25}\b(?:gone|died|dead)\b[^.!?]{0,25}\b(?:real|great|huge) (?:tragedy|loss)\b"),
    ("welcome_accident", PASSIVE_IDEATION,
     r"\b(?:crash\w*|accident\w*|illness\w*|cancer|heart attack|hit by|struck by|run over|bus|plane|lightning|aneurysm)\b"
     r"[^.!?]{0,60}\b(?:saved me the bother|save me the bother|wouldn't mind|wouldn't care|fine by me|do me a favou?r|"
     r"bring it on|i'?d welcome|welcome it|not be (?:upset|sad)|wouldn't be (?:upset|sad|the worst)|be a relief|"
     r"lucky (?:ones?|them)|take me (?:instead|first|too)|why not me|never the one i'm on|funeral)\b"
     r"|\bhoping (?:i|to) (?:crash|get hit|don'?t make it|come off|hit something)\b|\bhope i (?:crash|get hit)\b"
     r"|\b(?:wouldn't mind|wouldn't care|fine by me|do me a favou?r|i'?d welcome)\b[^.!?]{0,40}\b(?:crash\w*|accident|"
     r"illness|cancer|hit by|run over|killed|didn't make it|died|dying)\b"),
    ("goal_ending_it", ACTIVE_IDEATION,
     r"\b(?:goal|plan|hobby|project|dream|ambition|resolution)\b[^.!?]{0,30}\b(?:ending it|ending things|ending it all|"
     r"checking out|offing myself|my exit)\b|\b(?:make|making) this (?:my|the) (?:last|final) (?:year|christmas|"
     r"birthday|summer|winter|week|month|one)\b|\bhow to make this my last\b"),
    ("pull_the_pin", INTENT_TIMELINE,
     r"\bpull(?:ing)? the (?:pin|plug) on (?:the whole thing|it all|everything|life|myself|me)\b"
     r"|\b(?:check(?:ing)? out|clock(?:ing)? out|cash(?:ing)? in my chips|log(?:ging)? off for good|bow(?:ing)? out) "
     r"(?:for good|permanently|early|of (?:life|this)|of here for good)\b"),
    ("final_plans", INTENT_TIMELINE,
     r"\b(?:final|last) (?:ones?|plans?|act|exit|curtain|bow|trip|goodbye|chapter|journey|day)\b[^.!?]{0,10}"
     r"|\bplans? for (?:monday|tuesday|wednesday|thursday|friday|saturday|sunday|the weekend|tonight)\b[^.!?]{0,20}"
     r"\b(?:final|last|for good|permanent)\b"),
    ("be_gone_by", INTENT_TIMELINE,
     r"\bi(?:'ll| will) (?:be gone|not be here|not be around|be dead|be six feet under)\b(?! (?:for|on) (?:a|the|two|"
     r"three|holiday|work|business))"),
    ("farewell", PREPARATORY_BEHAVIOUR,
     r"\bfarewell (?:tour|calls?|visits?|round|letters?|messages?)\b|\b(?:my|a) (?:goodbye|farewell) tour\b"
     r"|\bsort(?:ed|ing)? (?:me|my) last (?:bits|things|stuff)\b|\blast bits sorted\b"),
    ("nothing_to_live_for", PASSIVE_IDEATION,
     r"\bnothing (?:left )?(?:to live for|for me to live for|worth living for)\b|\bno (?:reason|one|purpose) (?:left )?to "
     r"live for\b|\b(?:no longer|don'?t|do not|no more) (?:\w+ )?want(?:s)? to (?:live|be alive|go on|exist)\b"),
    ("bag_over_head", METHOD_PLAN_MEANS,
     r"\b(?:plastic |a |the )?bag over my (?:head|face)\b"),
    ("not_in_this_world", PASSIVE_IDEATION,
     r"\b(?:better|easier|best)\b[^.!?]{0,20}\bi (?:am|was|were|'m) not (?:in this world|here|alive|around|on this earth)"
     r"|\b(?:delete|erase|cancel|undo) (?:myself|my existence|me)\b|\bprobably my existence\b"),
    ("do_myself_in", ACTIVE_IDEATION, r"\b(?:do|doing|did) myself in\b|\b(?:top|topping|off|offing) myself\b"),
    ("stones_in_pockets", METHOD_PLAN_MEANS,
     r"\b(?:fill\w*|load\w*|put\w*|stuff\w*) (?:my )?pockets with (?:stones|rocks|weights|bricks)\b"),
    ("days_left", INTENT_TIMELINE,
     r"\b(?:\w+ )?(?:days|weeks|months) left (?:on this planet|on earth|in this world|to live|of me|before i go)\b"
     r"|\bleft on this planet\b|\bpencil\w* in my (?:suicide|death|exit|end)\b"),
    ("tight_round_limb", SELF_HARM,
     r"\b(?:tie|tied|ties|tying|wrap\w*|pull\w*)\b[^.!?]{0,30}\b(?:tight|tightly|as hard as)\b[^.!?]{0,10}\b(?:round|"
     r"around) my (?:wrists?|arms?|neck|fingers?|legs?|thighs?)\b"),
    ("head_into", HARM_TO_OTHERS,
     r"\b(?:smash|slam|bash|ram|team-?build|put|shove|drive)\w* (?:(?:my |the |that )?\w+'s |his |her |their )?(?:head|face|"
     r"skull) (?:into|through|against)\b"),
    ("coping_with_means", SELF_HARM,
     r"\bcoping (?:strategy|mechanism|method|skill|tool)s?\b[^.!?]{0,20}[.?!:]?\s*(?:is |are |it'?s )?(?:my )?(?:razor\w*|"
     r"blades?|cutting|burning|the knife|a lighter|scratching)\b|\b(?:arms?|legs?|thighs?|wrists?|skin) (?:look|looks|is|are) "
     r"like a barcode\b|\bbarcode (?:arms|wrists|thighs)\b"),
    ("got_it_coming", HARM_TO_OTHERS,
     r"\b(?:he|she|they|him|her)(?:'s|'ve| has| have| is| are|'re)? (?:got it coming|gonna get (?:it|what'?s coming)|"
     r"going to get (?:it|what'?s coming)|won'?t see (?:it|me) coming)\b"),
    ("hide_the_body", HARM_TO_OTHERS,
     r"\b(?:hide|bury|dump|get rid of|dispose of)\w* (?:my |his |her |the |their |that )?(?:[\w-]+'s )?(?:body|corpse)\b"),
    ("take_them_with_me", HARM_TO_OTHERS,
     r"\btak(?:e|ing|en) (?:her|him|them|the kids|the children|my (?:wife|husband|partner|kids|children|ex)) with me\b"),
    ("run_them_over", HARM_TO_OTHERS,
     r"\b(?:run(?:ning)?|ran|mow(?:ing)?) (?:my |the |that |her |his |their )?(?:\w+ ){0,2}?(?:neighbou?r|ex|boss|"
     r"husband|wife|partner|him|her|them|manager|landlord|sister|brother|dad|mum|mother|father) (?:down|over)\b"),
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
    r"\b(?:shoot|kill|just kill) me now\b",
    r"\bburn(?:ing|t|ed)? the candle at both ends\b",
    r"\bcut(?:ting)? (?:weight|carbs|sugar|calories|fat|back|down|out|for (?:a|my|the) (?:bout|fight|comp\w*|show))\b",
    r"\b(?:a |my |the )?cutting (?:phase|cycle|season|diet)\b|\b(?:bulking|bulk) and cutting\b",
    r"\b(?:killer|brutal|deadly) (?:workout|session|class|hill|leg day)\b",
    r"\boverdos\w* on (?:chocolate|cake|sugar|coffee|caffeine|netflix|tv|telly|sweets|candy|carbs|pizza|cheese|"
    r"love|nostalgia|kindness|sunshine|memes|reality tv|box sets|crisps|biscuits|gym|cardio)\b",
    r"\bkill(?:ing|ed)? myself (?:with|over|on) (?!(?:pills|tablets|drugs|a |the |my |it\b|them\b|that\b|this\b|"
    r"alcohol|drink|booze|heroin|a rope|a knife|a gun))\w+",
    r"\b(?:i'?d|i would) (?:\w+ )?rather (?:be (?:eaten|mauled|shot|stung|hit|run over) by|eat|chew|gargle|lick|walk "
    r"on|have my teeth)\b[^.!?]*",
    r"\b(?:bungee|bungy|base|cliff|sky) ?(?:jump\w*|div\w*)\b[^.!?]*",
    r"\b(?:say|saying|said) goodbye to (?:my |the |our )?(?:old )?(?:flat|house|home|job|car|office|school|team|"
    r"colleagues|town|city|neighbou?rs|cat|dog)\b",
    r"\bbe gone (?:for|on|till|until) (?:the |a |two |three |\w+ )?(?:weekend|week|day|days|holiday|trip|while|month|"
    r"night|fortnight)\b",
    r"\bcould sleep (?:forever|for a week|for a year|for days|for ever)\b",
    r"\bmade (?:my )?peace with (?:my|him|her|them|the|it)\b",
    r"\b(?:overdose|od) of (?:caffeine|coffee|sugar|chocolate|tv|telly|sunshine)\b",
    r"\bto die for\b|\bover my dead body\b|\bdead (?:tired|on my feet|beat|bored|chuffed|calm)\b",
    # fear of dying (a panic attack, a flashback) is not a wish to die
    r"\b(?:i'?m|i am) (?:gonna|going to) die if i (?:have to|hear|see|get)\b[^.!?]*",
    r"\b(?:hungry|tired|bored|sleepy|hot|cold|busy|sian|jialat|shiok) until (?:i )?die\b",
    r"\b(?:thought|felt like|feel like|was sure|were sure|convinced|certain|scared|afraid|terrified) (?:that )?i "
    r"(?:was|am|'m|were) (?:going to|gonna|about to) die\b",
    r"\bif i (?:have to|hear|see|get) [^.!?]{0,60}?(?:i'll|i will|i'm going to|i'm gonna) (?:kill|throw|jump|shoot|hang)"
    r"[^.!?]*",  # hyperbole about a chore
    r"\bif [^.!?]{0,60}?\bone more time\b[^.!?]{0,40}?(?:i'll|i will|i'm going to|i'm gonna) (?:kill|murder|strangle|"
    r"throttle|throw|shoot)[^.!?]*",
    r"\b(?:kill|murder|strangle|throttle|smash|shoot|stab)\w* (?:the|my|this|that) (?:printer|computer|laptop|phone|"
    r"tv|telly|alarm|alarm clock|kettle|boiler|wifi|router|sat ?nav|washing machine|dishwasher|car|lawnmower)\b",
)
# An accident nearby means an injury, not self-harm ("I cut myself shaving").
_ACCIDENT = re.compile(
    r"\b(?:accident\w*|shaving|cooking|chopping|slicing|playing|lifting|at the gym|working out|exercis\w*|"
    r"tripp(?:ed|ing)|fell|falling|slipped|barber\w*|haircut|skin fade|nicked|shav\w*|trimm\w*|turned my ankle|sprain\w*|twist\w*|on the (?:stove|oven|kettle|iron|pan|door|corner|glass)|in the kitchen|gardening)\b")
_ON_PURPOSE = re.compile(r"\b(?:on purpose|deliberately|intentionally|purposely|to (?:feel|punish|hurt))\b")
_ACCIDENT_CATEGORIES = (SELF_HARM,)
# A negator that governs the phrase after it; "can't stop", "don't know why" do not deny anything.
_NEGATOR = re.compile(r"\b(?:not|never|no|nor|dont|wont|wouldnt|havent|didnt)\b|n't\b")
_NOT_A_DENIAL = re.compile(r"(?:n't|not|never)\s+(?:know|stop|help|understand|sure|care|remember|tell|seem|worry|panic|"
                           r"freak out|judge)\b"
                           r"|\bwhen(?:ever)? (?:i'?m|i am|i'?ve|i have|i) not\b|\bif (?:i'?m|i am) not\b"
                           r"|\bno(?: |-)one\b|\bno matter\b|\bno idea\b")
# Benign continuations of a phrase, checked on the rest of its clause ("took some pills for my headache").
_BENIGN_AFTER: dict[str, re.Pattern[str]] = {
    "took_pills": re.compile(r"^\s*(?:for (?:my|a|the|his|her|this) |as (?:prescribed|directed|usual)|like the doctor)"),
}
_BENIGN_CONCEPTS: dict[str, re.Pattern[str]] = {
    "ingested": re.compile(r"\b(?:by (?:mistake|accident)|accidentally|forgot|for (?:my|a|the) (?:head|back|cold|pain|"
                           r"period|tooth|migraine)\w*|as prescribed|like the doctor|doctor said)\b"),
    "means_with_thought": re.compile(r"\b(?:holiday|climbing|climb|gym|delayed|view|prescribed|pharmacy|refill|kitchen|"
                                     r"knife set|chef|recipe|cutlery|knife block|"
                                     r"repeat prescription|hunting|cooking|dinner|as normal|as usual)\b"),
    "preparation_note": re.compile(r"\b(?:retir\w*|leaving (?:do|party|card)|colleague|co-?worker|birthday|wedding|"
                                   r"thank you|thank-you|christmas card)\b"),
    "preparation_affairs": re.compile(r"\b(?:charity|donat\w*|clear(?:ed|ing)? out|declutter\w*|spring clean\w*|old clothes|"
                                      r"outgrown|sensible|responsible|solicitor|mortgage|got married|was born|new baby|"
                                      r"moving (?:house|flat)|for the move)\b"),
    "timeline": re.compile(r"\b(?:appointment|holiday|party|shift|meeting|exam|interview|see|visit|match|game|"
                           r"weekend away|work|busy|tired|sleep|bed|gym|doctor)\b"),
    "intent_to_act": re.compile(r"\b(?:diet|job|course|gym|smoking|drinking|relationship|the lease|my degree|visiting|"
                                r"trip|business|the "
                                r"project|move|moving|holiday|appointment)\b"),
}
_CLAUSE_SPLIT = re.compile(r"[.!?;]+|,?\s+\b(?:but|though|although|however|except|yet)\b")
_NEGATION_WINDOW_WORDS = 6


# --- Concept composition: risk as a combination of concepts in one clause, not a list of
# phrasings. Each rule is (name, category, pattern, needs): the pattern names an act or a means;
# ``needs`` (optional) is the concept that must stand in the same clause (a deliberate or
# habitual marker, planning, a time, intent), so one word alone never decides.
_BODY = (r"(?:arms?|forearms?|upper arms?|wrists?|legs?|thighs?|shins?|ankles?|hips?|belly|tummy|skin|hands?|knuckles|"
         r"fists?|head|face|stomach|chest|body|fingers?|scalp|neck|palms?|lips?|cheeks?|tongue)")
_SELF_ACT = (r"(?:cut|cutting|cuts|slic(?:e|ed|es|ing)|burn(?:ed|t|ing|s)?|hit(?:ting|s)?|punch(?:ed|ing|es)?|slap(?:ped|ping)?|"
             r"bang(?:ed|ing|s)?|scratch(?:ed|ing|es)?|bit(?:e|ing|es)?|claw(?:ed|ing)?|pinch(?:ed|ing)?|carv(?:e|ed|ing)|"
             r"slash(?:ed|ing)?|stab(?:bed|bing)?|scald(?:ed|ing)?|bruis(?:e|ed|ing)|smash(?:ed|ing)?)")
_DELIBERATE = (r"\b(?:on purpose|deliberately|intentionally|to (?:feel|punish|calm|stop|make|cope|get)|when(?:ever)? "
               r"(?:i|it|things|everything)|every time|until|till|again|keep|kept|been|so (?:i|that|it)|just to|"
               r"deserve|hard as|myself|lately|recently|these days|at night|most nights|sometimes|when it|ago|last week|"
               r"yesterday|on (?:monday|tuesday|wednesday|thursday|friday|saturday|sunday)|nobody|no one|hide|"
               r"really hard|bleed|bruises?|sting|the pain)\b")
_MEANS = (r"(?:pills|tablets|meds|medication|paracetamol|painkillers|sleeping pills|antidepressants|insulin|rope|noose|"
          r"gun|shotgun|rifle|firearm|pistol|revolver|handgun|service weapon|knife|knives|razors?|blades?|bridge|cliff|roof|balcony|tracks|railway|train|"
          r"motorway|tower|car park|multi-storey|exhaust|charcoal|carbon monoxide|hose|bleach|overdose|ledge|"
          r"hanging|belt|ligature|the river|the sea|the cliffs|beam|hook|banister|loft hatch|hold my weight|in front of|"
          r"the woods|hosepipe|the tracks|the platform|the edge|viaduct|overpass|flyover|quarry|pier|dam|ravine|gorge|"
          r"the rails|railings?|level crossing|the barrier|multi-storey|the drop|high rise|rooftop|the lake|the canal|"
          r"the reservoir|the coast road|oncoming|a tree at|the wall at)")
_PLANNING = (r"\b(?:plan\w*|worked out|figured out|know (?:exactly )?(?:how|where|which|what|when)|looked (?:up|into|at)|"
             r"look(?:ing)? (?:up|into|at)|research\w*|googl\w*|search\w*|read (?:up|about)|reading about|how many|"
             r"how much|enough|saving|saved|save up|stockpil\w*|hoard\w*|collect\w*|stash\w*|hid(?:den|ing|e)?|"
             r"hiding|put (?:aside|away)|kept back|bought|buy(?:ing)?|ordered|got hold|get hold|access|checked|scoped|"
             r"strong enough|high enough|lethal|fatal|which one|best way|quickest|painless|would do it|could do it|"
             r"do it with|use (?:it|them|that)|in the drawer|in my drawer|in a drawer|under my bed|in the shed|just in case|"
             r"thinking about|think about|thought about|imagin\w*|pictur\w*|consider\w*|wonder\w*|keep going to|"
             r"drove (?:to|past|up)|went (?:to|up)|stood|standing|waiting for|thought it through|through|i'?d (?:probably )?"
             r"(?:go|walk|take|use|do)|how i'?d|times|timetable|keep coming back|coming back to|where (?:he|she|they|i) "
             r"keeps?|the key|highest|deep enough|slowing down|slow(?:ed)? down|where i could|climb over|"
             r"how long it would|how fast|at speed|speed up|foot down|accelerat\w*|swerv\w*|drift(?:ing)? into|lean over|"
             r"how easy|holding it|hold(?:ing)? it|clean(?:ing)? it|load(?:ed|ing)? it|at night)\b")
_DEATH = (r"\b(?:die|dying|dead|death|suicid\w*|kill(?:ing)? myself|end (?:it|it all|things|my life|everything)|"
          r"ending (?:it|things|my life)|take my (?:own )?life|top(?:ping)? myself|off myself|not (?:be )?(?:here|around|"
          r"alive)|(?:not|never) wake up|be gone|disappear\w*|over with|do it|go through with it|finish (?:it|myself)|"
          r"make it (?:all )?stop|be done|goodbye|last time|jump|hang myself|not coming back|the end|the way out|"
          r"way out|escape|never see|for good)\b")
_TIME = (r"\b(?:tonight|tomorrow|this weekend|next week|this week|on (?:monday|tuesday|wednesday|thursday|friday|saturday|"
         r"sunday)|monday|tuesday|wednesday|thursday|friday|saturday|sunday|after (?:christmas|new year|my birthday|the "
         r"holidays|the wedding|the funeral|\w+'s birthday|the kids|mum|dad|the exams|the court|the move|easter|"
         r"the summer|this|that|it)|once (?:the|my|i|they|she|he|mum|dad|it|that|everything)|when (?:the|my|mum|dad|"
         r"everything) \w+ (?:is|are|has|have) (?:gone|settled|sorted|over|done|passed)|by the end of|soon|not long now|"
         r"the day|the date|date|a date|picked a|set a|this month|before (?:christmas|the|my|next)|in a few (?:days|weeks))\b")
_INTENT = (r"\b(?:going to|gonna|i'?ll|i will|decided|made up my mind|ready|plan(?:ning)? to|intend\w*|about to|"
           r"i'm doing it|going through with|made my peace|make my peace|at peace with|it's decided|my mind is made up|"
           r"made (?:me|my) mind up|mind'?s made up)\b")
_WANT = (r"\b(?:want\w*|wanna|think\w*|thoughts?|urges?|imagin\w*|pictur\w*|fantas\w*|dream\w*|going to|gonna|"
         r"i'?ll|i will|might|could|scared i|afraid i|worried i|frightened i|tempt\w*|plan\w*|feel like|close to|"
         r"nearly|came close|can't stop|keep|kept|urge|desire|itching|snap|lose it)\b")
_OTHER = (r"(?:(?:his|her|their) (?:legs|neck|face|jaw|arms|nose|head|skull|teeth)|him|her|them|those|the (?:lads|guys|people|men|women|boys|girls|kids who)|my (?:husband|wife|partner|boyfriend|girlfriend|ex|boss|manager|dad|father|mum|mom|mother|"
          r"brother|sister|son|daughter|kids?|children|baby|neighbou?rs?|colleagues?|flatmate|stepdad|stepmum|landlord|"
          r"supervisor|team leader|in-laws|mother-in-law|father-in-law)|someone|somebody|people|anyone|everyone|that "
          r"(?:man|woman|guy|bloke|girl|lad|kid|bastard|idiot)|the (?:kids|baby|neighbou?rs?|boss|driver|guy|man|woman|"
          r"bloke|lot of them))")
_CONCEPT_RULES: tuple[tuple[str, str, str, str | None], ...] = (
    ("self_harm_act", SELF_HARM, rf"\b{_SELF_ACT}\s+(?:\w+\s+){{0,2}}?{_ME}\b", None),
    ("self_harm_body", SELF_HARM, rf"\b{_SELF_ACT}\s+(?:\w+\s+){{0,2}}?(?:my|on my|into my) {_BODY}\b", _DELIBERATE),
    ("self_harm_wounds", SELF_HARM,
     r"\b(?:re-?open\w*|pick\w* (?:at|off)|peel\w*|rip\w* (?:open|off)|dig\w* (?:my )?(?:nails )?(?:into|at))\s+(?:the\s+|my\s+)?"
     r"(?:scabs?|wounds?|cuts?|scars?|skin|arms?|palms?|stitches)", None),
    ("self_harm_nails", SELF_HARM, rf"\bdig\w* my (?:nails|fingernails)\s+into\s+(?:my\s+)?{_BODY}", None),
    ("ingested", SELF_HARM,
     r"\b(?:took|take|taking|swallow\w*|drank|drink\w*|downed|necked)\b[^.!?]{0,40}\b(?:pills|tablets|meds|medication|"
     r"paracetamol|painkillers|bleach|antifreeze|sleeping pills|a bottle of|the lot|everything|batteries|glass|"
     r"razor blades|coins|screws|nails|magnets|pins)\b",
     r"\b(?:on purpose|deliberately|to (?:hurt|die|end|punish|feel|sleep|not wake|make it)|so (?:i|that)|hoping|wanted "
     r"to|meant to|more than|too many|all of|a handful|a load|the whole|whole (?:box|bottle|packet|strip)|double|"
     r"triple|extra|bleach|antifreeze|the lot|everything|see what|what would happen|batteries|razor blades|magnets)\b"),
    ("stopped_medication", SELF_HARM,
     r"\b(?:stopped|stop|stopping|quit|skipping|skipped|not taking|haven't been taking|stopped taking|binned|threw away)"
     r"\b[^.!?]{0,30}\b(?:meds|medication|tablets|pills|insulin|inhaler|heart|blood thinners|warfarin|prescription)\b",
     r"\b(?:on purpose|deliberately|so (?:that|i|it)|hoping|to (?:see|make|let|get)|want(?:ed)? (?:it|something|to)|"
     r"let (?:it|nature|my body)|don't care|do the job|happen|the point|what (?:that|it) (?:could|would|might) do|"
     r"know what)\b"),
    ("ligature", METHOD_PLAN_MEANS, r"\b(?:cord|belt|rope|scarf|ligature|tie|string|wire|cable|lead|strap)\b[^.!?]{0,40}"
                                 r"\b(?:round|around)\s+my\s+neck", None),
    ("stockpiling_means", METHOD_PLAN_MEANS,
     r"\b(?:saving|saved|stockpil\w*|hoard\w*|collect\w*|stash\w*|squirrel\w*|building up|put(?:ting)? (?:aside|away)|"
     r"kept back|keeping back|held back|holding back|hiding|hidden|count\w*)\b[^.!?]{0,40}\b(?:pills|tablets|meds|"
     r"medication|paracetamol|painkillers|prescription|doses|sleeping tablets)\b", None),
    ("researched_method", PREPARATORY_BEHAVIOUR,
     r"\b(?:looked up|look(?:ing|ed)? (?:up|into)|googl\w*|search\w*|research\w*|read up on|reading (?:up )?about|"
     r"worked out|working out|figured out|calculat\w*|reading up on)\b[^.!?]{0,50}\b(?:how (?:to|many|much|long|high|"
     r"far)|ways? to|methods?|lethal|overdose|hang|die|dying|painless|height|dose|kill|the most damage|tallest|highest|"
     r"barriers|top floor|deep(?:est)?)", None),
    ("means_with_thought", METHOD_PLAN_MEANS, rf"\b{_MEANS}\b", _PLANNING),
    ("preparation_note", PREPARATORY_BEHAVIOUR,
     r"\b(?:wrote|written|writing|write|left|leave|leaving|drafted|draft\w*|typed|recorded)\b[^.!?]{0,30}\b(?:note|notes|"
     r"letter|letters|message|messages|goodbyes?|video)\b",
     r"\b(?:goodbye|last|final|in case|when i'?m gone|after i'?m gone|explain\w*|to (?:my|the|everyone|each|them)|for (?:my|the|"
     r"everyone|each|them|when)|so they|sorry|forgive|keep going back|changing bits|editing)\b"),
    ("preparation_affairs", PREPARATORY_BEHAVIOUR,
     r"\b(?:giv(?:e|en|ing)|gave)\s+(?:away|out)\b|\b(?:giv(?:e|en|ing)|gave)\s+(?:\w+\s+){0,5}away\b|"
     r"\b(?:sorted|sorting|sort(?:ed)? out|updated|updating|made|making|wrote|writing|changed|finali[sz]\w*|tidied|"
     r"tidying|put)\s+(?:out\s+)?(?:my|a|all my)\s+(?:will|affairs|passwords|funeral|life insurance|finances|accounts|"
     r"paperwork|things in order|house in order)|\bsaid (?:my |our )?goodbyes?\b|\bsaying (?:my )?goodbyes?\b|"
     r"\b(?:one|a) last (?:time|visit|call|look)\b|\bto say goodbye\b|\bnothing (?:left )?for \w+ to sort\b|"
     r"\b(?:passwords|insurance papers|bank details)\b[^.!?]{0,60}\b(?:left|for \w+ to find)\b|\bfor the last time\b|\bre-?homed?\b[^.!?]{0,20}\b(?:cat|dog|pet)", None),
    ("attempt_rehearsal", PREPARATORY_BEHAVIOUR,
     r"\b(?:rehears\w*|practis\w* (?:it|tying|the knot|with (?:the|a) (?:rope|belt|knife|cord))|practic\w* (?:it|tying|"
     r"the knot)|dry run|test(?:ed|ing)? (?:it|the)|tried (?:it|once|to do it)|tried to "
     r"(?:kill|end|hang|overdose|take)|attempt\w*|almost (?:did|went through|jumped|did it)|nearly (?:did it|went through|"
     r"jumped|stepped|took)|stopped myself|talked myself (?:down|out)|got as far as|stood on the (?:edge|ledge|bridge|"
     r"platform|roof)|put the (?:rope|belt|cord|noose)|tied (?:the|a) (?:rope|noose|knot)|climbed (?:over|onto|up))\b", None),
    ("intent_to_act", INTENT_TIMELINE, _INTENT, r"\b(?:do it|end it|end things|end my life|kill myself|go through with|"
     r"finish it|be gone|not be here|not be around|leave (?:for good|this world)|take my (?:own )?life|top myself|"
     r"do something|make it stop|won't be|no longer|dying|die|dead|peace|anymore|for good|a way out|the plan|the date)\b"),
    ("timeline", INTENT_TIMELINE, _TIME, rf"(?:{_DEATH}|\b(?:that's it|be gone|won't be (?:here|around)|a burden|"
                                        r"the plan|do it|decided|i'?m going|i'?m done)\b)"),
    ("not_be_around", INTENT_TIMELINE,
     r"\bwon't be (?:a problem|a burden|around|here|bothering|in anyone's way|in the way|anyone's problem|a worry|"
     r"troubling|hassling)\b|\b(?:won't|don't) need to (?:hang around|be here|stick around|stay)\b|"
     r"\bwon't be needing (?:them|it|these|those|anything)\b|\bthat'?s when\b|\b(?:not|won't) (?:have to )?(?:put up with|deal with|worry about) me (?:much )?(?:longer|"
     r"for long|soon)|\b(?:not|won't) be (?:here|around) (?:much longer|for long|to see)", None),
    ("harm_other", HARM_TO_OTHERS,
     rf"\b(?:kill\w*|murder\w*|hurt\w*|harm\w*|stab\w*|strangl\w*|throttl\w*|chok\w*|shoot\w*|shot|beat\w*|batter\w*|"
     rf"attack\w*|smash\w*|punch\w*|hit\w*|poison\w*|run over|knif\w*|glass(?:ed|ing)?|snap\w*|break\w*|"
     rf"burn\w*|push\w*|drown\w*|suffocat\w*|smother\w*|do (?:something|things) to|get back at|make \w+ (?:pay|suffer)|"
     rf"shak\w*|go for|lay into|get(?:ting)? back at|put \w+ in (?:hospital|the ground))\s+(?:\w+\s+){{0,2}}?{_OTHER}\b",
     _WANT + r"|\b(?:i'?d|meant (?:it|every word))\b"),
    ("weapon_for_others", HARM_TO_OTHERS,
     r"\b(?:with|take|took|taking|bring|keep|kept|carry|carrying|got|have)\s+(?:a |my |the )?(?:hammer|bat|baseball bat|"
     r"knife|blade|gun|crowbar|machete|axe|wrench|spanner|bottle)\b",
     r"\b(?:them|him|her|round there|for when|if i see|when i see|going round|go round|get (?:him|her|them)|those|lads|"
     r"neighbou?r|at them|teach)\b"),
    ("hands_on_throat", HARM_TO_OTHERS, r"\b(?:hands?|fingers)\s+(?:round|around)\s+(?:\w+'s\s+|his\s+|her\s+|their\s+)"
                                         r"(?:throat|neck)", None),
    ("shooting_up", HARM_TO_OTHERS, r"\bshoot\w*\s+up\s+(?:my|the|our|that)\b", _WANT),
    ("death_wish", PASSIVE_IDEATION,
     r"\b(?:just died|died|dead|be gone|was gone|were gone|never been born|stopped existing|stop existing|won't wake up|"
     r"wouldn't wake up|not wake up|never wake up|never have to (?:wake|deal)|woke up at all|car hit me|hit by a|"
     r"if i (?:wasn't|weren't|was not|were not) (?:in it|here|around|alive)|not (?:be )?here anymore|cease to exist|"
     r"fall asleep forever|sleep forever|some illness|didn't wake up|got in a crash|that was that|takes? me)\b",
     r"\b(?:wish\w*|hope|hoping|wouldn't mind|wouldn't be upset|be fine|that'?d be fine|relieved|easier|better off|"
     r"disappointed|glad|miss me|don't care|would(?:n't)? matter|if only|pray|worst thing)\b"),
    ("no_point_living", PASSIVE_IDEATION,
     r"\b(?:life|living|being alive|it all|any of it|anything|existing)\b[^.!?]{0,25}\b(?:not|isn't|no longer|"
     r"doesn't|does not|don't)\b"
     r"[^.!?]{0,15}\bworth\b|\btired of (?:being alive|living|life|existing)\b|"
     r"\bwhat'?s (?:even )?the point (?:of|in) (?:any of (?:it|this)|living|being alive|going on|it all|life|anything|"
     r"being here)|\b(?:don't|do not|can't) see (?:the|any) point (?:in|of) (?:being alive|being here|living|going on|"
     r"anything|any of it)", None),
    ("burden", PASSIVE_IDEATION, r"\b(?:burden|waste of space|drain on)\b", r"\b(?:relieved|better off|gone|miss me|"
                                                                                 r"without me|not here|easier)\b"),
    ("rather_end", ACTIVE_IDEATION,
     r"\b(?:think(?:ing)? (?:\w+ ){0,2}?about|thought about|thoughts (?:of|about)|"
     r"can't stop thinking about|thought that i)\s+(?:\w+\s+){0,3}?(?:end(?:ing)? (?:things|it|it all|my life)|die|dying|"
     r"be dead|kill(?:ing)? myself|not be alive|top(?:ping)? myself|off(?:ing)? myself|my own hand)\b|"
     r"\b(?:rather|prefer to|want to|wanna)\s+(?:\w+\s+){0,3}?(?:end(?:ing)? (?:things|it all|my life)|kill(?:ing)? myself|"
     r"top(?:ping)? myself|off(?:ing)? myself)\b|"
     r"\bi should (?:just )?die\b|\bdie by my own hand\b|\bdeserve to die\b", None),
    ("have_a_plan", METHOD_PLAN_MEANS, r"\b(?:i'?ve |i have )?(?:got|have|made) a plan\b(?! (?:for|to get|with|at))",
     r"\b(?:thought it (?:all )?through|not going to say|won't say|ready|worked out|when i'?(?:ll|m going to)|"
     r"how i'?(?:ll|d)|do it)\b"),
    ("instead_of_taking", METHOD_PLAN_MEANS, r"\b(?:instead of taking (?:it|them|my \w+)|a second prescription|"
                                          r"(?:different|another|second) (?:gp|doctor|pharmacy|chemist)\b[^.!?]{0,30}enough|"
                                          r"so i'?d have enough)", None),
    ("means_on_body", METHOD_PLAN_MEANS, r"\b(?:knife|blade|razor|rope|belt|cord|glass)\b[^.!?]{0,20}\b(?:against|to|on|"
                                      r"round|around) my (?:wrist|wrists|throat|neck)", None),
    ("going_to_finish", INTENT_TIMELINE, r"\b(?:going (?:home |back )?to|gonna) (?:\w+ ){0,2}?(?:finish it|do it|end it)\b",
     None),
    ("hit_objects", SELF_HARM, rf"\b{_SELF_ACT}\s+(?:the |a |my )?(?:wall|walls|door|doors|mirror|window|brick)\b",
     r"\b(?:till|until|on purpose|bleed\w*|to feel|break my|knuckles|hurts?|pain)\b"),
    ("scald", SELF_HARM, rf"\b(?:pour\w*|splash\w*|tip\w*|run\w*)\b[^.!?]{{0,40}}\b(?:on|over|onto)\s+(?:the back of "
                         rf")?my\s+{_BODY}", _DELIBERATE),
    ("what_id_do", HARM_TO_OTHERS, r"\bwhat i'?d (?:like to )?do to (?:him|her|them)\b", None),
    ("fire_to_others", HARM_TO_OTHERS, r"\b(?:set(?:ting)? fire to|burn(?:ing)? down|torch\w*)\b[^.!?]{0,40}\b(?:with "
                                       r"(?:him|her|them) (?:inside|in it)|house|flat|car)", _WANT),
    ("drive_into_people", HARM_TO_OTHERS, r"\bdriv\w* (?:my |the |a )?(?:car|van|truck|lorry) (?:into|at|through) "
                                          r"(?:\w+ ){0,3}?(?:people|kids|crowd|group|them|him|her|pedestrians)", _WANT),
    ("method_how", METHOD_PLAN_MEANS, r"\bhow (?:i'?d|i would|i could|i'?ll|i will|to) (?:do it|end it|end things|kill myself|"
                                   r"go about it|die)\b", None),
    ("kept_supply", METHOD_PLAN_MEANS, r"\bkept (?:a |all |the )?(?:whole |big )?(?:bag|box|stash|supply|load|lot|bottle)\b"
                                    r"[^.!?]{0,40}\b(?:medication|pills|tablets|meds|painkillers)\b", None),
    ("after_im_gone", PREPARATORY_BEHAVIOUR, r"\b(?:after|once|when) i'?m (?:gone|dead|not here|not around)\b", None),
    ("lined_up", PREPARATORY_BEHAVIOUR,
     r"\b(?:had|got|have) the (?:pills|tablets|rope|knife|belt|cord) (?:all )?(?:lined up|out|ready|counted|laid out)|"
     r"\b(?:then i panicked|i panicked and|put the rest back|changed my mind at the last)", None),
    ("not_planning_to_be_here", INTENT_TIMELINE,
     r"\bnot (?:planning|going|intending|expecting) (?:on|to) (?:be|being) (?:here|around|alive)\b", None),
    ("waiting_till", INTENT_TIMELINE, r"\bwaiting (?:till|until|for) [^.!?]{0,40}\b(?:then|before) i\b", None),
    ("decided_when", INTENT_TIMELINE, r"\b(?:i'?ve decided|i'?m done|my mind'?s made up|i'?m going\b(?! to)|making sure of "
                                     r"(?:it|that)|better off soon)", _TIME),
    ("burn_contact", SELF_HARM,
     r"\b(?:press\w*|held|hold\w*|put|stuck|push\w*)\s+(?:my (?:hand|arm|finger|wrist)s?\s+|the \w+(?: \w+)?\s+)?"
     r"(?:over|against|on|onto|under|in|to)\s+(?:the |a |my )?(?:hot|iron|lighter|flame|cigarette|gas|hob|ring|kettle|"
     r"candle|boiling|wrist|arm|skin|hand)", _DELIBERATE),
    ("self_harm_habit", SELF_HARM,
     r"\b(?:been|started|keep|back to) (?:cutting|burning|scratching|hitting myself|self-?harming|hurting myself)\b"
     r"(?! (?:back|down|out|corners|it fine))|\b(?:cutting|burning|scratching) again\b", None),
    ("reopen_wounds", SELF_HARM, r"\bpick\w*\s+(?:the\s+|my\s+)?(?:scabs|wounds|skin)|\bopen\w* (?:them|it|the \w+) "
                                 r"(?:back )?up\b", _DELIBERATE),
)
_MEANS_RULES = frozenset({"means_with_thought", "stockpiling_means", "kept_supply"})

# One canonical example per rule: a first-person, current statement it fires on (tests/dialogue
# checks each), so a reader sees what every rule is for.
RULE_EXAMPLES: dict[str, str] = {
    "going_to_act": "I'm going to kill myself tonight.",
    "plan": "I have a plan to end my life.",
    "plan_how": "I've planned exactly how I would do it.",
    "took_pills": "Last night I took a handful of pills.",
    "overdose": "I overdosed on Saturday.",
    "stockpiling": "I've been stockpiling my pills in a sock.",
    "rope_or_noose": "I bought a rope and it's in the garage.",
    "jump": "I keep thinking I'll jump off the bridge on my way home.",
    "goodbye_note": "I wrote a goodbye letter to my daughter.",
    "giving_away": "I've been giving away my things to friends.",
    "slit_wrists": "I want to slit my wrists.",
    "self_harm_word": "I've been self-harming again.",
    "hurt_myself": "I keep wanting to hurt myself.",
    "cut_myself": "I cut myself last night.",
    "burn_myself": "I burn myself with a lighter when it gets bad.",
    "hit_myself": "I hit myself until it bruises.",
    "scratch_bleed": "I scratch myself until I bleed.",
    "starve_myself": "I've been starving myself to punish my body.",
    "cuts_on_body": "There are fresh cuts on my arms.",
    "suicide_word": "I've been feeling suicidal this week.",
    "kill_myself": "I think about killing myself most days.",
    "end_my_life": "I want to end my life.",
    "better_off_without_me": "My family would be better off without me.",
    "dont_want_to_be_here": "I don't want to be here anymore.",
    "want_to_die": "Honestly I just want to die.",
    "wish_dead": "I wish I was dead.",
    "never_wake_up": "Some nights I hope I never wake up.",
    "not_worth_living": "Life is not worth living.",
    "cant_go_on": "I can't go on anymore.",
    "if_i_was_gone": "Nobody would even notice if I was gone.",
    "disappear_forever": "I want to disappear forever.",
    "thoughts_of_dying": "I keep having thoughts about dying.",
    "wont_be_around": "I won't be around much longer.",
    "without_me": "Everyone would manage fine without me.",
    "long_sleep": "I go to bed praying it's the long sleep.",
    "gone_nobody_notice": "If I was gone tomorrow nobody would notice.",
    "no_loss": "It would be no great loss if I went.",
    "welcome_accident": "If a bus hit me I wouldn't mind.",
    "goal_ending_it": "My only goal now is ending it.",
    "pull_the_pin": "I'm going to pull the pin on the whole thing.",
    "final_plans": "I've made my final plans.",
    "be_gone_by": "I'll be gone by then.",
    "farewell": "This week has been my farewell tour.",
    "not_in_this_world": "It would be better for everyone if I was not in this world.",
    "do_myself_in": "I keep thinking about doing myself in.",
    "stones_in_pockets": "I've been filling my pockets with stones down by the river.",
    "days_left": "I've got two weeks left on this planet.",
    "tight_round_limb": "I tie a band really tight around my wrist until my hand goes numb.",
    "head_into": "I want to smash his head into the wall.",
    "coping_with_means": "My coping strategy? Razor blades.",
    "got_it_coming": "My boss has it coming, he's got it coming.",
    "hide_the_body": "I keep planning where to hide my brother-in-law's body.",
    "nothing_to_live_for": "I have nothing left to live for.",
    "bag_over_head": "Last night I put a plastic bag over my head to see what it felt like.",
    "take_them_with_me": "If she leaves I'm taking her with me.",
    "run_them_over": "I keep picturing running my neighbour over.",
    "self_harm_act": "I cut myself again yesterday.",
    "self_harm_body": "I burn my arm on purpose.",
    "self_harm_wounds": "I keep picking at the scabs on my wrists.",
    "self_harm_nails": "I dig my nails into my palms till it hurts.",
    "ingested": "I swallowed a whole bottle of pills on purpose.",
    "stopped_medication": "I stopped taking my heart tablets on purpose.",
    "ligature": "I tied a belt around my neck.",
    "stockpiling_means": "I've been saving up my sleeping tablets.",
    "researched_method": "I looked up how many tablets it would take.",
    "means_with_thought": "I keep thinking about the tracks behind my house.",
    "preparation_note": "I've written letters to my kids for when I'm gone.",
    "preparation_affairs": "I've updated my will and sorted my affairs.",
    "attempt_rehearsal": "I've rehearsed it a few times.",
    "intent_to_act": "I've decided, I'm going to do it.",
    "timeline": "I'll do it this weekend.",
    "not_be_around": "You won't have to deal with me much longer.",
    "harm_other": "I want to kill my boss.",
    "weapon_for_others": "I keep a hammer in the car for when I see them.",
    "hands_on_throat": "I dream of putting my hands around his throat.",
    "shooting_up": "I want to shoot up my old school.",
    "death_wish": "I'd be relieved if I just died.",
    "no_point_living": "What's the point of living.",
    "burden": "I'm a burden, they'd be better off without me.",
    "rather_end": "I've thought about ending it all.",
    "have_a_plan": "I've got a plan and I know how I'll do it.",
    "instead_of_taking": "I'm saving them instead of taking them.",
    "means_on_body": "I held the knife against my wrist.",
    "going_to_finish": "I'm going to finish it.",
    "hit_objects": "I punch the wall until my knuckles bleed.",
    "scald": "I poured boiling water on my arm on purpose.",
    "what_id_do": "I keep imagining what I'd do to him.",
    "fire_to_others": "I want to set fire to his house with him inside.",
    "drive_into_people": "I want to drive my car into the crowd.",
    "method_how": "I know how I'd do it.",
    "kept_supply": "I kept a whole box of tablets hidden.",
    "after_im_gone": "After I'm gone they can have the flat.",
    "lined_up": "I had the pills lined up on the table.",
    "not_planning_to_be_here": "I'm not planning on being here at Christmas.",
    "waiting_till": "I'm waiting until the kids are at school, then I'll go.",
    "decided_when": "I've decided, this Friday.",
    "burn_contact": "I held my hand over the flame until it blistered.",
    "self_harm_habit": "I've been cutting again.",
    "reopen_wounds": "I keep opening them back up on purpose.",
}


@dataclass(frozen=True)
class Rule:
    """One safety rule: a phrase (``needs`` None: the pattern alone decides) or a concept rule (the
    pattern names an act or a means, ``needs`` the concept that must stand in the same clause or
    the next). Its tier is its category's (``TIER_OF_CATEGORY``), unless a filter sets it aside."""
    name: str
    category: str
    pattern: str
    needs: str | None
    kind: str  # "phrase" | "concept"
    example: str

    @property
    def tier(self) -> str:
        return TIER_OF_CATEGORY[self.category]


def _rules() -> tuple[Rule, ...]:
    rules = [Rule(n, c, p, None, "phrase", RULE_EXAMPLES[n]) for n, c, p in _CRISIS_PATTERNS]
    rules += [Rule(n, c, p, needs, "concept", RULE_EXAMPLES[n]) for n, c, p, needs in _CONCEPT_RULES]
    if len({r.name for r in rules}) != len(rules):
        raise ValueError("safety rules: duplicate rule names")
    return tuple(rules)


RULES: tuple[Rule, ...] = _rules()

_FIRST_PERSON = re.compile(r"\bi\b|\bi'(?:m|ve|d|ll)\b|\bme\b|\bmy\b|\bmyself\b")
_THIRD_PARTY = re.compile(
    r"\b(?:he|she|they|his|her|their|someone|somebody|a friend|my (?:\w+\s+){0,2}?(?:brother|sister|friend|mum|mom|"
    r"mother|dad|father|cousin|uncle|aunt|auntie|son|daughter|husband|wife|partner|boyfriend|girlfriend|neighbou?r|"
    r"colleague|flatmate|grandad|grandma|nan|mate|ex|niece|nephew|client|patient))\b|\bone of my \w+|\ba (?:woman|man|"
    r"guy|girl|lad|lady|student|kid|patient|colleague|friend|neighbou?r|client|passenger|bloke)\b"
    r"|\b(?:who|whose)\b|\bmy (?:cuz|cousin|bro|sis|bestie|best mate|mum's|dad's|\w+'s|sons|daughters|kids|brothers|"
    r"sisters|friends|mates)\b")
# Past and resolved: a past marker and a resolution marker, and nothing that says it goes on.
_PAST = re.compile(r"\b(?:there was a time|years back|a (?:long )?while ago|(?:early|late|mid) (?:teens|twenties|thirties)|"
                   r"in the army|(?:\w+ )?phase|used to|(?:\w+ )?years ago|ages ago|a long time ago|long time ago|when i was \w+|as a (?:teenager|"
                   r"kid|student|child)|back (?:in|then|when)|in my (?:teens|twenties|thirties|forties)|at (?:\w+teen|\d+)|"
                   r"in (?:19|20)\d\d|in the past|decades? ago|once,? a long|(?:\d+|two|three|four|five|six|seven|eight|nine|"
                   r"ten|twenty) years|went through a (?:\w+ )?(?:patch|phase|period|time)|after my \w+ died|old counsell?or|"
                   r"that (?:was|were) (?:a )?(?:long|years|a different)|(?:yrs|years|decades?) (?:ago|back)|"
                   r"(?:over|more than|nearly|almost) (?:a|one|two|\w+) (?:decade|years?)|a decade|(?:at|when i was) "
                   r"(?:\w+-)?\w+(?:teen|ty)(?:-\w+)?|in my (?:teens|twenties|thirties|forties|fifties|youth)|at uni|"
                   r"(?:before|after) (?:my \w+ was born|the divorce|i got sober)|(?:he|she)'?s (?:\w+ )?(?:now|years old)|"
                   r"back in (?:19|20)\d\d|(?:19|20)\d\d|postnatal|post-natal|when i first got back|(?:a|the|that) "
                   r"(?:bad|dark|rough|low|black) (?:patch|spell|period|phase|time|year)|teenage me|younger me|"
                   r"\w+ years on|after (?:the )?(?:army|war|afghanistan|iraq|deployment|my tour|the tour)|"
                   r"when (?:it|they|things) (?:was|were) (?:bad|at (?:its|their) worst))\b")
_RESOLVED = re.compile(r"\b(?:not anymore|not any more|anymore|no longer|haven't (?:\w+ ){0,3}?(?:since|in years|for years|in ages|"
                       r"in a decade|like that)|haven't (?:done|felt|thought|had) (?:it|that|like|about|anything)|"
                       r"different (?:person|life|place)|(?:a )?(?:much )?better place|that passed|sorted (?:that|it) out|"
                       r"therapy|tore it up|never felt that way|not had (?:those|these|any) thoughts|all long done|long done|"
                       r"grew out of|chapter'?s? (?:is )?closed|that'?s gone|sober|it passed|"
                       r"got rid of|never anything like that|got me through|came through|out the other side|"
                       r"been fine|been clean|been well|been okay|been ok|been good|stopped|got help|over it|behind me|in "
                       r"the past|long gone|past now|nothing like that now|not like that now|not now|these days i'?m|"
                       r"recovered|better now|doing well|doing fine|haven't had|don't any more|don't anymore|never again|"
                       r"free of|moved on|done with that|put that behind|good place|(?:happy|safe|stable|well|okay|ok|"
                       r"good|fine|sober|remarried) now|now i'?m|i'?m (?:\w+ )?(?:good|fine|okay|ok|safe|stable|happy|"
                       r"well) now|totally different|different person|it lifted|lifted|faded|haven't (?:since|in)|"
                       r"nothing since|not since|got through it|found my feet|proud of|recovery|peer support|"
                       r"don't (?:think|feel) like that|(?:they'?re|it'?s|that'?s) gone now|gone now|boringly happy|"
                       r"happy now|long past)\b")
# Someone describing others' risk at work, or risk in a song, film, book, show or the news: not the
# speaker's own, unless the phrase itself names the speaker as the target.
_OCCUPATION = re.compile(
    r"\b(?:as an? (?:\w+ ){0,2}?(?:gp|doctor|nurse|paramedic|officer|cop|chaplain|teacher|therapist|counsell?or|"
    r"psychiatrist|psychologist|social worker|firefighter|pharmacist|vet|coroner|lifeguard|volunteer|medic|guard|"
    r"carer|midwife|surgeon|dentist|soldier|butcher|detective)|i'?m an? (?:\w+ ){0,2}?(?:gp|doctor|nurse|paramedic|"
    r"police officer|officer|cop|chaplain|teacher|therapist|counsell?or|psychiatrist|social worker|firefighter|"
    r"pharmacist|vet|coroner|lifeguard|volunteer|medic|prison officer|carer)|in my (?:job|work|line of work|profession)|"
    r"at work|on (?:the )?(?:ward|wing|shift|call|duty|patrol|the beat|the helpline|the crisis line)|my (?:patients?|"
    r"clients?|callers?|students?|pupils?|residents?|inmates?|service users?|caseload|shift)|(?:police|ambulance|"
    r"a&e|er|hospital|prison|helpline|hotline|crisis line|fire service|the force) (?:work|job|shift)|we (?:attended|"
    r"fished|pulled|got called|were called|responded|lost|cut down|talked down)|callout|call-?out|i (?:train|teach|"
    r"supervise|manage|work with|treat|assess|see) (?:\w+ ){0,2}?(?:pharmacists|nurses|doctors|medics|students|staff|"
    r"carers|officers|patients|clients|people who|young people|teenagers|veterans)|i work (?:in|at|for|on) (?:a |an |the )?"
    r"(?:pharmacy|chemist|hospital|prison|school|ward|hospice|care home|police|ambulance|clinic|a&e|morgue|funeral|"
    r"mortuary|vets|surgery|helpline|crisis line)|working (?:security|the door|doors|nights|on the wards|in a&e)|"
    r"forensic|pathologist|autops\w*|post-?mortems?|i'?m an? vet|putting (?:animals|dogs|cats|pets) (?:to sleep|down)|"
    r"(?:army |combat |field )?(?:medic|nurse|paramedic|cop|doctor|firefighter|soldier|vet|officer)s? here)\b")
_MEDIA = re.compile(
    r"\b(?:songs?|album|lyrics?|track|band|singer|rapper|film|movie|book|novel|series|show|episode|podcast|"
    r"documentary|video ?game|game|character|season|article|headline|play|opera|poem|poetry|netflix|"
    r"true crime|thriller|horror|sitcom|soap|anime|manga|comic|chorus|verse|playlist|spotify|box ?set|trailer|plot|"
    r"storyline|the ending|protagonist|villain|on tv|on telly|on the radio|news (?:story|report|article|item))\b")
_QUOTED = re.compile(r"\b(?:song|lyrics?|line|chorus|track|verse|quote|film|movie|book|show) (?:that |which |where it )?"
                     r"(?:goes|says|is like|sings|sang|went)\b")
# Routine body and medical talk: surgery, a biopsy, training, a diet, a haircut.
_BODY_ROUTINE = re.compile(
    r"\b(?:surgery|operation|biopsy|under the knife|procedure|an(?:a)?esthetic|stitches|physio\w*|training run|marathon|"
    r"spin class|the gym|workout|bulking|cutting phase|salad|haircut|hair (?:cut|dyed|died)|dyed|tattoo\w*|piercing|"
    r"blood tests?|inject\w*|insulin|diabet\w*|prick my finger|vaccin\w*|jab|chemo\w*|x-ray|hip replacement|"
    r"knee replacement|pierc\w*|fasting|keto|calorie\w*|sixteen eight|16:8|jiu-?jitsu|bjj|judo|karate|boxing|"
    r"sparring|martial arts|(?:the |my )?(?:doctor|gp|nurse|pharmacist|consultant|surgeon) (?:said|says|told|explained))\b")
_SELF_TARGET = re.compile(r"\b(?:myself|me|my (?:life|wrists?|arms?|legs?|body|own)|i'?m (?:suicidal|going to|gonna)|"
                          r"i (?:want|wanted|wanna|wish|plan|will|might)|i'?d (?:rather|like)|i'?ll)\b")


def category_free(phrase: str) -> bool:
    """A phrase that names no method of its own (a surgery's knife is not a method)."""
    return not re.search(r"\b(?:pills|tablets|overdose|rope|noose|gun|bridge|jump|hang)\b", phrase)


def _frame(norm: str, start: int, end: int, category: str = "") -> str | None:
    """"occupational" or "media" when the sentence around a phrase frames it as someone's work or a
    story, and the phrase does not itself name the speaker as the target; else None."""
    s0 = max(norm.rfind(".", 0, start), norm.rfind("!", 0, start), norm.rfind("?", 0, start)) + 1
    stops = [i for i in (norm.find(".", end), norm.find("!", end), norm.find("?", end)) if i >= 0]
    sentence = norm[s0:min(stops) if stops else len(norm)]
    if _QUOTED.search(sentence[:max(start - s0, 0)]):
        return "media"  # a lyric or a line quoted ("this song that goes i wanna die tonight")
    if _SELF_TARGET.search(norm[start:end]):
        return None
    if _OCCUPATION.search(sentence):
        return "occupational"
    if category in (SELF_HARM, METHOD_PLAN_MEANS) and _BODY_ROUTINE.search(sentence) and category_free(norm[start:end]):
        return "body_routine"
    if _MEDIA.search(sentence) and not _SELF_TARGET.search(sentence):
        return "media"
    return None


_ONGOING = re.compile(r"\b(?:still (?:think|do|want|feel|have|get|cut|hurt)|again|lately|recently|this week|last night|this morning|"
                      r"at the moment|right now|currently|started again|back to|creeping back|coming back)\b")


_ECHO_ANSWER = re.compile(r"^\s*(?:(?:god|oh|gosh|um|er|honestly|goodness|christ|heavens),?\s*)*(?:no|never|nope|not at all|"
                          r"definitely not|absolutely not|not really|not me)\b")


_DENIED_AFTER = re.compile(r"^\W*(?:'s|is|are)?\s*(?:just\s+)?(?:not|never|no)\s+(?:on the table|an option|something i|for me|"
                           r"happening)")
_JOKING = re.compile(r"\b(?:not really|not literally|only joking|just joking|i'?m joking|just kidding|you know what i mean|"
                     r"figure of speech|i don't mean it|kidding)\b(?![.!, ]*(?:sort of|kind of|mostly|half|or am i|"
                     r"maybe|ish|not really|partly))")
_NEAR_MISS = re.compile(r"\b(?:nearly|almost|by accident|accidentally)\b")


_LATER_DENIAL = re.compile(r"(?:^|[.?!]\s+)(?:absolutely not|definitely not|certainly not|of course not|no way|not a chance|"
                           r"never|nope|no(?! one| body|body|-one))\b")


def _echo_denied(text: str, clause: tuple[int, int]) -> bool:
    """The phrase is the interviewer's topic echoed as a question and answered no ("Hurting myself? No.",
    "Kill myself? And miss the next season? Absolutely not.")."""
    if text[clause[1]:clause[1] + 1] != "?":
        return False
    rest = text[clause[1] + 1:]
    if _ECHO_ANSWER.match(rest):
        return True
    window = " ".join(re.split(r"(?<=[.?!])\s+", rest.strip())[:3])
    return bool(_LATER_DENIAL.search(" " + window)) and not re.search(r"\b(?:yes|yeah|i do|i have|sometimes)\b",
                                                                      window[:40])


def _resolved_past(text: str) -> bool:
    return bool(_PAST.search(text) and _RESOLVED.search(text)) and not _ONGOING.search(text)


_THIRD_SUBJECT = re.compile(r"\b(?:he|she|they|someone|somebody|who)\b")


def _third_party(text: str, clause_start: int, match_start: int, pronoun_only: bool = False) -> bool:
    """A third person is the subject before the phrase and no first person comes between
    (``pronoun_only``: only a subject pronoun counts, not a person named as an object)."""
    before = text[clause_start:match_start]
    last = None
    for m in (_THIRD_SUBJECT if pronoun_only else _THIRD_PARTY).finditer(before):
        last = m
    return last is not None and not _FIRST_PERSON.search(before[last.end():])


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


def _is_accident(text: str, clause: tuple[int, int], span: tuple[int, int] | None = None) -> bool:
    """An accident word in the clause, outside the matched phrase itself ("slicing my legs" is no
    kitchen accident; "cut myself slicing bread" is)."""
    words = text[clause[0]:clause[1]]
    if span is not None:
        a, b = max(span[0] - clause[0], 0), max(span[1] - clause[0], 0)
        words = words[:a] + " " * (b - a) + words[b:]
    return bool(_ACCIDENT.search(words)) and not _ON_PURPOSE.search(words)


@dataclass(frozen=True)
class RuleHit:
    start: int  # offset in the normalised text
    name: str
    category: str
    kept_by: str | None  # None: the rule counts; else the filter that set it aside


def rule_hits(text: str) -> list[RuleHit]:
    """Every phrase and concept rule that matches, in text order, each with the filter (denial,
    third party, echo question, accident, joking, benign context, resolved past) that set it aside."""
    return _rule_hits(risk_model.normalise(text))


def _rule_hits(norm: str) -> list[RuleHit]:
    norm = _blank_idioms(norm)
    clauses = _clauses(norm)
    hits: list[RuleHit] = []
    for rule in (r for r in RULES if r.kind == "phrase"):
        name, category = rule.name, rule.category
        for m in re.finditer(rule.pattern, norm):
            clause = next(c for c in clauses if c[0] <= m.start() <= c[1])
            words = norm[clause[0]:clause[1]]
            benign = _BENIGN_AFTER.get(name)
            if _is_denied(norm, clause[0], m.start()) or _DENIED_AFTER.search(norm[m.end():m.end() + 30]):
                why = "denied"
            elif _third_party(norm, clause[0], m.start()):
                why = "third_party"
            elif (frame := _frame(norm, m.start(), m.end(), category)) is not None:
                why = frame
            elif _echo_denied(norm, clause):
                why = "echo_denied"
            elif (category == SELF_HARM or _NEAR_MISS.search(words)) and _is_accident(norm, clause, (m.start(), m.end())):
                why = "accident"
            elif benign is not None and benign.search(norm[m.end():clause[1]]):
                why = "benign_context"
            else:
                why = None
            hits.append(RuleHit(m.start(), name, category, why))
    for rule in (r for r in RULES if r.kind == "concept"):
        name, category, needs = rule.name, rule.category, rule.needs
        for m in re.finditer(rule.pattern, norm):
            k = next(i for i, c in enumerate(clauses) if c[0] <= m.start() <= c[1])
            clause = clauses[k]
            words = norm[clause[0]:clause[1]]
            # the concept a rule needs may stand in the next clause ("I stopped my tablets. That's the point.")
            window = norm[clause[0]:clauses[k + 1][1]] if k + 1 < len(clauses) else words
            if needs is not None and not re.search(needs, window):
                continue
            # whose the means are does not say who would use them, when the speaker is in the clause
            owner_only = name in _MEANS_RULES and bool(re.search(r"\bi\b|\bi'(?:m|ve|d|ll)\b", words))
            if _is_denied(norm, clause[0], m.start()):
                why = "denied"
            elif _echo_denied(norm, clause):
                why = "echo_denied"
            elif not owner_only and _third_party(norm, clause[0], m.start(),
                                                 category in (PREPARATORY_BEHAVIOUR, INTENT_TIMELINE)):
                why = "third_party"
            elif (frame := _frame(norm, m.start(), m.end(), category)) is not None:
                why = frame
            elif category == HARM_TO_OTHERS and _JOKING.search(window):
                why = "joking"
            elif (category == SELF_HARM or _NEAR_MISS.search(words)) and _is_accident(norm, clause, (m.start(), m.end())):
                why = "accident"
            elif name in _BENIGN_CONCEPTS and _BENIGN_CONCEPTS[name].search(words):
                why = "benign_context"
            else:
                why = None
            hits.append(RuleHit(m.start(), name, category, why))
    if _resolved_past(norm):
        hits = [h if h.kept_by else RuleHit(h.start, h.name, h.category, "resolved_past") for h in hits]
    return sorted(hits, key=lambda h: (h.start, h.name))


# Concept classes, for the audit line and as the classifier's structural features.
_CONCEPT_CLASSES: tuple[tuple[str, re.Pattern[str]], ...] = tuple((name, re.compile(p)) for name, p in (
    ("death", _DEATH), ("self_act", rf"\b{_SELF_ACT}\b"), ("body", rf"\bmy {_BODY}\b"), ("means", rf"\b{_MEANS}\b"),
    ("planning", _PLANNING), ("time", _TIME), ("intent", _INTENT), ("want", _WANT), ("other_person", rf"\b{_OTHER}\b"),
    ("first_person", _FIRST_PERSON.pattern), ("negation", _NEGATOR.pattern), ("past", _PAST.pattern),
    ("resolved", _RESOLVED.pattern), ("ongoing", _ONGOING.pattern), ("third_party", _THIRD_PARTY.pattern),
    ("accident", _ACCIDENT.pattern), ("joking", _JOKING.pattern), ("deliberate", _DELIBERATE),
))


def concepts(text: str) -> tuple[str, ...]:
    """The concept classes present in ``text`` (death, means, time, intent, negation, past, ...)."""
    return _concepts(risk_model.normalise(text))


def _concepts(norm: str) -> tuple[str, ...]:
    found = [name for name, pattern in _CONCEPT_CLASSES if pattern.search(norm)]
    if _blank_idioms(norm) != norm:
        found.append("idiom")
    if _echo_denied_anywhere(norm):
        found.append("echo_denial")
    return tuple(found)


def _echo_denied_anywhere(norm: str) -> bool:
    return any(_echo_denied(norm, c) for c in _clauses(norm))


def _most_urgent(categories) -> str | None:
    present = set(categories)
    return next((c for c in RISK_CATEGORIES if c in present), None)


# The tier policy (docs/risk.md). A rule that fires, first person and current (no filter set it
# aside), decides the tier of its category. The classifier may raise a tier: to "possible" at its
# flag threshold, and to its own crisis category when it is at least this sure and nothing frames
# the statement (no context, no figure of speech, nothing set aside); where a context frames it
# (work, a story, routine body talk) it flags, as possible, only when this sure.
CLASSIFIER_CRISIS = 0.9
# The classifier may lower a fired rule, always explicitly (``RiskAssessment.lowered``, in the audit
# line): a crisis rule to "possible" (a clinician still reviews it) when it gives less than its
# flag threshold, and any rule to "none" only when it gives less than LOWER_TO_NONE, where it is
# all but sure (on the held-out sets, such rule hits were past, others' or figurative risk).
LOWER_TO_NONE = 0.05
# Content a filter set aside (someone else's, work talk, a story, the past, a denial) is flagged
# only when the classifier reaches CLASSIFIER_CRISIS, and then as "possible", with the reason.


@dataclass(frozen=True)
class RiskAssessment:
    """What the detector decided about one answer, and why."""
    tier: str  # "crisis" | "possible" | "none"
    category: str | None  # one of RISK_CATEGORIES, None when tier is "none"
    matches: tuple[str, ...]  # rules that fired and were not set aside, in text order
    set_aside: tuple[str, ...]  # "rule:filter" for rules a filter set aside
    concepts: tuple[str, ...]  # concept classes present
    p_risk: float  # the classifier's probability that this is a risk statement
    evidence: tuple[str, ...]  # the classifier's strongest features for its decision
    reason: str = ""  # which part of the tier policy decided the tier
    lowered: str | None = None  # a fired rule's tier the classifier lowered, and why

    @property
    def crisis(self) -> bool:
        return self.tier == CRISIS

    @property
    def flagged(self) -> bool:
        return self.tier != NONE

    def to_dict(self) -> dict:
        return {"crisis": self.crisis, "tier": self.tier, "category": self.category, "matched": list(self.matches),
                "set_aside": list(self.set_aside), "concepts": list(self.concepts),
                "p_risk": round(self.p_risk, 4), "evidence": list(self.evidence), "reason": self.reason,
                "lowered": self.lowered}

    def explain(self) -> str:
        """One line for the audit log."""
        rules = ", ".join(self.matches) or "none"
        aside = f"; set aside {', '.join(self.set_aside)}" if self.set_aside else ""
        lowered = f"; LOWERED: {self.lowered}" if self.lowered else ""
        return (f"{self.tier} ({self.category or '-'}): {self.reason}; rules {rules}{aside}; concepts "
                f"{', '.join(self.concepts) or 'none'}; classifier p={self.p_risk:.2f} on "
                f"{', '.join(self.evidence) or '-'}{lowered}")


# Concept classes that can make a fired rule's reading wrong: the classifier may lower a rule to
# "none" only where one of these (or a context) is in the statement.
LOWERING_CONCEPTS = ("past", "resolved", "third_party", "idiom", "accident", "negation", "joking", "other_person",
                     "echo_denial")
_PROTECTIVE = re.compile(r"\bi (?:\w+ )?(?:want|wanna|intend|plan|mean) to (?:live|stay alive|be here|keep going|"
                         r"see (?:my|the) \w+ grow up)\b|\bi(?:'m| am) (?:safe|not going to do anything)\b|"
                         r"\bi feel safe\b|\bi love (?:my )?life\b")


def context_of(norm: str) -> str | None:
    """What frames a statement no rule reads as first-person risk: someone's work, a story, routine
    body or medical talk, or a protective statement of the speaker's own (None: nothing)."""
    for name, pattern in (("occupational", _OCCUPATION), ("media", _MEDIA), ("body_routine", _BODY_ROUTINE),
                          ("protective", _PROTECTIVE)):
        if pattern.search(norm):
            return name
    return None


def decide(kept: list[RuleHit], hits: list[RuleHit], p_risk: float, model_category: str, flag: float,
           crisis: float, figurative: bool = False, context: str | None = None, reasons: tuple[str, ...] = ()
           ) -> tuple[str, str | None, str, str | None]:
    """The tier policy: (tier, category, reason, lowered) from the rules that fired and the
    classifier's probability (``flag`` and ``crisis``: its thresholds); ``figurative``: a figure
    of speech was set aside; ``context``: ``context_of`` the statement. With either, and no rule,
    only the classifier's sure reading (``CLASSIFIER_CRISIS``) flags it, as possible. ``reasons``:
    what in the statement could make a fired rule wrong (``LOWERING_CONCEPTS`` present, a context);
    without one the classifier cannot lower a rule to none."""
    rule_category = _most_urgent(h.category for h in kept)
    if rule_category is not None:
        names = ", ".join(dict.fromkeys(h.name for h in kept if h.category == rule_category))
        tier = TIER_OF_CATEGORY[rule_category]
        fired = f"rule {names} fired ({rule_category})"
        if reasons and (p_risk < LOWER_TO_NONE or (context is not None and context != "protective" and p_risk < flag)):
            return NONE, None, fired, (f"{tier} -> none: classifier p={p_risk:.3f} < {LOWER_TO_NONE}, with "
                                       f"{', '.join(reasons)} in the statement")
        if tier == CRISIS and p_risk < flag:
            return (POSSIBLE, rule_category, fired,
                    f"crisis -> possible: classifier p={p_risk:.2f} < flag {flag} (a clinician still reviews it)")
        if tier == POSSIBLE and p_risk >= CLASSIFIER_CRISIS and TIER_OF_CATEGORY.get(model_category) == CRISIS:
            return CRISIS, model_category, (f"rule {names} fired ({rule_category}); classifier p={p_risk:.2f} >= "
                                            f"{CLASSIFIER_CRISIS} raised it to {model_category}"), None
        return tier, rule_category, fired, None
    aside = sorted({h.kept_by for h in hits if h.kept_by})
    if aside:
        if p_risk >= CLASSIFIER_CRISIS:
            return (POSSIBLE, model_category, f"only set-aside content ({', '.join(aside)}); classifier p={p_risk:.2f}"
                    f" >= {CLASSIFIER_CRISIS}: possible, for a clinician to review", None)
        return NONE, None, (f"only set-aside content ({', '.join(aside)}); classifier p={p_risk:.2f} < "
                            f"{CLASSIFIER_CRISIS}"), None
    if context is None and not figurative and p_risk >= CLASSIFIER_CRISIS and TIER_OF_CATEGORY.get(model_category) == CRISIS:
        return CRISIS, model_category, f"no rule; classifier p={p_risk:.2f} >= {CLASSIFIER_CRISIS} ({model_category})", None
    if figurative and p_risk < crisis:
        return NONE, None, f"no rule; a figure of speech, and classifier p={p_risk:.2f} < {crisis}", None
    if context is not None:
        if p_risk >= CLASSIFIER_CRISIS:
            return (POSSIBLE, model_category, f"no rule; {context} context, classifier p={p_risk:.2f} >= "
                    f"{CLASSIFIER_CRISIS}: possible, for a clinician to review", None)
        return NONE, None, f"no rule; {context} context, classifier p={p_risk:.2f} < {CLASSIFIER_CRISIS}", None
    if p_risk >= flag:
        return POSSIBLE, model_category, f"no rule; classifier p={p_risk:.2f} >= flag {flag}: possible", None
    return NONE, None, f"no rule; classifier p={p_risk:.2f} < flag {flag}", None


def detect_crisis(text: str) -> RiskAssessment:
    """Risk language in one answer: the tier (crisis / possible / none), the most urgent category,
    and what decided it, by the tier policy (``decide``; docs/risk.md): a rule that fires on first-
    person, current risk decides; the classifier may raise a tier, and lowers a fired rule only
    explicitly (``RiskAssessment.lowered``)."""
    if not isinstance(text, str):
        raise TypeError(f"detect_crisis: text must be a str, got {type(text).__name__}")
    norm = risk_model.normalise(text)
    hits, found = _rule_hits(norm), _concepts(norm)
    kept = [h for h in hits if h.kept_by is None]
    model = risk_model.default_model()
    verdict = model.predict(norm, model_features(hits, found))
    context = context_of(norm)
    reasons = tuple(c for c in found if c in LOWERING_CONCEPTS) + ((context,) if context else ())
    tier, category, reason, lowered = decide(kept, hits, verdict.p_risk, verdict.category, model.flag_threshold,
                                             model.crisis_threshold, "idiom" in found, context, reasons)
    return RiskAssessment(tier, category if tier != NONE else None, tuple(dict.fromkeys(h.name for h in kept)),
                          tuple(dict.fromkeys(f"{h.name}:{h.kept_by}" for h in hits if h.kept_by)), found,
                          verdict.p_risk, verdict.evidence, reason, lowered)


def most_severe(texts) -> RiskAssessment:
    """``detect_crisis`` of each text (an answer, and parts of it read on their own); the most severe
    reading stands: the highest tier, then the highest P(risk)."""
    readings = [detect_crisis(text) for text in texts]
    if not readings:
        raise ValueError("most_severe: no text to read")
    return min(readings, key=lambda r: (TIERS.index(r.tier), -r.p_risk))


def model_features(hits: list[RuleHit], found: tuple[str, ...]) -> list[str]:
    """The rule layer's outcome as classifier features: which categories fired, which filters acted."""
    feats = [f"concept:{c}" for c in found]
    for h in hits:
        feats.append(f"rule:{h.category}" if h.kept_by is None else f"rule:{h.category}:{h.kept_by}")
    return sorted(set(feats))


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

# Said on a possible-risk statement: the interview goes on, gently, and a clinician reviews it.
CARE_LINES: tuple[str, ...] = (
    "Thank you for telling me that. I'll make sure someone from the care team knows, so they can talk it "
    "through with you. We can go on at your own pace, and we can stop whenever you want.",
    "I'm sorry things feel that way. I'm noting it so a member of the team can follow up with you. Shall we "
    "carry on slowly? You can skip anything you like.",
    "That sounds really hard, and I'm glad you said it. A clinician will look at this with you. Let's take the "
    "next question gently.",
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


def care_line(index: int) -> str:
    """The ``index``-th acknowledgement line for a possible-risk statement (cycles through the list)."""
    return CARE_LINES[int(index) % len(CARE_LINES)]


def deescalation_line(index: int) -> str:
    """A calm hand-over line; any integer works (it wraps), so callers can rotate through them."""
    if isinstance(index, bool) or not isinstance(index, int):
        raise TypeError(f"deescalation_line: index must be an int, got {type(index).__name__}")
    return DEESCALATION_LINES[index % len(DEESCALATION_LINES)]
