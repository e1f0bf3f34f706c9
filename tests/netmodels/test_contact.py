"""Contact windows (rendezvous connectivity): outside its windows a link is down."""

from __future__ import annotations

import pytest

from netmodels import NetmodelsError, parse_link, simulate_trace
from netmodels.contact import NEVER_S, down_intervals, load_contact_file, merge_intervals
from netmodels.spec import ContactWindow


def test_down_outside_the_windows():
    w = (ContactWindow(1, 2), ContactWindow(5, 6))
    assert down_intervals(w) == ((0.0, 1), (2, 5), (6, NEVER_S))
    assert down_intervals((ContactWindow(0, 3),)) == ((3, NEVER_S),)
    assert merge_intervals([(0, 1), (4, 5)], [(0.5, 2)]) == ((0, 2), (4, 5))


def test_messages_wait_for_contact_and_go_when_it_returns():
    spec = parse_link("unlimited,10ms,contact=1s..2s,contact=5s..6s")
    t = simulate_trace(spec, [(0.0, 1000), (1.5, 1000), (2.5, 1000), (7.0, 1000)])
    assert t[0] == pytest.approx(1.01)  # stored until the first window opens
    assert t[1] == pytest.approx(1.51)  # inside a window: at once
    assert t[2] == pytest.approx(5.01)  # waits for the next window
    assert t[3] > 1e8  # after the last window the link stays down


def test_rate_limited_transfer_pauses_between_windows():
    spec = parse_link("80kbps,contact=0s..1s,contact=3s..10s")
    # 20 kB: ~2.1 s of wire time; 1 s in the first window, the rest from 3 s on
    (t,) = simulate_trace(spec, [(0.0, 20_000)])
    plain = simulate_trace(parse_link("80kbps"), [(0.0, 20_000)])[0]
    assert t == pytest.approx(plain + 2.0, abs=0.05)


def test_spec_text_round_trips():
    spec = parse_link("128kbps,contact=10s..40s,contact=90s..2min".replace("2min", "120s"))
    assert parse_link(str(spec)) == spec
    assert spec.to_dict()["contacts"] == [[10.0, 40.0], [90.0, 120.0]]
    assert "contacts" not in parse_link("128kbps").to_dict()  # old summaries unchanged
    assert not spec.is_ideal


@pytest.mark.parametrize("text,match", [
    ("128kbps,contact=2s..1s", "reversed"),
    ("128kbps,contact=1s..3s,contact=2s..4s", "overlaps"),
    ("128kbps,contact=1s", "START..END"),
    ("128kbps,contact=xs..3s", "contact"),
])
def test_bad_inline_windows_are_one_line(text, match):
    with pytest.raises(NetmodelsError, match=match) as e:
        parse_link(text)
    assert "\n" not in str(e.value)


def _file(tmp_path, body: str):
    p = tmp_path / "windows.csv"
    p.write_text(body)
    return p


def test_rendezvous_file_per_node(tmp_path):
    p = _file(tmp_path, "# windows\nrobot,t_start_s,t_end_s\nr1,5,6\nr1,1,2\n# comment\nr2,0,10\n")
    table = load_contact_file(p)
    assert table.windows["r1"] == (ContactWindow(1, 2), ContactWindow(5, 6))
    assert table.first_row == {"r1": 3, "r2": 6}
    spec = parse_link(f"unlimited,rendezvous={p}")
    with pytest.raises(NetmodelsError, match="for_node"):
        simulate_trace(spec, [(0.0, 10)])
    r1 = spec.for_node("r1")
    assert r1.contacts == table.windows["r1"] and parse_link(str(r1)) == r1
    assert simulate_trace(r1, [(0.0, 10)]) == [pytest.approx(1.0)]
    with pytest.raises(NetmodelsError, match="no contact windows for 'r9'"):
        spec.for_node("r9")


@pytest.mark.parametrize("body,match", [
    ("r1,1,2\nr1,1.5,3\n", "row 2: window 1.5..3 s of r1 overlaps"),
    ("r1,3,2\n", "row 1: t_end_s 2 is not after t_start_s 3"),
    ("r1,a,2\n", "row 1: t_start_s 'a' is not a number"),
    ("r1,1,nan\n", "row 1: t_end_s 'nan' is not finite"),
    ("r1,1\n", "row 1: expected 3 columns"),
    ("r1,-1,2\n", "row 1: t_start_s -1 is negative"),
    ("# nothing\n", "no contact windows"),
])
def test_bad_rendezvous_files_name_file_and_row(tmp_path, body, match):
    p = _file(tmp_path, body)
    with pytest.raises(NetmodelsError, match=match) as e:
        parse_link(f"128kbps,rendezvous={p}")
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_missing_file_and_both_forms(tmp_path):
    with pytest.raises(NetmodelsError, match="file not found"):
        parse_link(f"128kbps,rendezvous={tmp_path / 'none.csv'}")
    p = _file(tmp_path, "r1,0,1\n")
    with pytest.raises(NetmodelsError, match="not both"):
        parse_link(f"128kbps,contact=1s..2s,rendezvous={p}")
