"""LiDAR dynamic-cluster detection and tracking for GIANT."""
