"""The start of the strict hold test, contact by contact: how many contact points the static hand's pieces make with the
object's convex pieces, how deep they are and what force they carry, and where the object goes. A diagnostic for
candidates that fail the hold test. Prints JSON.

    python benchmarks/strict_contacts.py OBJECT HAND [--steps 60] [--gravity 0,0,-1]

OBJECT: a mesh (metres, or with the usual unit detection); HAND: a hand mesh in the same frame (e.g. from
``graspkit synth --hand-meshes``). Uses the strict scene's constants from ``graspkit.metrics.simulate``.
"""

from __future__ import annotations

import argparse
import json
import tempfile

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("object")
    ap.add_argument("hand")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--gravity", default="0,0,-1", help="Gravity direction (x,y,z).")
    args = ap.parse_args()
    import graspkit.metrics.simulate as S
    from graspkit.geometry.meshio import load_mesh

    obj = load_mesh(args.object, units="auto").require_mesh()
    hand = load_mesh(args.hand, units="auto").require_mesh()
    with tempfile.TemporaryDirectory() as tmp:
        dec = S.ObjectDecomposition(np.asarray(obj.vertices), np.asarray(obj.faces), tmp)
        hv, hf = np.asarray(hand.vertices, dtype=np.float64), np.asarray(hand.faces)
        hand_bodies = S.strict_hand(hv, hf, dec)  # the strict test's hand: convex links, or mesh pieces for other meshes
        pb = S._pybullet()
        cid = pb.connect(pb.DIRECT)
        try:
            g = tuple(float(x) for x in args.gravity.split(","))
            body = S.build_scene(cid, hv, hf, dec, g, S.STRICT_FRICTION, S.STRICT_FRICTION, **hand_bodies)
            start = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
            rows = []
            for k in range(args.steps):
                pb.stepSimulation(physicsClientId=cid)
                cps = pb.getContactPoints(bodyA=body, physicsClientId=cid)
                pos = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
                depth = np.array([-c[8] for c in cps]) * 1000  # mm, positive: penetrating
                force = np.array([c[9] for c in cps])
                net = np.sum([np.array(c[7]) * c[9] for c in cps], axis=0) if cps else np.zeros(3)
                rows.append({"step": k + 1, "displacement_mm": float(np.linalg.norm(pos - start) * 1000), "contacts": len(cps),
                             "hand_pieces_touching": len({c[2] for c in cps}),
                             "max_depth_mm": float(depth.max()) if len(cps) else 0.0, "normal_force_sum_n": float(force.sum()),
                             "net_normal_force_n": float(np.linalg.norm(net))})
        finally:
            pb.disconnect(cid)
    print(json.dumps({"object": args.object, "hand": args.hand, "hand_bodies": {k: len(v) for k, v in hand_bodies.items()}, "steps": rows}, indent=1))


if __name__ == "__main__":
    main()
