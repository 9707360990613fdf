"""trialproc.sync: every device clock onto the trial clock.

:mod:`trialproc.sync.clock` holds the fitting primitives (clock maps from
matched events, event matching, switch spikes, lags by correlation and by
least squares); :mod:`trialproc.sync.trial` the trial-level algorithm the
pipeline runs (:func:`~trialproc.sync.trial.sync_trial`).
"""
