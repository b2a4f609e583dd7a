"""Batch runs over asset folders: input discovery, output state, the Ray executor."""
