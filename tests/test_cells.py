import re

import pytest

from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell


@pytest.mark.parametrize(
    ("text", "cell", "label"),
    [
        ("50:-5:NG", Cell(50, -5, "NG"), "50:-5:NG"),
        ("0:+1:B", Cell(0, 1, "B"), "0:+1:B"),
        ("0:1:NG", Cell(0, 1, "NG"), "0:+1:NG"),
        ("100:0:REF", Cell(100, 0, "REF"), "100:0:REF"),
    ],
)
def test_parse_and_label(text, cell, label):
    assert Cell.parse(text) == cell
    assert cell.label == label
    assert Cell.from_dirname(cell.dirname) == cell


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("150:-1:NG", "probability 150 is out of range; allowed: 0..100"),
        ("-1:-1:NG", "probability -1 is out of range"),
        ("50:-1:XX", "stage 'XX' is unknown; allowed: NG, G, B, REF"),
        ("50:1.5:G", "bonus '1.5'"),
        ("50:-1", "not of the form P:B:N (e.g. 50:-5:NG) or a cell directory name (e.g. P50_B-5_NG)"),
        ("P150_B-1_NG", "probability 150 is out of range; allowed: 0..100"),
        ("P50_B-1_XX", "stage 'XX' is unknown"),
        ("90:0:REF", "the only REF cell is 100:0:REF"),
    ],
)
def test_bad_cells_name_the_bad_value(text, message):
    with pytest.raises(UserError, match=re.escape(message)):
        Cell.parse(text)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ((101, -1, "NG"), "probability 101 is out of range; allowed: 0..100"),
        ((True, -1, "NG"), "probability True is not an integer"),
        ((50, True, "NG"), "bonus True is not an integer"),
        ((50, 1001, "G"), "bonus 1001 is out of range; allowed: -1000..1000"),
    ],
    ids=["probability-101", "probability-bool", "bonus-bool", "bonus-1001"],
)
def test_cells_built_in_python_are_checked_like_parsed_ones(fields, message):
    # bool is an int subclass: True would otherwise pass as probability 1 or bonus +1.
    with pytest.raises(UserError, match=message.replace(".", r"\.")):
        Cell(*fields)


def test_the_bounds_themselves_are_allowed():
    assert Cell.parse("0:-1000:NG") == Cell(0, -1000, "NG")
    assert Cell.parse("100:+1000:B") == Cell(100, 1000, "B")
