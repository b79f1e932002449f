"""Tactical guidance of thesis Chapter 2: voxel maps, octree goals, A*/LPA*, convex free space,
fMPC trajectories and the exploration loop.

Pure package: numpy, scipy and numba only; no IO library. The command line (``qrbp plan``) and the
ground station do the reading, writing and drawing.

Frames: the map frame has x north, y east, z up (metres, origin at the map's lower corner); a
voxel index ``(i, j, k)`` has its centre at ``((i + 0.5) h, (j + 0.5) h, (k + 0.5) h)`` with
``h = voxel_m``. Exported trajectories are NED (down = -z).
"""
