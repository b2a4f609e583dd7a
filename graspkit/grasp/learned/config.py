"""config
======

How the learned sampler samples (``SampleConfig``) and what it returns (``SampleResult``). Why each default is what
it is, with the measurements, is in ``docs/sample.md``; what was tried and not adopted in ``docs/experiments.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from graspkit.errors import InputError
from graspkit.grasp.types import check_side, check_up


@dataclass
class SampleConfig:
    """How ``sample_grasps`` samples."""

    #: Grasps wanted.
    n: int = 20
    #: Shipped model name (dvqvae2, dvqvae, cvae) or a .safetensors path.
    model: str = "dvqvae2"
    #: Refine each draw by approach and closing on the object's SDF (no physics).
    refine: bool = True
    #: The refinement's pre-shape: the learned bend scaled by this (0 flat, 1 the learned pose).
    refine_open: float = 0.15
    #: The thumb CMC's bend in the pre-shape, degrees (negative: swung open, away from the fingers; the limit is -20).
    refine_thumb_open_deg: float = -20.0
    #: The refinement's squeeze, mm: a link stops closing this far inside the object.
    squeeze_mm: float = 0.75
    #: Stop a link that has reached the middle of a wall thinner than twice the squeeze (``CloseConfig.stop_on_exit``):
    #: without it fingers close through coins, keys and glasses' walls.
    close_exit: bool = True
    #: The closing's fast steps for fingers clear of the object, at most (``CloseConfig.fast_factor``; 1: all small).
    close_fast: int = 16
    #: Graded fast steps and a traced approach (``CloseConfig.graded``); False: the synthesizer's fixed steps.
    close_graded: bool = True
    #: With ``close_graded``: the full closing's steps bounded by each finger's levers (``CloseConfig.lever_steps``).
    close_lever: bool = True
    #: Learned draws refined and ranked per wanted grasp (1: no ranking).
    rank_oversample: int = 12
    #: Draws per wanted grasp that the prescreen passes on to the full closing.
    finalists: int = 2
    #: The prescreen closes on every k-th hand vertex (1: no prescreen, every draw closed on the full hand).
    prescreen_stride: int = 6
    #: Closing steps of the prescreen from the pre-shape to the bend limits (the full closing takes 180).
    prescreen_steps: int = 40
    #: The learned hold ranker (a shipped name or a .safetensors path); None: the contacts' evenness alone.
    ranker: str | None = "hold_ranker"
    #: With ``ranker``: weight of the contacts' evenness (0 best, 1 one-sided) beside minus the chance of holding.
    rank_evenness_weight: float = 1.0
    #: Weight per cm³ of the hand's volume inside the object's convex hull in the ranking (0: not used).
    rank_hull_weight: float = 0.1
    #: With ``rank_hull_weight``: the hull term scaled by the ranker's chance that the draw does not hold (needs a ranker).
    rank_hull_gate: bool = True
    #: Validated grasps of this many nearest training objects ranked beside the learned draws (0: none; needs ``refine``).
    retrieve: int = 16
    #: With ``retrieve``: the grasp library, a shipped name or a .safetensors path.
    library: str = "grasp_library"
    #: "z" or "y": the asset's up axis (grasps from below are dropped); "none": any grasp.
    up: str = "none"
    #: With ``up``: the lowest share of the height a hand centroid must be above.
    low_fraction: float = 0.15
    #: With ``up``: draws per wanted grasp.
    oversample: int = 2
    #: Only grasps of this type (``graspkit.grasp.taxonomy.TYPES``) or coarse class (power, intermediate, precision),
    #: as many of the n as the refined candidates hold; "": any type. Needs ``refine``.
    grasp_type: str = ""
    #: With ``grasp_type``: draws per wanted grasp, beyond the others (most candidates are of other types).
    type_oversample: int = 4
    #: With a region (``sample_grasps(region=...)``): draws per wanted grasp, beyond the others; the draws nearest the
    #: region before refinement go on to it.
    region_oversample: int = 8
    #: With a region: hands placed on opposed chords of the region and closed there, per wanted grasp, beside the draws.
    region_placed: int = 3
    #: With a region: rounds of placements at most, until ``region_candidates`` times n candidates hold the region.
    region_rounds: int = 8
    #: With a region: candidates in it per wanted grasp that end the placement rounds (the ranker picks among them).
    region_candidates: int = 2
    #: With a region: its grasps are tested in the strict six-direction hold test (``graspkit.metrics.simulate``,
    #: stopping early), best ranked first, in rounds of sampling (``sample_validated``) until n hold or this many rounds
    #: are spent; those that hold come first, then those that dropped (``holds[strict]`` 1, 0). 0: no physics, the
    #: ranking alone (in-region candidates hold 18-53 % on a drill's grip and a mug's handle).
    region_hold_rounds: int = 3
    #: With a region: how the hands placed on it are made. "even": each chord's roll whose closed hand surrounds the
    #: object most evenly (all eight rolls closed), by the synthesizer's closing; "fast": the roll whose open
    #: pre-shape penetrates least, closed once in the refinement's graded steps; "auto": "fast" when the hold test
    #: judges the grasps, "even" when nothing does (more of them in the region: the drill's grip 90 against 70 %).
    region_placement: str = "auto"
    #: "auto": with refined grasps and no region, type or approach asked, look for a handle (``graspkit.grasp.handles.find_handle``: a
    #: bar a hand wraps, long enough, that is not the whole object: a hammer's, a pan's, a jug's) and grasp it as a
    #: region (its hold test included); the whole object when none is found or no grasp reaches it. "off": do not look.
    handles: str = "auto"
    #: The direction the hand moves in to the object, the way its palm faces (x, y, z; or top, bottom, side with
    #: ``up``, default z): only grasps whose palm normal is within ``approach_deg`` of it; "": any.
    approach: str = ""
    #: With ``approach``: the cone's half-angle, degrees.
    approach_deg: float = 45.0
    #: With ``approach``: draws per wanted grasp, beyond the others (a 45-degree cone is about 15 % of directions).
    approach_oversample: int = 8
    #: Rank last the refined grasps with a fingertip inside an enclosed cavity (a cup's or a pan's inside) or the palm
    #: facing into an opening (a claw over a rim), found from the object's shape alone
    #: (``graspkit.grasp.patterns.cavity_patterns``), as ``up`` ranks hands from below last.
    demote_cavity: bool = True
    #: Sampling temperature of the prior (DVQ-VAE) or scale of the latent (CVAE).
    temperature: float = 1.0
    #: SDF grid resolution of the refinement, nodes a side.
    sdf_resolution: int = 64
    #: The SDF grid is exact within this distance of the surface, metres, a lower bound beyond (None: exact everywhere).
    sdf_band_m: float | None = 0.02
    #: Surface points of the object the models see (they were trained on 1024).
    points: int = 1024
    #: Seed of the point sampling and of the draws.
    seed: int = 0
    #: "right" or "left" (``graspkit.grasp.types.SIDES``).
    side: str = "right"

    def __post_init__(self):
        self.side, self.up = check_side(self.side), check_up(self.up)
        if self.retrieve < 0:
            raise InputError(f"retrieve must be 0 or more, not {self.retrieve}")
        if self.approach:
            from graspkit.grasp.region import approach_direction

            approach_direction(self.approach, self.up)  # checked here, used by the sampler
        if self.handles not in ("auto", "off"):
            raise InputError(f"handles must be auto or off, not {self.handles!r}")
        if self.region_placement not in ("auto", "even", "fast"):
            raise InputError(f"region_placement must be auto, even or fast, not {self.region_placement!r}")
        if self.region_hold_rounds < 0:
            raise InputError(f"region_hold_rounds must be 0 or more, not {self.region_hold_rounds}")
        if self.n < 1 or self.oversample < 1:
            raise InputError(f"n and oversample must be at least 1, not {self.n} and {self.oversample}")


@dataclass
class SampleResult:
    """grasps : GraspSet (K, 61) in the asset's frame; seconds : per stage; model : name, kind and card of the model."""

    grasps: object
    seconds: dict = field(default_factory=dict)
    model: dict = field(default_factory=dict)
