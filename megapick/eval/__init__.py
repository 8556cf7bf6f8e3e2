"""Evaluation: the report of one run (``report``: ``report.md`` and plots), sweeps of scenarios x planners x
seeds (``sweep``: ``results.csv``, ``summary.md``) and the library benchmarks behind ``megapick bench``
(``bench``).
"""
