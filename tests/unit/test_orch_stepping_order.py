"""The Gauss-Seidel stepping order (``graph._ordered``): the same order as the plain quadratic rule, fast for
large systems (a fleet of 1000 vehicles took 5 s to order, 10000 did not finish)."""

from __future__ import annotations

import random

from orchestration.graph import _ordered


def _plain_rule(names: list[str], hard: dict[str, set[str]], soft: dict[str, set[str]]) -> list[str]:
    """The rule as first written (and as documented): each time the first ready name in ``names``' order, else the
    one with the fewest hard, then soft, sources left, then the first."""
    order: list[str] = []
    remaining = list(names)
    while remaining:
        rem = set(remaining)
        ready = [n for n in remaining if not (hard[n] | soft[n]) & rem]
        pick = ready[0] if ready else min(remaining, key=lambda n: (len(hard[n] & rem), len(soft[n] & rem),
                                                                     names.index(n)))
        order.append(pick)
        remaining.remove(pick)
    return order


def _random_graph(rng: random.Random, n: int, p: float) -> tuple[list[str], dict[str, set[str]], dict[str, set[str]]]:
    names = [f"c{i}" for i in rng.sample(range(n), n)]
    hard: dict[str, set[str]] = {x: set() for x in names}
    soft: dict[str, set[str]] = {x: set() for x in names}
    for a in names:
        for b in names:
            if a != b and rng.random() < p:
                (hard if rng.random() < 0.5 else soft)[b].add(a)
    return names, hard, soft


def test_the_order_equals_the_plain_rule_on_random_graphs_with_and_without_loops() -> None:
    rng = random.Random(20261225)
    loops = 0
    for _ in range(600):
        n = rng.randint(1, 12)
        names, hard, soft = _random_graph(rng, n, rng.choice([0.0, 0.05, 0.15, 0.3, 0.6]))
        expected = _plain_rule(names, hard, soft)
        loops += any(expected.index(s) > expected.index(t) for t in names for s in hard[t] | soft[t])
        assert _ordered(names, hard, soft) == expected, (names, hard, soft)
    assert loops > 100  # the loop branch was exercised, not only acyclic graphs


def test_ten_thousand_components_in_chains_are_ordered_and_every_source_steps_first() -> None:
    # 2000 vehicles of 5 components each, each vehicle a chain listed backwards: the worst case of the plain rule
    names = [f"v{v}_{k}" for v in range(2000) for k in reversed(range(5))]
    hard = {n: set() for n in names}
    soft = {n: set() for n in names}
    for v in range(2000):
        for k in range(1, 5):
            hard[f"v{v}_{k}"].add(f"v{v}_{k - 1}")
    order = _ordered(names, hard, soft)
    pos = {n: i for i, n in enumerate(order)}
    assert sorted(order) == sorted(names)
    assert all(pos[s] < pos[t] for t in names for s in hard[t])
