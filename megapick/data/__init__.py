"""Synthetic RGB-D frames with labels, rendered in the simulated cell (``dataset``), and the records of
training runs (``training_runs``) behind ``megapick dataset`` and ``megapick train-*``.
"""
