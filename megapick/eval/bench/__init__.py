"""Library benchmarks behind ``megapick bench``: one module per benchmark.

Each defines ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; each prints a
table and writes JSON with ``--json PATH``.
"""
