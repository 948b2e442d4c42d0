"""Symbol spaces: Γ^P (perceptual, LPM) and Γ^S (task, SG)."""

from lpmtool.symbols.perceptual import (
    CONDITIONAL_FAMILIES,
    DESCRIBING_FAMILIES,
    FAMILIES,
    Element,
    PerceptualSymbol,
    complete_configuration,
    conditional_symbols,
    families,
    independent_symbols,
    parse_symbol,
    parse_symbols,
    perceptual_space,
    selecting,
    symbol_names,
)
from lpmtool.symbols.task import TaskSymbol, constant_symbols, parse_task_symbol, region_places, task_space

__all__ = ["CONDITIONAL_FAMILIES", "DESCRIBING_FAMILIES", "FAMILIES", "Element", "PerceptualSymbol", "TaskSymbol", "complete_configuration",
           "conditional_symbols", "constant_symbols", "families", "independent_symbols", "parse_symbol", "parse_symbols",
           "parse_task_symbol", "perceptual_space", "region_places", "selecting", "symbol_names", "task_space"]
