"""The fixed split of the 28 shared sequences into a tuning part and a checking part.

Defaults are chosen on :data:`TUNING` and reported on both parts: a default that helps only the
tuning part is not a default. A gray version (``NAME:gray``) is in its original's part
(:func:`part_of`).

The rule, applied once to the groups of benchmarks/sequence_groups.py measured on the 28
(``../shared/data/tracking`` and ``../shared/data/train``), is :func:`stratified_split`:
iterative stratification (Sechidis, Tsoumakas and Vlahavas, "On the stratification of
multi-label data", ECML PKDD 2011) into two halves. It takes the group with the fewest
sequences still unassigned (ties: the order of :data:`sequence_groups.GROUPS`), and gives each of
them, by name, to the part that still wants the most of that group (each part wants half of
every group and half of all sequences), then the part that wants the most sequences, then the
tuning part; sequences in no group go to the part that wants the most sequences. So each group
with two or more members has members in both parts, and the parts differ by at most one
sequence. The lists below are its output, written out so that they stay fixed should the
shared data or the groups change (tests/test_development_split.py re-derives them from the
data).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

from sequence_groups import GROUPS

from jvtrack.sequences import original_name

PARTS = ("tuning", "checking")
TUNING = (
    "Biker", "Couple", "Deer", "Football1", "Lemming", "Skating1", "tld_pedestrian2",
    "uav123_boat1", "uav123_car14", "uav123_group3_2", "uav123_person12_1", "uav123_wakeboard7",
    "uavdt_S1606", "vot14_ball",
)
CHECKING = (
    "Coke", "Crossing", "David", "Girl", "MountainBike", "Soccer", "Tiger1", "dtb70_Surfing06",
    "uav123_bike1", "uav123_group2_2", "uav123_truck4_1", "uavdt_S1301", "vot14_car", "vot15_bag",
)


def stratified_split(groups: Mapping[str, Collection[str]],
                     order: tuple[str, ...] = GROUPS) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Two halves of the sequences, each group spread evenly (the module docstring's rule).

    Args:
      groups: each sequence's name -> the groups it is in (names from ``order``).
      order: the groups, in the order that breaks ties between equally small groups.
    Returns:
      ``(tuning, checking)``: the names of each part, sorted as :func:`sorted` sorts them.
    """
    unknown = {g for gs in groups.values() for g in gs} - set(order)
    if unknown:
        raise ValueError(f"groups not in the order given: {sorted(unknown)}")
    want_size = [len(groups) / 2] * 2
    want = {g: [sum(g in gs for gs in groups.values()) / 2] * 2 for g in order}
    parts: tuple[list[str], list[str]] = ([], [])
    left = sorted(groups)

    def give(name: str, p: int) -> None:
        parts[p].append(name)
        left.remove(name)
        want_size[p] -= 1
        for g in groups[name]:
            want[g][p] -= 1

    while labelled := [n for n in left if groups[n]]:
        counts = {g: sum(g in groups[n] for n in labelled) for g in order}
        group = min((g for g in order if counts[g]), key=lambda g: counts[g])
        for name in [n for n in labelled if group in groups[n]]:
            give(name, max((0, 1), key=lambda p: (want[group][p], want_size[p], -p)))
    for name in list(left):
        give(name, max((0, 1), key=lambda p: (want_size[p], -p)))
    return tuple(sorted(parts[0])), tuple(sorted(parts[1]))


def part_of(name: str) -> str:
    """``"tuning"`` or ``"checking"``: the part of a shared sequence or of its gray version.

    Raises:
      KeyError: a name in neither part.
    """
    base = original_name(name)
    if base in TUNING:
        return "tuning"
    if base in CHECKING:
        return "checking"
    raise KeyError(f"{name}: not one of the shared sequences of benchmarks/development_split.py")
