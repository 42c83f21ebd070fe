"""What a fishsim recording is made of: its timeline, application id, default logging rate and
viewer port, and the colours and arrow length of the fish view (shared by logging, reading
back and rendering)."""

from __future__ import annotations

DEFAULT_RATE_HZ = 50.0
"""Default logging rate, samples per simulated second (24 per cycle at the 2.1 Hz drive)."""

TIMELINE = "sim_time"
"""Name of the simulation-time timeline (a Rerun duration timeline, s)."""

APPLICATION_ID = "fishsim"

DEFAULT_VIEWER_PORT = 9876
"""Port a Rerun viewer (and ``rerun.spawn``) listens on for SDK streams by default."""

# Colours (RGB 0-255).
BODY_COLOUR = (70, 130, 180)
FIN_COLOUR = (30, 80, 140)
JOINT_COLOUR = (40, 40, 40)
FLUID_COLOUR = (0, 170, 170)
TAIL_FORCE_COLOUR = (220, 50, 50)
HEAD_PATH_COLOUR = (120, 120, 120)
TAIL_PATH_COLOUR = (230, 140, 30)
PRELOAD_LOST_COLOUR = (255, 0, 255)

ARROW_LENGTH = 0.1
"""Length (m) drawn for the 95th-percentile fluid force magnitude of a run."""
