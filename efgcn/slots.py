"""The neighbourhood geometry every layer shares: the edge slots of graph generation and the
bits of the pooled adjacency. Its own module so that efgcn.config and efgcn.nm_schedule (which
config uses for the NM banks) both import it, and not each other."""
from __future__ import annotations

RADIUS = 3
# Neighbour cells of the neighbourhood matrix in slot order: row-major over dy = -3..3, dx
# ascending; exactly the (dx, dy) with dx^2 + dy^2 <= R^2. Slot 14 is the pixel itself.
EDGE_OFFSETS = tuple((dx, dy) for dy in range(-RADIUS, RADIUS + 1)
                     for dx in range(-RADIUS, RADIUS + 1) if dx * dx + dy * dy <= RADIUS * RADIUS)
N_SLOTS = len(EDGE_OFFSETS)
SELF_SLOT = EDGE_OFFSETS.index((0, 0))
ADJ_BITS = 18          # pooled adjacency: bit 9*dt + 3*(dy+1) + (dx+1)
ADJ_SELF_BIT = 4
assert N_SLOTS == 29 and SELF_SLOT == 14


def adj_bit(dx: int, dy: int, dt: int) -> int:
    """Bit index of the pooled adjacency for a neighbour offset (dt = 1: previous channel)."""
    return 9 * dt + 3 * (dy + 1) + (dx + 1)


def adj_offset(bit: int) -> tuple[int, int, int]:
    """Inverse of adj_bit: (dx, dy, dt)."""
    dt, r = divmod(bit, 9)
    dy, dx = divmod(r, 3)
    return dx - 1, dy - 1, dt
