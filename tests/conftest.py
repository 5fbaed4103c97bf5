import os

# One MAVLink wire protocol for the whole test process: pymavlink picks it when mavutil is first
# imported, and mavwp builds its messages from the same switch (groundplanner.link speaks MAVLink 2).
os.environ.setdefault("MAVLINK20", "1")

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# Property tests draw the same examples on every machine (derandomized): a clean clone in CI judges
# exactly what passed here. `pytest --hypothesis-profile=explore` draws fresh random examples on each
# run to hunt for new counterexamples (how the corridor's pad-clearance bug was found).
from hypothesis import settings  # noqa: E402

settings.register_profile("derandomized", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("derandomized")
