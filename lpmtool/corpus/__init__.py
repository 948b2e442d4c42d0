"""The corpus: formats and validation, durable storage, the rule-based gold annotator, the generator.

Public API (docs/CONTRACTS.md, "corpus"): `load_corpus`, `Corpus`, `Instruction`, `write_corpus`,
`lpmtool.corpus.store` (`atomic_write_text`, `AnnotatorLog`, `WriterLock`). The annotator
(`lpmtool.corpus.annotator`) and the generator (`lpmtool.corpus.generate`) read scene ground truth: they make
gold labels only, and models never import them.
"""

from lpmtool.corpus.corpus import (
    GOLD_FILE,
    INSTRUCTIONS_FILE,
    Corpus,
    Instruction,
    flat_tree,
    load_corpus,
    write_corpus,
)
from lpmtool.corpus.records import SPACES, AnnotatorRecord, GoldRecord, InstructionRecord
from lpmtool.corpus.store import AnnotatorLog, WriterLock, atomic_write_text, list_annotators

__all__ = ["GOLD_FILE", "INSTRUCTIONS_FILE", "SPACES", "AnnotatorLog", "AnnotatorRecord", "Corpus", "GoldRecord",
           "Instruction", "InstructionRecord", "WriterLock", "atomic_write_text", "flat_tree", "list_annotators",
           "load_corpus", "write_corpus"]
