"""A seeded corpus of malformed and hostile mesh files, with good controls, for the fuzz tests (tests/test_fuzz.py).

``make_corpus(folder, seed, copies)`` writes ``copies`` variants of every kind below (each variant its own seeded
geometry) and returns ``{file name: expectation}``: "good" (must be processed), "bad" (must fail with a one-line
reason, never be reported ok) or "either" (legitimate either way, e.g. a non-manifold mesh; must not crash).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh


def _box(rng) -> trimesh.Trimesh:
    ext = rng.uniform(0.03, 0.09, 3)
    return trimesh.creation.box(ext)


def _sphere(rng) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=2, radius=float(rng.uniform(0.02, 0.05)))


def _obj_text(v, f, one_based=True) -> str:
    off = 1 if one_based else 0
    return "".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in v) + "".join(f"f {a + off} {b + off} {c + off}\n" for a, b, c in f)


def _ply_binary(v, f, endian="<", vertex_count=None, face_count=None) -> bytes:
    name = "binary_little_endian" if endian == "<" else "binary_big_endian"
    head = (f"ply\nformat {name} 1.0\nelement vertex {len(v) if vertex_count is None else vertex_count}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(f) if face_count is None else face_count}\nproperty list uchar int vertex_indices\nend_header\n")
    body = np.asarray(v, dtype=f"{endian}f4").tobytes()
    for tri in np.asarray(f):
        body += struct.pack(f"{endian}B3i", 3, *[int(i) for i in tri])
    return head.encode() + body


def _ply_ascii(v, f) -> str:
    head = f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\nelement face {len(f)}\n" \
           "property list uchar int vertex_indices\nend_header\n"
    return head + "".join(f"{x} {y} {z}\n" for x, y, z in v) + "".join(f"3 {a} {b} {c}\n" for a, b, c in f)


def _glb(mesh) -> bytes:
    return trimesh.Scene(mesh).export(file_type="glb")


def _gltf_missing_buffer(mesh) -> str:
    """A .gltf whose geometry lives in an external .bin that is not there."""
    doc = json.loads(trimesh.Scene(mesh).export(file_type="gltf")["model.gltf"])
    for b in doc.get("buffers", []):
        b["uri"] = "missing_buffer.bin"
    return json.dumps(doc)


def kinds() -> dict[str, tuple[str, str, Callable]]:
    """kind -> (suffix, expectation, writer(rng) -> bytes | str)."""
    def box_v_f(rng):
        m = _box(rng)
        return np.asarray(m.vertices), np.asarray(m.faces)

    def nonmanifold(rng):
        a, b = _box(rng), _box(rng)
        b.apply_translation([a.extents[0] / 2 + b.extents[0] / 2, 0, 0])  # sharing a face plane: touching boxes
        return _obj_text(*[np.asarray(x) for x in (trimesh.util.concatenate([a, b]).vertices, trimesh.util.concatenate([a, b]).faces)])

    def scaled(k):
        return lambda rng: _obj_text(np.asarray(_box(rng).vertices) * k, np.asarray(_box(rng).faces))

    def offset(k):
        def w(rng):
            v, f = box_v_f(rng)
            return _obj_text(v + k, f)
        return w

    def with_value(val):
        def w(rng):
            v, f = box_v_f(rng)
            v = v.copy()
            v[int(rng.integers(len(v)))] = val
            return _obj_text(v, f)
        return w

    def ply_index(bad):
        def w(rng):
            v, f = box_v_f(rng)
            f = f.copy()
            f[int(rng.integers(len(f))), 0] = bad(len(v))
            return _ply_binary(v, f)
        return w

    def obj_index(bad):
        def w(rng):
            v, f = box_v_f(rng)
            text = _obj_text(v, f)
            return text + f"f 1 2 {bad(len(v))}\n"
        return w

    def truncated(frac):
        def w(rng):
            data = _ply_binary(*box_v_f(rng))
            head = data.index(b"end_header\n") + len(b"end_header\n")
            return data[: head + int((len(data) - head) * frac)]
        return w

    def degenerate(rng):
        t = rng.uniform(0, 0.05, (30, 1))
        v = np.hstack([t, 2 * t, 3 * t])  # every vertex on one line
        f = np.array([[i, i + 1, i + 2] for i in range(28)])
        return _obj_text(v, f)

    def open_mesh(rng):
        v, f = box_v_f(rng)
        return _obj_text(v, f[:-2])

    def point_cloud(rng):
        v = rng.uniform(-0.05, 0.05, (50, 3))
        return "ply\nformat ascii 1.0\nelement vertex 50\nproperty float x\nproperty float y\nproperty float z\nend_header\n" + \
            "".join(f"{x} {y} {z}\n" for x, y, z in v)

    def random_bytes(rng):
        return rng.integers(0, 256, int(rng.integers(1, 4000)), dtype=np.uint8).tobytes()

    def stl_wrong_count(rng):
        data = trimesh.exchange.stl.export_stl(_box(rng))
        return data[:80] + struct.pack("<I", 10**6) + data[84:]

    def obj_missing_mtl(rng):
        v, f = box_v_f(rng)
        return "mtllib nowhere.mtl\nusemtl skin\n" + _obj_text(v, f)

    def huge_header(rng):
        v, f = box_v_f(rng)
        return _ply_binary(v, f, vertex_count=10**9)

    def text_garbage(rng):
        return "".join(rng.choice(list("vf 0123456789.-/#\n"), 500))

    good_obj = lambda rng: _obj_text(*box_v_f(rng))  # noqa: E731
    return {
        # good controls
        "box_obj": (".obj", "good", good_obj),
        "sphere_ply_ascii": (".ply", "good", lambda rng: _ply_ascii(np.asarray(_sphere(rng).vertices), np.asarray(_sphere(rng).faces))),
        "sphere_ply_binary": (".ply", "good", lambda rng: _ply_binary(np.asarray(_sphere(rng).vertices), np.asarray(_sphere(rng).faces))),
        "box_stl": (".stl", "good", lambda rng: trimesh.exchange.stl.export_stl(_box(rng))),
        "box_glb": (".glb", "good", lambda rng: _glb(_box(rng))),
        "box_off": (".off", "good", lambda rng: _box(rng).export(file_type="off")),
        "unicode_name_tasse_ü": (".obj", "good", good_obj),
        "spaces in name": (".obj", "good", good_obj),
        "box_obj_missing_mtl": (".obj", "good", obj_missing_mtl),
        "big_endian_ply": (".ply", "either", lambda rng: _ply_binary(*box_v_f(rng), endian=">")),
        # legitimate either way
        "nonmanifold_touching_boxes": (".obj", "either", nonmanifold),
        "open_box": (".obj", "either", open_mesh),
        # bad
        "empty_obj": (".obj", "bad", lambda rng: b""),
        "empty_ply": (".ply", "bad", lambda rng: b""),
        "empty_stl": (".stl", "bad", lambda rng: b""),
        "empty_glb": (".glb", "bad", lambda rng: b""),
        "random_obj": (".obj", "bad", random_bytes),
        "random_ply": (".ply", "bad", random_bytes),
        "random_stl": (".stl", "bad", random_bytes),
        "random_glb": (".glb", "bad", random_bytes),
        "random_off": (".off", "bad", random_bytes),
        "text_garbage_obj": (".obj", "bad", text_garbage),
        "ply_negative_index": (".ply", "bad", ply_index(lambda n: -1)),
        "ply_index_past_end": (".ply", "bad", ply_index(lambda n: n + 5)),
        "obj_index_zero": (".obj", "bad", obj_index(lambda n: 0)),
        "obj_index_past_end": (".obj", "bad", obj_index(lambda n: n + 7)),
        "ply_truncated_10": (".ply", "bad", truncated(0.1)),
        "ply_truncated_50": (".ply", "bad", truncated(0.5)),
        "ply_truncated_95": (".ply", "bad", truncated(0.95)),
        "ply_header_1e9_vertices": (".ply", "bad", huge_header),
        "stl_wrong_count": (".stl", "bad", stl_wrong_count),
        "nan_vertex": (".obj", "bad", with_value(np.nan)),
        "inf_vertex": (".obj", "bad", with_value(np.inf)),
        "coords_1e30": (".obj", "bad", scaled(1e30)),
        "offset_1e12": (".obj", "bad", offset(1e12)),
        "size_1e-9": (".obj", "bad", scaled(1e-9 / 0.05)),
        "all_degenerate_faces": (".obj", "bad", degenerate),
        "point_cloud_ply": (".ply", "bad", point_cloud),
        "gltf_missing_buffer": (".gltf", "bad", lambda rng: _gltf_missing_buffer(_box(rng))),
    }


def make_corpus(folder: str | Path, seed: int = 0, copies: int = 6) -> dict[str, str]:
    """Write ``copies`` variants of every kind into ``folder``; returns {file name: "good" | "bad" | "either"}."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    out = {}
    for kind, (suffix, expect, write) in kinds().items():
        for c in range(copies):
            data = write(rng)
            name = f"{kind}_{c}{suffix}"
            (folder / name).write_bytes(data.encode() if isinstance(data, str) else data)
            out[name] = expect
    return out
