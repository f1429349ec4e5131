"""Shared test settings.

Property-based tests take their budget from a Hypothesis profile, chosen by the environment variable
``MASP_HYPOTHESIS_PROFILE``: ``ci`` (the default, a few minutes for the whole suite) or ``thorough``
(many more examples, for a search before a release: ``MASP_HYPOTHESIS_PROFILE=thorough pytest``).
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("MASP_HYPOTHESIS_PROFILE", "ci"))
