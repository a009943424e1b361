"""A swept or continued parameter needs no option of its own: ``sweep --param F=...`` and ``branches --param F=...``
run without ``--F`` (the parameter is set point by point), and the other parameters are still required."""

from __future__ import annotations

import json

from hmfreduced.cli import main

BASE = ["--N", "6", "--Kbar", "0.1", "--gamma-mean", "0.2", "--gamma-std", "0.05", "--seed", "1", "--gamma1", "0.22"]


def test_branches_in_F_need_no_F(capsys):
    assert main(["branches", *BASE, "--param", "F=0.3:0.5", "--harmonics", "3", "--no-stability", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["branches"] and all(0.3 - 1e-12 <= b["range"][0] <= b["range"][1] <= 0.5 + 1e-12 for b in d["branches"])


def test_branches_in_F_still_need_the_coupling(capsys):
    assert main(["branches", "--N", "6", "--param", "F=0.3:0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--K" in err[0], err
