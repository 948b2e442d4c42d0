"""lpmtool: language-guided adaptive perception for grounded manipulation instructions.

Pipeline: instruction -> parse tree (CFG of the paper's appendix) -> language-perception model (DCG over the
124 perceptual symbols) -> adaptive perception on an RGB-D observation -> world model -> symbol grounding
model (DCG over task symbols) -> planning constraints.
"""

__version__ = "0.1.0"
