"""Meshes and the geometry every product uses: I/O, voxels, contact, smoothing, signed distance."""
