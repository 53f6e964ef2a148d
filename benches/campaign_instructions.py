"""Campaign runs for an instruction count: ``valgrind --tool=callgrind
python benches/campaign_instructions.py N`` scores the first ``N`` fault
runs (120 s, both methods and the ROC) of campaign seed 163 in this
process; the count of ``N`` minus the count of ``0`` (the interpreter and
imports alone), over ``N``, is one run's instructions, exact where timings
on a shared machine are not."""

from __future__ import annotations

import sys

from memmae.campaign import evaluation, scenarios


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    scenarios.LONG_SHARE = 0.0  # fault runs of 120 s only
    for i in range(runs):
        evaluation.evaluate(scenarios.generate(163, i), ("memmae", "emmae"))


if __name__ == "__main__":
    main()
