"""design-v3 extends design-v2: every packing of design-v2 is kept (same point, DEM seed and scenario
fingerprint, so its results come from the store without DEM) and the new family only adds bimodal mixtures
inside the corner it targets (d/D 0.15-0.35, 15-45 % fines)."""

from pathlib import Path

from gravelbed.workflows.campaign.design import load_design
from gravelbed.workflows.campaign.runner import plan_campaign

CAMPAIGN = Path(__file__).resolve().parents[1] / "python" / "gravelbed" / "data" / "campaign"


def test_design_v3_keeps_every_packing_of_design_v2_and_adds_corner_mixtures(tmp_path):
    _, v2 = plan_campaign(load_design(CAMPAIGN / "design-v2.toml"), tmp_path / "v2")
    _, v3 = plan_campaign(load_design(CAMPAIGN / "design-v3.toml"), tmp_path / "v3")
    cols = ["packing_id", "seed", "fingerprint", "friction", "protocol", "in_budget"]
    both = v2[cols].merge(v3[cols], on="packing_id", suffixes=("_2", "_3"), how="left")
    assert len(both) == len(v2) == 512
    for c in cols[1:]:
        assert (both[f"{c}_2"] == both[f"{c}_3"]).all(), c
    added = v3[~v3["packing_id"].isin(v2["packing_id"])]
    assert len(added) == 128
    assert set(added["family"]) == {"bimodal_corner"} and set(added["kind"]) == {"bimodal"}
    assert not set(added["fingerprint"]) & set(v2["fingerprint"])
    for p, (lo, hi) in {"param_size_ratio": (0.15, 0.35), "param_fines_fraction": (0.15, 0.45)}.items():
        assert added[p].between(lo, hi).all(), p
    # the corner's packings within the grain budget: design-v2's 52, and 84 more
    old = v2[(v2["family"] == "bimodal") & v2["in_budget"]]
    corner = old["param_size_ratio"].between(0.15, 0.35) & old["param_fines_fraction"].between(0.15, 0.45)
    assert corner.sum() + added["in_budget"].sum() > 2.5 * corner.sum()
