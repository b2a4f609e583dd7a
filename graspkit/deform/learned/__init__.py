"""The learned deformation (Mesh UFormer): the network and its loader, data and training."""
