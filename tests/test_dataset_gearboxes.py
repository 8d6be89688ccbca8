"""A dataset over two machines: gearbox labels in both writers, features at each record's orders."""

import json

import pandas as pd
import pyarrow.parquet as pq
import pytest

from features.table import extract_features
from synth.dataset import generate, loads_spec, read_dataset
from synth.dataset.spec import SpecError

SPEC = """
gearbox = ["paper", "wu2008"]

[dataset]
name = "two machines"
seed = 7
records_per_shard = 8

[parameters]
crack_level_pct = [0, 50]
crack_angle_deg = [20]
limiting_line = ["straight"]
rpm = [1000]
torque_nm = [10]

[split]
by = ["gearbox", "rpm"]
"""


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    root = tmp_path_factory.mktemp("machines")
    generate(loads_spec(SPEC), root / "ds", workers=1)
    extract_features(root / "ds", root / "ft", workers=1)
    return root


def test_spec_spans_machines_and_keeps_old_ids():
    spec = loads_spec(SPEC)
    scen = spec.scenarios()
    assert [s.gearbox_id for s in scen] == ["paper", "paper", "wu2008", "wu2008"]
    assert spec.config["gearbox"][1]["fingerprint"] == scen[2].gearbox.fingerprint
    assert scen[0].split_group == "gearbox=paper|rpm=1000"
    # the same design without the key: the paper's machine, ids as before gearboxes
    old = loads_spec(SPEC.replace('gearbox = ["paper", "wu2008"]', "")
                     .replace('by = ["gearbox", "rpm"]', 'by = ["rpm"]')).scenarios()
    assert [s.gearbox for s in old] == [None, None]
    assert old[0].scenario_id != scen[0].scenario_id      # the machine is part of the id
    with pytest.raises(SpecError, match=r"gearbox\[1\] is not usable: no gearbox preset"):
        loads_spec(SPEC.replace('"wu2008"', '"nosuch"'))
    with pytest.raises(SpecError, match="twice"):
        loads_spec(SPEC.replace('"wu2008"', '"paper"'))


def test_records_carry_the_gearbox(made):
    df = read_dataset(made / "ds")
    assert df["gearbox_id"].tolist() == ["paper", "paper", "wu2008", "wu2008"]
    assert df["pinion_teeth"].tolist() == [36, 36, 19, 19]
    assert df["gear_teeth"].tolist() == [36, 36, 48, 48]
    from synth.dataset.parquet_io import read_info

    info = read_info(sorted((made / "ds" / "parquet").glob("*.parquet"))[0])
    assert info["gearboxes"]["wu2008"]["parameters"]["pinion_teeth"] == 19
    assert info["gearboxes"]["wu2008"]["parameters"]["rig_gear_mass_kg"] == pytest.approx(2.88)
    mcap = read_dataset(made / "ds", format="mcap")
    assert mcap["pinion_teeth"].tolist() == [36, 36, 19, 19]
    from mcap.reader import make_reader

    path = sorted((made / "ds" / "mcap").glob("*.mcap"))[0]
    with open(path, "rb") as f:
        msgs = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(
            topics=["/scenario"])]
    assert msgs[2]["gearbox_id"] == "wu2008"
    assert msgs[2]["gearbox_pinion_module_mm"] == pytest.approx(3.2)
    assert msgs[2]["gearbox_rig_pinion_inertia_kg_m2"] == pytest.approx(4.3659e-4)


def test_features_find_each_records_mesh_and_sidebands(made):
    ft = pd.concat(pq.read_table(p).to_pandas()
                   for p in sorted((made / "ft").rglob("*.parquet")))
    ft = ft.sort_values("scenario_index")
    assert ft["pinion_teeth"].tolist() == [36, 36, 19, 19]
    # each record is paired with the healthy record of its own machine
    assert ft["healthy_scenario_id"].tolist()[1] == ft["scenario_id"].tolist()[0]
    assert ft["healthy_scenario_id"].tolist()[3] == ft["scenario_id"].tolist()[2]
    for machine in ("paper", "wu2008"):
        healthy, cracked = (r for _, r in ft[ft["gearbox_id"] == machine].iterrows())
        assert healthy["mesh_h1"] > 0
        for n in (1, 2):
            # the crack's once-per-revolution modulation at orders z ± n of this machine
            assert cracked[f"sb_h1_p{n}"] > 100 * healthy[f"sb_h1_p{n}"] + 1e-12
            assert cracked[f"sb_h1_m{n}"] > 100 * healthy[f"sb_h1_m{n}"] + 1e-12


def test_dataset_identity_names_every_gearbox_table(made):
    """The calibration hash of a dataset over two machines names each machine's shipped
    tables (a recalibrated wu2008 table must change the identity, so a resumed generate
    never mixes two tables of one pair); the paper-only spec keeps its old form."""
    from synth.crack_tables import table_hash
    from synth.dataset.simulate import provenance
    from synth.gearbox import load_gearbox

    spec = loads_spec(SPEC)
    parts = provenance(spec)["calibration_hash"].split("+")
    wu = load_gearbox("wu2008").pair
    assert f"wu2008/elastic:{table_hash(wu, 'elastic')}" in parts
    assert f"wu2008/rigid:{table_hash(wu, 'rigid')}" in parts
    assert len(parts) == 4 and all(not p.endswith(":none") for p in parts)
    manifest = json.loads((made / "ds" / "manifest.json").read_text())
    assert manifest["identity"]["calibration_hash"] == provenance(spec)["calibration_hash"]
    assert provenance()["calibration_hash"].startswith("rigid:")


def test_the_feature_mcap_of_a_multi_gearbox_dataset_passes_validation(made):
    """`gearcm inspect F/mcap/part-00000.mcap --validate` failed on every message of a
    dataset with gearboxes (or realism): the schema typed `gearbox_id` and `gearbox_hash`
    (and `machine_id`, `realised`) as numbers."""
    from synth.app.replay.validate import validate_mcap

    shards = sorted((made / "ft" / "mcap").glob("*.mcap"))
    assert shards
    for shard in shards:
        report = validate_mcap(shard)
        assert report.ok, report.summary_lines()
        assert report.json_validated > 0
