"""Every loader of a model file names an unreadable file, a folder and a missing file in one line."""

from __future__ import annotations

import builtins
import io
import os
from pathlib import Path

import pytest

from masp.algos import checkpoints
from masp.algos.checkpoints import load_ppo
from masp.algos.mappo import MAPPOPolicy, convert_legacy_checkpoint
from masp.algos.rllib.policy import read_policy


@pytest.fixture
def unreadable(tmp_path, monkeypatch) -> Path:
    """A file without read permission. Root reads any file, so there open() refuses it as the OS would."""
    path = tmp_path / "unreadable.pt"
    path.write_bytes(b"x")
    path.chmod(0)
    if os.geteuid() == 0:
        real_open = io.open

        def refusing(file, *args, **kwargs):
            if isinstance(file, str | os.PathLike) and Path(file) == path:
                raise PermissionError(13, "Permission denied", str(file))
            return real_open(file, *args, **kwargs)

        monkeypatch.setattr(builtins, "open", refusing)
        monkeypatch.setattr(io, "open", refusing)
    return path


LOADERS = {
    "load_ppo": load_ppo,
    "load_tensors": checkpoints.load_tensors,
    "mappo": MAPPOPolicy.from_checkpoint,
    "rllib": read_policy,
    "arrays": lambda path: checkpoints.load_arrays(path, ("obs",), "demonstration file"),
    "convert": lambda path: convert_legacy_checkpoint(path, path.parent / "converted.pt"),
}


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_every_loader_names_an_unreadable_file_a_folder_or_a_missing_file_in_one_line(loader, unreadable, tmp_path):
    folder = tmp_path / "a_folder.pt"
    folder.mkdir()
    cases = {
        unreadable: "cannot be read (Permission denied)",
        # rllib:PATH may name a run's folder, and looks for the policy file in it
        folder: "masp_policy.pt does not exist" if loader == "rllib" else "is a folder, not a file",
        tmp_path / "missing.pt": "does not exist",
    }
    for path, problem in cases.items():
        with pytest.raises(ValueError) as info:
            LOADERS[loader](path)
        assert problem in str(info.value) and str(path) in str(info.value) and "\n" not in str(info.value)
