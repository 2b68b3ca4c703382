"""rdabs: adaptive state-action abstractions via rate-distortion (reproduction package).

Array conventions (used by every module; checked when artifacts are loaded), see
:mod:`rdabs.conventions`.
"""

__version__ = "0.1.0"
