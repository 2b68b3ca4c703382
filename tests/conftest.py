import os

from hypothesis import settings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Property tests draw the same examples on every machine and run (derandomize: no seed from the
# clock, no example database), so a result of the suite is reproducible; HYPOTHESIS_PROFILE=explore
# draws fresh random examples for a search beyond them.
settings.register_profile("reproducible", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "reproducible"))
