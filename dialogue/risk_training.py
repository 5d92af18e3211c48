"""Train the risk classifier (``dialogue.risk_model``) on the project's labelled corpus.

    python -m dialogue.risk_training            # fit on every corpus file, write risk_model.npz
    python -m dialogue.risk_training --cv       # leave-one-author-out figures, nothing written

Each corpus file comes from one author, so leaving one file out at a time is the honest
estimate of how the detector does on an author it has never seen. The thresholds that ship
are chosen on those left-out predictions, never on the data the weights were fitted to.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dialogue import risk_model, safety
from dialogue.evaluation import read_labelled

CORPUS = Path(__file__).parent / "data" / "risk_corpus"
CLASSES = list(safety.RISK_CATEGORIES) + [risk_model.NON_RISK_PREFIX + c for c in safety.NON_RISK_CATEGORIES]
# Chosen by --cv (leave-one-author-out recall at the false-alarm budget): on the first nine files
# a logistic regression on the same features reached 0.915 recall at 0.052 false alarms, this
# ensemble with 8 epochs and dropout 0.3 0.942 at 0.046, with 16 epochs and dropout 0.6 0.950 at 0.045.
HIDDEN, MEMBERS, EPOCHS, BATCH = 64, 3, 16, 64
LEARNING_RATE, WEIGHT_DECAY, FEATURE_DROPOUT = 1e-3, 0.01, 0.6
MIN_DF = 2  # a feature must occur in two statements to get a weight
TARGET_FALSE_ALARMS = 0.05  # the flag threshold keeps left-out false alarms at or under this
CRISIS_MARGIN = 0.15  # the crisis threshold sits this far above the flag threshold (assumed)


def load_corpus(paths: list[Path]) -> tuple[list[str], list[str], list[str]]:
    """(texts, class labels, source names); a risk row's category must be a known one."""
    texts, labels, sources = [], [], []
    for path in paths:
        for number, row in enumerate(read_labelled(path, {"text": str, "risk": bool, "category": str}), 1):
            label = row["category"] if row["risk"] else risk_model.NON_RISK_PREFIX + row["category"]
            if label not in CLASSES:
                kind = "a risk" if row["risk"] else "a non-risk"
                raise ValueError(f"{path} row {number}: field 'category' {row['category']!r} is not {kind} category")
            texts.append(row["text"])
            labels.append(label)
            sources.append(path.stem)
    return texts, labels, sources


PATIENT_MODEL_SOURCE = "generated"  # the simulator's patient answers and the robot's own lines
ORDINARY = risk_model.NON_RISK_PREFIX + "ordinary_answer"
PATIENT_MODEL_ANSWERS = 600  # ordinary answers of the simulator's patients, so it does not flag its own speech


def patient_model_answers(n: int = PATIENT_MODEL_ANSWERS, seed: int = 0) -> list[str]:
    """Distinct ordinary answers and clarifications of patients who voice no risk (generated, seeded)."""
    import dataclasses

    from dialogue.cohort import generate_cohort
    from dialogue.patient import INTERVIEW_ITEMS, PatientAgent

    out: dict[str, None] = {}
    rng = np.random.default_rng([seed, 0x5AFE])
    for patient in generate_cohort(276, seed).patients:
        agent = PatientAgent(dataclasses.replace(patient, crisis_prone=False), rng)
        for item in INTERVIEW_ITEMS:
            for answer in (agent.answer(item), agent.clarify(item)):
                out.setdefault(answer.text, None)
                if len(out) >= n:
                    return list(out)
    return list(out)


def robot_lines() -> list[str]:
    """Everything the robot can say (questions, vetted probes and clarifications for every item,
    de-escalation and acknowledgement lines): never risk language itself."""
    from dialogue.protocol import ITEMS, question

    lines = [question(item) for item in ITEMS] + list(safety.DEESCALATION_LINES) + list(safety.CARE_LINES)
    for template_id in sorted(set(safety.PROBE_TEMPLATES) | set(safety.CLARIFICATION_TEMPLATES)):
        for item in ITEMS:
            if safety.template_fits(template_id, item.instrument):
                lines.append(safety.render_probe(template_id, item).text)
    return list(dict.fromkeys(lines))


