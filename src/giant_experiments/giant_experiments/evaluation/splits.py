"""Which episode seeds are for what: the held-out TEST split and the DEVELOPMENT split.

Why: a figure is only an estimate of how a method does on episodes nobody has looked at if
nothing that produced it -- a safety-layer parameter, a scenario generator, a training
recipe, a checkpoint choice -- was chosen by looking at those episodes. So:

* ``test``: seeds ``TEST_FIRST_SEED`` .. ``DEV_FIRST_SEED - 1``. The table
  (``giant_eval --table``) and every figure in the README use these, and nothing else.
  Never tune on them.
* ``dev``: seeds >= ``DEV_FIRST_SEED``. Everything that is tuned, compared or chosen.
* ``train``: training worlds (``giant_train``) never take a seed of the test split, nor
  the low dev seeds (``DEV_FIRST_SEED`` .. ``TRAIN_MIN_SEED - 1``) that development suites
  and checkpoint selection evaluate on: a policy is never scored on a layout it trained on.
* Seeds below ``TEST_FIRST_SEED`` belong to neither: the table and the tuning of earlier
  versions used them (table seeds 0-19, the progress checker's 100-129, 300-307), so they
  are not held out any more. Unit tests and smoke runs may use them; no figure does.

A seed's layout, noise and policy randomness all derive from it (``harness``), so the same
seed is the same episode on every method; which split it is in depends on the seed alone.
"""

from __future__ import annotations

TEST_FIRST_SEED = 10_000
DEV_FIRST_SEED = 100_000
TRAIN_MIN_SEED = 2 ** 20
"""Training layouts draw seeds below ``TEST_FIRST_SEED`` or from here on (``training_seed``);
development evaluation uses seeds ``DEV_FIRST_SEED`` .. ``TRAIN_MIN_SEED - 1``."""
SPLITS = ("test", "dev")

SPLIT_RULE = (
    f"Seeds: the TEST split is seeds {TEST_FIRST_SEED}..{DEV_FIRST_SEED - 1}; the table and "
    f"every published figure use it and nothing else. The DEVELOPMENT split is seeds >= "
    f"{DEV_FIRST_SEED}: everything tuned or chosen (safety-layer parameters, scenario "
    f"generators, training recipes, checkpoint selection) uses it. Seeds below "
    f"{TEST_FIRST_SEED} were looked at by earlier tuning and are in neither split. "
    f"--split picks the split (default: dev for one method, test for --table); --seed is "
    f"the first seed and must lie in it (default: the split's first seed).")


def split_of(seed: int) -> str:
    """``"test"``, ``"dev"`` or ``"none"`` (below both splits) for one episode seed."""
    if seed >= DEV_FIRST_SEED:
        return "dev"
    return "test" if seed >= TEST_FIRST_SEED else "none"


def first_seed(split: str) -> int:
    """The first seed of ``split``; ValueError names the accepted splits."""
    if split == "test":
        return TEST_FIRST_SEED
    if split == "dev":
        return DEV_FIRST_SEED
    raise ValueError(f"split {split!r} invalid; accepted: {list(SPLITS)}")


def check_seeds(split: str, seed: int, episodes: int) -> None:
    """Raise ValueError unless seeds ``seed`` .. ``seed + episodes - 1`` all lie in ``split``
    (the message names the split's seed range)."""
    first_seed(split)
    bad = [s for s in (seed, seed + episodes - 1) if split_of(s) != split]
    if bad:
        hi = "" if split == "dev" else str(DEV_FIRST_SEED - 1)
        raise ValueError(f"--seed {seed} with --episodes {episodes}: seed {bad[0]} is not in "
                         f"the {split} split (seeds {first_seed(split)}..{hi})")


def refuse_tuning_on_test(seeds: list[int] | range, tool: str) -> None:
    """For a tool that knows it is tuning or choosing (a parameter sweep, checkpoint
    selection): raise ValueError if any of its seeds is a TEST (or pre-split) seed."""
    bad = [s for s in seeds if split_of(s) != "dev"]
    if bad:
        raise ValueError(f"{tool} tunes or chooses, so it must use development seeds only "
                         f"(>= {DEV_FIRST_SEED}); got seed {bad[0]}")


def training_seed(rng) -> int:
    """A layout seed for a training world from ``rng`` (a numpy Generator): uniform on
    [0, 2**31) but never in TEST_FIRST_SEED .. TRAIN_MIN_SEED - 1 (redrawn; 0.05 % of draws),
    so no training world is a test or development-suite episode."""
    while True:
        s = int(rng.integers(2 ** 31))
        if not TEST_FIRST_SEED <= s < TRAIN_MIN_SEED:
            return s
