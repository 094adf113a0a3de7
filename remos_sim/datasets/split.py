"""Splitting an import by clip: ``--split 80/10/10`` puts each clip in train, val or test.

The source's own split (or its single ``all/``) is replaced: the clips, sorted by their output
names, are shuffled with a seeded generator and cut by the given percentages, so the same source
and seed give the same splits. Each clip (both persons, every frame) stays whole in one split.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from remos_sim.datasets.common import ImportPlan
from remos_sim.errors import InputError

SPLITS = ("train", "val", "test")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SplitConfig:
    """Percentages of clips per split (they sum to 100; train above 0) and the shuffle's seed."""

    train: int = 80
    val: int = 10
    test: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        parts = (self.train, self.val, self.test)
        if any(p < 0 for p in parts) or sum(parts) != 100 or self.train == 0:
            raise InputError(f"a split must be three percentages TRAIN/VAL/TEST that sum to 100 with TRAIN above 0, "
                             f"got {self.train}/{self.val}/{self.test}")

    @classmethod
    def parse(cls, text: str, *, seed: int = 0) -> SplitConfig:
        """``"80/10/10"`` (train/val/test percentages)."""
        try:
            train, val, test = (int(p) for p in text.split("/"))
        except ValueError:
            raise InputError(f"a split must be TRAIN/VAL/TEST percentages such as 80/10/10, got {text!r}") from None
        return cls(train=train, val=val, test=test, seed=seed)


def split_counts(n: int, config: SplitConfig) -> dict[str, int]:
    """Clips per split for `n` clips: the percentages rounded by largest remainder (they sum to `n`),
    with at least one training clip."""
    if n < 1:
        raise InputError("no clip to split")
    exact = [n * p / 100 for p in (config.train, config.val, config.test)]
    counts = [int(x) for x in exact]
    for i in sorted(range(3), key=lambda i: (counts[i] - exact[i], i))[: n - sum(counts)]:
        counts[i] += 1
    if counts[0] == 0:  # a tiny source: the first clip trains
        j = max((1, 2), key=lambda i: counts[i])
        counts[0], counts[j] = 1, counts[j] - 1
    return dict(zip(SPLITS, counts, strict=True))


def split_plan(plan: ImportPlan, config: SplitConfig) -> ImportPlan:
    """`plan` with every clip moved to train, val or test by `config` (seeded, by clip); `split_rule`
    says what was chosen."""
    tasks = sorted(plan.tasks, key=lambda t: (t.name, t.split))
    counts = split_counts(len(tasks), config)
    order = np.random.default_rng(config.seed).permutation(len(tasks))
    names = [s for s in SPLITS for _ in range(counts[s])]
    moved = [dataclasses.replace(tasks[k], split=names[i]) for i, k in enumerate(order)]
    moved.sort(key=lambda t: (SPLITS.index(t.split), t.name))
    rule = (f"by clip, seed {config.seed}: {config.train}/{config.val}/{config.test} of {len(tasks)} clips -> "
            + ", ".join(f"{s} {counts[s]}" for s in SPLITS)
            + (f" (replacing: {plan.split_rule})" if plan.split_rule else ""))
    return dataclasses.replace(plan, tasks=tuple(moved), split_rule=rule)
