"""config
======

How grasp synthesis makes and validates candidates (``SynthConfig``) and what it returns (``SynthResult``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from graspkit.grasp.closing import CloseConfig
from graspkit.grasp.synth.placement import PlaceConfig
from graspkit.grasp.types import check_side, check_up


@dataclass
class SynthConfig:
    """How candidates are made and validated (the optimiser's defaults tuned on training objects)."""

    #: "close": antipodal / palm-first placement, approach and closing (``graspkit.grasp.closing``, GraspIt's
    #: auto-grasp); "optimize": the energy optimiser below.
    method: str = "close"
    #: Closing (squeeze, pre-shape, steps) and placement (chords, rolls) of the "close" method; dicts are accepted.
    close: CloseConfig = field(default_factory=CloseConfig)
    place: PlaceConfig = field(default_factory=PlaceConfig)
    #: A closed candidate goes to physics only if its thumb and at least this many links touch the object.
    min_touching_links: int = 3
    #: Adam iterations.
    iterations: int = 300
    #: Initial Adam learning rate (radians for rotations and pose; translation is optimised in decimetres).
    lr: float = 0.01
    #: Energy weights.
    w_dis: float = 5.0
    w_fc: float = 20.0
    w_pen: float = 2.0
    w_opn: float = 0.5
    w_spen: float = 1.0
    w_lim: float = 200.0
    w_prior: float = 0.5
    #: Contact target: SDF at the contacts, mm (negative: inside; a 1.5 mm squeeze, the notes advise 2-5 mm "tightening",
    #: since the physics test holds the hand static and only pre-squeezed contacts press on the object).
    contact_target_mm: float = -1.5
    #: Standard deviation of the type prior around the canonical pose, radians (notes: 0.15-0.3).
    prior_sigma_rad: float = 0.3
    #: Annealed exploration noise: initial std (radians) and the fraction of iterations it lasts.
    noise_std: float = 0.01
    noise_frac: float = 0.5
    #: Object SDF grid resolution (cells per axis) and margin, metres.
    sdf_resolution: int = 64
    sdf_margin: float = 0.05
    #: Hand vertices used for penetration (every k-th vertex) and object surface samples.
    hand_stride: int = 2
    object_points: int = 1024
    #: Initial palm stand-off from the hull, metres, and pose noise, radians.
    init_standoff_m: float = 0.015
    init_pose_noise: float = 0.1
    #: Acceptance: deepest hand vertex inside the object (cm), exact penetration volume (cm^3), strict hold test.
    max_depth_cm: float = 0.3
    max_volume_cm3: float = 2.0
    require_hold: bool = True
    #: No grasp type may make up more than this share of an object's validated grasps (diversity: thin objects
    #: would otherwise give mostly lateral pinches); the surplus with the largest displacement is dropped.
    max_type_share: float = 0.5
    #: Grasp types drawn for this object (None: from its size, see ``types_for_object``).
    grasp_types: tuple[str, ...] | None = None
    #: "z" or "y": the asset stands upright on this axis, and grasps whose hand centroid lies in the lowest
    #: ``low_fraction`` of its height are turned down ("from_below", before physics); "none": any grasp.
    up: str = "none"
    #: "right" or "left": a left hand's grasps are the right hand's grasps of the mirrored object, mirrored
    #: (``graspkit.hand.mirror``).
    side: str = "right"
    low_fraction: float = 0.15

    def __post_init__(self):
        self.up, self.side = check_up(self.up), check_side(self.side)
        if isinstance(self.close, dict):
            self.close = CloseConfig(**self.close)
        if isinstance(self.place, dict):
            self.place = PlaceConfig(**self.place)


@dataclass
class SynthResult:
    """Optimised and validated grasps of one object."""

    grasps: object  # GraspSet of the accepted grasps (metrics inside)
    n_candidates: int
    n_accepted: int
    reject_reasons: dict = field(default_factory=dict)
    seconds_optimise: float = 0.0
    seconds_validate: float = 0.0
    all_grasps: object | None = None  # every candidate, accepted or not, with an "accepted" metric
    rounds: int = 1  # rounds of candidates made (``synthesize_rounds``)

    @property
    def n_validated(self) -> int:
        """Candidates that passed validation: the accepted ones plus the surplus ``synthesize_rounds`` left out."""
        return self.n_accepted + self.reject_reasons.get("surplus", 0)
