"""Property-based fuzzing of the node rigs with hypothesis (a development dependency).

``cases(node)`` draws (mutation, value) pairs for the topics one node subscribes: a value
from the mutation's list of known-bad ones, or, where the field is a plain number, any
float of the field's width (NaN, infinities, subnormals, the extremes). The tests shrink a
failing case to the smallest one; ``fuzz`` (the benchmark) runs a fixed, derandomised
number of cases and counts instead of stopping at the first failure.
"""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from giant_bringup.faults.messages import CONSUMERS, MUTATIONS, CaseResult, Mutation, mutations_for

NODES = tuple(sorted({n for nodes in CONSUMERS.values() for n in nodes}))


def cases(node: str) -> st.SearchStrategy[tuple[Mutation, Any]]:
    """(mutation, value) pairs for ``node``'s topics."""
    def values(m: Mutation) -> st.SearchStrategy[tuple[Mutation, Any]]:
        s = st.sampled_from(m.values)
        if m.floats:
            s = st.one_of(s, st.floats(width=m.floats))
        return s.map(lambda v, m=m: (m, v))
    return st.sampled_from(mutations_for(node)).flatmap(values)


def fuzz_settings(examples: int, derandomize: bool = False) -> settings:
    """Bounded, deadline-free, no example database written into the working tree."""
    return settings(max_examples=examples, deadline=None, database=None,
                    derandomize=derandomize, suppress_health_check=[HealthCheck.too_slow])


def listed_cases() -> list[tuple[str, Mutation, Any]]:
    """Every (node, mutation, listed value): the deterministic part of the fuzz suite."""
    return [(node, m, v) for m in MUTATIONS for node in CONSUMERS[m.topic] for v in m.values]


def fuzz(rigs: dict, examples_per_node: int) -> list[CaseResult]:
    """Every listed case, then ``examples_per_node`` drawn cases per node (derandomised)."""
    results = [rigs[node].case(m, v) for node, m, v in listed_cases()]

    def drawn(node: str):
        @fuzz_settings(examples_per_node, derandomize=True)
        @given(case=cases(node))
        def run(case: tuple[Mutation, Any]) -> None:
            results.append(rigs[node].case(*case))
        return run

    for node in NODES:
        drawn(node)()
    return results
