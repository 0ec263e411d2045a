"""The efgcn_top register map: the one table of it.

Everything else is derived from `REGISTERS` below: `efgcn.hwgen` writes the SV constants
into `efgcn_cfg_pkg` (word addresses `REG_<word>`, the read/write decode masks the AXI-Lite
bridge `efgcn_axil_regs` answers SLVERR from, the counter indices `CNT_<name>`, the CTRL
bits), the runtime (`efgcn.runtime`, `efgcn.sim_backend`) and the tests read the names and
offsets from here, and `docs/rtl-interfaces.md` carries `markdown_table()` (a test compares).

Words are 32-bit, addressed by word (byte address = 4 * word). A 64-bit register (the status
counters) takes two words: `<NAME>_LO` at its offset, `<NAME>_HI` at offset + 1.

Counters (docs/rtl-interfaces.md "Status counters"): 64-bit, zero after reset. Software
reads them through a snapshot: a CTRL write with `CTRL_SNAPSHOT` copies every live counter
at once (one clock edge) into the readable shadow, so LO/HI and different counters are
consistent with each other; `<NAME>_LO`/`_HI` read that shadow, never the live value.
`CTRL_CLEAR_COUNTERS` zeroes the live counters and the shadow; `CTRL_PRESET_COUNTERS` loads
both with {CNT_PRESET_HI, CNT_PRESET_LO} (a real mechanism, used by the tests to cross 2^32
and usable on a board to exercise a reader's wrap handling). An increment in the cycle of a
clear/preset is kept (counted after it), and a snapshot in the same write takes the values
before the clear, so snapshot + clear in one write loses and repeats nothing.

Access: "ro" read-only (a write answers SLVERR and changes nothing), "rw", "wo" write-only
(reads answer OKAY with 0). Every word not in the table, and every address above the
2**REG_ADDR_W-word map in the AXI-Lite window, answers SLVERR (reads return 0).
"""
from __future__ import annotations

import dataclasses

REG_ADDR_W = 6                  # word-address bits of efgcn_top's register port (64 words)
N_WORDS = 1 << REG_ADDR_W
CORE_ID = 0xEFC0_0002           # core id / register-map version (0001: the 32-bit map)
COUNTER_WIDTH = 64
COUNTER_MOD = 1 << COUNTER_WIDTH

# CTRL bits (write 1 to act; CTRL is write-only, the bits are one-cycle pulses)
CTRL_CLEAR_OVERRUN_FLAGS = 0
CTRL_SNAPSHOT = 1
CTRL_CLEAR_COUNTERS = 2
CTRL_PRESET_COUNTERS = 3
CTRL_BITS = {"CLEAR_OVERRUN_FLAGS": CTRL_CLEAR_OVERRUN_FLAGS, "SNAPSHOT": CTRL_SNAPSHOT,
             "CLEAR_COUNTERS": CTRL_CLEAR_COUNTERS, "PRESET_COUNTERS": CTRL_PRESET_COUNTERS}

# STATUS bits
STATUS_IDLE, STATUS_INPUT_BACKPRESSURED, STATUS_INTERNAL_ERROR = 1, 2, 4


@dataclasses.dataclass(frozen=True)
class Register:
    name: str
    word: int                   # word offset (of the LO word for a 64-bit register)
    width: int                  # 32 or 64 (two words)
    access: str                 # "ro", "rw", "wo"
    reset: int | None           # value after reset; None: not a constant (CONFIG, STATUS)
    description: str
    counter: bool = False       # a status counter (snapshot/clear/preset apply)

    @property
    def n_words(self) -> int:
        return self.width // 32

    def words(self) -> list[tuple[str, int]]:
        """(word name, word address) of each 32-bit word, LO first."""
        if self.width == 32:
            return [(self.name, self.word)]
        return [(f"{self.name}_LO", self.word), (f"{self.name}_HI", self.word + 1)]


def _cnt(name: str, word: int, description: str) -> Register:
    return Register(name, word, COUNTER_WIDTH, "ro", 0, description, counter=True)


