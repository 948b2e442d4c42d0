"""Benchmark: perception on the clutter benchmark piles (issue 25), per pile and in total.

Each pile (default: the 30 benchmark piles ``pile90000..pile90029`` of `lpmtool.world.clutter_sets.BENCH_SEEDS`,
never trained on) is perceived in complete mode once (scored), then `--repeats` more times (timed; the median of
`WorldModel.timings["total_s"]`, segmentation included, is the pile's complete-perception time). One process,
sequential, label model loaded first. Reported per pile and in total:

- segmentation: found / merged / split / spurious / fragments (`lpmtool.evaluation.matching`);
- colour, geometry, label accuracy over the matched candidates;
- pose: translation (mm) and rotation (deg, symmetry-aware) median and p90, ADD-S p90 (`evaluation.pose`);
- BOP average recall over MSSD and MSPD at BOP's thresholds (`evaluation.bop`; every visible true object counts,
  a missed one as wrong);
- complete perception time per pile (ms) and, for the 20-object piles, its median against the 300 ms target;
- segmentation alone without and with the separation of touching objects (`perception.separation`), the two
  alternating, the median of each.

    .venv/bin/python benchmarks/clutter.py [--scenes pile90000,...] [--limit N] [--repeats 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys


def _fmt(v, spec=".3f") -> str:
    return "-" if v is None else format(v, spec)


def print_report(out: dict) -> None:
    print(f"{'pile':10} {'obj':>3} {'found':>7} {'mrg':>3} {'spl':>3} {'spur':>4} {'col':>5} {'geo':>5} "
          f"{'lab':>5} {'t p90':>6} {'r p90':>6} {'AR':>5} {'ms':>6}")
    for r in out["piles"]:
        print(f"{r['scene']:10} {r['objects']:3d} {r['found']:3d}/{r['visible']:<3d} {r['merged']:3d} "
              f"{r['split']:3d} {r['spurious']:4d} {_fmt(r['color'])} {_fmt(r['geometry'])} {_fmt(r['label'])} "
              f"{_fmt(r['translation_mm']['p90'], '6.1f')} {_fmt(r['rotation_deg']['p90'], '6.1f')} "
              f"{_fmt(r['bop']['ar'], '.3f')} {r['complete_ms']:6.0f}")
    s = out["summary"]
    rates = s["rates"]
    p = s["pose"]
    print(f"total: {s['piles']} piles, {s['objects']} objects; found {s['found']}/{s['visible']} "
          f"({rates['found']:.1%}), merged {s['merged']} ({rates['merged']:.1%}), split {s['split']} "
          f"({rates['split']:.1%}), spurious {s['spurious']}/{s['candidates']} candidates, fragments {s['fragments']} "
          "(candidates beyond the first matched to one object)")
    print(f"colour {_fmt(s['color'])}  geometry {_fmt(s['geometry'])}  label {_fmt(s['label'])}")
    print(f"pose: translation median {_fmt(p['translation_mm']['median'], '.2f')} mm p90 "
          f"{_fmt(p['translation_mm']['p90'], '.1f')} mm; rotation median {_fmt(p['rotation_deg']['median'], '.2f')}"
          f" deg p90 {_fmt(p['rotation_deg']['p90'], '.1f')} deg; ADD-S p90 {_fmt(p['add_s_mm']['p90'], '.1f')} mm"
          f" (n={p['translation_mm']['n']})")
    b = s["bop"]
    print(f"BOP AR {_fmt(b['ar'])} (MSSD {_fmt(b['ar_mssd'])}, MSPD {_fmt(b['ar_mspd'])}; {b['estimated']}/{b['n']}"
          " objects estimated)")
    g = s["segmentation_ms"]
    print(f"segmentation per pile (median, side by side): {g['without_separation']:.1f} ms without the separation"
          f" of touching objects, {g['with_separation']:.1f} ms with it")
    c = s["complete_ms"]
    print(f"complete perception per pile: median {c['median']:.0f} ms, max {c['max']:.0f} ms; 20-object piles "
          f"median {_fmt(c['pile20_median'], '.0f')} ms (n={c['pile20_n']}, target <= {s['targets']['pile20_ms']} ms)")


def run(scene_ids: list[str], repeats: int) -> dict:
    from lpmtool.evaluation.clutter import evaluate_piles

    return evaluate_piles(scene_ids, repeats, progress=lambda m: print(m, file=sys.stderr))


def main(argv: list[str] | None = None) -> int:
    from lpmtool.errors import BadInput
    from lpmtool.world import load_spec
    from lpmtool.world.clutter_sets import bench_ids

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", help="comma-separated pile ids (default: the 30 benchmark piles)")
    ap.add_argument("--limit", type=int, help="only the first N piles")
    ap.add_argument("--repeats", type=int, default=2, help="timed complete runs per pile after the scored one")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    ids = [s.strip() for s in args.scenes.split(",") if s.strip()] if args.scenes else bench_ids()
    if args.limit is not None:
        ids = ids[: args.limit]
    try:
        if args.repeats < 0 or not ids:
            raise BadInput("--repeats must be >= 0 and at least one pile given")
        for sid in ids:
            load_spec(sid)
    except BadInput as exc:
        print(f"clutter: error: {exc}", file=sys.stderr)
        return 2
    out = run(ids, args.repeats)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print_report(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
