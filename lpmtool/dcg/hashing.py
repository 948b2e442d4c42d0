"""Stable 63-bit feature hashing and the hashed conjunction of two token sets.

Features are never materialised as strings per (phrase, candidate): a phrase contributes a short vector of token
hashes, a candidate a row of token hashes, and a conjunction feature is `mix(p, c)` computed with numpy for all
pairs at once. Python's `hash()` is salted per process, so tokens are hashed with blake2b (cached): the same
feature gets the same id in every process, which is what lets a saved model be loaded and scored elsewhere.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

import numpy as np

PAD = np.uint64(0)  # "no token" in padded token matrices; real hashes are never 0
_MASK = np.uint64((1 << 63) - 1)
_MUL = np.uint64(0x9E3779B97F4A7C15)
_ADD = np.uint64(0x632BE59BD9B4E019)
_SHIFT = np.uint64(29)
_ONE = np.uint64(1)
#: token string -> its hash: a pure function of an immutable string, so a module global; bounded (emptied when
#: it reaches `_CACHE_KEPT` strings: a long session's typed words cannot grow it without end)
_cache: dict[str, int] = {}
_CACHE_KEPT = 1 << 18


def token(s: str) -> int:
    """The stable hash of one token string (non-zero, < 2**63)."""
    h = _cache.get(s)
    if h is None:
        h = int.from_bytes(hashlib.blake2b(s.encode(), digest_size=8).digest(), "little") & ((1 << 63) - 1)
        h = h or 1
        if len(_cache) >= _CACHE_KEPT:
            _cache.clear()
        _cache[s] = h
    return h


def tokens(strings: Iterable[str]) -> np.ndarray:
    """Hashes of several token strings, as a uint64 array."""
    return np.fromiter((token(s) for s in strings), dtype=np.uint64)


def token_array(values: Iterable[str | None]) -> np.ndarray:
    """Hashes of a column of token strings, None as 0 (PAD), as a uint64 array: `token` with its cache
    lookup inlined (a symbol space hashes thousands of repeated values per world model)."""
    get = _cache.get
    return np.array([get(v) or (0 if v is None else token(v)) for v in values], dtype=np.uint64)


def mix(a: np.ndarray | int, b: np.ndarray | int) -> np.ndarray:
    """Hash of the conjunction of tokens `a` and `b` (broadcasting; uint64 wrap-around is intended)."""
    a = np.asarray(a, dtype=np.uint64)
    b = np.asarray(b, dtype=np.uint64)
    if a.ndim == 0 and b.ndim == 0:  # numpy scalar arithmetic warns on wrap-around, array arithmetic does not
        with np.errstate(over="ignore"):
            return _mix(a, b)
    return _mix(a, b)


def _mix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = (a * _MUL) ^ (b + _ADD)
    if out.ndim == 0:
        out = out * _MUL
        out = (out ^ (out >> _SHIFT)) & _MASK
        return np.maximum(out, _ONE)  # never 0 (PAD)
    # the same integer steps, in place on the one full-size array (scoring mixes a (P, U) table per call)
    out *= _MUL
    out ^= out >> _SHIFT
    out &= _MASK
    return np.maximum(out, _ONE, out=out)


def conjoin(phrase_tokens: np.ndarray, candidate_tokens: np.ndarray) -> np.ndarray:
    """(n, P*K) conjunction hashes of every phrase token with every candidate token (PAD stays PAD)."""
    n, k = candidate_tokens.shape
    pairs = mix(phrase_tokens[None, :, None], candidate_tokens[:, None, :])  # (n, P, K)
    pairs = np.where(candidate_tokens[:, None, :] == PAD, PAD, pairs)
    return pairs.reshape(n, -1)
