"""refine
======

The learned sampler's refinement: the synthesizer's approach and closing (``graspkit.grasp.closing.Closer``) started
from the learned hands, on the object's signed-distance grid, no physics.
"""

from __future__ import annotations

import numpy as np
import torch

from graspkit.grasp.learned.config import SampleConfig


def object_sdf(mesh, cfg: SampleConfig, dtype=torch.float32):
    """The object's signed-distance grid (``SDFGrid``, metres) for the refinement and the ranking: ``sdf_resolution``
    nodes a side over the bounding box plus 5 cm, exact within ``sdf_band_m`` of the surface."""
    from graspkit.geometry.sdf import SDFGrid

    return SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, 0.05, dtype=dtype, band_m=cfg.sdf_band_m)


def refine_grasps(mesh, params: np.ndarray, model, cfg: SampleConfig, sdf=None, stride: int = 1, close_steps: int | None = None) -> tuple[np.ndarray, dict]:
    """Approach and closing from the learned hands (see the module docstring); params (K, 61) -> (K, 61), facts.
    ``stride``, ``close_steps``: close on every k-th hand vertex only, in that many steps (the prescreen's coarse
    closing: contacts are found later and in larger steps, so its hands press deeper); None: ``CloseConfig``'s."""
    from graspkit.grasp.closing import CloseConfig, Closer

    if sdf is None:
        sdf = object_sdf(mesh, cfg, model.v_template.dtype)
    closer = Closer(model, CloseConfig(open_fraction=cfg.refine_open, open_fraction_power=cfg.refine_open, squeeze_mm=cfg.squeeze_mm,
                                       fast_factor=cfg.close_fast, fast_clearance_mm=1.5 * cfg.close_fast, graded=cfg.close_graded,
                                       lever_steps=cfg.close_lever and close_steps is None, stride=stride,
                                       stop_on_exit=cfg.close_exit,
                                       **({} if close_steps is None else {"close_steps": close_steps})))
    thumb = np.full(len(params), np.radians(cfg.refine_thumb_open_deg))  # (K,) the pre-shape's thumb CMC bend, radians
    return closer.close(sdf, params, ["precision"] * len(params), thumb)
