"""graspkit.nn.layers: quantizer, hierarchy maps, point transformer, PixelCNN masks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspkit.geometry.voxel import point_hierarchy
from graspkit.nn.layers import GatedPixelCNN, Hierarchy, MeshUFormer, PointTransformerLayer, VectorQuantizer, gather, scatter_mean


@pytest.fixture(autouse=True)
def _torch_seed():
    torch.manual_seed(0)


def test_quantizer_straight_through_gradient():
    vq = VectorQuantizer(8, 4)
    vq.eval()  # no EMA update: the codes stay what they are
    z = torch.randn(16, 4, requires_grad=True)
    q = vq(z)
    assert torch.allclose(q.quantized, vq.embed[q.indices], atol=1e-6)  # the forward value is the code
    w = torch.randn(16, 4)
    (q.quantized * w).sum().backward()
    assert torch.allclose(z.grad, w)  # the gradient passes straight through to the encoder output


def test_quantizer_kmeans_init_and_ema_move_codes_to_their_means():
    vq = VectorQuantizer(2, 2, decay=0.5, kmeans_iters=10, dead_threshold=0.0)
    centres = torch.tensor([[5.0, 0.0], [-5.0, 0.0]])
    z = torch.cat([centres[0] + 0.1 * torch.randn(50, 2), centres[1] + 0.1 * torch.randn(50, 2)])
    vq.train()
    for _ in range(20):
        q = vq(z)
    codes = vq.embed[vq.embed[:, 0].argsort(descending=True)]
    assert torch.allclose(codes, torch.stack([z[:50].mean(0), z[50:].mean(0)]), atol=0.05)
    assert float(q.perplexity) == pytest.approx(2.0, abs=1e-3)  # both codes used equally
    assert q.loss.item() == pytest.approx(0.25 * ((z - vq.embed[q.indices]) ** 2).mean().item(), rel=1e-4)


def test_quantizer_restarts_dead_codes_on_batch_vectors():
    vq = VectorQuantizer(4, 2, decay=0.5, dead_threshold=0.1)
    vq.train()
    vq(torch.zeros(8, 2))  # k-means on one point: every code at 0
    vq.embed[1:] = 100.0  # three codes far from every input: never chosen
    vq.embed_avg[1:] = 100.0
    z = torch.randn(64, 2)
    for _ in range(6):
        vq(z)
    assert int(vq.restarts) >= 3
    # a restarted code is a batch vector, near the data again
    assert torch.cdist(vq.embed, z).min(1).values.max() < 1.0


def test_scatter_mean_and_gather_match_a_loop():
    g = torch.Generator().manual_seed(1)
    x = torch.randn(50, 3, generator=g)
    idx = torch.randint(0, 7, (50,), generator=g)
    out = scatter_mean(x, idx, 9)
    for m in range(9):
        rows = [x[i] for i in range(50) if idx[i] == m]
        want = torch.stack(rows).mean(0) if rows else torch.zeros(3)
        assert torch.allclose(out[m], want, atol=1e-6)
    back = gather(out, idx)
    for i in range(50):
        assert torch.equal(back[i], out[idx[i]])


def _cloud(n=300, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return (p * 0.05).astype(np.float32), p.astype(np.float32)  # a 5 cm sphere and its normals


def test_point_hierarchy_levels_nest():
    pts, _ = _cloud()
    h = point_hierarchy(pts, k=8)
    assert h["sizes"][0] == 300 and h["sizes"][0] > h["sizes"][1] > h["sizes"][2]
    for lv, a in enumerate(h["assign"]):
        assert a.min() == 0 and a.max() == h["sizes"][lv + 1] - 1  # every coarse point has a fine one
    for lv, k in enumerate(h["knn"]):
        assert k.shape == (h["sizes"][lv], 8) and (k[:, 0] == np.arange(h["sizes"][lv])).all()  # itself first


def test_position_encoding_invariant_to_rigid_motion():
    from graspkit.nn.schedule import random_rotations

    pts, nrm = _cloud()
    h = point_hierarchy(pts, k=16)
    knn = torch.as_tensor(h["knn"][0])
    p, n = torch.as_tensor(pts, dtype=torch.float64), torch.as_tensor(nrm, dtype=torch.float64)
    R = random_rotations(1, torch.Generator().manual_seed(3), torch.float64)[0]
    t = torch.tensor([0.3, -0.1, 0.2], dtype=torch.float64)
    a = PointTransformerLayer.encoding_inputs(p, n, knn)
    b = PointTransformerLayer.encoding_inputs(p @ R.T + t, n @ R.T, knn)
    assert torch.allclose(a, b, atol=1e-9)
    # and the angle is that of p_ij to n_i: a neighbour straight along the normal is at angle 0
    q = torch.tensor([[0.0, 0, 0], [0, 0, 0.01]], dtype=torch.float64)
    nn_ = torch.tensor([[0.0, 0, 1], [0, 0, 1]], dtype=torch.float64)
    enc = PointTransformerLayer.encoding_inputs(q, nn_, torch.tensor([[0, 1], [1, 0]]))
    assert enc[0, 1, 0].item() == pytest.approx(0.01) and enc[0, 1, 1].item() == pytest.approx(0.0, abs=2e-3)
    assert enc[1, 1, 1].item() == pytest.approx(np.pi, abs=2e-3)


def test_mesh_uformer_batches_like_single_samples():
    clouds = [_cloud(200, s) for s in range(3)]
    hiers = [point_hierarchy(c[0], k=8) for c in clouds]
    net = MeshUFormer(6, (16, 24, 32), decode=True).eval()

    def run(idx):
        P = torch.as_tensor(np.stack([clouds[i][0] for i in idx]))
        N = torch.as_tensor(np.stack([clouds[i][1] for i in idx]))
        h = Hierarchy.collate(P, N, [hiers[i]["assign"] for i in idx], [hiers[i]["knn"] for i in idx])
        return net(torch.cat([P, N], -1).reshape(-1, 6), h)

    with torch.no_grad():
        fa, ga = run([0, 1, 2])
        for i in range(3):
            f1, g1 = run([i])
            assert torch.allclose(ga[i], g1[0], atol=1e-5)
            assert torch.allclose(fa[200 * i:200 * (i + 1)], f1, atol=1e-5)
    assert fa.shape == (600, 16) and ga.shape == (3, 64)


def test_pixelcnn_no_cell_sees_a_later_one():
    given = torch.zeros(3, 3, dtype=torch.bool)
    given[:, 0] = True
    net = GatedPixelCNN(K=10, n_classes=5, grid=(3, 3), dim=16, layers=4, given=given).eval()
    g = torch.Generator().manual_seed(0)
    grid = torch.randint(0, 5, (4, 3, 3), generator=g)
    label = torch.randint(0, 5, (4,), generator=g)
    base = net(grid, label)
    order = [(i, j) for i in range(3) for j in range(3)]
    for k, (i, j) in enumerate(order):
        changed = grid.clone()
        changed[:, i, j] = (changed[:, i, j] + 1) % 5
        out = net(changed, label)
        for m, (a, b) in enumerate(order):
            same = torch.allclose(out[:, :, a, b], base[:, :, a, b], atol=1e-6)
            if m <= k:
                assert same, f"cell {(a, b)} sees cell {(i, j)}"
        # the cell right after it does see it (the mask is not empty)
        if k + 1 < len(order):
            a, b = order[k + 1]
            assert not torch.allclose(out[:, :, a, b], base[:, :, a, b], atol=1e-6)


def test_pixelcnn_sampling_keeps_given_cells_and_stays_in_the_vocabulary():
    given = torch.zeros(3, 3, dtype=torch.bool)
    given[:, 0] = True
    net = GatedPixelCNN(K=7, n_classes=5, grid=(3, 3), dim=16, layers=3, given=given).eval()
    start = torch.zeros(6, 3, 3, dtype=torch.long)
    start[:, :, 0] = 4
    out = net.sample(start, torch.full((6,), 4), generator=torch.Generator().manual_seed(0))
    assert (out[:, :, 0] == 4).all()
    assert out.min() >= 0 and out.max() < 7
    again = net.sample(start, torch.full((6,), 4), generator=torch.Generator().manual_seed(0))
    assert torch.equal(out, again)


@torch.no_grad()
def sample_full(net: GatedPixelCNN, grid: torch.Tensor, label: torch.Tensor, temperature: float, generator) -> torch.Tensor:
    """PixelCNN sampling the plain way: the whole network on every row and the whole grid for each cell."""
    grid = grid.clone()
    for i, j in [(i, j) for i in range(3) for j in range(3) if not net.given[i, j]]:
        logits = net(grid, label)[:, :, i, j] / temperature
        grid[:, i, j] = torch.multinomial(torch.softmax(logits, dim=1), 1, generator=generator)[:, 0]
    return grid


def test_pixelcnn_sampling_once_per_prefix_draws_as_the_whole_network_does():
    """``sample`` runs the network once per distinct (label, earlier cells) and on rows 0..i only: the draws are
    those of the whole network on every row (``sample_full``), and the first cell is computed once per label."""
    torch.manual_seed(0)
    given = torch.zeros(3, 3, dtype=torch.bool)
    given[:, 0] = True
    net = GatedPixelCNN(K=3, n_classes=4, grid=(3, 3), dim=16, layers=3, given=given).eval()
    label = torch.tensor([1] * 40 + [3] * 24)
    start = torch.zeros(64, 3, 3, dtype=torch.long)
    start[:, :, 0] = label[:, None]
    rows = []
    features = net._features
    net._features = lambda grid, lab: rows.append(tuple(grid.shape)) or features(grid, lab)
    for seed in range(4):
        for temperature in (1.0, 0.5):
            rows.clear()
            fast = net.sample(start, label, temperature, torch.Generator().manual_seed(seed))
            assert rows[0] == (2, 1, 3)  # the first cell: once per label, on row 0 alone
            assert len(rows) == 6 and sum(r[0] * r[1] for r in rows) < 0.6 * 6 * 64 * 3  # grid rows through the network
            full = sample_full(net, start, label, temperature, torch.Generator().manual_seed(seed))
            assert torch.equal(fast, full)
    assert len(torch.unique(fast.reshape(64, 9), dim=0)) > 8  # the draws differ, not one grid repeated


def test_pointnet_without_gradients_runs_in_chunks_with_the_same_result():
    from graspkit.nn.layers import PointNet

    torch.manual_seed(0)
    net = PointNet(3, (64, 128), 32)
    x = torch.randn(3 * PointNet.CHUNK + 5, 200, 3)  # chunks of 16 and a last one of 5
    with torch.no_grad():
        chunked = net(x)
    at_once = net(x).detach()  # gradients on: the whole batch in one pass
    assert chunked.shape == (len(x), 32)
    torch.testing.assert_close(chunked, at_once, rtol=1e-6, atol=1e-6)
    # each row is its own sample's: the max-pool never mixes samples across a chunk's edge
    with torch.no_grad():
        torch.testing.assert_close(net(x[17:18]), chunked[17:18], rtol=1e-6, atol=1e-6)
