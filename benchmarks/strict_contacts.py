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
    from graspkit.meshio import load_mesh

    obj = load_mesh(args.object, units="auto").require_mesh()
    hand = load_mesh(args.hand, units="auto").require_mesh()
    with tempfile.TemporaryDirectory() as tmp:
        dec = S.ObjectDecomposition(np.asarray(obj.vertices), np.asarray(obj.faces), tmp)
        hv, hf = np.asarray(hand.vertices, dtype=np.float64), np.asarray(hand.faces)
        pieces = S.pieces_in_reach(hf, hv, dec)
        pb = S._pybullet()
        cid = pb.connect(pb.DIRECT)
        try:
            pb.setPhysicsEngineParameter(fixedTimeStep=S.TIME_STEP_S, numSolverIterations=S.SOLVER_ITERATIONS, physicsClientId=cid)
            g = np.array([float(x) for x in args.gravity.split(",")])
            pb.setGravity(*(S.GRAVITY_MS2 * g / np.linalg.norm(g)).tolist(), physicsClientId=cid)
            for f in pieces:
                used, local = np.unique(f, return_inverse=True)
                sh = pb.createCollisionShape(pb.GEOM_MESH, vertices=hv[used].tolist(), indices=local.astype(np.int32).reshape(-1).tolist(),
                                             flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=cid)
                b = pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=sh, physicsClientId=cid)
                pb.changeDynamics(b, -1, lateralFriction=S.STRICT_FRICTION, restitution=S.HAND_RESTITUTION, physicsClientId=cid)
            osh = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(dec.path), physicsClientId=cid)
            body = pb.createMultiBody(baseMass=S.OBJECT_MASS_KG, baseCollisionShapeIndex=osh, basePosition=dec.center.tolist(),
                                      physicsClientId=cid)
            pb.changeDynamics(body, -1, lateralFriction=S.STRICT_FRICTION, restitution=S.OBJECT_RESTITUTION, physicsClientId=cid)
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
    print(json.dumps({"object": args.object, "hand": args.hand, "pieces": len(pieces), "steps": rows}, indent=1))


if __name__ == "__main__":
    main()
