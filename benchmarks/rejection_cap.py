"""A diagnostic, not an option: `winnow train` with Algorithm 1's "at most half of a batch
rejected" raised to another fraction.

Algorithm 1 (and Winnow, everywhere: the emulator, the selection, the labeling page) keeps
at least half of every batch. On the reacher that cap binds in every batch, and late in a
run the kept half is worse than the deterministic policy (benchmarks/RESULTS.md, "Reacher:
candidates that explore only early"). This runs one training in-process with the cap
patched to ``--fraction`` of the batch, to measure whether the rule is what holds it back.
Only ``train`` runs this way: under ``serve`` the verdict route would still hold to half.

The run's stored config does not record the patch, so the script writes its fraction to
``CAP_FILE`` in the data folder and refuses a folder whose store was made without it or with
another fraction. A plain ``winnow train`` (or ``benchmarks/transfer.py``) on such a folder
would resume it at half the cap: resume it with this script only.

    python benchmarks/rejection_cap.py --fraction 0.8 -- train --task reacher-two-targets \
        --emulator --no-render --seed 0 --data-dir benchmarks/out/cap80/reacher-two-targets-seed0
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CAP_FILE = "rejection_cap.json"
"""The fraction a data folder's run was made with, beside its store."""


@contextmanager
def rejection_cap(fraction: float) -> Iterator[None]:
    """While inside, every part of the training worker caps a batch's rejections at
    ``int(fraction * batch size)`` instead of half of it."""
    import trainer.emulator
    import trainer.store.labeling
    import trainer.transfer

    def max_rejections(batch_size: int) -> int:
        return math.floor(fraction * batch_size + 1e-9)  # 0.57 x 100 is 57, not 56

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
    from server.cli import build_parser
    from server.cli import main as winnow

    train = build_parser().parse_args(argv)  # winnow's own errors for bad arguments
    if train.command != "train":
        parser.error("give `train` and its arguments after --, e.g. -- train --task ...")
    data = Path(train.data_dir)
    cap = data / CAP_FILE
    recorded = json.loads(cap.read_text())["fraction"] if cap.exists() else None
    if (data / "winnow.db").exists() and recorded != args.fraction:
        made = "without this script" if recorded is None else f"with --fraction {recorded}"
        parser.error(f"{data} holds a run made {made}; give it a data folder of its own")
    data.mkdir(parents=True, exist_ok=True)
    cap.write_text(json.dumps({"fraction": args.fraction}))

    with rejection_cap(args.fraction):
        code = winnow(argv)
    sys.exit(code)


if __name__ == "__main__":
    main()
