import os

# One MAVLink wire protocol for the whole test process: pymavlink picks it when mavutil is first
# imported, and mavwp builds its messages from the same switch (groundplanner.link speaks MAVLink 2).
os.environ.setdefault("MAVLINK20", "1")

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")
