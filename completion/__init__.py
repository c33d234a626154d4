"""Point cloud completion: samplers and (in later work) PF-Net. Arrays in, arrays out.

This package imports none of scene, lidar or experiments, so it serves real scans as well.
"""
