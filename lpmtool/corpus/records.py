"""The corpus's three record types, one per JSONL file, with the structural checks of their JSON Schemas.

The schemas (``lpmtool/data/schema/*.schema.json``, copied to ``corpus/schema/`` by ``lpmtool corpus build``)
are the documentation and the reference; `from_json` re-implements their checks in plain Python because the
loader runs them on every line of every load (a 10,000-instruction corpus has 30,000 lines) and a generic
validator is ~50x slower. A test checks that the schemas and these checks agree. Every failure is a `BadInput`
that starts with ``file:line:``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from lpmtool.errors import BadInput

SPACES: tuple[str, ...] = ("perceptual", "task")
_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
_ADDRESS = re.compile(r"^/([0-9]+(/[0-9]+)*)?$")


def _fail(where: str, msg: str) -> BadInput:
    return BadInput(f"{where}: {msg}")


def _keys(obj: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict:
    if not isinstance(obj, dict):
        raise _fail(where, f"expected a JSON object, got {type(obj).__name__}")
    for k in required:
        if k not in obj:
            raise _fail(where, f"missing field {k!r}")
    extra = [k for k in obj if k not in required and k not in optional]
    if extra:
        raise _fail(where, f"unknown field {extra[0]!r} (allowed: {', '.join(required + optional)})")
    return obj


def _ident(obj: dict, key: str, where: str) -> str:
    v = obj[key]
    if not isinstance(v, str) or not _ID.match(v):
        raise _fail(where, f"{key} must be an id of letters, digits, '_', '-', '.', got {v!r}")
    return v


def _space(obj: dict, where: str) -> str:
    v = obj["space"]
    if v not in SPACES:
        raise _fail(where, f"space must be 'perceptual' or 'task', got {v!r}")
    return v


_GOOD_ADDRESSES: set[str] = set()


def check_nodes(nodes: Any, where: str) -> dict[str, list[str]]:
    """A node map's shape: address -> list of distinct non-empty strings (hot path: runs on every line)."""
    if not isinstance(nodes, dict):
        raise _fail(where, f"nodes must be an object of address -> [symbols], got {type(nodes).__name__}")
    for addr, syms in nodes.items():
        if addr not in _GOOD_ADDRESSES:
            if not _ADDRESS.match(addr):
                raise _fail(where, f"nodes: bad node address {addr!r} (addresses look like '/', '/0', '/0/2')")
            _GOOD_ADDRESSES.add(addr)
        if type(syms) is not list:
            raise _fail(where, f"nodes[{addr!r}]: expected a list of symbol names")
        for sym in syms:
            if type(sym) is not str or not sym:
                raise _fail(where, f"nodes[{addr!r}]: expected a list of symbol names")
        if len(syms) > 1 and len(set(syms)) != len(syms):
            dup = next(x for x in syms if syms.count(x) > 1)
            raise _fail(where, f"nodes[{addr!r}]: symbol {dup!r} listed twice")
    return nodes


class RootGroundings:
    """The root's annotations of an instruction that carries per-node maps ``perceptual`` and ``task`` (a corpus
    instruction and a generated one alike)."""

    perceptual: dict[str, list[str]]
    task: dict[str, list[str]]

    @property
    def root_perceptual(self) -> list[str]:
        """The perception configuration: the root's Γ^P symbols."""
        return list(self.perceptual.get("/", []))

    @property
    def constraints(self) -> list[str]:
        """The root's planning constraints (what grounding accuracy compares)."""
        return [s for s in self.task.get("/", []) if s.startswith("constraint:")]


@dataclass(frozen=True)
class InstructionRecord:
    """A line of ``instructions.jsonl``."""

    id: str
    scene: str
    text: str
    tree: str
    template: str | None = None

    @classmethod
    def from_json(cls, obj: Any, where: str) -> InstructionRecord:
        _keys(obj, where, ("id", "scene", "text", "tree"), ("template",))
        text, tree = obj["text"], obj["tree"]
        if not isinstance(text, str) or not text.strip():
            raise _fail(where, "text must be a non-empty string")
        if not isinstance(tree, str) or not tree.startswith("(S ") or not tree.endswith(")"):
            raise _fail(where, f"tree must be a bracketed parse '(S ...)', got {str(tree)[:40]!r}")
        template = obj.get("template")
        if template is not None and not isinstance(template, str):
            raise _fail(where, "template must be a string")
        return cls(_ident(obj, "id", where), _ident(obj, "scene", where), text, tree, template)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "scene": self.scene, "text": self.text, "tree": self.tree}
        if self.template is not None:
            out["template"] = self.template
        return out


@dataclass(frozen=True)
class GoldRecord:
    """A line of ``gold.jsonl``: the node map of one instruction in one space."""

    instruction: str
    space: str
    nodes: dict[str, list[str]] = field(default_factory=dict)

    @classmethod
    def from_json(cls, obj: Any, where: str) -> GoldRecord:
        _keys(obj, where, ("instruction", "space", "nodes"))
        return cls(_ident(obj, "instruction", where), _space(obj, where), check_nodes(obj["nodes"], where))

    def to_json(self) -> dict[str, Any]:
        return {"instruction": self.instruction, "space": self.space, "nodes": self.nodes}


@dataclass(frozen=True)
class AnnotatorRecord:
    """A line of ``annotators/<name>.jsonl``: an annotator's full node map for one (instruction, space)."""

    instruction: str
    space: str
    nodes: dict[str, list[str]]
    reviewed: bool
    updated: str

    @classmethod
    def from_json(cls, obj: Any, where: str) -> AnnotatorRecord:
        _keys(obj, where, ("instruction", "space", "nodes", "reviewed", "updated"))
        if not isinstance(obj["reviewed"], bool):
            raise _fail(where, f"reviewed must be true or false, got {obj['reviewed']!r}")
        if not isinstance(obj["updated"], str) or len(obj["updated"]) < 10:
            raise _fail(where, f"updated must be an ISO time, got {obj['updated']!r}")
        return cls(_ident(obj, "instruction", where), _space(obj, where), check_nodes(obj["nodes"], where),
                   obj["reviewed"], obj["updated"])

    def check_shape(self, where: str = "annotator record") -> None:
        AnnotatorRecord.from_json(self.to_json(), where)

    def to_json(self) -> dict[str, Any]:
        return {"instruction": self.instruction, "space": self.space, "nodes": self.nodes,
                "reviewed": self.reviewed, "updated": self.updated}
