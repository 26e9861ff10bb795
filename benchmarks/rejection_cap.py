"""A diagnostic, not an option: `winnow train` with Algorithm 1's "at most half of a batch
rejected" raised to another fraction.

Algorithm 1 (and Winnow, everywhere: the emulator, the selection, the labeling page) keeps
at least half of every batch. On the reacher that cap binds in every batch, and late in a
run the kept half is worse than the deterministic policy (benchmarks/RESULTS.md, "Reacher:
candidates that explore only early"). This runs one training in-process with the cap
patched to ``--fraction`` of the batch, to measure whether the rule is what holds it back.
The run's stored config does not record the patch; keep such runs in their own folders.

    python benchmarks/rejection_cap.py --fraction 0.8 -- train --task reacher-two-targets \
        --emulator --no-render --seed 0 --data-dir benchmarks/out/cap80/reacher-two-targets-seed0
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


@contextmanager
def rejection_cap(fraction: float) -> Iterator[None]:
    """While inside, every part of the training worker caps a batch's rejections at
    ``int(fraction * batch size)`` instead of half of it."""
    import trainer.emulator
    import trainer.store.labeling
    import trainer.transfer

    def max_rejections(batch_size: int) -> int:
        return int(fraction * batch_size)

    modules = (trainer.emulator, trainer.transfer, trainer.store.labeling)
    saved = [module.max_rejections for module in modules]
    for module in modules:
        module.max_rejections = max_rejections
    try:
        yield
    finally:
        for module, original in zip(modules, saved, strict=True):
            module.max_rejections = original


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fraction", type=float, required=True, help="in (0, 1), e.g. 0.8")
    parser.add_argument("winnow", nargs=argparse.REMAINDER, help="`winnow` arguments, after --")
    args = parser.parse_args()
    if not 0.0 < args.fraction < 1.0:
        parser.error(f"--fraction must be in (0, 1), got {args.fraction}")
    argv = args.winnow[1:] if args.winnow[:1] == ["--"] else args.winnow
    if not argv:
        parser.error("give the `winnow` arguments after --, e.g. -- train --task ...")
    from server.cli import main as winnow

    with rejection_cap(args.fraction):
        code = winnow(argv)
    sys.exit(code)


if __name__ == "__main__":
    main()
