"""Every split of the sample-level surrogate keeps a grain size distribution whole: no GSD (all its
replicate seeds) is ever on both the training and the test side (issue 12: skill on beds never seen)."""

import numpy as np
import pytest
from _synthetic_campaign import write_campaign

from gravelbed.learn.campaign_data import load_campaign
from gravelbed.learn.sample_model import grouped_folds
from gravelbed.learn.skill import SCHEMES, folds


def test_grouped_kfold_never_splits_a_gsd_and_covers_every_row_once():
    groups = np.repeat(np.arange(23), 3)
    seen = np.zeros(len(groups), dtype=int)
    for tr, te in grouped_folds(groups, 5, seed=4):
        assert not set(groups[tr]) & set(groups[te])
        seen[te] += 1
    assert (seen == 1).all()


def test_too_few_gsds_for_the_folds_is_an_error():
    with pytest.raises(ValueError, match="distinct grain size distributions"):
        grouped_folds(np.repeat(np.arange(4), 2), 5)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_every_skill_scheme_holds_whole_gsds_out(tmp_path, scheme):
    write_campaign(tmp_path / "c.parquet")
    data = load_campaign(tmp_path / "c.parquet")
    fl = folds(data, scheme)
    assert fl, scheme
    for _name, tr, te in fl:
        assert len(te) and len(tr)
        assert not set(data.groups[tr]) & set(data.groups[te])
    if scheme == "family":
        for _name, tr, te in fl:
            assert len(set(data.family[te])) == 1 and set(data.family[te]).isdisjoint(data.family[tr])
    if scheme == "extrapolation":
        ((_name, tr, te),) = fl
        ff = data.table["param_fines_fraction"].to_numpy()
        assert np.nanmin(ff[te]) > np.nanmax(ff[tr][np.isfinite(ff[tr])])


def test_a_named_family_is_held_out_with_its_kind(tmp_path):
    """design-v3's ``bimodal_corner`` densifies the bimodal family: leaving the bimodal mixtures out must
    leave its rows out too (else the "new family" score would train on bimodal mixtures)."""
    import pandas as pd

    from gravelbed.io.tables import write_parquet

    write_campaign(tmp_path / "c.parquet")
    t = pd.read_parquet(tmp_path / "c.parquet")
    bim = np.flatnonzero(t["kind"].to_numpy() == "bimodal")
    named = bim[: len(bim) // 2]
    t.loc[named, "family"] = "bimodal_corner"
    t.loc[named, "point_id"] = "corner-" + t.loc[named, "point_id"]
    write_parquet(t, tmp_path / "n.parquet", meta={"kind": "campaign", "design_sha256": "synthetic"})
    data = load_campaign(tmp_path / "n.parquet")
    assert "bimodal_corner" not in set(data.family)
    ((_name, tr, te),) = [f for f in folds(data, "family") if f[0] == "without bimodal"]
    assert set(named) <= set(te) and not set(bim) & set(tr)
