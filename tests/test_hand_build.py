"""The committed hand asset matches a fresh build from anny (run with -m asset; needs graspkit[anny], ~3 min cold)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.asset


def test_committed_asset_matches_fresh_build():
    pytest.importorskip("anny", reason="install graspkit[anny] to rebuild the hand asset")
    from graspkit.hand.asset import load_bundled_asset
    from graspkit.hand.build import build_hand_asset

    fresh, committed = build_hand_asset(), load_bundled_asset()
    for k in ("v_template", "weights", "shapedirs", "j_template", "jointdirs", "joint_frames", "limits"):
        assert np.allclose(getattr(fresh, k), getattr(committed, k), atol=1e-6), k  # the asset stores float32
    for k in ("faces", "tips", "parts", "contact_prior"):
        assert np.array_equal(getattr(fresh, k), getattr(committed, k)), k
    assert fresh.meta["canonical_poses_deg"] == committed.meta["canonical_poses_deg"]
