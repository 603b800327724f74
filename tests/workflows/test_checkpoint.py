"""The checkpoint file: atomic, read with weights_only=True, checked before use."""

import pytest
import torch

from torchiso.workflows.checkpoint import load_checkpoint, save_checkpoint


def test_round_trip_with_tensors_and_plain_values(tmp_path):
    path = tmp_path / "ck.pt"
    g = torch.Generator().manual_seed(1)
    size = save_checkpoint(path, "plan", {"pop": 5, "device": "cpu"},
                           {"x": torch.arange(3.0), "generator": g.get_state(), "h": [1.5, None]})
    assert size == path.stat().st_size
    ck = load_checkpoint(path, "plan")
    assert ck.settings == {"pop": 5, "device": "cpu"} and ck.kind == "plan"
    assert torch.equal(ck.state["x"], torch.arange(3.0)) and ck.state["h"] == [1.5, None]
    assert torch.load(path, weights_only=True)["format"] == "torchiso.checkpoint"
    assert [p.name for p in tmp_path.iterdir()] == ["ck.pt"]


def test_a_failed_save_keeps_the_previous_checkpoint(tmp_path):
    path = tmp_path / "ck.pt"
    save_checkpoint(path, "plan", {}, {"x": torch.ones(2)})
    before = path.read_bytes()
    with pytest.raises(Exception):  # noqa: B017 - torch.save refuses an object it cannot pickle
        save_checkpoint(path, "plan", {}, {"x": lambda: None})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ck.pt"]


@pytest.mark.parametrize(("content", "needle"), [
    (None, "does not exist"),
    (b"", "cannot be read"),
    (b"not a zip", "truncated or corrupt"),
])
def test_unreadable_files_are_one_line_errors(tmp_path, content, needle):
    path = tmp_path / "ck.pt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises((ValueError, FileNotFoundError), match=needle) as caught:
        load_checkpoint(path, "plan")
    assert "\n" not in str(caught.value)


def test_foreign_files_are_refused(tmp_path):
    path = tmp_path / "x.pt"
    torch.save({"a": 1}, path)
    with pytest.raises(ValueError, match="not a torchiso checkpoint"):
        load_checkpoint(path, "plan")
    save_checkpoint(path, "bench", {}, {})
    with pytest.raises(ValueError, match="is a 'bench' checkpoint, not 'plan'"):
        load_checkpoint(path, "plan")
