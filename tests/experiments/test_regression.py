"""occbench regress: the committed baseline holds for the shipped weights and the default
completion, and a worse model fails."""

import pytest
import torch

from completion.api import DEFAULT_WEIGHTS
from completion.pfnet import Generator
from completion.weights import load_weights, save_weights
from experiments.cli import main
from experiments.regression import DEFAULT_BASELINE as GATE
from experiments.regression import FOOTPRINT_SLACK, METHODS, Bin, compare, read_baseline


def test_the_shipped_weights_pass_the_committed_gate(capsys):
    assert main(["regress"]) == 0
    out = capsys.readouterr().out
    assert "regression gate: passed" in out and "| method | occlusion | vehicles |" in out
    config, bins, digest = read_baseline(GATE)
    assert config.methods == METHODS and len(digest) == 64
    for method in METHODS:
        assert sum(b.count for b in bins if b.method == method) == config.count

    # the footprint the default completion gives a planner is what the gate guards beside the
    # errors: over these cars its mean length is the better one (0.139 against 0.152 m in the
    # baseline of session 35; not in the heaviest bin since the city-car weights of session 22,
    # 9 cars); its width is not since the fixed-unit weights of session 18, whose PF-Net alone
    # is 4-10 cm wide of the truth here (docs/history/completion.md: on the real cars the
    # default's width stays the better one)
    def mean_length(method):
        own = [b for b in bins if b.method == method]
        return sum(b.length * b.count for b in own) / sum(b.count for b in own)

    assert mean_length("symmetric") < 0.95 * mean_length("pfnet")
    assert all(b.width < 0.11 for b in bins if b.method == "pfnet")


def test_a_worse_model_fails_with_a_readable_table(tmp_path, capsys):
    generator, sampler, _ = load_weights(DEFAULT_WEIGHTS)
    torch.manual_seed(0)
    untrained = Generator(generator.config)
    path = save_weights(tmp_path / "untrained.safetensors", untrained, sampler, {"note": "untrained"})
    assert main(["regress", "--weights", str(path)]) == 1
    out = capsys.readouterr().out
    assert "WORSE" in out and "regression gate: FAILED" in out


def test_compare_names_each_worse_bin():
    base = [
        Bin("pfnet", 0.0, 0.6, 5, 0.010, 0.020, 0.3, 0.1),
        Bin("pfnet", 0.6, 0.7, 5, 0.010, 0.020, 0.3, 0.1),
    ]
    now = [
        Bin("pfnet", 0.0, 0.6, 5, 0.0105, 0.020, 0.3, 0.1),
        Bin("pfnet", 0.6, 0.7, 5, 0.010, 0.030, 0.3, 0.1),
    ]
    passed, table = compare(base, now, 0.10)
    assert not passed
    rows = table.splitlines()[2:]
    assert rows[0].endswith("| ok |") and rows[1].endswith("| WORSE: GT->Pred |")
    passed, table = compare(base, now[:1], 0.10)
    assert not passed and "EMPTY" in table


def test_a_footprint_fails_past_the_tolerance_and_the_slack_alone():
    base = [Bin("symmetric", 0.6, 0.7, 5, 0.010, 0.020, 0.100, 0.020)]
    length = 0.100 * 1.1 + FOOTPRINT_SLACK
    within = [
        Bin("symmetric", 0.6, 0.7, 5, 0.010, 0.020, length - 1e-6, 0.020 * 1.1 + FOOTPRINT_SLACK - 1e-6)
    ]
    assert compare(base, within, 0.10)[0]
    past = [Bin("symmetric", 0.6, 0.7, 5, 0.010, 0.020, length + 1e-6, 0.020)]
    passed, table = compare(base, past, 0.10)
    assert not passed and table.splitlines()[2].endswith("| WORSE: length |")
    # another method's bin does not stand for this one's
    other = [Bin("pfnet", 0.6, 0.7, 5, 0.010, 0.020, 0.100, 0.020)]
    passed, table = compare(base, other, 0.10)
    assert not passed and "EMPTY" in table


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(bins=[]), "no bins"),
        (lambda d: d["config"].update(tolerance=float("nan")), "tolerance must be a finite"),
        (lambda d: d["bins"][0].update(pred_gt=float("nan")), "not a finite number"),
        (lambda d: d["bins"][0].update(width=float("inf")), "not a finite number"),
        (lambda d: d["config"].update(methods=["pfnet", "magic"]), "its methods must be some of"),
        (lambda d: d["config"].update(methods=[]), "its methods must be some of"),
        (lambda d: d.update(format="occbench-regress-1"), "record it again with --write-baseline"),
    ],
)
def test_a_baseline_that_could_never_fail_is_refused(tmp_path, capsys, change, message):
    import json

    data = json.loads(GATE.read_text())
    change(data)
    path = tmp_path / "base.json"
    path.write_text(json.dumps(data))
    assert main(["regress", "--baseline", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "passed" not in err


def test_a_baseline_that_is_not_json_text_is_named(tmp_path, capsys):
    path = tmp_path / "base.json"
    for content, reason in [
        (b"[" * 100_000, "its JSON is nested too deeply"),
        (b"\xff{}", "not UTF-8 text"),
        (b"[]", "not a JSON object"),
    ]:
        path.write_bytes(content)
        assert main(["regress", "--baseline", str(path)]) == 2
        err = capsys.readouterr().err
        assert f"base.json: not a readable regression baseline ({reason}" in err and "Traceback" not in err


def test_a_baseline_that_cannot_be_written_is_named_before_measuring(tmp_path, capsys, monkeypatch):
    from experiments import regression

    def measured(*_):
        raise AssertionError("the gate measured before checking where its baseline goes")

    monkeypatch.setattr(regression, "measure", measured)
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["regress", "--write-baseline", "--baseline", str(blocker / "base.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot write the baseline to {blocker / 'base.json'}: " in err
    assert main(["regress", "--write-baseline", "--baseline", str(tmp_path)]) == 2
    assert "it is a folder" in capsys.readouterr().err


def test_writing_a_baseline_needs_its_path(capsys, monkeypatch):
    from experiments import regression

    def measured(*_):
        raise AssertionError("the gate measured with nowhere to write its baseline")

    monkeypatch.setattr(regression, "measure", measured)
    assert main(["regress", "--write-baseline"]) == 2
    err = capsys.readouterr().err
    assert "--write-baseline needs --baseline FILE" in err and "Traceback" not in err
