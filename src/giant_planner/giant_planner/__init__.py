"""Global A* planner on nav_msgs/OccupancyGrid for GIANT."""
