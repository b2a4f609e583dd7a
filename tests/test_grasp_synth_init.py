from __future__ import annotations

import numpy as np
import torch
import trimesh

from graspkit.grasp.synth.init import InitConfig, initial_placements
from graspkit.hand import HandModel


def test_palm_faces_the_surface_at_the_standoff():
    box = trimesh.creation.box((0.08, 0.08, 0.16))
    model = HandModel(dtype=torch.float64)
    cfg = InitConfig(standoff_m=0.03)
    gs = initial_placements(box, model, 6, np.random.default_rng(0), cfg)
    assert len(gs) == 6 and all(t in cfg.grasp_types for t in gs.grasp_type)
    p = torch.as_tensor(gs.params)
    out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    a = model.asset
    palm = a.contact_prior[a.parts[a.contact_prior] == 0]
    from graspkit.geometry.solid import Solid

    solid = Solid(box.vertices, box.faces)
    for i in range(6):
        v = out.vertices[i].numpy()
        centre = v[palm].mean(0)
        d = solid.signed_distance(centre[None])[0]
        assert abs(d - 0.03) < 0.003  # the palm centre sits 3 cm off the surface (the box is its own hull)
        # the palm's normal (mean vertex normal of the palm prior) points at the object
        n = out.vertex_normals[i, palm].numpy().mean(0)
        to_obj = -centre / np.linalg.norm(centre)
        assert n @ to_obj > 0.3
