"""The experiment machinery: one protocol for every agent, resumable runs, the comparison and the reproduction.

* :mod:`~baselines.experiments.registry`: every agent by name;
* :mod:`~baselines.experiments.protocol`: ``run_trial`` (trial i: layout seed i, agent seed i) and summaries;
* :mod:`~baselines.experiments.jobs`: ``RunSpec`` (hash-keyed) and ``execute`` on local processes or Ray;
* :mod:`~baselines.experiments.plan`: the paper's experiments as runs, and their analysis;
* :mod:`~baselines.experiments.reproduce`: running a plan's stages;
* :mod:`~baselines.experiments.report`: REPRODUCTION.md and its figures, from the result files alone;
* :mod:`~baselines.experiments.compare` and :mod:`~baselines.experiments.plots`: the comparison's tables and figures;
* :mod:`~baselines.experiments.cli`: the ``sweepfield`` and ``python -m baselines.compare`` command lines.
"""
