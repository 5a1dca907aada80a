"""Fault injection for the GIANT nodes: malformed messages, staleness, process faults.

``messages`` builds good messages and the table of ways to break them; ``rig`` drives the
real node classes in-process with them and checks what must hold. The fuzz tests
(tests/test_fuzz_nodes.py) and ``giant_bench faults`` share both, so the benchmark's
``fuzz_cases`` / ``fuzz_crashes`` count exactly what the tests check.
"""
