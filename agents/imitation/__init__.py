"""Imitation of the planners: demonstrations, their zarr and LeRobot datasets, behaviour
cloning and DAgger."""
