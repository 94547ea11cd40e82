"""Recordings as the PHM 2009 gearbox data is published: a .zip holding one whitespace-separated
text file with no header, and the plain .txt; the bad cases each get one line naming the file."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from gearnet.io.readers import read_recording, zip_member

ROWS = np.array([[1.8463e-02, -2.1362e-03, 4.9036e+00],
                 [1.8768e-02, -1.9836e-03, 4.9084e+00],
                 [-3.0e-03, 7.5e-04, 1.2e-02]])


def phm_text(rows=ROWS) -> str:
    """The published layout: right-aligned numbers with three-digit exponents, separated by runs
    of spaces, CRLF line ends, no header ("  1.8463000e-002 -2.1362000e-003  4.9036000e+000")."""
    def num(v: float) -> str:
        mant, exp = f"{v:.7e}".split("e")
        return f"{mant}e{exp[0]}{int(exp[1:]):03d}".rjust(16)
    return "".join("".join(num(v) for v in r) + "\r\n" for r in rows)


def make_zip(path, members: dict[str, str]):
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, text in members.items():
            zf.writestr(name, text)
    return path


def test_zip_with_one_text_member_reads_as_its_numbers(tmp_path):
    path = make_zip(tmp_path / "spur 1_30hz_High_1.zip", {"spur 1_30hz_High_1.txt": phm_text()})
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.signals, ROWS)
    assert rec.channel_names == ["ch0", "ch1", "ch2"] and rec.fs_hz is None
    assert zip_member(path)[0] == "spur 1_30hz_High_1.txt"


def test_plain_txt_reads_the_same(tmp_path):
    path = tmp_path / "spur 1_30hz_High_1.txt"
    path.write_text(phm_text())
    np.testing.assert_array_equal(read_recording(path).signals, ROWS)


def test_zip_with_several_members_is_refused(tmp_path):
    path = make_zip(tmp_path / "two.zip", {"a.txt": phm_text(), "b.txt": phm_text()})
    with pytest.raises(ValueError,
                       match=r"two\.zip: a zip with 2 members \['a\.txt', 'b\.txt'\]; expected exactly one"):
        read_recording(path)
    empty = make_zip(tmp_path / "none.zip", {})
    with pytest.raises(ValueError, match=r"none\.zip: a zip with 0 members"):
        read_recording(empty)


def test_zip_of_something_else_and_a_broken_zip_are_refused(tmp_path):
    path = make_zip(tmp_path / "bin.zip", {"x.npy": "not text"})
    with pytest.raises(ValueError, match=r"bin\.zip: the zip holds 'x\.npy'; expected a \.txt or \.csv"):
        read_recording(path)
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"PK\x03\x04 this is not a whole archive")
    with pytest.raises(ValueError, match=r"bad\.zip: not a readable zip archive"):
        read_recording(bad)


def test_a_short_row_and_a_non_numeric_row_name_their_line(tmp_path):
    text = phm_text().splitlines()
    short = make_zip(tmp_path / "short.zip", {"short.txt": "\n".join([text[0], "1.0 2.0", text[2]]) + "\n"})
    with pytest.raises(ValueError, match=r"short\.zip: line 2 has 2 columns, expected 3"):
        read_recording(short)
    word = make_zip(tmp_path / "word.zip", {"word.txt": "\n".join([text[0], text[1], "1.0 abc 2.0"]) + "\n"})
    with pytest.raises(ValueError, match=r"word\.zip: line 3"):
        read_recording(word)
