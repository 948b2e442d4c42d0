"""Peak memory and CPU time of a command summed over its process tree (the command and every worker it starts).

Every 0.5 s the RSS and the proportional set size (PSS: a page shared by k processes counts 1/k in each, so
the sum does not count shared libraries twice) of the process and all its descendants are summed; the peaks,
the main process's own peak and a per-sample trace (`--trace FILE`, JSON lines) are reported. CPU time, two ways:
each process's last sampled user + system time summed over every process seen (a process loses at most its
last 0.5 s), and the command's exit status (its own CPU and its reaped children's); with the load average at
the start and the end, since on a shared machine the wall time says little alone. The command's output goes to
`--log` (default: discarded).

    .venv/bin/python benchmarks/eval_memory.py -- .venv/bin/lpmtool eval
    .venv/bin/python benchmarks/eval_memory.py --log eval.log --trace mem.json -- .venv/bin/lpmtool train
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time

import psutil


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", default=None, help="file for the command's stdout and stderr")
    parser.add_argument("--trace", default=None, help="write (s, processes, RSS MB, PSS MB, main MB) samples")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="the command, after --")
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the command to measure after --")
    out = open(args.log, "w") if args.log else subprocess.DEVNULL  # noqa: SIM115 - closed below
    started = time.time()
    load_started = os.getloadavg()[0]
    child = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT)
    proc = psutil.Process(child.pid)
    peak = {"rss": 0, "pss": 0, "main": 0}
    samples = []
    cpu: dict[int, float] = {}  # pid -> last sampled user + system seconds
    usage = None
    while True:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)  # (not poll(): its exit status carries its CPU)
        if pid:
            child.returncode = os.waitstatus_to_exitcode(status)
            break
        try:
            procs = [proc, *proc.children(recursive=True)]
        except psutil.Error:
            break
        rss = pss = 0
        for q in procs:
            try:
                m = q.memory_full_info()
            except psutil.Error:
                continue
            rss += m.rss
            pss += getattr(m, "pss", m.rss)
            try:
                t = q.cpu_times()
                cpu[q.pid] = t.user + t.system
            except psutil.Error:
                pass
        try:
            main_rss = proc.memory_info().rss
        except psutil.Error:
            main_rss = 0
        peak = {"rss": max(peak["rss"], rss), "pss": max(peak["pss"], pss), "main": max(peak["main"], main_rss)}
        samples.append((round(time.time() - started, 1), len(procs), rss >> 20, pss >> 20, main_rss >> 20))
        time.sleep(0.5)
    # the command's own CPU and that of the children it reaped, from its exit status (workers it never waited
    # for are missing there, and counted in the sampled sum)
    rusage_cpu = usage.ru_utime + usage.ru_stime if usage is not None else float("nan")
    if args.log:
        out.close()
    if args.trace:
        with open(args.trace, "w") as f:
            f.writelines(json.dumps(s) + "\n" for s in samples)
    print(json.dumps({"exit_code": child.returncode, "wall_s": round(time.time() - started, 1),
                      "cpu_s_sampled": round(sum(cpu.values()), 1), "cpu_s_rusage": round(rusage_cpu, 1),
                      "processes": len(cpu),
                      "load_average": [round(load_started, 2), round(os.getloadavg()[0], 2)],
                      "peak_rss_sum_MB": peak["rss"] >> 20, "peak_pss_sum_MB": peak["pss"] >> 20,
                      "peak_main_rss_MB": peak["main"] >> 20}))


if __name__ == "__main__":
    main()
