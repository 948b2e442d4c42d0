"""Corpus statistics: what ``lpmtool corpus stats`` prints (paper, Section 4: 100 unique instructions, 10 scenes,
56 words, 23 rules, root-level Γ^P counts 1 to 7)."""

from __future__ import annotations

from collections import Counter
from typing import Any

from lpmtool.corpus.corpus import Corpus
from lpmtool.language import default_grammar


def corpus_stats(corpus: Corpus) -> dict[str, Any]:
    """Counts per scene, words and rules used, root-count histogram and symbol frequencies (JSON-ready)."""
    g = default_grammar()
    all_rules = [str(p) for p in g.phrase_rules]
    rules: Counter = Counter()
    words: Counter = Counter()
    root_counts: Counter = Counter()
    per_scene: Counter = Counter()
    root_symbols: Counter = Counter()
    node_symbols: Counter = Counter()
    task_kinds: Counter = Counter()
    constraints = 0
    reviewed = Counter()
    for ins in corpus.instructions:
        per_scene[ins.scene] += 1
        rules.update(str(p) for p in ins.tree.productions() if not p.is_lexical())
        words.update(ins.tree.leaves())
        root_counts[len(ins.root_perceptual)] += 1
        root_symbols.update(ins.root_perceptual)
        for syms in ins.perceptual.values():
            node_symbols.update(syms)
        for syms in ins.task.values():
            task_kinds.update(s.split(":", 1)[0] for s in syms)
        constraints += len(ins.constraints)
        for space, names in ins.reviewed_by.items():
            if names:
                reviewed[space] += 1
    n = len(corpus.instructions)
    hist = {str(k): root_counts.get(k, 0) for k in range(1, max(root_counts, default=0) + 1)}
    return {
        "path": str(corpus.path),
        "instructions": n,
        "unique_instructions": len({i.text for i in corpus.instructions}),
        "scenes": len(per_scene),
        "per_scene": dict(sorted(per_scene.items())),
        "root_count_histogram": hist,
        "root_count_range": [min(root_counts, default=0), max(root_counts, default=0)],
        "mean_root_count": round(sum(k * v for k, v in root_counts.items()) / n, 3) if n else 0.0,
        "rules_used": len(rules),
        "rules_total": len(all_rules),
        "rules_unused": [r for r in all_rules if r not in rules],
        "rule_frequency": {r: rules[r] for r in all_rules if rules[r]},
        "words_used": len(words),
        "words_total": len(g.words),
        "words_unused": [w for w in g.words if w not in words],
        "word_frequency": dict(words.most_common()),
        "root_symbol_frequency": dict(root_symbols.most_common()),
        "node_symbol_frequency": dict(node_symbols.most_common()),
        "task_symbol_kinds": dict(task_kinds.most_common()),
        "constraints": constraints,
        "annotators": corpus.annotators,
        "reviewed": {"perceptual": reviewed["perceptual"], "task": reviewed["task"]},
    }


def format_stats(s: dict[str, Any]) -> str:
    """The text form of `corpus_stats`."""
    hist = "  ".join(f"{k}:{v}" for k, v in s["root_count_histogram"].items())
    scenes = "  ".join(f"{k}:{v}" for k, v in s["per_scene"].items())
    top = ", ".join(f"{k} {v}" for k, v in list(s["root_symbol_frequency"].items())[:10])
    lines = [
        f"corpus              {s['path']}",
        f"instructions        {s['instructions']} ({s['unique_instructions']} unique) over {s['scenes']} scenes",
        f"per scene           {scenes}",
        f"root Γ^P counts     {hist}  (range {s['root_count_range'][0]}-{s['root_count_range'][1]}, "
        f"mean {s['mean_root_count']})",
        f"grammar rules used  {s['rules_used']}/{s['rules_total']}"
        + (f"  unused: {'; '.join(s['rules_unused'])}" if s["rules_unused"] else ""),
        f"words used          {s['words_used']}/{s['words_total']}"
        + (f"  unused: {', '.join(s['words_unused'])}" if s["words_unused"] else ""),
        f"root symbols        {len(s['root_symbol_frequency'])} distinct; most frequent: {top}",
        f"task symbols        {', '.join(f'{k} {v}' for k, v in s['task_symbol_kinds'].items())}",
        f"constraints         {s['constraints']}",
        f"annotators          {', '.join(s['annotators']) or 'none'} (reviewed: perceptual "
        f"{s['reviewed']['perceptual']}, task {s['reviewed']['task']})",
    ]
    return "\n".join(lines)
