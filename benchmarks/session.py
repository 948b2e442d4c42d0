"""A session that remembers its observation (`Pipeline.remember`), against one that does not, side by side.

The 100 corpus instructions scene by scene, as a shell session feeds them: per instruction, the same
`Grounder.ground` call on a grounder whose pipeline remembers (the library's default) and on one that does not
(`remember = False`), interleaved A/B so that a change in the machine's load hits both alike. Reported: the
median CPU time (`time.process_time`, what the work costs on a shared machine) and wall time of the first
instruction on a newly loaded scene and of the later ones, their ratio (the target: later ≤ 0.4× the first,
≤ 15 ms), and whether every status and constraint set is the same in both (the memory must not change them).

    .venv/bin/python benchmarks/session.py
    .venv/bin/python benchmarks/session.py --scenes scene01,scene05
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="all", help="comma-separated scene ids, or 'all'")
    args = parser.parse_args()

    from lpmtool.corpus import load_corpus
    from lpmtool.grounder import Grounder

    remembering = Grounder()
    forgetting = Grounder()
    forgetting.pipeline.remember = False
    instructions = [i for i in load_corpus().instructions if args.scenes == "all" or i.scene in args.scenes.split(",")]
    for g in (remembering, forgetting):  # warm-up: imports, lazy models (on another observation than the first)
        g.ground(instructions[-1].scene, instructions[-1].phrases)
    times: dict[str, dict[str, list[float]]] = {k: {"first_cpu": [], "later_cpu": [], "first_wall": [],
                                                    "later_wall": []} for k in ("remember", "forget")}
    different = []
    last_scene = None
    load = os.getloadavg()[0]
    for ins in instructions:
        if ins.scene != last_scene:  # a newly loaded scene: the observation is read outside the clock
            for g in (remembering, forgetting):
                g.observation(ins.scene)
            remembering.pipeline._session = None  # a new scene in the shell: nothing remembered yet
        when = "first" if ins.scene != last_scene else "later"
        last_scene = ins.scene
        out = {}
        for name, g in (("remember", remembering), ("forget", forgetting)):
            c0, w0 = time.process_time(), time.perf_counter()
            out[name] = g.ground(ins.scene, ins.phrases)
            times[name][f"{when}_cpu"].append(time.process_time() - c0)
            times[name][f"{when}_wall"].append(time.perf_counter() - w0)
        a, b = out["remember"], out["forget"]
        if (a.status, sorted(a.constraints)) != (b.status, sorted(b.constraints)):
            different.append(ins.id)
    print(f"{len(instructions)} instructions over {len({i.scene for i in instructions})} scenes; load average "
          f"{load:.1f} -> {os.getloadavg()[0]:.1f}")
    for name, t in times.items():
        med = {k: 1e3 * statistics.median(v) for k, v in t.items()}
        print(f"{name:9s} first on a new scene: {med['first_cpu']:.1f} ms CPU ({med['first_wall']:.1f} wall); "
              f"later: {med['later_cpu']:.1f} ms CPU ({med['later_wall']:.1f} wall); later/first "
              f"{med['later_cpu'] / med['first_cpu']:.2f} CPU ({med['later_wall'] / med['first_wall']:.2f} wall)")
    later = statistics.median(times["remember"]["later_cpu"]) / statistics.median(times["forget"]["later_cpu"])
    print(f"later instructions, remembering / not: {later:.2f} (CPU); different outcomes: {len(different)} "
          f"{different[:5]}")


if __name__ == "__main__":
    main()