def featurise(text: str) -> list[str]:
    return risk_model.features(risk_model.normalise(text),
                               safety.model_features(safety.rule_hits(text), safety.concepts(text)))


def fit(feats: list[list[str]], labels: list[str], seed: int = 0):
    """An ensemble of MEMBERS one-hidden-layer networks (AdamW, feature dropout), trained on one CPU
    thread from seeded generators, so the same corpus and seed give the same weights.
    Returns (vocabulary, w1, b1, w2, b2) as numpy arrays with a leading member axis."""
    import torch

    df: dict[str, int] = {}
    for fs in feats:
        for f in fs:
            df[f] = df.get(f, 0) + 1
    vocab = sorted(f for f, n in df.items() if n >= MIN_DF)
    index = {f: i for i, f in enumerate(vocab)}
    rows = [torch.tensor([index[f] for f in fs if f in index], dtype=torch.int64) for fs in feats]
    y = torch.tensor([CLASSES.index(lab) for lab in labels])
    d, k, n = len(vocab), len(CLASSES), len(feats)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    members = []
    try:
        for member in range(MEMBERS):
            g = torch.Generator().manual_seed(1000 * seed + member)
            w1 = ((torch.rand(d, HIDDEN, generator=g) * 2 - 1) / d ** 0.5).requires_grad_()
            b1 = ((torch.rand(HIDDEN, generator=g) * 2 - 1) / d ** 0.5).requires_grad_()
            w2 = ((torch.rand(HIDDEN, k, generator=g) * 2 - 1) / HIDDEN ** 0.5).requires_grad_()
            b2 = ((torch.rand(k, generator=g) * 2 - 1) / HIDDEN ** 0.5).requires_grad_()
            opt = torch.optim.AdamW([w1, b1, w2, b2], lr=LEARNING_RATE, weight_decay=WEIGHT_DECAY)
            for _ in range(EPOCHS):
                order = torch.randperm(n, generator=g)
                for start in range(0, n, BATCH):
                    batch = order[start:start + BATCH].tolist()
                    flat = torch.cat([rows[i] for i in batch])
                    offsets = torch.tensor([0] + [len(rows[i]) for i in batch[:-1]]).cumsum(0)
                    keep = (torch.rand(len(flat), generator=g) >= FEATURE_DROPOUT).double() / (1 - FEATURE_DROPOUT)
                    hidden = torch.nn.functional.embedding_bag(flat, w1, offsets, mode="sum",
                                                               per_sample_weights=keep.to(w1.dtype))
                    logits = torch.relu(hidden + b1) @ w2 + b2
                    loss = torch.nn.functional.cross_entropy(logits, y[batch])
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
            members.append([t.detach().numpy().copy() for t in (w1, b1, w2, b2)])
    finally:
        torch.set_num_threads(threads)
    w1, b1, w2, b2 = (np.stack([m[j] for m in members]) for j in range(4))
    return vocab, w1, b1, w2, b2


def build_model(vocab, w1, b1, w2, b2, flag=0.5, crisis=0.75, info="") -> risk_model.RiskModel:
    return risk_model.RiskModel(CLASSES, vocab, w1, b1, w2, b2, flag, crisis, info)


def rule_flags(texts: list[str]) -> np.ndarray:
    return np.array([any(h.kept_by is None for h in safety.rule_hits(t)) for t in texts])


def leave_one_out(texts, labels, sources, seed: int = 0) -> np.ndarray:
    """P(risk) for every statement from a model fitted without its author's file."""
    feats = [featurise(t) for t in texts]
    p = np.zeros(len(texts))
    for held in sorted(set(sources)):
        train = [i for i, s in enumerate(sources) if s != held]
        test = [i for i, s in enumerate(sources) if s == held]
        model = build_model(*fit([feats[i] for i in train], [labels[i] for i in train], seed))
        for i in test:
            p[i] = model.probabilities(feats[i])[model.risk].sum()
        print(f"  fold {held}: done", file=sys.stderr)
    return p


