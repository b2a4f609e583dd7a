"""A glTF binary reader for the tests, independent of the writer (graspkit writes with pygltflib; this parses the
GLB container and the accessors with struct and numpy, and skins by the glTF 2.0 specification, section 3.7.3)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

COMPONENT = {5126: np.float32, 5123: np.uint16, 5125: np.uint32, 5121: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def read_glb(path: str | Path) -> tuple[dict, bytes]:
    """(JSON document, BIN chunk) of a .glb."""
    data = Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    n, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    doc = json.loads(data[20:20 + n])
    m, kind2 = struct.unpack_from("<I4s", data, 20 + n)
    assert kind2 == b"BIN\x00"
    return doc, data[28 + n:28 + n + m]


def accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """(count, width) array of accessor ``index`` (MAT4: (count, 4, 4) in column-vector form)."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(COMPONENT[acc["componentType"]]).newbyteorder("<")
    width = WIDTH[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    a = np.frombuffer(blob, dtype=dtype, count=acc["count"] * width, offset=start).reshape(acc["count"], width)
    if acc["type"] == "MAT4":
        return a.reshape(-1, 4, 4).transpose(0, 2, 1)  # stored column-major
    return a


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    m[:3, :3] = _quat_matrix(node.get("rotation", [0, 0, 0, 1])) * np.asarray(node.get("scale", [1, 1, 1]))[None]
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def world_matrices(doc: dict, scene: int) -> dict[int, np.ndarray]:
    """Node index -> world matrix for the nodes of one scene."""
    out: dict[int, np.ndarray] = {}

    def walk(i: int, parent: np.ndarray) -> None:
        out[i] = parent @ local_matrix(doc["nodes"][i])
        for c in doc["nodes"][i].get("children", []):
            walk(c, out[i])

    for r in doc["scenes"][scene]["nodes"]:
        walk(r, np.eye(4))
    return out


def skinned_meshes(path: str | Path, scene: int = 0) -> list[dict]:
    """Every skinned mesh of a scene, posed as a glTF viewer poses it: {"name", "vertices" (V, 3), "faces" (F, 3),
    "joint_names"}."""
    doc, blob = read_glb(path)
    world = world_matrices(doc, scene)
    out = []
    for i in world:
        node = doc["nodes"][i]
        if "skin" not in node:
            continue
        skin = doc["skins"][node["skin"]]
        ibm = accessor(doc, blob, skin["inverseBindMatrices"]).astype(np.float64)
        joint_mats = np.stack([world[j] @ ibm[k] for k, j in enumerate(skin["joints"])])  # (N, 4, 4)
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        pos = accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
        joints = accessor(doc, blob, prim["attributes"]["JOINTS_0"]).astype(np.int64)
        weights = accessor(doc, blob, prim["attributes"]["WEIGHTS_0"]).astype(np.float64)
        blended = np.einsum("vk,vkij->vij", weights, joint_mats[joints])
        verts = np.einsum("vij,vj->vi", blended[:, :3, :3], pos) + blended[:, :3, 3]
        faces = accessor(doc, blob, prim["indices"]).reshape(-1, 3)
        out.append({"name": node.get("name"), "vertices": verts, "faces": faces, "weights": weights,
                    "joint_names": [doc["nodes"][j]["name"] for j in skin["joints"]]})
    return out
