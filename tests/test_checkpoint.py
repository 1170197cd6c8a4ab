"""Checkpoints carry their run's identity and a checksum; a malformed, damaged or foreign one is a
one-line error naming the file — never a traceback, never a resumed run that mixes two runs."""

import json

import jax.numpy as jnp
import optax
import pytest

from berthjax.tuning.checkpoint import CheckpointError, load_checkpoint, run_identity, save_checkpoint
from berthjax.tuning.dp import DPTuneConfig


def _state():
    theta = {"a": jnp.ones(3), "b": jnp.float32(2.0)}
    return theta, optax.adam(0.1).init(theta)


def test_round_trip_and_identity(tmp_path):
    theta, opt = _state()
    p = str(tmp_path / "c.json")
    ident = run_identity("dp", DPTuneConfig(seed=3))
    save_checkpoint(p, 2, theta, opt, [{"step": 1}, {"step": 2}], ident)
    k, t2, _, hist = load_checkpoint(p, theta, opt, ident)
    assert k == 2 and len(hist) == 2 and float(t2["b"]) == 2.0
    with pytest.raises(CheckpointError, match="another run \\(seed = 3, this run has 4\\)"):
        load_checkpoint(p, theta, opt, run_identity("dp", DPTuneConfig(seed=4)))
    with pytest.raises(CheckpointError, match="another run \\(tuner"):
        load_checkpoint(p, theta, opt, run_identity("vpm", DPTuneConfig(seed=3)))


@pytest.mark.parametrize("content, needle", [
    ("[1, 2, 3]", "not a checkpoint (a JSON list"),
    ("{not json", "not valid JSON"),
    ('{"step": 1}', "not a checkpoint of this berthjax"),
])
def test_malformed_files(tmp_path, content, needle):
    theta, opt = _state()
    p = tmp_path / "c.json"
    p.write_text(content)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(str(p), theta, opt)
    assert needle in str(e.value) and str(p) in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d.update(history=[]), "history holds 0 steps"),
    (lambda d: d["leaves"].__setitem__(0, [float("nan")] * 3), "non-finite"),
    (lambda d: d.update(step="two"), "step must be a whole number"),
])
def test_inconsistent_checkpoints_even_with_a_valid_checksum(tmp_path, edit, needle):
    from berthjax.tuning.checkpoint import _digest

    theta, opt = _state()
    p = tmp_path / "c.json"
    save_checkpoint(str(p), 1, theta, opt, [{"step": 1}])
    d = json.loads(p.read_text())
    edit(d)
    d["sha256"] = _digest({k: v for k, v in d.items() if k != "sha256"})
    p.write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match=needle):
        load_checkpoint(str(p), theta, opt)


def test_a_damaged_checkpoint_fails_its_checksum(tmp_path):
    theta, opt = _state()
    p = tmp_path / "c.json"
    save_checkpoint(str(p), 1, theta, opt, [{"step": 1}])
    d = json.loads(p.read_text())
    d["leaves"][1] = 3.0
    p.write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match="checksum mismatch"):
        load_checkpoint(str(p), theta, opt)


def test_the_cli_names_the_file_and_writes_nothing(tmp_path, cli):
    bad = tmp_path / "g.toml.ckpt.json"
    bad.write_text("[]")
    rc, _, err = cli(["tune", "dp", "--steps", "1", "--batch", "1", "--resume", "--out", "g.toml"], tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip() and "tune dp" not in ln]
    assert rc == 2 and "not a checkpoint" in lines[-1] and str(bad.name) in lines[-1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml.ckpt.json"]
    rc, _, err = cli(["tune", "dp", "--out", "g.toml", "--checkpoint", "no/such/dir/c.json"], tmp_path)
    assert rc == 2 and "does not exist" in err
