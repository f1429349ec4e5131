"""What every loader of a model file refuses before reading it: an unreadable file, a folder, a missing file
(one line each), and a file that would make masp allocate more than its limits (the limits exact)."""

from __future__ import annotations

import builtins
import io
import os
import zipfile
from pathlib import Path

import pytest

from masp.algos.mappo import MAPPOPolicy, convert_legacy_checkpoint
from masp.algos.rllib.policy import read_policy
from masp.core import checkpoints
from masp.core.checkpoints import MAX_LAYERS, MAX_NETWORK_BYTES, MAX_ZIP_BYTES, MAX_ZIP_ENTRY_BYTES, load_ppo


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


def test_the_network_limits_are_exact():
    at_limit = MAX_NETWORK_BYTES // 4  # float32 parameters: (1 + 1) * width of one layer from one input
    checkpoints.check_network_size("f", {"net": [1, at_limit // 2]})
    with pytest.raises(ValueError, match=r"f: its spec asks for networks of [\d,]+ parameters \(512\.0 MiB\)"):
        checkpoints.check_network_size("f", {"net": [1, at_limit // 2 + 1]})
    # two networks, each under the limit, together over it
    with pytest.raises(ValueError, match="of 134,217,732 parameters"):
        checkpoints.check_network_size("f", {"a": [1, at_limit // 4 + 1], "b": [1, at_limit // 4 + 1]})
    checkpoints.check_network_size("f", {"net": [4, *[8] * MAX_LAYERS, 2]})
    with pytest.raises(ValueError, match=f"f: its net has {MAX_LAYERS + 1} hidden layers, over masp's limit"):
        checkpoints.check_network_size("f", {"net": [4, *[8] * (MAX_LAYERS + 1), 2]})
    for bad in ([4, 0, 2], [4, True, 2], [4, 8.0, 2], [4, "8", 2]):
        with pytest.raises(ValueError, match="f: its net layer widths must be integers >= 1"):
            checkpoints.check_network_size("f", {"net": bad})


class DeclaredSizes:
    """A zip's directory as check_zip_sizes reads it: the sizes its entries declare."""

    def __init__(self, *sizes: int) -> None:
        self.infos = []
        for i, size in enumerate(sizes):
            info = zipfile.ZipInfo(f"entry_{i}")
            info.file_size = size
            self.infos.append(info)

    def infolist(self) -> list:
        return self.infos


def test_the_zip_limits_are_exact():
    checkpoints.check_zip_sizes(DeclaredSizes(MAX_ZIP_ENTRY_BYTES, MAX_ZIP_BYTES - MAX_ZIP_ENTRY_BYTES), "z")
    assert MAX_ZIP_BYTES == 2 * MAX_ZIP_ENTRY_BYTES
    with pytest.raises(
        ValueError, match=r"z: its entry 'entry_0' inflates to 1\.0 GiB, over masp's limit of 1\.0 GiB per"
    ):
        checkpoints.check_zip_sizes(DeclaredSizes(MAX_ZIP_ENTRY_BYTES + 1), "z")
    with pytest.raises(ValueError, match=r"z: its entries inflate to 2\.0 GiB in all, over masp's limit of 2\.0 GiB"):
        checkpoints.check_zip_sizes(DeclaredSizes(MAX_ZIP_ENTRY_BYTES, MAX_ZIP_ENTRY_BYTES, 1), "z")
