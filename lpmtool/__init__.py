"""lpmtool: language-guided adaptive perception for grounded manipulation instructions.

Pipeline: instruction -> parse tree (CFG of the paper's appendix) -> language-perception model (DCG over the
124 perceptual symbols) -> adaptive perception on an RGB-D observation -> world model -> symbol grounding
model (DCG over task symbols) -> planning constraints.
"""

__version__ = "0.1.0"

__all__ = ["Grounder", "GroundResult"]


def __getattr__(name: str):  # noqa: ANN202 - PEP 562: `lpmtool.Grounder` without importing the chain up front
    if name in ("Grounder", "GroundResult"):
        from lpmtool import grounder

        return getattr(grounder, name)
    raise AttributeError(f"module 'lpmtool' has no attribute {name!r}")
