import pytest

from bonus_her.cells import Cell
from bonus_her.errors import UserError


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
        ("50:-1", "not of the form P:B:N"),
        ("90:0:REF", "the only REF cell is 100:0:REF"),
    ],
)
def test_bad_cells_name_the_bad_value(text, message):
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace(".", r"\.")):
        Cell.parse(text)
