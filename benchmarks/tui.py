"""Benchmark of the annotation TUI on a large corpus: time to open, keystroke-to-redraw time, memory.

Targets (issue 7): opening a 10,000-instruction corpus <= 2 s; a keystroke to its redrawn screen <= 50 ms median;
memory <= 300 MB for that corpus. The large corpus is synthesised from a source corpus (default: the project's
``corpus/`` if it is built, else the test fixture) by repeating its instructions with new ids, on the same
scenes; the scene objects come from the source corpus, so nothing is rendered (scene pictures are drawn in a
worker thread and are not part of these timings).

    .venv/bin/python benchmarks/tui.py [--n 10000] [--keys 120] [--source DIR] [--json]

Timings are wall-clock on a shared machine: indicative. "key" is measured from sending a key through Textual's
Pilot to the end of the screen update it caused (`pilot.press` then `pilot.pause`, which waits for the
refresh); this includes the harness's own message round trips, so it is an upper bound of what a terminal sees.
"key_cpu" is the process CPU time of the same span: what the key costs this process, whatever else the machine
runs (the wall time on a loaded 2-core machine is mostly waiting for a core).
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


def synthesise(source: Path, out: Path, n: int) -> None:
    """Write a corpus of `n` instructions that repeats `source`'s instructions with new ids."""
    src_inst = [json.loads(line) for line in (source / "instructions.jsonl").read_text().splitlines()]
    gold: dict[str, list[dict]] = {}
    for line in (source / "gold.jsonl").read_text().splitlines():
        rec = json.loads(line)
        gold.setdefault(rec["instruction"], []).append(rec)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "instructions.jsonl", "w") as fi, open(out / "gold.jsonl", "w") as fg:
        for k in range(n):
            base = src_inst[k % len(src_inst)]
            iid = f"{base['id']}-r{k // len(src_inst):04d}"
            fi.write(json.dumps({**base, "id": iid}) + "\n")
            for rec in gold[base["id"]]:
                fg.write(json.dumps({**rec, "instruction": iid}) + "\n")
    if (source / "scenes").is_dir():
        (out / "scenes").symlink_to((source / "scenes").resolve())


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


async def run(corpus: Path, n_keys: int, kwargs: dict) -> dict:
    from lpmtool.annotate import create_app

    t0 = time.perf_counter()
    app = create_app(corpus, "bench", **kwargs)
    async with app.run_test(size=(120, 36)) as pilot:
        await pilot.pause()
        opened = time.perf_counter() - t0
        assert app.session is not None, app.error
        mem_open = rss_mb()
        pattern = ["j", "j", "space", "k", "n", "j", "space", "z", "y", "p", "t", "j", "space", "t", "n", "r"]
        idle = []
        for _ in range(16):  # a key bound to nothing: what the harness itself costs per key
            c = time.process_time()
            await pilot.press("f12")
            await pilot.pause()
            idle.append(time.process_time() - c)
        times, cpu = [], []
        for i in range(n_keys):
            key = pattern[i % len(pattern)]
            t, c = time.perf_counter(), time.process_time()
            await pilot.press(key)
            await pilot.pause()
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        t = time.perf_counter()
        await pilot.press("f")  # filter over 10,000 instructions (not yet reviewed)
        await pilot.pause()
        filter_s = time.perf_counter() - t
        await pilot.press("q")
    return {"instructions": len(app.session.instructions), "open_s": opened,
            "key_median_ms": 1000 * statistics.median(times), "key_p90_ms": 1000 * sorted(times)[int(0.9 * len(times))],
            "key_cpu_median_ms": 1000 * statistics.median(cpu),
            "harness_cpu_median_ms": 1000 * statistics.median(idle), "keys": len(times),
            "open_session_s": app.timings.get("open_session_s"), "filter_s": filter_s, "rss_after_open_mb": mem_open, "rss_max_mb": rss_mb()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--keys", type=int, default=120)
    ap.add_argument("--source", type=Path, default=None)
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
        synthesise(source, corpus, args.n)
        import lpmtool.annotate  # noqa: F401  (imports are not the corpus's opening time)
        import lpmtool.corpus  # noqa: F401
        import lpmtool.world  # noqa: F401
        result = asyncio.run(run(corpus, args.keys, kwargs))
    result = {"source": str(source), **result}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:<20} {v:.3f}" if isinstance(v, float) else f"{k:<20} {v}")


if __name__ == "__main__":
    main()
