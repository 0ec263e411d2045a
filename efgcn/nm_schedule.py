"""Static access schedule of the banked neighbourhood matrix (u_gg_edges, cadence -ii<N>).

The NM is split into NB banks (NB a power of two): cell (x, y) lies in bank
(x + A*y) mod NB at address {y, x >> log2(NB)} of that bank, each bank a true dual-port RAM.
For an event at (x0, y0) the neighbour of slot s, offset (dx, dy), lies in bank
(c_s + r) mod NB with the slot's fixed *virtual bank* c_s = (dx + A*dy) mod NB and the
per-event rotation r = (x0 + A*y0) mod NB. So the schedule is fixed per virtual bank: virtual
port (c, p) (p = 0, 1) reads a fixed slot at each step k = 0 .. II-1, and the hardware only
rotates virtual banks onto physical ones by r (addresses) and back (read data).

Virtual bank 0 also holds the event's own cell: the write {tick, p, 1} is at k = II-1 on
port WRITE_PORT, which reads nothing then, and the own-cell read (slot SELF_SLOT) comes before
it (a duplicate event sees its predecessor with dt 0; the next event's reads start after the
write). Each virtual bank therefore needs at most 2*II accesses per event (reads, plus the
write in bank 0); NB is the smallest power of two for which some A achieves that.

With NB = 1 (II >= 15) the schedule is the paper's: port 0 reads slots 0 .. II-2 and writes at
k = II-1, port 1 reads slot II-1+k (slot 14, the own pixel, at k = 0 when II = 15).

Computed here once; efgcn.hwgen writes it into efgcn_cfg_pkg (NM_BANKS, NM_BANK_A,
NM_WR_PORT, NM_SCHED, NM_SLOT_VP, NM_SLOT_K).
"""
from __future__ import annotations

import dataclasses
import functools

from efgcn.slots import EDGE_OFFSETS, N_SLOTS, SELF_SLOT

PORTS = 2                  # true dual-port banks
WRITE_PORT = 0             # port of virtual bank 0 that writes the own cell at k = II-1
MAX_BANKS = 16
NO_READ = N_SLOTS          # NM_SCHED entry meaning "this port reads nothing at this step"


def bank_counts(nb: int, a: int) -> list[int]:
    """Accesses per virtual bank and event: the reads of its slots, plus the write in bank 0."""
    cnt = [0] * nb
    for dx, dy in EDGE_OFFSETS:
        cnt[(dx + a * dy) % nb] += 1
    cnt[0] += 1
    return cnt


def choose_banks(ii: int) -> tuple[int, int]:
    """(NB, A): the smallest power-of-two bank count, with the A (smallest on ties) that
    minimises the busiest bank, such that every bank needs at most 2*II accesses."""
    if ii < 2:
        raise ValueError(f"II = {ii}: the own-cell read must precede the write (II >= 2)")
    nb = 1
    while nb <= MAX_BANKS:
        a = min(range(nb), key=lambda a_: (max(bank_counts(nb, a_)), a_))
        if max(bank_counts(nb, a)) <= PORTS * ii:
            return nb, a
        nb *= 2
    raise ValueError(f"II = {ii}: no bank count up to {MAX_BANKS} fits")


@dataclasses.dataclass(frozen=True)
class NMSchedule:
    ii: int
    banks: int                  # NB
    a: int                      # bank(x, y) = (x + a*y) mod NB
    # sched[vp][k]: slot read by virtual port vp = 2*c + p at step k, NO_READ if none
    sched: tuple[tuple[int, ...], ...]
    slot_vp: tuple[int, ...]    # virtual port of each slot
    slot_k: tuple[int, ...]     # step of each slot

    @property
    def vports(self) -> int:
        return PORTS * self.banks

    @property
    def write_vp(self) -> int:
        return WRITE_PORT       # virtual bank 0, port WRITE_PORT

    def virtual_bank(self, slot: int) -> int:
        dx, dy = EDGE_OFFSETS[slot]
        return (dx + self.a * dy) % self.banks

    def phys_bank(self, x: int, y: int) -> int:
        return (x + self.a * y) % self.banks

    def bank_addr(self, x: int, y: int) -> tuple[int, int]:
        """Address inside the bank, {y, x >> log2(NB)}, as the pair (y, x >> log2(NB))."""
        return (y, x // self.banks)


@functools.lru_cache(maxsize=None)
def schedule(ii: int) -> NMSchedule:
    nb, a = choose_banks(ii)
    vp_n = PORTS * nb
    sched = [[NO_READ] * ii for _ in range(vp_n)]
    for c in range(nb):
        slots = [s for s, (dx, dy) in enumerate(EDGE_OFFSETS) if (dx + a * dy) % nb == c]
        # positions port-major, k ascending; bank 0 keeps (WRITE_PORT, II-1) for the write
        pos = [(p, k) for p in range(PORTS) for k in range(ii)
               if not (c == 0 and p == WRITE_PORT and k == ii - 1)]
        assert len(slots) <= len(pos)
        place = dict(zip(slots, pos))
        if SELF_SLOT in place and place[SELF_SLOT][1] >= ii - 1:
            # the own-cell read must precede the write: swap it with the first position
            first = slots[0]
            place[SELF_SLOT], place[first] = place[first], place[SELF_SLOT]
        for s, (p, k) in place.items():
            sched[PORTS * c + p][k] = s
    slot_vp, slot_k = [None] * N_SLOTS, [None] * N_SLOTS
    for vp in range(vp_n):
        for k in range(ii):
            s = sched[vp][k]
            if s != NO_READ:
                slot_vp[s], slot_k[s] = vp, k
    return NMSchedule(ii=ii, banks=nb, a=a, sched=tuple(map(tuple, sched)),
                      slot_vp=tuple(slot_vp), slot_k=tuple(slot_k))
