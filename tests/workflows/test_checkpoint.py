"""The checkpoint file: atomic, checked whole (ZIP directory, CRC-32) and read with
weights_only=True before use."""

import re
import zipfile

import pytest
import torch

from torchiso.workflows.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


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
    (b"", "truncated or corrupt checkpoint (the file is empty)"),
    (b"not a zip", "not a torchiso checkpoint (not the ZIP archive"),
    (b"PK\x03\x04 cut", "truncated or corrupt checkpoint (8 bytes; its ZIP directory"),
])
def test_unreadable_files_are_one_line_errors(tmp_path, content, needle):
    path = tmp_path / "ck.pt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises((ValueError, FileNotFoundError), match=re.escape(needle)) as caught:
        load_checkpoint(path, "plan")
    assert "\n" not in str(caught.value) and "ck.pt" in str(caught.value)


def test_a_flipped_bit_is_found_by_the_crc(tmp_path):
    path = tmp_path / "ck.pt"
    save_checkpoint(path, "plan", {}, {"x": torch.arange(1000.0)})
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:  # a byte inside the tensor's storage
        info = next(i for i in archive.infolist() if i.filename.endswith("/data/0"))
    at = info.header_offset + 30 + len(info.filename) + len(info.extra) + 100
    data[at] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="truncated or corrupt checkpoint .the CRC-32") as caught:
        load_checkpoint(path, "plan")
    assert caught.value.path == path


def test_a_zip_archive_torch_did_not_write_is_refused(tmp_path):
    path = tmp_path / "ck.pt"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("notes.txt", "hello")
    with pytest.raises(CheckpointError, match="not a torchiso checkpoint .a ZIP archive"):
        load_checkpoint(path, "plan")


def test_foreign_files_are_refused(tmp_path):
    path = tmp_path / "x.pt"
    torch.save({"a": 1}, path)
    with pytest.raises(CheckpointError, match="not a torchiso checkpoint"):
        load_checkpoint(path, "plan")
    save_checkpoint(path, "bench", {}, {})
    with pytest.raises(CheckpointError, match="a 'bench' checkpoint, not 'plan'") as caught:
        load_checkpoint(path, "plan")
    assert caught.value.reason == "a 'bench' checkpoint, not 'plan'"
