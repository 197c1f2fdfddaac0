"""`ratescale campaign run | status | summary`: outputs, exit codes, one-line errors."""

from __future__ import annotations

import csv
import pathlib

import pytest

from ratescale.cli.main import main

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def campaign_file(tmp_path):
    text = (ROOT / "campaigns" / "demo.toml").read_text()
    text = text.replace('store = "../stores/demo"', 'store = "st"')
    text = text.replace("realizations = 10", "realizations = 2")
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


def run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_run_status_summary(campaign_file, tmp_path, capsys):
    rc, out, _ = run(["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
                      "--task-fn", "campaign_fake:fake_task"], capsys)
    assert rc == 0 and "ran 18 (18 ok, 0 failed)" in out
    rc, out, _ = run(["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
                      "--task-fn", "campaign_fake:fake_task"], capsys)
    assert rc == 0 and "ran 0" in out and "18 already done" in out
    store = tmp_path / "st"
    rc, out, _ = run(["campaign", "status", str(store)], capsys)
    assert rc == 0 and out.count("│") > 0 and "│   18 │      0 │         0 │" in out
    rc, out, _ = run(["campaign", "summary", str(store), "--csv", str(tmp_path / "s.csv")], capsys)
    assert rc == 0 and "mean [MPa]" in out
    with open(tmp_path / "s.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 9 and {int(r["count"]) for r in rows} == {2}
    assert float(rows[0]["std_ci_low"]) < float(rows[0]["std"]) < float(rows[0]["std_ci_high"])


@pytest.mark.parametrize("edit, message", [
    (("l_min =", "lmin ="), "unknown key 'lmin' in table [campaign]"),
    (("[solver]", "[solver]\nmax_iter = 3"), "max_iter"),
])
def test_bad_campaign_file_is_one_line_exit_2(campaign_file, capsys, edit, message):
    campaign_file.write_text(campaign_file.read_text().replace(*edit))
    rc, _, err = run(["campaign", "run", str(campaign_file), "--workers", "0"], capsys)
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_changed_spec_refused_then_new_store(campaign_file, tmp_path, capsys):
    args = ["campaign", "run", str(campaign_file), "--workers", "0", "--no-progress",
            "--task-fn", "campaign_fake:fake_task"]
    assert run(args, capsys)[0] == 0
    campaign_file.write_text(campaign_file.read_text().replace("root_seed = 20180521",
                                                               "root_seed = 5"))
    rc, _, err = run(args, capsys)
    assert rc == 2 and "different campaign spec" in err and "--new-store" in err
    rc, out, _ = run(args + ["--new-store"], capsys)
    assert rc == 0 and "moved to" in out and list(tmp_path.glob("st.superseded-*"))


def test_not_a_store(tmp_path, capsys):
    rc, _, err = run(["campaign", "status", str(tmp_path)], capsys)
    assert rc == 2 and "not a campaign store" in err
    rc, _, err = run(["campaign", "run", str(tmp_path / "c.toml"), "--task-fn", "nomod:x"], capsys)
    assert rc == 2 and "does not exist" in err
