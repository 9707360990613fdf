"""The stage runner: pipelines, the stage contract, the ``out/`` cache and its generations, campaigns.

Import what you need from its modules: :mod:`trialproc.runner.core`
(``run_pipeline``, ``check_generation``), :mod:`trialproc.runner.pipeline`
(``load_pipeline``), :mod:`trialproc.runner.stage` (the contract a stage
driver implements), :mod:`trialproc.runner.campaign`.

This package's ``__init__`` imports nothing on purpose: every stage driver
imports :mod:`trialproc.runner.stage`, which runs this file first, so whatever
it imported would be part of every stage's code (and cache key).
"""

__all__: list[str] = []
