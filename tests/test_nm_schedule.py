"""The banked neighbourhood-matrix schedule of u_gg_edges (efgcn.nm_schedule, -ii<N>)."""
from __future__ import annotations

import itertools

import pytest

from efgcn.config import EDGE_OFFSETS, N_SLOTS, SELF_SLOT, get_config
from efgcn.hwgen import package_text
from efgcn.nm_schedule import NO_READ, PORTS, WRITE_PORT, bank_counts, schedule

# (II, NB, A) from a count by hand: per-bank accesses (reads + the own-cell write in bank 0)
# NB=1: 30; NB=2, A=1: {14, 16}; NB=4, A=1: {8, 8, 6, 8}; NB=8, A=3: at most 4.
EXPECTED = [(15, 1, 0), (20, 1, 0), (14, 2, 1), (8, 2, 1), (7, 4, 1), (4, 4, 1), (3, 8, 3),
            (2, 8, 3)]


@pytest.mark.parametrize("ii,nb,a", EXPECTED)
def test_banks(ii, nb, a):
    s = schedule(ii)
    assert (s.banks, s.a) == (nb, a)
    assert max(bank_counts(nb, a)) <= 2 * ii
    if nb > 1:   # smallest: half the banks would not do with any A
        assert all(max(bank_counts(nb // 2, b)) > 2 * ii for b in range(nb // 2))


def test_counts_by_hand():
    assert bank_counts(1, 0) == [30]
    assert bank_counts(2, 1) == [14, 16]
    assert bank_counts(4, 1) == [8, 8, 6, 8]
    assert max(bank_counts(8, 3)) == 4
    # the (x mod 2, y mod 2) banking is not enough for II = 4: its (0, 0) bank gets 9 + 1
    par = [0] * 4
    for dx, dy in EDGE_OFFSETS:
        par[(dx % 2) + 2 * (dy % 2)] += 1
    assert par[0] + 1 == 10 > 2 * 4


@pytest.mark.parametrize("ii", [2, 3, 4, 5, 7, 8, 11, 14, 15, 16, 30])
def test_schedule_valid(ii):
    s = schedule(ii)
    nb = s.banks
    assert len(s.sched) == PORTS * nb and all(len(row) == ii for row in s.sched)
    seen = [(vp, k, sl) for vp, row in enumerate(s.sched) for k, sl in enumerate(row)
            if sl != NO_READ]
    # every slot read exactly once, on a port of its own virtual bank
    assert sorted(sl for _, _, sl in seen) == list(range(N_SLOTS))
    for vp, k, sl in seen:
        dx, dy = EDGE_OFFSETS[sl]
        assert vp // PORTS == (dx + s.a * dy) % nb
        assert (s.slot_vp[sl], s.slot_k[sl]) == (vp, k)
    # the write: virtual bank 0, port WRITE_PORT, k = II-1, no read there
    assert s.sched[WRITE_PORT][ii - 1] == NO_READ
    # the own-cell read precedes the write
    assert s.slot_vp[SELF_SLOT] // PORTS == 0 and s.slot_k[SELF_SLOT] < ii - 1


@pytest.mark.parametrize("ii", [2, 4, 8, 15])
def test_physical_conflicts(ii):
    """For every event position on a 32x32 grid: each physical bank port does at most one
    access per cycle, the in-bank address {y, x >> log2 NB} is that of the right cell, and
    the two ports of a bank never touch the same cell."""
    s = schedule(ii)
    nb, beta = s.banks, 32
    cells = {(x, y): ((x + s.a * y) % nb, (y, x // nb)) for x in range(beta) for y in range(beta)}
    assert len(set(cells.values())) == beta * beta          # (bank, address) is unique
    for x0, y0 in itertools.product(range(beta), repeat=2):
        r = (x0 + s.a * y0) % nb
        for k in range(ii):
            used = {}
            for vp, row in enumerate(s.sched):
                c, p = divmod(vp, PORTS)
                sl = row[k]
                if sl != NO_READ:
                    dx, dy = EDGE_OFFSETS[sl]
                    cell = (x0 + dx, y0 + dy)
                    if cell not in cells:
                        continue                               # clipped: no access
                elif vp == WRITE_PORT and k == ii - 1:
                    cell = (x0, y0)
                else:
                    continue
                bank, addr = cells[cell]
                assert bank == (c + r) % nb                    # the rotation
                assert (bank, p) not in used
                used[(bank, p)] = addr
            for b in range(nb):
                if (b, 0) in used and (b, 1) in used:
                    assert used[(b, 0)] != used[(b, 1)]


def test_paper_schedule_unchanged():
    """NB = 1 at II = 15 is the paper's schedule: port 0 reads slots 0..13 then writes, port
    1 reads slots 14..28 (the own pixel at k = 0)."""
    s = schedule(15)
    assert s.sched[0] == tuple(range(14)) + (NO_READ,)
    assert s.sched[1] == tuple(range(14, 29))


def test_package_has_schedule():
    for name, nb in (("tiny-32", 1), ("tiny-32-ii8", 2), ("tiny-32-ii4", 4)):
        txt = package_text(get_config(name))
        assert f"parameter int NM_BANKS = {nb};" in txt
        assert f"parameter int II = {get_config(name).ii};" in txt
        assert "NM_SCHED =" in txt and "NM_SLOT_VP =" in txt and "NM_SLOT_K =" in txt
