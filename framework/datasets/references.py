"""Reference returns and the normalised score.

    normalised_score = 100 * (R - random) / (expert - random)

A dataset made here stores the (random, expert) returns measured at generation as Minari's
`ref_min_score` / `ref_max_score`. For the paper's tasks Beeson et al. 2024's published pair is
available too (`PUBLISHED`); a run and the table say which pair they used.
"""
from __future__ import annotations

# Beeson, Ireland & Montana 2024: (random, expert) returns per task (REFERENCES.md).
PUBLISHED = {
    "finger_spin": (4.36, 853.62),
    "fish_swim": (72.32, 418.58),
    "cheetah_run": (5.39, 664.57),
    "quadruped_walk": (121.31, 781.19),
    "humanoid_stand": (4.54, 711.90),
    "dog_trot": (7.32, 724.37),
}
REFERENCE_SOURCES = ("dataset", "published")


def normalised_score(ret: float, random_return: float, expert_return: float) -> float:
    """100 * (ret - random) / (expert - random); a ValueError where the two references are equal."""
    if expert_return == random_return:
        raise ValueError(f"reference returns are equal ({random_return}): no normalised score")
    return 100.0 * (ret - random_return) / (expert_return - random_return)
