"""Evaluation against a known truth: an analysed session beside the simulator's truth.

Used by the demo, the benchmarks and the tests; the production path (analyze, batch, report)
never imports it.
"""
