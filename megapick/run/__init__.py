"""One scenario run: the perception step (``perception_step``: oracle or detector behind one interface), the
executor that tracks timed trajectories in the simulator and verifies every step (``executor``), the loop
over blocks with retries (``pipeline``), and what a run records (``kpis``: the ``kpis.json`` record;
``traces``: joint traces and phase events).
"""
