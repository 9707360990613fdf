"""The package list for setuptools (everything else is in pyproject.toml).

The shipped pipelines and calibration library stay at the top of the
repository (``pipelines/``, ``calibration/``, where people edit them) and are
installed as the data-only packages ``trialproc.pipelines`` and
``trialproc.calibration``; :mod:`trialproc.resources` finds them in both
layouts.
"""

from setuptools import find_packages, setup

#: data-only packages of the wheel -> their folder in the repository
SHIPPED = {"trialproc.pipelines": "pipelines", "trialproc.calibration": "calibration"}
#: data-only packages inside trialproc/ (tables the code reads beside itself)
DATA = ["trialproc.data"]

setup(packages=[*find_packages(include=["trialproc", "trialproc.*"]), *DATA, *SHIPPED], package_dir=SHIPPED)
