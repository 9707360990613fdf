"""Stage drivers: the I/O edge of each pipeline step (read inputs, call pure code, write outputs).

Each module lists its stages in a ``STAGES`` tuple; :mod:`trialproc.runner.table`
collects them. Importing a module registers nothing.
"""
