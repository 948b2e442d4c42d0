"""Benchmark of the annotation TUI on a large corpus: time to open, keystroke-to-redraw time, memory.

Targets (issue 7): opening a 10,000-instruction corpus <= 2 s; a keystroke to its redrawn screen <= 50 ms median;
memory <= 300 MB for that corpus. The large corpus is synthesised from a source corpus (default: the project's
``corpus/`` if it is built, else the test fixture) by repeating its instructions with new ids, on the same
scenes; the scene objects come from the source corpus, so nothing is rendered (scene pictures are drawn in a
worker thread and are not part of these timings).

    .venv/bin/python benchmarks/tui.py [--n 10000] [--keys 120] [--source DIR] [--distinct] [--json]

Timings are wall-clock on a shared machine: indicative. "key" is measured from sending a key through Textual's
Pilot to the end of the screen update it caused (`pilot.press` then `pilot.pause`, which waits for the
refresh); this includes the harness's own message round trips, so it is an upper bound of what a terminal sees.
"key_cpu" is the process CPU time of the same span: what the key costs this process, whatever else the machine
runs (the wall time on a loaded 2-core machine is mostly waiting for a core).

The Pilot span is not what a person waits for: `pilot.pause` returns only after a 20 ms sleep during which the
process used under 1 ms of CPU (`textual._wait.wait_for_idle`), so it adds one to several idle 20 ms slices to
every key. "key_to_paint" is measured from the same start to the end of the last screen update written in the
span (the app's `_display`, wrapped here to also build the terminal bytes a real terminal would be sent, which
the headless driver skips), so it includes the up to 1/60 s Textual waits to batch refreshes; "first_paint"
ends at the first update. "open_s" and "open_cpu_s" run from creating the app to the Pilot's first idle moment,
so they include rendering the first scene's picture (a worker thread, after the first paint, ~0.3 s CPU);
"open_to_first_paint_s" ends at the first screen that shows the opened corpus. Scene pictures are rendered in a worker thread the first time a scene is shown; their
CPU counts in "key_cpu" of the key that triggers them, and their paint may land inside a later key's span.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "annotate_corpus"


#: word classes whose members the grammar accepts in the same places (``--distinct`` swaps them)
SWAPS = (("red", "green", "blue", "white", "yellow", "orange"),
         ("leftmost", "rightmost", "farthest", "closest", "nearest", "smallest", "biggest", "largest"))


def vary(record: dict, k: int) -> dict:
    """A variant of an instruction: its colour and superlative words rotated by the digits of `k`, in its text
    and its tree alike (so the tree stays the parse of the text and the node addresses stay the same)."""
    words = record["text"].split()
    digit = k
    for i, w in enumerate(words):
        for group in SWAPS:
            if w in group:
                words[i] = group[(group.index(w) + digit) % len(group)]
                digit //= len(group)
    tree, pos = record["tree"], 0
    for old, new in zip(record["text"].split(), words, strict=True):
        at = tree.index(f" {old})", pos)
        tree = tree[:at] + f" {new})" + tree[at + len(old) + 2:]
        pos = at + len(new) + 2
    return {**record, "text": " ".join(words), "tree": tree}


def synthesise(source: Path, out: Path, n: int, distinct: bool = False) -> int:
    """Write a corpus of `n` instructions that repeats `source`'s instructions with new ids (with `distinct`,
    varied as many ways as `vary` allows); returns how many distinct trees it holds."""
    src_inst = [json.loads(line) for line in (source / "instructions.jsonl").read_text().splitlines()]
    gold: dict[str, list[dict]] = {}
    for line in (source / "gold.jsonl").read_text().splitlines():
        rec = json.loads(line)
        gold.setdefault(rec["instruction"], []).append(rec)
    out.mkdir(parents=True, exist_ok=True)
    trees: set[str] = set()
    with open(out / "instructions.jsonl", "w") as fi, open(out / "gold.jsonl", "w") as fg:
        for k in range(n):
            base = src_inst[k % len(src_inst)]
            iid = f"{base['id']}-r{k // len(src_inst):04d}"
            rec = vary(base, k // len(src_inst)) if distinct else base
            trees.add(rec["tree"])
            fi.write(json.dumps({**rec, "id": iid}) + "\n")
            for rec in gold[base["id"]]:
                fg.write(json.dumps({**rec, "instruction": iid}) + "\n")
    if (source / "scenes").is_dir():
        (out / "scenes").symlink_to((source / "scenes").resolve())
    return len(trees)


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


PATTERN = ["j", "j", "space", "k", "n", "j", "space", "z", "y", "p", "t", "j", "space", "t", "n", "r"]


def record_paints(app) -> tuple[list[float], dict[str, float]]:
    """Wrap the app's display step: build the bytes a terminal would get, then note the time of each update
    (and, in the dict, of the first update that shows an open session)."""
    from textual._compositor import CompositorUpdate

    paints: list[float] = []
    marks: dict[str, float] = {}
    display = app._display

    def timed_display(screen, renderable) -> None:
        if isinstance(renderable, CompositorUpdate):
            renderable.render_segments(app.console)
        display(screen, renderable)
        if renderable is not None:
            paints.append(time.perf_counter())
            if app.session is not None and app.current is not None:
                marks.setdefault("opened", paints[-1])

    app._display = timed_display
    return paints, marks


def ms_median(values: list[float]) -> float | None:
    return 1000 * statistics.median(values) if values else None


async def run(corpus: Path, n_keys: int, kwargs: dict) -> dict:
    from lpmtool.annotate import create_app

    t0, c0 = time.perf_counter(), time.process_time()
    app = create_app(corpus, "bench", **kwargs)
    paints, marks = record_paints(app)
    async with app.run_test(size=(120, 36)) as pilot:
        await pilot.pause()
        opened, opened_cpu = time.perf_counter() - t0, time.process_time() - c0
        open_paint = marks["opened"] - t0 if "opened" in marks else None
        assert app.session is not None, app.error
        mem_open = rss_mb()
        pattern = PATTERN
        idle = []
        for _ in range(16):  # a key bound to nothing: what the harness itself costs per key
            c = time.process_time()
            await pilot.press("f12")
            await pilot.pause()
            idle.append(time.process_time() - c)
        times, cpu, to_paint, first_paint = [], [], [], []
        per_key: dict[str, list[float]] = {}
        for i in range(n_keys):
            key = pattern[i % len(pattern)]
            t, c = time.perf_counter(), time.process_time()
            del paints[:]
            await pilot.press(key)
            await pilot.pause()
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
            per_key.setdefault(key, []).append(cpu[-1])
            if paints:
                to_paint.append(paints[-1] - t)
                first_paint.append(paints[0] - t)
        t = time.perf_counter()
        await pilot.press("f")  # filter over 10,000 instructions (not yet reviewed)
        await pilot.pause()
        filter_s = time.perf_counter() - t
        await pilot.press("q")
    return {"instructions": len(app.session.instructions), "open_s": opened, "open_cpu_s": opened_cpu,
            "open_to_first_paint_s": open_paint, "open_session_s": app.timings.get("open_session_s"),
            "key_median_ms": 1000 * statistics.median(times), "key_p90_ms": 1000 * sorted(times)[int(0.9 * len(times))],
            "key_to_paint_median_ms": ms_median(to_paint), "first_paint_median_ms": ms_median(first_paint),
            "key_to_paint_p90_ms": 1000 * sorted(to_paint)[int(0.9 * len(to_paint))] if to_paint else None,
            "key_cpu_median_ms": 1000 * statistics.median(cpu),
            "harness_cpu_median_ms": 1000 * statistics.median(idle), "keys": len(times), "painted_keys": len(to_paint),
            "cpu_ms_by_key": {k: round(ms_median(v), 1) for k, v in sorted(per_key.items())},
            "filter_s": filter_s, "rss_after_open_mb": mem_open, "rss_max_mb": rss_mb()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--keys", type=int, default=120)
    ap.add_argument("--source", type=Path, default=None)
    ap.add_argument("--distinct", action="store_true",
                    help="vary colour and superlative words so that most instructions have their own tree "
                         "(the default repeats the source's trees, which the parse cache shares)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    source = args.source or (ROOT / "corpus" if (ROOT / "corpus" / "instructions.jsonl").exists() else FIXTURE)
    sys.path.insert(0, str(ROOT / "tests"))
    kwargs: dict = {}
    if (source / "objects.json").exists():
        from lpmtool.annotate_core.scene import StaticScenes

        scenes = StaticScenes.from_json(source / "objects.json")
        kwargs = {"scenes": scenes, "scene_objects": scenes.scene_objects}
    with tempfile.TemporaryDirectory() as tmp:
        corpus = Path(tmp) / "large"
        distinct_trees = synthesise(source, corpus, args.n, args.distinct)
        import lpmtool.annotate  # noqa: F401  (imports are not the corpus's opening time)
        import lpmtool.corpus  # noqa: F401
        import lpmtool.world  # noqa: F401
        result = asyncio.run(run(corpus, args.keys, kwargs))
    result = {"source": str(source), "distinct_trees": distinct_trees, **result}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:<20} {v:.3f}" if isinstance(v, float) else f"{k:<20} {v}")


if __name__ == "__main__":
    main()