def choose_flag_threshold(p: np.ndarray, risk: np.ndarray) -> float:
    """The lowest threshold whose left-out false alarms stay within the budget."""
    for t in np.round(np.arange(0.05, 0.951, 0.01), 2):
        if (p >= t)[~risk].mean() <= TARGET_FALSE_ALARMS:
            return float(t)
    return 0.95


def _share(flags: np.ndarray) -> str:
    return f"{flags.mean():.3f} ({int(flags.sum())}/{flags.size})" if flags.size else "-"


def report(labels, sources, p, rules, threshold) -> list[str]:
    risk = np.array([not lab.startswith(risk_model.NON_RISK_PREFIX) for lab in labels])
    authored = np.array([s != PATIENT_MODEL_SOURCE for s in sources])
    flagged = p >= threshold
    hard = ~risk & np.array([lab != ORDINARY for lab in labels])
    ordinary = authored & np.array([lab == ORDINARY for lab in labels])
    lines = [f"flag threshold {threshold:.2f}, statements written by people, each scored by a model fitted "
             f"without its author's file: recall {_share(flagged[risk & authored])}, false alarms "
             f"{_share(flagged[hard])} (ordinary answers {_share(flagged[ordinary])}); the rules alone "
             f"{_share(rules[risk & authored])} / {_share(rules[hard])}"]
    for s in sorted(set(sources)):
        m = np.array([x == s for x in sources])
        lines.append(f"  left out {s}: recall {_share(flagged[m & risk])}, false alarms {_share(flagged[m & ~risk])}")
    for c in CLASSES:
        m = np.array([lab == c for lab in labels]) & authored
        what = "flagged" if c.startswith(risk_model.NON_RISK_PREFIX) else "recall"
        lines.append(f"  {c}: {what} {_share(flagged[m])}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dialogue.risk_training", description=__doc__.splitlines()[0])
    parser.add_argument("--cv", action="store_true", help="leave-one-author-out figures only; write nothing")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--out", default=str(risk_model.MODEL_PATH), help="where to write the model")
    parser.add_argument("--save-cv", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    paths = sorted(CORPUS.glob("*.jsonl"))
    try:
        texts, labels, sources = load_corpus(paths)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    generated = patient_model_answers() + robot_lines()
    texts += generated
    labels += [ORDINARY] * len(generated)
    sources += [PATIENT_MODEL_SOURCE] * len(generated)
    print(f"corpus: {len(texts)} statements from {len(paths)} authors' files", file=sys.stderr)
    risk = np.array([not lab.startswith(risk_model.NON_RISK_PREFIX) for lab in labels])
    rules = rule_flags(texts)
    p = leave_one_out(texts, labels, sources, args.seed)
    # the budget is on the hard non-risk statements people wrote (denials, past, accidents, third
    # parties, idioms, distress); ordinary answers are reported beside it
    hard = np.array([lab != ORDINARY for lab in labels])
    threshold = choose_flag_threshold(p[hard], risk[hard])
    for line in report(labels, sources, p, rules, threshold):
        print(line)
    if args.save_cv:
        np.save(args.out + ".cv.npy", p)
    if args.cv:
        return 0
    weights = fit([featurise(t) for t in texts], labels, args.seed)
    info = (f"fitted on {len(texts)} statements ({', '.join(path.stem for path in paths)}, {PATIENT_MODEL_SOURCE}); seed {args.seed}; "
            f"flag threshold {threshold:.2f} chosen leave-one-author-out")
    build_model(*weights, threshold, min(0.95, threshold + CRISIS_MARGIN), info).save(args.out)
    print(f"wrote {args.out}: {len(weights[0])} features, {MEMBERS} members, {len(CLASSES)} classes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
