"""Per-instruction latency of `lpmtool shell`: the 100 corpus instructions fed on standard input.

One `lpmtool shell --json` process; before each scene's instructions a ``:scene ID`` line (its observation is
read then, once per scene, and not counted). Each instruction line is written, and the clock stops when its
answer (one JSON line) has been read back: the wall time a script waits per instruction, pipe included. The
target (issue 15) is a median of at most 60 ms over the instructions after the first. Also reported: the
session's own ``timings.shell_s`` (grounding plus formatting, inside the process) and its CPU time
``shell_cpu_s`` (what the work costs when the machine is shared: compare with the load average printed), the
process's start (until it has loaded the models and the first scene), and the first instruction.

    .venv/bin/python benchmarks/shell.py            # adaptive perception
    .venv/bin/python benchmarks/shell.py --complete # complete perception
    .venv/bin/python benchmarks/shell.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--complete", action="store_true", help="complete perception (T4, T5)")
    parser.add_argument("--models", type=Path, default=None, help="models folder (default: models/)")
    parser.add_argument("--json", type=Path, default=None, help="write the figures to this file")
    args = parser.parse_args()

    from lpmtool.corpus import load_corpus

    instructions = load_corpus().instructions
    command = [sys.executable, "-m", "lpmtool.cli", "shell", "--json"]
    if args.complete:
        command.append("--complete")
    if args.models:
        command += ["--models", str(args.models)]
    t_start = time.perf_counter()
    proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1,
                            env=os.environ | {"PYTHONUNBUFFERED": "1"})

    def ask(line: str) -> dict:
        proc.stdin.write(line + "\n")
        proc.stdin.flush()
        answer = proc.stdout.readline()
        if not answer:
            raise SystemExit(f"the shell ended early (exit {proc.wait()}) at {line!r}")
        return json.loads(answer)

    wall, inside, cpu, statuses, scene, startup_s = [], [], [], {}, None, None
    for ins in instructions:
        if ins.scene != scene:
            ask(f":scene {ins.scene}")
            scene = ins.scene
            if startup_s is None:
                startup_s = time.perf_counter() - t_start
        t0 = time.perf_counter()
        answer = ask(ins.text)
        wall.append(time.perf_counter() - t0)
        if "error" in answer:
            raise SystemExit(f"{ins.id}: {answer['error']}")
        inside.append(answer["timings"]["shell_s"])
        cpu.append(answer["timings"]["shell_cpu_s"])
        statuses[answer["status"]] = statuses.get(answer["status"], 0) + 1
    proc.stdin.close()
    code = proc.wait()

    figures = {
        "mode": "complete" if args.complete else "adaptive",
        "instructions": len(wall),
        "startup_s": startup_s,
        "first_instruction_s": wall[0],
        "median_after_first_ms": statistics.median(wall[1:]) * 1e3,
        "p90_after_first_ms": statistics.quantiles(wall[1:], n=10)[-1] * 1e3,
        "mean_after_first_ms": statistics.fmean(wall[1:]) * 1e3,
        "median_in_process_ms": statistics.median(inside[1:]) * 1e3,
        "median_cpu_ms": statistics.median(cpu[1:]) * 1e3,
        "load_average": os.getloadavg()[0],
        "statuses": statuses,
        "exit_code": code,
        "target_ms": 60.0,
    }
    figures["target_met"] = figures["median_after_first_ms"] <= figures["target_ms"]
    print(f"lpmtool shell ({figures['mode']}), {len(wall)} corpus instructions on stdin")
    print(f"  start (models + first scene)   {startup_s:.2f} s")
    print(f"  first instruction              {wall[0] * 1e3:.0f} ms")
    print(f"  after the first: median        {figures['median_after_first_ms']:.1f} ms   (target <= 60 ms: "
          f"{'met' if figures['target_met'] else 'missed'})")
    print(f"                   p90 / mean    {figures['p90_after_first_ms']:.1f} / "
          f"{figures['mean_after_first_ms']:.1f} ms")
    print(f"  in-process median (shell_s)    {figures['median_in_process_ms']:.1f} ms wall, "
          f"{figures['median_cpu_ms']:.1f} ms CPU (load average {figures['load_average']:.1f} on "
          f"{os.cpu_count()} cores)")
    print(f"  statuses                       {statuses}; exit code {code}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
