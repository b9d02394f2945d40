"""design-v2 extends design-v1: the shipped campaign's first design keeps every packing (same point, same
DEM seed, same scenario fingerprint, so its results come from the store without DEM) and the second adds
only bimodal points (the family it densifies)."""

from pathlib import Path

from gravelbed.workflows.campaign.design import load_design
from gravelbed.workflows.campaign.runner import plan_campaign

CAMPAIGN = Path(__file__).resolve().parents[1] / "python" / "gravelbed" / "data" / "campaign"


def test_design_v2_keeps_every_packing_of_design_v1_and_adds_bimodal_points(tmp_path):
    _, v1 = plan_campaign(load_design(CAMPAIGN / "design-v1.toml"), tmp_path / "v1")
    _, v2 = plan_campaign(load_design(CAMPAIGN / "design-v2.toml"), tmp_path / "v2")
    cols = ["packing_id", "seed", "fingerprint", "friction", "protocol"]
    both = v1[cols].merge(v2[cols], on="packing_id", suffixes=("_1", "_2"), how="left")
    assert len(both) == len(v1) == 384
    for c in cols[1:]:
        assert (both[f"{c}_1"] == both[f"{c}_2"]).all(), c
    added = v2[~v2["packing_id"].isin(v1["packing_id"])]
    assert len(added) == 128 and set(added["family"]) == {"bimodal"}
    assert not set(added["fingerprint"]) & set(v1["fingerprint"])
    # the new points fill the same (d/D, fines fraction) box as design-v1's bimodal points
    old = v1[v1["family"] == "bimodal"]
    for p, (lo, hi) in {"param_size_ratio": (0.1, 0.5), "param_fines_fraction": (0.0, 0.45)}.items():
        assert added[p].min() >= lo and added[p].max() <= hi
        assert abs(added[p].median() - old[p].median()) < 0.25 * (old[p].max() - old[p].min())