REGISTERS: tuple[Register, ...] = (
    Register("ID", 0x00, 32, "ro", CORE_ID, "core id / register-map version"),
    Register("CONFIG", 0x01, 32, "ro", None, "{BETA_W[3:0], II[7:0], DIM5[11:0], 8'b0}"),
    _cnt("EVENTS_IN", 0x02, "EVENT beats accepted"),
    _cnt("REFUSED_MALFORMED", 0x04, "malformed beats refused"),
    _cnt("REFUSED_SENSOR", 0x06, "out-of-sensor events refused"),
    _cnt("REFUSED_BACKWARDS", 0x08, "events refused for a timestamp behind the current time"),
    _cnt("CHANNELS_CLOSED", 0x0A, "pool1 channels closed"),
    _cnt("GRIDS_OUT", 0x0C, "output bursts completed"),
    _cnt("RESETS", 0x0E, "context resets taken"),
    _cnt("OVERRUN_CONV2", 0x10, "closes of FM1 that waited for conv2 (conv2 late)"),
    _cnt("OVERRUN_CONV3", 0x12, "closes of FM2 that waited for conv3"),
    _cnt("OVERRUN_CONV4", 0x14, "closes of FM3 that waited for conv4"),
    _cnt("OVERRUN_CONV5", 0x16, "closes of FM4 that waited for conv5"),
    _cnt("OVERRUN_OUT", 0x18, "closes of FM5 that waited for the output"),
    Register("OVERRUN_FLAGS", 0x1A, 32, "ro", 0,
             "sticky: bit l-2 = conv l (2..5) late, bit 4 = output; CTRL bit 0 clears"),
    Register("STATUS", 0x1B, 32, "ro", None,
             "bit 0 idle, bit 1 input back-pressured, bit 2 sticky internal error"),
    Register("CTRL", 0x1C, 32, "wo", 0,
             "bit 0 clear OVERRUN_FLAGS, bit 1 snapshot the counters, bit 2 clear the "
             "counters, bit 3 preset the counters to CNT_PRESET"),
    Register("CNT_PRESET", 0x1D, 64, "rw", 0, "value CTRL bit 3 loads into every counter"),
)

BY_NAME: dict[str, Register] = {r.name: r for r in REGISTERS}
COUNTERS: tuple[str, ...] = tuple(r.name for r in REGISTERS if r.counter)
# OVERRUN_FLAGS bit i belongs to OVERRUNS[i]
OVERRUNS = ("OVERRUN_CONV2", "OVERRUN_CONV3", "OVERRUN_CONV4", "OVERRUN_CONV5", "OVERRUN_OUT")
# word name -> word address, in address order
WORDS: dict[str, int] = {n: a for r in REGISTERS for n, a in r.words()}
# word address -> (register, index of the word in it)
_AT: dict[int, tuple[Register, int]] = {a: (r, i) for r in REGISTERS
                                        for i, (_, a) in enumerate(r.words())}


def word(name: str) -> int:
    """Word address of a word name (ID, EVENTS_IN_LO, CNT_PRESET_HI, ...)."""
    return WORDS[name]


def readable(addr: int) -> bool:
    """A read of word `addr` answers OKAY: every mapped word (a write-only one reads 0)."""
    return addr in _AT


def writable(addr: int) -> bool:
    """A write of word `addr` answers OKAY (mapped, not read-only)."""
    return addr in _AT and _AT[addr][0].access != "ro"


def read_mask() -> int:
    """Bit w set: a read of word w answers OKAY (every mapped word; write-only reads 0)."""
    return sum(1 << a for a in _AT)


def write_mask() -> int:
    """Bit w set: a write of word w answers OKAY and reaches the core."""
    return sum(1 << a for a in _AT if writable(a))


def counter_index(name: str) -> int:
    return COUNTERS.index(name)


def config_word(cfg) -> int:
    """The CONFIG register a core built for configuration `cfg` reads
    ({BETA_W[3:0], II[7:0], DIM5[11:0], 8'b0})."""
    return cfg.log2_beta << 28 | cfg.ii << 20 | cfg.dim(5) << 8


def counter_delta(after: int, before: int) -> int:
    """Counts between two readings of a counter, modulo its width (a reader that keeps
    readings across a wrap, or across a preset, still gets the right difference)."""
    return (after - before) % COUNTER_MOD


def _check() -> None:
    seen: dict[int, str] = {}
    for r in REGISTERS:
        assert r.width in (32, 64) and r.access in ("ro", "rw", "wo"), r
        for n, a in r.words():
            assert 0 <= a < N_WORDS and a not in seen, f"{n} at {a:#x} overlaps {seen.get(a)}"
            seen[a] = n
    cnt = [r for r in REGISTERS if r.counter]
    # the RTL decodes the counters as consecutive LO/HI pairs from the first one
    base = cnt[0].word
    assert base % 2 == 0 and all(r.word == base + 2 * i for i, r in enumerate(cnt))


_check()
CNT_BASE = BY_NAME[COUNTERS[0]].word


def markdown_table() -> str:
    """The register table of docs/rtl-interfaces.md (a test checks the doc holds it)."""
    rows = ["| word | name | access | reset | meaning |", "|---|---|---|---|---|"]
    for r in REGISTERS:
        names = " / ".join(n for n, _ in r.words())
        addr = " / ".join(f"0x{a:02X}" for _, a in r.words())
        reset = "—" if r.reset is None else (f"0x{r.reset:08X}" if r.reset > 0xFFFF
                                                  else str(r.reset))
        rows.append(f"| {addr} | {names} | {r.access} | {reset} | {r.description} |")
    return "\n".join(rows) + "\n"
