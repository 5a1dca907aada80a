"""Multi-robot differential-drive simulator (pymunk contacts, vectorised LiDAR) for GIANT."""
