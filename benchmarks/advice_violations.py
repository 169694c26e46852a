"""Which training episodes of a transfer run break the failure budget: those where the teacher
acted, or the rest?

A transfer learner's teacher acts in unknown states (docs/model.md, section 10), so after the first
few hundred episodes it acts only where the learner has wandered off its usual routes. This reads
each run's ``metrics/episodes.csv`` (nothing is rolled out) and, from episode ``--after`` on, splits
the episodes into those with a teacher share above zero and the rest, and prints how many of
each broke the budget (``violation``), with the run's violations before ``--after`` and in all.
Give scratch runs too: their teacher share is zero throughout, so they show the baseline rate.

    python benchmarks/advice_violations.py --workdir WORKDIR RUN [RUN ...] [--after 200]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import episode_log, one_line_errors  # noqa: E402


def _share(viol, mask) -> str:
    """The over-budget share of the episodes in ``mask``, with their count."""
    return f"{viol[mask].mean():.4f} ({int(viol[mask].sum())})" if mask.any() else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run names")
    ap.add_argument("--workdir", type=Path, default=Path("uavtl-work"))
    ap.add_argument("--after", type=int, default=200, help="the first episode of the split")
    args = ap.parse_args()
    if args.after < 0:
        ap.error("--after must be >= 0")
    print(
        f"| run | episodes | over budget, all | before {args.after} | from {args.after}: "
        "episodes with the teacher acting | their over-budget share | episodes without "
        "| their over-budget share |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.runs:
        with one_line_errors():
            log = episode_log(args.workdir, name)
        viol, advised = log["violation"] > 0, log["teacher_share"] > 0
        late = log["episode"] >= args.after
        a, b = late & advised, late & ~advised
        print(
            f"| {name} | {len(viol)} | {int(viol.sum())} | {int(viol[~late].sum())} | "
            f"{int(a.sum())} | {_share(viol, a)} | {int(b.sum())} | {_share(viol, b)} |"
        )


if __name__ == "__main__":
    main()
