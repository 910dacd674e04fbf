"""The project's one file hash (``cpbo_lite.files.file_sha256``): the sha256 of the bytes,
hashed again when the file changes, and a clear error for a folder or a missing file."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from cpbo_lite import files


def test_the_hash_is_the_files_sha256_and_follows_a_rewrite(tmp_path: Path) -> None:
    p = tmp_path / "model.json"
    p.write_bytes(b"first")
    assert files.file_sha256(p) == hashlib.sha256(b"first").hexdigest()
    assert files.file_sha256(str(p)) == files.file_sha256(p)  # a str path is the same file
    st = p.stat()
    p.write_bytes(b"other")  # the same size: the new modification time tells it apart
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 1))
    assert files.file_sha256(p) == hashlib.sha256(b"other").hexdigest()


def test_a_folder_is_not_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(IsADirectoryError, match="is a folder"):
        files.file_sha256(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        files.file_sha256(tmp_path / "nope")
