"""Ray-casting LiDAR on the ego: occluded partial clouds of the vehicles and their ground truth."""
